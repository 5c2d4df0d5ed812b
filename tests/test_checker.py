"""The checker: each semantic error and warning, and the control-flow facts."""

from __future__ import annotations

from pathlib import Path

from rrl.errors import Source
from rrl.lang import check, check_file, parse

ROOT = Path(__file__).resolve().parents[1]


def diags(text: str, **kw: object) -> list[tuple[str, str, int]]:
    program = parse(Source("t.rrl", text))
    return [(d.severity, d.message, d.span.line if d.span else 0) for d in check(program, **kw)]  # type: ignore[arg-type]


def messages(text: str, **kw: object) -> list[str]:
    return [m for _, m, _ in diags(text, **kw)]


GOOD_START = "CALIBRATE FS\nFSEL 0 1 0 0 0 0\n"


def test_deburr_is_good_with_location_1_from_the_cell() -> None:
    text = (ROOT / "programs/deburr.rrl").read_text()
    assert diags(text, locations={"1"}) == []
    assert messages(text) == ["location 1 is used but never defined"]


def test_tour_is_good_with_any_cell() -> None:
    assert diags((ROOT / "programs/language_tour.rrl").read_text(), locations=(), channels=3) == []


def test_goto_no_such_label() -> None:
    assert messages("GOTO 30\n") == ["GOTO 30: no such label"]
    assert messages("10 HOME\nIF 1 = 1 THEN GOTO 10\n") == []


def test_ftrack_needs_fsel() -> None:
    assert messages("CALIBRATE FS\nFTRACK 1 2 3 4 5 6\n") == ["FTRACK needs an FSEL before it"]
    # an FSEL on only one of the paths is not enough
    text = "CALIBRATE FS\nIF 1 > 0 THEN GOTO 10\nFSEL 0 1 0 0 0 0\n10 FTRACK 1 2 3 4 5 6\n"
    assert messages(text) == ["FTRACK needs an FSEL before it"]
    # a backward GOTO to a point after the FSEL is fine
    assert messages(GOOD_START + "10 FTRACK 1 2 3 4 5 6 UNTIL TIME 1\nGOTO 10\n") == []


def test_ftrack_before_calibrate_is_a_warning() -> None:
    assert diags("FSEL 0 1 0 0 0 0\nFTRACK 1 2 3 4 5 6\n") == [("warning", "FTRACK before CALIBRATE FS", 2)]


def test_fsel_channels() -> None:
    assert messages("FSEL 0 9 0 0 0 0\n") == ["FSEL channel 9: the sensor has 3 channels"]
    assert messages("FSEL 0 -4 0 0 0 0\n", channels=6) == []
    assert messages("FSEL 0 4 0 0 0 0\n", channels=2) == ["FSEL channel 4: the sensor has 2 channels"]


def test_locations() -> None:
    assert messages("MOVE TO 7\n") == ["location 7 is used but never defined"]
    assert messages("MOVE TO 7\n", locations={"7"}) == []
    assert messages("HERE a\nMOVES TO a\nPOINT b = a\nAPPRO TO b FOR 0 0 1\n") == []
    assert messages("MOVE TO a\nHERE a\n") == ["location a is used before it is defined"]


def test_variables() -> None:
    assert messages("x = y\n") == ["variable y is used but never given a value"]
    assert messages("n = 0\n10 n = n + 1\nIF n < 3 THEN GOTO 10\n") == []
    assert messages("10 n = n + 1\nGOTO 10\n") == ["variable n is used before it is given a value"]
    # unreachable code is not checked for values
    assert messages("GOTO 10\nx = y\n10 END\n") == []


def test_ranges_and_division() -> None:
    assert messages("SPEED = 150\n") == ["SPEED 150 % is out of range: 0 < SPEED <= 100 % (percent of MAXSP)"]
    assert messages("SPEED = (50 + 50)\n") == []
    assert messages("SPEED = 0\n")[0].startswith("SPEED 0 % is out of range")
    assert messages("MAXSP = 1000 0\n") == ["MAXSP rotational speed 0 deg/s is out of range: 0 < v_rot <= 36000 deg/s"]
    assert messages("DELAY -1\n") == ["DELAY -1 s is out of range: 0 <= DELAY <= 1e+06 s"]
    assert messages("x = 1 / (1 - 1)\n") == ["division by zero: 1 / 0"]
    assert messages("x = 2\ny = x / 0\n") == ["division by zero: x / 0"]
    assert messages("SIGNAL 0\n") == ["output 0 does not exist: outputs are numbered from 1"]
    assert messages("TCP 0 = 0 0 0 0 0 0\n") == ["tool 0 does not exist: tools are numbered from 1"]


def test_sorted_by_position() -> None:
    lines = [line for _, _, line in diags("MOVE TO 9\nIF 1 > 0 THEN GOTO 5\nSPEED = 200\nx = y\n")]
    assert lines == sorted(lines) == [1, 2, 3, 4]


def test_check_file(tmp_path: Path) -> None:
    good = tmp_path / "good.rrl"
    good.write_text("HOME\n")
    source, program, found = check_file(good)
    assert program is not None and found == [] and source.name == str(good)
    bad = tmp_path / "bad.rrl"
    bad.write_text("FTRAK\n")
    _, program, found = check_file(bad)
    assert program is None and [d.message for d in found] == ["unknown statement 'FTRAK' (did you mean FTRACK?)"]


def spans(text: str, **kw: object) -> list[tuple[str, str, int, int]]:
    program = parse(Source("t.rrl", text))
    return [(d.severity, d.message, d.span.line, d.span.column) for d in check(program, **kw) if d.span]  # type: ignore[arg-type]


def test_constant_overflow_and_absurd_values_are_errors_at_their_column() -> None:
    # the NaN, computed from constants: each overflowing product at its column
    assert spans("x = (1e308 * 10) - (1e308 * 10)\n") == [
        ("error", "arithmetic overflow: 1e+308 * 10 exceeds the largest number, 1.8e+308", 1, 6),
        ("error", "arithmetic overflow: 1e+308 * 10 exceeds the largest number, 1.8e+308", 1, 21),
    ]
    assert spans("POINT 2 = 450 (1e200 * 1e200) 300 0 0 0\n")[0][1].startswith("arithmetic overflow: 1e+200 * 1e+200")
    assert spans("POINT 2 = 450 1e300 300 -90 0 0\n") == [
        (
            "error",
            "POINT y 1e+300 mm is out of range: it must lie between -100000 and 100000 mm "
            "(beyond it is absurd: over a hundred times the arm's reach)",
            1,
            15,
        )
    ]
    assert spans("DEPART FOR 0 0 0 0 0 1e5\n") == [
        (
            "error",
            "DEPART offset dyaw 100000 deg is out of range: it must lie between -3600 and 3600 deg "
            "(beyond it is absurd: ten turns)",
            1,
            22,
        )
    ]
    assert messages("MAXSP = 1e9 40\n") == [
        "MAXSP translational speed 1e+09 mm/s is out of range: 0 < v_lin <= 100000 mm/s "
        "(beyond it is absurd: far above what the joints can do)"
    ]
    assert messages("DELAY 1e300\n") == [
        "DELAY 1e+300 s is out of range: 0 <= DELAY <= 1e+06 s (beyond it is absurd: eleven days)"
    ]
    # a value the checker cannot evaluate is left to the run
    assert messages("x = 1e300\nPOINT 2 = 450 x 300 -90 0 0\n") == []


SPEEDS = "CALIBRATE FS\nMAXSP = 1000 40\nFSEL 0 1 0 0 0 0\n"


def test_ftrack_speeds_are_checked_against_the_maxsp_in_force() -> None:
    assert spans(SPEEDS + "FTRACK 2000 30 0 0 0 0 UNTIL TIME 1\n") == [
        (
            "error",
            "FTRACK speed along x 2000 mm/s is out of range: it must lie between -1000 and 1000 mm/s "
            "(the MAXSP translational speed in force here)",
            4,
            8,
        )
    ]
    assert messages(SPEEDS + "FTRACK -1000 30 0 0 0 50 UNTIL TIME 1\n") == [
        "FTRACK speed about yaw 50 deg/s is out of range: it must lie between -40 and 40 deg/s "
        "(the MAXSP rotational speed in force here)"
    ]
    # before any MAXSP the controller's start-up speeds, 250 mm/s and 45 deg/s, are in force
    assert messages("CALIBRATE FS\nFSEL 0 0 0 0 0 0\nFTRACK 300 0 0 0 0 0 UNTIL TIME 1\n") == [
        "FTRACK speed along x 300 mm/s is out of range: it must lie between -250 and 250 mm/s "
        "(the MAXSP translational speed in force here)"
    ]
    # a speed within the MAXSP of every path is fine; a force direction is not a speed
    assert messages(SPEEDS + "FTRACK 1000 250 0 0 0 0 UNTIL TIME 1\n") == []


def test_ftrack_speed_under_different_maxsp_on_different_paths() -> None:
    two_paths = "CALIBRATE FS\nFSEL 0 1 0 0 0 0\nMAXSP = 1000 40\nIF 1 > 0 THEN GOTO 10\nMAXSP = 100 40\n"
    # above the MAXSP of one path only: a warning; above both: an error, naming the larger
    assert diags(two_paths + "10 FTRACK 500 30 0 0 0 0 UNTIL TIME 1\n") == [
        (
            "warning",
            "FTRACK speed along x 500 mm/s is out of range: it must lie between -100 and 100 mm/s "
            "(the MAXSP translational speed in force here) on some paths to this line",
            6,
        )
    ]
    assert messages(two_paths + "10 FTRACK 5000 30 0 0 0 0 UNTIL TIME 1\n") == [
        "FTRACK speed along x 5000 mm/s is out of range: it must lie between -1000 and 1000 mm/s "
        "(the MAXSP translational speed in force here)"
    ]
    # a MAXSP the checker cannot evaluate on some path: the run checks it
    computed = "CALIBRATE FS\nFSEL 0 1 0 0 0 0\nv = 10\nIF 1 > 0 THEN GOTO 10\nMAXSP = v 40\n"
    # (the path around it keeps the start-up 250 mm/s: above that, a warning)
    assert messages(computed + "10 FTRACK 5000 30 0 0 0 0 UNTIL TIME 1\n") == [
        "FTRACK speed along x 5000 mm/s is out of range: it must lie between -250 and 250 mm/s "
        "(the MAXSP translational speed in force here) on some paths to this line"
    ]
    assert messages("CALIBRATE FS\nFSEL 0 1 0 0 0 0\nv = 10\nMAXSP = v 40\nFTRACK 5000 30 0 0 0 0 UNTIL TIME 1\n") == []
    # an FSEL that makes the direction force-controlled on one path: a force there
    fsel_paths = "CALIBRATE FS\nFSEL 1 1 0 0 0 0\nIF 1 > 0 THEN GOTO 10\nFSEL 0 1 0 0 0 0\n"
    assert [s for s, _, _ in diags(fsel_paths + "10 FTRACK 280 30 0 0 0 0 UNTIL TIME 1\n") if s == "error"] == []


def test_ftrack_forces_are_checked_against_the_sensor_range_when_the_cell_is_known() -> None:
    text = GOOD_START + "FTRACK 0 1e300 0 0 0 0 UNTIL TIME 1\n"
    assert messages(text, sensor_range=(300.0, 20.0)) == [
        "FTRACK force along y 1e+300 N is out of range: it must lie between -300 and 300 N "
        "(the force sensor's range, cell key sensor.range)"
    ]
    assert messages(GOOD_START + "FTRACK 0 280 0 0 0 0 UNTIL TIME 1\n", sensor_range=(300.0, 20.0)) == []
    assert messages(text) == []  # no cell given: the run checks it against its cell


def test_tools_must_approach_along_tool_y_for_now() -> None:
    # the z-axis tool: TCP along flange z with tool y sideways, force along z
    found = check(parse(Source("t.rrl", "TCP 1 = 0 0 350 0 0 0\nFSEL 0 0 1 0 0 0\n")))
    assert [(d.severity, d.span.line, d.span.column) for d in found if d.span] == [
        ("warning", 1, 9),
        ("warning", 2, 10),
    ]
    tcp, fsel = found
    assert tcp.message == (
        "tool 1 cannot press on the work: it presses along tool +y (tools.1.approach), and this TCP's +y points "
        "along flange +y while the tool reaches along flange +z"
    )
    assert tcp.hint is not None and tcp.hint.endswith(
        ': TCP 1 = 0 0 350 90 0 0, or make tool z its approach axis: tools.1.approach = "z" in the cell'
    )
    assert fsel.message == "FSEL force control along z cannot work: tool 1 presses along tool +y only"
    assert fsel.hint is not None and "FSEL 0 1 0 0 2 3" in fsel.hint
    # what works: tool y turned onto the tool's direction, force along y
    assert messages("TCP 1 = 0 0 350 90 0 0\nTCP 2 = 0 350 0 0 0 0\nTCP 3 = -200 0 0 0 0 90\nFSEL 0 1 0 0 2 3\n") == []
    assert messages("TCP 1 = 0 0 0 0 0 0\n") == []  # a tool at the flange has no direction of its own
    assert messages("FSEL 0 1 0 1 0 0\n")[-1] == (
        "FSEL torque control about roll (tool y) cannot work: tool 1 presses along tool +y only"
    )
    assert "along flange -y" in messages("TCP 1 = 0 -350 0 0 0 0\n")[0]
