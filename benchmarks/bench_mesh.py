"""Cost of a mesh workpiece against its number of triangles, on the deburring program.

The paper's profile (rrl.world.paper_profile) is extruded 60 mm across into two closed
meshes (rrl.world.mesh_shapes.extruded_profile), written as binary STL to a temporary
folder:

  coarse    88 x 2 points:     700 triangles (examples/parts/paper_profile.stl)
  fine     910 x 11 points:  40 036 triangles

and programs/deburr.rrl runs on each (``workpiece.mesh``), as on the built-in profile.
Figures, each the best of --repeat:

  load      load_cell with the mesh: read, check (trimesh) and rasterise into the height
            table, with the user's cache off (RRL_CACHE=off: the first run of a new part);
  loop      the simulation alone: Controller + Interpreter over the parsed program;
  total     load + loop, what `rrl run` spends on the part beyond its start-up.

The contact reads the height table, whose size depends on the part's extent and not on
its triangles, so the loop's ratio fine / coarse stays near 1; the load grows with the
triangles. Each figure is measured between two runs of the machine reference
(benchmarks/machine.py) and also given in references.

Run: python benchmarks/bench_mesh.py [--repeat 3]
Target (issue 14): total of the fine mesh at most 1.5 x the coarse one's.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from machine import reference_s  # benchmarks/machine.py
from scenario import deburring  # benchmarks/scenario.py

T = TypeVar("T")
MESHES = {"coarse": (88, 2), "fine": (910, 11)}


def best_of(repeat: int, fn: Callable[[], T]) -> tuple[float, T]:
    best, result = float("inf"), None
    for _ in range(repeat):
        start = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - start)
    assert result is not None
    return best, result


def loop_s(overrides: list[str], repeat: int) -> float:
    from rrl.sim.controller import Controller
    from rrl.sim.interpreter import Interpreter

    cell, program = deburring(overrides)
    best = float("inf")
    for _ in range(repeat):
        interpreter = Interpreter(Controller(cell))
        start = time.perf_counter()
        interpreter.run_program(program)
        best = min(best, time.perf_counter() - start)
    return best


def around_reference(measure: Callable[[], T]) -> tuple[T, float]:
    before = reference_s()
    result = measure()
    return result, 0.5 * (before + reference_s())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    os.environ["RRL_CACHE"] = "off"  # every load rasterises, as for a new part
    from rrl.cell import Cell, load_cell
    from rrl.world import paper_profile
    from rrl.world.mesh_shapes import extruded_profile, write_mesh

    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for name, (along, across) in MESHES.items():
            vertices, faces = extruded_profile(paper_profile(), 60.0, along, across)
            path = Path(folder) / f"{name}.stl"
            write_mesh(vertices, faces, path)
            overrides = [f"workpiece.mesh={path}"]

            def load_once(o: list[str] = overrides) -> Cell:
                return load_cell(None, o)

            (load, cell), load_ref = around_reference(lambda f=load_once: best_of(args.repeat, f))
            assert cell.workpiece.mesh is not None
            loop, loop_ref = around_reference(lambda o=overrides: loop_s(o, args.repeat))
            rows.append((name, len(faces), cell.workpiece.mesh.shape, load, load_ref, loop, loop_ref))
    profile_loop, profile_ref = around_reference(lambda: loop_s([], args.repeat))
    print(f"{'mesh':<8} {'triangles':>9} {'table':>10} {'load s':>7} {'loop s':>7} {'total s':>8} "
          f"{'reference s':>12} {'total refs':>10}")  # fmt: skip
    for name, triangles, (nx, ny), load, load_ref, loop, loop_ref in rows:
        reference = 0.5 * (load_ref + loop_ref)
        print(f"{name:<8} {triangles:9d} {f'{nx}x{ny}':>10} {load:7.3f} {loop:7.3f} {load + loop:8.3f} "
              f"{reference:12.3f} {(load / load_ref + loop / loop_ref):10.3f}")  # fmt: skip
    print(f"{'profile':<8} {'-':>9} {'-':>10} {'-':>7} {profile_loop:7.3f} {profile_loop:8.3f} "
          f"{profile_ref:12.3f} {profile_loop / profile_ref:10.3f}")  # fmt: skip
    (_, _, _, load_c, ref_lc, loop_c, ref_pc), (_, _, _, load_f, ref_lf, loop_f, ref_pf) = rows
    total_c = load_c / ref_lc + loop_c / ref_pc
    total_f = load_f / ref_lf + loop_f / ref_pf
    loop_ratio = (loop_f / ref_pf) / (loop_c / ref_pc)
    load_ratio = (load_f / ref_lf) / (load_c / ref_lc)
    print(f"fine / coarse, in references: loop {loop_ratio:.2f}, load {load_ratio:.2f}, "
          f"total {total_f / total_c:.2f} (target <= 1.5)")  # fmt: skip


if __name__ == "__main__":
    main()
