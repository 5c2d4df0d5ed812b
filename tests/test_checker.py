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
    assert messages("SPEED = 150\n") == ["SPEED 150 is out of range: 0 < SPEED <= 100 (percent of MAXSP)"]
    assert messages("SPEED = (50 + 50)\n") == []
    assert messages("SPEED = 0\n")[0].startswith("SPEED 0 is out of range")
    assert messages("MAXSP = 1000 0\n") == ["MAXSP rotational speed 0 is out of range: it must be > 0 (deg/s)"]
    assert messages("DELAY -1\n") == ["DELAY -1 is out of range: DELAY >= 0 (seconds)"]
    assert messages("x = 1 / (1 - 1)\n") == ["division by zero"]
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
