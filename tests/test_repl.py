"""The teach session engine (no terminal) and the golden session transcripts.

Each ``tests/repl/NAME.in`` is fed to ``rrl repl`` as piped standard input, in a fresh
temporary working directory holding a copy of ``programs/`` (``NAME.args``: command
line arguments; ``NAME.journal``: an ``untitled.journal`` left by an earlier session).
The expected stdout, stderr and exit status are ``NAME.out``; ``pytest --regen-golden``
rewrites them (review the diff before committing).
"""

from __future__ import annotations

import io
import os
import shutil
import signal
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

import rrl
from rrl.cell import load_cell
from rrl.cli import main
from rrl.repl.commands import cell_toml, known_locations, known_tools
from rrl.repl.journal import Journal, atomic_write
from rrl.repl.session import TeachSession
from rrl.robot.pose import matrix_to_pose

ROOT = Path(__file__).resolve().parents[1]
CASES = sorted((ROOT / "tests" / "repl").glob("*.in"))


@pytest.fixture
def workdir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    shutil.copytree(ROOT / "programs", tmp_path / "programs")
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _session(*args: object, **kwargs: object) -> TeachSession:
    session = TeachSession(*args, **kwargs)  # type: ignore[arg-type]
    session.start()
    return session


# ------------------------------------------------------------------ golden transcripts


@pytest.mark.parametrize("case", CASES, ids=lambda p: p.stem)
def test_session_transcript(
    case: Path,
    workdir: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    golden: Callable[[Path, str], None],
) -> None:
    args_file = case.with_suffix(".args")
    args = args_file.read_text().split() if args_file.is_file() else []
    journal = case.with_suffix(".journal")
    if journal.is_file():
        shutil.copy(journal, workdir / "untitled.journal")
    monkeypatch.setattr(sys, "stdin", io.StringIO(case.read_text(encoding="utf-8")))
    code = main(["repl", *args])
    captured = capsys.readouterr()
    actual = captured.out + "--- stderr\n" + captured.err + f"exit status: {code}\n"
    expected = case.with_suffix(".out")
    golden(expected, actual)


def test_transcripts_cover_every_monitor_command() -> None:
    from rrl.repl.commands import COMMANDS

    typed = " ".join(case.read_text().upper() for case in CASES)
    for name in COMMANDS:
        assert f"\n{name}" in typed, name


# ------------------------------------------------------------------ teach, save, rrl run


def test_teach_save_and_rrl_run_reaches_the_taught_poses(workdir: Path) -> None:
    session = _session()
    for line in (
        "JOG Z 40",
        "HERE p1",
        "JOG X 60",
        "JOG ROLL 10",
        "HERE p2",
        "TCP 1 = 0 345 0 0 0 0",
        "POINT p3 = 400 -50 350 -90 0 0",
        "10 MOVE TO p1",
        "20 MOVES TO p3",
        "30 MOVE TO p2",
    ):
        assert "error" not in session.execute(line), line
    p1, p2, p3 = (session.controller.locations[n].copy() for n in ("P1", "P2", "P3"))
    out = session.execute("SAVE taught.rrl")
    assert out == "saved taught.rrl (3 lines) and taught.cell.toml (4 locations, 1 tool)"
    cell = load_cell(workdir / "taught.cell.toml")  # a valid cell file
    assert set(cell.locations) == {"1", "P1", "P2", "P3"}
    assert np.allclose(cell.tools[1].pose, [0, 345, 0, 0, 0, 0])
    assert (workdir / "taught.rrl").read_text() == "10 MOVE TO p1\n20 MOVES TO p3\n30 MOVE TO p2\n"
    result = rrl.run_file(workdir / "taught.rrl")
    assert result.ok, result.faults
    x, y, z = (result.log[k] for k in ("x", "y", "z"))
    for target in (p1, p3):
        mm = matrix_to_pose(target)[:3]
        assert np.min(np.sqrt((x - mm[0]) ** 2 + (y - mm[1]) ** 2 + (z - mm[2]) ** 2)) < 0.5
    end = np.array([x[-1], y[-1], z[-1]])
    assert np.allclose(end, matrix_to_pose(p2)[:3], atol=0.5)
    # The same program run in the session ends at the same place.
    session.execute("HOME")
    assert "robot time" in session.execute("RUN")
    assert np.allclose(matrix_to_pose(session.controller.T_act)[:3], end, atol=0.2)
    assert not session.dirty and not (workdir / "taught.rrl.journal").exists()


def test_saved_cell_keeps_the_session_cell_settings(workdir: Path) -> None:
    (workdir / "stiff.cell.toml").write_text(
        "seed = 7\n[workpiece]\nstiffness = 4.0\nprofile = [[0, 0], [100, 2.5]]\n"
        "[locations]\nstart = [450, 0, 320, -90, 0, 0]\n"
        "[[signals.input]]\nsignal = 3\nat_time = 2.5\n"
    )
    session = _session(None, "stiff.cell.toml")
    session.execute("HERE spot")
    session.execute("TCP 2 = 0 300 0 0 0 0")
    session.execute("10 MOVE TO start")
    assert session.execute("SAVE job").startswith("saved job.rrl")
    saved = load_cell(workdir / "job.cell.toml")
    before = load_cell(workdir / "stiff.cell.toml")
    for key in ("seed", "robot", "workpiece", "sensor", "force", "controller", "limits", "signals"):
        assert saved.data[key] == before.data[key], key
    assert set(saved.locations) == {"1", "START", "SPOT"}
    assert saved.tools[2].pose == (0.0, 300.0, 0.0, 0.0, 0.0, 0.0)
    assert saved.tools[2].mass_kg == before.tools[1].mass_kg


def test_cell_text_writes_only_what_differs_from_the_built_in_cell() -> None:
    session = _session()
    text = cell_toml(session.cell, known_locations(session), known_tools(session), Path("p.rrl"))
    body = [line for line in text.splitlines() if line and not line.startswith("#")]
    assert body == [
        "[tools.1]",
        "pose = [0.0, 350.0, 0.0, 0.0, 0.0, 0.0]",
        "mass = 2.0",
        "cog = [0.0, -175.0, 0.0]",
        "face_radius = 25.0",
        "[locations]",
        "1 = [450, 0, 300, -90, 0, 0]",
    ]


# ------------------------------------------------------------------ LOAD / SAVE


def test_load_keeps_listing_numbers_and_save_writes_the_same_file(workdir: Path) -> None:
    session = _session()
    assert session.execute("LOAD programs/deburr.rrl") == "loaded programs/deburr.rrl: 15 lines"
    assert session.buffer[13] == "FTRACK 10.0 70.0 0 0 0 0 UNTIL SIG 0"
    assert session.buffer[1] == "* RRL sample program for the deburring process"
    session.execute("SAVE copy.rrl")
    assert (workdir / "copy.rrl").read_bytes() == (ROOT / "programs" / "deburr.rrl").read_bytes()


def test_load_numbers_unnumbered_lines_and_goto_follows(workdir: Path) -> None:
    session = _session()
    out = session.execute("LOAD programs/teach_cycle.rrl")
    assert "numbered 10, 20, 30, ..." in out and "cell programs/teach_cycle.cell.toml" in out
    assert session.buffer[90] == "MOVE TO above"  # was '10 MOVE TO above'
    assert session.buffer[150] == "IF count < 2 THEN GOTO 90"
    run = session.execute("RUN")
    assert run.count("line   90  MOVE TO above") == 2  # the loop ran twice
    assert "outputs: 3=off" in run


def test_lone_labels_and_mixed_files_keep_their_meaning(workdir: Path) -> None:
    (workdir / "loop.rrl").write_text("n = 0\n5\nn = n + 1\nIF n < 3 THEN GOTO 5\nEND\n")
    session = _session()
    session.execute("LOAD loop.rrl")
    assert session.buffer == {10: "n = 0", 20: "*", 30: "n = n + 1", 40: "IF n < 3 THEN GOTO 20", 50: "END"}
    session.execute("RUN")
    assert session.interpreter.state.variables["N"] == 3


def test_load_refuses_a_file_with_syntax_errors(workdir: Path) -> None:
    (workdir / "bad.rrl").write_text("HOME\nFSEL 0 1\n")
    session = _session()
    session.execute("10 HOME")
    out = session.execute("LOAD bad.rrl")
    assert "bad.rrl:2:6: error: FSEL takes 6 values, got 2" in out
    assert session.buffer == {10: "HOME"}


def test_atomic_save_leaves_the_old_file_when_writing_fails(workdir: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    target = workdir / "prog.rrl"
    target.write_text("10 HOME\n")

    def fail(src: object, dst: object) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", fail)
    with pytest.raises(rrl.errors.UsageError, match="No space left"):
        atomic_write(target, "10 MOVE TO 1\n")
    assert target.read_text() == "10 HOME\n"
    assert [p.name for p in workdir.iterdir() if p.name.endswith(".tmp")] == []


def test_save_error_keeps_the_session_dirty(workdir: Path) -> None:
    session = _session()
    session.execute("10 HOME")
    out = session.execute("SAVE nodir/prog.rrl")
    assert "cannot write" in out and session.program_dirty


# ------------------------------------------------------------------ journal


def test_taught_locations_are_journalled_and_offered_next_time(workdir: Path) -> None:
    first = _session("cell_job.rrl")
    first.execute("JOG Z 30")
    first.execute("HERE a")
    first.execute("TCP 1 = 0 340 0 0 0 0")
    journal = Journal(workdir / "cell_job.rrl.journal")
    assert journal.entries()[0].startswith("POINT A = ") and journal.entries()[1] == "TCP 1 = 0 340 0 0 0 0"
    taught = first.controller.locations["A"]
    # The next session (a crash of the first left the journal) offers it.
    questions: list[str] = []
    second = TeachSession("cell_job.rrl", ask=lambda q, default: questions.append(q) or True)
    banner = second.start()
    assert questions and "2 entries" in questions[0]
    assert "restored from cell_job.rrl.journal: A tool 1" in banner
    assert np.allclose(second.controller.locations["A"], taught, atol=1e-8)
    assert np.allclose(matrix_to_pose(second.controller.tool), [0, 340, 0, 0, 0, 0])
    assert second.dirty
    second.execute("SAVE")
    assert not journal.path.exists() and not second.dirty


def test_declined_journal_is_kept_and_the_restore_question_defaults_to_no(workdir: Path) -> None:
    Journal(workdir / "untitled.journal").append("POINT P = 400 0 300 -90 0 0")
    batch = TeachSession()
    assert "-> no (input is not a terminal)" in batch.start()
    assert (workdir / "untitled.journal").exists() and "P" not in batch.controller.locations
    defaults: list[bool] = []
    interactive = TeachSession(ask=lambda q, default: defaults.append(default) or default)  # Enter
    assert "untitled.journal kept; new entries are added to it, SAVE removes it" in interactive.start()
    assert defaults == [False] and "P" not in interactive.controller.locations
    assert (workdir / "untitled.journal").exists()  # declining loses nothing


# ------------------------------------------------------------------ questions, robustness


def test_exit_asks_before_unsaved_work_is_lost(workdir: Path) -> None:
    answers = [False, True]
    session = _session(ask=lambda q, default: answers.pop(0))
    session.execute("10 HOME")
    session.execute("EXIT")
    assert not session.finished  # answered no: stay
    session.execute("EXIT")
    assert session.finished
    clean = _session()
    assert clean.execute("EXIT") == "" and clean.finished


def test_execute_never_raises(workdir: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    session = _session()
    session.execute("10 HOME")
    monkeypatch.setattr(session, "_immediate", lambda text, out: 1 / 0)
    out = session.execute("HOME")
    assert out.startswith("rrl: a defect of rrl stopped this command (ZeroDivisionError: division by zero)")
    assert "a copy of the program is in untitled.rescue.rrl" in out and "internal error" not in out
    assert (workdir / "untitled.rescue.rrl").read_text().endswith("10 HOME\n")
    assert session.buffer == {10: "HOME"}  # the session goes on with its program
    assert session.execute("") == ""


def test_ctrl_c_stops_a_motion_in_the_engine(workdir: Path) -> None:
    session = _session(progress=lambda line: signal.raise_signal(signal.SIGINT))
    session.execute("SPEED = 5")
    out = session.execute("MOVE TO 1")
    assert out.startswith("stopped (Ctrl-C) after 1.000 s at ")
    assert session.fault is None and np.max(np.abs(session.controller.servos.qdot)) < 1e-3
    session.progress = None
    reached = session.execute("MOVE TO 1").splitlines()[-1]  # the robot moves on
    assert reached.startswith("at ") and np.allclose([float(v) for v in reached.split()[1:4]], [450, 0, 300], atol=0.2)


def test_numbered_line_errors_point_at_the_place(workdir: Path) -> None:
    session = _session()
    assert session.execute("0 HOME").startswith("<input>:1:1: error: line numbers are 1 to 99999, got 0")
    assert "error: one line number per line" in session.execute("10 20 HOME")
    assert "1:3: error: put a blank between the line number and the statement" in session.execute("10HOME")
    assert session.execute("20 FTRAK 1 2 3 4 5 6").startswith("<input>:1:4: error: 'FTRAK' is not a statement\n")
    assert session.buffer == {}


def test_missing_program_is_a_new_program(workdir: Path) -> None:
    session = TeachSession("new.rrl")
    assert "new program new.rrl" in session.start()
    session.execute("10 HOME")
    assert session.execute("SAVE") == "saved new.rrl (1 line) and new.cell.toml (1 location, 1 tool)"


def test_rrl_run_and_the_session_number_the_trace_alike_after_save(workdir: Path) -> None:
    # Issue 10.13: after SAVE (lines 10, 20, ...) rrl run printed physical lines 1, 2, ...
    # and the session's RUN the monitor numbers. Both print the program's step numbers.
    session = _session()
    for line in ("10 SPEED = 50", "20 POINT a = 450 0 350 -90 0 0", "30 MOVE TO a", "40 HOME"):
        session.execute(line)
    run_in_session = session.execute("RUN")
    session.execute("SAVE steps.rrl")
    trace = rrl.run_file(workdir / "steps.rrl").trace
    steps_run = [row.split("line")[1].split()[0] for row in trace]
    steps_session = [row.split("line")[1].split()[0] for row in run_in_session.splitlines() if " s  line " in row]
    assert steps_run == steps_session == ["10", "20", "30", "40"]


# ------------------------------------------------------------------ HELP as package data


def test_help_text_is_docs_language_md_installed_as_package_data() -> None:
    """Issue 11 item 5: HELP reads its text as package data, and that text is
    docs/language.md itself (rrl/data/language.md links to it): one statement reference."""
    from rrl.repl import commands

    packaged = ROOT / "rrl" / "data" / "language.md"
    assert packaged.is_symlink() and packaged.resolve() == (ROOT / "docs" / "language.md").resolve()
    text = (ROOT / "docs" / "language.md").read_text(encoding="utf-8")
    assert commands.language_text() == text
    sections = commands.language_sections(text)
    assert {"FTRACK", "MOVE", "ASSIGNMENT"} <= set(sections)
    session = TeachSession()
    session.start()
    assert session.execute("HELP FTRACK") == sections["FTRACK"]


def test_help_without_its_text_says_how_to_get_it(monkeypatch: pytest.MonkeyPatch) -> None:
    from rrl.repl import commands

    monkeypatch.setattr(commands, "HELP_TEXT", "data/no-such-file.md")
    session = TeachSession()
    session.start()
    out = session.execute("HELP MOVE")
    assert "no help text: rrl/data/no-such-file.md is missing from this installation of rrl" in out
    assert "reinstall it (pip install rrl)" in out
    assert "(not available: rrl/data/no-such-file.md is missing" in session.execute("HELP")


def test_help_of_a_checkout_without_symbolic_links_says_the_text_is_missing(monkeypatch: pytest.MonkeyPatch) -> None:
    """Where git wrote the link as a file holding its target's name, HELP says the text is
    missing instead of listing no statement."""
    from rrl.repl import commands

    monkeypatch.setattr(commands, "language_text", lambda: "../../docs/language.md")
    session = TeachSession()
    session.start()
    assert "no help text: rrl/data/language.md is missing from this installation" in session.execute("HELP MOVE")


WHEEL_SKIP = "RRL_SKIP_WHEEL_TEST"


@pytest.mark.skipif(os.environ.get(WHEEL_SKIP) == "1", reason=f"{WHEEL_SKIP}=1")
def test_help_text_of_a_wheel_installed_in_a_fresh_venv(tmp_path: Path) -> None:
    """The way a user meets it: `pip install .` builds a wheel; installed (not editable)
    into a fresh venv away from the source tree, HELP prints the statement reference.
    Skipped where pip cannot build a wheel offline (no `wheel` package for setuptools < 70.1),
    or with RRL_SKIP_WHEEL_TEST=1."""
    import subprocess
    import sysconfig

    source = tmp_path / "src"  # a copy: building in the tree would leave build/ and egg-info there
    shutil.copytree(ROOT / "rrl", source / "rrl", symlinks=True, ignore=shutil.ignore_patterns("__pycache__"))
    (source / "docs").mkdir()
    for name in ("pyproject.toml", "README.md", "docs/language.md"):
        shutil.copy2(ROOT / name, source / name)
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "--no-input"]
    built = subprocess.run(
        [
            *pip,
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "--no-index",
            "-q",
            str(source),
            "-w",
            str(tmp_path / "wheels"),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    if built.returncode != 0 and ("bdist_wheel" in built.stderr or "No module named pip" in built.stderr):
        pytest.skip(f"pip cannot build a wheel here: {built.stderr.strip().splitlines()[-1]}")
    assert built.returncode == 0, built.stderr
    (wheel,) = (tmp_path / "wheels").glob("rrl-*.whl")
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    python = venv / "bin" / "python"
    installed = subprocess.run(
        [*pip, "--python", str(python), "install", "--no-deps", "--no-index", "-q", str(wheel)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert installed.returncode == 0, installed.stderr
    # rrl's dependencies come from the test environment; rrl itself from the wheel.
    site = subprocess.run(
        [str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    # (a site directory, so the .pth files of the dependencies, Pinocchio's, are read too)
    deps = f"import site; site.addsitedir({sysconfig.get_path('purelib')!r})\n"
    (Path(site) / "zz_deps.pth").write_text(deps, encoding="utf-8")
    script = (
        "import rrl, sys; from rrl.repl.session import TeachSession; s = TeachSession(); s.start(); "
        "print(rrl.__file__); print(s.execute('HELP FTRACK'))"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    ran = subprocess.run(
        [str(python), "-c", script], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300
    )
    assert ran.returncode == 0, ran.stderr
    where, help_text = ran.stdout.split("\n", 1)
    assert Path(where).is_relative_to(venv)
    from rrl.repl import commands

    expected = commands.language_sections((ROOT / "docs" / "language.md").read_text(encoding="utf-8"))["FTRACK"]
    assert help_text.rstrip("\n") == expected


# ------------------------------------------------------------------ the session without a circle

_MUTATORS = {"clear", "update", "pop", "append", "extend", "setdefault", "remove", "add", "discard", "popitem"}


def _session_state_writes(source: str) -> list[str]:
    """Where code writes ``session.<field>`` (an assignment, or a mutating method called on
    one of its fields) instead of calling a method of the session."""
    import ast

    found: list[tuple[int, str]] = []
    for node in ast.walk(ast.parse(source)):
        targets: list[ast.expr] = []
        if isinstance(node, (ast.Assign, ast.AugAssign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr in _MUTATORS:
            targets = [node.func.value]
        for target in targets:
            while isinstance(target, ast.Subscript):
                target = target.value
            if (
                isinstance(target, ast.Attribute)
                and isinstance(target.value, ast.Name)
                and target.value.id == "session"
            ):
                found.append((node.lineno, f"line {node.lineno}: session.{target.attr}"))
    return [text for _, text in sorted(found)]


def test_the_session_imports_no_command_and_the_commands_write_no_session_state() -> None:
    """Issue 11 item 5: rrl/repl/session.py and rrl/repl/commands.py imported each other
    and the commands wrote session state 19 times. Now the imports go one way
    (commands -> session) and every change of the session's state is a method of it."""
    import ast

    session_py = (ROOT / "rrl" / "repl" / "session.py").read_text(encoding="utf-8")
    imported = set()
    for node in ast.walk(ast.parse(session_py)):
        if isinstance(node, ast.ImportFrom):
            imported.add(node.module or "")
            imported.update(f"{node.module}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Import):
            imported.update(a.name for a in node.names)
    assert not {
        name for name in imported if name.startswith(("rrl.repl.commands", "rrl.repl.terminal", "rrl.repl.cli"))
    }
    assert "rrl.repl" not in imported  # (from rrl.repl import commands)
    commands_py = (ROOT / "rrl" / "repl" / "commands.py").read_text(encoding="utf-8")
    assert _session_state_writes(commands_py) == []
    # The check itself finds what it is for.
    assert _session_state_writes("session.path = None\nsession.unsaved.clear()\nsession.buffer[3] = 'x'\n") == [
        "line 1: session.path",
        "line 2: session.unsaved",
        "line 3: session.buffer",
    ]


def test_every_session_has_the_monitor_commands() -> None:
    """The commands register their table with the session when rrl.repl is imported:
    a session made from rrl.repl.session alone still knows LIST, RUN, HELP."""
    import subprocess

    script = (
        "from rrl.repl.session import TeachSession; s = TeachSession(); s.start(); "
        "s.execute('10 HOME'); print(s.execute('LIST')); print(s.classify('HELP'))"
    )
    ran = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert ran.returncode == 0, ran.stderr
    assert ran.stdout == "10 HOME\ncommand\n"
