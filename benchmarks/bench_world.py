"""Time per call of the world models the simulator calls on every step.

The controller calls Workpiece.contact() about 700 times per simulated second (every
axis-computer and main-CPU event) and ForceSensor.advance() as often, sample() every
10 ms. Cases: the deburring pose on the default workpiece (in contact, on the shape
change), the tool clear of the surface, the same contact with friction, a workpiece
that stiffens along X; the sensor with the paper's three channels.

Run: python benchmarks/bench_world.py
Target (docs/world.md): contact < 20 us per call.
"""

from __future__ import annotations

import math
import time

import numpy as np

from rrl.world import ForceSensor, SensorParams, ToolFace, Workpiece, WorkpieceParams, paper_profile

MM = 1e-3
R_DOWN = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])  # tool y = -Z of W


def per_call_us(fn, n: int) -> float:
    """Best of 5 runs of n calls, in microseconds per call."""
    best = math.inf
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t0) / n)
    return best * 1e6


def tcp_at(wp: Workpiece, x_mm: float, depth_mm: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = wp.params.frame[:3, :3] @ R_DOWN
    T[:3, 3] = wp.surface_point(x_mm) - depth_mm * MM * wp.surface_normal(x_mm)
    return T


def main() -> None:
    W = np.eye(4)
    W[:3, 3] = (0.45, 0.0, 0.3)
    n = 4000
    rows = []
    for face in (ToolFace(), ToolFace(radius_mm=25.0), ToolFace(rings=2, points_per_ring=6)):
        wp = Workpiece(WorkpieceParams(W, paper_profile(), 1.0), face)
        label = f"r={face.radius_mm:g} mm, {wp.n_points} points"
        T = tcp_at(wp, 60.0, 70.0)
        rows.append(
            (f"contact, on the shape change ({label})", per_call_us(lambda wp=wp, T=T: wp.contact(T), n))
        )  # bound now, not at the loop's end
    wp = Workpiece(WorkpieceParams(W, paper_profile(), 1.0), ToolFace())
    T_in, T_clear = tcp_at(wp, 60.0, 70.0), tcp_at(wp, 60.0, -5.0)
    rows.append(("contact, clear of the surface", per_call_us(lambda: wp.contact(T_clear), n)))
    wp_mu = Workpiece(WorkpieceParams(W, paper_profile(), 1.0, friction=0.3), ToolFace())
    v = np.array([0.01, 0.0, 0.0])
    rows.append(("contact, with friction", per_call_us(lambda: wp_mu.contact(T_in, v), n)))
    wp_g = Workpiece(WorkpieceParams(W, paper_profile(), 1.0, stiffness_gradient_n_per_mm_per_mm=0.02), ToolFace())
    rows.append(("contact, stiffness gradient", per_call_us(lambda: wp_g.contact(T_in), n)))

    sensor = ForceSensor(SensorParams(), np.random.default_rng(1))
    w = wp.contact(T_in).wrench
    R = T_in[:3, :3]
    sensor.reset(w, R)
    rows.append(("sensor advance (3 channels)", per_call_us(lambda: sensor.advance(0.0004, w, R), n)))
    rows.append(("sensor sample", per_call_us(sensor.sample, n)))
    reading = sensor.sample()
    sensor.calibrate(reading, R)
    rows.append(("sensor calibrated", per_call_us(lambda: sensor.calibrated(reading, R), n)))
    rows.append(("sensor saturated", per_call_us(lambda: sensor.saturated(reading), n)))

    a = np.zeros(9)
    rows.append(("(numpy a + a, 9 floats: machine reference)", per_call_us(lambda: a + a, n)))
    width = max(len(name) for name, _ in rows)
    for name, us in rows:
        print(f"{name:<{width}}  {us:7.2f} us")


if __name__ == "__main__":
    main()
