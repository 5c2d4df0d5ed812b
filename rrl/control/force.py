"""The hybrid position-based force law of the paper, eqs. (1), (2) and (9).

In the tool frame, each direction is either position- or force-controlled (the
selection matrix S from FSEL). In a force-controlled direction i the PI law

    dx_f(k) = K_i (e(k) - zeta e(k-1)),   e = F_d - F

gives the increment of the position offset x_f (eq. 9 in incremental form: the output
is the previous output plus this increment). The commanded pose is moved by these
increments (eq. 1: y_d = S x_f + (I - S) x_p); the caller moves it by the programmed
velocities in the position-controlled directions.

In free space the motion is limited to the direction's speed limit, as URScript's
force_mode limits the TCP speed of compliant axes: a force-controlled direction with no
contact approaches at a bounded speed. A translational direction is in free space while
its measured force is below the contact threshold; once contact is sensed the PI law
acts with only the much higher contact speed limit (the loop's own dynamics, stable or
not, are what the design is about; the limit keeps an unstable loop's set points within
what the joints can follow, so it bounces instead of faulting), and it takes over
without a jump. Rotational directions are always limited: a torque
cannot tell free space from contact.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

DIRECTIONS = ("x", "y", "z", "roll", "pitch", "yaw")
FORCE_UNITS = ("N", "N", "N", "Nm", "Nm", "Nm")

# The six directions of FSEL, FTRACK and APPRO/DEPART offsets, as components of a tool
# frame twist [vx vy vz wx wy wz] or wrench [fx fy fz mx my mz]. Translations are along
# x, y, z; the rotations are named from the tool's approach axis (cell key
# tools.N.approach): roll turns the tool about its approach axis, pitch about the other
# tool axis that comes first in x, y, z, yaw about the remaining one. The sign of the
# approach does not change the names. For the paper's tool (approach y) roll is about
# y, pitch about x, yaw about z: the reading under which the paper's FSEL 0 1 0 0 2 3
# controls the two torques a flat face pressed along y can feel; see docs/language.md.
# This table is the one place the mapping is written down.
APPROACH_AXES = ("x", "y", "z", "-x", "-y", "-z")
DEFAULT_APPROACH = "y"


def _components(axis: int) -> tuple[int, int, int, int, int, int]:
    others = [k for k in range(3) if k != axis]
    return (0, 1, 2, 3 + axis, 3 + others[0], 3 + others[1])


#: Per approach axis: the twist/wrench component of each direction (x y z roll pitch yaw).
DIRECTION_COMPONENTS: dict[str, tuple[int, int, int, int, int, int]] = {
    name: _components("xyz".index(name[-1])) for name in APPROACH_AXES
}


def approach_axis(approach: str) -> tuple[int, float]:
    """The tool axis (0, 1, 2 for x, y, z) and sign (+1.0, -1.0) of an approach name."""
    return "xyz".index(approach[-1]), -1.0 if approach.startswith("-") else 1.0


def direction_components(approach: str = DEFAULT_APPROACH) -> tuple[int, int, int, int, int, int]:
    """The twist/wrench component of each direction x y z roll pitch yaw for a tool
    approaching along ``approach`` (one of APPROACH_AXES)."""
    return DIRECTION_COMPONENTS[approach]


def direction_to_twist(values: np.ndarray, approach: str = DEFAULT_APPROACH) -> np.ndarray:
    """Direction-ordered values (x y z roll pitch yaw) as a twist/wrench [x y z rx ry rz]."""
    out = np.empty(6)
    out[list(DIRECTION_COMPONENTS[approach])] = values
    return out


def twist_to_direction(twist: np.ndarray, approach: str = DEFAULT_APPROACH) -> np.ndarray:
    """A twist/wrench [x y z rx ry rz] in direction order (x y z roll pitch yaw)."""
    return np.asarray(twist)[list(DIRECTION_COMPONENTS[approach])]


@dataclass(frozen=True)
class Selection:
    """FSEL s1..s6: 0 = position control; |s| = A/D channel (1-based); s < 0 reverses the sign."""

    values: tuple[int, ...]

    @property
    def force_mask(self) -> np.ndarray:
        return np.array([v != 0 for v in self.values])

    def measured(self, channels: np.ndarray) -> np.ndarray:
        """The force in each direction as FSEL wires it: channel |s|, sign of s; 0 where s = 0.

        Channel numbers are validated before (checker, and the controller's E_NO_FSEL /
        channel check); a wrong but existing channel is used exactly as wired.
        """
        values = channels.tolist() if isinstance(channels, np.ndarray) else list(channels)
        # on floats: indexing an array element by element costs more than the list
        return np.array([0.0 if s == 0 else values[s - 1] if s > 0 else -values[-s - 1] for s in self.values])


class HybridForceLaw:
    """Discrete PI force control in every force-selected direction (SI units).

    ``gains``: K per direction, m/N for translations and rad/Nm for rotations.
    ``speed_limit``: free-space speed per direction, m/s and rad/s.

    The PI law K (z - zeta)/(z - 1) is split into its proportional part K e(k) and its
    integral I(k) = I(k-1) + K (1 - zeta) e(k-1), the same transfer function as the
    incremental form of eq. (9). Its output x_f is followed at most at the speed limit.
    The split matters there: clamping the increments of the incremental form would throw
    away the proportional step at contact for good, so the force would creep up on the
    integral alone; here the clamped output catches up with x_f, and the integral stops
    while the output is clamped (no wind-up during the approach). A gain change moves
    the integral by (K_old - K_new) e so that x_f does not jump (bumpless transfer).
    """

    def __init__(
        self,
        gains: np.ndarray,
        pi_zero: float,
        speed_limit: np.ndarray,
        period_s: float,
        contact_threshold_n: float,
        contact_speed_limit_m_s: float,
    ) -> None:
        self.gains = np.asarray(gains, dtype=float).copy()
        self.pi_zero = float(pi_zero)
        self._max_step = np.asarray(speed_limit, dtype=float) * period_s
        self._max_step_list = self._max_step.tolist()
        self._max_contact_step = contact_speed_limit_m_s * period_s
        self.contact_threshold_n = float(contact_threshold_n)
        self.selection = Selection((0, 0, 0, 0, 0, 0))
        self.desired = np.zeros(6)
        self._mask = np.zeros(6, dtype=bool)
        self.start(self.selection, self.desired)

    def start(self, selection: Selection, desired: np.ndarray) -> None:
        """Begin an FTRACK: the selection and the desired forces/torques (N, Nm)."""
        self.selection = selection
        self._mask = selection.force_mask
        self._gains_in_use: np.ndarray | None = None
        self.desired = np.where(self._mask, desired, 0.0)
        # Per-direction state as Python floats: at most six short loops per 10 ms are
        # cheaper than a dozen numpy calls on 6-vectors.
        self._active = [i for i, s in enumerate(selection.values) if s]
        self._wiring = [(abs(s) - 1, 1.0 if s > 0 else -1.0) for s in selection.values]
        self._desired = self.desired.tolist()
        self._integral = [0.0] * 6
        self._output = [0.0] * 6  # x_f as applied so far
        self._previous_error = [0.0] * 6
        self._previous_clamped = [False] * 6
        self.clamped = [False] * 6
        self.free_space = [True] * 6

    @property
    def gains(self) -> np.ndarray:
        """K_f per direction (m/N, rad/Nm); set it with :meth:`set_gains` in a run."""
        return self._gains

    @gains.setter
    def gains(self, gains: np.ndarray) -> None:
        self._gains = np.asarray(gains, dtype=float).copy()
        self._gains_list = self._gains.tolist()  # for step() and set_gains(), every 10 ms
        self._gains_in_use = None

    def set_gains(self, gains: np.ndarray) -> None:
        """New gains without a jump of x_f (bumpless transfer)."""
        new = np.asarray(gains, dtype=float)
        new_list = new.tolist()
        if new_list == self._gains_list:
            return  # the adaptation passes its gains every 10 ms; mostly they are unchanged
        for i, (old_k, new_k) in enumerate(zip(self._gains_list, new_list, strict=True)):
            self._integral[i] += (old_k - new_k) * self._previous_error[i]
        self.gains = new

    def error(self, channels: np.ndarray) -> np.ndarray:
        """F_d - F in the force-controlled directions, 0 elsewhere."""
        return np.where(self._mask, self.desired - self.selection.measured(channels), 0.0)

    def step(self, channels: np.ndarray) -> np.ndarray:
        """Position-offset increment (tool frame, m / rad) for this sample."""
        values = channels.tolist()
        gains = self._gains_list
        one_minus_zero = 1.0 - self.pi_zero
        out = [0.0] * 6
        for i in self._active:
            channel, sign = self._wiring[i]
            measured = sign * values[channel]
            e = self._desired[i] - measured
            k = gains[i]
            if not self._previous_clamped[i]:
                self._integral[i] += k * one_minus_zero * self._previous_error[i]
            free = i >= 3 or abs(measured) < self.contact_threshold_n
            if self.free_space[i] and not free:
                # Contact sensed: the unlimited law starts from where the limited one got to.
                self._integral[i] = self._output[i] - k * e
            self.free_space[i] = free
            wanted = k * e + self._integral[i] - self._output[i]
            limit = self._max_step_list[i] if free else self._max_contact_step
            increment = min(max(wanted, -limit), limit)
            self.clamped[i] = increment != wanted
            self._output[i] += increment
            self._previous_error[i] = e
            self._previous_clamped[i] = self.clamped[i]
            out[i] = increment
        return np.array(out)

    def gains_in_use(self) -> np.ndarray:
        """Gains of the force-controlled directions (0 elsewhere), SI (do not modify:
        the array is kept until the gains or the selection change, the log keeps a
        reference every 10 ms)."""
        if self._gains_in_use is None:
            self._gains_in_use = np.where(self._mask, self.gains, 0.0)
        return self._gains_in_use
