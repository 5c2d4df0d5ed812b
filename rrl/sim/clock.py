"""The controller's clocks, on one integer base tick.

1.6 ms and 10 ms have no integer ratio (6.25), so neither is rounded to the other:
both are whole multiples of a 0.4 ms base tick (1.6 ms = 4 ticks, 10 ms = 25 ticks; the
pattern repeats every 80 ms). Time is an integer tick count; seconds are derived.
"""

from __future__ import annotations

TICK_S = 0.0004
AXIS_TICKS = 4  # axis computer: interpolation and digital position loop, 1.6 ms
MAIN_TICKS = 25  # main CPU: interpreter, trajectory, kinematics, force loop, 10 ms
MAIN_PERIOD_S = MAIN_TICKS * TICK_S
