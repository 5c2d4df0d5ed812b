"""rrl sweep when the world is not kind: a cell that names other files (a mesh part), a
run that kills its worker process, Ctrl-C while the cluster starts.

The reference rows are computed in this process (rrl.sweep.run_one, or rrl's run itself
on the user's files); the sweeps run on real worker processes.
"""

from __future__ import annotations

import csv
import io
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from rrl.cell import Setting, files_of_cell
from rrl.errors import Source, UsageError
from rrl.sim.run import run_text
from rrl.sweep import WORKER_LOST, Journal, RunOutcome, define, results_csv, run_one, worker_lost
from rrl.world.mesh_shapes import plate, write_mesh

ROOT = Path(__file__).resolve().parents[1]
RRL = [sys.executable, "-m", "rrl"]

# A short press, also tests/test_sweep.py's: a 1 s FTRACK of 30 N onto the part.
PRESS = """\
APPRO TO 1 FOR 0 -2 0
CALIBRATE FS
FSEL 0 1 0 0 0 0
FTRACK 0 30 0 0 0 0 UNTIL TIME 1
"""


def write_mesh_part(directory: Path) -> Path:
    """``part/press.rrl`` beside ``part/press.cell.toml``, whose workpiece is the mesh
    ``parts/plate.stl`` (relative to the cell file): the flat plate of examples/parts.
    ``parts/tilted.stl`` rises 5 deg along +x: under location 1 it is above the tool's
    approach, so CALIBRATE FS touches it (E_CALIBRATE_CONTACT)."""
    part = directory / "part"
    (part / "parts").mkdir(parents=True)
    write_mesh(*plate((-40.0, 200.0), 60.0, 20.0), part / "parts" / "plate.stl")
    write_mesh(*plate((-40.0, 200.0), 60.0, 20.0, tilt_deg=5.0), part / "parts" / "tilted.stl")
    (part / "press.rrl").write_text(PRESS, encoding="utf-8")
    (part / "press.cell.toml").write_text('[workpiece]\nmesh = "parts/plate.stl"\n', encoding="utf-8")
    return part / "press.rrl"


@pytest.fixture
def mesh_part(tmp_path: Path) -> Path:
    return write_mesh_part(tmp_path)


def ftrack_figures(program: Path, overrides: list[Setting]) -> tuple[str, str]:
    """mean_n, rms_n of the first FTRACK as ``rrl run`` computes them on the user's files."""
    result = run_text(Source(str(program), PRESS), program.with_name("press.cell.toml"), overrides)
    (direction,) = result.ftracks[0].directions
    return f"{direction.mean:.3f}", f"{direction.rms_error:.3f}"


# ---------------------------------------------------------------- files the cell names


def test_the_files_a_cell_names_are_listed_by_the_cells_own_rules(mesh_part: Path, tmp_path: Path) -> None:
    cell = mesh_part.with_name("press.cell.toml")
    ((key, layer, value, file),) = files_of_cell(cell)
    assert (key, layer, value) == ("workpiece.mesh", str(cell), "parts/plate.stl")
    assert file == cell.parent / "parts/plate.stl"
    # --set (and --grid) name a file relative to the working directory; "" is no file.
    assert files_of_cell(cell, [Setting("workpiece.mesh", "a.stl", "--set")]) == [
        ("workpiece.mesh", "--set", "a.stl", Path("a.stl"))
    ]
    assert files_of_cell(cell, ["workpiece.mesh="]) == [] and files_of_cell(None) == []
    absolute = tmp_path / "absolute.cell.toml"
    absolute.write_text(f'workpiece.mesh = "{cell.parent / "parts/plate.stl"}"\n', encoding="utf-8")
    assert files_of_cell(absolute)[0][3] == cell.parent / "parts/plate.stl"


def test_a_mesh_travels_as_bytes_read_once(mesh_part: Path) -> None:
    expected = ftrack_figures(mesh_part, [Setting("workpiece.stiffness", 4, "--grid")])
    definition = define(mesh_part, ["workpiece.stiffness=1,4"])
    plate_stl = mesh_part.parent / "parts" / "plate.stl"
    (carried,) = definition.files
    assert carried.data == plate_stl.read_bytes() and carried.path == str(plate_stl)
    # After define, the user's mesh is gone: a run reads nothing but the definition.
    plate_stl.unlink()
    row = run_one(definition, definition.runs()[1]).row
    assert row["exit"] == "0" and (row["mean_n"], row["rms_n"]) == expected


def test_resume_refuses_a_changed_mesh(mesh_part: Path, tmp_path: Path) -> None:
    definition = define(mesh_part, ["workpiece.stiffness=1,4"])
    assert definition.description()["files"][0][:2] == [str(mesh_part.with_name("press.cell.toml")), "parts/plate.stl"]
    Journal.open(tmp_path / "d", definition, resume=False)
    Journal.open(tmp_path / "d", define(mesh_part, ["workpiece.stiffness=1,4"]), resume=True)  # the same: fine
    parts = mesh_part.parent / "parts"
    (parts / "plate.stl").write_bytes((parts / "tilted.stl").read_bytes())
    with pytest.raises(UsageError, match=r"holds another sweep \(the files the cell reads differ\)"):
        Journal.open(tmp_path / "d", define(mesh_part, ["workpiece.stiffness=1,4"]), resume=True)


def test_a_cell_without_files_keeps_its_old_identity(tmp_path: Path) -> None:
    program = tmp_path / "press.rrl"
    program.write_text(PRESS, encoding="utf-8")
    definition = define(program, ["workpiece.stiffness=1"])
    assert definition.files == () and "files" not in definition.description()


def test_a_grid_over_meshes_and_their_messages(mesh_part: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(mesh_part.parent)  # --grid names files relative to the working directory, as --set
    bare = mesh_part.with_name("bare.rrl")  # no cell file beside it: the built-in cell
    bare.write_text(PRESS, encoding="utf-8")
    definition = define(bare, ["workpiece.mesh=parts/plate.stl,parts/tilted.stl"])
    assert sorted(f.value for f in definition.files) == ["parts/plate.stl", "parts/tilted.stl"]
    rows = [run_one(definition, spec) for spec in definition.runs()]
    assert rows[0].row["exit"] == "0"
    assert (rows[0].row["mean_n"], rows[0].row["rms_n"]) == ftrack_figures(mesh_part, [])
    assert rows[1].row["exit"] == "2" and rows[1].row["fault"] == "E_CALIBRATE_CONTACT"
    # A mesh and a width both shape the part: each good alone, an error together (exit 1),
    # in the words of the user's layers, never a worker's private copy.
    both = define(bare, ["workpiece.mesh=parts/plate.stl", "workpiece.width=50"])
    erred = run_one(both, both.runs()[0])
    assert erred.row["exit"] == "1" and "both shape the workpiece" in erred.message
    assert "--grid" in erred.message and "rrl-sweep-cell-" not in erred.message
    with pytest.raises(UsageError, match=r"parts/none\.stl: no such file"):
        define(bare, ["workpiece.mesh=parts/plate.stl,parts/none.stl"])


@pytest.mark.parametrize("workers", [1, 2])
def test_a_mesh_part_sweeps_on_local_workers(mesh_part: Path, tmp_path: Path, workers: int) -> None:
    pytest.importorskip("distributed", reason="rrl sweep runs on distributed")
    grid = "workpiece.stiffness=1,4" if workers == 1 else "workpiece.mesh=parts/plate.stl,parts/tilted.stl"
    out = tmp_path / "out"
    done = subprocess.run(
        [*RRL, "sweep", str(mesh_part), f"--grid={grid}", "--workers", str(workers), "--out", str(out)],
        cwd=mesh_part.parent, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    with pytest.MonkeyPatch.context() as patch:
        patch.chdir(mesh_part.parent)
        definition = define(mesh_part, [grid])
        expected = results_csv(definition, [run_one(definition, spec).row for spec in definition.runs()])
    assert (out / "results.csv").read_text(encoding="utf-8") == expected
    rows = list(csv.DictReader(io.StringIO(expected)))
    assert rows[0]["exit"] == "0" and (rows[0]["mean_n"], rows[0]["rms_n"]) == ftrack_figures(mesh_part, [])
    assert rows[1]["exit"] == ("0" if workers == 1 else "2")


# ---------------------------------------------------------------- a run that kills its worker


def killing_plugin() -> Any:
    """A Dask worker plugin (test-only: nothing of it is in rrl) that makes, in every
    worker it reaches, also those started again, the run of workpiece.stiffness 4 and seed 1
    end its process at once (os._exit: no exception, no clean-up), as a crash does. Its
    class is made here, so it travels by value to workers that cannot import the tests."""
    from distributed.diagnostics.plugin import WorkerPlugin

    class KillTheProcess(WorkerPlugin):
        def setup(self, worker: Any) -> None:
            import rrl.sim.run

            original = rrl.sim.run.run_text

            def run_text(source: Any, cell: Any = None, overrides: Any = None, **more: Any) -> Any:
                given = {(s.key, s.value) for s in overrides or ()}
                if {("workpiece.stiffness", 4), ("seed", 1)} <= given:
                    os._exit(70)
                return original(source, cell, overrides, **more)

            rrl.sim.run.run_text = run_text  # type: ignore[assignment]

    return KillTheProcess()


def test_a_run_that_kills_its_workers_is_a_row_and_the_sweep_goes_on(tmp_path: Path) -> None:
    pytest.importorskip("distributed", reason="rrl sweep runs on distributed")
    import dask.config

    from rrl.sweep import client, execute

    program = tmp_path / "press.rrl"
    program.write_text(PRESS, encoding="utf-8")
    definition = define(program, ["workpiece.stiffness=1,4"], seeds=2)
    reference = [run_one(definition, spec) for spec in definition.runs()]

    got: dict[int, RunOutcome] = {}
    # Two deaths, not the default four, keep the test short; one task at a time per worker
    # (not 1.1 per thread) keeps the other runs off a dying worker, whose queued task would
    # count a death too. The scheduler is this process's: the settings reach it.
    settings = {"distributed.scheduler.allowed-failures": 1, "distributed.scheduler.worker-saturation": 1.0}
    with dask.config.set(settings), client(2, None) as dask_client:
        dask_client.register_plugin(killing_plugin())
        execute(definition, definition.runs(), dask_client, lambda o: got.setdefault(o.run, o))
    assert sorted(got) == [0, 1, 2, 3]
    lost = got[2]
    assert lost.row == {"run": "2", "workpiece.stiffness": "4", "seed": "1", "exit": "3", "fault": WORKER_LOST}
    assert lost.lost and "2 worker processes died" in lost.message and "--resume" in lost.message
    assert [got[r] for r in (0, 1, 3)] == [reference[r] for r in (0, 1, 3)]  # the others are untouched

    # The summary says it; --resume runs the lost run again, and its new row replaces it.
    from rrl.sweep_cli import summary

    journal = Journal.open(tmp_path / "d", definition, resume=False)
    for run in range(4):
        journal.add(got[run])
    text = summary(definition, journal, 0)
    assert "1 runs lost their worker processes (E_WORKER_LOST" in text and "--resume runs them again" in text
    again = Journal.open(tmp_path / "d", definition, resume=True)
    assert [s.run for s in again.missing()] == [2]
    again.add(reference[2])
    resumed = Journal.open(tmp_path / "d", definition, resume=True)
    assert resumed.missing() == [] and resumed.outcomes[2] == reference[2]
    assert resumed.rows_path.read_text(encoding="utf-8").count("\n") == 4  # the lost line is gone


def test_a_lost_row_names_its_run() -> None:
    from rrl.sweep import RunSpec

    outcome = worker_lost(RunSpec(7, (("sensor.noise", "2"),), 3), 4)
    assert outcome.row == {"run": "7", "sensor.noise": "2", "seed": "3", "exit": "3", "fault": "E_WORKER_LOST"}
    assert outcome.message.startswith("E_WORKER_LOST: 4 worker processes died")


# ---------------------------------------------------------------- Ctrl-C at start-up


def _descendants(pid: int) -> set[int]:
    import psutil

    try:
        return {p.pid for p in psutil.Process(pid).children(recursive=True)}
    except psutil.NoSuchProcess:
        return set()


def _alive(pids: set[int]) -> set[int]:
    import psutil

    alive = set()
    for pid in pids:
        try:
            if psutil.Process(pid).status() != psutil.STATUS_ZOMBIE:
                alive.add(pid)
        except psutil.NoSuchProcess:
            pass
    return alive


@pytest.mark.parametrize("presses", [1, 2])
def test_ctrl_c_while_the_workers_start_ends_the_sweep(tmp_path: Path, presses: int) -> None:
    pytest.importorskip("distributed", reason="rrl sweep runs on distributed")
    program = tmp_path / "press.rrl"
    program.write_text(PRESS, encoding="utf-8")
    out = tmp_path / "out"
    argv = [*RRL, "sweep", str(program), "--grid=workpiece.stiffness=1,2,3,4", "--workers", "2", "--out", str(out)]
    proc = subprocess.Popen(
        argv, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True
    )
    seen: set[int] = set()
    try:
        # Start-up: DIR is open, worker processes are being made, no run has finished.
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None:
            seen |= _descendants(proc.pid)
            if (out / "sweep.json").exists() and len(seen) >= 2:
                break
            time.sleep(0.02)
        assert proc.poll() is None and not (out / "rows.jsonl").exists(), proc.communicate()
        for _ in range(presses):  # as a terminal sends it: to the whole process group
            os.killpg(proc.pid, signal.SIGINT)
            time.sleep(0.2)
            seen |= _descendants(proc.pid)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
    assert proc.returncode == 130, err
    first = err.splitlines()[0]
    assert first == (
        f"rrl: interrupted: 0 of 4 runs done, in {out}; the same rrl sweep command with --resume runs the others"
    )
    assert "Traceback" not in err
    if presses == 1:
        assert err == first + "\n"  # nothing from the workers
    assert (out / "results.csv").read_text(encoding="utf-8").startswith("run,workpiece.stiffness,seed,exit,fault\n")
    assert (out / "workers.log").is_file()  # where a worker caught starting writes, if it does
    deadline = time.monotonic() + 30
    while _alive(seen) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _alive(seen), "processes of the sweep outlived it"
