"""How far Newton moves from the controller's IK seed in the deburring run.

Every 10 ms the controller solves the next set point with ``Arm.ik_step`` from a seed
(rrl.sim.controller.Controller.solve): the last set point moved by the last J^-1 times
the step. Here each such solve is repeated from the plain seed (the last set point) to
compare: the distance |q - seed| (rad) Newton covers is what decides whether its first
step can be accepted unchecked (below 9.1e-5 rad, docs/robot.md) or needs a second pose
evaluation. Also printed: how far the wrist turns per period in the force loop (the
reason extrapolating the last step would not make a better seed).

Run: python benchmarks/ik_seed.py
"""

from __future__ import annotations

import math

import numpy as np
from scenario import deburring  # benchmarks/scenario.py

from rrl.robot import kinematics
from rrl.sim.controller import Controller
from rrl.sim.interpreter import Interpreter


def main() -> None:
    cell, program = deburring()
    controller = Controller(cell)
    arm = controller.arm
    solve = arm.ik_step
    predicted: list[float] = []
    plain: list[float] = []

    def recording_ik_step(target, tool, seed, *args):
        result = solve(target, tool, seed, *args)
        if result.ok and seed is not controller.q_cmd:  # a predicted seed
            predicted.append(float(np.linalg.norm(result.q - seed)))
            other = solve(target, tool, controller.q_cmd)
            plain.append(float(np.linalg.norm(other.q - controller.q_cmd)))
        return result

    arm.ik_step = recording_ik_step  # type: ignore[method-assign]
    Interpreter(controller).run_program(program)
    limit = math.sqrt(kinematics._IK_STEP_SMALL_STEP_SQ)
    print(
        f"{len(predicted)} fast solves from a predicted seed; one Newton step is accepted unchecked "
        f"below |dq| = {limit:.2e} rad"
    )
    print(f"{'seed':<10} {'median |q - seed|':>18} {'90 %':>10} {'below the limit':>16}")
    for name, d in (("predicted", np.array(predicted)), ("plain", np.array(plain))):
        print(f"{name:<10} {np.median(d):18.2e} {np.percentile(d, 90):10.2e} {np.mean(d < limit):15.1%}")
    log = controller.log_arrays()
    ftrack = log["line"] == 13
    for name in ("roll", "pitch", "yaw"):
        step = np.diff(log[name][ftrack])
        print(f"{name}: rms change per 10 ms in the FTRACK {math.sqrt(np.mean(step**2)):.3f} deg")


if __name__ == "__main__":
    main()
