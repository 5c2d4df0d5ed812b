"""RLS stiffness adaptation (rrl.control.adapt) against synthetic data with a known
stiffness: F = k x - F0, sensor noise, excitation gating, the identification window,
the covariance bound, forgetting and re-identification after a stiffness step."""

from __future__ import annotations

import numpy as np
import pytest

from rrl.control.adapt import AdaptationSettings, StiffnessAdaptation

TS = 0.01
K0 = 0.731  # design loop gain (dimensionless)
K_DESIGN = 1000.0  # N/m: designed for 1 N/mm
Y = 1  # the force-controlled direction (tool y)
NOISE_N = 0.3


def _adaptation(**settings) -> StiffnessAdaptation:
    a = StiffnessAdaptation(
        K0, np.array([K_DESIGN] * 3 + [0.3] * 3), np.full(6, NOISE_N), np.array([1e-6] * 3 + [1e-5] * 3),
        TS, 50.0, AdaptationSettings(**settings),
    )  # fmt: skip
    a.active = True
    return a


def _sensed(force: np.ndarray) -> np.ndarray:
    """The sensor's anti-alias filter a/(s+a), a = 50 rad/s, exact for a held true force
    (at rest on the first sample)."""
    c = np.exp(-TS * 50.0)
    out = np.empty(len(force))
    y = float(force[0]) if len(force) else 0.0
    for i, u in enumerate(force):
        y = c * y + (1.0 - c) * u
        out[i] = y
    return out


def _feed(a: StiffnessAdaptation, x: np.ndarray, force: np.ndarray, noise: np.ndarray | None = None) -> np.ndarray:
    """Feed position (m) and true force (N) of direction y; the force is measured through
    the sensor's filter, plus ``noise``. Returns k_hat after each sample."""
    force = _sensed(np.asarray(force, dtype=float))
    if noise is not None:
        force = force + noise
    mask = np.zeros(6, dtype=bool)
    mask[Y] = True
    out = []
    for xi, fi in zip(x, force, strict=True):
        pos, f = np.zeros(6), np.zeros(6)
        pos[Y], f[Y] = xi, fi
        a.update(f, pos, mask)
        out.append(a.k_hat[Y])
    return np.array(out)


def _contact(
    k: float,
    n: int,
    rng: np.random.Generator,
    f0: float = 40.0,
    noise: float = NOISE_N,
    amp_m: float = 2e-3,
    hz: float = 2.0,
) -> tuple[np.ndarray, np.ndarray]:
    """An oscillating press: x moves by ±amp about the point where F = f0; F = k x - F0."""
    t = np.arange(n) * TS
    x = f0 / k + amp_m * np.sin(2 * np.pi * hz * t)
    f = k * x  # F0 = 0 here; see the offset test
    return x, f, noise * rng.standard_normal(n)


@pytest.mark.parametrize("k", [500.0, 4000.0, 32000.0])
def test_identifies_a_known_stiffness_with_noise(k: float) -> None:
    rng = np.random.default_rng(1)
    a = _adaptation()
    x, f, e = _contact(k, 60, rng, amp_m=10.0 / k)  # ±10 N
    k_hat = _feed(a, x, f, e)
    assert k_hat[-1] == pytest.approx(k, rel=0.05)
    assert a.gains()[Y] == pytest.approx(K0 / k_hat[-1], rel=1e-12)  # model following K_f = K0 / k_hat


def test_contact_offset_drops_out() -> None:
    """F = k x - F0 with a large F0 and an x far from zero: the derivative removes F0."""
    rng = np.random.default_rng(2)
    t = np.arange(60) * TS
    x = 0.3 + 2e-3 * np.sin(2 * np.pi * 2 * t)  # 300 mm from the origin
    f = 4000.0 * x - 1150.0  # F0 = 1150 N
    k_hat = _feed(_adaptation(), x, f, NOISE_N * rng.standard_normal(t.size))
    assert k_hat[-1] == pytest.approx(4000.0, rel=0.05)


def test_no_adaptation_without_excitation() -> None:
    """Pressing still: only noise on the force and a constant position. k_hat stays at
    the design value and the covariance is not touched (no blow-up)."""
    rng = np.random.default_rng(3)
    a = _adaptation()
    p0 = a.P.copy()
    n = 2000
    k_hat = _feed(a, np.full(n, 0.01), np.full(n, 40.0), NOISE_N * rng.standard_normal(n))
    assert np.all(k_hat == K_DESIGN)
    np.testing.assert_array_equal(a.P, p0)


def test_excitation_below_the_threshold_is_ignored() -> None:
    """A slow drift whose filtered force derivative stays under epsilon is not identified."""
    a = _adaptation()
    eps = a.epsilon[Y]
    n = 300
    rate = 0.5 * eps  # N/s, below the threshold
    k = 4000.0
    x = 0.01 + rate / k * np.arange(n) * TS
    k_hat = _feed(a, x, k * x)
    assert np.all(k_hat == K_DESIGN)


def test_no_identification_off_the_surface() -> None:
    """A tool in the air moves (dx != 0) with no force: that must not read as soft."""
    rng = np.random.default_rng(4)
    a = _adaptation()
    t = np.arange(200) * TS
    x = 5e-3 * np.sin(2 * np.pi * 2 * t)
    k_hat = _feed(a, x, np.zeros(t.size), NOISE_N * rng.standard_normal(t.size))
    assert np.all(k_hat == K_DESIGN)


def test_a_noiseless_sensor_does_not_identify_in_free_space() -> None:
    """An ideal sensor (no noise, no steps) gives no noise floor: a tool moving in the air
    while its reading wanders by tenths of a newton (the gravity crosstalk of a turning
    tool) must still not read as a surface, because the force stays below the force
    loop's contact threshold. Once it presses above the threshold, it identifies."""

    def ideal() -> StiffnessAdaptation:
        a = StiffnessAdaptation(
            K0, np.array([K_DESIGN] * 3 + [0.3] * 3), np.zeros(6), np.array([1e-6] * 3 + [1e-5] * 3),
            TS, 50.0, AdaptationSettings(), contact_force=3.0,
        )  # fmt: skip
        a.active = True
        return a

    t = np.arange(200) * TS
    x = 5e-3 * np.sin(2 * np.pi * 2 * t)
    wander = 0.4 * np.sin(2 * np.pi * 0.7 * t)  # N, below the 3 N threshold
    assert np.all(_feed(ideal(), x, wander) == K_DESIGN)
    k = 4000.0
    x, f, _ = _contact(k, 60, np.random.default_rng(9), amp_m=10.0 / k, noise=0.0)
    assert _feed(ideal(), x, f)[-1] == pytest.approx(k, rel=0.01)


def test_the_contact_threshold_floors_the_force_of_translations_only() -> None:
    a = StiffnessAdaptation(
        K0, np.array([K_DESIGN] * 3 + [0.3] * 3), np.full(6, 0.1), np.array([1e-6] * 3 + [1e-5] * 3),
        TS, 50.0, AdaptationSettings(), contact_force=3.0,
    )  # fmt: skip
    np.testing.assert_array_equal(a.force_min[:3], 3.0)  # 4 rms = 0.4 N is below the threshold
    np.testing.assert_allclose(a.force_min[3:], 0.4)  # a torque has no contact threshold


def test_identification_only_in_a_window_after_onset() -> None:
    """Continuous excitation: identification stops ``window`` samples after the onset."""
    rng = np.random.default_rng(5)
    a = _adaptation(window=20)
    mask = np.zeros(6, dtype=bool)
    mask[Y] = True
    x, f, e = _contact(4000.0, 200, rng)
    identifying = []
    for xi, fi in zip(x, _sensed(f) + e, strict=True):
        pos, fv = np.zeros(6), np.zeros(6)
        pos[Y], fv[Y] = xi, fi
        a.update(fv, pos, mask)
        identifying.append(bool(a.identifying[Y]))
    first = identifying.index(True)
    assert not any(identifying[first + 20 :])  # the window never reopens: no quiet spell
    assert sum(identifying) <= 20


def test_covariance_stays_bounded() -> None:
    """Long excitation with lambda = 0.7 and a weak regressor: P never exceeds p_max."""
    rng = np.random.default_rng(6)
    a = _adaptation(window=10_000)
    mask = np.zeros(6, dtype=bool)
    mask[Y] = True
    x, f, e = _contact(4000.0, 1000, rng, amp_m=1e-3, hz=5.0)
    for xi, fi in zip(x, _sensed(f) + e, strict=True):
        pos, fv = np.zeros(6), np.zeros(6)
        pos[Y], fv[Y] = xi, fi
        a.update(fv, pos, mask)
        assert a.P[Y] <= a.p_max[Y] * (1 + 1e-12)
        assert np.isfinite(a.k_hat[Y])
    assert a.k_hat[Y] == pytest.approx(4000.0, rel=0.15)


def test_stiffness_is_bounded() -> None:
    """A wildly wrong measurement cannot take k_hat out of [k/range, k*range]."""
    a = _adaptation(stiffness_range=8.0)
    t = np.arange(60) * TS
    x = 0.01 + 2e-3 * np.sin(2 * np.pi * 2 * t)
    k_hat = _feed(a, x, 1e6 * (x - 0.0099))
    assert k_hat.max() <= 8.0 * K_DESIGN * (1 + 1e-12)


def _two_events(k1: float, k2: float, forgetting: float) -> tuple[np.ndarray, int]:
    """Event at k1, a quiet spell, then an event at k2: returns k_hat and the index
    where the second event starts."""
    rng = np.random.default_rng(7)
    x1, f1, _ = _contact(k1, 60, rng, amp_m=10.0 / k1)
    quiet = 40
    xq = np.full(quiet, x1[-1])
    fq = k1 * xq
    # the stiffer stretch: same position, the force follows k2 from the held force on
    t = np.arange(60) * TS
    x2 = x1[-1] + 10.0 / k2 * np.sin(2 * np.pi * 2 * t)
    f2 = fq[-1] + k2 * (x2 - x1[-1])
    a = _adaptation(forgetting=forgetting)
    noise = NOISE_N * rng.standard_normal(60 + quiet + 60)
    k_hat = _feed(a, np.r_[x1, xq, x2], np.r_[f1, fq, f2], noise)
    return k_hat, 60 + quiet


def test_re_identifies_after_a_stiffness_step() -> None:
    """Excitation that returns after a quiet spell opens a new window (docstring of
    rrl.control.adapt): the estimate moves from k1 to k2."""
    k_hat, start = _two_events(1000.0, 8000.0, 0.7)
    assert k_hat[start - 1] == pytest.approx(1000.0, rel=0.05)
    assert k_hat[-1] == pytest.approx(8000.0, rel=0.05)


def test_forgetting_factor_sets_the_tracking_speed() -> None:
    """lambda = 0.7 (the paper's best) follows a stiffness step within a few samples of
    the new event; lambda = 0.99 remembers the old stiffness much longer."""
    fast, start = _two_events(1000.0, 8000.0, 0.7)
    slow, _ = _two_events(1000.0, 8000.0, 0.99)
    err_fast = np.abs(fast[start + 25] / 8000.0 - 1.0)
    err_slow = np.abs(slow[start + 25] / 8000.0 - 1.0)
    assert err_fast < 0.1
    assert err_slow > 2 * err_fast


def test_an_ideal_sensor_adapts_to_the_workpiece_in_a_run() -> None:
    """The adaptive press of programs/press_adaptive.rrl (4 N/mm, designed for 1 N/mm)
    with a sensor without noise or steps: the gain stays at the design value in free
    space and ends at the model-following gain K_0 / k of the real stiffness."""
    from pathlib import Path

    import rrl
    from rrl.sim.loop import design as loop_design

    ideal = {"sensor.noise": 0, "sensor.resolution": 0, "sensor.noise_torque": 0, "sensor.resolution_torque": 0}
    program = Path(__file__).parent.parent / "programs" / "press_adaptive.rrl"
    result = rrl.run_file(program, overrides=ideal)
    assert not result.faults
    kf, force = result.log["kf_y"], result.log["f_contact"]
    loop_gain, k_design = loop_design(result.cell)
    design = loop_gain / k_design[1] * 1e3  # mm/N: K_0 / k at the design stiffness
    before_contact = np.arange(len(force)) < np.argmax(force > 0.0)
    free = before_contact & (kf > 0.0)  # force-controlled, not touching yet
    assert free.any()
    np.testing.assert_allclose(kf[free], design, rtol=1e-9)
    assert kf.max() == pytest.approx(design, rel=1e-9)
    assert kf[-1] == pytest.approx(design / 4.0, rel=0.03)
