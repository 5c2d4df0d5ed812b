"""Debugging in the teach session (docs/repl.md, "Debugging"): the resumable run of the
interpreter, breakpoints, STEP, PROCEED, LISTR, a Ctrl-C stop and PROCEED.

The rule every test here leans on: a program stopped between two lines goes on as if it
had never stopped. No robot time passes at the prompt, so breaking before every line and
proceeding each time gives the uninterrupted run to the bit (log rows, forces, trace).
"""

from __future__ import annotations

import signal
from pathlib import Path

import numpy as np
import pytest

from rrl import run_text
from rrl.errors import Source
from rrl.lang import parse
from rrl.repl.session import TeachSession
from rrl.sim.controller import Controller
from rrl.sim.interpreter import Interpreter
from rrl.sim.run import load_program

# Two presses at points 30 mm apart, from a subroutine called from a counted loop: motion,
# force control, GOSUB/RETURN and variables, in 3 s of robot time.
PROGRAM = """\
10 MAXSP = 500 30
20 SPEED = 60
30 TCP 1 = 0 350 0 0 0 0
40 APPRO TO 1 FOR 0 -10 0
50 CALIBRATE FS
60 FSEL 0 1 0 0 0 0
70 n = 0
80 GOSUB 200
90 n = n + 1
100 IF n < 2 THEN GOTO 80
110 PRINT "pressed", n, "times"
120 DEPART FOR 0 -30 0
130 END
190 * the subroutine: press 20 N at n * 30 mm along the part
200 along = n * 30
210 APPRO TO 1 FOR along -10 0
220 FTRACK 0 20 0 0 0 0 UNTIL TIME 0.4
230 DEPART FOR 0 -10 0
240 RETURN
"""
STATEMENT_LINES = [int(row.split()[0]) for row in PROGRAM.splitlines() if not row.split()[1].startswith("*")]


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)  # the journal and rescue copy go to the working directory


def _session(program: str = PROGRAM) -> TeachSession:
    session = TeachSession()
    session.start()
    for row in program.splitlines():
        assert session.execute(row) == "", row
    return session


def _state(session: TeachSession) -> tuple[dict[str, np.ndarray], list[str], np.ndarray, dict[str, float]]:
    c = session.controller
    return c.log_arrays(), list(session.interpreter.trace), c.T_act.copy(), dict(session.interpreter.state.variables)


def _assert_same_run(a: TeachSession, b: TeachSession) -> None:
    log_a, trace_a, pose_a, vars_a = _state(a)
    log_b, trace_b, pose_b, vars_b = _state(b)
    assert trace_a == trace_b
    assert log_a.keys() == log_b.keys()
    for name in log_a:  # identical to the bit: no tolerance (determinism, nothing passed while stopped)
        assert np.array_equal(log_a[name], log_b[name]), name
    assert np.array_equal(pose_a, pose_b)
    assert vars_a == vars_b


# ------------------------------------------------------------------ the resumable run


def test_stepping_the_interpreter_gives_the_run_of_rrl_run() -> None:
    source = Source("press2.rrl", PROGRAM)
    whole = run_text(source)
    assert whole.ok and len(whole.ftracks) == 2
    cell = whole.cell
    interpreter = Interpreter(Controller(cell))
    interpreter.start(load_program(source, cell))
    steps = 1
    while interpreter.step():
        steps += 1
    assert steps == interpreter.state.executed  # one statement per step
    log = interpreter.c.log_arrays()
    assert interpreter.trace == whole.trace
    for name in whole.log:
        assert np.array_equal(log[name], whole.log[name]), name
    assert [f.text() for f in interpreter.ftracks] == [f.text() for f in whole.ftracks]
    assert interpreter.next_line is None and not interpreter.step()  # ended: nothing more runs


def test_run_until_stops_before_the_line_asked_and_goes_on_with_the_same_state() -> None:
    program = parse(Source("t.rrl", "x = 1\n10 GOSUB 100\nx = x + 1\nEND\n100 y = x * 10\nRETURN\n"))
    interpreter = Interpreter(Controller(run_text("HOME").cell))
    interpreter.start(program)
    assert interpreter.run_until(lambda line: line.line == 6)  # before the RETURN
    assert interpreter.state.variables == {"X": 1.0, "Y": 10.0}
    assert interpreter.state.returns == [2]  # the GOSUB's return is kept while stopped
    assert interpreter.next_line is not None and interpreter.next_line.line == 6
    assert not interpreter.run_until(lambda line: False)
    assert interpreter.state.variables == {"X": 2.0, "Y": 10.0}


def test_breaking_before_every_line_and_proceeding_gives_the_uninterrupted_run() -> None:
    whole = _session()
    whole_out = whole.execute("RUN")
    assert "pressed 2 times" in whole_out
    stepped = _session()
    for n in STATEMENT_LINES:
        assert stepped.execute(f"BREAK {n}").startswith(f"breakpoint at {n}: ")
    out = stepped.execute("RUN")
    stops = 0
    c = stepped.controller
    while "robot time" not in out:
        assert "\nbreak at " in "\n" + out, out
        stops += 1
        # While stopped the robot holds: no robot time passes at the prompt, whatever is typed.
        tick, pose, q = c.tick, c.T_act.copy(), c.servos.q.copy()
        for command in ("WHERE", "LISTR", "LISTL", "BREAK", "LIST"):
            stepped.execute(command)
        assert c.tick == tick and np.array_equal(c.T_act, pose) and np.array_equal(c.servos.q, q)
        out = stepped.execute("PROCEED")
    assert stops == stepped.interpreter.state.executed  # a stop before every statement executed
    _assert_same_run(whole, stepped)
    summary = whole_out[whole_out.index("robot time") :]
    assert out[out.index("robot time") :] == summary  # robot time and the forces of both FTRACKs


def test_stepping_every_line_gives_the_uninterrupted_run() -> None:
    whole = _session()
    whole.execute("RUN")
    stepped = _session()
    out = stepped.execute("STEP")
    while "robot time" not in out:
        assert out.splitlines()[1].startswith("next "), out
        out = stepped.execute("STEP")
    _assert_same_run(whole, stepped)


# ------------------------------------------------------------------ Ctrl-C, then PROCEED

FAR = "POINT far = 450 200 350 -90 0 0"
MOVE_FAR = f"""\
10 SPEED = 10
20 {FAR}
30 MOVE TO far
40 x = 1
"""


def _press_ctrl_c_at(session: TeachSession, time_s: float) -> list[float]:
    """Ctrl-C (a real SIGINT) once the robot clock reaches ``time_s``; the times pressed."""
    pressed: list[float] = []

    def watch(c: Controller) -> None:
        if not pressed and c.time_s >= time_s - 1e-9:
            pressed.append(c.time_s)
            signal.raise_signal(signal.SIGINT)

    session.on_tick = watch  # the session's per-tick hook (a live view uses it too)
    return pressed


def test_ctrl_c_stops_a_run_and_proceed_runs_the_interrupted_motion_again() -> None:
    session = _session(MOVE_FAR)
    pressed = _press_ctrl_c_at(session, 0.5)
    out = session.execute("RUN")
    assert pressed == [0.5]
    assert "stopped (Ctrl-C) after 0.500 s at " in out
    assert out.endswith("PROCEED runs line 30 again from its beginning: MOVE TO far")
    c = session.controller
    y_stopped = c.T_act[1, 3] * 1000
    assert 5 < y_stopped < 150  # on its way to y = 200 mm, not there
    assert session.fault is None and session.stopped is not None
    assert session.execute("LISTR").startswith("no variable")  # line 40 has not run
    out = session.execute("PROCEED")
    rows = out.splitlines()
    assert rows[0].endswith("line   30  MOVE TO far")  # the motion again, from where the robot holds
    assert rows[1].endswith("line   40  x = 1") and rows[2].startswith("robot time")
    # Where the program meant to go: the actual TCP lags the set point by < 0.1 mm at the end.
    assert np.allclose(c.T_act[:3, 3] * 1000, [450, 200, 350], atol=0.1)
    assert session.execute("LISTR") == "X = 1"
    assert session.stopped is None and signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_motion_typed_while_stopped_runs_on_the_programs_clock_and_proceed_goes_on_from_there() -> None:
    session = _session(MOVE_FAR)
    session.execute("BREAK 40")
    out = session.execute("RUN")
    stopped_at = session.controller.time_s
    assert "break at 40: x = 1" in out and stopped_at > 0
    out = session.execute("JOG Z 10")  # the tool's z: along the base y here (roll -90)
    jog_end = session.controller.time_s
    assert jog_end > stopped_at and out.endswith(f"after {jog_end:.3f} s")
    out = session.execute("PROCEED")
    assert out.splitlines()[0] == f"{jog_end:9.3f} s  line   40  x = 1"
    assert f"robot time {jog_end:.3f} s" in out  # one clock from RUN to the end
    assert np.isclose(session.controller.T_act[1, 3] * 1000, 210, atol=0.1)  # the JOG's pose was kept


# ------------------------------------------------------------------ breakpoints follow the program


def test_breakpoints_follow_their_lines_and_are_cleared_by_new_and_load(tmp_path: Path) -> None:
    session = _session(MOVE_FAR)
    for n in (10, 30, 40):
        session.execute(f"BREAK {n}")
    assert session.breakpoints == {10, 30, 40}
    out = session.execute("30 * no motion now")
    assert out == "breakpoint at 30 removed: line 30 is a comment: it holds no statement"
    assert session.execute("40") == "deleted line 40\nbreakpoint at 40 removed with its line"
    assert session.execute("10 SPEED = 20") == ""  # replaced by another statement: the breakpoint stays
    assert session.breakpoints == {10}
    (tmp_path / "other.rrl").write_text("HOME\nHOME\n")
    session.execute("LOAD other.rrl")
    assert session.breakpoints == set()
    session.execute("BREAK 20")
    session.execute("NEW")
    assert session.breakpoints == set()


def test_a_stopped_run_ends_when_the_program_changes_or_is_run_again_and_reset_says_so() -> None:
    session = _session(MOVE_FAR)
    session.execute("BREAK 40")
    session.execute("RUN")
    assert session.stopped is not None
    out = session.execute("RUN")  # RUN while stopped starts over from the first line
    assert out.startswith("    0.000 s  line   10  SPEED = 10") and "break at 40" in out
    assert session.execute("RESET") == "RESET ended the stopped program: RUN starts it again\nno fault to clear"
    assert session.execute("PROCEED").startswith(
        "<input>:1:1: error: nothing to PROCEED: RESET ended the stopped program; RUN starts the program"
    )
    session.execute("RUN")
    assert session.execute("50 HOME") == "the program was changed: RUN starts it again"
    assert session.stopped is None


def test_listr_lists_the_variables_sorted_in_the_number_format_of_print() -> None:
    session = _session("")
    assert session.execute("LISTR") == "no variable has a value yet"
    session.execute("speed_count = 1 / 3")
    session.execute("a = -0")
    session.execute("big = 123456789")
    assert session.execute("LISTR") == "A           = 0\nBIG         = 1.23457e+08\nSPEED_COUNT = 0.333333"


def test_every_ftrack_typed_at_the_prompt_prints_its_summary() -> None:
    # The second one used to print none: its count was taken before the command emptied the list.
    session = _session("")
    session.execute("FSEL 0 1 0 0 0 0")
    for _ in range(2):
        assert session.execute("FTRACK 0 5 0 0 0 0 UNTIL TIME 0.1").startswith("FTRACK line 1: 0.000 s to 0.110 s")


def test_the_worked_example_of_docs_repl_md_is_the_golden_transcript() -> None:
    """docs/repl.md, "Debugging": its example is tests/repl/debug.out with trace lines
    left out ("..."): every other line, in order."""
    root = Path(__file__).resolve().parents[1]
    docs = (root / "docs" / "repl.md").read_text(encoding="utf-8")
    section = docs[docs.index("## Debugging") :]
    example = section[section.index("```\n") + 4 : section.index("\n```", section.index("```\n"))]
    golden = (root / "tests" / "repl" / "debug.out").read_text(encoding="utf-8").splitlines()
    at = 0
    for row in example.splitlines():
        if row.strip() == "...":
            continue
        assert row in golden[at:], row
        at = golden.index(row, at) + 1


def test_a_second_ctrl_c_ends_the_program_and_leaves_nothing_to_proceed() -> None:
    session = _session(MOVE_FAR)
    presses: list[float] = []

    def press_twice(c: Controller) -> None:  # the second press comes before the stop is done
        if len(presses) < 2 and c.time_s >= 0.5 - 1e-9:
            presses.append(c.time_s)
            signal.raise_signal(signal.SIGINT)

    session.on_tick = press_twice
    assert session.execute("RUN").endswith("interrupted")
    assert len(presses) == 2 and session.stopped is None
    assert "nothing to PROCEED: the program was interrupted; " in session.execute("PROCEED")
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
