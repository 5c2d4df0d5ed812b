"""Where a 10 ms main-CPU period of the deburring run goes (cProfile).

Runs programs/deburr.rrl (built-in cell) under cProfile and prints, for the functions
that take most of the time, their time per main-CPU period in microseconds: inclusive
(with what they call) and own. cProfile's own cost per call inflates small functions,
so the shares are the useful part; benchmarks/bench_realtime.py gives the real speed.

Run: python benchmarks/profile_loop.py [--top 20]
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
from pathlib import Path

from scenario import deburring  # benchmarks/scenario.py

from rrl.sim.clock import MAIN_TICKS
from rrl.sim.controller import Controller
from rrl.sim.interpreter import Interpreter


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--top", type=int, default=20, help="functions to list (default 20)")
    args = parser.parse_args()
    cell, program = deburring()
    controller = Controller(cell)
    interpreter = Interpreter(controller)
    profile = cProfile.Profile()
    profile.runcall(interpreter.run_program, program)
    periods = controller.tick // MAIN_TICKS
    stats = pstats.Stats(profile).stats  # (file, line, name) -> (calls, primitive, own s, incl s, callers)
    total = max(incl for _, _, _, incl, _ in stats.values())
    rows = sorted(stats.items(), key=lambda item: -item[1][3])
    print(f"{periods} main-CPU periods; under cProfile {total / periods * 1e6:.0f} us per period")
    print(f"{'us incl':>8} {'us own':>8} {'calls/period':>13}  function")
    for (file, line, name), (calls, _, own, incl, _) in rows[: args.top]:
        where = f"{Path(file).name}:{line}" if line else file
        print(f"{incl / periods * 1e6:8.1f} {own / periods * 1e6:8.1f} {calls / periods:13.2f}  {name} ({where})")


if __name__ == "__main__":
    main()
