"""Guarded motions (UNTIL FORCE) and FORCE(d): the language's words and the physics.

The physics: a tool driven at speed v into a flat surface of stiffness k stops with a
force bounded by what the chain can know (docs/controller.md, "Guarded stops"): the
reading lags the true force by the anti-alias filter's time constant 1/a (a ramp
through a first-order filter) and by at most one 10 ms sample; the robot, 20 ms of
set-point pipeline behind its command and a little servo lag, goes on; then the set
point decelerates along the trajectory's end ramp over v RAMP_S / 2. With the sensor's
noise (sigma) and A/D step (q):

    threshold - 4 sigma - q  <=  F_end  <=  threshold + 4 sigma + q + k v (1/a + t_delay + RAMP_S / 2)

t_delay = 10 ms sample + 20 ms pipeline + 10 ms for the servo's lag.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

import rrl
from rrl.cell import load_cell
from rrl.cli import main
from rrl.control.force import DIRECTIONS
from rrl.errors import RobotFault, Source, SourceError
from rrl.lang import check_in_cell, parse
from rrl.lang.checker import check
from rrl.lang.parser import FORCE_DIRECTIONS, parse_line
from rrl.sim.controller import Controller
from rrl.sim.interpreter import Interpreter
from rrl.sim.trajectory import RAMP_S

T_DELAY_S = 0.01 + 0.02 + 0.01  # sample, set-point pipeline, servo lag (module docstring)

SEARCH = """MAXSP = 100 30
TCP 1 = 0 350 0 0 0 0
POINT above = 450 0 {above} -90 0 0
POINT deep = 450 0 240 -90 0 0
MOVE TO above
CALIBRATE FS
SPEED = {speed}
{motion} UNTIL FORCE Y > {threshold}
PRINT "then", FORCE(Y)
DELAY 0.5
"""


def _stopped(trace: list[str]) -> tuple[float, float]:
    """(reading, time) of the first '-> stopped:' note of a trace."""
    for row in trace:
        m = re.search(r"-> stopped: FORCE \w+ (-?[0-9.]+) N\w* \S+ \S+ at ([0-9.]+) s", row)
        if m:
            return float(m.group(1)), float(m.group(2))
    raise AssertionError("no stop in the trace:\n" + "\n".join(trace))


def _bound(threshold: float, k_n_per_mm: float, v_mm_s: float, cell: rrl.cell.Cell) -> tuple[float, float]:
    sensor = cell.sensor
    noise = 4 * sensor.noise_n + sensor.resolution_n
    lag_s = 1.0 / sensor.filter_pole_rad_s + T_DELAY_S + RAMP_S / 2
    return threshold - noise, threshold + noise + k_n_per_mm * v_mm_s * lag_s


# ---------------------------------------------------------------- the language


def test_directions_are_those_of_fsel() -> None:
    assert tuple(d.upper() for d in DIRECTIONS) == FORCE_DIRECTIONS


def test_until_force_on_every_motion_and_ftrack() -> None:
    for text in (
        "MOVE TO p UNTIL FORCE Y > 10",
        "MOVES TO p until force yaw <= -0.5",
        "APPRO TO p FOR 0 -10 0 UNTIL FORCE ROLL >= (a * 2)",
        "DEPART FOR 0 -20 0 UNTIL FORCE Y < 1",
        "FTRACK 0 50 0 0 0 0 UNTIL FORCE PITCH > 0.2",
    ):
        line = parse_line(text)
        assert line is not None
        until = line.statement.until  # type: ignore[union-attr]
        assert until is not None and until.op in (">", "<", ">=", "<=")
        assert line.statement.span.end_column == len(text) + 1  # the statement takes in its guard


def test_force_and_directions_stay_names() -> None:
    """FORCE is not reserved: programs name variables force, x, yaw (programs/faults/program.rrl)."""
    for text in ("force = 70", "x = 1", "yaw = force * 2", "IF force > 3 THEN GOTO 10", "PRINT force, y"):
        assert parse_line(text) is not None
    negated = parse_line("x = -FORCE(Y)")
    assert negated is not None and "Negate(operand=ForceReading(direction=1" in repr(negated)
    both = parse_line("force = FORCE(Y) + FORCE(pitch)")
    assert both is not None and "ForceReading(direction=1" in repr(both) and "ForceReading(direction=4" in repr(both)


def test_a_function_is_written_without_a_blank_before_its_parenthesis() -> None:
    """One rule for FORCE(d) and DX(p)...: the name directly before '(' (``FOR dx (dy) 0`` is three values)."""
    for text, hint in (("x = FORCE (Y)", "write FORCE(Y), not FORCE (Y)"), ("x = DZ (p)", "write DZ(p), not DZ (p)")):
        with pytest.raises(SourceError) as caught:
            parse_line(text)
        (d,) = [d for d in caught.value.diagnostics() if d.severity == "error"]
        assert d.message == "unexpected '(': a function is written without a blank before '('"
        assert d.hint == hint and d.span.column == text.index("(") + 1


@pytest.mark.parametrize(
    ("text", "words", "column"),
    [
        ("MOVES TO p UNTIL FORCE Q > 1", ["'Q' is not a force direction", "X, Y, Z, ROLL, PITCH or YAW"], 24),
        ("MOVES TO p UNTIL FORCE Y = 1", ["cannot wait for '='", "noisy"], 26),
        ("MOVES TO p UNTIL FORCE Y <> 1", ["cannot wait for '<>'"], 26),
        ("MOVES TO p UNTIL PUSH Y > 1", ["unknown condition 'PUSH'"], 18),
        ("MOVES TO p UNTIL SIG 3", ["UNTIL SIG ends an FTRACK only"], 18),
        ("MOVES TO p UNTIL", ["UNTIL needs a condition: UNTIL FORCE d op v"], 17),
        ("MOVES TO p UNTIL FORCE", ["needs a direction"], 23),
        ("MOVES TO p UNTIL FORCE Y", ["needs a comparison"], 25),
        ("MOVES TO p UNTIL FORCE Y > 1 UNTIL FORCE Y > 2", ["one UNTIL condition per statement"], 30),
        ("x = FORCE(q)", ["'q' is not a force direction"], 11),
        ("x = FORCE(1)", ["FORCE( ) takes a direction"], 11),
        ("x = forse(Y)", ["unknown function 'forse'"], 5),
    ],
)
def test_parser_refuses_with_its_words(text: str, words: list[str], column: int) -> None:
    with pytest.raises(SourceError) as info:
        parse_line(text)
    (diagnostic,) = info.value.diagnostics()
    for word in words:
        assert word in diagnostic.message
    assert diagnostic.span is not None and diagnostic.span.column == column


def _check(text: str, **cell: object) -> list[str]:
    program = parse(Source("t.rrl", text))
    return [f"{d.severity}: {d.message} @{d.span.column if d.span else 0}" for d in
            check_in_cell(program, load_cell(None, dict(cell)))]  # fmt: skip


def test_check_direction_no_channel_measures() -> None:
    found = _check("CALIBRATE FS\nMOVES TO 1 UNTIL FORCE X > 10\nPRINT FORCE(ROLL)\n")
    assert found == [
        "error: FORCE X: no channel of the sensor measures fx; the cell's sensor measures fy mx mz @24",
        "error: FORCE ROLL: no channel of the sensor measures my; the cell's sensor measures fy mx mz @13",
    ]
    six = {"sensor.channels": ["fx", "fy", "fz", "mx", "my", "mz"], "sensor.offset": [0, 0, 0, 0, 0, 0]}
    assert _check("CALIBRATE FS\nMOVES TO 1 UNTIL FORCE X > 10\nPRINT FORCE(ROLL)\n", **six) == []


def test_check_threshold_against_the_sensor_range() -> None:
    found = _check("CALIBRATE FS\nMOVES TO 1 UNTIL FORCE Y > 300.5\nMOVES TO 1 UNTIL FORCE YAW < 20\n")
    assert len(found) == 1 and "UNTIL FORCE Y threshold 300.5 N is out of range" in found[0]
    assert _check("CALIBRATE FS\nMOVES TO 1 UNTIL FORCE Y > 300.5\n", **{"sensor.range": 500}) == []


def test_check_warns_before_calibrate_on_some_path() -> None:
    text = "a = 0\nIF a > 1 THEN GOTO 10\nCALIBRATE FS\n10 MOVES TO 1 UNTIL FORCE Y > 10\nPRINT FORCE(Y)\n"
    found = _check(text + "CALIBRATE FS\nPRINT FORCE(Y)\n")
    assert [f.split(" @")[0] for f in found] == [
        "warning: UNTIL FORCE before CALIBRATE FS on some path to this line",
        "warning: FORCE(Y) before CALIBRATE FS on some path to this line",
    ]


def test_check_without_a_cell_does_not_guess_the_channels() -> None:
    program = parse(Source("t.rrl", "CALIBRATE FS\nMOVES TO 1 UNTIL FORCE X > 10\n"))
    assert check(program, locations=("1",)) == []


# ---------------------------------------------------------------- the physics


@pytest.mark.parametrize(("k", "speed", "threshold"), [(1.0, 10, 10.0), (4.0, 20, 25.0)])
def test_moves_into_a_surface_stops_within_the_bound_and_holds(k: float, speed: int, threshold: float) -> None:
    program = SEARCH.format(above=320, speed=speed, motion="MOVES TO deep", threshold=threshold)
    result = rrl.run_text(program, overrides={"workpiece.stiffness": k})
    assert result.ok, result.faults
    reading, held_s = _stopped(result.trace)
    assert reading > threshold
    log = result.log
    t, z, force = log["t"], log["z"], log["f_contact"]
    low, high = _bound(threshold, k, speed, result.cell)
    end = force[-1]
    assert low <= end <= high, (low, end, high)
    # it stopped on the surface, not at deep (60 mm further down)
    surface_mm = 300.0
    assert surface_mm - 5 * high / k < z[-1] < surface_mm
    # and holds: the last 0.3 s of the DELAY, no motion (within 1 um per 10 ms)
    still = t >= t[-1] - 0.3
    assert np.max(np.abs(np.diff(z[still]))) < 1e-3
    assert held_s < result.robot_time_s - 0.5


def test_the_search_finds_the_surface_wherever_it_is(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """programs/guarded_press.rrl with the workpiece 15 mm lower (--set): the search
    stops on it with about the threshold, the same press depth, and the press follows."""
    root = Path(__file__).resolve().parents[1]
    monkeypatch.chdir(root)
    readings, found = [], []
    for height in (300, 285):
        pose = f"workpiece.pose=[450, 0, {height}, 0, 0, 0]"
        assert main(["run", "programs/guarded_press.rrl", "--set", pose]) == 0
        trace = capsys.readouterr().out.splitlines()
        readings.append(_stopped(trace))
        found.append(float(next(r for r in trace if "->  surface found:" in r).split()[-2]))
        assert any("->  pressed: 5" in r or "->  pressed: 6" in r for r in trace)  # 60 N pressed
    low, high = _bound(10.0, 1.0, 10.0, load_cell())
    assert all(low <= r <= high for r, _ in readings) and all(low <= f <= high for f in found)
    # 15 mm further down at 10 mm/s: the condition held 1.5 s later, within the time the
    # force (rising at k v = 10 N/s) takes to cross the noise band, and one sample
    sensor = load_cell().sensor
    jitter_s = (4 * sensor.noise_n + sensor.resolution_n) / (1.0 * 10.0) + 0.01
    assert readings[1][1] - readings[0][1] == pytest.approx(1.5, abs=jitter_s)


def test_joint_move_stops_too() -> None:
    program = SEARCH.format(above=320, speed=2, motion="MOVE TO deep", threshold=10)
    result = rrl.run_text(program)
    assert result.ok, result.faults
    reading, _ = _stopped(result.trace)
    assert 10 < reading < 12
    assert 8 < result.log["f_contact"][-1] < 20


def test_unreachable_threshold_ends_at_the_target_and_goes_on() -> None:
    program = """TCP 1 = 0 350 0 0 0 0
POINT above = 450 0 340 -90 0 0
POINT low = 450 0 310 -90 0 0
MOVE TO above
CALIBRATE FS
MOVES TO low UNTIL FORCE Y > 5
PRINT "next"
"""
    result = rrl.run_text(program)
    assert result.ok
    assert any(row.endswith("-> ended before FORCE Y > 5") for row in result.trace)
    assert result.trace[-1].endswith("->  next")
    assert result.log["z"][-1] == pytest.approx(310.0, abs=0.05)


def test_depart_until_the_force_falls_below() -> None:
    program = """MAXSP = 100 30
TCP 1 = 0 350 0 0 0 0
POINT above = 450 0 320 -90 0 0
POINT in = 450 0 270 -90 0 0
MOVE TO above
CALIBRATE FS
SPEED = 20
MOVES TO in
DEPART FOR 0 -100 0 UNTIL FORCE Y < 1
DELAY 0.3
"""
    result = rrl.run_text(program)
    assert result.ok, result.faults
    reading, held_s = _stopped(result.trace)
    assert reading < 1
    log = result.log
    at = np.searchsorted(log["t"], held_s)
    assert log["f_contact"][at - 10] > 1.0  # in contact shortly before it held
    assert log["f_contact"][-1] <= 1.0 + 4 * 0.3 + 0.5  # free, or nearly, at rest
    assert log["z"][-1] < 270 + 100 - 20  # it stopped early, not at the DEPART's end


def test_condition_that_holds_at_the_start_moves_nothing() -> None:
    program = """TCP 1 = 0 350 0 0 0 0
POINT above = 450 0 340 -90 0 0
MOVE TO above
CALIBRATE FS
DEPART FOR 0 -50 0 UNTIL FORCE Y < 5
"""
    result = rrl.run_text(program)
    assert result.ok
    _, held_s = _stopped(result.trace)
    assert result.robot_time_s == pytest.approx(held_s)
    assert result.log["z"][-1] == pytest.approx(340.0, abs=0.01)


def test_ftrack_until_force_ramps_down_under_force_control() -> None:
    """An FTRACK moving along x, force-controlled in y, ends on a force; its x speed
    ramps down over RAMP_S while the force loop goes on."""
    program = """MAXSP = 500 30
SPEED = 40
TCP 1 = 0 350 0 0 0 0
APPRO TO 1 FOR 0 -10 0
CALIBRATE FS
FSEL 0 1 0 0 0 0
FTRACK 10 30 0 0 0 0 UNTIL FORCE Y > 25
"""
    result = rrl.run_text(program)
    assert result.ok, result.faults
    reading, held_s = _stopped(result.trace)
    assert reading > 25
    assert result.robot_time_s - held_s == pytest.approx(RAMP_S, abs=0.015)
    assert result.ftracks and result.ftracks[0].end_s == pytest.approx(result.robot_time_s)
    assert result.log["f_contact"][-1] > 20  # still pressing under control at its end


def test_ftrack_until_force_that_never_holds_times_out() -> None:
    program = """TCP 1 = 0 350 0 0 0 0
APPRO TO 1 FOR 0 -10 0
CALIBRATE FS
FSEL 0 1 0 0 0 0
FTRACK 0 20 0 0 0 0 UNTIL FORCE Y > 40
"""
    result = rrl.run_text(program, overrides={"limits.ftrack_timeout": 2})
    assert not result.ok and result.faults[0].code == "E_TIMEOUT"
    assert "FORCE Y > 40 never held" in result.faults[0].message


def test_the_stop_decelerates_along_the_trajectory_ramp() -> None:
    """The commanded path: after the condition holds it travels v RAMP_S / 2 more and
    decelerates at most pi v / (2 RAMP_S), the trajectory's own end ramp at speed v."""
    cell = load_cell()
    controller = Controller(cell)
    interpreter = Interpreter(controller)
    commanded: list[tuple[float, float]] = []
    controller.watch(lambda c: commanded.append((c.time_s, float(c.T_cmd[2, 3]))))
    program = parse(Source("t.rrl", SEARCH.format(above=320, speed=20, motion="MOVES TO deep", threshold=10)))
    interpreter.run_program(program)
    _, held_s = _stopped(interpreter.trace)
    t = np.array([a for a, _ in commanded])
    z = np.array([b for _, b in commanded]) * 1e3  # mm
    v = 20.0  # mm/s: SPEED 20 of MAXSP 100
    before = int(np.searchsorted(t, held_s - 1e-9)) - 1  # the last set point before the stop
    assert -np.diff(z[before - 1 : before + 1])[0] / 0.01 == pytest.approx(v, rel=1e-6)  # it cruised
    travel = z[before] - z[-1]
    assert travel == pytest.approx(v * RAMP_S / 2, rel=1e-6)
    acceleration = np.diff(z[before - 1 :], 2) / 0.01**2
    assert np.max(np.abs(acceleration)) <= math.pi * v / (2 * RAMP_S) * 1.001


def test_force_of_a_direction_no_channel_measures_is_a_fault_at_its_word() -> None:
    """rrl check refuses it; a program run without the check faults at the word."""
    controller = Controller(load_cell())
    interpreter = Interpreter(controller)
    with pytest.raises(RobotFault) as info:
        interpreter.run_program(parse(Source("t.rrl", "CALIBRATE FS\nx = 1 + FORCE(X)\n")))
    assert info.value.code == "E_PROGRAM" and "no channel of the sensor measures fx" in info.value.message
    assert info.value.span is not None and (info.value.span.line, info.value.span.column) == (2, 15)


def test_threshold_from_a_variable_is_checked_when_it_runs() -> None:
    result = rrl.run_text("CALIBRATE FS\nf = 100 * 4\nDEPART FOR 0 -10 0 UNTIL FORCE Y > f\n")
    assert not result.ok and result.faults[0].code == "E_PROGRAM"
    assert "UNTIL FORCE Y threshold 400 N is out of range" in result.faults[0].message


def test_force_reading_is_the_calibrated_channel_without_fsel_sign() -> None:
    """FORCE(Y) is channel 1 (fy) as the force loop sees it: the raw sample before
    CALIBRATE FS (offset and the tool's weight in it), calibrated after it (also in the
    period CALIBRATE FS ends), and FSEL's sign does not flip it."""
    controller = Controller(load_cell())
    interpreter = Interpreter(controller)
    reading = parse_line("x = FORCE(Y)")
    assert reading is not None

    def force_y() -> float:
        interpreter.execute(reading.statement)
        return interpreter.state.variables["X"]

    assert force_y() == float(controller.raw[0])
    assert abs(force_y()) > 10  # the 2 kg tool hangs on the sensor at home
    calibrate = parse_line("CALIBRATE FS")
    assert calibrate is not None
    interpreter.execute(calibrate.statement)
    calibrated = force_y()
    assert abs(calibrated) <= 4 * 0.3 + 0.5  # noise and one A/D step
    fsel = parse_line("FSEL 0 -1 0 0 0 0")
    assert fsel is not None
    interpreter.execute(fsel.statement)
    assert force_y() == calibrated


def test_the_trace_of_docs_language_md_is_the_golden_trace() -> None:
    """The example of docs/language.md's UNTIL FORCE section is programs/guarded_press's trace."""
    root = Path(__file__).resolve().parents[1]
    section = (root / "docs/language.md").read_text(encoding="utf-8").split("### UNTIL FORCE", 1)[1]
    example = section.split("\n### ", 1)[0].split("run as", 1)[1]
    shown = [row[4:] for row in example.splitlines() if row.startswith("    ")]
    golden = (root / "programs/guarded_press.run.out").read_text(encoding="utf-8").splitlines()
    rows = [row for row in shown if row.strip() != "..."]
    assert len(rows) == 4 and all(row in golden for row in rows)


def test_the_teach_session_shows_how_the_guard_ended() -> None:
    from rrl.repl.session import TeachSession

    session = TeachSession()
    session.start()
    for line in ("MAXSP = 100 30", "POINT above = 450 0 320 -90 0 0", "POINT deep = 450 0 240 -90 0 0"):
        session.execute(line)
    session.execute("MOVE TO above")
    session.execute("CALIBRATE FS")
    session.execute("SPEED = 10")
    out = session.execute("MOVES TO deep UNTIL FORCE Y > 10").splitlines()
    assert re.fullmatch(r"-> stopped: FORCE Y 1\d\.\d\d N > 10 at \d+\.\d{3} s", out[-2]), out
    assert out[-1].startswith("at ")
    assert session.execute("MOVES TO above UNTIL FORCE Y > 100").splitlines()[-2] == "-> ended before FORCE Y > 100"
    assert re.fullmatch(r"-?\d+(\.\d+)?", session.execute("PRINT FORCE(Y)").strip())


def test_appro_and_depart_take_their_offset_and_the_threshold_apart() -> None:
    """APPRO's target is its offset only (the threshold is the statement's last value):
    an APPRO 20 mm into the surface stops on it; one 20 mm short ends 20 mm short."""
    program = """MAXSP = 100 30
SPEED = 20
TCP 1 = 0 350 0 0 0 0
APPRO TO 1 FOR 0 -20 0
CALIBRATE FS
APPRO TO 1 FOR 0 -20 0 UNTIL FORCE Y > 5
APPRO TO 1 FOR 0 20 0 0 0 0 UNTIL FORCE Y > 5
"""
    result = rrl.run_text(program)
    assert result.ok, result.faults
    notes = [row for row in result.trace if "->" in row]
    assert notes[0].endswith("-> ended before FORCE Y > 5") and "-> stopped: FORCE Y" in notes[1]
    assert 300.0 - 10.0 < result.log["z"][-1] < 300.0  # on the surface, not 20 mm into it


def test_a_condition_that_holds_only_in_the_end_ramp_lets_the_move_reach_its_target() -> None:
    """Into a 1 N/mm surface 5 mm below it at 10 mm/s: the move's end ramp covers its last
    v * RAMP_S / 2 = 1.25 mm (3.75 to 5 N of contact). A 4.5 N guard holds there: the move
    finishes at its target and the trace says so; a 2 N guard holds before the ramp and
    stops it short."""
    program = (
        "MAXSP = 100 30\nTCP 1 = 0 350 0 0 0 0\nPOINT above = 450 0 320 -90 0 0\n"
        "POINT deep = 450 0 295 -90 0 0\nMOVE TO above\nCALIBRATE FS\nSPEED = 10\n"
        "MOVES TO deep UNTIL FORCE Y > {threshold}\nz = DZ(HERE)\n"
    )
    ended = rrl.run_text(program.format(threshold=4.5))
    assert any("-> reached its end: FORCE Y" in line and line.endswith(", in its end ramp") for line in ended.trace)
    assert float(ended.log["z"][-1]) == pytest.approx(295.0, abs=0.01)
    stopped = rrl.run_text(program.format(threshold=2))
    assert any("-> stopped: FORCE Y" in line for line in stopped.trace)
    assert float(stopped.log["z"][-1]) > 296.0  # short of the target
