"""Force sensor: filter, A/D errors, calibration and gravity against their definitions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rrl.world.sensor import ForceSensor, SensorParams

TICK_S = 0.0004
R_DOWN = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])  # tool y = -Z base
IDEAL = dict(
    offset=(0.0, 0.0, 0.0), noise_n=0.0, noise_nm=0.0, resolution_n=0.0, resolution_nm=0.0,
    cross_coupling=0.0, tool_mass_kg=0.0,
)  # fmt: skip


def sensor(seed: int = 0, **kw) -> ForceSensor:
    return ForceSensor(SensorParams(**kw), np.random.default_rng(seed))


def wrench(fy=0.0, my=0.0, mz=0.0, fx=0.0, fz=0.0, mx=0.0) -> np.ndarray:
    return np.array([fx, fy, fz, mx, my, mz])


def rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def test_default_channels_are_the_papers_three():
    s = sensor()
    assert s.n_channels == 3
    assert s.channel_component == (1, 3, 5)  # fy, mx, mz: the cell's (docs/world.md)
    np.testing.assert_array_equal(s.wrench_from_channels([70.0, 0.1, -0.2]), [0, 70.0, 0, 0.1, 0, -0.2])


def test_filter_step_response_at_sample_instants():
    a = 50.0
    s = sensor(**IDEAL, filter_pole_rad_s=a)
    s.reset(wrench(), R_DOWN)
    step = wrench(fy=70.0, mx=2.0, mz=-1.0)
    for k in range(1, 31):  # 30 A/D periods of 10 ms = 25 ticks
        for _ in range(25):
            s.advance(TICK_S, step, R_DOWN)
        expected = (1.0 - math.exp(-a * 0.01 * k)) * np.array([70.0, 2.0, -1.0])
        np.testing.assert_allclose(s.sample(), expected, rtol=1e-10, atol=1e-12)


def test_filter_is_exact_for_variable_steps():
    a = 50.0
    s = sensor(**IDEAL, filter_pole_rad_s=a)
    s.reset(wrench(), R_DOWN)
    steps = [0.0016, 0.0004, 0.0004, 0.0016, 0.0032, 0.0028]  # 10 ms in uneven pieces
    for dt in steps:
        s.advance(dt, wrench(fy=10.0), R_DOWN)
    assert s.sample()[0] == pytest.approx(10.0 * (1.0 - math.exp(-a * 0.01)), rel=1e-12)


def test_reset_is_steady_state():
    s = sensor(**IDEAL)
    s.reset(wrench(fy=42.0), R_DOWN)
    for _ in range(100):
        s.advance(TICK_S, wrench(fy=42.0), R_DOWN)
    assert s.sample()[0] == pytest.approx(42.0, rel=1e-12)


def test_quantisation_step():
    res_n, res_nm = 0.5, 0.02
    s = sensor(**{**IDEAL, "resolution_n": res_n, "resolution_nm": res_nm})
    for f in np.linspace(-20.0, 20.0, 97):
        w = wrench(fy=f, mz=f / 100.0)
        s.reset(w, R_DOWN)
        r = s.sample()
        assert r[0] / res_n == pytest.approx(round(r[0] / res_n), abs=1e-9)
        assert r[2] / res_nm == pytest.approx(round(r[2] / res_nm), abs=1e-9)
        assert abs(r[0] - f) <= res_n / 2 + 1e-12
        assert abs(r[2] - f / 100.0) <= res_nm / 2 + 1e-12
    # two inputs less than one step apart read the same count, one step apart differ by it
    s.reset(wrench(fy=10.1), R_DOWN)
    a = s.sample()[0]
    s.reset(wrench(fy=10.2), R_DOWN)
    assert s.sample()[0] == a
    s.reset(wrench(fy=10.1 + res_n), R_DOWN)
    assert s.sample()[0] - a == pytest.approx(res_n, abs=1e-12)


def test_noise_rms_and_mean():
    noise_n, noise_nm, n = 0.3, 0.01, 20000
    s = sensor(**{**IDEAL, "noise_n": noise_n, "noise_nm": noise_nm, "offset": (4.0, 0.05, -0.08)})
    s.reset(wrench(fy=70.0), R_DOWN)
    r = np.array([s.sample() for _ in range(n)])
    # the sample std of n normal draws has relative standard error 1 / sqrt(2 n) = 0.5 %
    np.testing.assert_allclose(r.std(axis=0), [noise_n, noise_nm, noise_nm], rtol=0.03)
    se = np.array([noise_n, noise_nm, noise_nm]) / math.sqrt(n)
    assert np.all(np.abs(r.mean(axis=0) - [74.0, 0.05, -0.08]) < 5 * se)


def test_calibration_makes_rest_reading_zero_mean():
    # everything on: offsets, gravity, crosstalk, noise, quantisation
    s = sensor(seed=3)
    R = R_DOWN @ rot_x(math.radians(10.0))
    s.reset(wrench(), R)
    s.calibrate(np.mean([s.sample() for _ in range(400)], axis=0), R)
    rest = np.array([s.calibrated(s.sample(), R) for _ in range(4000)])
    p = s.params
    # the mean of quantised readings is biased by at most half a step
    tolerance = np.array([p.resolution_n, p.resolution_nm, p.resolution_nm]) / 2 + 5 * np.array(
        [p.noise_n, p.noise_nm, p.noise_nm]
    ) / math.sqrt(400)
    assert np.all(np.abs(rest.mean(axis=0)) < tolerance)


def test_gravity_load_matches_statics():
    s = sensor(**{**IDEAL, "tool_mass_kg": 2.0, "tool_cog_mm": (0.0, -175.0, 0.0)})
    mg = 2.0 * 9.81
    # pointing down: the flange holds the tool up, read as pulling back from the work
    np.testing.assert_allclose(s.gravity_wrench(R_DOWN), [0, -mg, 0, 0, 0, 0], atol=1e-12)
    # horizontal along base y (tool frame = base): weight at 175 mm behind the TCP;
    # the flange lifts (+z) and holds the moment r_cog x (-mg z) = 0.175 mg about x
    np.testing.assert_allclose(s.gravity_wrench(np.eye(3)), [0, 0, mg, -0.175 * mg, 0, 0], atol=1e-12)
    s.reset(wrench(fy=70.0), R_DOWN)
    assert s.sample()[0] == pytest.approx(70.0 - mg, rel=1e-12)


def test_gravity_compensation_after_reorientation():
    s = sensor(**{**IDEAL, "tool_mass_kg": 2.0, "tool_cog_mm": (5.0, -175.0, 3.0), "offset": (4.0, 0.05, -0.08)})
    R_cal = R_DOWN
    s.reset(wrench(), R_cal)
    s.calibrate(s.sample(), R_cal)
    for R in (R_DOWN @ rot_z(math.radians(15.0)), R_DOWN @ rot_x(math.radians(-25.0)), np.eye(3)):
        s.reset(wrench(), R)
        raw = s.sample()
        assert np.max(np.abs(raw - (np.array([4.0, 0.05, -0.08]) + s.channels_of(s.gravity_wrench(R))))) < 1e-12
        np.testing.assert_allclose(s.calibrated(raw, R), 0.0, atol=1e-12)
        s.reset(wrench(fy=70.0, mz=0.3), R)
        np.testing.assert_allclose(s.calibrated(s.sample(), R), [70.0, 0.0, 0.3], atol=1e-12)


def test_gravity_compensation_residual_is_the_crosstalk_of_the_change():
    c = 0.015
    s = sensor(**{**IDEAL, "tool_mass_kg": 2.0, "cross_coupling": c})
    s.reset(wrench(), R_DOWN)
    s.calibrate(s.sample(), R_DOWN)
    R = R_DOWN @ rot_z(math.radians(30.0))
    s.reset(wrench(), R)
    residual = s.calibrated(s.sample(), R)
    change = s.channels_of(s.gravity_wrench(R) - s.gravity_wrench(R_DOWN))
    ranges = np.array([300.0, 20.0, 20.0])
    bound = c * ranges * np.sum(np.abs(change) / ranges)
    assert np.all(np.abs(residual) <= bound + 1e-12)
    assert np.max(np.abs(residual)) > 0.0


def test_cross_coupling_magnitude():
    c = 0.015
    s = sensor(**{**IDEAL, "cross_coupling": c})
    s.reset(wrench(fy=100.0), R_DOWN)
    # 100 N is 1/3 of the 300 N range: c/3 of the 20 Nm torque ranges
    np.testing.assert_allclose(s.sample(), [100.0, c * 100.0 / 300.0 * 20.0, c * 100.0 / 300.0 * 20.0], rtol=1e-12)
    s.reset(wrench(mz=2.0), R_DOWN)
    np.testing.assert_allclose(s.sample(), [c * 0.1 * 300.0, c * 0.1 * 20.0, 2.0], rtol=1e-12)
    # a full matrix is taken as given
    m = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.05), (0.01, 0.0, 1.0))
    s = sensor(**{**IDEAL, "cross_coupling": m})
    s.reset(wrench(fy=30.0, mz=1.0), R_DOWN)
    np.testing.assert_allclose(s.sample(), [30.0, 0.05, 1.0 + 0.01 * 30.0 / 300.0 * 20.0], rtol=1e-12)


def test_saturation_clips_and_flags():
    s = sensor(**IDEAL)
    s.reset(wrench(fy=420.0), R_DOWN)
    r = s.sample()
    assert r[0] == 300.0 and s.saturated(r) == 0 and s.saturated_channel == 0
    s.reset(wrench(fy=-70.0, mz=-25.0), R_DOWN)
    r = s.sample()
    assert r[2] == -20.0 and s.saturated(r) == 2 and s.saturated_channel == 2
    s.reset(wrench(fy=299.0, my=19.9), R_DOWN)
    assert s.saturated(s.sample()) is None and s.saturated_channel is None


def test_determinism_with_a_fixed_seed():
    def run(seed):
        s = sensor(seed=seed)
        s.reset(wrench(), R_DOWN)
        out = []
        for k in range(200):
            s.advance(TICK_S, wrench(fy=70.0 * (k > 20), mz=0.01 * k), R_DOWN)
            out.append(s.sample())
        return np.array(out)

    np.testing.assert_array_equal(run(7), run(7))
    assert not np.array_equal(run(7), run(8))


def test_bad_parameters_are_refused():
    with pytest.raises(ValueError, match="unknown sensor channel"):
        SensorParams(channels=("fy", "tq"), offset=(0, 0))
    with pytest.raises(ValueError, match="offset"):
        SensorParams(channels=("fy",))
    with pytest.raises(ValueError, match="same component"):
        SensorParams(channels=("fy", "fy"), offset=(0, 0))
    with pytest.raises(ValueError):
        SensorParams(range_n=0.0)
    with pytest.raises(ValueError):
        SensorParams(cross_coupling=((1.0, 0.0), (0.0, 1.0)))


def test_pressing_on_the_workpiece_reads_the_contact_force():
    from rrl.world.workpiece import ToolFace, Workpiece, WorkpieceParams, paper_profile

    wp = Workpiece(WorkpieceParams(np.eye(4), paper_profile(), 1.0), ToolFace(radius_mm=25.0))
    s = sensor(seed=11)
    T = np.eye(4)
    T[:3, :3] = R_DOWN
    T[:3, 3] = (0.0, 0.0, 0.005)  # 5 mm above the flat start: calibrate here
    s.reset(wp.contact(T).wrench, R_DOWN)
    s.calibrate(np.mean([s.sample() for _ in range(20)], axis=0), R_DOWN)
    T[2, 3] = -0.070  # 70 mm into the 1 N/mm surface: 70 N
    w = wp.contact(T).wrench
    for _ in range(25 * 30):  # 0.3 s = 15 filter time constants
        s.advance(TICK_S, w, R_DOWN)
    readings = np.array([s.calibrated(s.sample(), R_DOWN) for _ in range(200)])
    p = s.params
    crosstalk = p.cross_coupling * 70.0 / p.range_n * p.range_nm
    calib_error = np.array([p.noise_n, p.noise_nm, p.noise_nm]) * 5 / math.sqrt(20) + np.array(
        [p.resolution_n, p.resolution_nm, p.resolution_nm]
    )
    assert np.all(np.abs(readings.mean(axis=0) - [70.0, crosstalk, crosstalk]) < calib_error)


def test_noise_is_the_generators_stream_one_sample_after_another():
    """Noise is drawn in blocks for speed: still sample k gets the generator's draws
    3k .. 3k+2, across block boundaries, as one draw per sample would give them."""
    noise_n, noise_nm = 0.3, 0.01
    s = sensor(seed=11, **{**IDEAL, "noise_n": noise_n, "noise_nm": noise_nm})
    s.reset(wrench(), R_DOWN)
    readings = np.array([s.sample() for _ in range(600)])  # more than two blocks
    reference = np.random.default_rng(11)
    expected = np.array([reference.standard_normal(3) for _ in range(600)]) * [noise_n, noise_nm, noise_nm]
    np.testing.assert_array_equal(readings, expected)


def test_calibrated_reading_subtracts_zero_and_known_gravity_change():
    s = sensor(seed=5)
    R0, R1 = R_DOWN, R_DOWN @ rot_z(math.radians(30.0)) @ rot_x(math.radians(-20.0))
    s.reset(wrench(), R0)
    zero = np.mean([s.sample() for _ in range(50)], axis=0)
    s.calibrate(zero, R0)
    reading = np.array([71.5, 0.125, -0.04])
    # the tool's weight on fy, mx, mz per base-Z direction seen from the tool: m g [z; c x z]
    c = np.array(s.params.tool_cog_mm) * 1e-3
    cross = np.array([[0.0, -c[2], c[1]], [c[2], 0.0, -c[0]], [-c[1], c[0], 0.0]])
    known = s.params.tool_mass_kg * s.params.gravity_m_s2 * np.vstack((np.eye(3), cross))[[1, 3, 5]]
    expected = reading - (zero - known @ R0[2]) - known @ R1[2]
    np.testing.assert_allclose(s.calibrated(reading, R1), expected, rtol=0, atol=1e-12)


def test_compensation_sees_the_weight_through_the_filter_while_the_tool_turns():
    """A tool turning at 20 deg/s out of contact: the reading lags its weight by the
    filter's time constant. compensated() runs the known load through a twin of the
    filter (the same ramp between samples as the sensor integrates) and reads zero;
    calibrated(), the static compensation, leaves the lag as a torque."""
    s = sensor(**{**IDEAL, "tool_mass_kg": 2.0, "tool_cog_mm": (0.0, -175.0, 0.0)})
    s.reset(wrench(), R_DOWN)
    s.calibrate(s.sample(), R_DOWN)
    period = 0.01
    static, filtered = [], []
    for k in range(1, 60):
        R = R_DOWN @ rot_z(math.radians(0.2 * k))  # 0.2 deg per 10 ms about tool z
        s.advance_ramp_to(period, wrench(), R)
        raw = s.sample()
        static.append(s.calibrated(raw, R))
        filtered.append(s.compensated(raw, R, period))
    np.testing.assert_allclose(filtered, 0.0, atol=1e-12)
    # the static compensation's residual: weight gradient x turn rate x filter time constant
    gradient = 2.0 * 9.81 * 0.175  # mz per rad of turn about tool z, at the start
    lag = gradient * math.radians(20.0) / s.params.filter_pole_rad_s
    assert np.abs(np.array(static)[-1, 2]) == pytest.approx(lag, rel=0.1)
