"""The single-joint servo of the RIKO 106 (paper section 2.1), discretised exactly.

One joint is a DC motor behind a gear, an analog PI velocity loop with a tachometer on
the motor shaft, and the axis computer's digital position loop (P gain plus velocity
feed-forward) sampled every 1.6 ms::

    H θ'' + B θ' = K_i i + n τ_ext        motor, θ motor angle (rad)
    i = (V − K_b θ') / R                  armature current (A)
    V = K_v e + K_vi ∫e                   analog PI velocity controller (V)
    e = u − K_t θ'                        velocity error (V)
    q = n θ                               joint angle (rad)
    u = K_p (q_d − q) + K_u q̇_d           digital position loop, held between samples

``τ_ext`` is the external torque acting on the joint, joint side, in Nm, positive in
the direction of +q (a contact that pushes back on the joint gives τ_ext < 0 when
q > q_c). The gear passes ``n τ_ext`` to the motor shaft. The paper writes the load
as ``−n τ``, with τ the torque the joint exerts; the two are the same physics.

The continuous plant has state ``x = [θ, θ', ∫e]`` and inputs ``[u, τ_ext]``. It is
linear, so with u and τ_ext held over a step the exact solution is the zero-order-hold
discretisation ``x(t+h) = Φ(h) x(t) + Γ(h) [u, τ]``, computed once with the matrix
exponential for every step length ``k · 0.4 ms``, k = 1..max_ticks.

How the ambiguous parameters of the paper are read is documented in docs/model.md.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from rrl.sim.clock import TICK_S  # the base tick, defined once


@dataclass(frozen=True)
class ServoParams:
    """Parameters of one joint servo, SI units (symbols of the paper, section 2.1).

    Fields and units:
      gear         n, joint rad per motor rad (1/70)
      k_p          position gain, V/rad of joint error (printed "1100 1/s")
      k_u          velocity feed-forward gain, V per rad/s of desired joint speed
      k_v          P gain of the velocity loop, V/V (printed "Vs/rad")
      k_vi         I gain of the velocity loop, V/(V s) = 1/s (printed "V/rad")
      k_t          tachometer gain, V s/rad of motor speed (printed "V/rad3")
      k_i          torque constant, Nm/A
      k_b          back-EMF constant, V s/rad
      resistance   armature resistance, Ohm
      damping      effective viscous damping at the motor, Nm s/rad
      inertia      effective inertia at the motor, kg m^2 (= Nm s^2/rad)
      coulomb_friction  Coulomb friction of the gear, Nm at the joint (0 = off); it acts
                   on the motor shaft as gear * coulomb_friction (docs/model.md, section 8)
      backlash     total play of the gear, rad at the joint (0 = off): the link angle
                   lies within ±backlash/2 of gear * θ (docs/model.md, section 8)

    Either nonlinearity makes the joint nonlinear (:attr:`JointServos.is_linear`);
    the linear model (design, frame stepping) ignores them.
    """

    gear: float = 1.0 / 70.0
    k_p: float = 1100.0
    k_u: float = 0.031831 * 70.0
    k_v: float = 1000.0
    k_vi: float = 5000.0
    k_t: float = 0.031831
    k_i: float = 0.23
    k_b: float = 0.101
    resistance: float = 0.91
    damping: float = 0.0003
    inertia: float = 0.00046
    coulomb_friction: float = 0.0
    backlash: float = 0.0

    def __post_init__(self) -> None:
        for name in ("gear", "k_v", "k_vi", "k_t", "k_i", "resistance", "inertia"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"ServoParams.{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("coulomb_friction", "backlash"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"ServoParams.{name} must be >= 0, got {getattr(self, name)!r}")

    @property
    def is_linear(self) -> bool:
        """False when Coulomb friction or backlash is on."""
        return self.coulomb_friction == 0.0 and self.backlash == 0.0


def paper_joint3(*, coulomb_friction: float = 0.0, backlash: float = 0.0) -> ServoParams:
    """Joint 3 of the paper's table, with K_u read as perfect feed-forward K_t / n.

    ``coulomb_friction`` (Nm at the joint) and ``backlash`` (rad at the joint) add the
    gear's nonlinearities, which the paper's model leaves out (0 = off)."""
    return ServoParams(coulomb_friction=coulomb_friction, backlash=backlash)


# --- continuous model -------------------------------------------------------------


def plant_matrices(p: ServoParams) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of the plant, state [θ rad, θ' rad/s, ∫e V s], inputs [u V, τ_ext Nm]."""
    h, r = p.inertia, p.resistance
    a = np.array(
        [
            [0.0, 1.0, 0.0],
            [0.0, -(p.damping + p.k_i * (p.k_b + p.k_v * p.k_t) / r) / h, p.k_i * p.k_vi / (r * h)],
            [0.0, -p.k_t, 0.0],
        ]
    )
    b = np.array(
        [
            [0.0, 0.0],
            [p.k_i * p.k_v / (r * h), p.gear / h],
            [1.0, 0.0],
        ]
    )
    return a, b


def closed_loop_matrices(p: ServoParams) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) with the position loop closed in analog form (the paper's assumption).

    Same state as :func:`plant_matrices`; inputs [q_d rad, q̇_d rad/s, τ_ext Nm].
    Its eigenvalues are the roots of W(s) of eq. (8).
    """
    a, b = plant_matrices(p)
    bu, bt = b[:, 0], b[:, 1]
    # u = K_p (q_d - n θ) + K_u q̇_d
    a_cl = a - p.k_p * p.gear * np.outer(bu, [1.0, 0.0, 0.0])
    b_cl = np.column_stack([p.k_p * bu, p.k_u * bu, bt])
    return a_cl, b_cl


def position_loop_ss(p: ServoParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, b, c) of G1(s) = q/q_d with the feed-forward K_u s q_d folded into the state.

    With x̃ = x − K_u b_u q_d the derivative input disappears (the feed-forward's
    first-state entry is zero, so q = c x̃ exactly). Well scaled, unlike a companion form.
    """
    a_cl, b_cl = closed_loop_matrices(p)
    b_ff = b_cl[:, 1]
    b = a_cl @ b_ff + b_cl[:, 0]
    c = np.array([p.gear, 0.0, 0.0])
    return a_cl, b, c


def w_polynomial(p: ServoParams) -> np.ndarray:
    """Coefficients of W(s), eq. (8), highest power first."""
    n, r = p.gear, p.resistance
    return np.array(
        [
            p.inertia * r,
            p.damping * r + p.k_i * p.k_v * p.k_t + p.k_i * p.k_b,
            p.k_i * (p.k_vi * p.k_t + p.k_p * p.k_v * n),
            p.k_i * p.k_p * p.k_vi * n,
        ]
    )


def g1_tf(p: ServoParams) -> tuple[np.ndarray, np.ndarray]:
    """(num, den) of G1(s) = q / q_d, eq. (6), with q̇_d = s q_d fed forward."""
    num = p.gear * p.k_i * np.polymul([p.k_u, p.k_p], [p.k_v, p.k_vi])
    return num, w_polynomial(p)


def g2_tf(p: ServoParams) -> tuple[np.ndarray, np.ndarray]:
    """(num, den) of G2(s) = q / τ_ext, eq. (7), τ_ext in Nm positive in +q."""
    return np.array([p.gear**2 * p.resistance, 0.0]), w_polynomial(p)


def continuous_poles(p: ServoParams) -> np.ndarray:
    """Roots of W(s) (1/s), sorted slowest first."""
    roots = np.roots(w_polynomial(p))
    return roots[np.argsort(-roots.real)]


def zoh(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation: (Φ, Γ) = expm([[A, B], [0, 0]] dt) blocks."""
    from scipy.linalg import expm  # here, not at start-up: a run takes its step maps from the cache

    nx, nu = b.shape
    m = np.zeros((nx + nu, nx + nu))
    m[:nx, :nx] = a
    m[:nx, nx:] = b
    e = expm(m * dt)
    return e[:nx, :nx], e[:nx, nx:]


def torque_equilibrium(p: ServoParams, tau_ext: np.ndarray | float) -> np.ndarray | float:
    """∫e (V s) that holds a constant τ_ext at rest with u = 0: K_i V / R = −n τ_ext."""
    return -p.resistance * p.gear * np.asarray(tau_ext) / (p.k_i * p.k_vi)


# --- the simulator's servos -------------------------------------------------------


@functools.lru_cache(maxsize=16)
def _step_matrices(params: ServoParams, tick_s: float, max_ticks: int) -> tuple[np.ndarray, ...]:
    """Per step length k = 0..max_ticks the (7, 7) map of a state row [x, u, τ, q_d, q̇_d]
    (from the start-up cache: computing them needs scipy.linalg, a third of a second)."""
    from rrl.control.design import cached_arrays

    steps = cached_arrays("servo", (params, tick_s, max_ticks), lambda: _compute_steps(params, tick_s, max_ticks))
    for m in steps:
        m.flags.writeable = False
    return steps


def _compute_steps(params: ServoParams, tick_s: float, max_ticks: int) -> tuple[np.ndarray, ...]:
    a, b = plant_matrices(params)
    steps = []
    for k in range(max_ticks + 1):
        m = np.eye(7)
        if k:
            phi, gam = zoh(a, b, k * tick_s)
            m[:3, :3] = phi.T
            m[3:5, :3] = gam.T
        m.flags.writeable = False
        steps.append(m)
    return tuple(steps)


# Sub-steps per 0.4 ms tick while Coulomb friction is on: the friction torque is held
# over each (docs/model.md, section 8 measures the error against 4x finer steps).
FRICTION_SUBSTEPS = 4
# A joint-side load below this (Nm) does not move a link that floats in the gear's play.
BACKLASH_LOAD_NM = 1e-3


def _row_map(params: ServoParams, h: float) -> np.ndarray:
    """(7, 7) map of a state row [x, u, τ, q_d, q̇_d] over h seconds, inputs held."""
    a, b = plant_matrices(params)
    m = np.eye(7)
    phi, gam = zoh(a, b, h)
    m[:3, :3] = phi.T
    m[3:5, :3] = gam.T
    return m


class JointServos:
    """n identical joints (the paper tunes all joints to equal closed-loop dynamics), vectorised over joints.

    The state of all joints lives in one (n_joints, 7) array whose columns are
    [θ, θ', ∫e, u, τ_ext, q_d, q̇_d]; one step of k ticks is a single (n, 7) @ (7, 7)
    product with a precomputed matrix ``[[Φᵀ, 0], [Γᵀ, I]]`` (the held inputs pass
    through), and a position-loop sample is one (n, 7) @ (7,) product. Two such arrays
    are used in turn so the step writes into preallocated memory.
    """

    def __init__(self, params: ServoParams, n_joints: int = 6, tick_s: float = TICK_S, max_ticks: int = 25) -> None:
        if n_joints < 1 or max_ticks < 1 or not tick_s > 0.0:
            raise ValueError("JointServos needs n_joints >= 1, max_ticks >= 1, tick_s > 0")
        self.params = params
        self.n_joints = n_joints
        self.tick_s = tick_s
        self.max_ticks = max_ticks
        self._steps = _step_matrices(params, float(tick_s), int(max_ticks))
        self._buf = (np.zeros((n_joints, 7)), np.zeros((n_joints, 7)))
        self._cur = 0
        # u = K_p q_d − K_p n θ + K_u q̇_d as a product with the state row
        self._law = np.array([-params.k_p * params.gear, 0.0, 0.0, 0.0, 0.0, params.k_p, params.k_u])
        self._u = np.zeros(n_joints)
        self._n = params.gear
        # Nonlinear joints (docs/model.md, section 8): link angles behind the play, and
        # the sub-step map for friction.
        self._linear = params.is_linear
        self._link_q = np.zeros(n_joints)
        self._half_play = 0.5 * params.backlash
        self._substeps = FRICTION_SUBSTEPS
        self._sub_h = tick_s / self._substeps
        self._sub_map = _row_map(params, self._sub_h) if params.coulomb_friction > 0.0 else None

    # state ------------------------------------------------------------------------
    @property
    def _x(self) -> np.ndarray:
        return self._buf[self._cur]

    def reset(self, q: np.ndarray) -> None:
        """At rest at joint angles q (rad), u = 0, τ_ext = 0, velocity integrator empty."""
        q = np.asarray(q, dtype=float)
        for buf in self._buf:
            buf[:] = 0.0
            buf[:, 0] = q / self._n
        self._link_q = np.array(q, dtype=float)  # the link in the middle of the play

    @property
    def q(self) -> np.ndarray:
        """Joint angles (rad), a new array: the link side (behind the gear's play)."""
        if self._half_play > 0.0:
            return self._link_q.copy()
        return self._buf[self._cur][:, 0] * self._n

    @property
    def motor_q(self) -> np.ndarray:
        """gear * θ (rad): the joint angle the motor side (and its encoder) sees."""
        return self._buf[self._cur][:, 0] * self._n

    @property
    def qdot(self) -> np.ndarray:
        """Joint speeds (rad/s), a new array."""
        return self._buf[self._cur][:, 1] * self._n

    @property
    def u(self) -> np.ndarray:
        """Held velocity command of the position loop (V), a new array."""
        return self._buf[self._cur][:, 3].copy()

    @property
    def velocity_integral(self) -> np.ndarray:
        """∫e of the analog PI velocity controllers (V s), a new array."""
        return self._buf[self._cur][:, 2].copy()

    @property
    def motor_current(self) -> np.ndarray:
        """Armature currents (A), a new array."""
        p = self.params
        x = self._buf[self._cur]
        v = p.k_v * (x[:, 3] - p.k_t * x[:, 1]) + p.k_vi * x[:, 2]
        return (v - p.k_b * x[:, 1]) / p.resistance

    @property
    def is_linear(self) -> bool:
        """True when stepping is linear in the state and inputs, so steps may be composed
        into one map (rrl.sim.frame). False with Coulomb friction or backlash on."""
        return self._linear

    @property
    def state_rows(self) -> np.ndarray:
        """The live (n_joints, 7) state array [θ, θ', ∫e, u, τ_ext, q_d, q̇_d] (a view):
        for callers that compose several steps into one linear map."""
        return self._buf[self._cur]

    @property
    def position_law(self) -> np.ndarray:
        """u = position_law · state row (7,): the position loop as a row product."""
        return self._law.copy()

    @property
    def step_matrices(self) -> tuple[np.ndarray, ...]:
        """The (7, 7) row maps of k = 0..max_ticks ticks."""
        return self._steps

    # control ----------------------------------------------------------------------
    def command(self, q_desired: np.ndarray, qdot_desired: np.ndarray) -> None:
        """The axis computer's position-loop sample: u = K_p (q_d − q) + K_u q̇_d, then held."""
        x = self._buf[self._cur]
        x[:, 5] = q_desired
        x[:, 6] = qdot_desired
        np.dot(x, self._law, out=self._u)
        x[:, 3] = self._u

    def advance(self, ticks: int, tau_ext: np.ndarray) -> None:
        """Exact ZOH step of ticks * tick_s with u and tau_ext (Nm, joint side) held.

        With friction or backlash on, the step is taken in sub-steps instead
        (:meth:`_advance_nonlinear`)."""
        if not self._linear:
            self._advance_nonlinear(ticks, tau_ext)
            return
        buf = self._buf
        cur = self._cur
        buf[cur][:, 4] = tau_ext
        steps = self._steps
        kmax = self.max_ticks
        while ticks > kmax:
            np.dot(buf[cur], steps[kmax], out=buf[1 - cur])
            cur = 1 - cur
            ticks -= kmax
        if ticks > 0:
            np.dot(buf[cur], steps[ticks], out=buf[1 - cur])
            cur = 1 - cur
        self._cur = cur

    # nonlinear joints --------------------------------------------------------------
    def _play(self, tau_ext: np.ndarray) -> None:
        """Backlash as a play (dead zone) between the motor side m = n θ and the link.

        The link is massless: a load pushes it against one flank of the gear
        (q_l = m ± b/2, on the side the load pushes to); without a load it stays where it
        is until a flank drags it (q_l clamped to [m − b/2, m + b/2])."""
        m = self._buf[self._cur][:, 0] * self._n
        half = self._half_play
        q_l = np.clip(self._link_q, m - half, m + half)
        q_l = np.where(tau_ext > BACKLASH_LOAD_NM, m + half, q_l)
        self._link_q = np.where(tau_ext < -BACKLASH_LOAD_NM, m - half, q_l)

    def _advance_nonlinear(self, ticks: int, tau_ext: np.ndarray) -> None:
        tau_ext = np.broadcast_to(np.asarray(tau_ext, dtype=float), (self.n_joints,))
        play = self._half_play > 0.0
        if self._sub_map is None:  # backlash only: the motor side is linear, tick by tick
            step1 = self._steps[1]
            buf = self._buf
            for _ in range(int(ticks)):
                buf[self._cur][:, 4] = tau_ext
                np.dot(buf[self._cur], step1, out=buf[1 - self._cur])
                self._cur = 1 - self._cur
                self._play(tau_ext)
            return
        p = self.params
        n = self._n
        fc_motor = n * p.coulomb_friction  # Nm at the motor shaft
        drive_u = p.k_i * p.k_v / p.resistance
        drive_i = p.k_i * p.k_vi / p.resistance
        h = self._sub_h
        sub_map = self._sub_map
        x = self._buf[self._cur]
        for _ in range(int(ticks) * self._substeps):
            w = x[:, 1]
            # Motor torque if the shaft were at rest (θ' = 0): the velocity loop's output
            # and the load through the gear. Karnopp: at rest and below the friction
            # limit, the shaft sticks.
            drive = drive_u * x[:, 3] + drive_i * x[:, 2] + n * tau_ext
            stuck = (w == 0.0) & (np.abs(drive) <= fc_motor)
            direction = np.where(w != 0.0, np.sign(w), np.sign(drive))
            x[:, 4] = tau_ext - p.coulomb_friction * direction  # friction held over h
            y = x @ sub_map
            if stuck.any():  # at rest: θ and θ' stay, the velocity integrator sees e = u
                y[stuck, 0] = x[stuck, 0]
                y[stuck, 1] = 0.0
                y[stuck, 2] = x[stuck, 2] + h * x[stuck, 3]
            # Slipping shafts that reversed within the step: friction stops them at 0.
            y[:, 1] = np.where(~stuck & (np.sign(y[:, 1]) != direction), 0.0, y[:, 1])
            x[:] = y
            if play:
                x[:, 4] = tau_ext
                self._play(tau_ext)
        x[:, 4] = tau_ext
