"""Properties of the pose conversions (rrl.robot.pose)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from rrl.robot.pose import (
    PoseInterpolation,
    interpolate,
    matrix_to_pose,
    matrix_to_rpy,
    offset_in_tool,
    pose_error,
    pose_to_matrix,
    rotation_rows,
    rotation_vector,
    rpy_to_matrix,
)

ANGLE_TOL_DEG = 1e-9
POS_TOL_MM = 1e-9

coord = st.floats(-2000.0, 2000.0, allow_nan=False)
angle = st.floats(-180.0, 180.0, allow_nan=False)
# Pitch kept 1e-3 deg away from +-90, where roll and yaw are not separately defined.
pitch = st.floats(-89.999, 89.999, allow_nan=False)


def _rot(axis: str, a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return {
        "x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
        "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
        "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]),
    }[axis]


def _wrap(a: float) -> float:
    w = (a + 180.0) % 360.0 - 180.0
    return 180.0 if w <= -180.0 else w


@given(coord, coord, coord, angle, pitch, angle)
def test_pose_round_trip(x, y, z, roll, p, yaw):
    pose = np.array([x, y, z, roll, p, yaw])
    back = matrix_to_pose(pose_to_matrix(pose))
    assert back.shape == (6,)
    assert np.allclose(back[:3], pose[:3], atol=POS_TOL_MM)
    # Angles agree modulo 360 (input -180 comes back as +180).
    for a, b in zip(back[3:], pose[3:], strict=True):
        assert abs(_wrap(a - b)) < 1e-7


@given(coord, coord, coord, angle, angle, angle)
def test_matrix_round_trip_any_angles(x, y, z, roll, p, yaw):
    """Any six numbers, even pitch beyond 90 deg, give back the same matrix."""
    T = pose_to_matrix([x, y, z, roll, p, yaw])
    back = matrix_to_pose(T)
    assert np.all(back[3:] > -180.0) and np.all(back[3:] <= 180.0)
    assert np.allclose(pose_to_matrix(back), T, atol=1e-9)


def test_convention_is_rz_ry_rx():
    roll, p, yaw = np.radians([10.0, 20.0, 30.0])
    expected = _rot("z", yaw) @ _rot("y", p) @ _rot("x", roll)
    assert np.allclose(rpy_to_matrix(roll, p, yaw), expected, atol=1e-15)


def test_units_mm_to_m_and_deg():
    T = pose_to_matrix([1000.0, -250.0, 5.0, 0.0, 0.0, 90.0])
    assert np.allclose(T[:3, 3], [1.0, -0.25, 0.005], atol=1e-15)
    assert np.allclose(T[:3, 0], [0.0, 1.0, 0.0], atol=1e-15)  # x axis turned onto y
    assert np.allclose(T[3], [0, 0, 0, 1])


def test_gimbal_lock_round_trip():
    for p in (90.0, -90.0):
        T = pose_to_matrix([0, 0, 0, 25.0, p, -40.0])
        back = matrix_to_pose(T)
        assert back[3] == 0.0
        assert np.allclose(pose_to_matrix(back), T, atol=1e-12)


def test_angle_minus_180_is_reported_as_plus_180():
    back = matrix_to_pose(pose_to_matrix([0, 0, 0, 0, 0, -180.0]))
    assert back[5] == pytest.approx(180.0)


def test_wrong_length_rejected():
    with pytest.raises(ValueError):
        pose_to_matrix([1, 2, 3])
    with pytest.raises(ValueError):
        offset_in_tool(np.eye(4), [1, 2])


def test_offset_in_tool_moves_along_tool_axes():
    # Tool y pointing down (-Z), as in the deburring task.
    T = pose_to_matrix([500, 0, 300, -90, 0, 0])
    down = offset_in_tool(T, [0, 10, 0])
    assert np.allclose(down[:3, 3] - T[:3, 3], [0, 0, -0.010], atol=1e-15)
    along = offset_in_tool(T, [200, 0, 0, 0, 0, 0])
    assert np.allclose(along[:3, 3] - T[:3, 3], [0.2, 0, 0], atol=1e-15)
    assert np.allclose(along[:3, :3], T[:3, :3])
    assert np.allclose(offset_in_tool(T, [1, 2, 3, 4, 5, 6]), T @ pose_to_matrix([1, 2, 3, 4, 5, 6]))


@settings(max_examples=200)
@given(angle, pitch, angle, st.floats(-179.0, 179.0), st.floats(-89.0, 89.0), st.floats(-179.0, 179.0))
def test_pose_error_is_the_motion_between_poses(r0, p0, y0, r1, p1, y1):
    """Applying the error twist (dp, rotation vector) to actual reproduces the target."""
    Ta = pose_to_matrix([10, -20, 30, r0, p0, y0])
    Tt = pose_to_matrix([15, 5, -40, r1, p1, y1])
    e = pose_error(Tt, Ta)
    assert np.allclose(Ta[:3, 3] + e[:3], Tt[:3, 3], atol=1e-15)
    theta = np.linalg.norm(e[3:])
    assert theta <= np.pi + 1e-12
    axis = e[3:] / theta if theta > 0 else np.zeros(3)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    R = np.eye(3) + np.sin(theta) * K + (1 - np.cos(theta)) * K @ K
    assert np.allclose(R @ Ta[:3, :3], Tt[:3, :3], atol=1e-9)


def test_rotation_vector_near_pi_and_zero():
    axis = np.array([1.0, 2.0, -2.0]) / 3.0
    for angle_rad in (np.pi, np.pi - 1e-9, 3.0, 1e-10, 0.0):
        K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        R = np.eye(3) + np.sin(angle_rad) * K + (1 - np.cos(angle_rad)) * K @ K
        w = rotation_vector(R)
        if angle_rad >= np.pi - 1e-9:
            # axis and -axis describe the same half turn
            assert np.isclose(np.linalg.norm(w), angle_rad, atol=1e-7)
            assert np.allclose(np.abs(w / np.linalg.norm(w)), np.abs(axis), atol=1e-7)
        else:
            assert np.allclose(w, axis * angle_rad, atol=1e-12)


def test_small_pose_error_matches_small_offset():
    T = pose_to_matrix([400, 100, 200, 30, -20, 10])
    Tt = offset_in_tool(T, [0, 0, 0, 0.01, 0, 0])  # 0.01 deg about tool x
    e = pose_error(Tt, T)
    assert np.allclose(e[3:], T[:3, 0] * np.radians(0.01), atol=1e-12)


def test_interpolate_end_points_and_midpoint():
    T0 = pose_to_matrix([0, 0, 0, 0, 0, 0])
    T1 = pose_to_matrix([100, 200, -300, 0, 0, 90])
    assert np.allclose(interpolate(T0, T1, 0.0), T0, atol=1e-12)
    assert np.allclose(interpolate(T0, T1, 1.0), T1, atol=1e-12)
    mid = matrix_to_pose(interpolate(T0, T1, 0.5))
    assert np.allclose(mid, [50, 100, -150, 0, 0, 45], atol=1e-9)


@given(angle, pitch, angle, angle, pitch, angle, st.floats(0.0, 1.0))
def test_interpolate_is_constant_speed_slerp(r0, p0, y0, r1, p1, y1, s):
    T0 = pose_to_matrix([0, 0, 0, r0, p0, y0])
    T1 = pose_to_matrix([10, 0, 0, r1, p1, y1])
    Ts = interpolate(T0, T1, s)
    total = np.linalg.norm(pose_error(T1, T0)[3:])
    first = np.linalg.norm(pose_error(Ts, T0)[3:])
    assert np.isclose(Ts[0, 3], 0.010 * s, atol=1e-15)
    assert np.allclose(Ts[:3, :3].T @ Ts[:3, :3], np.eye(3), atol=1e-12)
    if total < np.pi - 1e-6:  # the shortest arc is unique
        assert np.isclose(first, s * total, atol=1e-9)


def test_matrix_to_rpy_inverse_of_rpy_to_matrix():
    angles = np.radians([12.0, -34.0, 56.0])
    assert np.allclose(matrix_to_rpy(rpy_to_matrix(*angles)), angles, atol=1e-14)


@given(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0), st.floats(-3.0, 3.0), st.sampled_from([1.0, 1e-6, 1e-13]))
def test_rotation_rows_is_rodrigues(x, y, z, scale):
    w = np.array([x, y, z]) * scale
    R = np.array(rotation_rows(*w))
    # the small-angle branch (|w| < 1e-12) is first order: its error is of order |w|^2
    np.testing.assert_allclose(R, Rotation.from_rotvec(w).as_matrix(), rtol=0, atol=1e-14)


@given(angle, pitch, angle, angle, pitch, angle, st.floats(0.0, 1.0))
def test_pose_interpolation_agrees_with_scipy_slerp(r0, p0, y0, r1, p1, y1, s):
    T0 = pose_to_matrix([10, -20, 30, r0, p0, y0])
    T1 = pose_to_matrix([-40, 50, 60, r1, p1, y1])
    R0, R1 = Rotation.from_matrix(T0[:3, :3]), Rotation.from_matrix(T1[:3, :3])
    expected = (R0 * Rotation.from_rotvec(s * (R0.inv() * R1).as_rotvec())).as_matrix()
    Ts = PoseInterpolation(T0, T1)(s)
    np.testing.assert_allclose(Ts[:3, :3], expected, rtol=0, atol=1e-13)
    np.testing.assert_allclose(Ts[:3, 3], (1 - s) * T0[:3, 3] + s * T1[:3, 3], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(Ts[3], [0.0, 0.0, 0.0, 1.0])
