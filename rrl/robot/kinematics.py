"""Kinematics of the virtual RIKO 106: the Pinocchio adapter.

This is the only module of rrl that computes kinematics with pinocchio (rrl.view
imports it too, for the URDF's visual geometry and its visualizer only). It loads the
arm from a URDF (by default the packaged ``riko106.urdf``) and offers forward
kinematics, the TCP Jacobian, inverse kinematics and the limit and singularity checks
the controller needs.

Units: metres, radians, seconds. Poses are 4x4 homogeneous matrices in the base frame;
a tool is the 4x4 pose of the TCP in the flange frame. Joint vectors have shape (6,).

Failures are values: :class:`IKResult` with ``ok=False`` and a ``reason`` of
``"unreachable"``, ``"joint_limit"`` or ``"singular"`` (mapped by the controller to
E_UNREACHABLE, E_JOINT_LIMIT, E_SINGULAR) and a ``detail`` a user can act on.

One :class:`Arm` owns one pinocchio ``Data`` scratch buffer: an Arm is not thread safe.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin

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
# |J5| below about 3.4 deg (wrist), the elbow within about 7 deg of stretched, or the
# wrist centre close to the J1 axis (shoulder).
SINGULAR_SIGMA_MIN = 0.02

# Frame whose pose is "the flange" in the URDF.
FLANGE_FRAME = "flange"

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_LOCAL = pin.ReferenceFrame.LOCAL
_TWO_PI = 2.0 * np.pi
_IK_MAX_ITER = 40  # per start of the full IK (converging starts need about 25 at most)
_IK_MAX_STEP_RAD = 0.4  # largest joint change of one full-IK iteration
_IK_STEP_ITER = 3  # Newton iterations of ik_step
_IK_STEP_TOL_SQ = 1e-14  # ik_step: |[dp m, dtheta rad]|^2 at convergence (1e-7 each)
# ik_step: |dq|^2 (rad^2) of a Newton step small enough that the error it leaves needs no
# check. The step removes the linear part of the error; what is left is bounded by the
# second derivative of the TCP pose in q: |e_next| <= c |dq|^2 with c below
# _IK_STEP_CURVATURE over the workspace with the paper's tool (random configurations with
# sigma_min >= 0.02 and targets a few mm / mrad away; tests/test_kinematics.py checks
# it). Steps with c |dq|^2 below half the tolerance (|dq| < 9e-5 rad) are accepted
# unchecked: in the force loop that is most second steps, and the first from a seed
# predicted with the last J^-1 (rrl.sim.controller.Controller.solve).
_IK_STEP_CURVATURE = 6.0
_IK_STEP_SMALL_STEP_SQ = 0.5 * math.sqrt(_IK_STEP_TOL_SQ) / _IK_STEP_CURVATURE
_IK_DAMPING = 1e-6  # Levenberg-Marquardt damping floor (scaled, dimensionless^2)


@dataclass(frozen=True)
class JointLimits:
    """Joint position limits (rad), velocity limits (rad/s), efforts (N m); shape (n,)."""

    lower_rad: np.ndarray
    upper_rad: np.ndarray
    velocity_rad_s: np.ndarray
    effort_nm: np.ndarray = field(default_factory=lambda: np.zeros(0))


class IKResult(NamedTuple):
    """Outcome of an IK request.

    ``q`` (rad) is the solution when ``ok``; on failure it is the best configuration
    found (or None). ``reason`` is None, "unreachable", "joint_limit" or "singular";
    ``detail`` is text for the user. ``jacobian_inverse``: from :meth:`Arm.ik_step`, the
    inverse of the TCP-frame Jacobian at its last linearisation (next to ``q``): a
    caller tracking a path seeds the next step with ``q + jacobian_inverse @ twist``.
    (A NamedTuple: the 10 ms loop makes one per period, and a frozen dataclass costs
    several times as much to create.)
    """

    q: np.ndarray | None
    ok: bool
    reason: str | None
    detail: str = ""
    jacobian_inverse: np.ndarray | None = None


@functools.cache
def _lapack() -> Any:
    """scipy's LAPACK wrappers, imported on first use: a plain run that never solves a
    pose needs no scipy.linalg, and an import statement in the 10 ms loop costs as
    much as the solve it serves (the import machinery runs on every execution)."""
    from scipy.linalg import lapack

    return lapack


def _fmt_deg(rad: float) -> str:
    text = f"{np.degrees(rad):.1f}"
    return text[:-2] if text.endswith(".0") else text


def _default_urdf() -> Path:
    return Path(str(resources.files("rrl.robot") / "riko106.urdf"))


class Arm:
    """A 6R arm with a spherical wrist, loaded from a URDF (default: the RIKO 106)."""

    def __init__(self, urdf_path: str | Path | None = None) -> None:
        path = Path(urdf_path) if urdf_path is not None else _default_urdf()
        self._model = pin.buildModelFromUrdf(str(path))
        if self._model.nq != 6 or self._model.nv != 6:
            raise ValueError(f"{path}: expected a 6-joint arm, got nq = {self._model.nq}")
        if not self._model.existFrame(FLANGE_FRAME):
            raise ValueError(f"{path}: no frame named '{FLANGE_FRAME}'")
        self._flange_id = self._model.getFrameId(FLANGE_FRAME)
        # The TCP is an extra frame on the flange's parent joint; its placement is
        # updated when the tool changes, so pinocchio computes TCP pose and Jacobian
        # directly (no per-call numpy work for the tool).
        flange = self._model.frames[self._flange_id]
        self._flange_in_joint = pin.SE3(flange.placement)
        self._tcp_id = self._model.addFrame(
            pin.Frame("tcp", flange.parentJoint, self._flange_id, flange.placement, pin.FrameType.OP_FRAME)
        )
        self._data = self._model.createData()
        self._tool_key = np.eye(4).tobytes()
        self.n_joints: int = 6
        self.limits = JointLimits(
            lower_rad=np.array(self._model.lowerPositionLimit, dtype=float),
            upper_rad=np.array(self._model.upperPositionLimit, dtype=float),
            velocity_rad_s=np.array(self._model.velocityLimit, dtype=float),
            effort_nm=np.array(self._model.effortLimit, dtype=float),
        )
        self.home_q: np.ndarray = np.radians(HOME_Q_DEG)
        self._row_scale = np.array([1.0 / JACOBIAN_LENGTH_SCALE_M] * 3 + [1.0] * 3)
        self._newton_rhs = np.hstack([np.zeros((6, 1)), np.eye(6)])
        #: the position limits as lists of floats (rad), for checks on plain floats
        self.lower_list_rad: list[float] = self.limits.lower_rad.tolist()
        self.upper_list_rad: list[float] = self.limits.upper_rad.tolist()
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
        axis1 = self._data.oMi[1].rotation[:, 2].copy()  # URDF J1 axis is z of its frame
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
            return f"wrist centre {dist * 1000:.0f} mm from the shoulder, the arm reaches {self._reach_m * 1000:.0f} mm"
        return None

    # --- forward kinematics and Jacobian ---------------------------------------------

    def _use_tool(self, tool: np.ndarray) -> None:
        key = tool.tobytes()
        if key != self._tool_key:
            self._model.frames[self._tcp_id].placement = self._flange_in_joint * pin.SE3(tool)
            self._tool_key = key

    def flange(self, q: np.ndarray) -> np.ndarray:
        """4x4 pose (m) of the flange in the base frame."""
        pin.forwardKinematics(self._model, self._data, q)
        return pin.updateFramePlacement(self._model, self._data, self._flange_id).homogeneous

    def tcp(self, q: np.ndarray, tool: np.ndarray) -> np.ndarray:
        """4x4 pose (m) of the TCP in the base frame: flange(q) @ tool."""
        self._use_tool(np.asarray(tool, dtype=float))
        pin.forwardKinematics(self._model, self._data, q)
        return pin.updateFramePlacement(self._model, self._data, self._tcp_id).homogeneous

    def tcp_and_jacobian(self, q: np.ndarray, tool: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """TCP pose (4x4, m) and its 6x6 Jacobian.

        Rows are vx vy vz (m/s) wx wy wz (rad/s) of the TCP point, in the base frame
        (pinocchio's LOCAL_WORLD_ALIGNED); columns are the joints (per rad/s).
        Both arrays are new on every call.
        """
        self._use_tool(np.asarray(tool, dtype=float))
        J = pin.computeFrameJacobian(self._model, self._data, q, self._tcp_id, _LWA)
        # the frame's pose again from the joint placements computeFrameJacobian left (the
        # same product, bit for bit): reading data.oMf builds a proxy of the whole list
        return pin.updateFramePlacement(self._model, self._data, self._tcp_id).homogeneous, J

    def sigma_min(self, q: np.ndarray, tool: np.ndarray) -> float:
        """Smallest singular value of the TCP Jacobian with translational rows divided
        by JACOBIAN_LENGTH_SCALE_M (dimensionless). Compare with SINGULAR_SIGMA_MIN."""
        _, J = self.tcp_and_jacobian(q, tool)
        return self._sigma_min_of(J)

    def _sigma_min_of(self, J: np.ndarray) -> float:
        lapack = _lapack()

        if JACOBIAN_LENGTH_SCALE_M != 1.0:
            J = self._row_scale[:, None] * J
        return float(lapack.dgesvd(J, compute_uv=0)[1][-1])

    # --- limits -----------------------------------------------------------------------

    def within_limits(self, q: np.ndarray | list[float]) -> bool:
        """True when every joint is inside its position limits (``q`` an array, or the
        joint angles as a list of floats: the 10 ms loop has them as one already)."""
        # A Python loop over 6 floats is faster here than numpy's vectorised compare; strict=False:
        # called every 10 ms, and q has the 6 joints (the motions build it).
        values = q if isinstance(q, list) else np.asarray(q).tolist()
        for lo, x, hi in zip(self.lower_list_rad, values, self.upper_list_rad, strict=False):
            if x < lo or x > hi:
                return False
        return True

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
            return text + f" (wrist: joint 5 at {_fmt_deg(q[4])} deg, keep it away from 0)"
        return text + " (arm stretched, or wrist centre above the base axis: move the target)"

    def ik_step(self, target: np.ndarray, tool: np.ndarray, q_near: np.ndarray) -> IKResult:
        """IK for a target within a few mm / deg of tcp(q_near): up to 3 Newton steps.

        Reaches the target within 1e-7 m / 1e-7 rad for such targets, on the branch of
        q_near (no restarts). A target further away may fail with "unreachable".
        """
        lapack = _lapack()

        self._use_tool(np.asarray(tool, dtype=float))
        model, data, frame = self._model, self._data, self._tcp_id
        # Newton on the error log6(T^-1 T_target) (TCP frame) with the LOCAL Jacobian:
        # pinocchio calls only. Near the solution this error is the base-frame
        # [dp, dtheta] rotated into the tool frame, so the tolerance means the same.
        M_target = pin.SE3(np.asarray(target, dtype=float))
        q = np.array(q_near, dtype=float)
        rhs = self._newton_rhs  # [error | identity]: one solve gives the step and J^-1
        J_inv = None
        for iteration in range(_IK_STEP_ITER + 1):
            pin.computeJointJacobians(model, data, q)  # also the joint placements
            M = pin.updateFramePlacement(model, data, frame)
            J = pin.getFrameJacobian(model, data, frame, _LOCAL)
            error = pin.log6(M.actInv(M_target))  # keeps alive the memory e points into
            e = error.vector
            e_sq = e.dot(e)
            if e_sq < _IK_STEP_TOL_SQ:
                return self._step_result(q, J, J_inv)
            if iteration == _IK_STEP_ITER:
                break
            rhs[:, 0] = e
            _, _, x, info = lapack.dgesv(J, rhs)
            if info != 0:
                return IKResult(q, False, "singular", self._singular_detail(q, 0.0))
            dq = x[:, 0]
            q += dq
            J_inv = x[:, 1:]
            if dq.dot(dq) < _IK_STEP_SMALL_STEP_SQ:
                # Newton converges quadratically: the error this step leaves is far
                # inside the tolerance (see _IK_STEP_SMALL_STEP_SQ); no need to evaluate it.
                return self._step_result(q, J, J_inv)
        sigma = self._sigma_min_of(J)
        if sigma < SINGULAR_SIGMA_MIN:
            return IKResult(q, False, "singular", self._singular_detail(q, sigma))
        problem = self._reach_problem(target, tool)
        return IKResult(
            q,
            False,
            "unreachable",
            problem or f"target not reached from the current pose ({np.sqrt(e_sq) * 1000:.3f} mm off)",
        )

    def _step_result(self, q: np.ndarray, J: np.ndarray, J_inv: np.ndarray | None) -> IKResult:
        """Judge an ik_step solution; J (any frame) and J^-1 from the last linearisation."""
        if not self.within_limits(q):
            return IKResult(q, False, "joint_limit", self.limit_detail(q))
        if J_inv is not None:
            # sigma_min >= 1 / ||J^-1||_F (Frobenius norm >= spectral norm): a cheap proof
            # of being far from a singularity; the SVD is needed only close to one.
            scaled = J_inv / self._row_scale if JACOBIAN_LENGTH_SCALE_M != 1.0 else J_inv
            flat = scaled.ravel("K")  # J^-1 is a column block of LAPACK's (Fortran) output: no copy
            if flat.dot(flat) * SINGULAR_SIGMA_MIN**2 <= 1.0:
                return IKResult(q, True, None, "", J_inv)
        sigma = self._sigma_min_of(J)
        if sigma < SINGULAR_SIGMA_MIN:
            return IKResult(q, False, "singular", self._singular_detail(q, sigma))
        return IKResult(q, True, None, "", J_inv)

    def _solve_from(
        self, M_target: pin.SE3, start: np.ndarray, tol_m: float, tol_rad: float
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """Damped Newton (Levenberg-Marquardt) from one start: (q, J) on convergence.

        The tool must already be set (_use_tool). Error and Jacobian as in ik_step.
        """
        lapack = _lapack()

        model, data, frame = self._model, self._data, self._tcp_id
        q = np.array(start, dtype=float)
        W = self._row_scale
        eye = np.eye(6)
        tol_m_sq, tol_rad_sq = tol_m * tol_m, tol_rad * tol_rad
        for _ in range(_IK_MAX_ITER):
            pin.computeJointJacobians(model, data, q)
            M = pin.updateFramePlacement(model, data, frame)
            J = pin.getFrameJacobian(model, data, frame, _LOCAL)
            error = pin.log6(M.actInv(M_target))
            linear, angular = error.linear, error.angular
            if linear.dot(linear) < tol_m_sq and angular.dot(angular) < tol_rad_sq:
                return q, J
            Js = W[:, None] * J
            es = W * error.vector
            # Damping grows with the error: Newton near the solution, gradient-like far
            # from it or near a singularity.
            lam = _IK_DAMPING + 1e-3 * float(es @ es)
            _, _, y, info = lapack.dgesv(Js @ Js.T + lam * eye, es)
            if info != 0:
                return None
            dq = Js.T @ y
            biggest = np.max(np.abs(dq))
            if biggest > _IK_MAX_STEP_RAD:
                dq *= _IK_MAX_STEP_RAD / biggest
            q += dq
        return None

    def _wrist_flip(
        self, q: np.ndarray, M_target: pin.SE3, tol_m: float, tol_rad: float
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """The other wrist branch of a solution: (J4 + pi, -J5, J6 + pi) gives the same
        flange pose when J4 and J6 are parallel at J5 = 0 and J5 is normal to both.
        Checked by forward kinematics, so an arm without that wrist just gets None."""
        flipped = q.copy()
        flipped[3] += np.pi
        flipped[4] = -flipped[4]
        flipped[5] += np.pi
        model, data, frame = self._model, self._data, self._tcp_id
        pin.computeJointJacobians(model, data, flipped)
        M = pin.updateFramePlacement(model, data, frame)
        error = pin.log6(M.actInv(M_target))
        linear, angular = error.linear, error.angular
        if linear.dot(linear) < tol_m * tol_m and angular.dot(angular) < tol_rad * tol_rad:
            return flipped, pin.getFrameJacobian(model, data, frame, _LOCAL)
        return None

    def _into_limits(self, q: np.ndarray, seed: np.ndarray) -> np.ndarray:
        """q with each joint shifted by whole turns to lie within limits, nearest the seed."""
        q = q.copy()
        lo, hi = self.limits.lower_rad, self.limits.upper_rad
        for i in range(6):
            best: tuple[tuple[bool, float], float] | None = None
            for k in range(-2, 3):
                v = q[i] + k * _TWO_PI
                inside = lo[i] <= v <= hi[i]
                # Key: inside first, then nearest the seed.
                key = (not inside, abs(v - seed[i]))
                if best is None or key < best[0]:
                    best = (key, v)
            assert best is not None  # five candidates were weighed
            q[i] = best[1]
        return q

    def _restarts(self, target: np.ndarray, tool: np.ndarray) -> list[np.ndarray]:
        """Deterministic starts covering the arm's branches: J1 facing or turned away
        from the wrist centre, elbow above or below, wrist flipped or not."""
        w = self.wrist_centre(target, tool)
        facing = float(np.arctan2(w[1], w[0]))
        starts = [self.home_q.copy()]
        for q1 in (facing, facing + np.pi):
            for q2, q3 in ((0.3, 0.3), (0.8, -2.2), (-0.8, -1.8)):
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

        self._use_tool(tool)
        M_target = pin.SE3(target)
        rejected: list[IKResult] = []
        valid: list[np.ndarray] = []

        def consider(start: np.ndarray) -> None:
            found = self._solve_from(M_target, start, tol_m, tol_rad)
            if found is None:
                return
            q, J = found
            candidates = [(q, J)]
            flipped = self._wrist_flip(q, M_target, tol_m, tol_rad)
            if flipped is not None:
                candidates.append(flipped)
            for q, J in candidates:
                result = self._judge(self._into_limits(q, seed), J)
                if result.ok and result.q is not None:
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
                return min(found, key=lambda r: float(np.max(np.abs(r.q - seed))))
        return IKResult(None, False, "unreachable", "no joint configuration reaches this pose")
