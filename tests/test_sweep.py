"""rrl sweep: grids, rows, the journal and --resume, workers and a real Dask cluster.

The reference rows are computed in this process with rrl.sweep.run_one, run by run; every
sweep on worker processes (local or a cluster on 127.0.0.1) must give them bit for bit.
"""

from __future__ import annotations

import csv
import io
import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_sweep_robust import PRESS, killing_plugin, write_mesh_part

from rrl.cli import main
from rrl.errors import UsageError
from rrl.sweep import Journal, RunOutcome, define, parse_grid, results_csv, run_one

ROOT = Path(__file__).resolve().parents[1]
RRL = [sys.executable, "-m", "rrl"]

# PRESS is a short press (1.65 s approach, a 1 s FTRACK of 30 N). At 40 N/mm the fixed
# gain designed for 1 N/mm is far past the root-locus boundary (3.4 N/mm) and the press
# faults; a sensor range of 20 N puts the 30 N FTRACK out of range: the check fails (exit 1).
GRIDS = ["workpiece.stiffness=1,40", "sensor.range=300,20"]
SETTINGS = ["force.adaptive=false"]
SEEDS = 2


@pytest.fixture(scope="module")
def program(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("sweep") / "press.rrl"
    path.write_text(PRESS, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def reference(program: Path) -> list[RunOutcome]:
    definition = define(program, GRIDS, seeds=SEEDS, overrides=SETTINGS)
    return [run_one(definition, spec) for spec in definition.runs()]


def sweep_args(program: Path, out: Path, *more: str) -> list[str]:
    args = ["sweep", str(program), *(f"--grid={g}" for g in GRIDS), "--seeds", str(SEEDS), "--out", str(out)]
    return args + [f"--set={s}" for s in SETTINGS] + list(more)


def expected_csv(program: Path, reference: list[RunOutcome]) -> str:
    return results_csv(define(program, GRIDS, seeds=SEEDS, overrides=SETTINGS), [o.row for o in reference])


def test_runs_are_the_cross_product_of_the_grids_times_the_seeds(program: Path) -> None:
    definition = define(program, GRIDS, seeds=SEEDS)
    runs = definition.runs()
    assert [r.run for r in runs] == list(range(8))
    assert runs[0].settings == (("workpiece.stiffness", "1"), ("sensor.range", "300")) and runs[0].seed == 1
    assert runs[1].seed == 2 and runs[2].settings[1] == ("sensor.range", "20")
    assert runs[7].settings == (("workpiece.stiffness", "40"), ("sensor.range", "20")) and runs[7].seed == 2


def test_faulting_and_erring_runs_are_rows(reference: list[RunOutcome]) -> None:
    by_point = {(o.row["workpiece.stiffness"], o.row["sensor.range"], o.row["seed"]): o for o in reference}
    good = by_point[("1", "300", "1")].row
    assert good["exit"] == "0" and good["fault"] == ""
    assert float(good["settle_s"]) > 0 and abs(float(good["mean_n"]) - 30.0) < 1.5 and good["liftoffs"] == "0"
    stiff = by_point[("40", "300", "1")].row
    assert stiff["exit"] == "2" and stiff["fault"].startswith("E_") and stiff["liftoffs"] != ""
    for k in ("1", "40"):
        erred = by_point[(k, "20", "2")]
        assert erred.row["exit"] == "1" and erred.row["fault"] == "" and "settle_s" not in erred.row
        assert "out of range" in erred.message and "press.rrl:4:" in erred.message


def test_seeds_change_the_noise_and_a_row_is_a_pure_function(program: Path, reference: list[RunOutcome]) -> None:
    one, two = reference[0].row, reference[1].row
    assert one["seed"] == "1" and two["seed"] == "2" and one["rms_n"] != two["rms_n"]
    definition = define(program, GRIDS, seeds=SEEDS, overrides=SETTINGS)
    specs = definition.runs()[:4]
    random.Random(3).shuffle(specs)  # another order, the same rows
    for spec in specs:
        assert run_one(definition, spec) == reference[spec.run]


def test_columns_are_those_of_the_issue(program: Path, reference: list[RunOutcome]) -> None:
    text = expected_csv(program, reference)
    head = text.splitlines()[0].split(",")
    assert head == ["run", "workpiece.stiffness", "sensor.range", "seed", "exit", "fault",
                    "settle_s", "overshoot_pct", "mean_n", "rms_n", "liftoffs"]  # fmt: skip
    rows = list(csv.DictReader(io.StringIO(text)))
    assert [r["run"] for r in rows] == [str(i) for i in range(8)]
    assert rows[2]["settle_s"] == "" and rows[2]["exit"] == "1"  # an error: no FTRACK ran
    assert rows[5]["exit"] == "2" and rows[5]["mean_n"] != ""  # a fault: its FTRACK's figures up to the fault


def test_the_cell_file_travels_as_text(tmp_path: Path) -> None:
    import rrl

    path = tmp_path / "soft.rrl"
    path.write_text(PRESS, encoding="utf-8")
    cell = tmp_path / "soft.cell.toml"
    cell.write_text("[workpiece]\nstiffness = 0.5\n", encoding="utf-8")
    definition = define(path, ["sensor.noise=0.3"])
    assert definition.cell_name == str(cell) and definition.cell_text == cell.read_text(encoding="utf-8")
    cell.write_text("[workpiece]\nstiffness = 8\n", encoding="utf-8")  # the sweep read it once
    row = run_one(definition, definition.runs()[0]).row
    (summary,) = rrl.run_text(PRESS, overrides={"workpiece.stiffness": 0.5, "sensor.noise": 0.3}).ftracks
    assert row["rms_n"] == f"{summary.directions[0].rms_error:.3f}"
    assert row["settle_s"] == ("" if summary.settled_s is None else f"{summary.settled_s - summary.start_s:.3f}")


def test_later_ftracks_get_suffixed_columns(tmp_path: Path) -> None:
    path = tmp_path / "two.rrl"
    path.write_text(PRESS + "FTRACK 0 20 0 0 0 0 UNTIL TIME 0.5\n", encoding="utf-8")
    definition = define(path, ["workpiece.stiffness=1"])
    outcome = run_one(definition, definition.runs()[0])
    head = results_csv(definition, [outcome.row]).splitlines()[0].split(",")
    assert head[-6:] == ["liftoffs", "settle_s_2", "overshoot_pct_2", "mean_n_2", "rms_n_2", "liftoffs_2"]
    second = float(outcome.row["mean_n_2"])
    assert abs(second - 20.0) < abs(second - 30.0)  # the second FTRACK's own force (20 N, not 30 N)


@pytest.mark.parametrize(
    ("grid", "words"),
    [
        ("workpiece.stiffnes=1,2", ["--grid", "unknown key", "did you mean 'workpiece.stiffness'"]),
        ("workpiece.stiffness=1,-1", ["--grid", "workpiece.stiffness", "must be in 0.001 .. 100000", "'-1'"]),
        ("force.adaptive=true,1", ["--grid", "must be true or false"]),
        ("workpiece.stiffness=", ["no values"]),
        ("workpiece.stiffness=1,,2", ["value 2 is empty"]),
        ("workpiece.stiffness=1,1", ["given twice"]),
        ("workpiece.stiffness", ["expected KEY=V1,V2"]),
        ("seed=1,2", ["--seeds N"]),
    ],
)
def test_a_bad_grid_is_a_usage_error_before_anything_runs(
    program: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], grid: str, words: list[str]
) -> None:
    out = tmp_path / "out"
    assert main(["sweep", str(program), f"--grid={grid}", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rrl: error: ") and "Traceback" not in err
    for word in words:
        assert word in err
    assert not out.exists()  # nothing ran, nothing written


def test_other_usage_errors(program: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cases = [
        (["sweep", str(program)], "at least one --grid"),
        (["sweep", str(program), "--grid=workpiece.stiffness=1", "--seeds", "0"], "--seeds 0"),
        (["sweep", str(program), "--grid=workpiece.stiffness=1", "--plot"], "--plot draws a map of two numeric"),
        (
            ["sweep", str(program), "--grid=workpiece.stiffness=1", "--workers", "2", "--scheduler", "tcp://x:1"],
            "--workers is for local workers",
        ),
        (["sweep", str(program), "--grid=workpiece.stiffness=1", "--resume", "--out", str(tmp_path)], "holds no sweep"),
        (["sweep", str(tmp_path / "none.rrl"), "--grid=workpiece.stiffness=1"], "no such file"),
    ]
    for argv, words in cases:
        assert main(argv) == 2, argv
        assert words in capsys.readouterr().err


def test_a_syntax_error_or_a_bad_cell_is_said_once_before_anything_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.rrl"
    bad.write_text("FSEL 0 1 0\n", encoding="utf-8")
    assert main(["sweep", str(bad), "--grid=workpiece.stiffness=1,2", "--out", str(tmp_path / "o1")]) == 1
    assert "bad.rrl:1:" in capsys.readouterr().err and not (tmp_path / "o1").exists()
    good = tmp_path / "good.rrl"
    good.write_text(PRESS, encoding="utf-8")
    (tmp_path / "good.cell.toml").write_text("[workpiece]\nstiffness = -3\n", encoding="utf-8")
    assert main(["sweep", str(good), "--grid=sensor.noise=1,2", "--out", str(tmp_path / "o2")]) == 1
    err = capsys.readouterr().err
    assert "good.cell.toml: key 'workpiece.stiffness': must be in" in err and not (tmp_path / "o2").exists()


def test_grid_values_may_be_toml_arrays() -> None:
    grid = parse_grid("robot.home=[0, 0, 0, 0, 0, 0],[0, 10, 0, 0, 0, 0]")
    assert grid.texts == ("[0, 0, 0, 0, 0, 0]", "[0, 10, 0, 0, 0, 0]") and not grid.numeric
    with pytest.raises(UsageError, match="value 2 is empty"):
        parse_grid("workpiece.stiffness=1,")


def test_resume_refuses_another_sweep_and_a_used_dir_needs_resume(program: Path, tmp_path: Path) -> None:
    definition = define(program, GRIDS, seeds=SEEDS)
    Journal.open(tmp_path / "d", definition, resume=False)
    with pytest.raises(UsageError, match="holds a sweep already; add --resume"):
        Journal.open(tmp_path / "d", definition, resume=False)
    other = define(program, GRIDS, seeds=3)
    with pytest.raises(UsageError, match=r"holds another sweep \(seeds differ\)"):
        Journal.open(tmp_path / "d", other, resume=True)
    changed = tmp_path / "changed.rrl"
    changed.write_text(PRESS.replace("UNTIL TIME 1", "UNTIL TIME 2"), encoding="utf-8")
    moved = define(changed, GRIDS, seeds=SEEDS)
    with pytest.raises(UsageError, match="the program's text"):
        Journal.open(tmp_path / "d", moved, resume=True)


def test_a_line_cut_short_in_the_journal_is_run_again(program: Path, tmp_path: Path, reference: list) -> None:
    definition = define(program, GRIDS, seeds=SEEDS, overrides=SETTINGS)
    journal = Journal.open(tmp_path / "d", definition, resume=False)
    journal.add(reference[0])
    journal.add(reference[3])
    with open(journal.rows_path, "a", encoding="utf-8") as f:
        f.write('{"run": 5, "row": {"ru')  # a killed sweep's last write
    again = Journal.open(tmp_path / "d", definition, resume=True)
    assert sorted(again.outcomes) == [0, 3]
    assert [s.run for s in again.missing()] == [1, 2, 4, 5, 6, 7]
    assert journal.rows_path.read_text(encoding="utf-8").endswith("}\n")  # the broken tail is gone


def test_a_sweep_with_runs_without_a_result_exits_3(
    program: Path, tmp_path: Path, reference: list, capsys: pytest.CaptureFixture[str]
) -> None:
    """Every run has a row, but one is a defect of rrl (exit 3): the sweep exits 3, not 0,
    after its table; faults and errors of the programs (exits 1 and 2) leave it at 0."""
    definition = define(program, GRIDS, seeds=SEEDS, overrides=SETTINGS)
    assert {o.row["exit"] for o in reference} == {"0", "1", "2"}  # the runs' own exits
    out = tmp_path / "d"
    journal = Journal.open(out, definition, resume=False)
    for outcome in reference:
        journal.add(outcome)
    assert main(sweep_args(program, out, "--resume")) == 0  # nothing missing: the table alone
    assert "0 run now, 8 before" in capsys.readouterr().out

    defect = RunOutcome(0, {**reference[0].row, "exit": "3", "fault": ""}, "internal error: ValueError: x")
    holed = tmp_path / "holed"
    journal = Journal.open(holed, definition, resume=False)
    for outcome in [defect, *reference[1:]]:
        journal.add(outcome)
    assert main(sweep_args(program, holed, "--resume")) == 3
    assert "run 0: exit 3: internal error: ValueError: x" in capsys.readouterr().out


def test_the_map_colours_each_grid_point_by_its_worst_seed(program: Path, tmp_path: Path, reference: list) -> None:
    pytest.importorskip("matplotlib")
    from rrl.sweep_cli import outcome_code, save_map

    definition = define(program, GRIDS, seeds=SEEDS, overrides=SETTINGS)
    journal = Journal.open(tmp_path / "d", definition, resume=False)
    for outcome in reference:
        journal.add(outcome)
    codes = {(o.row["workpiece.stiffness"], o.row["sensor.range"]): outcome_code([o.row]) for o in reference}
    assert codes == {("1", "300"): 0, ("40", "300"): 3, ("1", "20"): 4, ("40", "20"): 4}
    assert outcome_code([{"exit": "0", "settle_s": "", "liftoffs": "0"}]) == 1
    assert outcome_code([{"exit": "0", "settle_s": "0.5", "liftoffs": "2"}, reference[0].row]) == 2
    save_map(definition, journal, tmp_path / "map.png")
    assert (tmp_path / "map.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# ---------------------------------------------------------------- on worker processes


def _children(pid: int) -> set[int]:
    import psutil

    try:
        return {p.pid for p in psutil.Process(pid).children(recursive=True)}
    except psutil.NoSuchProcess:
        return set()


def _wait_gone(pids: set[int], timeout_s: float = 30.0) -> set[int]:
    import psutil

    deadline = time.monotonic() + timeout_s
    alive = set(pids)
    while alive and time.monotonic() < deadline:
        alive = {p for p in alive if psutil.pid_exists(p) and psutil.Process(p).status() != psutil.STATUS_ZOMBIE}
        time.sleep(0.2)
    return alive


@pytest.mark.parametrize("stop", ["ctrl-c", "kill-9"])
def test_an_interrupted_sweep_resumes_with_only_the_missing_runs(
    program: Path, tmp_path: Path, reference: list[RunOutcome], stop: str
) -> None:
    pytest.importorskip("distributed", reason="rrl sweep runs on distributed")
    out = tmp_path / "out"
    argv = [*RRL, *sweep_args(program, out, "--workers", "1")]
    proc = subprocess.Popen(
        argv, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True
    )
    workers: set[int] = set()
    try:
        deadline = time.monotonic() + 120
        rows = out / "rows.jsonl"
        while time.monotonic() < deadline and proc.poll() is None:
            workers |= _children(proc.pid)
            if rows.exists() and rows.read_text(encoding="utf-8").count("\n") >= 2:
                break
            time.sleep(0.05)
        assert proc.poll() is None, proc.communicate()
        if stop == "ctrl-c":  # as a terminal sends it: to the whole process group
            os.killpg(proc.pid, signal.SIGINT)
        else:  # the hardest stop: no clean-up in the sweep at all
            proc.send_signal(signal.SIGKILL)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert not _wait_gone(workers), "worker processes outlived the stopped sweep"
    if stop == "ctrl-c":
        assert proc.returncode == 130, err
        assert err.startswith("rrl: interrupted: ") and err.count("\n") == 1 and "--resume" in err  # no traceback
        partial = (out / "results.csv").read_text(encoding="utf-8").splitlines()
        assert 3 <= len(partial) < 9  # the rows so far, written on the way out
    done_before = rows.read_text(encoding="utf-8").count("\n")
    assert 2 <= done_before < 8
    resumed = subprocess.run([*argv, "--resume"], cwd=ROOT, capture_output=True, text=True, timeout=180)
    assert resumed.returncode == 0, resumed.stderr
    assert f"{8 - done_before} run now, {done_before} before" in resumed.stdout
    assert (out / "results.csv").read_text(encoding="utf-8") == expected_csv(program, reference)
    runs = [json.loads(line)["run"] for line in rows.read_text(encoding="utf-8").splitlines()]
    assert sorted(runs) == list(range(8))  # each run once: the resumed sweep ran only the missing


def test_a_worker_killed_mid_sweep_costs_only_its_runs(program: Path, reference: list[RunOutcome]) -> None:
    pytest.importorskip("distributed", reason="rrl sweep runs on distributed")
    from rrl.sweep import client, execute

    definition = define(program, GRIDS, seeds=SEEDS, overrides=SETTINGS)
    got: dict[int, RunOutcome] = {}
    with client(2, None) as dask_client:
        pids = set(dask_client.run(os.getpid).values())
        assert len(pids) == 2
        victim = min(pids)

        def finished(outcome: RunOutcome) -> None:
            assert outcome.run not in got
            got[outcome.run] = outcome
            if len(got) == 1:
                os.kill(victim, signal.SIGKILL)

        specs = definition.runs()
        random.Random(1).shuffle(specs)  # submission order does not matter either
        execute(definition, specs, dask_client, finished)
    assert [got[r] for r in range(8)] == reference


def _dask(*args: str) -> list[str]:
    script = Path(sys.executable).with_name("dask")
    return [str(script), *args] if script.exists() else [sys.executable, "-m", "dask", *args]


def test_a_sweep_on_a_real_dask_cluster_gives_the_local_rows(
    program: Path, tmp_path: Path, reference: list[RunOutcome], monkeypatch: pytest.MonkeyPatch
) -> None:
    pytest.importorskip("distributed", reason="the cluster test needs distributed's scheduler and workers")
    scheduler_file = tmp_path / "scheduler.json"
    # The cluster runs in a directory of its own: the workers share no file with the sweep.
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    procs: list[subprocess.Popen[bytes]] = []
    log = open(tmp_path / "cluster.log", "wb")  # noqa: SIM115 - closed in finally
    try:
        procs.append(subprocess.Popen(
            _dask("scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                  "--scheduler-file", str(scheduler_file)),
            stdout=log, stderr=log, start_new_session=True, cwd=elsewhere,
        ))  # fmt: skip
        deadline = time.monotonic() + 90
        while not scheduler_file.exists() and time.monotonic() < deadline and procs[0].poll() is None:
            time.sleep(0.1)
        assert scheduler_file.exists(), (tmp_path / "cluster.log").read_text()
        address = json.loads(scheduler_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        import rrl.sweep

        monkeypatch.setattr(rrl.sweep, "WORKER_WAIT_S", 0.5)
        with pytest.raises(UsageError, match="the cluster has no workers"):  # rather than wait for ever
            rrl.sweep.client(None, address)
        for _ in range(2):
            procs.append(subprocess.Popen(
                _dask("worker", address, "--host", "127.0.0.1", "--nthreads", "1", "--nworkers", "1",
                      "--no-dashboard", "--no-nanny"),
                stdout=log, stderr=log, start_new_session=True, cwd=elsewhere,
            ))  # fmt: skip
        from distributed import Client

        with Client(address, timeout="30s") as c:
            c.wait_for_workers(2, timeout=90)
        out = tmp_path / "out"
        done = subprocess.run(
            [*RRL, *sweep_args(program, out, "--scheduler", address)], cwd=ROOT, capture_output=True, text=True,
            timeout=180,
        )  # fmt: skip
        assert done.returncode == 0, done.stderr
        assert (out / "results.csv").read_text(encoding="utf-8") == expected_csv(program, reference)
        # A part from CAD: the cell names a mesh beside it, which the workers cannot read.
        part = write_mesh_part(tmp_path)
        mesh_grid = ["workpiece.mesh=parts/plate.stl,parts/tilted.stl"]
        mesh_out = tmp_path / "mesh-out"
        done = subprocess.run(
            [*RRL, "sweep", str(part), *(f"--grid={g}" for g in mesh_grid), "--out", str(mesh_out),
             "--scheduler", address], cwd=part.parent, capture_output=True, text=True, timeout=180,
        )  # fmt: skip
        assert done.returncode == 0, done.stderr
        monkeypatch.chdir(part.parent)
        definition = define(part, mesh_grid)
        rows = [run_one(definition, spec).row for spec in definition.runs()]
        assert [r["exit"] for r in rows] == ["0", "2"]  # the tilted part: E_CALIBRATE_CONTACT
        assert (mesh_out / "results.csv").read_text(encoding="utf-8") == results_csv(definition, rows)
        # A run that kills both workers (no nanny starts them again): the sweep says so
        # after WORKER_WAIT_S (0.5 s here) instead of waiting for ever.
        killer = define(program, ["workpiece.stiffness=4"])
        with rrl.sweep.client(None, address) as remote:
            remote.register_plugin(killing_plugin())
            with pytest.raises(UsageError, match=r"no workers for 0\.5 s .* --resume"):
                rrl.sweep.execute(killer, killer.runs(), remote, lambda o: None)
    finally:
        for p in procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
        log.close()
    assert all(p.poll() is not None for p in procs)
