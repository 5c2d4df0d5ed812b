"""The joint servo against its analytic transfer functions (paper eqs. 6-8)."""

from __future__ import annotations

import numpy as np
import pytest

from rrl.control.servo import (
    JointServos,
    ServoParams,
    closed_loop_matrices,
    continuous_poles,
    g1_tf,
    g2_tf,
    paper_joint3,
    plant_matrices,
    position_loop_ss,
    torque_equilibrium,
    w_polynomial,
    zoh,
)

P = paper_joint3()
TICK = 0.0004


def step_response_simple_poles(num, den, t):
    """Analytic step response of num/den (distinct poles, none at 0) by residues of G(s)/s."""
    num = np.asarray(num, float)
    den = np.asarray(den, float)
    poles = np.roots(den)
    dden = np.polyder(den)
    y = np.full_like(t, np.polyval(num, 0.0) / np.polyval(den, 0.0), dtype=complex)
    for p in poles:
        y += np.polyval(num, p) / (p * np.polyval(dden, p)) * np.exp(p * t)
    return y.real


def open_loop_polys(p: ServoParams):
    """q/u = N(s) / (s D(s)) and q/τ = n² R / D(s) with the position loop open."""
    d = np.array(
        [
            p.inertia * p.resistance,
            p.damping * p.resistance + p.k_i * p.k_b + p.k_i * p.k_v * p.k_t,
            p.k_i * p.k_vi * p.k_t,
        ]
    )
    n_u = p.gear * p.k_i * np.array([p.k_v, p.k_vi])
    return n_u, d


def ramp_step_response(n_u, d, t):
    """Analytic step response of N(s)/(s D(s)): residues of N/(s² D)."""
    d0, dd0 = np.polyval(d, 0.0), np.polyval(np.polyder(d), 0.0)
    n0, dn0 = np.polyval(n_u, 0.0), np.polyval(np.polyder(n_u), 0.0)
    a = n0 / d0
    b = (dn0 * d0 - n0 * dd0) / d0**2
    y = a * t + b + 0j
    for p in np.roots(d):
        y = y + np.polyval(n_u, p) / (p**2 * np.polyval(np.polyder(d), p)) * np.exp(p * t)
    return y.real


def random_ticks(seed: int, total: int) -> list[int]:
    rng = np.random.default_rng(seed)
    out = []
    while sum(out) < total:
        out.append(int(rng.integers(1, 26)))
    return out


# --- the continuous model ---------------------------------------------------------


def test_w_polynomial_matches_printed_form_eq8():
    n, r = P.gear, P.resistance
    expected = [
        P.inertia * r,
        P.damping * r + P.k_i * P.k_v * P.k_t + P.k_i * P.k_b,
        P.k_i * (P.k_vi * P.k_t + P.k_p * P.k_v * n),
        P.k_i * P.k_p * P.k_vi * n,
    ]
    np.testing.assert_allclose(w_polynomial(P), expected, rtol=1e-15)


def test_poles_of_state_space_are_roots_of_w():
    a_cl, _ = closed_loop_matrices(P)
    eig = np.sort_complex(np.linalg.eigvals(a_cl))
    roots = np.sort_complex(np.roots(w_polynomial(P)))
    np.testing.assert_allclose(eig, roots, rtol=1e-9)
    s = continuous_poles(P)
    np.testing.assert_allclose(s.real, [-5.0001, -506.87, -17033.8], rtol=1e-4)


def test_g1_dc_gain_is_one_and_g2_dc_gain_zero():
    num, den = g1_tf(P)
    assert np.polyval(num, 0.0) / np.polyval(den, 0.0) == pytest.approx(1.0, rel=1e-14)
    num2, _ = g2_tf(P)
    assert np.polyval(num2, 0.0) == 0.0


def test_feedforward_reading_is_perfect_velocity_feedforward():
    # K_u = K_t / n: a commanded joint speed asks the velocity loop for exactly that speed.
    assert P.k_u == pytest.approx(P.k_t / P.gear, rel=1e-15)


@pytest.mark.parametrize("ticks", [1, 4, 7, 25])
def test_analog_position_step_matches_g1_at_samples(ticks):
    a, b, c = position_loop_ss(P)
    phi, gam = zoh(a, b[:, None], ticks * TICK)
    x = np.zeros(3)
    n_steps = int(0.5 / (ticks * TICK))
    q = np.empty(n_steps)
    for i in range(n_steps):
        x = phi @ x + gam[:, 0] * 1.0
        q[i] = c @ x
    t = (np.arange(n_steps) + 1) * ticks * TICK
    num, den = g1_tf(P)
    exact = step_response_simple_poles(num, den, t)
    np.testing.assert_allclose(q, exact, rtol=1e-9, atol=1e-12)
    # the slow W(s) pole at -5 1/s is all but cancelled by the velocity PI zero K_vi/K_v
    assert exact[-1] == pytest.approx(1.0, abs=1e-5)


@pytest.mark.parametrize("ticks", [1, 4, 25])
def test_analog_torque_step_matches_g2_at_samples(ticks):
    a, b = closed_loop_matrices(P)
    phi, gam = zoh(a, b, ticks * TICK)
    x = np.zeros(3)
    tau = 2.0  # Nm at the joint
    n_steps = int(0.3 / (ticks * TICK))
    q = np.empty(n_steps)
    for i in range(n_steps):
        x = phi @ x + gam @ np.array([0.0, 0.0, tau])
        q[i] = P.gear * x[0]
    t = (np.arange(n_steps) + 1) * ticks * TICK
    num, den = g2_tf(P)
    exact = tau * step_response_simple_poles(num, den, t)
    peak = np.max(np.abs(exact))
    assert peak > 0.0
    np.testing.assert_allclose(q, exact, rtol=1e-9, atol=1e-9 * peak)


# --- the simulator's stepping -----------------------------------------------------


def test_held_command_matches_open_loop_transfer_function():
    """advance() with u held (never re-commanded) is the exact response of q/u."""
    servos = JointServos(P, n_joints=3)
    q0 = np.array([0.1, -0.2, 0.3])
    servos.reset(q0)
    qdot_d = np.array([0.5, -1.0, 2.0])  # rad/s
    servos.command(q0, qdot_d)  # u = K_u q̇_d exactly, since q = q0
    u = P.k_u * qdot_d
    np.testing.assert_allclose(servos.u, u, rtol=1e-13)
    n_u, d = open_loop_polys(P)
    t = 0
    for k in random_ticks(1, 1500):
        servos.advance(k, np.zeros(3))
        t += k
        exact = q0 + u * ramp_step_response(n_u, d, np.array([t * TICK]))[0]
        np.testing.assert_allclose(servos.q, exact, rtol=1e-9)
    # the feed-forward alone gives the commanded speed (K_u = K_t / n); the last
    # 1.4e-4 is removed by the velocity PI's integrator at its -5 1/s
    np.testing.assert_allclose(servos.qdot, qdot_d, rtol=3e-4)


def test_held_torque_matches_open_loop_transfer_function():
    servos = JointServos(P, n_joints=2)
    servos.reset(np.zeros(2))
    tau = np.array([5.0, -3.0])
    _, d = open_loop_polys(P)
    num = [P.gear**2 * P.resistance]
    t = 0
    for k in random_ticks(2, 1000):
        servos.advance(k, tau)
        t += k
        exact = tau * step_response_simple_poles(num, d, np.array([t * TICK]))[0]
        np.testing.assert_allclose(servos.q, exact, rtol=1e-9, atol=1e-15)


def test_long_advance_equals_chunks():
    a, b = JointServos(P, n_joints=6), JointServos(P, n_joints=6)
    q0 = np.linspace(-1.0, 1.0, 6)
    for s in (a, b):
        s.reset(q0)
        s.command(q0 + 0.01, np.full(6, 0.1))
    tau = np.linspace(-2.0, 3.0, 6)
    a.advance(63, tau)
    for k in (25, 25, 13):
        b.advance(k, tau)
    np.testing.assert_allclose(a.q, b.q, rtol=1e-13)
    np.testing.assert_allclose(a.qdot, b.qdot, rtol=1e-12, atol=1e-15)
    a.advance(0, tau)
    np.testing.assert_allclose(a.q, b.q, rtol=1e-13)


def run_digital_loop(servos, q_d, tau, seconds):
    for _ in range(round(seconds / 0.0016)):
        servos.command(q_d, np.zeros_like(q_d))
        servos.advance(4, tau)


def test_digital_position_loop_reaches_held_command():
    servos = JointServos(P)
    servos.reset(np.zeros(6))
    q_d = np.array([0.01, -0.02, 0.05, 0.1, -0.1, 0.0])
    run_digital_loop(servos, q_d, np.zeros(6), 6.0)
    np.testing.assert_allclose(servos.q, q_d, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(servos.qdot, 0.0, atol=1e-9)


def test_digital_loop_under_constant_torque_steady_state():
    servos = JointServos(P)
    servos.reset(np.zeros(6))
    q_d = np.full(6, 0.02)
    tau = np.array([1.0, -2.0, 5.0, 0.0, 10.0, -0.5])
    run_digital_loop(servos, q_d, tau, 8.0)
    # integral action: no position error; the integrator holds the torque
    np.testing.assert_allclose(servos.q, q_d, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(servos.velocity_integral, torque_equilibrium(P, tau), rtol=1e-8, atol=1e-14)
    np.testing.assert_allclose(servos.motor_current * P.k_i, -P.gear * tau, rtol=1e-8, atol=1e-12)


def test_digital_loop_sampled_poles_are_stable():
    a, b = plant_matrices(P)
    phi, gam = zoh(a, b, 4 * TICK)
    closed = phi - np.outer(gam[:, 0], [P.k_p * P.gear, 0.0, 0.0])
    mags = np.sort(np.abs(np.linalg.eigvals(closed)))
    assert mags[-1] < 1.0
    # the slowest one is the velocity integrator, s = ln(z)/1.6 ms close to W's -5 1/s
    assert np.log(mags[-1]) / (4 * TICK) == pytest.approx(continuous_poles(P)[0].real, rel=0.01)


def test_reset_is_rest_with_zero_command():
    servos = JointServos(P)
    q = np.array([0.3, -0.4, 1.2, 0.0, 0.5, -2.0])
    servos.reset(q)
    servos.advance(25, np.zeros(6))
    np.testing.assert_allclose(servos.q, q, rtol=1e-15)
    np.testing.assert_array_equal(servos.qdot, 0.0)


def test_bad_params_rejected():
    with pytest.raises(ValueError):
        ServoParams(inertia=0.0)
