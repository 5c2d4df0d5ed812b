"""The command line's output targets and streams: nothing of the user's is overwritten,
the run is always reported, a bad name or a dead stream ends with a message, never a
traceback (issue 9, items 1, 6, 10, 11, 14, 15, 16; docs/reliability.md)."""

from __future__ import annotations

import errno
import hashlib
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from rrl.cli import main
from rrl.files import output_target

ROOT = Path(__file__).resolve().parents[1]
QUICK = "DELAY 0.05\n"  # a program that runs in a moment and writes a short log
FAULTS = "MOVE TO 1\nPOINT far = 2000 0 300 -90 0 0\nMOVES TO far\n"  # E_UNREACHABLE on line 3
CHILD_TIMEOUT_S = 120  # a regression that blocks fails the test instead of hanging the suite


def _write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _rrl(*argv: str, cwd: Path, **kw: object) -> subprocess.CompletedProcess[str]:
    """``python -m rrl`` in a child process (for what only a process shows: blocking reads,
    closed descriptors, the exit status after a broken pipe)."""
    kw.setdefault("stdout", subprocess.PIPE)
    kw.setdefault("stderr", subprocess.PIPE)
    return subprocess.run([sys.executable, "-m", "rrl", *argv], cwd=cwd, text=True, timeout=CHILD_TIMEOUT_S, **kw)  # type: ignore[call-overload]


@pytest.fixture
def cell_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A directory with p.rrl, its cell p.cell.toml beside it, and an other.rrl; cwd."""
    _write(tmp_path / "p.rrl", QUICK)
    _write(tmp_path / "p.cell.toml", "[workpiece]\nstiffness = 2.0\n")
    _write(tmp_path / "other.rrl", "HOME\n")
    monkeypatch.chdir(tmp_path)
    return tmp_path


# ---------------------------------------------------------------- item 1: never the program


@pytest.mark.parametrize("option", ["--log", "--plot"])
@pytest.mark.parametrize("target, words", [
    ("p.rrl", "is the program"),
    ("./p.rrl", "is the program"),
    ("p.cell.toml", "is the program's cell file"),
    ("other.rrl", "names an RRL program"),
    ("new.rrl", "names an RRL program"),
    ("new.cell.toml", "names a cell file"),
])  # fmt: skip
def test_program_and_cell_are_never_targets(
    cell_dir: Path, capsys: pytest.CaptureFixture[str], option: str, target: str, words: str
) -> None:
    before = {p.name: _digest(p) for p in cell_dir.iterdir()}
    assert main(["run", "p.rrl", option, target]) == 2
    out, err = capsys.readouterr()
    assert out == ""  # refused before the run: no trace, no summary
    assert words in err and "give another file name" in err and "Traceback" not in err
    assert {p.name: _digest(p) for p in cell_dir.iterdir()} == before


def test_links_to_the_program_or_cell_are_refused(cell_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    os.symlink("p.rrl", "soft.csv")
    os.link("p.rrl", "hard.csv")
    os.symlink("p.cell.toml", "cell.png")
    os.link("p.cell.toml", "cellhard.png")
    program = _digest(cell_dir / "p.rrl")
    for argv in (["--log", "soft.csv"], ["--log", "hard.csv"], ["--plot", "cell.png"], ["--plot", "cellhard.png"]):
        assert main(["run", "p.rrl", *argv]) == 2, argv
        err = capsys.readouterr().err
        assert (
            "is the program (p.rrl)" in err
            or "is the program's cell file (p.cell.toml)" in err
            or "names a cell file" in err
        ), err
    assert _digest(cell_dir / "p.rrl") == program
    assert (cell_dir / "soft.csv").is_symlink()


def test_the_given_cell_is_protected_and_a_faulting_run_too(cell_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _write(cell_dir / "far.rrl", FAULTS)
    cell = _write(cell_dir / "mycell", "[workpiece]\nstiffness = 2.0\n")  # a cell with no .toml name
    before = _digest(cell)
    assert main(["run", "far.rrl", "--cell", "mycell", "--log", "mycell"]) == 2
    err = capsys.readouterr().err
    assert "mycell: is the program's cell file (mycell)" in err and "E_UNREACHABLE" not in err
    assert _digest(cell) == before
    assert main(["run", "far.rrl", "--log", "far.rrl"]) == 2
    assert "is the program" in capsys.readouterr().err
    assert (cell_dir / "far.rrl").read_text() == FAULTS


def test_log_and_plot_on_one_file_are_refused(cell_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "p.rrl", "--log", "same.png", "--plot", "same.png"]) == 2
    assert "--log same.png and --plot same.png name the same file" in capsys.readouterr().err
    os.symlink("fig.png", "log.csv")  # a dangling symlink: the log would be written to fig.png
    assert main(["run", "p.rrl", "--log", "log.csv", "--plot", "fig.png"]) == 2
    assert "name the same file" in capsys.readouterr().err
    assert not (cell_dir / "fig.png").exists()


def test_a_symlinked_log_is_written_through_the_link(cell_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (cell_dir / "runs").mkdir()
    os.symlink("runs/today.csv", "latest.csv")
    assert main(["run", "p.rrl", "--log", "latest.csv", "--quiet"]) == 0
    assert (cell_dir / "latest.csv").is_symlink()
    assert (cell_dir / "runs" / "today.csv").read_text().startswith("t,line,")


# ---------------------------------------------------------------- item 6: the run is always reported


def test_a_missing_directory_is_refused_before_the_run(cell_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _write(cell_dir / "far.rrl", FAULTS)
    assert main(["run", "far.rrl", "--log", "missing/x.csv"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and "missing/x.csv: no such directory 'missing'; create it first" in err


def test_an_empty_name_is_refused(cell_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for option in ("--log", "--plot"):
        assert main(["run", "p.rrl", option, ""]) == 2
        assert f"{option} needs a file name" in capsys.readouterr().err


def _fail_fsync(monkeypatch: pytest.MonkeyPatch) -> None:
    """The disk fills up while the output is being made durable."""

    def fsync(fd: int) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "fsync", fsync)


def test_a_log_that_cannot_be_written_keeps_the_old_one_and_the_run_report(
    cell_dir: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    old = _write(cell_dir / "run.csv", "t,line\n0.0000,1\n")
    _fail_fsync(monkeypatch)
    assert main(["run", "p.rrl", "--log", "run.csv", "--quiet"]) == 2  # the run succeeded, the log did not
    out, err = capsys.readouterr()
    assert out.startswith("robot time 0.050 s")  # the run's report comes first ...
    assert "run.csv: cannot write the log: No space left on device" in err  # ... then the error
    assert old.read_text() == "t,line\n0.0000,1\n"  # the old log, whole
    assert sorted(p.name for p in cell_dir.iterdir()) == ["other.rrl", "p.cell.toml", "p.rrl", "run.csv"]


def test_a_fault_is_reported_before_an_output_error_and_its_exit_code_wins(
    cell_dir: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    _write(cell_dir / "far.rrl", FAULTS)
    _fail_fsync(monkeypatch)
    assert main(["run", "far.rrl", "--log", "far.csv", "--plot", "far.png", "--quiet"]) == 2
    out, err = capsys.readouterr()
    assert out.startswith("robot time ")
    fault = err.index("fault E_UNREACHABLE")
    assert fault < err.index("far.csv: cannot write the log") < err.index("far.png: cannot write the plot")
    assert not (cell_dir / "far.csv").exists() and not (cell_dir / "far.png").exists()
    assert not [p for p in cell_dir.iterdir() if p.name.startswith(".")]  # no temporary file left


# ---------------------------------------------------------------- item 10: pipes and devices


def test_pipes_and_devices_are_refused_as_targets_and_dev_null_discards(
    cell_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    os.mkfifo("fifo.csv")
    for argv in (["--log", "fifo.csv"], ["--log", "/dev/zero"], ["--plot", "/dev/zero"]):
        assert main(["run", "p.rrl", *argv]) == 2
        out, err = capsys.readouterr()
        assert out == "" and "not a regular file (a pipe, a device or a socket)" in err
    assert main(["run", "p.rrl", "--log", os.devnull, "--plot", os.devnull, "--quiet"]) == 0
    assert capsys.readouterr().out.startswith("robot time")
    assert Path(os.devnull).is_char_device()  # not replaced by a regular file


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_fifo_and_dev_zero_as_program_or_cell_through_the_cli(tmp_path: Path) -> None:
    """None of these blocks (a FIFO with no writer) or reads without end (/dev/zero)."""
    os.mkfifo(tmp_path / "fifo.rrl")
    _write(tmp_path / "p.rrl", QUICK)
    cases = [
        (["check", "fifo.rrl", "/dev/zero"], 2),  # rrl check reports each file and goes on
        (["run", "fifo.rrl"], 1),
        (["run", "p.rrl", "--cell", "fifo.rrl"], 1),
        (["check", "--cell", "/dev/zero", "p.rrl"], 1),
    ]
    for argv, messages in cases:
        done = _rrl(*argv, cwd=tmp_path)
        assert done.returncode == 2, (argv, done.stderr)
        assert done.stderr.count("not a regular file (a pipe, a device or a socket)") == messages, argv
        assert "Traceback" not in done.stderr


def test_check_and_run_read_the_cell_alike(cell_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Item 16: ``--cell /dev/null`` (and a missing cell) gets one answer from both."""
    for cell in (os.devnull, "none.cell.toml", "."):
        assert main(["check", "--cell", cell, "p.rrl"]) == 2
        check_err = capsys.readouterr().err
        assert main(["run", "--cell", cell, "p.rrl"]) == 2
        assert capsys.readouterr().err == check_err
    assert main(["check", "--cell", os.devnull, "p.rrl"]) == 2
    assert "/dev/null: not a regular file" in capsys.readouterr().err


# ---------------------------------------------------------------- item 14: plot formats


@pytest.mark.parametrize("target, words", [
    ("x.xyz", "x.xyz: cannot write a plot as .xyz; give a name ending in .png, .pdf, .svg"),
    ("x.csv", "cannot write a plot as .csv"),
    ("noext", "noext: no extension to tell the plot's format; give a name ending in .png, .pdf, .svg"),
    (".", ".: is a directory; give a file name for the plot, e.g. --plot ./out.png"),
])  # fmt: skip
def test_plot_names_are_checked_before_the_run(
    cell_dir: Path, capsys: pytest.CaptureFixture[str], target: str, words: str
) -> None:
    assert main(["run", "p.rrl", "--plot", target]) == 2
    out, err = capsys.readouterr()
    assert out == "" and words in err
    assert not (cell_dir / f"{target}.png").exists() and not (cell_dir / "noext").exists()


def test_plot_formats_by_extension(cell_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "p.rrl", "--plot", "f.svg", "--log", "f.csv", "--quiet"]) == 0
    assert b"<svg" in (cell_dir / "f.svg").read_bytes()[:2000]
    assert main(["run", "p.rrl", "--plot", "F.PDF", "--quiet"]) == 0
    assert (cell_dir / "F.PDF").read_bytes()[:5] == b"%PDF-"
    capsys.readouterr()


def test_design_plot_targets(cell_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (cell_dir / "figs").mkdir()
    for target, words in (
        ("figs", "figs: is a directory"),
        ("x.xyz", "cannot write a plot as .xyz"),
        ("locus", "no extension"),
    ):
        assert main(["design", "--plot", target]) == 2
        out, err = capsys.readouterr()
        assert out == "" and words in err
    assert not (cell_dir / "figs.png").exists() and not (cell_dir / "locus.png").exists()
    assert main(["design", "--plot", "figs/locus.pdf"]) == 0
    assert "root locus written to figs/locus.pdf" in capsys.readouterr().out
    assert (cell_dir / "figs" / "locus.pdf").read_bytes()[:5] == b"%PDF-"


# ---------------------------------------------------------------- item 11, 16: design's arguments


@pytest.mark.parametrize("argv, words", [
    (["--delay", "3000"], "--delay must be at most 20 samples (0.2 s), got 3000"),
    (["--delay", "21"], "--delay must be at most 20 samples"),
    (["--delay", "-1"], "--delay must be 0 or more samples"),
    (["--delay", "2.5"], "invalid int value"),
    (["--stiffness", "1e308"], "--stiffness must lie between 0.001 and 100000 N/mm, got 1e+308"),
    (["--stiffness", "5e-324"], "--stiffness must lie between 0.001 and 100000 N/mm"),
    (["--stiffness", "100001"], "--stiffness must lie between 0.001 and 100000 N/mm, got 100001"),
    (["--stiffness", "inf"], "--stiffness must be a positive number"),
    (["--stiffness", "nan"], "--stiffness must be a positive number"),
    (["--zeta", "nan"], "--zeta must lie strictly between 0 and 1"),
    (["--pi-zero=-inf"], "--pi-zero must lie in [0, 1)"),
    (["--zeta", "1e-12"], "gives dominant damping 1e-12: with this loop choose another --zeta (the default is 0.5)"),
])  # fmt: skip
def test_design_arguments_are_bounded(capsys: pytest.CaptureFixture[str], argv: list[str], words: str) -> None:
    assert main(["design", *argv]) == 2
    out, err = capsys.readouterr()
    assert out == "" and words in err and "Traceback" not in err


def test_design_at_the_stiffness_bounds_prints_finite_gains(capsys: pytest.CaptureFixture[str]) -> None:
    for stiffness in ("0.001", "1000", "100000"):
        assert main(["design", "--stiffness", stiffness]) == 0
        out = capsys.readouterr().out
        assert "inf" not in out and "nan" not in out
        row = next(line for line in out.splitlines() if line.strip().startswith("critical (unstable)"))
        loop_gain, gain_mm_per_n = (float(x) for x in row.split()[2:4])
        # K = L / k: the stiffness only scales the gain
        assert gain_mm_per_n == pytest.approx(loop_gain / float(stiffness), rel=1e-3, abs=5e-5)


# ---------------------------------------------------------------- item 15: the standard streams


def test_stdout_on_a_full_device(tmp_path: Path) -> None:
    if not Path("/dev/full").exists():
        pytest.skip("needs /dev/full")
    _write(tmp_path / "p.rrl", QUICK)
    with open("/dev/full", "w") as full:
        done = _rrl("run", "p.rrl", "--log", "p.csv", cwd=tmp_path, stdout=full)
    assert done.returncode == 2
    assert done.stderr == "rrl: error: cannot write the output: No space left on device\n"
    assert (tmp_path / "p.csv").read_text().startswith("t,line,")  # the run's work is kept
    with open("/dev/full", "w") as full:  # argparse used to drop the error: exit 0, no help
        done = _rrl("--help", cwd=tmp_path, stdout=full)
    assert done.returncode == 2
    assert done.stderr == "rrl: error: cannot write the output: No space left on device\n"


def test_stdout_closed(tmp_path: Path) -> None:
    _write(tmp_path / "p.rrl", QUICK)
    done = _rrl("run", "p.rrl", cwd=tmp_path, stdout=subprocess.DEVNULL, preexec_fn=lambda: os.close(1))
    assert done.returncode == 2
    assert done.stderr == "rrl: error: cannot write the output: standard output is closed\n"
    assert (tmp_path / "p.rrl").read_text() == QUICK  # the descriptor 1 was not reused for a file


def test_a_closed_pipe_ends_quietly_and_keeps_the_log(tmp_path: Path) -> None:
    """``rrl run long.rrl --log l.csv | head -1``: no message, exit 141 as after SIGPIPE,
    and the run goes on so the log is written."""
    _write(tmp_path / "long.rrl", "SPEED = 40\n" * 3000)  # about 100 kB of trace, more than a pipe holds
    for argv in (["run", "long.rrl"], ["run", "long.rrl", "--log", "l.csv"]):
        child = subprocess.Popen(
            [sys.executable, "-m", "rrl", *argv],
            cwd=tmp_path,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        assert child.stdout is not None and child.stderr is not None
        assert " s  line    1  SPEED = 40" in child.stdout.readline()
        child.stdout.close()
        assert child.wait(timeout=CHILD_TIMEOUT_S) == 141
        assert child.stderr.read() == ""
        child.stderr.close()
    assert (tmp_path / "l.csv").read_text().startswith("t,line,")


def test_stderr_on_a_full_device(tmp_path: Path) -> None:
    if not Path("/dev/full").exists():
        pytest.skip("needs /dev/full")
    with open("/dev/full", "w") as full:
        done = _rrl("check", "missing.rrl", cwd=tmp_path, stderr=full)
    assert done.returncode == 2 and done.stdout == ""


# ---------------------------------------------------------------- rrl.files.output_target


def test_output_target_resolves_symlinks_and_refuses_protected(tmp_path: Path) -> None:
    program = _write(tmp_path / "prog.txt", QUICK)
    (tmp_path / "alias.csv").symlink_to(program)
    with pytest.raises(Exception, match=r"is the program \("):
        output_target(str(tmp_path / "alias.csv"), "--log", "log", protected=[(program, "the program")])
    target = output_target(str(tmp_path / "new.csv"), "--log", "log")
    assert target.path == (tmp_path / "new.csv").resolve() and not target.discard and target.format is None
    assert output_target(os.devnull, "--log", "log").discard


def test_nul_in_a_file_name_is_an_error(cell_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Found by tests/test_fuzz.py::test_run_is_always_reported: os.open raised ValueError."""
    for argv in (["--cell", "a\0b"], ["--log", "a\0b.csv"]):
        assert main(["run", "p.rrl", *argv]) == 2
        assert "a file name cannot contain a NUL character" in capsys.readouterr().err


def test_readme_starts_with_the_two_commands_and_says_how_to_call_rrl() -> None:
    """Issue 10, item 14: the commands after the first two need an activated environment."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    first_block = readme.split("```sh\n", 1)[1].split("```", 1)[0]
    assert first_block == (
        "python3 -m venv .venv && .venv/bin/pip install -e . && .venv/bin/rrl run programs/deburr.rrl\n"
        ".venv/bin/pip install -e '.[test]' && .venv/bin/python -m pytest\n"
    )
    before_other_commands = readme.split("```sh\n", 2)[1]
    assert ". .venv/bin/activate" in before_other_commands and ".venv/bin/rrl" in before_other_commands


def test_a_dangling_link_into_no_directory_names_the_link_and_its_target(
    cell_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    os.symlink("gone/run.csv", "last.csv")
    assert main(["run", "p.rrl", "--log", "last.csv"]) == 2
    err = capsys.readouterr().err
    assert f"last.csv: links to {cell_dir.resolve() / 'gone' / 'run.csv'}, in no such directory" in err


def test_a_defect_of_rrl_is_one_line_exit_3_and_a_traceback_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """Issue 11: an exception that is not an RRLError never shows a traceback: one line
    names it, says where the traceback was written and where to report it; exit 3."""
    import tempfile

    from rrl.cli import EXIT_INTERNAL_ERROR, REPORT_TO

    def defect(*args: object, **kwargs: object) -> None:
        raise ZeroDivisionError("float division by zero")

    monkeypatch.setattr("rrl.lang.check_in_cell", defect)
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    program = _write(tmp_path / "p.rrl", "HOME\n")
    assert main(["check", str(program)]) == EXIT_INTERNAL_ERROR == 3
    captured = capsys.readouterr()
    assert captured.out == ""
    first, second = captured.err.splitlines()
    assert first == "rrl: internal error: ZeroDivisionError: float division by zero"
    assert "Traceback" not in captured.err
    (written,) = tmp_path.glob("rrl-internal-error-*.txt")
    assert f"the traceback is in {written}" in second and second.endswith(f"please report it to {REPORT_TO}")
    text = written.read_text(encoding="utf-8")
    assert text.startswith("rrl 0.1.0\n") and "Traceback (most recent call last):" in text
    assert "ZeroDivisionError: float division by zero" in text and "defect" in text


def test_a_defect_says_so_when_the_traceback_cannot_be_written(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import tempfile

    def defect(*args: object, **kwargs: object) -> None:
        raise KeyError("x")

    monkeypatch.setattr("rrl.lang.check_in_cell", defect)
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "missing"))
    program = _write(tmp_path / "p.rrl", "HOME\n")
    assert main(["check", str(program)]) == 3
    err = capsys.readouterr().err
    assert err.startswith("rrl: internal error: KeyError: 'x'\n")
    assert "the traceback could not be written" in err and "Traceback" not in err


def test_design_takes_its_stiffness_range_from_the_cell() -> None:
    """Issue 11: one rule for a workpiece's stiffness, rrl.cell.BOUNDS: `rrl design
    --stiffness` accepts exactly what a cell's workpiece.stiffness may be."""
    from rrl.cell import BOUNDS
    from rrl.control.design_cli import STIFFNESS_RANGE_N_PER_MM

    bound = BOUNDS["workpiece.stiffness"]
    assert STIFFNESS_RANGE_N_PER_MM == (bound.low, bound.high) == (0.001, 100_000)


def test_ctrl_c_during_rrl_run_stops_the_robot_and_keeps_the_log(tmp_path: Path) -> None:
    """Ctrl-C (SIGINT) during ``rrl run``: a controlled stop (the robot holds 0.1 s), then
    the run ends as its end would: summary, the log up to the stop, exit 130. Before, the
    run was lost: no summary, no log."""
    _write(tmp_path / "long.rrl", "MOVE TO 1\nDELAY 500\n")  # 500 s of robot time: minutes of wall time
    child = subprocess.Popen(
        [sys.executable, "-m", "rrl", "run", "long.rrl", "--log", "l.csv"],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert child.stdout is not None
    assert "line    1  MOVE TO 1" in child.stdout.readline()  # running: the MOVE is done
    child.send_signal(signal.SIGINT)
    out, err = child.communicate(timeout=CHILD_TIMEOUT_S)
    assert child.returncode == 130, err
    assert err == ""
    stopped = re.search(r"stopped \(Ctrl-C\) at (\d+\.\d{3}) s: the robot held 0\.1 s at rest", out)
    assert stopped is not None, out
    robot_time = float(re.search(r"robot time (\d+\.\d{3}) s", out).group(1))  # type: ignore[union-attr]
    assert robot_time == pytest.approx(float(stopped.group(1)) + 0.1, abs=0.011)
    rows = (tmp_path / "l.csv").read_text().splitlines()
    assert rows[0].startswith("t,line,") and float(rows[-1].split(",")[0]) == pytest.approx(robot_time, abs=0.011)
    assert robot_time < 500.0  # stopped long before the DELAY's end
