"""Poses: the user's six numbers <-> 4x4 homogeneous matrices (pure numpy).

A user pose is ``[x, y, z, roll, pitch, yaw]`` in mm and degrees. Inside the simulator a
pose is a 4x4 homogeneous matrix in metres. Orientation convention (docs/design.md):
``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``, i.e. rotations about the fixed axes x, then y,
then z. This module is the one place where the mm/deg <-> m/rad conversion of poses
happens.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

MM = 1e-3  # metres per millimetre

# Below this angle (rad) the rotation vector is taken from the skew part alone; the
# first neglected term is of order angle**3 / 6, far below any tolerance used here.
_SMALL_ANGLE_RAD = 1e-8


def rotation_rows(x: float, y: float, z: float) -> tuple[tuple[float, float, float], ...]:
    """Rodrigues on plain floats: the rows of the rotation by angle |w| about w = (x, y, z)
    (rad). For the 10 ms loop, where a scipy Rotation or a dozen numpy calls would cost
    more than these few dozen multiply-adds."""
    angle = math.sqrt(x * x + y * y + z * z)
    if angle < 1e-12:
        return ((1.0, -z, y), (z, 1.0, -x), (-y, x, 1.0))
    s, c = math.sin(angle) / angle, (1.0 - math.cos(angle)) / (angle * angle)
    return (
        (1.0 - c * (y * y + z * z), c * x * y - s * z, c * x * z + s * y),
        (c * x * y + s * z, 1.0 - c * (x * x + z * z), c * y * z - s * x),
        (c * x * z - s * y, c * y * z + s * x, 1.0 - c * (x * x + y * y)),
    )


def rpy_to_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rotation matrix ``Rz(yaw) @ Ry(pitch) @ Rx(roll)``; angles in radians."""
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def matrix_to_rpy(R: np.ndarray) -> np.ndarray:
    """``[roll, pitch, yaw]`` in radians of a rotation matrix, inverse of :func:`rpy_to_matrix`.

    pitch is in [-pi/2, pi/2]. At pitch = +-90 deg (gimbal lock) only roll -/+ yaw is
    defined; roll is then set to 0 and the whole rotation about z goes to yaw.
    """
    R = np.asarray(R, dtype=float)
    pitch = np.arctan2(-R[2, 0], np.hypot(R[0, 0], R[1, 0]))
    if np.hypot(R[2, 1], R[2, 2]) < 1e-12:
        # cos(pitch) = 0: R = Rz(yaw -/+ roll) Ry(+-90); choose roll = 0.
        return np.array([0.0, pitch, np.arctan2(-R[0, 1], R[1, 1])])
    roll = np.arctan2(R[2, 1], R[2, 2])
    yaw = np.arctan2(R[1, 0], R[0, 0])
    return np.array([roll, pitch, yaw])


def matrix_to_rpy_many(R: np.ndarray) -> np.ndarray:
    """:func:`matrix_to_rpy` of a stack of rotation matrices, shape (n, 3, 3) -> (n, 3)."""
    R = np.asarray(R, dtype=float)
    pitch = np.arctan2(-R[:, 2, 0], np.hypot(R[:, 0, 0], R[:, 1, 0]))
    locked = np.hypot(R[:, 2, 1], R[:, 2, 2]) < 1e-12
    roll = np.where(locked, 0.0, np.arctan2(R[:, 2, 1], R[:, 2, 2]))
    yaw = np.where(locked, np.arctan2(-R[:, 0, 1], R[:, 1, 1]), np.arctan2(R[:, 1, 0], R[:, 0, 0]))
    return np.stack((roll, pitch, yaw), axis=1)


def pose_to_matrix(pose: Sequence[float] | np.ndarray) -> np.ndarray:
    """4x4 matrix (metres) of a user pose ``[x, y, z, roll, pitch, yaw]`` (mm, deg)."""
    p = np.asarray(pose, dtype=float)
    if p.shape != (6,):
        raise ValueError(f"a pose has 6 values (x y z roll pitch yaw), got shape {p.shape}")
    T = np.eye(4)
    T[:3, :3] = rpy_to_matrix(*np.radians(p[3:]))
    T[:3, 3] = p[:3] * MM
    return T


def _wrap_deg(angles: np.ndarray) -> np.ndarray:
    """Angles (deg) wrapped into (-180, 180]."""
    a = np.mod(np.asarray(angles, dtype=float) + 180.0, 360.0) - 180.0
    return np.where(a <= -180.0, a + 360.0, a)


def matrix_to_pose(T: np.ndarray) -> np.ndarray:
    """User pose ``[x, y, z, roll, pitch, yaw]`` (mm, deg) of a 4x4 matrix in metres.

    Shape (6,); angles in (-180, 180].
    """
    T = np.asarray(T, dtype=float)
    out = np.empty(6)
    out[:3] = T[:3, 3] / MM
    out[3:] = _wrap_deg(np.degrees(matrix_to_rpy(T[:3, :3])))
    return out


def inverse(T: np.ndarray) -> np.ndarray:
    """The inverse of a homogeneous transformation, ``[[R^T, -R^T p], [0, 1]]``: exact for
    a rotation matrix R, where a general matrix inverse would leave rounding in R^T."""
    T = np.asarray(T, dtype=float)
    out = np.eye(4)
    out[:3, :3] = T[:3, :3].T
    out[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return out


def shifted(T: np.ndarray, offset_mm: Sequence[float]) -> np.ndarray:
    """T translated by ``offset_mm`` (dx dy dz, mm) along the base axes, its orientation
    kept (VAL II's SHIFT)."""
    out = np.array(T, dtype=float)
    out[:3, 3] += np.asarray(offset_mm, dtype=float) * MM
    return out


def offset_in_tool(T: np.ndarray, offset: Sequence[float]) -> np.ndarray:
    """``T @ pose_to_matrix(offset)``: the pose moved by an offset given in the frame of T.

    ``offset`` is 3 values (x y z, mm) or 6 (x y z mm, roll pitch yaw deg).
    """
    o = np.asarray(offset, dtype=float)
    if o.shape == (3,):
        o = np.concatenate([o, np.zeros(3)])
    elif o.shape != (6,):
        raise ValueError(f"an offset has 3 or 6 values, got shape {o.shape}")
    return np.asarray(T, dtype=float) @ pose_to_matrix(o)


def rotation_vector(R: np.ndarray) -> np.ndarray:
    """Rotation vector (axis * angle, rad, angle in [0, pi]) of a rotation matrix."""
    R = np.asarray(R, dtype=float)
    skew = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])  # 2 sin(a) axis
    cos_a = (R[0, 0] + R[1, 1] + R[2, 2] - 1.0) * 0.5
    sin_a = 0.5 * np.sqrt(skew @ skew)
    angle = np.arctan2(sin_a, cos_a)
    if angle < _SMALL_ANGLE_RAD:
        return 0.5 * skew
    if cos_a > -0.5:
        # Away from pi, sin(a) is well conditioned.
        return skew * (angle / (2.0 * sin_a))
    # Near pi the skew part vanishes; the axis comes from the symmetric part
    # (R + R^T)/2 - cos(a) I = (1 - cos(a)) axis axis^T, its sign from the skew part.
    sym = 0.5 * (R + R.T) - cos_a * np.eye(3)
    k = int(np.argmax(np.diag(sym)))
    axis = sym[:, k] / np.linalg.norm(sym[:, k])
    if axis @ skew < 0.0:
        axis = -axis
    return axis * angle


def move_in_tool(T: np.ndarray, twist: np.ndarray | Sequence[float]) -> np.ndarray:
    """T moved by a small twist [dp (m), dtheta (rad)] given in T's own (tool) frame."""
    # T @ [[R, dp], [0, 1]] on plain floats: the force loop calls this every 10 ms, and
    # building D and the 4x4 product are a dozen numpy calls for some 60 multiply-adds.
    dx, dy, dz, wx, wy, wz = twist.tolist() if isinstance(twist, np.ndarray) else twist
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = rotation_rows(wx, wy, wz)
    return np.array(
        [
            (a * r00 + b * r10 + c * r20, a * r01 + b * r11 + c * r21, a * r02 + b * r12 + c * r22,
             a * dx + b * dy + c * dz + d)
            for a, b, c, d in T.tolist()
        ]
    )  # fmt: skip


def tool_frame_motion(T0: np.ndarray, T1: np.ndarray) -> np.ndarray:
    """Small motion from T0 to T1 in T0's tool frame: [dp (m), dtheta (rad)]."""
    # plain floats: R0^T (p1 - p0) and six entries of R0^T R1 are a few dozen
    # multiply-adds, cheaper than the numpy calls (the force loop calls this every 10 ms)
    (a0, a1, a2, p0), (b0, b1, b2, q0), (c0, c1, c2, s0) = T0.tolist()[:3]
    (A0, A1, A2, P0), (B0, B1, B2, Q0), (C0, C1, C2, S0) = T1.tolist()[:3]
    d0, d1, d2 = P0 - p0, Q0 - q0, S0 - s0
    # dR[i][j] = column i of R0 . column j of R1
    dR21 = a2 * A1 + b2 * B1 + c2 * C1
    dR12 = a1 * A2 + b1 * B2 + c1 * C2
    dR02 = a0 * A2 + b0 * B2 + c0 * C2
    dR20 = a2 * A0 + b2 * B0 + c2 * C0
    dR10 = a1 * A0 + b1 * B0 + c1 * C0
    dR01 = a0 * A1 + b0 * B1 + c0 * C1
    return np.array(
        (d0 * a0 + d1 * b0 + d2 * c0, d0 * a1 + d1 * b1 + d2 * c1, d0 * a2 + d1 * b2 + d2 * c2,
         0.5 * (dR21 - dR12), 0.5 * (dR02 - dR20), 0.5 * (dR10 - dR01))
    )  # fmt: skip


def pose_error(T_target: np.ndarray, T_actual: np.ndarray) -> np.ndarray:
    """Small-motion twist ``[dp, dtheta]`` (shape (6,)) taking T_actual to T_target.

    dp (m) is the position difference, dtheta (rad) the rotation vector of
    ``R_target @ R_actual.T``; both in the base frame.
    """
    Tt = np.asarray(T_target, dtype=float)
    Ta = np.asarray(T_actual, dtype=float)
    out = np.empty(6)
    out[:3] = Tt[:3, 3] - Ta[:3, 3]
    out[3:] = rotation_vector(Tt[:3, :3] @ Ta[:3, :3].T)
    return out


class PoseInterpolation:
    """:func:`interpolate` from T0 to T1 for many fractions s: the rotations are set up
    once. A straight move evaluates it every 10 ms: R0 Rot(s w) on plain floats
    (:func:`rotation_rows`), where a scipy Rotation product costs tens of microseconds."""

    def __init__(self, T0: np.ndarray, T1: np.ndarray) -> None:
        T0 = np.asarray(T0, dtype=float)
        T1 = np.asarray(T1, dtype=float)
        self._p0 = T0[:3, 3].tolist()
        self._p1 = T1[:3, 3].tolist()
        self._R0 = T0[:3, :3].tolist()
        from scipy.spatial.transform import Rotation  # only for straight moves: a plain run never imports it

        R0 = Rotation.from_matrix(T0[:3, :3])
        self._relative = (R0.inv() * Rotation.from_matrix(T1[:3, :3])).as_rotvec().tolist()

    def __call__(self, s: float) -> np.ndarray:
        wx, wy, wz = (s * w for w in self._relative)
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = rotation_rows(wx, wy, wz)
        return np.array(
            [
                (a * r00 + b * r10 + c * r20, a * r01 + b * r11 + c * r21, a * r02 + b * r12 + c * r22,
                 (1.0 - s) * p0 + s * p1)
                for (a, b, c), p0, p1 in zip(self._R0, self._p0, self._p1, strict=False)  # every 10 ms; 3 rows each
            ]
            + [(0.0, 0.0, 0.0, 1.0)]
        )  # fmt: skip


def interpolate(T0: np.ndarray, T1: np.ndarray, s: float) -> np.ndarray:
    """Pose a fraction s (0 -> T0, 1 -> T1) of the way from T0 to T1.

    Straight line in position, slerp (shortest arc) in orientation.
    """
    return PoseInterpolation(T0, T1)(s)
