"""The wrist force sensor: analog anti-alias filter, then A/D channels.

Each A/D channel measures one component of the wrench the tool exerts on the work, at
the TCP, in the tool frame (docs/design.md). The paper's sensor is three-dimensional:
the force along the approach axis and two torques. We read its ``FSEL 0 1 0 0 2 3`` as
channel 1 = fy, channel 2 = mx (pitch, about tool x: the direction of motion), channel 3 = mz
(yaw, about tool z), as docs/world.md explains.

The chain, in the order the signal meets it (docs/world.md):

1. the true wrench plus the gravity load of sensor and tool (mass and centre of gravity
   in the tool frame; it changes with the tool orientation);
2. cross-coupling: each channel picks up a fraction of the other measured components,
   the fraction counted in full scale (1 % means 1 % of the other channel's range per
   full-scale load on it), as sensor data sheets specify crosstalk;
3. the analog first-order anti-alias filter, pole ``a`` (rad/s), integrated exactly for
   an input held over each step;
4. at the A/D instant: the constant offset of sensor and A/D, seeded Gaussian noise,
   quantisation to the A/D resolution, clipping to the measuring range.

``CALIBRATE FS`` (:meth:`ForceSensor.calibrate`) stores the zero seen at rest out of
contact; :meth:`ForceSensor.calibrated` removes it and, as controllers do with a known
load, the change of the tool's gravity since the calibration pose.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from operator import mul

import numpy as np

COMPONENTS = ("fx", "fy", "fz", "mx", "my", "mz")  # wrench layout, N then Nm
MM = 1e-3  # metres per millimetre
# Below this fraction of the range a reading counts as saturated (it is clipped there).
_SATURATION_MARGIN = 1e-9
# A/D samples whose noise is drawn from the generator at once: one call per sample costs
# more than the sample's arithmetic. The values are the same as drawn one sample at a
# time (numpy's Generator fills a block in order), as long as nothing else draws from
# the same generator meanwhile.
_NOISE_BLOCK = 256


@functools.lru_cache(maxsize=8)
def _ramp_coefficients(a_dt: float) -> tuple[float, float, float]:
    """(e, 1 - e, ramp) of the first-order filter's exact step for an input running
    linearly over the step, a_dt = pole x step: y1 = e y0 + (1 - e) u0 + ramp (u1 - u0),
    e = exp(-a dt), ramp = 1 - (1 - e) / (a dt). Cached: every 10 ms period has the same
    step (the cache returns the very floats the computation gives)."""
    one_minus_e = -math.expm1(-a_dt)
    return 1.0 - one_minus_e, one_minus_e, 1.0 - one_minus_e / a_dt


@dataclass(frozen=True)
class SensorParams:
    """A wrist force sensor with A/D channels.

    ``channels``: the wrench component each A/D channel measures (``fx`` .. ``mz``);
    channel n of FSEL is ``channels[n - 1]``. ``offset``: raw offset per channel (N or
    Nm). ``noise_n`` / ``noise_nm``: rms noise of force / torque channels (N, Nm).
    ``resolution_n`` / ``resolution_nm``: A/D step (N, Nm per count; 0 = continuous).
    ``range_n`` / ``range_nm``: measuring range (N, Nm); readings clip there.
    ``cross_coupling``: crosstalk between channels, a fraction of full scale, either
    one number for every pair or the full n x n matrix (diagonal near 1).
    ``filter_pole_rad_s``: pole of the analog anti-alias filter (rad/s; inf = none).
    ``tool_mass_kg`` and ``tool_cog_mm``: gravity load of sensor and tool, centre of
    gravity in the tool frame (mm from the TCP). ``gravity_m_s2``: g, along -z of base.
    """

    channels: tuple[str, ...] = ("fy", "mx", "mz")
    offset: tuple[float, ...] = (4.0, 0.05, -0.08)
    noise_n: float = 0.3
    noise_nm: float = 0.002
    resolution_n: float = 0.5
    resolution_nm: float = 0.005
    range_n: float = 300.0
    range_nm: float = 20.0
    cross_coupling: float | tuple[tuple[float, ...], ...] = 0.002
    filter_pole_rad_s: float = 50.0
    tool_mass_kg: float = 2.0
    tool_cog_mm: tuple[float, float, float] = (0.0, -175.0, 0.0)
    gravity_m_s2: float = 9.81

    def __post_init__(self) -> None:
        object.__setattr__(self, "channels", tuple(self.channels))
        object.__setattr__(self, "offset", tuple(float(v) for v in self.offset))
        object.__setattr__(self, "tool_cog_mm", tuple(float(v) for v in self.tool_cog_mm))
        if not self.channels:
            raise ValueError("a force sensor needs at least one channel")
        for name in self.channels:
            if name not in COMPONENTS:
                raise ValueError(f"unknown sensor channel '{name}': use one of {', '.join(COMPONENTS)}")
        if len(set(self.channels)) != len(self.channels):
            raise ValueError("two sensor channels measure the same component")
        if len(self.offset) != len(self.channels):
            raise ValueError(f"sensor offset has {len(self.offset)} values for {len(self.channels)} channels")
        if len(self.tool_cog_mm) != 3:
            raise ValueError("tool centre of gravity has 3 coordinates (mm)")
        for name in ("noise_n", "noise_nm", "resolution_n", "resolution_nm", "tool_mass_kg"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"sensor {name} must be >= 0")
        for name in ("range_n", "range_nm", "filter_pole_rad_s"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"sensor {name} must be > 0")
        n = len(self.channels)
        if not isinstance(self.cross_coupling, (int, float)):
            matrix = np.asarray(self.cross_coupling, dtype=float)
            if matrix.shape != (n, n):
                raise ValueError(f"sensor cross_coupling matrix must be {n} x {n}")

    def coupling_matrix(self) -> np.ndarray:
        """Crosstalk as an n x n matrix of full-scale fractions (identity = none)."""
        n = len(self.channels)
        if isinstance(self.cross_coupling, (int, float)):
            c = float(self.cross_coupling)
            return np.eye(n) + c * (np.ones((n, n)) - np.eye(n))
        return np.array(self.cross_coupling, dtype=float)


class ForceSensor:
    """A wrist force sensor; see the module docstring for the signal chain.

    Call :meth:`advance` on every simulation step with the true wrench, and
    :meth:`sample` at the A/D instants (every 10 ms).
    """

    def __init__(self, params: SensorParams, rng: np.random.Generator) -> None:
        self.params = params
        self._rng = rng
        self.channel_component: tuple[int, ...] = tuple(COMPONENTS.index(c) for c in params.channels)
        self.n_channels = n = len(self.channel_component)
        idx = np.array(self.channel_component)
        is_force = idx < 3
        self._range = np.where(is_force, params.range_n, params.range_nm)
        self._resolution = np.where(is_force, params.resolution_n, params.resolution_nm)
        self._noise = np.where(is_force, params.noise_n, params.noise_nm)
        self._offset = np.array(params.offset)
        # Crosstalk in full-scale fractions, turned into physical units per channel pair.
        coupling = params.coupling_matrix() * self._range[:, None] / self._range[None, :]
        # Gravity reading (tool-on-work sign): m g [z; c x z], z = base Z seen from the
        # tool (row 2 of R_tool): the flange holds the tool up against its weight.
        cog = np.array(params.tool_cog_mm) * MM
        skew = np.array([[0.0, -cog[2], cog[1]], [cog[2], 0.0, -cog[0]], [-cog[1], cog[0], 0.0]])
        self._gravity6 = params.tool_mass_kg * params.gravity_m_s2 * np.vstack((np.eye(3), skew))
        self._from_gravity = coupling @ self._gravity6[idx]
        # The controller knows the load but not the crosstalk: it compensates the ideal part.
        self._gravity_known = self._gravity6[idx]
        # The per-step work is a few dozen multiply-adds: plain Python floats beat numpy
        # calls on vectors this short. Per channel: coefficients of the measured
        # components, of base Z in the tool frame, and the A/D constants.
        self._rows = [tuple(coupling[i].tolist() + self._from_gravity[i].tolist()) for i in range(n)]
        self._ad = [
            (float(self._offset[i]), float(self._noise[i]), float(self._resolution[i]), float(self._range[i]))
            for i in range(n)
        ]
        self._saturation_limits = (self._range * (1.0 - _SATURATION_MARGIN)).tolist()
        #: the first channel at its range limit in the last sample(), or None
        self.saturated_channel: int | None = None
        self._state = [0.0] * n  # analog filter output, N / Nm
        self._input = [0.0] * n  # filter input of the last reset / advance, N / Nm
        self._zero = np.zeros(n)
        self._is_calibrated = False
        self._noise_rows: list[list[float]] = []
        self._noise_next = 0
        self._last_dt = -1.0
        self._alpha = 1.0

    # -- analog part --------------------------------------------------------------------

    def _analog_input(self, wrench_tool: np.ndarray, R_tool: np.ndarray) -> list[float]:
        """Filter input of every channel: coupled true wrench plus gravity (N, Nm)."""
        w = wrench_tool.tolist() if isinstance(wrench_tool, np.ndarray) else list(wrench_tool)
        inputs = [w[c] for c in self.channel_component]
        inputs += R_tool[2].tolist() if isinstance(R_tool, np.ndarray) else list(R_tool[2])
        return [sum(map(mul, row, inputs)) for row in self._rows]

    def reset(self, wrench_tool: np.ndarray, R_tool: np.ndarray) -> None:
        """Put the filter at steady state for this wrench (tool frame) and orientation."""
        self._state = self._input = self._analog_input(wrench_tool, R_tool)

    def advance(self, dt_s: float, wrench_tool: np.ndarray, R_tool: np.ndarray) -> None:
        """Filter the true wrench (tool frame) plus gravity over ``dt_s`` seconds.

        ``R_tool``: 3x3 tool orientation in the base frame. The input is held over the
        step; the first-order filter is integrated exactly for it.
        """
        if dt_s != self._last_dt:
            self._last_dt = dt_s
            self._alpha = -math.expm1(-self.params.filter_pole_rad_s * dt_s)
        alpha = self._alpha
        self._input = self._analog_input(wrench_tool, R_tool)
        # strict=False: every plant step; both lists have the channel count, fixed at construction
        self._state = [y + alpha * (u - y) for y, u in zip(self._state, self._input, strict=False)]

    def advance_ramp(
        self, dt_s: float, wrench_start: np.ndarray, wrench_end: np.ndarray, R_start: np.ndarray, R_end: np.ndarray
    ) -> None:
        """Like :meth:`advance`, for an input that runs linearly from its value at
        (``wrench_start``, ``R_start``) to its value at (``wrench_end``, ``R_end``) over
        ``dt_s`` (first-order hold); the filter is integrated exactly for that ramp:
        y1 = e y0 + (1 - e) u0 + (u1 - u0) (1 - (1 - e) / (a dt)), e = exp(-a dt)."""
        self._input = self._analog_input(wrench_start, R_start)
        self.advance_ramp_to(dt_s, wrench_end, R_end)

    def advance_ramp_to(self, dt_s: float, wrench_end: np.ndarray, R_end: np.ndarray) -> None:
        """:meth:`advance_ramp` from the input of the last :meth:`reset`, :meth:`advance`
        or ramp to the one of (``wrench_end``, ``R_end``): the caller that ramps from
        tick to tick saves working out the start input again."""
        e, one_minus_e, ramp = _ramp_coefficients(self.params.filter_pole_rad_s * dt_s)
        u0s = self._input
        u1s = self._input = self._analog_input(wrench_end, R_end)
        # strict=False: every 10 ms; all three lists have the channel count, fixed at construction
        self._state = [
            e * y + one_minus_e * u0 + ramp * (u1 - u0) for y, u0, u1 in zip(self._state, u0s, u1s, strict=False)
        ]

    @property
    def analog(self) -> np.ndarray:
        """The filter output of every channel (N, Nm), without offset and noise."""
        return np.array(self._state)

    # -- A/D ----------------------------------------------------------------------------

    def sample(self) -> np.ndarray:
        """A/D reading of every channel (N, Nm): raw, with offset, noise, steps, range.
        Also sets :attr:`saturated_channel` for this reading."""
        if self._noise_next == len(self._noise_rows):
            self._noise_rows = self._rng.standard_normal((_NOISE_BLOCK, self.n_channels)).tolist()
            self._noise_next = 0
        noise = self._noise_rows[self._noise_next]
        self._noise_next += 1
        out = []
        # strict=False: every 10 ms; state, noise row and A/D table have the channel count by construction
        for y, e, (offset, sigma, step, full_scale) in zip(self._state, noise, self._ad, strict=False):
            v = y + offset + sigma * e
            if step > 0.0:
                v = math.floor(v / step + 0.5) * step  # nearest count, halves upward
            out.append(min(max(v, -full_scale), full_scale))
        self.saturated_channel = self.saturated(out)
        return np.array(out)

    def saturated(self, reading: np.ndarray | Sequence[float]) -> int | None:
        """Index of the first channel at its range limit, or None."""
        values = reading.tolist() if isinstance(reading, np.ndarray) else reading
        # strict=False: every 10 ms; a reading has the channel count (sample's output)
        for i, (v, limit) in enumerate(zip(values, self._saturation_limits, strict=False)):
            if v >= limit or v <= -limit:
                return i
        return None

    # -- calibration --------------------------------------------------------------------

    def gravity_wrench(self, R_tool: np.ndarray) -> np.ndarray:
        """The wrench (6,) the tool's weight puts on the sensor at orientation ``R_tool``."""
        return self._gravity6 @ np.asarray(R_tool, dtype=float)[2]

    def calibrate(self, readings: np.ndarray, R_tool: np.ndarray) -> None:
        """CALIBRATE FS: store the zero from averaged raw readings taken at rest, out of
        contact, at tool orientation ``R_tool``."""
        readings = np.asarray(readings, dtype=float)
        if readings.shape != (self.n_channels,):
            raise ValueError(f"calibration needs {self.n_channels} channel readings")
        R_tool = np.asarray(R_tool, dtype=float)
        self._zero = readings - self._gravity_known @ R_tool[2]
        self._is_calibrated = True
        # per channel: the zero and the known gravity's coefficients of base Z in the tool
        self._calibration_rows = [
            (z, *g) for z, g in zip(self._zero.tolist(), self._gravity_known.tolist(), strict=True)
        ]
        # the compensation's twin of the anti-alias filter, at rest: base Z seen from the
        # tool, filtered, and the last sampled one (see compensated)
        self._load_direction = R_tool[2].tolist()
        self._load_input = list(self._load_direction)

    @property
    def is_calibrated(self) -> bool:
        return self._is_calibrated

    def calibrated(self, reading: np.ndarray, R_tool: np.ndarray) -> np.ndarray:
        """Reading (N, Nm) minus the zero and minus the change of tool gravity since the
        calibration, for a tool that has been at rest at ``R_tool`` (the static case of
        :meth:`compensated`); before any calibration the raw reading, unchanged."""
        if not self._is_calibrated:
            return np.array(reading, dtype=float)
        return self._minus_load(reading, R_tool[2].tolist())

    def compensated(self, reading: np.ndarray, R_tool: np.ndarray, dt_s: float) -> np.ndarray:
        """What the controller reads every sample: :meth:`calibrated` for a moving tool.

        The tool's weight reaches the channels through the analog filter, so while the
        tool turns the reading lags its instantaneous weight; compensating that would
        leave a residual of the weight's change over the filter's time constant (the
        tool's 3.4 Nm per rad of tilt at 20 ms is twelve times the face's rotational
        stiffness: the zero-torque loops would act on it and go unstable). So the known
        load goes through a twin of the filter: base Z seen from the tool, sampled every
        ``dt_s`` at ``R_tool`` and run linearly between samples — as the sensor's own
        filter integrates it (advance_ramp_to). The crosstalk of the weight stays
        uncompensated: the controller does not know it."""
        if not self._is_calibrated:
            return np.array(reading, dtype=float)
        e, one_minus_e, ramp = _ramp_coefficients(self.params.filter_pole_rad_s * dt_s)
        u1s = R_tool[2].tolist()
        self._load_direction = [
            e * y + one_minus_e * u0 + ramp * (u1 - u0)
            # strict=False: every 10 ms; three components of base Z each
            for y, u0, u1 in zip(self._load_direction, self._load_input, u1s, strict=False)
        ]
        self._load_input = u1s
        return self._minus_load(reading, self._load_direction)

    def _minus_load(self, reading: np.ndarray, z: list[float]) -> np.ndarray:
        """Reading minus the zero and the known gravity for base Z seen from the tool = z."""
        # on floats: three channels of a few multiply-adds, every 10 ms (so strict=False: the
        # reading and the calibration rows both have the channel count)
        z0, z1, z2 = z
        return np.array(
            [(v - c) - (g0 * z0 + g1 * z1 + g2 * z2)
             for v, (c, g0, g1, g2) in zip(reading.tolist(), self._calibration_rows, strict=False)]
        )  # fmt: skip

    # -- helpers ------------------------------------------------------------------------

    def channels_of(self, wrench: np.ndarray) -> np.ndarray:
        """The measured components of a wrench (6,), in channel order, without errors."""
        return np.asarray(wrench, dtype=float)[list(self.channel_component)]

    def wrench_from_channels(self, values: Sequence[float]) -> np.ndarray:
        """A wrench (6,) with channel values in their components, 0 where unmeasured."""
        w = np.zeros(6)
        w[list(self.channel_component)] = values
        return w
