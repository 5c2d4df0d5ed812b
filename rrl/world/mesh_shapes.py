"""Closed meshes of simple workpieces, for examples, tests and benchmarks (mm, W frame).

``heightfield_solid`` closes a surface ``z = h(x, y)`` over a rectangle with four side
walls and a flat bottom: a plate (h constant), a tilted plate (``plate``), a profile
extruded across its width (``extruded_profile``, the mesh twin of a profile), at any
number of triangles. ``cylinder`` is a round bar lying across W's X. ``write_mesh``
writes STL (binary or ASCII) or OBJ, byte for byte the same on every machine.
examples/parts/make_parts.py writes the example parts with these functions.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from rrl.world.workpiece import SurfaceProfile


def heightfield_solid(
    x_mm: np.ndarray, y_mm: np.ndarray, height: Callable[[np.ndarray, np.ndarray], np.ndarray], bottom_mm: float
) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (n, 3), faces (m, 3)) of the solid between ``z = height(x, y)`` on the
    grid ``x_mm`` x ``y_mm`` (increasing) and the plane ``z = bottom_mm``, wound with
    outward normals. Triangles: 4 (N-1)(M-1) + 4 (N-1) + 4 (M-1) for N x M points."""
    x, y = np.asarray(x_mm, dtype=float), np.asarray(y_mm, dtype=float)
    n, m = len(x), len(y)
    if n < 2 or m < 2:
        raise ValueError("a height field solid needs at least 2 x 2 grid points")
    X, Y = np.meshgrid(x, y, indexing="ij")
    surface = np.asarray(height(X, Y), dtype=float) * np.ones_like(X)
    if not (surface > bottom_mm).all():
        raise ValueError("the surface must lie above the bottom everywhere")
    top = np.stack([X, Y, surface], axis=-1).reshape(-1, 3)
    base = np.stack([X, Y, np.full_like(X, bottom_mm)], axis=-1).reshape(-1, 3)
    vertices = np.vstack([top, base])

    def t(i: np.ndarray | int, j: np.ndarray | int) -> np.ndarray:
        return np.asarray(i) * m + np.asarray(j)

    def b(i: np.ndarray | int, j: np.ndarray | int) -> np.ndarray:
        return t(i, j) + n * m

    cell_i, cell_j = np.meshgrid(np.arange(n - 1), np.arange(m - 1), indexing="ij")
    i, j = cell_i.ravel(), cell_j.ravel()
    faces = [
        np.stack([t(i, j), t(i + 1, j), t(i + 1, j + 1)], axis=1),  # top, counter-clockwise from +z
        np.stack([t(i, j), t(i + 1, j + 1), t(i, j + 1)], axis=1),
        np.stack([b(i, j), b(i + 1, j + 1), b(i + 1, j)], axis=1),  # bottom, the other way
        np.stack([b(i, j), b(i, j + 1), b(i + 1, j + 1)], axis=1),
    ]
    # the boundary of the grid, counter-clockwise seen from +z; each edge p -> q a wall
    ring = (
        [(k, 0) for k in range(n - 1)]
        + [(n - 1, k) for k in range(m - 1)]
        + [(k, m - 1) for k in range(n - 1, 0, -1)]
        + [(0, k) for k in range(m - 1, 0, -1)]
    )
    p = np.array(ring)
    q = np.roll(p, -1, axis=0)
    pt, qt, pb, qb = t(p[:, 0], p[:, 1]), t(q[:, 0], q[:, 1]), b(p[:, 0], p[:, 1]), b(q[:, 0], q[:, 1])
    faces += [np.stack([pt, pb, qb], axis=1), np.stack([pt, qb, qt], axis=1)]
    return vertices, np.vstack(faces).astype(np.int64)


def plate(x_range_mm: tuple[float, float], width_mm: float, thickness_mm: float,
          tilt_deg: float = 0.0, nx: int = 2, ny: int = 2) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """A plate over ``x_range_mm`` and ``|y| <= width_mm / 2`` whose top passes through
    W's origin, rising by ``tilt_deg`` along +x (about W's -y), ``thickness_mm`` thick at
    x = 0."""
    slope = math.tan(math.radians(tilt_deg))
    x = np.linspace(x_range_mm[0], x_range_mm[1], nx)
    y = np.linspace(-0.5 * width_mm, 0.5 * width_mm, ny)
    low = min(slope * x_range_mm[0], slope * x_range_mm[1]) - thickness_mm
    return heightfield_solid(x, y, lambda X, Y: slope * X + 0.0, low)


def extruded_profile(
    profile: SurfaceProfile, width_mm: float, points_along_x: int, points_across: int = 2, depth_mm: float = 20.0
) -> tuple[np.ndarray, np.ndarray]:
    """The profile's surface over its x extent and ``|y| <= width_mm / 2``, sampled at
    ``points_along_x`` x ``points_across`` points, closed ``depth_mm`` below its lowest
    point: the mesh twin of a profile workpiece of that width."""
    x = np.linspace(profile.x_min_mm, profile.x_max_mm, points_along_x)
    y = np.linspace(-0.5 * width_mm, 0.5 * width_mm, points_across)
    bottom = float(np.min(profile.table_h_mm)) - depth_mm
    return heightfield_solid(x, y, lambda X, Y: profile.height_mm(X) + 0.0 * Y, bottom)


def cylinder(radius_mm: float, length_mm: float, sections: int) -> tuple[np.ndarray, np.ndarray]:
    """A round bar of ``radius_mm`` with its axis along W's y, centred on x = 0, whose top
    line is W's y axis (z = 0): ``sections`` facets round (4 * sections triangles)."""
    import trimesh

    bar = trimesh.creation.cylinder(radius=radius_mm, height=length_mm, sections=sections)
    # trimesh's axis is z: turn it to y (about x by -90 deg), then lower the top to z = 0
    turn = trimesh.transformations.rotation_matrix(-math.pi / 2, [1.0, 0.0, 0.0])
    bar.apply_transform(turn)
    # trimesh puts a rim vertex at angle 0, so after the turn an edge runs along the top:
    # the bar is symmetric in x and its top is at z = radius exactly
    bar.apply_translation([0.0, 0.0, -float(bar.vertices[:, 2].max())])
    return np.asarray(bar.vertices, dtype=float), np.asarray(bar.faces, dtype=np.int64)


def write_mesh(vertices: np.ndarray, faces: np.ndarray, path: str | Path, *, ascii_stl: bool = False) -> None:
    """Write the mesh as STL (binary, or ASCII with ``ascii_stl``) or OBJ, by the suffix.

    Written here rather than by trimesh so the bytes do not depend on its version (the
    example parts are checked against this writer): STL with unit facet normals, float32
    in binary and ``%.6e`` in ASCII; OBJ with ``repr`` floats and 1-based faces."""
    v = np.asarray(vertices, dtype=float)
    f = np.asarray(faces, dtype=np.int64)
    target = Path(path)
    suffix = target.suffix.lower()
    if suffix == ".obj":
        lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in v.tolist()]
        lines += [f"f {i + 1} {j + 1} {k + 1}" for i, j, k in f.tolist()]
        target.write_text("\n".join(lines) + "\n", encoding="ascii")
        return
    if suffix != ".stl":
        raise ValueError(f"{target}: write .stl or .obj")
    tri = v[f]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    if ascii_stl:
        out = ["solid part"]
        for normal, corners in zip(n.tolist(), tri.tolist(), strict=True):
            out.append("  facet normal {:.6e} {:.6e} {:.6e}".format(*normal))
            out.append("    outer loop")
            out += ["      vertex {:.6e} {:.6e} {:.6e}".format(*p) for p in corners]
            out += ["    endloop", "  endfacet"]
        out.append("endsolid part")
        target.write_text("\n".join(out) + "\n", encoding="ascii")
        return
    record = np.dtype([("normal", "<f4", 3), ("corners", "<f4", (3, 3)), ("attribute", "<u2")])
    data = np.zeros(len(tri), dtype=record)
    data["normal"], data["corners"] = n, tri
    header = b"binary STL written by rrl.world.mesh_shapes".ljust(80, b" ")
    target.write_bytes(header + np.uint32(len(tri)).tobytes() + data.tobytes())
