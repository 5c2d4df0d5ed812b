"""Motion profiles of the main CPU's trajectory generator.

A motion is a path parameter s(t) in [0, 1] with a smooth velocity profile: a
trapezoid whose ramps are sin^2 blends, so acceleration is continuous and the robot
starts and stops without a jolt. Joint moves scale all joints to one duration; straight
moves interpolate position on a line and orientation by slerp (rrl.robot.pose).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

RAMP_S = 0.25  # duration of each sin^2 speed ramp, s


@dataclass(frozen=True)
class Profile:
    """s(t) for a move of unit length at peak rate ``rate`` (1/s)."""

    duration_s: float
    ramp_s: float
    rate: float  # ds/dt at cruise

    @staticmethod
    def for_move(length: float, speed: float, ramp_s: float = RAMP_S) -> Profile:
        """Profile for a move of ``length`` (any unit) at peak ``speed`` (unit/s)."""
        if length <= 0.0 or speed <= 0.0:
            return Profile(0.0, 0.0, 0.0)
        cruise_length = length - speed * ramp_s  # each ramp covers speed*ramp/2
        if cruise_length < 0.0:
            # Too short to reach the speed: two ramps meet, at a lower peak.
            speed = length / ramp_s
            cruise_length = 0.0
        duration = ramp_s + cruise_length / speed + ramp_s
        duration = max(duration, 2 * ramp_s)
        return Profile(duration, ramp_s, speed / length)

    def s(self, t: float) -> float:
        """Path parameter at time t (0 before, 1 after the move)."""
        if self.duration_s <= 0.0 or t >= self.duration_s:
            return 1.0
        if t <= 0.0:
            return 0.0
        v, ta, total = self.rate, self.ramp_s, self.duration_s
        if t < ta:
            return v * (t / 2 - ta / (2 * math.pi) * math.sin(math.pi * t / ta))
        if t <= total - ta:
            return v * (ta / 2 + (t - ta))
        return 1.0 - self.s(total - t)

    def sdot(self, t: float) -> float:
        """ds/dt at time t."""
        if self.duration_s <= 0.0 or t <= 0.0 or t >= self.duration_s:
            return 0.0
        v, ta, total = self.rate, self.ramp_s, self.duration_s
        if t < ta:
            return v * math.sin(math.pi * t / (2 * ta)) ** 2
        if t <= total - ta:
            return v
        return self.sdot(total - t)
