"""Time per call of the kinematics the controller uses every 10 ms.

Run: python benchmarks/bench_kinematics.py
Targets (docs/robot.md): tcp_and_jacobian < 20 us, ik_step < 60 us.
The figures are reported in docs/robot.md.
"""

from __future__ import annotations

import time

import numpy as np
from machine import reference_s  # benchmarks/machine.py

from rrl.robot.kinematics import DEBURR_START_POSE, DEBURR_TOOL, Arm
from rrl.robot.pose import offset_in_tool, pose_to_matrix


def per_call_us(fn, n: int) -> float:
    """Best of 5 runs of n calls, in microseconds per call."""
    best = np.inf
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t0) / n)
    return best * 1e6


def main() -> None:
    arm = Arm()
    tool = pose_to_matrix(DEBURR_TOOL)
    start = pose_to_matrix(DEBURR_START_POSE)
    q = arm.ik(start, tool, arm.home_q).q
    # One controller step: 0.1 mm along the path (10 mm/s for 10 ms) and a small tilt.
    step_target = offset_in_tool(arm.tcp(q, tool), [0.1, 0.05, 0.0, 0.02, 0.0, 0.0])
    # The controller's seed for it (rrl.sim.controller.Controller.solve): the last
    # solution moved by its J^-1 times the step, here the step into q from q_before.
    q_before = arm.ik_step(offset_in_tool(arm.tcp(q, tool), [-0.1, -0.05, 0.0, -0.02, 0.0, 0.0]), tool, q)
    step = np.array([1e-4, 5e-5, 0.0, np.radians(0.02), 0.0, 0.0])
    predicted = q + q_before.jacobian_inverse @ step
    far_target = offset_in_tool(start, [100.0, 0.0, 0.0, 10.0, 0.0, 0.0])
    # Behind the robot: home's branch does not reach it, so every restart runs.
    behind = arm.tcp(np.radians([150.0, 40.0, 20.0, 30.0, 60.0, 0.0]), tool)

    rows = [
        ("flange", lambda: arm.flange(q), 20000),
        ("tcp", lambda: arm.tcp(q, tool), 20000),
        ("tcp_and_jacobian", lambda: arm.tcp_and_jacobian(q, tool), 20000),
        ("sigma_min", lambda: arm.sigma_min(q, tool), 10000),
        ("ik_step (0.1 mm step)", lambda: arm.ik_step(step_target, tool, q), 10000),
        ("ik_step (predicted seed)", lambda: arm.ik_step(step_target, tool, predicted), 10000),
        ("ik (near seed)", lambda: arm.ik(far_target, tool, q), 500),
        ("ik (from home)", lambda: arm.ik(far_target, tool, arm.home_q), 500),
        ("ik (all restarts)", lambda: arm.ik(behind, tool, arm.home_q), 50),
    ]
    before = reference_s()
    for name, fn, n in rows:
        print(f"{name:<24s} {per_call_us(fn, n):9.1f} us/call")
    print(f"machine reference (benchmarks/machine.py) around these: {0.5 * (before + reference_s()):.3f} s")


if __name__ == "__main__":
    main()
