"""The simulated robot held to physics: the deburring run, the paper's Fig. 5 and the
force loop's limits, with explicit tolerances (fast variants of the scenarios)."""

from __future__ import annotations

import numpy as np
import pytest

import rrl
from rrl.cell import default_cell
from rrl.control.design import design_force_loop

PRESS = """\
APPRO TO 1 FOR 0 -10 0
CALIBRATE FS
FSEL 0 1 0 0 0 0
FTRACK 0 50 0 0 0 0 UNTIL TIME 2.5
"""
PRESS_FTRACK_LINE = 4


@pytest.fixture(scope="module")
def deburr() -> rrl.RunResult:
    return rrl.run_file("programs/deburr.rrl")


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
    x, z = rows["x"][window], rows["z"][window]
    face_x = ToolFace(radius_mm=default_cell().tools[1].face_radius_mm).points_mm()[:, 0]
    work_x = x - default_cell().workpiece.pose[0]  # workpiece X of the TCP, mm
    surface = paper_profile().height_mm(work_x[:, None] + face_x[None, :]).mean(axis=1)
    smooth = np.convolve(z, np.ones(50) / 50, mode="same")[50:-50]  # 0.5 s mean: the force noise
    surface = surface[50:-50]
    assert np.ptp(surface) > 1.5  # mm: the shape change is under the tool in this window
    slope, _ = np.polyfit(surface, smooth, 1)
    assert slope == pytest.approx(1.0, abs=0.3)
    assert np.corrcoef(surface, smooth)[0, 1] > 0.8


def test_deburring_log_has_no_nan_and_the_documented_columns(deburr: rrl.RunResult) -> None:
    expected = ["t", "line", "tool", "x", "y", "z", "roll", "pitch", "yaw"] + [f"q{i}" for i in range(1, 7)]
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
    fine = rrl.run_file("programs/deburr.rrl", overrides={"controller.fine_contact": True})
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
    result = rrl.run_file(
        "programs/deburr.rrl", overrides=[*ideal, "force.speed_limit_rot=1000", "force.adaptive=false"]
    )
    assert result.ok, result.faults
    rows = _ftrack_rows(result, 13)
    for name in ("roll", "pitch", "yaw"):
        step = np.diff(rows[name])
        # what is left is the tool following the surface's slope through the shape change
        assert np.sqrt(np.mean(step**2)) < 0.05, name
    assert np.abs(rows["mx"]).max() < 0.01 and np.abs(rows["mz"]).max() < 0.02


# ------------------------------------------------------------------ exact stability boundary


def _press_lever_m2(stiffness_n_per_mm: float, force_n: float = 50.0) -> float:
    """|J^T n|^2 (m^2) at the pose the press holds, n the tool's approach axis: the
    six identical joint servos seen along that axis are one servo whose contact torque
    is -|J^T n|^2 k y."""
    from rrl.robot.kinematics import Arm
    from rrl.robot.pose import MM, move_in_tool, pose_to_matrix

    cell = default_cell()
    arm = Arm()
    tool = pose_to_matrix(cell.tools[1].pose)
    depth = np.array([0.0, force_n / stiffness_n_per_mm * MM, 0.0, 0.0, 0.0, 0.0])
    q = arm.ik(move_in_tool(pose_to_matrix(cell.locations["1"]), depth), tool, np.radians(cell.home_deg)).q
    T, J = arm.tcp_and_jacobian(q, tool)
    a = J.T @ np.concatenate([T[:3, 1], np.zeros(3)])
    return float(a @ a)


def _exact_spectral_radius(stiffness_n_per_mm: float) -> float:
    """Largest Floquet multiplier over 40 ms (the repeat of the 1.6 ms and 10 ms rates)
    of the fixed-gain press loop, from the continuous model and the two computers'
    sampling, composed exactly: the servo (rrl.control.servo's motor and velocity loop
    equations) with the contact torque inside its dynamics, the sensor's first-order
    filter, the axis computer's held position loop with linear interpolation and
    velocity feed-forward every 1.6 ms, and the main CPU's PI law every 10 ms with the
    set point interpolated from m+1 to m+2 (docs/controller.md)."""
    from scipy.linalg import expm

    from rrl.control.servo import paper_joint3, plant_matrices

    p, cell = paper_joint3(), default_cell()
    f = cell.force
    gain = design_force_loop(f.design_stiffness_n_per_mm, f.damping, pi_zero=f.pi_zero).design_loop_gain
    K = gain / (f.design_stiffness_n_per_mm * 1e3)  # m/N
    k, n, pole = stiffness_n_per_mm * 1e3, p.gear, cell.sensor.filter_pole_rad_s
    c = _press_lever_m2(stiffness_n_per_mm)
    A, B = plant_matrices(p)
    # continuous state [theta, theta', int e, z = filtered force]; y = n theta
    Ac = np.zeros((5, 5))
    Ac[:3, :3] = A
    Ac[:3, 0] += B[:, 1] * (-c * k * n)
    Ac[3, 0], Ac[3, 3] = pole * k * n, -pole
    Ac[:3, 4] = B[:, 0]  # the held position-loop output u is state 4
    # full state [theta, theta', int e, z, u, y_(m-2), y_(m-1), y_m, e_(m-1)]
    N, U, YA, YB, YC, EP = 9, 4, 5, 6, 7, 8

    def flow(ticks: int) -> np.ndarray:
        m = np.eye(N)
        m[:5, :5] = expm(Ac * ticks * 0.0004)
        return m

    def axis(phase: float) -> np.ndarray:
        m = np.eye(N)
        m[U, :] = 0.0
        m[U, 0] = -p.k_p * n
        m[U, YA] = p.k_p * (1.0 - phase) - p.k_u / 0.01
        m[U, YB] = p.k_p * phase + p.k_u / 0.01
        return m

    main = np.eye(N)
    main[YA], main[YB] = np.eye(N)[YB], np.eye(N)[YC]
    main[YC, 3], main[YC, EP] = -K, -K * f.pi_zero  # y_m = y_(m-1) + K (e_m - zeta e_(m-1)), e = -z, EP holds e
    main[EP] = 0.0
    main[EP, 3] = -1.0
    T, tick = np.eye(N), 0
    while tick < 100:
        if tick % 25 == 0:
            T = main @ T  # the main CPU runs before the axis computer on a shared tick
        if tick % 4 == 0:
            T = axis((tick % 25) / 25) @ T
        nxt = min(tick + 4 - tick % 4, tick + 25 - tick % 25)
        T = flow(nxt - tick) @ T
        tick = nxt
    return float(np.max(np.abs(np.linalg.eigvals(T))))


def _exact_boundary() -> float:
    lo, hi = 2.0, 5.0
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _exact_spectral_radius(mid) < 1.0 else (lo, mid)
    return 0.5 * (lo + hi)


def test_exact_analysis_reproduces_the_designers_loop_at_the_design_stiffness() -> None:
    # the slowest closed-loop pole at 1 N/mm is the designer's 0.953 per 10 ms
    radius_per_10ms = _exact_spectral_radius(1.0) ** 0.25
    slowest = max(abs(complex(z)) for z in design_force_loop(1.0, 0.5, pi_zero=0.9).design_poles)
    assert radius_per_10ms == pytest.approx(slowest, abs=2e-3)


def test_fine_contact_is_the_exact_mode_at_the_fixed_gain_boundary() -> None:
    """The fixed-gain loop of the 1 N/mm design at its stability boundary: the fine
    mode integrates the filter's input exactly and must match the exact sampled-data
    boundary within 1 %; both modes must decay at 3.33 N/mm (8 s, noise-free)."""
    from rrl.reproduce import PRESS_FORCE_N, QUIET_SENSOR, press, press_decay_rate

    boundary = _exact_boundary()
    print(f"exact fixed-gain boundary {boundary:.4f} N/mm")
    assert 3.0 < boundary < 3.6  # between the stable 3 N/mm and the bouncing 3.6
    assert press_decay_rate(0.99 * boundary, True) < 0.0
    assert press_decay_rate(1.01 * boundary, True) > 0.0
    for fine in (False, True):
        overrides = dict(QUIET_SENSOR, **{"controller.fine_contact": fine})
        _, rows, m = press(3.33, adaptive=False, duration_s=8.0, overrides=overrides)
        assert m.contact_s is not None and m.liftoffs == 0
        t, error = rows["t"] - m.contact_s, np.abs(rows["f_contact"] - PRESS_FORCE_N)
        early, late = error[(t > 1.0) & (t < 2.0)].max(), error[t > t[-1] - 1.0].max()
        assert late < 0.1 * early, (fine, early, late)
