"""The simulated robot held to physics: the deburring run, the paper's Fig. 5 and the
force loop's limits, with explicit tolerances (fast variants of the scenarios)."""

from __future__ import annotations

import numpy as np
import pytest

import rrl
from rrl.control.design import design_force_loop
from rrl.cell import default_cell

PRESS = """\
APPRO TO 1 FOR 0 -10 0
CALIBRATE FS
FSEL 0 1 0 0 0 0
FTRACK 0 50 0 0 0 0 UNTIL TIME 2.5
"""
PRESS_FTRACK_LINE = 4


@pytest.fixture(scope="module")
def deburr() -> rrl.RunResult:
    return rrl.run("programs/deburr.rrl")


def _ftrack_rows(result: rrl.RunResult, line: int) -> dict[str, np.ndarray]:
    m = result.log["line"] == line
    return {k: v[m] for k, v in result.log.items()}


def test_deburring_force_speed_and_contact(deburr: rrl.RunResult) -> None:
    """Fig. 9: 70 N normal force, 10 mm/s along X, contact kept, after settling."""
    assert deburr.ok
    (ftrack,) = deburr.ftracks
    assert ftrack.end_s - ftrack.start_s >= 12.0  # at least 12 s of deburring
    rows = _ftrack_rows(deburr, 13)
    settled = rows["t"] >= ftrack.settled_s
    true_force = rows["f_contact"][settled]
    assert true_force.mean() == pytest.approx(70.0, rel=0.05)
    assert rows["contact"][settled].min() == 1.0  # contact never lost after settling
    t, x = rows["t"][settled], rows["x"][settled]
    speed = np.polyfit(t, x, 1)[0]  # mm/s along base X = the workpiece X axis
    assert speed == pytest.approx(10.0, rel=0.05)


def test_deburring_tracks_the_shape_change(deburr: rrl.RunResult) -> None:
    """Between 5 s and 9 s of deburring the surface under the tool rises and falls by a
    few mm: with the force held, the TCP rides on it. Its height follows the surface
    height averaged over the tool face (the face is wider than the bump), 1:1."""
    from rrl.world.workpiece import ToolFace, paper_profile

    rows = _ftrack_rows(deburr, 13)
    window = rows["t"] > deburr.ftracks[0].settled_s
    t, x, z = rows["t"][window], rows["x"][window], rows["z"][window]
    face_x = ToolFace(radius_mm=default_cell().tools[1].face_radius_mm).points_mm()[:, 0]
    work_x = x - default_cell().workpiece.pose[0]  # workpiece X of the TCP, mm
    surface = paper_profile().height_mm(work_x[:, None] + face_x[None, :]).mean(axis=1)
    smooth = np.convolve(z, np.ones(50) / 50, mode="same")[50:-50]  # 0.5 s mean: the force noise
    surface = surface[50:-50]
    assert np.ptp(surface) > 1.5  # mm: the shape change is under the tool in this window
    slope, offset = np.polyfit(surface, smooth, 1)
    assert slope == pytest.approx(1.0, abs=0.3)
    assert np.corrcoef(surface, smooth)[0, 1] > 0.8


def test_deburring_log_has_no_nan_and_the_documented_columns(deburr: rrl.RunResult) -> None:
    expected = ["t", "line", "x", "y", "z", "roll", "pitch", "yaw"] + [f"q{i}" for i in range(1, 7)]
    expected += ["fx", "fy", "fz", "mx", "my", "mz", "f_contact", "contact"]
    expected += ["kf_x", "kf_y", "kf_z", "kf_roll", "kf_pitch", "kf_yaw"]
    assert list(deburr.log) == expected
    for name, column in deburr.log.items():
        assert np.all(np.isfinite(column)), name
    assert np.allclose(np.diff(deburr.log["t"]), 0.01)  # one row per 10 ms sample


def test_contact_is_unilateral(deburr: rrl.RunResult) -> None:
    log = deburr.log
    assert np.all(log["f_contact"] >= 0.0)
    assert np.all(log["f_contact"][log["contact"] == 0] == 0.0)


def _press(stiffness: float, adaptive: bool) -> rrl.RunResult:
    return rrl.run(PRESS, overrides={"workpiece.stiffness": stiffness, "force.adaptive": adaptive})


def test_free_space_approach_is_speed_limited() -> None:
    """An FTRACK started 10 mm from the surface approaches at the free-space limit."""
    result = _press(1.0, True)
    rows = _ftrack_rows(result, PRESS_FTRACK_LINE)
    free = rows["contact"] == 0
    z = rows["z"][free]
    speed = np.abs(np.diff(z)) / 0.01  # mm/s; the tool moves down along base -Z
    limit = default_cell().force.speed_limit_mm_s
    assert speed.max() <= limit * 1.02
    assert np.median(speed[len(speed) // 2 :]) == pytest.approx(limit, rel=0.05)


def test_non_adaptive_loop_bounces_on_a_stiffer_surface() -> None:
    """Fig. 5: tuned for 1 N/mm, pressing on 4 N/mm, the fixed gain ends in a bouncing
    limit cycle: contact is lost again and again and the force swings by more than the
    desired force, to the end of the FTRACK."""
    rows = _ftrack_rows(_press(4.0, False), PRESS_FTRACK_LINE)
    last_second = rows["t"] > rows["t"][-1] - 1.0
    contact = rows["contact"][last_second]
    assert np.count_nonzero(np.diff(contact) < 0) >= 5  # lift-offs in the last second
    assert np.ptp(rows["f_contact"][last_second]) > 50.0


def test_same_gain_is_stable_on_the_design_stiffness() -> None:
    rows = _ftrack_rows(_press(1.0, False), PRESS_FTRACK_LINE)
    last_second = rows["t"] > rows["t"][-1] - 1.0
    assert rows["contact"][last_second].min() == 1.0
    assert rows["f_contact"][last_second].mean() == pytest.approx(50.0, rel=0.05)


def test_adaptive_loop_settles_on_a_stiffer_surface() -> None:
    """Fig. 5, adaptive: within 5 % within 1 s of contact and staying there, overshoot
    under 25 %, the gain within 15 % of what the designer gives for 4 N/mm."""
    rows = _ftrack_rows(_press(4.0, True), PRESS_FTRACK_LINE)
    force, t = rows["f_contact"], rows["t"]
    touch = t[np.argmax(rows["contact"] > 0)]
    after = t >= touch + 1.0
    assert np.all(np.abs(force[after] - 50.0) <= 0.05 * 50.0)
    assert force.max() <= 1.25 * 50.0
    cell = default_cell()
    target = design_force_loop(4.0, cell.force.damping, pi_zero=cell.force.pi_zero).design_gain_mm_per_n
    assert rows["kf_y"][-1] == pytest.approx(target, rel=0.15)


def test_fine_contact_sampling_agrees_with_the_default(deburr: rrl.RunResult) -> None:
    """Contact evaluated every 10 ms (default) against every plant step: the force the
    deburring run holds differs by under 1 %."""
    fine = rrl.run("programs/deburr.rrl", overrides={"controller.fine_contact": True})
    a, b = deburr.ftracks[0].directions[0], fine.ftracks[0].directions[0]
    assert a.mean == pytest.approx(b.mean, rel=0.01)
    assert a.rms_error == pytest.approx(b.rms_error, abs=0.5)


def test_zero_torque_loops_are_stable_without_their_rate_limit() -> None:
    """The torque directions' PI loops are designed like the force loop and must be
    stable by themselves: the deburring run with their speed limit lifted (1000 deg/s),
    on an ideal sensor (no noise, no A/D steps: nothing but the loops moves the wrist)
    and a fixed gain. The tool's weight is the torque the sensor sees while the tool
    turns in free space: its compensation must see it through the sensor's anti-alias
    filter, as the sensor does; compensating the instantaneous weight leaves a residual
    that lags the turn and drove these loops unstable (E_SPEED_LIMIT 0.3 s into the
    approach)."""
    ideal = ["sensor.noise=0", "sensor.noise_torque=0", "sensor.resolution=0", "sensor.resolution_torque=0"]
    result = rrl.run("programs/deburr.rrl", overrides=ideal + ["force.speed_limit_rot=1000", "force.adaptive=false"])
    assert result.ok, result.faults
    rows = _ftrack_rows(result, 13)
    for name in ("roll", "pitch", "yaw"):
        step = np.diff(rows[name])
        # what is left is the tool following the surface's slope through the shape change
        assert np.sqrt(np.mean(step**2)) < 0.05, name
    assert np.abs(rows["mx"]).max() < 0.01 and np.abs(rows["mz"]).max() < 0.02
