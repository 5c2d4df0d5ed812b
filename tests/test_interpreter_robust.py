"""The interpreter on bad values and endless programs: every value a statement uses is
checked where it is used (a fault E_PROGRAM at the argument, naming the value), a loop
that never lets the robot time advance stops at once, the trace stays bounded; and a
fuzz family of random programs that ends in a result or a located error, never in
another exception, NaN in the log or chatter on stdout."""

from __future__ import annotations

import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rrl.errors import RobotFault, SourceError, render
from rrl.sim import interpreter
from rrl.sim.run import RunResult, run


def fault_of(text: str) -> RobotFault:
    result = run(text)
    assert len(result.faults) == 1, result.trace
    return result.faults[0]


def rendered(text: str) -> str:
    return render(fault_of(text))


# ---------------------------------------------------------------- arithmetic


def test_overflow_from_finite_operands_is_a_fault_at_the_operation() -> None:
    # the NaN: inf - inf; with a variable the checker cannot fold it
    text = "a = 1e308\nx = (a * 10) - (a * 10)\nTCP 1 = 0 x 0 0 0 0\nHOME\n"
    fault = fault_of(text)
    assert fault.code == "E_PROGRAM"
    assert fault.message == "arithmetic overflow: 1e+308 * 10 exceeds the largest number, 1.8e+308"
    assert fault.span is not None and (fault.span.line, fault.span.column) == (2, 6)
    assert "<input>:2:6: fault E_PROGRAM" in render(fault)


def test_division_by_a_computed_zero_names_the_dividend() -> None:
    fault = fault_of("z = 0\nx = 7 / z\n")
    assert (fault.code, fault.message) == ("E_PROGRAM", "division by zero: 7 / 0")
    assert fault.span is not None and (fault.span.line, fault.span.column) == (2, 5)


# ---------------------------------------------------------------- statement values


@pytest.mark.parametrize(
    ("program", "message", "column"),
    [
        ("t = 0 - 1\nDELAY t\n", "DELAY -1 s is out of range: 0 <= DELAY <= 1e+06 s", 7),
        (
            "t = 1e300\nDELAY t\n",
            "DELAY 1e+300 s is out of range: 0 <= DELAY <= 1e+06 s (beyond it is absurd: eleven days)",
            7,
        ),
        ("v = 0\nMAXSP = 100 v\n", "MAXSP rotational speed 0 deg/s is out of range: 0 < v_rot <= 36000 deg/s", 13),
        ("p = 0 - 5\nSPEED = p\n", "SPEED -5 % is out of range: 0 < SPEED <= 100 % (percent of MAXSP)", 9),
        (
            "x = 1e300\nPOINT 2 = x 0 300 -90 0 0\n",
            "POINT x 1e+300 mm is out of range: it must lie between -100000 and 100000 mm "
            "(beyond it is absurd: over a hundred times the arm's reach)",
            11,
        ),
        (
            "d = 1e9\nAPPRO TO 1 FOR 0 d 0\n",
            "APPRO offset dy 1e+09 mm is out of range: it must lie between -100000 and 100000 mm "
            "(beyond it is absurd: over a hundred times the arm's reach)",
            18,
        ),
        (
            "a = 5000\nTCP 1 = 0 350 0 a 0 0\n",
            "TCP roll 5000 deg is out of range: it must lie between -3600 and 3600 deg "
            "(beyond it is absurd: ten turns)",
            17,
        ),
        (
            "t = 0 - 1\nFSEL 0 1 0 0 0 0\nFTRACK 0 10 0 0 0 0 UNTIL TIME t\n",
            "UNTIL TIME -1 s is out of range: 0 < UNTIL TIME <= 1e+06 s",
            32,
        ),
        (
            "f = 1e300\nFSEL 0 1 0 0 0 0\nFTRACK 0 f 0 0 0 0 UNTIL TIME 1\n",
            "FTRACK force along y 1e+300 N is out of range: it must lie between -300 and 300 N "
            "(the force sensor's range, cell key sensor.range)",
            10,
        ),
        (
            "m = 30\nFSEL 0 1 0 0 2 0\nFTRACK 0 10 0 0 m 0 UNTIL TIME 1\n",
            "FTRACK torque about pitch 30 Nm is out of range: it must lie between -20 and 20 Nm "
            "(the force sensor's range, cell key sensor.range_torque)",
            17,
        ),
        (
            "v = 2000\nMAXSP = 1000 40\nFSEL 0 1 0 0 0 0\nFTRACK v 30 0 0 0 0 UNTIL TIME 1\n",
            "FTRACK speed along x 2000 mm/s is out of range: it must lie between -1000 and 1000 mm/s "
            "(the MAXSP translational speed in force here)",
            8,
        ),
        (
            "w = 60\nFSEL 0 0 0 0 0 0\nFTRACK 0 0 0 w 0 0 UNTIL TIME 1\n",
            "FTRACK speed about roll 60 deg/s is out of range: it must lie between -45 and 45 deg/s "
            "(the MAXSP rotational speed in force here)",
            14,
        ),
    ],
)
def test_a_computed_value_out_of_range_is_a_fault_at_its_argument(program: str, message: str, column: int) -> None:
    fault = fault_of(program)
    assert (fault.code, fault.message) == ("E_PROGRAM", message)
    line = program.count("\n")
    assert fault.span is not None and (fault.span.line, fault.span.column) == (line, column)


def test_a_computed_value_in_range_runs() -> None:
    result = run("v = 40\nMAXSP = 1000 v\nw = 40\nFSEL 0 0 0 0 0 0\nFTRACK 0 0 0 w 0 0 UNTIL TIME 0.1\n")
    assert result.ok and result.robot_time_s >= 0.1 - 1e-9  # the FTRACK ran its time


def test_the_teach_sessions_single_statements_are_checked_too() -> None:
    from rrl.cell import load_cell
    from rrl.errors import Source
    from rrl.lang.parser import parse
    from rrl.sim.controller import Controller

    program = parse(Source("<teach>", "DELAY t\n"))
    interp = interpreter.Interpreter(Controller(load_cell(None)))
    interp.state.variables["T"] = -2.0
    with pytest.raises(RobotFault, match=r"DELAY -2 s is out of range"):
        interp.execute(program.lines[0].statement)


def test_the_checkers_start_up_maxsp_and_sensor_range_are_the_controllers() -> None:
    # rrl.lang.values states them for the checker; the controller and the built-in cell
    # are where they come from
    from rrl.cell import load_cell
    from rrl.lang import values
    from rrl.sim.controller import Controller

    cell = load_cell(None)
    c = Controller(cell)
    assert (c.max_speed_mm_s, c.max_speed_deg_s) == values.DEFAULT_MAXSP
    assert (cell.sensor.range_n, cell.sensor.range_nm) == values.DEFAULT_SENSOR_RANGE


def test_the_teach_sessions_run_checks_constant_forces_against_its_cell(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from rrl.repl.session import TeachSession

    monkeypatch.chdir(tmp_path)
    session = TeachSession()
    session.start()
    session.execute("10 FSEL 0 1 0 0 0 0")
    session.execute("20 FTRACK 0 400 0 0 0 0 UNTIL TIME 1")
    out = session.execute("RUN")
    assert "error: FTRACK force along y 400 N is out of range: it must lie between -300 and 300 N" in out
    assert "not run: the program has errors" in out
    assert session.controller.time_s == 0.0


# ---------------------------------------------------------------- endless programs


def test_a_loop_that_never_lets_time_advance_stops_at_once_at_its_line() -> None:
    start = time.perf_counter()
    result = run("x = 0\n10 x = x + 1\nIF x > 0 THEN GOTO 10\n")
    wall = time.perf_counter() - start
    assert wall < 5.0
    (fault,) = result.faults
    assert fault.code == "E_TIMEOUT"
    assert fault.message == (
        "10000 statements ran without the robot time advancing (lines 2 to 3): the main CPU runs at most "
        "10000 between two 10 ms periods; a loop needs a motion or a DELAY > 0"
    )
    assert fault.span is not None and fault.span.line == 3  # the statement that would have been one too many
    assert result.robot_time_s == 0.0
    assert len(result.trace) == interpreter.STATEMENTS_PER_PERIOD  # x = 0, then the loop


def test_the_budget_is_per_period_a_loop_that_moves_is_not_stopped_by_it(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(interpreter, "STATEMENTS_PER_PERIOD", 50)
    # 3 statements per pass and a DELAY: six times the budget in total, never 50 in a row
    result = run("n = 0\n10 n = n + 1\nDELAY 0.01\nIF n < 100 THEN GOTO 10\n")
    assert result.ok
    assert result.robot_time_s == pytest.approx(1.0, abs=1e-9)  # 100 DELAYs of 10 ms: the robot time is theirs
    # without the DELAY the same loop is stopped by the 51st statement
    (fault,) = run("n = 0\n10 n = n + 1\nIF n < 100 THEN GOTO 10\n").faults
    assert fault.code == "E_TIMEOUT" and fault.message.startswith("50 statements ran without the robot time advancing")
    # a loop of one statement is named by its line
    (fault,) = run("HOME\n10 GOTO 10\n").faults
    assert fault.message.startswith("50 statements ran without the robot time advancing (line 2): ")
    assert fault.time_s == pytest.approx(0.01)  # HOME took one period: the budget counts from there


def test_the_trace_keeps_its_last_lines_and_says_how_many_came_before(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(interpreter, "TRACE_KEPT", 40)
    seen: list[str] = []
    result = run("n = 0\n10 n = n + 1\nIF n < 100 THEN GOTO 10\n", on_trace=seen.append)
    assert len(seen) == 1 + 2 * 100  # on_trace receives every line
    assert len(result.trace) == 41
    assert result.trace[0].split() == [
        "...",
        "161",
        "earlier",
        "lines",
        "of",
        "the",
        "trace",
        "are",
        "not",
        "kept",
        "(the",
        "last",
        "40",
        "follow)",
    ]
    assert result.trace[1:] == seen[-40:]


# ---------------------------------------------------------------- fuzz


_NUMBERS = st.one_of(
    st.integers(-400, 400).map(str),
    st.sampled_from(["0", "0.5", "-0.5", "1e308", "-1e308", "1e300", "1e-300", "100000", "1e9", "359", "-720"]),
)
_VARIABLES = st.sampled_from(["a", "b", "c"])
# the component functions of locations, computed ones too (docs/language.md, "Functions")
_COMPONENTS = st.sampled_from(
    ["DX(1)", "DZ(HERE)", "YAW(1:1)", "DY(SHIFT(1 BY a, b * 1e300, c))", "PITCH(INVERSE(1):HERE)"]
)


@st.composite
def _expression(draw: st.DrawFn, depth: int = 0) -> str:
    if depth >= 2 or draw(st.booleans()):
        return draw(st.one_of(_NUMBERS, _VARIABLES, _COMPONENTS))
    op = draw(st.sampled_from(["+", "-", "*", "/"]))
    return f"({draw(_expression(depth + 1))} {op} {draw(_expression(depth + 1))})"


def _value() -> st.SearchStrategy[str]:
    """One value in an argument list: a number, a variable or a parenthesised expression."""
    return _expression()


@st.composite
def _statement(draw: st.DrawFn) -> str:
    v = lambda: draw(_value())  # noqa: E731
    kind = draw(st.sampled_from(
        ["assign", "maxsp", "speed", "tcp", "point", "move", "appro", "depart", "fsel", "ftrack", "delay", "if", "home"]
    ))  # fmt: skip
    if kind == "assign":
        return f"{draw(_VARIABLES)} = {draw(_expression())}"
    if kind == "maxsp":
        return f"MAXSP = {v()} {v()}"
    if kind == "speed":
        return f"SPEED = {v()}"
    if kind == "tcp":
        return "TCP 1 = " + " ".join(v() for _ in range(6))
    if kind == "point":
        return "POINT 2 = " + " ".join(v() for _ in range(6))
    if kind == "move":
        moves = ["MOVE TO 1", "MOVES TO 1", "MOVE TO 2", "MOVES TO 2", "MOVE TO INVERSE(1):HERE:1", "MOVES TO HERE"]
        shift = f"SHIFT(1 BY {v()}, {v()}, {v()})"
        return draw(
            st.sampled_from([*moves, f"MOVES TO {shift}", f"POINT 2 = {shift}", f"APPRO TO {shift}:2 FOR 0 0 0"])
        )
    if kind == "appro":
        return "APPRO TO 1 FOR " + " ".join(v() for _ in range(draw(st.sampled_from([3, 6]))))
    if kind == "depart":
        return "DEPART FOR " + " ".join(v() for _ in range(3))
    if kind == "fsel":
        return "FSEL " + " ".join(draw(st.sampled_from(["0", "0", "1", "-1", "2", "3"])) for _ in range(6))
    if kind == "ftrack":
        return "FTRACK " + " ".join(v() for _ in range(6)) + f" UNTIL TIME {v()}"
    if kind == "delay":
        return f"DELAY {v()}"
    if kind == "if":
        return f"IF {draw(_expression())} < {draw(_expression())} THEN GOTO 99"
    return "HOME"


@st.composite
def _program(draw: st.DrawFn) -> str:
    lines = ["a = 1", "b = 2", "c = 3", "FSEL 0 1 0 0 0 0"]
    lines += draw(st.lists(_statement(), min_size=1, max_size=5))
    lines.append("99 END")
    return "\n".join(lines) + "\n"


class _CapturedStdout:
    """File descriptor 1 redirected to a file: catches what C libraries (LAPACK) print."""

    def __enter__(self) -> _CapturedStdout:
        sys.stdout.flush()
        self._file = tempfile.TemporaryFile()
        self._saved = os.dup(1)
        os.dup2(self._file.fileno(), 1)
        return self

    def __exit__(self, *exc: object) -> None:
        sys.stdout.flush()
        os.dup2(self._saved, 1)
        os.close(self._saved)
        self._file.seek(0)
        self.text = self._file.read().decode("utf-8", "replace")
        self._file.close()


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_program())
def test_fuzz_random_programs_end_in_a_result_or_a_located_error(text: str) -> None:
    with _CapturedStdout() as out:
        try:
            result = run(text, overrides={"limits.run_time": 5, "limits.ftrack_timeout": 2})
        except SourceError as error:
            assert render(error)
            result = None
    assert out.text == "", out.text
    if result is None:
        return
    assert isinstance(result, RunResult)
    for fault in result.faults:
        assert fault.code.startswith("E_") and "nan" not in fault.message and "inf" not in fault.message.split()
        assert fault.span is not None
    for name, column in result.log.items():
        assert np.all(np.isfinite(column)), name
    assert math.isfinite(result.robot_time_s)
