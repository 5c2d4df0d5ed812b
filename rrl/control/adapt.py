"""Adaptive force gain (paper section 2.3): follow the environment stiffness.

A position-based force loop has loop gain K_f * k: the designed gain is right for one
stiffness k only. The reference model of the paper is the loop designed by root locus,
with loop gain K_0 (``design_loop_gain`` of rrl.control.design). Perfect model
following means K_f(k) * k = K_0, so per force-controlled direction we

1. differentiate the measured force F and the measured tool position x with the same
   **state variable filter** G_f(s) = s / (1 + T s) (the position also passes through
   a copy of the sensor's anti-alias filter, so both signals see the same dynamics and
   F = k x - F_0 gives dF_f = k dx_f exactly; F_0 drops out);
2. estimate k by scalar **RLS with forgetting factor** lambda (0.7 by default, the
   paper's best) on dF_f = k dx_f — noise enters the output, not the regressor, so the
   estimate is unbiased;
3. set K_f = K_0 / k_hat, with k_hat bounded to [k_min, k_max].

Identification runs only with excitation and contact: while |dF_f| is above a threshold
epsilon set from the sensor's noise and resolution, |dx_f| above the position noise
floor, and the force itself above the noise and, in a translational direction, above
the force loop's contact threshold (a bouncing tool off the surface has dF_f = 0 with
dx_f != 0, which must not read as a soft surface; and a sensor without noise would
otherwise identify in free space, where the gravity crosstalk a turning tool shows is
all the force there is). It runs only in a
window of ``window`` samples after each excitation onset (dF_f rising above epsilon
after at least ``quiet`` samples below it): the contact onset of the paper, and any
later event. Later onsets are how the loop re-identifies a stiffness that changes while
the tool stays in contact: a stiffer stretch raises the loop gain, the loop starts to
ring, the ringing is excitation, a window opens and the gain comes down before the
ringing grows. The covariance is bounded (no blow-up without excitation: it is not
updated at all then).

Torque directions pressed by a flat face have a tilt stiffness that is the normal
stiffness times the face's mean squared lever arm, so while a force direction is
controlled the torque directions take their stiffness from its estimate (scaled by
the same ratio as at the design point) rather than from their own regression: the
torques are small, noisy, and change with the normal force at a fixed tilt, which a
regression on the tilt alone reads as a wrong stiffness. Without a controlled force
direction, torque directions are identified on their own.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class AdaptationSettings:
    """Tuning of the adaptation; defaults follow the paper where it gives a value."""

    forgetting: float = 0.7  # RLS lambda
    filter_time_s: float = 0.05  # T of the state variable filter s / (1 + T s)
    window: int = 40  # samples of identification after an excitation onset
    quiet: int = 10  # samples below epsilon that end an event
    epsilon_sigmas: float = 4.0  # threshold on dF_f, in rms of its noise
    stiffness_range: float = 64.0  # k_hat within [k_design / range, k_design * range]
    # P is kept in units of 1 / psi_ref^2, psi_ref the regressor (filtered velocity) of
    # a slow contact motion: 1 mm/s, or 0.01 rad/s for rotations. P0 trusts the first
    # excited samples; the bound keeps P finite however long the excitation lasts.
    covariance_initial: float = 1e2
    covariance_max: float = 1e4


def derivative_filter_noise_gain(sample_s: float, filter_time_s: float) -> float:
    """rms of the state-variable-filter output per unit rms of white input noise.

    The filter y = (u - x) / T, x(k+1) = a x(k) + (1 - a) u(k), a = exp(-Ts/T) has the
    impulse response 1/T, -(1-a) a^(j-1) / T, ...; its H2 norm is closed-form.
    """
    a = math.exp(-sample_s / filter_time_s)
    return math.sqrt(1.0 + (1.0 - a) / (1.0 + a)) / filter_time_s


class StiffnessAdaptation:
    """Per-direction RLS estimate of the stiffness and the model-following gain.

    ``design_stiffness``: per direction, the stiffness the loop gain K_0 was designed at
    (N/m for translations, Nm/rad for rotations). ``force_noise``: rms of one sample of
    the measured force per direction (noise and quantisation), N or Nm.
    ``position_noise``: rms of the measured position per direction (m or rad).
    ``contact_force``: the force (N) below which a translational direction is in free
    space (the force law's contact threshold): no identification below it, whatever
    the noise (0: the noise alone sets the floor).
    """

    def __init__(
        self,
        design_loop_gain: float,
        design_stiffness: np.ndarray,
        force_noise: np.ndarray,
        position_noise: np.ndarray,
        sample_s: float,
        filter_pole_rad_s: float,
        settings: AdaptationSettings = AdaptationSettings(),
        contact_force: float = 0.0,
    ) -> None:
        self.settings = settings
        self.K0 = float(design_loop_gain)
        self.k_design = np.asarray(design_stiffness, dtype=float)
        self.k_min = self.k_design / settings.stiffness_range
        self.k_max = self.k_design * settings.stiffness_range
        gain = derivative_filter_noise_gain(sample_s, settings.filter_time_s)
        self.epsilon = settings.epsilon_sigmas * gain * np.asarray(force_noise, dtype=float)
        self.psi_min = settings.epsilon_sigmas * gain * np.asarray(position_noise, dtype=float)
        self.force_min = settings.epsilon_sigmas * np.asarray(force_noise, dtype=float)
        self.force_min[:3] = np.maximum(self.force_min[:3], contact_force)
        self._psi_ref = np.array([1e-3] * 3 + [1e-2] * 3)[: len(self.k_design)]
        self.p_max = settings.covariance_max / self._psi_ref**2
        self._sample_s = sample_s
        self._pole = filter_pole_rad_s
        self.k_hat = self.k_design.copy()
        self.active = False
        self.reset()

    def reset(self) -> None:
        """Forget the filters' state (a new FTRACK); the stiffness estimate is kept."""
        n = len(self.k_design)
        # The three filters (the state-variable filter s / (1 + T s) on force and
        # position, the anti-alias twin a / (s + a) on position) run inline on Python
        # floats in update(): six short loops per 10 ms beat ~40 numpy calls.
        self._sv_a = math.exp(-self._sample_s / self.settings.filter_time_s)
        self._lag_c = math.exp(-self._sample_s * self._pole)
        self._filters_started = False
        self._force_state = [0.0] * n
        self._lag_state = [0.0] * n
        self._position_state = [0.0] * n
        self.P = self.settings.covariance_initial / self._psi_ref**2
        self._window_left = [0] * n
        self._quiet_count = [self.settings.quiet] * n
        self._identifying = [False] * n
        self._epsilon = self.epsilon.tolist()
        self._psi_min = self.psi_min.tolist()
        self._force_min = self.force_min.tolist()
        self._mask: list[bool] | None = None  # the force-controlled directions, set by the first update
        self._learning = self.active
        self._gains = self.gains()

    @property
    def identifying(self) -> np.ndarray:
        """Per direction: whether the last sample was used to identify the stiffness."""
        return np.array(self._identifying)

    def gains(self) -> np.ndarray:
        """K_f = K_0 / k_hat per direction (m/N, rad/Nm)."""
        return self.K0 / self.k_hat

    def update(
        self, force: np.ndarray | Sequence[float], position: np.ndarray | Sequence[float], mask: np.ndarray
    ) -> np.ndarray:
        """One 10 ms sample: measured force and tool position per direction (SI); ``mask``
        marks the force-controlled directions (the same on every call between two
        :meth:`reset`). Returns the gains to use."""
        # as lists (the force loop passes its travel as one already)
        f = force.tolist() if isinstance(force, np.ndarray) else [float(v) for v in force]
        x = position.tolist() if isinstance(position, np.ndarray) else [float(v) for v in position]
        m = np.asarray(mask, dtype=bool).tolist()
        n = len(f)
        first = not self._filters_started
        if first:
            # At rest on the first sample: the derivative filters start at zero output.
            self._force_state = list(f)
            self._lag_state = list(x)
            self._position_state = list(x)
            self._filters_started = True
            self._mask = m
            # Only force-controlled directions are identified: the filters of the others
            # are not run (reset() restarts them all for the next FTRACK).
            self._directions = [i for i in range(n) if m[i]]
        elif m != self._mask:
            raise ValueError("the force-controlled directions changed without a reset()")
        a, c, T = self._sv_a, self._lag_c, self.settings.filter_time_s
        one_minus_a, one_minus_c = 1.0 - a, 1.0 - c
        settings = self.settings
        quiet, window = settings.quiet, settings.window
        learning = self.active
        # the per-direction lists bound to locals: attribute look-ups in the loop cost
        # as much as its arithmetic
        force_state, lag_state, position_state = self._force_state, self._lag_state, self._position_state
        window_left, quiet_count = self._window_left, self._quiet_count
        epsilon, psi_min, force_min = self._epsilon, self._psi_min, self._force_min
        translational = any(m[:3])
        identifying = [False] * n
        # whether k_hat may change this sample (and the gains with it)
        changed = first or learning != self._learning
        self._learning = learning
        for i in self._directions:
            fi = f[i]
            # state variable filter s / (1 + T s) of the force ...
            dF = (fi - force_state[i]) / T
            force_state[i] = a * force_state[i] + one_minus_a * fi
            # ... and of the position, after a twin of the sensor's anti-alias filter
            lagged = c * lag_state[i] + one_minus_c * x[i]
            lag_state[i] = lagged
            dx = (lagged - position_state[i]) / T
            position_state[i] = a * position_state[i] + one_minus_a * lagged
            excited = abs(dF) > epsilon[i]
            # An onset: excitation after a quiet spell opens a window of identification.
            if excited:
                if quiet_count[i] >= quiet:
                    window_left[i] = window
                quiet_count[i] = 0
            else:
                quiet_count[i] += 1
            use = (
                excited
                and window_left[i] > 0
                and abs(dx) > psi_min[i]
                and abs(fi) > force_min[i]
                and not (translational and i >= 3)
            )  # fmt: skip  (torque directions follow the force direction: docstring)
            identifying[i] = use
            if use and learning:
                lam = settings.forgetting
                P = float(self.P[i])
                gain = P * dx / (lam + dx * P * dx)
                k = float(self.k_hat[i])
                k += gain * (dF - dx * k)
                self.k_hat[i] = min(max(k, self.k_min[i]), self.k_max[i])
                self.P[i] = min((P - gain * dx * P) / lam, self.p_max[i])
                changed = True
            if window_left[i] > 0:
                window_left[i] -= 1
        self._identifying = identifying
        if changed:
            if learning and translational:
                ratios = [self.k_hat[i] / self.k_design[i] for i in range(3) if m[i]]
                self.k_hat[3:] = self.k_design[3:] * (sum(ratios) / len(ratios))
            self._gains = self.gains()
        return self._gains
