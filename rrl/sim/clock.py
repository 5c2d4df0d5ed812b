"""The controller's clocks, on one integer base tick.

1.6 ms and 10 ms have no integer ratio (6.25), so neither is rounded to the other:
both are whole multiples of a 0.4 ms base tick (1.6 ms = 4 ticks, 10 ms = 25 ticks; the
pattern repeats every 80 ms). Time is an integer tick count; seconds are derived.
"""

from __future__ import annotations

TICK_S = 0.0004
AXIS_TICKS = 4  # axis computer: interpolation and digital position loop, 1.6 ms
MAIN_TICKS = 25  # main CPU: interpreter, trajectory, kinematics, force loop, 10 ms
AXIS_PERIOD_S = AXIS_TICKS * TICK_S
MAIN_PERIOD_S = MAIN_TICKS * TICK_S


def seconds(ticks: int) -> float:
    return ticks * TICK_S


def ticks_for(seconds_: float) -> int:
    """Whole main-CPU periods covering ``seconds_``, in base ticks (at least one period)."""
    periods = max(1, round(seconds_ / MAIN_PERIOD_S))
    return periods * MAIN_TICKS


def next_event(tick: int) -> int:
    """The first tick after ``tick`` at which either computer runs."""
    to_axis = AXIS_TICKS - tick % AXIS_TICKS
    to_main = MAIN_TICKS - tick % MAIN_TICKS
    return tick + min(to_axis, to_main)
