"""Real-time factor of the virtual RIKO 106: robot seconds simulated per wall second.

Three figures for the deburring program (programs/deburr.rrl, the built-in cell):

  loop      the simulation alone: Controller + Interpreter over the parsed program
            (start-up excluded), best of --repeat runs;
  loop-fine the same with controller.fine_contact = true (contact and sensor filter
            on every plant step instead of every 10 ms), for the cost of that check;
  process   the whole `rrl run programs/deburr.rrl --quiet` process: Python start-up,
            imports, controller set-up, the run and the output.

A machine-speed reference is printed too (a fixed pure-Python loop), so figures from
different machines can be compared: the simulator is Python-bound.

Run: python benchmarks/bench_realtime.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROGRAM = ROOT / "programs" / "deburr.rrl"


def python_reference_s() -> float:
    """Seconds for 10**7 iterations of a trivial Python loop (machine speed)."""
    start = time.perf_counter()
    total = 0
    for i in range(10_000_000):
        total += i
    return time.perf_counter() - start


def loop_rtf(overrides: list[str], repeat: int) -> tuple[float, float]:
    from rrl.cell import load_cell
    from rrl.lang import read_source
    from rrl.sim.controller import Controller
    from rrl.sim.interpreter import Interpreter
    from rrl.sim.run import load_program

    cell = load_cell(None, overrides)
    program = load_program(read_source(PROGRAM), cell)
    best = float("inf")
    robot_s = 0.0
    for _ in range(repeat):
        controller = Controller(cell)
        interpreter = Interpreter(controller)
        start = time.perf_counter()
        interpreter.run_program(program)
        best = min(best, time.perf_counter() - start)
        robot_s = controller.time_s
    return robot_s, best


def process_rtf(repeat: int, robot_s: float) -> float:
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "rrl", "run", str(PROGRAM), "--quiet"], check=True,
                       stdout=subprocess.DEVNULL, cwd=ROOT)
        best = min(best, time.perf_counter() - start)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    ref = python_reference_s()
    robot_s, loop_s = loop_rtf([], args.repeat)
    _, fine_s = loop_rtf(["controller.fine_contact=true"], args.repeat)
    process_s = process_rtf(args.repeat, robot_s)
    print(f"machine reference: 10^7 Python loop iterations in {ref:.2f} s")
    print(f"deburring run: {robot_s:.2f} s of robot time")
    print(f"{'what':<10} {'wall s':>8} {'x real time':>12}")
    for name, wall in (("loop", loop_s), ("loop-fine", fine_s), ("process", process_s)):
        print(f"{name:<10} {wall:8.3f} {robot_s / wall:12.1f}")


if __name__ == "__main__":
    main()
