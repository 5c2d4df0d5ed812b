"""Single-joint contact step: exact ZOH stepping against solve_ivp (Radau) on the same model.

The joint of rrl.control.servo (paper joint 3) touches an environment at the joint,
F = K_se (q − q_c) for q > q_c (unilateral), K_se = 350 N/rad at a lever r = 0.35 m,
so the joint feels τ_ext = −r F. The force loop of the paper runs every 10 ms (25
ticks) with the designer's gain, PI zero 0.997 and a delay of 2 samples; the axis
computer samples the position loop every 1.6 ms (4 ticks). Between these events the
inputs are held and the plant is stepped.

Three ways to step the same hybrid system:

  held      rrl's JointServos: τ_ext computed at the start of each step and held
            (what the simulator does), one advance() per event, ~700 per second
  contact   the contact stiffness inside the state matrix while in contact (exact
            between contact changes; a step that crosses q_c is redone tick by tick)
  frame     the same exact contact maps composed over each 10 ms force-loop frame
            (the 1.6 ms position-loop samples inside are linear, so a frame is one
            affine map per phase of the 4-tick/25-tick pattern and contact state); a
            frame whose contact state differs at its ends is redone event by event
  simulator what rrl's controller does (rrl.sim.frame): one precomputed map per 10 ms
            period, the contact torque evaluated at the force-loop sample and held
  radau     scipy.integrate.solve_ivp(Radau, rtol=1e-10, atol=1e-13), contact force
            evaluated continuously, restarted at every event and at every crossing of q_c

The times are the best of repeated runs of the stepping; the maps each method precomputes
are built once beforehand (as the controller builds its maps at start-up) and their
set-up time is printed on its own line.

Run: python benchmarks/bench_joint.py [--seconds 1]   (Radau takes about a minute per second)
"""

from __future__ import annotations

import argparse
import functools
import time
from itertools import pairwise

import numpy as np
from machine import best_of, reference_s  # benchmarks/machine.py
from scipy.integrate import solve_ivp

from rrl.control.design import design_force_loop
from rrl.control.servo import JointServos, paper_joint3, plant_matrices, zoh

P = paper_joint3()
TICK_S = 0.0004
K_SE = 350.0  # N/rad, force at the tool per joint angle (1 N/mm at 0.35 m)
LEVER_M = 0.35
Q_CONTACT = 0.002  # rad
F_DESIRED = 20.0  # N
DELAY = 2  # force-loop samples
PI_ZERO = 0.997


def events(seconds: float) -> list[tuple[int, bool, bool]]:
    """(ticks to the next event, axis sample now, main-CPU sample now) from t = 0."""
    total = round(seconds / TICK_S)
    marks = sorted({t for t in range(0, total, 4)} | {t for t in range(0, total, 25)} | {total})
    return [(b - a, a % 4 == 0, a % 25 == 0) for a, b in pairwise(marks)]


def contact_force(q: float) -> float:
    return K_SE * (q - Q_CONTACT) if q > Q_CONTACT else 0.0


class ForceLoop:
    """PI law of eq. (9) on the force sampled every 10 ms, seen DELAY samples late."""

    def __init__(self, gain_rad_per_n: float) -> None:
        self.k = gain_rad_per_n
        self.seen = [0.0] * DELAY
        self.e_prev = 0.0
        self.x_f = 0.0

    def sample(self, force: float) -> float:
        self.seen.append(force)
        f = self.seen.pop(0)
        e = F_DESIRED - f
        self.x_f += self.k * (e - PI_ZERO * self.e_prev)
        self.e_prev = e
        return self.x_f


@functools.lru_cache(maxsize=1)
def simulator_frames():
    """The simulator's servos and its per-period maps, built once (as the controller
    builds them once at start-up); run_simulator resets the state."""
    from rrl.sim.frame import FrameStepper

    servos = JointServos(P, n_joints=1)
    return servos, FrameStepper(servos)


def run_simulator(plan, gain) -> np.ndarray:
    """What rrl's controller does: one rrl.sim.frame.FrameStepper map per 10 ms period,
    the contact force evaluated at the main-CPU sample and its torque held over the
    period (the set point is held here, q_a = q_b, as the other methods hold it)."""
    servos, frames = simulator_frames()
    servos.reset(np.zeros(1))
    loop = ForceLoop(gain)
    qd = np.zeros(1)
    tau = np.zeros(1)
    out = []
    n = P.gear
    total = sum(ticks for ticks, _, _ in plan)
    for start in range(0, total, 25):
        f = contact_force(float(servos.state_rows[0, 0]) * n)
        qd[0] = loop.sample(f)
        out.append(f)
        tau[0] = -LEVER_M * f
        frames.advance(start, qd, qd, tau)
    return np.array(out)


def run_held(plan, gain) -> np.ndarray:
    servos = JointServos(P, n_joints=1)
    servos.reset(np.zeros(1))
    loop = ForceLoop(gain)
    zero = np.zeros(1)
    qd = np.zeros(1)
    tau = np.zeros(1)
    out = []
    n = P.gear
    for ticks, axis, main in plan:
        q = float(servos._x[0, 0]) * n
        f = contact_force(q)
        if main:
            qd[0] = loop.sample(f)
            out.append(f)
        if axis:
            servos.command(qd, zero)
        tau[0] = -LEVER_M * f
        servos.advance(ticks, tau)
    return np.array(out)


class ContactStepper:
    """Exact steps of one joint with the contact stiffness in the state matrix."""

    def __init__(self) -> None:
        a, b = plant_matrices(P)
        kj = K_SE * LEVER_M  # Nm/rad at the joint
        a_c = a.copy()
        a_c[1, 0] -= P.gear**2 * kj / P.inertia  # τ = −kj (n θ − q_c)
        self.maps = {}
        for contact, am in ((False, a), (True, a_c)):
            for k in range(1, 26):
                phi, gam = zoh(am, b, k * TICK_S)
                self.maps[contact, k] = (phi, gam[:, 0], gam[:, 1])
        self.tau_c = kj * Q_CONTACT  # the constant part of the contact torque, held input

    def step(self, x: np.ndarray, u: float, ticks: int) -> np.ndarray:
        contact = P.gear * x[0] > Q_CONTACT
        phi, gu, gt = self.maps[contact, ticks]
        new = phi @ x + gu * u + (gt * self.tau_c if contact else 0.0)
        if (P.gear * new[0] > Q_CONTACT) != contact and ticks > 1:
            for _ in range(ticks):  # crossing inside the step: redo tick by tick
                x = self.step(x, u, 1)
            return x
        return new


def run_contact(plan, gain) -> np.ndarray:
    st = contact_stepper()
    x = np.zeros(3)
    loop = ForceLoop(gain)
    qd = 0.0
    u = 0.0
    out = []
    for ticks, axis, main in plan:
        q = P.gear * x[0]
        if main:
            f = contact_force(q)
            qd = loop.sample(f)
            out.append(f)
        if axis:
            u = P.k_p * (qd - q)
        x = st.step(x, u, ticks)
    return np.array(out)


class FrameStepper:
    """One affine map per 10 ms frame: z = [θ, θ', ∫e, u, q_d, τ_c] -> z after 25 ticks."""

    def __init__(self, contact: ContactStepper) -> None:
        self.maps = {}
        for phase in range(0, 100, 25):
            for c in (False, True):
                m = np.eye(6)
                t = phase
                while t < phase + 25:
                    if t % 4 == 0:  # axis sample: u = K_p (q_d − n θ)
                        s = np.eye(6)
                        s[3, :] = [-P.k_p * P.gear, 0.0, 0.0, 0.0, P.k_p, 0.0]
                        m = s @ m
                    k = min(4 - t % 4, phase + 25 - t)
                    phi, gu, gt = contact.maps[c, k]
                    s = np.eye(6)
                    s[:3, :3] = phi
                    s[:3, 3] = gu
                    s[:3, 5] = gt if c else 0.0
                    m = s @ m
                    t += k
                self.maps[phase, c] = m


@functools.lru_cache(maxsize=1)
def contact_stepper() -> ContactStepper:
    return ContactStepper()


@functools.lru_cache(maxsize=1)
def frame_stepper() -> FrameStepper:
    return FrameStepper(contact_stepper())


def run_frame(plan, gain) -> np.ndarray:
    st = contact_stepper()
    fr = frame_stepper()
    z = np.zeros(6)
    z[5] = st.tau_c
    loop = ForceLoop(gain)
    out = []
    n, qc = P.gear, Q_CONTACT
    frames = sum(1 for _, _, main in plan if main)
    maps = [(fr.maps[p, False], fr.maps[p, True]) for p in (0, 25, 50, 75)]
    sample = loop.sample
    for i in range(frames):
        q = n * z.item(0)
        contact = q > qc
        f = K_SE * (q - qc) if contact else 0.0
        z[4] = sample(f)
        out.append(f)
        new = maps[i & 3][contact] @ z
        if (n * new.item(0) > qc) != contact:  # contact changes inside: step the frame's events
            x, u, t = z[:3].copy(), z[3], 25 * i
            while t < 25 * (i + 1):
                if t % 4 == 0:
                    u = P.k_p * (z[4] - n * x[0])
                k = min(4 - t % 4, 25 * (i + 1) - t)
                x = st.step(x, u, k)
                t += k
            new = z.copy()
            new[:3], new[3] = x, u
        z = new
    return np.array(out)


def run_radau(plan, gain) -> np.ndarray:
    a, b = plant_matrices(P)
    bu, bt = b[:, 0], b[:, 1]
    x = np.zeros(3)
    loop = ForceLoop(gain)
    qd = 0.0
    u = 0.0
    out = []
    atol = np.array([1e-13 / P.gear, 1e-11 / P.gear, 1e-13])

    def crossing(t, y, u):
        return P.gear * y[0] - Q_CONTACT

    for ticks, axis, main in plan:
        q = P.gear * x[0]
        if main:
            f = contact_force(q)
            qd = loop.sample(f)
            out.append(f)
        if axis:
            u = P.k_p * (qd - q)
        t0, t1 = 0.0, ticks * TICK_S

        def rhs(t, y, u):
            return a @ y + bu * u + bt * (-LEVER_M * contact_force(P.gear * y[0]))

        crossing.terminal = True
        while True:
            sol = solve_ivp(
                rhs, (t0, t1), x, method="Radau", rtol=1e-10, atol=atol, args=(u,), events=crossing, jac=None
            )
            x = sol.y[:, -1]
            if sol.status == 1 and sol.t[-1] < t1 - 1e-15:  # crossed q_c: restart there
                t0 = sol.t[-1]
                x = x.copy()
                x[0] = Q_CONTACT / P.gear + np.sign(x[1]) * 1e-15
                continue
            break
    return np.array(out)


def timed(fn, *args, repeat: int = 3):
    return best_of(lambda _: fn(*args), repeat, lambda: None)  # benchmarks/machine.py


def bench_advance(n_joints: int = 6, calls: int = 100_000) -> float:
    servos = JointServos(P, n_joints=n_joints)
    servos.reset(np.zeros(n_joints))
    tau = np.zeros(n_joints)
    t = time.perf_counter()
    for _ in range(calls):
        servos.advance(4, tau)
    return (time.perf_counter() - t) / calls


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=1.0, help="simulated time (default 1 s)")
    args = parser.parse_args()
    gain = design_force_loop(1.0, 0.5).design_gain_rad_per_n
    plan = events(args.seconds)
    ref, t_ref = timed(run_radau, plan, gain, repeat=1)
    final = ref[-1]
    print(
        f"single joint, K_se = {K_SE:g} N/rad at r = {LEVER_M} m, F_d = {F_DESIRED:g} N, "
        f"K_f = {gain:.6f} rad/N, {args.seconds:g} s simulated, {len(plan)} steps"
    )
    print(f"final force {final:.4f} N (radau); force compared at the {len(ref)} force-loop samples")
    print()
    print(f"{'method':<10}{'wall s':>10}{'x real time':>13}{'vs radau':>10}{'max |dF| % final':>18}")
    print(f"{'radau':<10}{t_ref:>10.3f}{args.seconds / t_ref:>13.1f}{1.0:>10.1f}{0.0:>18.2e}")
    before = reference_s()
    for name, fn in (("held", run_held), ("contact", run_contact), ("frame", run_frame), ("simulator", run_simulator)):
        res, t = timed(fn, plan, gain, repeat=10)  # the first run builds the maps: see below
        diff = np.max(np.abs(res - ref)) / abs(final) * 100.0
        print(f"{name:<10}{t:>10.4f}{args.seconds / t:>13.1f}{t_ref / t:>10.1f}{diff:>18.2e}")
    reference = 0.5 * (before + reference_s())
    print(
        f"machine reference (benchmarks/machine.py) around these runs: {reference:.3f} s; the simulator's "
        f"path gives 1000x real time up to a reference of {reference * args.seconds / (1000.0 * t):.2f} s"
    )
    print()
    setup = []
    for name, build in (("contact", contact_stepper), ("frame", frame_stepper), ("simulator", simulator_frames)):
        build.cache_clear()
        if build is frame_stepper:
            contact_stepper()  # the frame maps compose the contact maps: time their own part
        start = time.perf_counter()
        build()
        setup.append(f"{name} {(time.perf_counter() - start) * 1e3:.2f} ms")
    print("set-up, once, not in the times above (the controller builds its maps at start-up): " + ", ".join(setup))
    us = bench_advance() * 1e6
    print(
        f"JointServos.advance, 6 joints: {us:.2f} us per call "
        f"(~700 calls per simulated second: {700 * us / 1e3:.2f} ms)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
