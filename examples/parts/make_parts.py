"""Write the example workpiece meshes of this folder (mm, in the workpiece frame W).

- plate.stl: a flat plate, ASCII STL, 12 triangles, over the default profile's extent
  (x -40 .. 200 mm, y -30 .. 30 mm, top at z = 0, 20 mm thick): the mesh twin of
  ``profile = [[-40, 0], [200, 0]]``.
- tilted_plate.stl: the same plate rising 10 deg along +x, binary STL.
- cylinder.obj: a round bar of radius 150 mm across W's X (axis along y, 80 mm long),
  its top line on W's y axis, 256 facets round (1024 triangles), OBJ.
- paper_profile.stl: the paper's profile (rrl.world.paper_profile) extruded 60 mm
  across, 88 points along x (700 triangles), binary STL.

Run: python examples/parts/make_parts.py [--out DIR]; tests/test_mesh.py checks that the
files here are what it writes.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from rrl.world import paper_profile
from rrl.world.mesh_shapes import cylinder, extruded_profile, plate, write_mesh

HERE = Path(__file__).resolve().parent


def write_parts(out: Path) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    parts = {
        "plate.stl": (plate((-40.0, 200.0), 60.0, 20.0), True),
        "tilted_plate.stl": (plate((-40.0, 200.0), 60.0, 20.0, tilt_deg=10.0), False),
        "cylinder.obj": (cylinder(150.0, 80.0, 256), False),
        "paper_profile.stl": (extruded_profile(paper_profile(), 60.0, 88), False),
    }
    written = []
    for name, ((vertices, faces), ascii_stl) in parts.items():
        write_mesh(vertices, faces, out / name, ascii_stl=ascii_stl)
        written.append(out / name)
    return written


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=HERE, help="folder to write to (default: this folder)")
    for path in write_parts(parser.parse_args().out):
        print(path)


if __name__ == "__main__":
    main()
