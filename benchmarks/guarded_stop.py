"""Guarded stops: how far and how hard a MOVES ... UNTIL FORCE stops on a flat surface.

For a search straight down onto the built-in cell's flat surface (z = 300 mm) at speed
v into stiffness k, with threshold F_t: the reading and time when the condition held,
the commanded travel after it (v RAMP_S / 2 by construction), the peak deceleration of
the set point (pi v / (2 RAMP_S) at most), the true contact force at rest, and the bound
docs/controller.md derives for it (tests/test_guarded.py checks the same bound).

Run: python benchmarks/guarded_stop.py
"""

from __future__ import annotations

import math
import re

import numpy as np

from rrl.cell import load_cell
from rrl.errors import Source
from rrl.lang import parse
from rrl.sim.controller import Controller
from rrl.sim.interpreter import Interpreter
from rrl.sim.trajectory import RAMP_S

PROGRAM = """MAXSP = 100 30
TCP 1 = 0 350 0 0 0 0
POINT above = 450 0 320 -90 0 0
POINT deep = 450 0 240 -90 0 0
MOVE TO above
CALIBRATE FS
SPEED = {speed}
MOVES TO deep UNTIL FORCE Y > {threshold}
DELAY 0.5
"""
T_DELAY_S = 0.01 + 0.02 + 0.01  # sample, set-point pipeline, servo lag


def stop(k_n_per_mm: float, speed_mm_s: float, threshold_n: float) -> dict[str, float]:
    cell = load_cell(None, {"workpiece.stiffness": k_n_per_mm})
    controller = Controller(cell)
    interpreter = Interpreter(controller)
    commanded: list[tuple[float, float]] = []
    controller.watch(lambda c: commanded.append((c.time_s, float(c.T_cmd[2, 3]) * 1e3)))
    interpreter.run_program(parse(Source("search.rrl", PROGRAM.format(speed=speed_mm_s, threshold=threshold_n))))
    note = next(r for r in interpreter.trace if "-> stopped:" in r)
    m = re.search(r"FORCE Y (\S+) N > \S+ at (\S+) s", note)
    assert m is not None
    reading, held_s = float(m.group(1)), float(m.group(2))
    t = np.array([a for a, _ in commanded])
    z = np.array([b for _, b in commanded])
    before = int(np.searchsorted(t, held_s - 1e-9)) - 1
    deceleration = np.max(np.abs(np.diff(z[before - 1 :], 2))) / 0.01**2
    sensor = cell.sensor
    lag_s = 1.0 / sensor.filter_pole_rad_s + T_DELAY_S + RAMP_S / 2
    bound = threshold_n + 4 * sensor.noise_n + sensor.resolution_n + k_n_per_mm * speed_mm_s * lag_s
    return {
        "reading": reading,
        "travel": float(z[before] - z[-1]),
        "deceleration": float(deceleration),
        "limit": math.pi * speed_mm_s / (2 * RAMP_S),
        "force": float(controller.contact.normal_force_n),
        "bound": bound,
    }


def main() -> None:
    print("   k N/mm  v mm/s  F_t N  reading N  travel mm  decel mm/s2 (limit)  F at rest N  bound N")
    for k, v, threshold in ((1.0, 10.0, 10.0), (1.0, 50.0, 10.0), (4.0, 20.0, 25.0), (8.0, 10.0, 50.0)):
        r = stop(k, v, threshold)
        print(
            f"{k:9.1f} {v:7.1f} {threshold:6.1f} {r['reading']:10.2f} {r['travel']:10.3f}"
            f" {r['deceleration']:12.1f} ({r['limit']:6.1f}) {r['force']:12.2f} {r['bound']:8.2f}"
        )


if __name__ == "__main__":
    main()
