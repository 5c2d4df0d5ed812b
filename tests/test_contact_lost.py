"""FTRACK's end conditions and limits: UNTIL TIME, the run-time limit, E_CONTACT_LOST,
the speed ramps of position directions, and the one settling rule."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import rrl
from rrl.control.settling import SettlingStatistics, outside_band, settle_index
from rrl.sim.trajectory import RAMP_S

PRESS = "APPRO TO 1 FOR 0 -10 0\nCALIBRATE FS\nFSEL 0 1 0 0 0 0\n"


def _fault(result: rrl.RunResult) -> str:
    return result.faults[0].code if result.faults else ""


def test_ftrack_until_time_is_bounded_by_the_run_time_only() -> None:
    # the case, scaled down: UNTIL TIME above limits.ftrack_timeout
    result = rrl.run(PRESS + "FTRACK 0 30 0 0 0 0 UNTIL TIME 3\n", overrides={"limits.ftrack_timeout": 1.0})
    assert result.ok, result.faults
    assert result.ftracks[0].end_s - result.ftracks[0].start_s == pytest.approx(3.0, abs=0.011)
    # without a condition the FTRACK time limit still applies, with its words
    result = rrl.run(PRESS + "FTRACK 0 30 0 0 0 0\n", overrides={"limits.ftrack_timeout": 1.0})
    assert _fault(result) == "E_TIMEOUT" and "FTRACK ran 1 s (no end condition)" in str(result.faults[0])
    # and UNTIL TIME past the program's limit is the run-time fault
    result = rrl.run(PRESS + "FTRACK 0 30 0 0 0 0 UNTIL TIME 5\n", overrides={"limits.run_time": 4.0})
    assert _fault(result) == "E_TIMEOUT" and "time limit of 4 s" in str(result.faults[0])


def test_run_time_limit_holds_for_many_short_statements() -> None:
    # 300 x DELAY 0.01 = 3 s against a 1 s limit: it used to end after 3 s with exit 0
    program = "N = 0\n10 DELAY 0.01\nN = N + 1\nIF N < 300 THEN GOTO 10\n"
    result = rrl.run(program, overrides={"limits.run_time": 1.0})
    assert _fault(result) == "E_TIMEOUT" and "time limit of 1 s" in str(result.faults[0])
    assert result.robot_time_s == pytest.approx(1.0, abs=1e-9)
    # one statement ending exactly at the limit is within it
    assert rrl.run("DELAY 1\n", overrides={"limits.run_time": 1.0}).ok


def test_running_off_the_end_of_the_part_is_e_contact_lost_where_it_left() -> None:
    # programs/deburr.rrl with the FTRACK: 10 mm/s along X, no signal to stop
    program = (
        "MAXSP = 1000 40\nSPEED = 50.0\nTCP 1 = 0 350 0 0 0 0\nAPPRO TO 1 FOR 0 -10 0\nCALIBRATE FS\n"
        "FSEL 0 1 0 0 2 3\nFTRACK 10 70 0 0 0 0 UNTIL TIME 50\n"
    )
    result = rrl.run(program)
    fault = result.faults[0]
    assert fault.code == "E_CONTACT_LOST", fault
    text = str(fault)
    # the 25 mm face starts to overhang the 200 mm end of the part at workpiece x 175 mm
    x = float(text.split("workpiece x ")[1].split(" mm")[0])
    assert 174.0 <= x <= 176.0
    assert "the tool ran off the part" in text and "limits.contact_lost_time" in text
    assert fault.span is not None and fault.span.line == 7  # located at the FTRACK
    # the tool is still level: stopped 0.2 s later, not tilted over the edge
    rows = result.log
    assert abs(rows["pitch"][-1]) < 5.0 and abs(rows["yaw"][-1]) < 5.0


def test_contact_lost_by_force_names_the_threshold() -> None:
    # the work drops away under the tool: a profile that ends in a step 30 mm down
    # cannot be built (the surface is a function); instead the FTRACK pulls away in
    # position control after contact: FSEL x force with the press along y in position
    program = PRESS + "FTRACK 0 50 0 0 0 0 UNTIL TIME 1\nFSEL 0 1 0 0 0 0\nFTRACK 0 -1 0 0 0 0 UNTIL TIME 3\n"
    result = rrl.run(program)
    # a desired pull of 1 N cannot be held by a unilateral contact: the law lifts the
    # tool off and the measured force stays below the contact threshold
    assert _fault(result) == "E_CONTACT_LOST"
    assert "contact lost at" in str(result.faults[0]) and "contact threshold (3 N)" in str(result.faults[0])


def test_fixed_gain_bouncing_is_not_contact_lost() -> None:
    # press_adaptive with force.adaptive=false: 19 lift-offs of 10 ms each, all inside
    # the sensor filter's 20 ms time constant; the run ends normally and says it bounced
    result = rrl.run_file("programs/press_adaptive.rrl", overrides={"force.adaptive": False})
    assert result.ok, result.faults
    summary = result.ftracks[0]
    assert summary.settled_s is None and summary.contact_lost >= 10
    assert f"contact lost {summary.contact_lost} times after the first contact" in summary.text()
    assert "never settled (within 5 % of the desired force to its end)" in summary.text()


def test_position_speeds_ramp_up_and_down_with_the_trajectory_ramp() -> None:
    # pure position control: 100 mm/s along x for 1 s after a MOVE
    result = rrl.run("MOVE TO 1\nFSEL 0 0 0 0 0 0\nFTRACK 100 0 0 0 0 0 UNTIL TIME 1\n")
    assert result.ok, result.faults
    rows = {k: v[result.log["line"] == 3] for k, v in result.log.items()}
    x = rows["x"] - rows["x"][0]
    v = np.diff(x) / 0.01  # mm/s, actual
    # no jump: the first 10 ms move well under a tenth of the speed (sin^2 ramp: 0.4 %)
    assert v[0] < 10.0
    assert np.max(np.abs(np.diff(v))) / 0.01 < 1.3 * 100.0 * math.pi / (2 * RAMP_S)  # peak sin^2 acceleration
    # full speed is reached and left again: the travel is 1 s of speed plus the ramp
    assert np.max(v) == pytest.approx(100.0, rel=0.02)
    assert rows["t"][-1] - rows["t"][0] == pytest.approx(1.0 + RAMP_S, abs=0.015)
    # commanded travel: 100 mm/s x (1 s + RAMP_S/2 - RAMP_S/2 ramp-up loss + RAMP_S/2 ramp-down)
    end_x = result.log["x"][-1] - rows["x"][0]
    assert end_x == pytest.approx(100.0 * 1.0, abs=1.5)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(40.0, 60.0), min_size=1, max_size=60))
def test_fuzz_streaming_settling_agrees_with_the_record_rule(forces: list[float]) -> None:
    values = np.array(forces)[:, None]
    desired = np.array([50.0])
    stats = SettlingStatistics(desired)
    for i, f in enumerate(forces):
        stats.add(0.01 * i, [f])
    first = settle_index(outside_band(values, desired))
    assert (stats.settled_s is None) == (first is None)
    if first is not None:
        assert stats.settled_s == pytest.approx(0.01 * first)
        after = values[first:, 0]
        assert stats.means(True)[0] == pytest.approx(after.mean())
        assert stats.rms_errors(True)[0] == pytest.approx(math.sqrt(np.mean((after - 50.0) ** 2)))


def test_settling_means_staying_in_the_band_to_the_end() -> None:
    inside, outside = 50.0, 60.0
    record = np.array([outside, inside, inside, outside, inside, inside, inside])
    assert settle_index(outside_band(record, 50.0)) == 4  # not 1: it left the band again
    assert settle_index(outside_band(record[:4], 50.0)) is None  # ends outside: never settled
    assert settle_index(outside_band(record, 50.0), start=5) == 5
    # directions aimed at zero take no part
    two = np.array([[50.0, 3.0], [50.0, -3.0]])
    assert settle_index(outside_band(two, np.array([50.0, 0.0]))) == 0
