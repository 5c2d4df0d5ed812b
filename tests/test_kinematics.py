"""Properties of the RIKO 106 kinematics (rrl.robot.kinematics)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from rrl.robot import kinematics
from rrl.robot.kinematics import (
    DEBURR_PATH_LENGTH_MM,
    DEBURR_START_POSE,
    DEBURR_TOOL,
    HOME_Q_DEG,
    SINGULAR_SIGMA_MIN,
    WORKPIECE_SURFACE_Z_MM,
    Arm,
    IKResult,
)
from rrl.robot.pose import matrix_to_pose, offset_in_tool, pose_error, pose_to_matrix

TOL_M = 1e-7
TOL_RAD = 1e-7
# Margins the deburring task must keep: joint limits and distance from singularity.
LIMIT_MARGIN_RAD = np.radians(10.0)
SIGMA_MARGIN = 5.0  # sigma_min at least this many times SINGULAR_SIGMA_MIN


@pytest.fixture(scope="module")
def arm() -> Arm:
    return Arm()


@pytest.fixture(scope="module")
def tool() -> np.ndarray:
    return pose_to_matrix(DEBURR_TOOL)


def _random_good_q(arm: Arm, tool: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A random configuration inside the limits (5 deg margin), not near a singularity."""
    margin = np.radians(5.0)
    while True:
        q = rng.uniform(arm.limits.lower_rad + margin, arm.limits.upper_rad - margin)
        if arm.sigma_min(q, tool) > 3 * SINGULAR_SIGMA_MIN:
            return q


def test_model_shape_and_limits(arm):
    assert arm.n_joints == 6
    lim = arm.limits
    for a in (lim.lower_rad, lim.upper_rad, lim.velocity_rad_s):
        assert a.shape == (6,)
    assert np.all(lim.lower_rad < 0) and np.all(lim.upper_rad > 0)
    assert np.all(lim.velocity_rad_s > 0)
    # About 1 m reach (wrist centre from the shoulder), as for a small industrial arm.
    assert 0.8 < arm.reach_m < 1.2


def test_home_is_within_limits_and_well_conditioned(arm, tool):
    assert np.allclose(arm.home_q, np.radians(HOME_Q_DEG))
    assert arm.within_limits(arm.home_q)
    assert arm.limit_violation(arm.home_q) is None
    assert np.all(arm.home_q - arm.limits.lower_rad > LIMIT_MARGIN_RAD)
    assert np.all(arm.limits.upper_rad - arm.home_q > LIMIT_MARGIN_RAD)
    assert arm.sigma_min(arm.home_q, tool) > SIGMA_MARGIN * SINGULAR_SIGMA_MIN
    # Safe: the tool tip is well above the workpiece surface.
    assert arm.tcp(arm.home_q, tool)[2, 3] * 1000 > WORKPIECE_SURFACE_Z_MM + 150


def test_flange_axes_at_zero(arm):
    """Flange y is out of the flange along J6: base +x at zero configuration."""
    F = arm.flange(np.zeros(6))
    assert np.allclose(F[:3, :3], np.column_stack([[0, 0, 1], [1, 0, 0], [0, 1, 0]]), atol=1e-12)
    # Turning J6 spins the flange about its own y axis: the y axis does not move.
    F6 = arm.flange(np.array([0, 0, 0, 0, 0, 1.0]))
    assert np.allclose(F6[:3, 1], F[:3, 1], atol=1e-12)
    assert np.allclose(F6[:3, 3], F[:3, 3], atol=1e-12)


def test_tcp_is_flange_times_tool(arm, tool):
    q = np.radians([10, 20, 30, 40, 50, 60])
    assert np.allclose(arm.tcp(q, tool), arm.flange(q) @ tool, atol=1e-15)
    T, _ = arm.tcp_and_jacobian(q, tool)
    assert np.allclose(T, arm.flange(q) @ tool, atol=1e-15)


def test_jacobian_matches_finite_differences(arm, tool):
    rng = np.random.default_rng(1)
    h = 1e-6
    for _ in range(10):
        q = rng.uniform(arm.limits.lower_rad, arm.limits.upper_rad)
        T, J = arm.tcp_and_jacobian(q, tool)
        T = T.copy()
        numeric = np.empty((6, 6))
        for j in range(6):
            dq = np.zeros(6)
            dq[j] = h
            # central difference of the pose: twist from T(q - h) to T(q + h)
            numeric[:, j] = pose_error(arm.tcp(q + dq, tool), arm.tcp(q - dq, tool)) / (2 * h)
        assert np.allclose(J, numeric, atol=1e-7)


def test_ik_round_trip_stays_on_the_seed_branch(arm, tool):
    rng = np.random.default_rng(2)
    for _ in range(30):
        q = _random_good_q(arm, tool, rng)
        target = arm.tcp(q, tool)
        seed = q + rng.uniform(-0.15, 0.15, 6)
        r = arm.ik(target, tool, seed)
        assert r.ok, r.detail
        e = pose_error(target, arm.tcp(r.q, tool))
        assert np.linalg.norm(e[:3]) < TOL_M and np.linalg.norm(e[3:]) < TOL_RAD
        assert arm.within_limits(r.q)
        assert np.max(np.abs(r.q - q)) < 1e-5  # the branch the seed was on


def test_ik_round_trip_from_home(arm, tool):
    """From a far seed (home) the pose is still reached, on some valid branch."""
    rng = np.random.default_rng(3)
    for _ in range(30):
        q = _random_good_q(arm, tool, rng)
        target = arm.tcp(q, tool)
        r = arm.ik(target, tool, arm.home_q)
        assert r.ok, r.detail
        e = pose_error(target, arm.tcp(r.q, tool))
        assert np.linalg.norm(e[:3]) < TOL_M and np.linalg.norm(e[3:]) < TOL_RAD
        assert arm.within_limits(r.q)


def test_ik_step_tracks_small_moves(arm, tool):
    rng = np.random.default_rng(4)
    for _ in range(30):
        q = _random_good_q(arm, tool, rng)
        # a few mm and a fraction of a degree, as one 10 ms step of the controller
        step = np.concatenate([rng.uniform(-3, 3, 3), rng.uniform(-0.5, 0.5, 3)])
        target = offset_in_tool(arm.tcp(q, tool), step)
        r = arm.ik_step(target, tool, q)
        if not r.ok:  # only a limit may stop a step from a good configuration
            assert r.reason == "joint_limit", r.detail
            continue
        e = pose_error(target, arm.tcp(r.q, tool))
        assert np.linalg.norm(e[:3]) < TOL_M and np.linalg.norm(e[3:]) < TOL_RAD
        assert np.max(np.abs(r.q - q)) < 0.2


def test_ik_step_accepts_a_small_newton_step_unchecked_only_within_tolerance(arm, tool):
    """ik_step takes a Newton step of |dq| below 9e-5 rad without evaluating the pose it
    leads to, on the bound |e_next| <= 6 |dq|^2 (kinematics._IK_STEP_CURVATURE). Seeds
    just inside that step size, in random directions from random configurations: the
    accepted answers must still be within the tolerance."""
    rng = np.random.default_rng(12)
    step = 0.99 * math.sqrt(kinematics._IK_STEP_SMALL_STEP_SQ)
    worst = 0.0
    for _ in range(200):
        q = _random_good_q(arm, tool, rng)
        target = arm.tcp(q, tool)
        direction = rng.standard_normal(6)
        r = arm.ik_step(target, tool, q + step * direction / np.linalg.norm(direction))
        if not r.ok:
            assert r.reason == "joint_limit", r.detail
            continue
        worst = max(worst, float(np.linalg.norm(pose_error(target, arm.tcp(r.q, tool)))))
    assert worst < TOL_M


def test_ik_step_returns_the_jacobian_inverse_for_the_next_seed(arm, tool):
    rng = np.random.default_rng(13)
    q = _random_good_q(arm, tool, rng)
    T = arm.tcp(q, tool)
    first = arm.ik_step(offset_in_tool(T, [0.1, 0, 0, 0, 0, 0]), tool, q)
    assert first.ok and first.jacobian_inverse is not None
    # a step of 0.1 mm along tool x: J^-1 of the TCP-frame Jacobian predicts it to first order
    twist = np.array([1e-4, 0, 0, 0, 0, 0])
    target = offset_in_tool(arm.tcp(first.q, tool), [0.1, 0, 0, 0, 0, 0])
    predicted = first.q + first.jacobian_inverse @ twist
    exact = arm.ik_step(target, tool, first.q).q
    assert np.linalg.norm(predicted - exact) < 1e-2 * np.linalg.norm(exact - first.q)


def test_deburring_task_is_reachable_with_margin(arm, tool):
    """The paper's deburring path with tilts of +-15 deg about any tool axis.

    TCP 1 = 0 350 0 0 0 0; tool y (approach) pointing down onto the workpiece surface,
    200 mm along tool x, tilted up to 15 deg about x, y, z (also all together).
    """
    start = pose_to_matrix(DEBURR_START_POSE)
    assert np.allclose(start[:3, 1], [0, 0, -1], atol=1e-12)  # approach axis down
    assert np.allclose(start[:3, 0], [1, 0, 0], atol=1e-12)  # path along base +X
    assert DEBURR_START_POSE[2] == WORKPIECE_SURFACE_Z_MM
    tilts = list(itertools.product((-15.0, 0.0, 15.0), repeat=3))
    lowest_sigma = np.inf
    q_prev = arm.ik(start, tool, arm.home_q).q
    for s in np.linspace(0.0, DEBURR_PATH_LENGTH_MM, 9):
        nominal = offset_in_tool(start, [s, 0, 0])
        r = arm.ik_step(nominal, tool, q_prev) if s > 0 else arm.ik(nominal, tool, q_prev)
        q_prev = r.q
        for tilt in tilts:
            target = offset_in_tool(nominal, [0, 0, 0, *tilt])
            r = arm.ik(target, tool, q_prev)
            assert r.ok, (s, tilt, r.reason, r.detail)
            q = r.q
            assert np.all(q - arm.limits.lower_rad > LIMIT_MARGIN_RAD), (s, tilt, np.degrees(q))
            assert np.all(arm.limits.upper_rad - q > LIMIT_MARGIN_RAD), (s, tilt, np.degrees(q))
            lowest_sigma = min(lowest_sigma, arm.sigma_min(q, tool))
    assert lowest_sigma > SIGMA_MARGIN * SINGULAR_SIGMA_MIN, lowest_sigma


def test_deburring_approach_and_home_are_connected(arm, tool):
    """The approach point 10 mm above the start (APPRO ... FOR 0 -10 0) is reachable
    from home, and the start itself is 10 mm further along tool y."""
    start = pose_to_matrix(DEBURR_START_POSE)
    above = offset_in_tool(start, [0, -10, 0])
    assert np.isclose(above[2, 3] - start[2, 3], 0.010, atol=1e-12)
    r = arm.ik(above, tool, arm.home_q)
    assert r.ok
    assert np.allclose(matrix_to_pose(arm.tcp(r.q, tool))[:3], matrix_to_pose(above)[:3], atol=1e-4)


def test_unreachable_target(arm, tool):
    far = pose_to_matrix([2500, 0, 300, -90, 0, 0])
    r = arm.ik(far, tool, arm.home_q)
    assert isinstance(r, IKResult)
    assert not r.ok and r.reason == "unreachable"
    assert "mm" in r.detail
    r = arm.ik_step(far, tool, arm.home_q)
    assert not r.ok and r.reason == "unreachable"


def test_target_needing_a_joint_beyond_its_limit(arm, tool):
    """J1 is limited to +-170 deg: a low target far straight behind the robot needs
    J1 = 180 (reaching over the top with J2 leaning back cannot get that low)."""
    q = np.radians([180.0, 70.0, -20.0, 0.0, 40.0, 0.0])  # every joint but J1 in range
    assert arm.limit_violation(q)[0] == 0
    behind = arm.tcp(q, tool)
    r = arm.ik(behind, tool, arm.home_q)
    assert not r.ok and r.reason == "joint_limit", (r.reason, r.detail)
    assert r.detail.startswith("joint 1 at ")
    assert "limit" in r.detail


def test_limit_violation_reports_joint_value_and_limit(arm):
    q = arm.home_q.copy()
    q[2] = arm.limits.upper_rad[2] + np.radians(2.4)
    assert not arm.within_limits(q)
    i, value, limit = arm.limit_violation(q)
    assert (i, value, limit) == (2, q[2], arm.limits.upper_rad[2])
    assert arm.limit_detail(q) == "joint 3 at 72.4 deg, limit 70 deg"
    r = arm.ik_step(arm.tcp(q, np.eye(4)), np.eye(4), q)
    assert not r.ok and r.reason == "joint_limit"


def test_wrist_singularity(arm, tool):
    q = np.radians([0.0, 20.0, 30.0, 10.0, 0.0, 20.0])  # J5 = 0: J4 and J6 aligned
    assert arm.sigma_min(q, tool) < 1e-9
    assert arm.sigma_min(q, tool) < SINGULAR_SIGMA_MIN
    # 1 deg away still counts as singular, 10 deg away does not
    q[4] = np.radians(1.0)
    assert arm.sigma_min(q, tool) < SINGULAR_SIGMA_MIN
    q[4] = np.radians(10.0)
    assert arm.sigma_min(q, tool) > SINGULAR_SIGMA_MIN
    # IK onto a pose that only a singular configuration reaches
    q[4] = 0.0
    r = arm.ik_step(arm.tcp(q, tool), tool, q)
    assert not r.ok and r.reason == "singular"
    assert "joint 5" in r.detail


def test_elbow_singularity(arm, tool):
    """Forearm stretched in line with the upper arm: the arm is at full reach."""
    stretched = -np.pi / 2 + np.arctan2(0.04, 0.45)  # J3 putting the wrist centre in line
    q = np.array([0.0, 0.3, stretched, 0.0, 0.8, 0.0])
    assert arm.sigma_min(q, tool) < 1e-9
