"""The machine-speed reference the benchmarks print beside their figures.

The simulator and the parser are Python-bound, so their speed follows the speed of the
Python interpreter on the machine, and on a shared machine that changes from minute to
minute (here by up to half). Each benchmark measures this reference in the same run: the
seconds of 10**7 iterations of ``total += i`` in a Python for loop. A time divided by
the reference is a figure that carries from run to run and from machine to machine.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TypeVar

ITERATIONS = 10**7
T = TypeVar("T")
S = TypeVar("S")


def reference_s(repeat: int = 1) -> float:
    """Seconds for ITERATIONS iterations of a trivial Python loop (the best of ``repeat``)."""
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        total = 0
        for i in range(ITERATIONS):
            total += i
        best = min(best, time.perf_counter() - start)
    return best


def best_of(run: Callable[[S], T], repeat: int, setup: Callable[[], S]) -> tuple[T, float]:
    """``run(setup())`` ``repeat`` times: the last result and the shortest wall time of
    ``run`` alone (``setup`` is not timed). The one timer of the benchmarks: on a shared
    machine the shortest of several runs is the one least disturbed by other work."""
    best = float("inf")
    result: T
    for _ in range(max(repeat, 1)):
        prepared = setup()
        start = time.perf_counter()
        result = run(prepared)
        best = min(best, time.perf_counter() - start)
    return result, best


def best_time(run: Callable[[], object], repeat: int) -> float:
    """The shortest wall time of ``repeat`` calls of ``run`` (best_of with no setup)."""
    return best_of(lambda _: run(), repeat, lambda: None)[1]
