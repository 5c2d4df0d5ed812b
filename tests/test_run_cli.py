"""`rrl run` from the command line and `rrl.run` from Python: outputs, files, exit codes."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

import rrl
from rrl.cli import main
from rrl.errors import SourceError, UsageError

ROOT = Path(__file__).resolve().parents[1]
PRESS = "APPRO TO 1 FOR 0 -10 0\nCALIBRATE FS\nFSEL 0 1 0 0 0 0\nFTRACK 0 30 0 0 0 0 UNTIL TIME 1\nDEPART FOR 0 -10 0\n"


def _write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_log_and_plot_files(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    program = _write(tmp_path, "press.rrl", PRESS)
    log, plot = tmp_path / "out.csv", tmp_path / "out.png"
    assert main(["run", str(program), "--log", str(log), "--plot", str(plot), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "line" not in out.splitlines()[0]  # --quiet: no trace, the summary first
    assert out.startswith("robot time ")
    with log.open() as f:
        rows = list(csv.reader(f))
    header = rows[0]
    for column in [
        "t",
        "line",
        "tool",
        "x",
        "y",
        "z",
        "roll",
        "pitch",
        "yaw",
        "q1",
        "q6",
        "fx",
        "fy",
        "fz",
        "mx",
        "my",
        "mz",
        "f_contact",
        "contact",
        "kf_x",
        "kf_y",
        "kf_z",
        "kf_roll",
        "kf_pitch",
        "kf_yaw",
    ]:
        assert column in header
    data = np.array(rows[1:], dtype=float)
    assert np.all(np.isfinite(data))
    t = data[:, header.index("t")]
    assert np.allclose(np.diff(t), 0.01)
    lines = set(data[:, header.index("line")].astype(int))
    assert lines <= {1, 2, 3, 4, 5}  # physical source lines of statements that ran
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_set_overrides_reach_the_simulation() -> None:
    soft = rrl.run(PRESS, overrides=["workpiece.stiffness=0.5"])
    stiff = rrl.run(PRESS, overrides={"workpiece.stiffness": 8})
    # the same force needs less travel on the stiffer surface
    depth = lambda r: r.log["z"][r.log["line"] == 4].min()  # noqa: E731
    assert depth(stiff) > depth(soft)


def test_trace_lines_and_summary(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    program = _write(tmp_path, "p.rrl", PRESS)
    assert main(["run", str(program)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "    0.000 s  line    1  APPRO TO 1 FOR 0 -10 0"
    assert sum(1 for line in out if " s  line " in line) == 5  # one per executed statement
    assert any(line.startswith("FTRACK line 4: ") for line in out)
    assert any(line.strip().startswith("y     desired   30.000 N") for line in out)


def test_program_errors_exit_1_without_running(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    program = _write(tmp_path, "bad.rrl", "FSEL 0 1 0 0 2\nFTRAK 1 2 3 4 5 6\n")
    assert main(["run", str(program)]) == 1
    err = capsys.readouterr().err
    assert "bad.rrl:1:" in err and "FSEL takes 6 values, got 5" in err
    assert "unknown statement 'FTRAK' (did you mean FTRACK?)" in err
    with pytest.raises(SourceError):
        rrl.run("FSEL 0 1 0\n")


def test_faults_exit_2_and_keep_the_log(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    program = _write(tmp_path, "far.rrl", "MOVE TO 1\nPOINT far = 2000 0 300 -90 0 0\nMOVES TO far\n")
    log = tmp_path / "far.csv"
    assert main(["run", str(program), "--log", str(log), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"{program}:3:1: fault E_UNREACHABLE:" in err
    assert "    3 | MOVES TO far" in err and "^^^^^^^^^^^^" in err
    result = rrl.run(program)
    (fault,) = result.faults
    assert fault.code == "E_UNREACHABLE" and fault.span is not None and fault.span.line == 3
    assert len(result.log["t"]) > 0 and len(log.read_text().splitlines()) == len(result.log["t"]) + 1


def test_bad_cell_and_missing_file_exit_codes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    program = _write(tmp_path, "p.rrl", "HOME\n")
    cell = _write(tmp_path, "c.toml", "[workpiece]\nstiffness = 'hard'\n")
    assert main(["run", str(program), "--cell", str(cell)]) == 1
    assert "key 'workpiece.stiffness'" in capsys.readouterr().err
    assert main(["run", str(tmp_path / "missing.rrl")]) == 2
    assert "no such file" in capsys.readouterr().err
    assert main(["run", str(program), "--set", "nonsense"]) == 2
    assert "KEY=VALUE" in capsys.readouterr().err


def test_runs_are_deterministic() -> None:
    a = rrl.run(PRESS, overrides={"sensor.noise": 1.0})
    b = rrl.run(PRESS, overrides={"sensor.noise": 1.0})
    c = rrl.run(PRESS, overrides={"sensor.noise": 1.0, "seed": 2})
    assert np.array_equal(a.log["fy"], b.log["fy"])
    assert not np.array_equal(a.log["fy"], c.log["fy"])


def test_run_does_not_import_the_other_subcommands(tmp_path: Path) -> None:
    """`rrl run` builds only its own sub-parser: the teach session's prompt-toolkit and
    the designer's command line stay unimported (start-up time)."""
    import subprocess
    import sys

    program = tmp_path / "p.rrl"
    program.write_text("DELAY 0.01\n")
    code = (
        "import sys\n"
        "from rrl.cli import main\n"
        f"assert main(['run', {str(program)!r}, '--quiet']) == 0\n"
        "loaded = [m for m in ('prompt_toolkit', 'rrl.repl', 'rrl.control.design_cli') if m in sys.modules]\n"
        "print(loaded)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "[]"


def test_run_text_never_reads_a_file_of_that_name(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Issue 11 item 4: a program "HOME" and a file called HOME collided (rrl.run guessed
    the string was a path). run_text runs the text, run_file reads the file, rrl.run lets
    the type decide."""
    monkeypatch.chdir(tmp_path)
    _write(tmp_path, "HOME", "DELAY 0.5\n")
    by_text = rrl.run_text("HOME")
    assert [row.split("  ")[-1] for row in by_text.trace] == ["HOME"]
    assert by_text.source.name == "<input>"
    by_file = rrl.run_file("HOME")
    assert [row.split("  ")[-1] for row in by_file.trace] == ["DELAY 0.5"]
    assert by_file.robot_time_s == pytest.approx(0.5, abs=0.011)
    assert [row.split("  ")[-1] for row in rrl.run("HOME").trace] == ["HOME"]
    assert [row.split("  ")[-1] for row in rrl.run(Path("HOME")).trace] == ["DELAY 0.5"]
    with pytest.raises(UsageError, match="no such file"):
        rrl.run_file("missing.rrl")


def test_one_check_for_rrl_check_rrl_run_and_the_session(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The three callers use rrl.lang.check_in_cell: a location the cell lacks is the same
    error, with the same words, in rrl check, rrl run and the teach session's RUN."""
    from rrl.repl.session import TeachSession

    program = _write(tmp_path, "p.rrl", "MOVE TO nowhere\n")
    assert main(["check", str(program)]) == 1
    checked = capsys.readouterr().err
    assert main(["run", str(program)]) == 1
    ran = capsys.readouterr().err
    assert "location nowhere is used but never defined" in checked and checked == ran
    session = TeachSession()
    session.start()
    session.execute(f"LOAD {program}")
    out = session.execute("RUN")
    message = checked.splitlines()[0].split(": ", 2)[-1]
    assert message in out and out.endswith("not run: the program has errors")


def test_the_session_run_prints_the_summary_of_rrl_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """RUN in the teach session and rrl run print one RunResult.summary for one program."""
    from rrl.repl.session import TeachSession

    labelled = "".join(f"{n} {line}\n" for n, line in enumerate(PRESS.splitlines(), 1))  # LOAD keeps 1..5
    program = _write(tmp_path, "press.rrl", labelled)
    summary = rrl.run_file(program).summary()
    assert summary.startswith("robot time ") and "FTRACK line 4: " in summary
    assert main(["run", str(program), "--quiet"]) == 0
    assert capsys.readouterr().out == summary + "\n"
    session = TeachSession()
    session.start()
    session.execute(f"LOAD {program}")
    out = session.execute("RUN")
    assert out.endswith("\n" + summary)


def test_the_examples_of_docs_api_md_run(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    """docs/api.md says its examples run: each ```python block, from the repository's top."""
    import re

    monkeypatch.chdir(ROOT)
    page = (ROOT / "docs" / "api.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", page, re.DOTALL)
    assert len(blocks) == 3
    for block in blocks:
        exec(compile(block, "docs/api.md", "exec"), {})
    out = capsys.readouterr().out
    assert out.startswith("robot time ")
    assert "0.5 N/mm: peak fy " in out and "8 N/mm: peak fy " in out
    assert "bad.rrl:1:6: error: FSEL takes 6 values, got 3\n    1 | FSEL 0 1 0\n" in out
    assert out.rstrip().endswith("E_UNREACHABLE False")


def test_check_takes_the_cell_overrides_run_takes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``rrl check --set`` checks against the cell ``rrl run --set`` would run in: a guard on
    x is an error for the built-in sensor (fy mx mz) and fine for one that measures fx."""
    program = _write(tmp_path, "guard.rrl", "CALIBRATE FS\nMOVES TO 1 UNTIL FORCE X > 5\n")
    assert main(["check", str(program)]) == 1
    assert "no channel of the sensor measures" in capsys.readouterr().err
    assert main(["check", str(program), "--set", "sensor.channels=['fx','fy','fz']"]) == 0
    assert capsys.readouterr().err == ""
    assert main(["check", str(program), "--set", "sensor.range=-1"]) == 1
    assert "--set: key 'sensor.range': must be in" in capsys.readouterr().err
