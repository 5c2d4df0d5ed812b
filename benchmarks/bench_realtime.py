"""Real-time factor of the virtual RIKO 106: robot seconds simulated per wall second.

Three figures for the deburring program (programs/deburr.rrl, the built-in cell):

  loop      the simulation alone: Controller + Interpreter over the parsed program
            (start-up excluded), best of --repeat runs;
  loop-fine the same with controller.fine_contact = true (contact and sensor filter
            on every plant step instead of every 10 ms), for the cost of that check;
  process   the whole `rrl run programs/deburr.rrl --quiet` process: Python start-up,
            imports, controller set-up, the run and the output.

The simulator is Python-bound and a shared machine's speed drifts from minute to
minute, so each figure is measured between two runs of the machine reference
(benchmarks/machine.py) and also given in references: wall time / reference time, a
figure that carries from run to run. "50x holds up to" is the reference time (s) at
which that figure would still give 50x real time.

Run: python benchmarks/bench_realtime.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from collections.abc import Callable
from typing import TypeVar

from machine import best_of, best_time, reference_s  # benchmarks/machine.py
from scenario import PROGRAM, ROOT, deburring  # benchmarks/scenario.py

T = TypeVar("T")


def loop_rtf(overrides: list[str], repeat: int) -> tuple[float, float]:
    from rrl.sim.controller import Controller
    from rrl.sim.interpreter import Interpreter

    cell, program = deburring(overrides)

    def run(interpreter: Interpreter) -> float:
        interpreter.run_program(program)
        return interpreter.c.time_s

    return best_of(run, repeat, lambda: Interpreter(Controller(cell)))  # the controller's set-up not timed


def process_rtf(repeat: int) -> float:
    command = [sys.executable, "-m", "rrl", "run", str(PROGRAM), "--quiet"]
    return best_time(lambda: subprocess.run(command, check=True, stdout=subprocess.DEVNULL, cwd=ROOT), repeat)


def around_reference(measure: Callable[[], T]) -> tuple[T, float]:
    """measure()'s result and the machine reference (s), the mean of one run before and
    one after it."""
    before = reference_s()
    result = measure()
    return result, 0.5 * (before + reference_s())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    (robot_s, loop_s), loop_ref = around_reference(lambda: loop_rtf([], args.repeat))
    (_, fine_s), fine_ref = around_reference(lambda: loop_rtf(["controller.fine_contact=true"], args.repeat))
    process_s, process_ref = around_reference(lambda: process_rtf(args.repeat))
    print(f"deburring run: {robot_s:.2f} s of robot time")
    print(
        f"{'what':<10} {'wall s':>8} {'x real time':>12} {'reference s':>12} {'references':>11} {'50x holds up to':>16}"
    )
    for name, wall, reference in (
        ("loop", loop_s, loop_ref),
        ("loop-fine", fine_s, fine_ref),
        ("process", process_s, process_ref),
    ):
        ratio = wall / reference
        holds = f"{robot_s / (50.0 * ratio):14.2f} s" if name == "loop" else f"{'-':>16}"  # the target's figure
        print(f"{name:<10} {wall:8.3f} {robot_s / wall:12.1f} {reference:12.3f} {ratio:11.3f} {holds}")


if __name__ == "__main__":
    main()
