"""Cost of a mesh workpiece against its number of triangles, on the deburring program.

The paper's profile (rrl.world.paper_profile) is extruded 60 mm across into two closed
meshes (rrl.world.mesh_shapes.extruded_profile), written as binary STL to a temporary
folder:

  coarse    88 x 2 points:     700 triangles (examples/parts/paper_profile.stl)
  fine     910 x 11 points:  40 036 triangles

and programs/deburr.rrl runs on each (``workpiece.mesh``), as on the built-in profile.
Figures, each the best of --repeat rounds in which the three cases take turns:

  load      load_cell with the mesh: read, check (trimesh) and rasterise into the height
            table (on every load: the table is not cached, docs/world.md);
  loop      the simulation alone: Controller + Interpreter over the parsed program;
  total     load + loop, what `rrl run` spends on the part beyond its start-up;
  contact   one Workpiece.contact() call at the deburring pose on the shape change
            (x = 60 mm, 70 mm deep, the default cell's 25 mm face), best of 5 x 4000
            calls, against the same call on the built-in profile.

The contact reads the height table, whose size depends on the part's extent and not on
its triangles, so the loop's ratio fine / coarse stays near 1; the load grows with the
triangles. The machine reference (benchmarks/machine.py) is measured before and after
the rounds; totals are also given in references.

Run: python benchmarks/bench_mesh.py [--repeat 3]
Target (issue 14): total of the fine mesh at most 1.5 x the coarse one's.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from machine import reference_s  # benchmarks/machine.py
from scenario import deburring  # benchmarks/scenario.py

from rrl.cell import Cell

MESHES = {"coarse": (88, 2), "fine": (910, 11)}


def loop_once(overrides: list[str]) -> float:
    """Seconds of one deburring run, the simulation alone (Controller built before)."""
    from rrl.sim.controller import Controller
    from rrl.sim.interpreter import Interpreter

    cell, program = deburring(overrides)
    interpreter = Interpreter(Controller(cell))
    start = time.perf_counter()
    interpreter.run_program(program)
    return time.perf_counter() - start


def contact_us(cell: Cell) -> float:
    """Microseconds per contact() call of the cell's workpiece at the deburring pose."""
    import numpy as np

    from rrl.sim.world import build_workpiece

    wp = build_workpiece(cell, cell.tools[1])
    T = np.eye(4)
    T[:3, :3] = wp.params.frame[:3, :3] @ np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
    T[:3, 3] = wp.surface_point(60.0) - 0.070 * wp.surface_normal(60.0)
    assert wp.contact(T).in_contact
    best = float("inf")
    for _ in range(5):
        start = time.perf_counter()
        for _ in range(4000):
            wp.contact(T)
        best = min(best, (time.perf_counter() - start) / 4000)
    return best * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    from rrl.cell import load_cell
    from rrl.world import paper_profile
    from rrl.world.mesh_shapes import extruded_profile, write_mesh

    with tempfile.TemporaryDirectory() as folder:
        cases: dict[str, list[str]] = {}
        triangles: dict[str, int] = {}
        for name, (along, across) in MESHES.items():
            vertices, faces = extruded_profile(paper_profile(), 60.0, along, across)
            path = Path(folder) / f"{name}.stl"
            write_mesh(vertices, faces, path)
            cases[name] = [f"workpiece.mesh={path}"]
            triangles[name] = len(faces)
        cases["profile"] = []
        # The cases take turns, round after round, so that a change of the machine's
        # speed (it drifts by half within minutes here) falls on all of them alike.
        load = dict.fromkeys(cases, float("inf"))
        loop = dict.fromkeys(cases, float("inf"))
        cells: dict[str, Cell] = {}
        reference_before = reference_s()
        for _ in range(args.repeat):
            for name, overrides in cases.items():
                start = time.perf_counter()
                cells[name] = load_cell(None, overrides)
                load[name] = min(load[name], time.perf_counter() - start)
                loop[name] = min(loop[name], loop_once(overrides))
        reference = 0.5 * (reference_before + reference_s())
        calls = {name: contact_us(cell) for name, cell in cells.items()}
    print(f"machine reference {reference:.3f} s (benchmarks/machine.py); best of {args.repeat}, cases in turn")
    print(f"{'case':<8} {'triangles':>9} {'table':>10} {'load s':>7} {'loop s':>7} {'total s':>8} "
          f"{'total refs':>10} {'contact us':>10}")  # fmt: skip
    for name in cases:
        mesh = cells[name].workpiece.mesh
        table = "-" if mesh is None else "{}x{}".format(*mesh.shape)
        count = f"{triangles[name]:9d}" if name in triangles else f"{'-':>9}"
        total = load[name] + loop[name]
        print(f"{name:<8} {count} {table:>10} {load[name]:7.3f} {loop[name]:7.3f} {total:8.3f} "
              f"{total / reference:10.3f} {calls[name]:10.1f}")  # fmt: skip
    ratio = (load["fine"] + loop["fine"]) / (load["coarse"] + loop["coarse"])
    print(f"fine / coarse: loop {loop['fine'] / loop['coarse']:.2f}, load {load['fine'] / load['coarse']:.2f}, "
          f"total {ratio:.2f} (target <= 1.5)")  # fmt: skip
    print(f"mesh loop / profile loop: {loop['coarse'] / loop['profile']:.2f}")


if __name__ == "__main__":
    main()
