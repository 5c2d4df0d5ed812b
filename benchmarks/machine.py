"""The machine-speed reference the benchmarks print beside their figures.

The simulator and the parser are Python-bound, so their speed follows the speed of the
Python interpreter on the machine, and on a shared machine that changes from minute to
minute (here by up to half). Each benchmark measures this reference in the same run: the
seconds of 10**7 iterations of ``total += i`` in a Python for loop. A time divided by
the reference is a figure that carries from run to run and from machine to machine.
"""

from __future__ import annotations

import time

ITERATIONS = 10**7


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
