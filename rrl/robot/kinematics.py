"""Kinematics of the virtual RIKO 106: the Pinocchio adapter.

This is the only module of rrl that imports pinocchio. It loads the arm from a URDF
(by default the packaged ``riko106.urdf``) and offers forward kinematics, the TCP
Jacobian, inverse kinematics and the limit and singularity checks the controller needs.

Units: metres, radians, seconds. Poses are 4x4 homogeneous matrices in the base frame;
a tool is the 4x4 pose of the TCP in the flange frame. Joint vectors have shape (6,).

Failures are values: :class:`IKResult` with ``ok=False`` and a ``reason`` of
``"unreachable"``, ``"joint_limit"`` or ``"singular"`` (mapped by the controller to
E_UNREACHABLE, E_JOINT_LIMIT, E_SINGULAR) and a ``detail`` a user can act on.

One :class:`Arm` owns one pinocchio ``Data`` scratch buffer: an Arm is not thread safe.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin
from scipy.linalg import lapack

# --- Constants of the virtual RIKO 106 (see docs/robot.md) -------------------------------

# A folded, safe home: upper arm leaning back 20 deg, forearm raised 20 deg, the tool
# pointing straight down with the TCP at (355, 0, 584) mm for the paper's tool, 284 mm
# above the workpiece surface and behind it; the wrist far from J5 = 0.
HOME_Q_DEG = np.array([0.0, -20.0, 0.0, 0.0, 110.0, 0.0])

# The paper's deburring tool, TCP 1 = 0 350 0 0 0 0 (mm, deg, flange frame).
DEBURR_TOOL = np.array([0.0, 350.0, 0.0, 0.0, 0.0, 0.0])

# Height (mm, base frame) of the top surface of the default workpiece.
WORKPIECE_SURFACE_Z_MM = 300.0

# TCP at the start of the deburring path [x y z mm, roll pitch yaw deg], base frame:
# on the workpiece surface, tool y (approach) pointing down (-Z), tool x along base +X.
DEBURR_START_POSE = np.array([450.0, 0.0, WORKPIECE_SURFACE_Z_MM, -90.0, 0.0, 0.0])

# Length (mm) of the deburring path along tool x (= base +X).
DEBURR_PATH_LENGTH_MM = 200.0

# Length (m) dividing the translational rows of the Jacobian before its singular values
# are taken, so they are dimensionless: 1 rad/s of joint rate moving the TCP at
# 1 m/s counts as much as turning it at 1 rad/s. About the reach of the arm.
JACOBIAN_LENGTH_SCALE_M = 1.0

# Below this smallest singular value of the scaled TCP Jacobian the arm is called
# singular (E_SINGULAR). For the RIKO 106 with the paper's tool it corresponds to
# |J5| below about 3 deg (wrist), or the elbow or shoulder equally close to theirs.
SINGULAR_SIGMA_MIN = 0.02

# Frame whose pose is "the flange" in the URDF.
FLANGE_FRAME = "flange"

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_TWO_PI = 2.0 * np.pi
_IK_MAX_ITER = 60  # per start of the full IK
_IK_MAX_STEP_RAD = 0.4  # largest joint change of one full-IK iteration
_IK_STEP_ITER = 3  # Newton iterations of ik_step
_IK_DAMPING = 1e-6  # Levenberg-Marquardt damping floor (scaled, dimensionless^2)


@dataclass(frozen=True)
class JointLimits:
    """Joint position limits (rad) and velocity limits (rad/s), each shape (n,)."""

    lower_rad: np.ndarray
    upper_rad: np.ndarray
    velocity_rad_s: np.ndarray
    effort_nm: np.ndarray = field(default_factory=lambda: np.zeros(0))


@dataclass(frozen=True)
class IKResult:
    """Outcome of an IK request.

    ``q`` (rad) is the solution when ``ok``; on failure it is the best configuration
    found (or None). ``reason`` is None, "unreachable", "joint_limit" or "singular";
    ``detail`` is text for the user.
    """

    q: np.ndarray | None
    ok: bool
    reason: str | None
    detail: str = ""


def _fmt_deg(rad: float) -> str:
    text = f"{np.degrees(rad):.1f}"
    return text[:-2] if text.endswith(".0") else text


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _default_urdf() -> Path:
    return Path(str(resources.files("rrl.robot") / "riko106.urdf"))


class Arm:
    """A 6R arm with a spherical wrist, loaded from a URDF (default: the RIKO 106)."""

    def __init__(self, urdf_path: str | Path | None = None) -> None:
        path = Path(urdf_path) if urdf_path is not None else _default_urdf()
        self._model = pin.buildModelFromUrdf(str(path))
        self._data = self._model.createData()
        if self._model.nq != 6 or self._model.nv != 6:
            raise ValueError(f"{path}: expected a 6-joint arm, got nq = {self._model.nq}")
        if not self._model.existFrame(FLANGE_FRAME):
            raise ValueError(f"{path}: no frame named '{FLANGE_FRAME}'")
        self._flange_id = self._model.getFrameId(FLANGE_FRAME)
        self.n_joints: int = 6
        self.limits = JointLimits(
            lower_rad=np.array(self._model.lowerPositionLimit, dtype=float),
            upper_rad=np.array(self._model.upperPositionLimit, dtype=float),
            velocity_rad_s=np.array(self._model.velocityLimit, dtype=float),
            effort_nm=np.array(self._model.effortLimit, dtype=float),
        )
        self.home_q: np.ndarray = np.radians(HOME_Q_DEG)
        self._row_scale = np.array([1.0 / JACOBIAN_LENGTH_SCALE_M] * 3 + [1.0] * 3)
        self._measure_reach()

    # --- geometry ---------------------------------------------------------------------

    def _measure_reach(self) -> None:
        """Shoulder and reach of the wrist centre, from the joint origins at q = 0.

        The wrist centre is the origin of joint 6 (on the J4, J5, J6 axes); it is fixed
        in the flange frame, so a target and a tool give it directly. Its distance from
        the circle the shoulder (J2) describes about J1 is at most upper arm + forearm.
        """
        pin.forwardKinematics(self._model, self._data, np.zeros(6))
        origin = [self._data.oMi[j].translation.copy() for j in range(1, 7)]
        axis1 = self._data.oMi[1].rotation[:, 2]  # URDF J1 axis is z of its frame
        shoulder = origin[1]
        along = (shoulder - origin[0]) @ axis1
        self._shoulder_centre = origin[0] + along * axis1  # on the J1 axis
        self._shoulder_offset_m = float(np.linalg.norm(shoulder - self._shoulder_centre))
        self._reach_m = float(np.linalg.norm(origin[2] - origin[1]) + np.linalg.norm(origin[5] - origin[2]))
        pin.updateFramePlacement(self._model, self._data, self._flange_id)
        T_flange = self._data.oMf[self._flange_id]
        self._wrist_in_flange = T_flange.rotation.T @ (origin[5] - T_flange.translation)

    @property
    def reach_m(self) -> float:
        """Largest distance (m) of the wrist centre from the shoulder circle."""
        return self._reach_m

    def wrist_centre(self, target: np.ndarray, tool: np.ndarray) -> np.ndarray:
        """Base-frame position (m) of the wrist centre when the TCP is at target."""
        T_flange = target @ np.linalg.inv(tool)
        return T_flange[:3, :3] @ self._wrist_in_flange + T_flange[:3, 3]

    def _reach_problem(self, target: np.ndarray, tool: np.ndarray) -> str | None:
        w = self.wrist_centre(target, tool) - self._shoulder_centre
        radial = np.hypot(w[0], w[1])
        # Distance from the nearest point of the shoulder circle (J1 axis along base z).
        dist = float(np.hypot(radial - self._shoulder_offset_m, w[2]))
        if dist > self._reach_m * (1.0 + 1e-9):
            return (
                f"wrist centre {dist * 1000:.0f} mm from the shoulder, "
                f"the arm reaches {self._reach_m * 1000:.0f} mm"
            )
        return None

    # --- forward kinematics and Jacobian ---------------------------------------------

    def flange(self, q: np.ndarray) -> np.ndarray:
        """4x4 pose (m) of the flange in the base frame."""
        pin.forwardKinematics(self._model, self._data, q)
        return pin.updateFramePlacement(self._model, self._data, self._flange_id).homogeneous

    def tcp(self, q: np.ndarray, tool: np.ndarray) -> np.ndarray:
        """4x4 pose (m) of the TCP in the base frame: flange(q) @ tool."""
        return self.flange(q) @ tool

    def tcp_and_jacobian(self, q: np.ndarray, tool: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """TCP pose (4x4, m) and its 6x6 Jacobian.

        Rows are vx vy vz (m/s) wx wy wz (rad/s) of the TCP point, in the base frame
        (pinocchio's LOCAL_WORLD_ALIGNED); columns are the joints (per rad/s).
        """
        J = pin.computeFrameJacobian(self._model, self._data, q, self._flange_id, _LWA)
        M = self._data.oMf[self._flange_id]
        R = M.rotation
        T = np.empty((4, 4))
        T[:3, :3] = R @ tool[:3, :3]
        r = R @ tool[:3, 3]  # flange origin -> TCP, base frame
        T[:3, 3] = M.translation + r
        T[3] = (0.0, 0.0, 0.0, 1.0)
        # v_tcp = v_flange + w x r
        J[:3] -= _skew(r) @ J[3:]
        return T, J

    def sigma_min(self, q: np.ndarray, tool: np.ndarray) -> float:
        """Smallest singular value of the TCP Jacobian with translational rows divided
        by JACOBIAN_LENGTH_SCALE_M (dimensionless). Compare with SINGULAR_SIGMA_MIN."""
        _, J = self.tcp_and_jacobian(q, tool)
        return self._sigma_min_of(J)

    def _sigma_min_of(self, J: np.ndarray) -> float:
        s = lapack.dgesvd(self._row_scale[:, None] * J, compute_uv=0)[1]
        return float(s[-1])

    # --- limits -----------------------------------------------------------------------

    def within_limits(self, q: np.ndarray) -> bool:
        """True when every joint is inside its position limits."""
        return bool(np.all(q >= self.limits.lower_rad) and np.all(q <= self.limits.upper_rad))

    def limit_violation(self, q: np.ndarray) -> tuple[int, float, float] | None:
        """(joint index from 0, value rad, violated limit rad) of the worst violation, or None."""
        below = self.limits.lower_rad - q
        above = q - self.limits.upper_rad
        excess = np.maximum(below, above)
        i = int(np.argmax(excess))
        if excess[i] <= 0.0:
            return None
        limit = self.limits.lower_rad[i] if below[i] > 0.0 else self.limits.upper_rad[i]
        return i, float(q[i]), float(limit)

    def limit_detail(self, q: np.ndarray) -> str:
        """User text for the worst limit violation of q ("" when within limits)."""
        v = self.limit_violation(q)
        if v is None:
            return ""
        i, value, limit = v
        return f"joint {i + 1} at {_fmt_deg(value)} deg, limit {_fmt_deg(limit)} deg"

    # --- inverse kinematics -----------------------------------------------------------

    def _error(self, target: np.ndarray, T: np.ndarray) -> np.ndarray:
        e = np.empty(6)
        e[:3] = target[:3, 3] - T[:3, 3]
        e[3:] = pin.log3(target[:3, :3] @ T[:3, :3].T)
        return e

    def _judge(self, q: np.ndarray, J: np.ndarray) -> IKResult:
        """Result for a configuration that reaches the target: check limits, singularity."""
        if not self.within_limits(q):
            return IKResult(q, False, "joint_limit", self.limit_detail(q))
        sigma = self._sigma_min_of(J)
        if sigma < SINGULAR_SIGMA_MIN:
            return IKResult(q, False, "singular", self._singular_detail(q, sigma))
        return IKResult(q, True, None)

    def _singular_detail(self, q: np.ndarray, sigma: float) -> str:
        text = f"sigma_min {sigma:.4f} below {SINGULAR_SIGMA_MIN}"
        if abs(np.sin(q[4])) < 0.1:
            text += f" (wrist: joint 5 at {_fmt_deg(q[4])} deg, keep it away from 0)"
        return text

    def ik_step(self, target: np.ndarray, tool: np.ndarray, q_near: np.ndarray) -> IKResult:
        """IK for a target within a few mm / deg of tcp(q_near): up to 3 Newton steps.

        Converges to tol 1e-7 m / 1e-7 rad for such targets; no branch change, no
        restarts. A target further away may fail with reason "unreachable".
        """
        q = np.array(q_near, dtype=float)
        for _ in range(_IK_STEP_ITER):
            T, J = self.tcp_and_jacobian(q, tool)
            e = self._error(target, T)
            if abs(e[0]) < 1e-7 and abs(e[1]) < 1e-7 and abs(e[2]) < 1e-7 and e[3:] @ e[3:] < 1e-14:
                return self._judge(q, J)
            _, _, dq, info = lapack.dgesv(J, e)
            if info != 0:
                return IKResult(q, False, "singular", self._singular_detail(q, 0.0))
            q = q + dq
        T, J = self.tcp_and_jacobian(q, tool)
        e = self._error(target, T)
        if np.all(np.abs(e[:3]) < 1e-7) and e[3:] @ e[3:] < 1e-14:
            return self._judge(q, J)
        sigma = self._sigma_min_of(J)
        if sigma < SINGULAR_SIGMA_MIN:
            return IKResult(q, False, "singular", self._singular_detail(q, sigma))
        problem = self._reach_problem(target, tool)
        return IKResult(
            q,
            False,
            "unreachable",
            problem or f"target not reached from the current pose ({np.linalg.norm(e[:3]) * 1000:.3f} mm off)",
        )

    def _solve_from(
        self, target: np.ndarray, tool: np.ndarray, start: np.ndarray, tol_m: float, tol_rad: float
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """Damped Newton (Levenberg-Marquardt) from one start: (q, J) on convergence."""
        q = np.array(start, dtype=float)
        W = self._row_scale
        for _ in range(_IK_MAX_ITER):
            T, J = self.tcp_and_jacobian(q, tool)
            e = self._error(target, T)
            if np.linalg.norm(e[:3]) < tol_m and np.linalg.norm(e[3:]) < tol_rad:
                return q, J
            Js = W[:, None] * J
            es = W * e
            # Damping grows with the error: full Newton near the solution, gradient-like
            # far from it or near a singularity.
            lam = _IK_DAMPING + 1e-3 * float(es @ es)
            _, _, y, info = lapack.dgesv(Js @ Js.T + lam * np.eye(6), es)
            if info != 0:
                return None
            dq = Js.T @ y
            biggest = np.max(np.abs(dq))
            if biggest > _IK_MAX_STEP_RAD:
                dq *= _IK_MAX_STEP_RAD / biggest
            q = q + dq
        return None

    def _into_limits(self, q: np.ndarray, seed: np.ndarray) -> np.ndarray:
        """q with each joint shifted by whole turns to lie within limits, nearest the seed."""
        q = q.copy()
        lo, hi = self.limits.lower_rad, self.limits.upper_rad
        for i in range(6):
            best = None
            for k in range(-2, 3):
                v = q[i] + k * _TWO_PI
                inside = lo[i] <= v <= hi[i]
                # Key: inside first, then nearest the seed.
                key = (not inside, abs(v - seed[i]))
                if best is None or key < best[0]:
                    best = (key, v)
            q[i] = best[1]
        return q

    def _restarts(self, target: np.ndarray, tool: np.ndarray) -> list[np.ndarray]:
        """Deterministic starts covering the arm's branches: J1 facing or turned away
        from the wrist centre, elbow above or below, wrist flipped or not."""
        w = self.wrist_centre(target, tool)
        facing = float(np.arctan2(w[1], w[0]))
        starts = [self.home_q.copy()]
        for q1 in (facing, facing + np.pi):
            for q2, q3 in ((0.3, 0.3), (0.8, -2.2)):
                for q5 in (1.2, -1.2):
                    starts.append(np.array([q1, q2, q3, 0.0, q5, 0.0]))
        return starts

    def ik(
        self,
        target: np.ndarray,
        tool: np.ndarray,
        seed: np.ndarray,
        *,
        tol_m: float = 1e-7,
        tol_rad: float = 1e-7,
    ) -> IKResult:
        """Joint angles putting the TCP at target (4x4, m, base frame).

        Tries the seed first, then deterministic restarts (home, each arm branch), and
        returns the valid solution nearest the seed (max joint difference). On failure
        the reason is "unreachable" (no configuration reaches the pose), "joint_limit"
        (only configurations outside the limits do) or "singular".
        """
        target = np.asarray(target, dtype=float)
        tool = np.asarray(tool, dtype=float)
        seed = np.asarray(seed, dtype=float)
        problem = self._reach_problem(target, tool)
        if problem is not None:
            return IKResult(None, False, "unreachable", problem)

        rejected: list[IKResult] = []
        valid: list[np.ndarray] = []

        def consider(start: np.ndarray) -> None:
            found = self._solve_from(target, tool, start, tol_m, tol_rad)
            if found is None:
                return
            q, J = found
            result = self._judge(self._into_limits(q, seed), J)
            if result.ok:
                valid.append(result.q)
            else:
                rejected.append(result)

        consider(seed)
        # A seed that converges close by is the branch the user is on: no restarts.
        if valid and np.max(np.abs(valid[0] - seed)) < 0.5 * np.pi:
            return IKResult(valid[0], True, None)
        for start in self._restarts(target, tool):
            consider(start)
        if valid:
            best = min(valid, key=lambda q: float(np.max(np.abs(q - seed))))
            return IKResult(best, True, None)
        for reason in ("singular", "joint_limit"):
            found = [r for r in rejected if r.reason == reason]
            if found:
                best = min(found, key=lambda r: float(np.max(np.abs(r.q - seed))))
                return best
        return IKResult(None, False, "unreachable", "no joint configuration reaches this pose")
