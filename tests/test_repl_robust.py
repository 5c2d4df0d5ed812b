"""Nothing lost, no crash, no hang in the teach session (issue 9), and the defects a new
user met (issue 10): each test fails on the session as it was before the fix."""

from __future__ import annotations

import fnmatch
import io
import json
import math
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rrl.errors import Source, UsageError
from rrl.repl import commands
from rrl.repl.cli import MAX_INPUT_LINE_BYTES, InputTooLong, input_lines, run_lines
from rrl.repl.journal import journal_path, remove_leftovers, rescue_path
from rrl.repl.session import TeachSession, number_lines
from rrl.robot.pose import matrix_to_pose

ROOT = Path(__file__).resolve().parents[1]
RRL = [sys.executable, "-m", "rrl"]


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)


def _session(*args: object, **kwargs: object) -> TeachSession:
    session = TeachSession(*args, **kwargs)  # type: ignore[arg-type]
    session.start()
    return session


def _piped(lines: list[str], session: TeachSession | None = None) -> tuple[TeachSession, str]:
    session = session if session is not None else TeachSession()
    printed: list[str] = []
    assert run_lines(session, lines, printed.append) == 0
    return session, "\n".join(printed)


# ------------------------------------------------------------------ 9.3 no input ends the session


@pytest.mark.parametrize(
    "line, words",
    [
        ("²", "unexpected character '²'"),
        ("\u00a010 HOME", "U+00A0 (no-break space) is a blank that is not a space"),
        ("10 \u00a0HOME", "U+00A0 (no-break space) is a blank that is not a space"),
        ("\x1c10 HOME", "U+001C is a control character"),
        ("10\x1c HOME", "U+001C is a control character"),
        ("10 HOME\x00", "U+0000 is a control character"),
        ("LIST ²", "a line number is 1 to 99999, got '²'"),
        ("LIST " + "9" * 5000, "a line number is 1 to 99999, got '99999999999999999...'"),
        ("9" * 5000 + " HOME", "line numbers are 1 to 99999, got 99999999999999999..."),
        ("١٠ HOME", "unexpected character"),  # Arabic-Indic digits are no line number
        ("\udcff", "byte 0xFF is not UTF-8 text"),
    ],
)
def test_odd_lines_are_reported_and_the_buffer_survives(line: str, words: str) -> None:
    session = _session()
    session.execute("10 HOME")
    out = session.execute(line)
    assert words in out
    assert "internal error" not in out and "defect" not in out and "Traceback" not in out
    assert session.buffer == {10: "HOME"} and not session.finished


def test_an_internal_error_keeps_the_program_and_says_where_a_copy_is(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    session = _session("job.rrl")
    session.execute("10 HOME")
    session.execute("20 MOVE TO 1")
    import dataclasses

    broken = dataclasses.replace(commands.COMMANDS["LISTL"], run=lambda *a: [][0])
    monkeypatch.setitem(commands.COMMANDS, "LISTL", broken)
    out = session.execute("LISTL")
    assert "a defect of rrl stopped this command (IndexError" in out
    assert "a copy of the program is in job.rrl.rescue.rrl (LOAD job.rrl.rescue.rrl brings it back)" in out
    assert session.buffer == {10: "HOME", 20: "MOVE TO 1"}
    again = _session()
    assert "loaded job.rrl.rescue.rrl: 2 lines" in again.execute("LOAD job.rrl.rescue.rrl")
    assert again.buffer == {10: "HOME", 20: "MOVE TO 1"}


def _type_into_terminal(session: TeachSession, keys: str) -> list[str]:
    """Run the terminal loop of ``session`` on the typed ``keys``; what it printed."""
    from prompt_toolkit.history import InMemoryHistory
    from prompt_toolkit.input import create_pipe_input
    from prompt_toolkit.output import DummyOutput

    from rrl.repl.terminal import run_terminal

    printed: list[str] = []
    with create_pipe_input() as pipe:
        pipe.send_text(keys)
        pipe.close()  # the keys end there: a session still asking gets end of input, never waits
        run_terminal(
            None,
            None,
            input=pipe,
            output=DummyOutput(),
            history=InMemoryHistory(),
            write=printed.append,
            session=session,
        )
    return printed


def test_the_terminal_survives_a_superscript_digit() -> None:
    session = _session()
    printed = _type_into_terminal(session, "10 HOME\r²\r\u00a010 HOME\r\x1c\rLIST\rEXIT\ry\r")
    text = "\n".join(printed)
    assert "unexpected character '²'" in text and "no-break space" in text
    assert "10 HOME" in text  # LIST ran: the session outlived the odd lines
    assert session.buffer == {10: "HOME"}


# ------------------------------------------------------------------ 9.2 journal names


def test_a_journal_is_never_the_program_or_another_file_the_user_named(tmp_path: Path) -> None:
    program = tmp_path / "prog.journal"
    program.write_text("10 HOME\n")
    assert journal_path(program) == tmp_path / "prog.journal.journal"
    session = _session(program)
    session.execute("HERE p")
    assert program.read_text() == "10 HOME\n"  # not appended to
    assert (tmp_path / "prog.journal.journal").read_text().endswith("POINT P = 355.271809 0 584.358449 -90 0 0\n")
    out = session.execute("SAVE")
    assert "prog.journal is a name the session keeps for its journal or rescue copy" in out
    assert program.read_text() == "10 HOME\n"


def test_save_under_the_journal_name_does_not_delete_the_saved_program(tmp_path: Path) -> None:
    session = _session("prog.rrl")
    session.execute("10 HOME")
    session.execute("HERE p")
    out = session.execute("SAVE prog.rrl.journal")
    assert "is a name the session keeps for its journal" in out
    assert (tmp_path / "prog.rrl.journal").is_file()  # the journal is still there
    assert session.execute("SAVE").startswith("saved prog.rrl (1 line)")
    assert (tmp_path / "prog.rrl").read_text() == "10 HOME\n" and not (tmp_path / "prog.rrl.journal").exists()


def test_gitignore_keeps_journals_and_rescue_copies_out_of_git() -> None:
    patterns = [
        line.strip()
        for line in (ROOT / ".gitignore").read_text().splitlines()
        if line.strip() and not line.startswith("#")
    ]
    for path in (
        journal_path(Path("programs/deburr.rrl")),
        journal_path(None),
        rescue_path(Path("deburr.rrl")),
        rescue_path(None),
        commands.intent_path(Path("x.rrl")),
    ):
        assert any(fnmatch.fnmatch(path.name, p) for p in patterns), path


# ------------------------------------------------------------------ 9.4 Ctrl-C between commands


def test_a_ctrl_c_between_piped_commands_does_not_end_the_session() -> None:
    def lines():
        yield "10 HOME"
        signal.raise_signal(signal.SIGINT)  # the second Ctrl-C, just after a command ended
        yield "LIST"

    _, text = _piped(lines())  # type: ignore[arg-type]  # lazy: the signal goes off between reads
    assert "Ctrl-C: no command was running (EXIT or the end of input quits)" in text
    assert "rrl> LIST\n10 HOME" in text  # the next line was read and run
    assert "Quit without saving? -> yes" in text and "a copy of the program is in untitled.rescue.rrl" in text
    assert Path("untitled.rescue.rrl").read_text().endswith("10 HOME\n")
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


# ------------------------------------------------------------------ 9.5 SAVE as a pair


def _teach_and_save_once(tmp_path: Path) -> TeachSession:
    session = _session()
    session.execute("10 HOME")
    session.execute("POINT a = 400 0 300 -90 0 0")
    assert session.execute("SAVE job").startswith("saved job.rrl")
    session.execute("20 MOVE TO a")
    session.execute("POINT a = 420 0 300 -90 0 0")
    return session


def test_a_full_disk_during_save_leaves_the_old_pair_and_no_temporary_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    session = _teach_and_save_once(tmp_path)
    old_program, old_cell = (tmp_path / "job.rrl").read_text(), (tmp_path / "job.cell.toml").read_text()
    real = commands.write_temporary

    def full_disk_on_the_program(target: Path, data: bytes) -> Path:
        if target.name == "job.rrl":  # the cell was written first: the program does not fit
            raise UsageError(f"{target}: cannot write: No space left on device")
        return real(target, data)

    monkeypatch.setattr(commands, "write_temporary", full_disk_on_the_program)
    out = session.execute("SAVE")
    assert "No space left on device" in out and session.program_dirty
    assert (tmp_path / "job.rrl").read_text() == old_program and (tmp_path / "job.cell.toml").read_text() == old_cell
    assert sorted(p.name for p in tmp_path.iterdir()) == ["job.cell.toml", "job.rrl", "job.rrl.journal"]


def test_a_failed_program_rename_puts_the_old_cell_back(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    session = _teach_and_save_once(tmp_path)
    old_cell = (tmp_path / "job.cell.toml").read_text()
    real = os.replace

    def refuse_the_program(src: object, dst: object) -> None:
        if Path(str(dst)).name == "job.rrl":
            raise OSError(5, "Input/output error")
        real(src, dst)  # type: ignore[arg-type]

    monkeypatch.setattr(os, "replace", refuse_the_program)
    out = session.execute("SAVE")
    assert "job.rrl: cannot write: Input/output error; job.cell.toml was put back as it was: nothing was changed" in out
    assert (tmp_path / "job.cell.toml").read_text() == old_cell
    assert (tmp_path / "job.rrl").read_text() == "10 HOME\n"
    assert not [p.name for p in tmp_path.iterdir() if p.name.startswith(".")]


_KILLED_SAVE = """
import os, signal, sys
from pathlib import Path
from rrl.repl.session import TeachSession
s = TeachSession(); s.start()
s.execute("10 HOME"); s.execute("POINT a = 400 0 300 -90 0 0"); print(s.execute("SAVE job"))
s.execute("20 MOVE TO a"); s.execute("POINT a = 420 0 300 -90 0 0")
real = os.replace
def replace(src, dst):
    if Path(dst).name == "job.rrl":
        os.kill(os.getpid(), signal.SIGKILL)  # kill -9 between the two renames
    real(src, dst)
os.replace = replace
s.execute("SAVE")
"""


def test_a_save_killed_between_its_renames_is_completed_at_the_next_start(tmp_path: Path) -> None:
    done = subprocess.run(
        [sys.executable, "-c", _KILLED_SAVE], cwd=tmp_path, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == -signal.SIGKILL, done.stderr
    # What kill -9 left: the new cell, the old program, the note and the program's temporary file.
    assert (tmp_path / "job.rrl").read_text() == "10 HOME\n"
    assert "A = [420, 0, 300, -90, 0, 0]" in (tmp_path / "job.cell.toml").read_text()
    note = json.loads((tmp_path / ".job.rrl.saving").read_text())
    assert [Path(final).name for _, final in note["renames"]] == ["job.cell.toml", "job.rrl"]
    banner = TeachSession("job.rrl").start()
    assert "completed the SAVE of job.rrl that was interrupted: job.rrl renamed into place" in banner
    assert (tmp_path / "job.rrl").read_text() == "10 HOME\n20 MOVE TO a\n"  # the pair belongs together again
    assert not [p.name for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_temporary_files_of_a_crashed_save_are_removed_at_the_next_start_and_save(tmp_path: Path) -> None:
    from rrl.files import write_temporary

    (tmp_path / "job.rrl").write_text("10 HOME\n")
    crashed = [write_temporary(tmp_path / "job.rrl", b"10 MOVE"), write_temporary(tmp_path / "job.cell.toml", b"x")]
    mine = tmp_path / ".job.rrl.notes.tmp"  # not the pattern of a temporary file: kept
    mine.write_text("a user's file")
    banner = TeachSession("job.rrl").start()
    for path in crashed:
        assert f"removed {path.relative_to(tmp_path)}: left by a save that was killed" in banner or not path.exists()
        assert not path.exists()
    assert mine.exists()
    crashed = [write_temporary(tmp_path / "other.rrl", b"10 MOVE")]
    assert remove_leftovers(tmp_path / "other.rrl") == crashed


def test_save_never_writes_a_program_over_a_cell_file(tmp_path: Path) -> None:
    (tmp_path / "keep.cell.toml").write_text("seed = 3\n")
    session = _session()
    session.execute("10 HOME")
    out = session.execute("SAVE keep.cell.toml")
    assert "keep.cell.toml is a cell file name: SAVE writes a program (and its cell beside it); give a .rrl name" in out
    assert (tmp_path / "keep.cell.toml").read_text() == "seed = 3\n"
    session2 = _session(None, "keep.cell.toml")
    session2.execute("10 HOME")
    assert "is a cell file name" in session2.execute("SAVE keep.cell.toml")


def test_a_file_name_that_is_not_utf8_is_refused_without_a_temporary_file(tmp_path: Path) -> None:
    session = _session()
    session.execute("10 HOME")
    name = b"bad\xff.rrl".decode("utf-8", errors="surrogateescape")
    out = session.execute(f"SAVE {name}")
    assert "the file name holds bytes that are not UTF-8 text: rename the file or use another name" in out
    assert "internal error" not in out
    assert sorted(p.name for p in tmp_path.iterdir()) == []


# ------------------------------------------------------------------ 10: FIFOs, devices, endless input


def test_a_fifo_or_a_device_is_refused_as_program_and_as_load_target(tmp_path: Path) -> None:
    os.mkfifo(tmp_path / "pipe.rrl")
    session = TeachSession("pipe.rrl")
    banner = session.start()  # returns: the FIFO is not opened for a blocking read
    assert "pipe.rrl: not a regular file (a pipe, a device or a socket)" in banner
    for target in ("pipe.rrl", "/dev/zero"):
        assert "not a regular file" in session.execute(f"LOAD {target}")


def test_endless_piped_input_stops_at_a_line_limit() -> None:
    class Zeros(io.RawIOBase):
        read_bytes = 0

        def readinto(self, buffer: bytearray) -> int:  # type: ignore[override]
            buffer[:] = b"\0" * len(buffer)
            Zeros.read_bytes += len(buffer)
            return len(buffer)

        def readable(self) -> bool:
            return True

    stream = io.BufferedReader(Zeros())
    with pytest.raises(InputTooLong):
        next(input_lines(stream))
    assert Zeros.read_bytes <= MAX_INPUT_LINE_BYTES + 2 * io.DEFAULT_BUFFER_SIZE
    _, text = _piped(input_lines(io.BufferedReader(Zeros())))  # type: ignore[arg-type]
    assert f"an input line longer than {MAX_INPUT_LINE_BYTES} bytes: this is not a session text" in text


def test_closed_stdin_is_a_clean_usage_error(tmp_path: Path) -> None:
    done = subprocess.run(
        ["sh", "-c", 'exec "$@" <&-', "sh", *RRL, "repl"], capture_output=True, text=True, timeout=120, cwd=tmp_path
    )
    assert done.returncode == 2
    assert "rrl: error: standard input is closed: rrl repl reads its commands from it" in done.stderr
    assert "Traceback" not in done.stderr


def test_dev_zero_as_piped_input_ends_cleanly(tmp_path: Path) -> None:
    with open("/dev/zero", "rb") as zero:
        done = subprocess.run([*RRL, "repl"], stdin=zero, capture_output=True, timeout=120, cwd=tmp_path)
    assert done.returncode == 0 and b"this is not a session text" in done.stdout and b"Traceback" not in done.stderr


# ------------------------------------------------------------------ 12 the journal holds what replays


def test_a_pose_that_is_not_finite_is_refused_before_it_is_journalled(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # The interpreter refuses values out of range; a pose computed at the prompt can
    # still be NaN (HERE of a state gone wrong): the session checks what it journals.
    session = _session()
    c = session.controller
    monkeypatch.setattr(c, "T_act", np.full((4, 4), np.nan))
    out = session.execute("HERE q")
    assert "location Q not taught: its pose nan nan nan nan nan nan is not a pose the robot can have" in out
    assert "Q" not in c.locations and not Path("untitled.journal").exists()
    assert "location 1 not taught" in session.execute("HERE 1")
    assert np.allclose(matrix_to_pose(c.locations["1"]), [450, 0, 300, -90, 0, 0])  # the old value is back
    before = c.tool.copy()
    monkeypatch.setattr("rrl.sim.interpreter.pose_to_matrix", lambda values: np.full((4, 4), np.nan))
    assert "tool 1 not taught" in session.execute("TCP 1 = 0 340 0 0 0 0")
    assert np.array_equal(c.tool, before) and not Path("untitled.journal").exists()


def test_a_bad_journal_entry_is_reported_and_skipped_at_start_up(tmp_path: Path) -> None:
    Path("untitled.journal").write_text(
        "* rrl repl journal\nPOINT a = 400 0 300 -90 0 0\nPOINT b = 1e400 0 0 0 0 0\n"
        "HOME\nPOINT c = 1 2\nTCP 1 = 0 340 0 0 0 0\n"
    )
    session = TeachSession(ask=lambda q, default: True)
    banner = session.start()
    assert "untitled.journal:3:11: fault E_PROGRAM" in banner
    assert "untitled.journal:4:1: error: a journal holds POINT and TCP entries only" in banner
    assert "untitled.journal:5:" in banner and "3 journal entries skipped" in banner
    assert "restored from untitled.journal: A tool 1" in banner
    assert {"A"} <= set(session.controller.locations) and "B" not in session.controller.locations


def test_restore_and_here_say_which_cell_locations_they_replace(tmp_path: Path) -> None:
    Path("untitled.journal").write_text("POINT 1 = 450 0 584 -90 0 0\n")
    questions: list[tuple[str, bool]] = []
    session = TeachSession(ask=lambda q, default: questions.append((q, default)) or True)
    banner = session.start()
    assert questions[0][1] is False  # Enter answers no
    assert "note: the journal replaces the cell's location 1 (was 450.00 0.00 300.00 -90.00 0.00 0.00)" in banner
    fresh = _session()
    out = fresh.execute("HERE 1")
    assert out.startswith("note: replaces the cell's location 1 (was 450.00 0.00 300.00 -90.00 0.00 0.00)")
    assert "note" not in fresh.execute("HERE 2")  # a new name replaces nothing


# ------------------------------------------------------------------ 16 LOAD of long files


def test_load_of_a_long_file_numbers_with_room_between_lines(tmp_path: Path) -> None:
    Path("long.rrl").write_text("HOME\n" * 10_005)
    session = _session()
    out = session.execute("LOAD long.rrl")
    assert out == "loaded long.rrl: 10005 lines, numbered 5, 10, 15, ... (GOTO targets follow)"
    assert max(session.buffer) == 50_025 and session.buffer[50_025] == "HOME"
    assert session.execute("LIST 50020 50025") == "50020 HOME\n50025 HOME"
    session.execute("50022 MOVE TO 1")  # a line fits between two
    assert session.execute("LIST 50020 50025") == "50020 HOME\n50022 MOVE TO 1\n50025 HOME"


def test_a_file_with_more_lines_than_line_numbers_is_refused() -> None:
    source = Source("huge.rrl", "HOME\n" * 100_000)
    with pytest.raises(UsageError, match=r"huge\.rrl: 100000 lines; a program in the teach session has at most 99999"):
        number_lines(source, None)  # type: ignore[arg-type]


# ------------------------------------------------------------------ 10.3 WHERE shows the sensor


@pytest.mark.parametrize("how", ["start", "after a fault and RESET"])
def test_where_shows_the_tools_weight_on_the_sensor(how: str) -> None:
    session = _session()
    if how != "start":
        session.execute("POINT far = 4000 0 300 -90 0 0")
        assert "fault" in session.execute("MOVE TO far")
        session.execute("RESET")
    c = session.controller
    cell = session.cell
    where = session.execute("WHERE").splitlines()
    sensor = next(line for line in where if line.startswith("sensor"))
    fy, mx, mz = (float(sensor.split()[i]) for i in (2, 5, 8))
    # Before CALIBRATE the sensor reads its offsets and the tool's weight: the tool's
    # approach axis y points down at home (roll -90), so fy = offset - m g; the centre
    # of gravity on the y axis gives no torque. Tolerance: 4 sigma of noise and one step.
    R = c.T_act[:3, :3]
    g_tool = R.T @ np.array([0.0, 0.0, -9.81])
    expected_fy = cell.sensor.offset[0] - cell.tools[1].mass_kg * g_tool[1]
    assert math.isclose(g_tool[1], 9.81, abs_tol=1e-6)
    assert abs(fy - expected_fy) < 4 * cell.sensor.noise_n + cell.sensor.resolution_n
    assert abs(mx - cell.sensor.offset[1]) < 4 * cell.sensor.noise_nm + cell.sensor.resolution_nm
    assert abs(mz - cell.sensor.offset[2]) < 4 * cell.sensor.noise_nm + cell.sensor.resolution_nm
    assert abs(fy) > 10  # not the zero the session used to show


# ------------------------------------------------------------------ 10.11 hints


@pytest.mark.parametrize(
    "word, hint",
    [
        ("EDIT", "type program lines as '<n> statement'"),
        ("TYPE", "LIST lists the program"),
        ("CONT", "PROCEED goes on with a stopped program (after a breakpoint, STEP or Ctrl-C); RUN starts it again"),
        ("RETRY", "PROCEED runs a statement stopped by Ctrl-C again from its beginning, and goes on"),
        ("SSTEP", "STEP runs the next program line"),
        ("LISTT", "did you mean the monitor commands LIST or LISTR?"),
        ("MOVEE TO 1", "did you mean the statements MOVE or MOVES?"),
        ("ZORK", "HELP lists the statements and the monitor commands"),
    ],
)
def test_unknown_words_get_near_words_and_commands_apart(word: str, hint: str) -> None:
    out = _session().execute(word)
    first = word.split()[0]
    assert out.startswith(f"<input>:1:1: error: '{first}' is not a statement or a monitor command\n")
    assert f"note: {hint}" in out
    assert "name = expr" not in out and "POINT" not in out


def test_assignment_to_a_new_variable_is_still_a_statement() -> None:
    assert _session().execute("cont = 3") == "CONT = 3"  # a word of another monitor, not of this one


# ------------------------------------------------------------------ fuzz: the piped session never dies

_ODD = st.sampled_from(
    [
        "\u00a0",
        "²",
        "³",
        "\x1c",
        "\x00",
        "\x7f",
        "\t",
        " ",
        "\u2028",
        "\ufeff",
        "é",
        "\udcff",
        "9" * 30,
        "1e999",
        "-1e308",
        "0",
        "=",
        "*",
        "(",
        ")",
        "10",
        "GOTO",
        "MOVE TO",
        "SAVE",
        "LOAD",
        "LIST",
        "JOG X",
        "HERE",
        "POINT p =",
        "FTRACK",
        "HELP",
        "NEW",
        "RESET",
    ]
)
_LINE = st.lists(st.one_of(_ODD, st.text(max_size=6)), max_size=6).map(" ".join)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(lines=st.lists(_LINE, max_size=6))
def test_fuzz_random_lines_never_end_a_piped_session(lines: list[str], tmp_path: Path) -> None:
    safe = [
        line.replace("\n", " ").replace("\r", " ")
        for line in lines
        if not line.strip().upper().startswith(("EXIT", "RUN"))
    ]
    session = TeachSession()
    printed: list[str] = []
    run_lines(session, ["10 HOME", *safe, "LIST"], printed.append)
    text = "\n".join(printed)
    assert "internal error" not in text and "a defect of rrl" not in text and "Traceback" not in text
    assert session.finished
    listing = text.rsplit("rrl> LIST", 1)[1]
    assert "HOME" in listing or "10" in listing or "the program is empty" in listing


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(lines=st.lists(_LINE, min_size=1, max_size=3))
def test_fuzz_random_lines_never_end_the_terminal_session(lines: list[str]) -> None:
    # Lines as typed text: control characters are keys with bindings of their own
    # (Ctrl-R searches the history, Tab completes) and are tested apart.
    typed = [
        "".join(c if c.isprintable() else " " for c in line)
        for line in lines
        if not line.strip().upper().startswith(("EXIT", "RUN", "NEW", "LOAD"))
    ]
    typed = [t.encode("utf-8", errors="replace").decode("utf-8") for t in typed]
    typed = [t for t in typed if not t.strip(" \t").isdigit()]  # a lone number deletes its line: line 10 is checked
    session = _session()
    session.execute("10 HOME")
    printed = _type_into_terminal(session, "".join(t + "\r" for t in typed) + "EXIT\ry\r")
    text = "\n".join(printed)
    assert "internal error" not in text and "a defect of rrl" not in text
    assert session.finished and 10 in session.buffer


def test_a_defect_at_start_up_or_at_the_end_does_not_lose_the_session(monkeypatch: pytest.MonkeyPatch) -> None:
    session = TeachSession()
    monkeypatch.setattr(session, "_offer_journal", lambda out: {}["x"])
    banner = session.start()
    assert "a defect of rrl stopped the start-up (KeyError" in banner and "Traceback" not in banner
    session.execute("10 HOME")
    assert session.buffer == {10: "HOME"}
    monkeypatch.setattr(session, "unsaved_description", lambda: [][1])
    out = session.end_of_input()
    assert (
        "a defect of rrl stopped the quit (IndexError); the session ends; a copy of the program is in "
        "untitled.rescue.rrl" in out
    )
    assert session.finished and Path("untitled.rescue.rrl").read_text() == "10 HOME\n"
