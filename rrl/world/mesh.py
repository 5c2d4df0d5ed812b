"""A workpiece surface from a CAD mesh: STL (ASCII or binary) or OBJ, in mm, in the
workpiece frame W.

The contact model is the profile's (rrl/world/workpiece.py, docs/world.md): each point
of the tool face is a spring compressed along W's z by its overlap with the surface
under it, and the surface pushes it along its local normal. So a mesh is read as its
top surface seen along W's -z: the height field ``h(x, y)``, the highest point of the
closed mesh above ``(x, y)``, and its gradient from the normal of the facet there. Why
not the closest point of the mesh: the compliance stands for sensor, tool and work in
series, and its deflection at the working force is tens of mm (70 mm at 70 N on
1 N/mm), deeper than many parts are thick; the closest surface of a point 70 mm inside
a 20 mm plate is its bottom or a side, and the force would turn round.

The height field is rasterised once per load on a uniform grid (``GRID_STEP_MM``,
coarser for a part so large that it would need more than ``MAX_GRID_SAMPLES``
samples), each facet that faces up cut by the grid's columns, vectorised over facets.
It is not kept in the user's cache on disk: the default part's table (231 601 samples,
5.6 MB) is larger than an entry of rrl.cache, and for large meshes reading and checking
the file costs more than the rasterisation. Within a process, load_mesh_surface keeps
the last few surfaces by the file's content (a sweep loads its cell for every run). The
contact then interpolates bilinearly in that table, as the profile interpolates linearly
in its own: its cost does not depend on the number of triangles.

Loading uses trimesh: it reads the three formats, merges the vertices an STL repeats,
and tells closed (watertight) meshes from open ones; the rasterisation is our own
(numpy), so the table is the same on every machine.
"""

from __future__ import annotations

import functools
import hashlib
import io
import math
from array import array
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rrl.files import read_user_file

MM = 1e-3  # metres per millimetre

#: Spacing of the height table (mm). Bilinear interpolation reproduces a plane exactly
#: and a curved facet mesh to curvature * step^2 / 8 (0.03 um on a 250 mm radius).
GRID_STEP_MM = 0.25
#: Most samples the table may have (24 bytes each, and a facet covering all of them is
#: cut in one piece while rasterising); a part over 250 x 250 mm gets a coarser step.
MAX_GRID_SAMPLES = 1_000_000
#: Largest mesh file (bytes) and triangle count read: a 1 000 000-triangle binary STL is
#: 50 MB.
MAX_MESH_BYTES = 64 * 1024 * 1024
MAX_MESH_TRIANGLES = 1_000_000
#: Largest coordinate of a vertex (mm): the cell's extent (rrl.cell.POSITION).
MAX_COORDINATE_MM = 5000.0
#: Smallest extent of the mesh along each axis (mm) and area of a triangle (mm^2) that
#: are not degenerate.
MIN_EXTENT_MM = 1e-3
MIN_TRIANGLE_AREA_MM2 = 1e-12
#: Steepest slope the contact uses (84 deg, as the profile's rrl.cell.MAX_PROFILE_SLOPE):
#: the sideways push is slope times the spring force; a steeper facet is a wall the
#: flat-face model does not describe, and it pushes as an 84 deg flank.
MAX_SURFACE_SLOPE = 10.0
#: File formats by suffix, as trimesh names them.
MESH_FORMATS = {".stl": "stl", ".obj": "obj"}

# Pairs (triangle, grid sample) tested at once while rasterising: bounds the memory.
_PAIRS_PER_CHUNK = 2_000_000
# Barycentric tolerance of the point-in-triangle test: a sample on an edge of the
# part (the edges of a plate fall on the grid) is inside.
_INSIDE_EPS = 1e-9


class MeshFileError(ValueError):
    """A mesh file that is not a usable workpiece; the message says why and what to do."""


@dataclass(frozen=True, eq=False)
class MeshSurface:
    """The top surface of a closed mesh as a height table over W's x, y (mm).

    Sample (i, j) is at ``x0_mm + i * step_mm``, ``y0_mm + j * step_mm``; ``height_mm``
    is NaN where no part of the mesh lies above, ``gradient_x``/``gradient_y`` are
    dh/dx, dh/dy of the highest facet there (clipped to MAX_SURFACE_SLOPE). ``source``
    names the file, ``triangles`` counts the mesh's triangles.
    """

    source: str
    triangles: int
    x0_mm: float
    y0_mm: float
    step_mm: float
    height_mm_table: np.ndarray  # (nx, ny)
    gradient_x: np.ndarray
    gradient_y: np.ndarray

    @classmethod
    def from_triangles(cls, triangles_mm: np.ndarray, source: str = "<triangles>") -> MeshSurface:
        """The surface of a closed solid's triangles (n, 3, 3) in mm, W frame, wound with
        outward normals (read_mesh_triangles makes them so)."""
        tri = np.ascontiguousarray(triangles_mm, dtype=float)
        if tri.ndim != 3 or tri.shape[1:] != (3, 3) or len(tri) == 0:
            raise MeshFileError("needs at least one triangle of three 3D vertices")
        lo, hi = tri.reshape(-1, 3).min(axis=0), tri.reshape(-1, 3).max(axis=0)
        area = float((hi[0] - lo[0]) * (hi[1] - lo[1]))
        step = max(GRID_STEP_MM, math.sqrt(area / MAX_GRID_SAMPLES))
        # the first samples on the part's lowest x and y: its edges there are exact
        x0, y0 = float(lo[0]), float(lo[1])
        while True:  # at most MAX_GRID_SAMPLES samples, the end rows included
            nx = math.floor((hi[0] - x0) / step + 1e-9) + 1
            ny = math.floor((hi[1] - y0) / step + 1e-9) + 1
            if nx * ny <= MAX_GRID_SAMPLES:
                break
            step *= 1.01
        height, gx, gy = _rasterise(tri, x0, y0, step, nx, ny)
        over = np.isfinite(height)
        if not (over[:-1, :-1] & over[1:, :-1] & over[:-1, 1:] & over[1:, 1:]).any():
            raise MeshFileError(f"is too small: it covers no cell of the {step:g} mm height table, so no tool "
                                "point could touch it; the mesh is in mm (a part exported in m is 1000 times "
                                "too small)")  # fmt: skip
        for table in (height, gx, gy):
            table.setflags(write=False)  # a loaded surface may be shared (load_mesh_surface)
        return cls(source, len(tri), x0, y0, step, height, gx, gy)

    @functools.cached_property
    def contact_tables(self) -> tuple[tuple[float, float, float, int, int, int], array, array, array]:
        """What Workpiece's mesh contact reads, in metres and flat float arrays (row i is
        W x = x0 + i step): (x0 m, y0 m, 1 / step 1/m, nx - 1, ny - 1, ny), the heights
        (m) and the two gradients. Made once per surface: several megabytes of copies a
        run would otherwise make again."""
        nx, ny = self.shape
        grid = (self.x0_mm * MM, self.y0_mm * MM, 1.0 / (self.step_mm * MM), nx - 1, ny - 1, ny)
        tables = array("d"), array("d"), array("d")
        for table, values in zip(tables, (self.height_mm_table * MM, self.gradient_x, self.gradient_y), strict=True):
            table.frombytes(np.ascontiguousarray(values, dtype=float).tobytes())
        return (grid, *tables)

    @functools.cached_property
    def top_m(self) -> float:
        """The surface's highest point (m; -inf for a table without surface): where a face
        above it cannot touch (Workpiece's free-space shortcut). Once per surface."""
        finite = self.height_mm_table[np.isfinite(self.height_mm_table)]
        return float(finite.max()) * MM if finite.size else -math.inf

    @property
    def shape(self) -> tuple[int, int]:
        nx, ny = self.height_mm_table.shape
        return int(nx), int(ny)

    @property
    def x_min_mm(self) -> float:
        """Smallest W x of a sample with surface (mm)."""
        return self.x0_mm + self.step_mm * float(np.flatnonzero(np.isfinite(self.height_mm_table).any(axis=1))[0])

    @property
    def x_max_mm(self) -> float:
        """Largest W x of a sample with surface (mm)."""
        return self.x0_mm + self.step_mm * float(np.flatnonzero(np.isfinite(self.height_mm_table).any(axis=1))[-1])

    def _bilinear(self, table: np.ndarray, x_mm: np.ndarray, y_mm: np.ndarray) -> np.ndarray:
        nx, ny = self.shape
        s = (np.asarray(x_mm, dtype=float) - self.x0_mm) / self.step_mm
        t = (np.asarray(y_mm, dtype=float) - self.y0_mm) / self.step_mm
        inside = (s >= 0.0) & (s < nx - 1) & (t >= 0.0) & (t < ny - 1)
        i = np.where(inside, s, 0.0).astype(int)
        j = np.where(inside, t, 0.0).astype(int)
        r, q = np.where(inside, s - i, 0.0), np.where(inside, t - j, 0.0)
        v00, v10, v01, v11 = table[i, j], table[i + 1, j], table[i, j + 1], table[i + 1, j + 1]
        v = v00 + r * (v10 - v00) + q * (v01 - v00) + r * q * (v11 - v10 - v01 + v00)
        return np.where(inside, v, np.nan)

    def height_mm(self, x_mm: np.ndarray | float, y_mm: np.ndarray | float) -> np.ndarray:
        """Surface height (mm) at W x, y (mm), vectorised; NaN where the part is not under
        the point (the cells at the part's edge count as over the part only when all four
        of their samples are)."""
        return self._bilinear(self.height_mm_table, np.asarray(x_mm), np.asarray(y_mm))

    def normal(self, x_mm: np.ndarray | float, y_mm: np.ndarray | float) -> np.ndarray:
        """Outward unit normal (W frame) at W x, y (mm), shape (..., 3); NaN off the part."""
        x, y = np.asarray(x_mm), np.asarray(y_mm)
        gx = self._bilinear(self.gradient_x, x, y)
        gy = self._bilinear(self.gradient_y, x, y)
        n = np.stack([-gx, -gy, np.ones_like(gx)], axis=-1)
        result: np.ndarray = n / np.linalg.norm(n, axis=-1, keepdims=True)
        return result


def _rasterise(tri: np.ndarray, x0: float, y0: float, step: float, nx: int, ny: int) -> tuple[np.ndarray, ...]:
    """Height (mm, NaN where no triangle covers) and gradient of the highest triangle over
    each grid sample.

    Only facets facing up (outward normal with z > 0) are drawn: over any (x, y) the top
    of a closed, outward-wound solid is where a ray from above enters it, on such a facet.
    Each facet is cut by the grid's columns (x = const): per column the y interval the
    facet covers gives its samples directly, and the plane of the facet their heights."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    normal = np.cross(b - a, c - a)
    up = normal[:, 2] > MIN_TRIANGLE_AREA_MM2  # down-facing and edge-on facets (walls) are never on top
    a, b, c, normal = a[up], b[up], c[up], normal[up]
    slope_x, slope_y = -normal[:, 0] / normal[:, 2], -normal[:, 1] / normal[:, 2]  # the facet's plane
    gx = np.clip(slope_x, -MAX_SURFACE_SLOPE, MAX_SURFACE_SLOPE)
    gy = np.clip(slope_y, -MAX_SURFACE_SLOPE, MAX_SURFACE_SLOPE)
    xs = np.stack([a[:, 0], b[:, 0], c[:, 0]], axis=1)
    ys = np.stack([a[:, 1], b[:, 1], c[:, 1]], axis=1)
    i0 = np.maximum(np.ceil((xs.min(axis=1) - x0) / step - _INSIDE_EPS), 0).astype(np.int64)
    i1 = np.minimum(np.floor((xs.max(axis=1) - x0) / step + _INSIDE_EPS), nx - 1).astype(np.int64)
    columns = np.maximum(i1 - i0 + 1, 0)
    # samples of each facet's bounding box: an upper bound of its samples, for chunking
    rows = np.floor((ys.max(axis=1) - ys.min(axis=1)) / step) + 2
    ends = np.cumsum(columns * rows)
    best_z = np.full(nx * ny, -np.inf)
    best_gx = np.zeros(nx * ny)
    best_gy = np.zeros(nx * ny)
    edges = ((0, 1), (1, 2), (2, 0))
    start = 0
    while start < len(columns):
        done = float(ends[start - 1]) if start else 0.0
        stop = max(int(np.searchsorted(ends, done + _PAIRS_PER_CHUNK, side="right")), start + 1)
        sel = np.arange(start, stop)
        start = stop
        per = columns[sel]
        if per.sum() == 0:
            continue
        # (facet, column) pairs
        f = np.repeat(sel, per)
        i = i0[f] + np.arange(per.sum()) - np.repeat(np.cumsum(per) - per, per)
        x = x0 + i * step
        y_lo = np.full(len(f), np.inf)
        y_hi = np.full(len(f), -np.inf)
        for p, q in edges:  # where the column crosses each edge of the facet
            px, qx, py, qy = xs[f, p], xs[f, q], ys[f, p], ys[f, q]
            dx = qx - px
            with np.errstate(divide="ignore", invalid="ignore"):
                u = np.clip((x - px) / dx, 0.0, 1.0)
            crosses = (dx != 0.0) & (x >= np.minimum(px, qx) - _INSIDE_EPS) & (x <= np.maximum(px, qx) + _INSIDE_EPS)
            y = np.where(crosses, py + u * (qy - py), np.nan)
            y_lo = np.where(crosses, np.minimum(y_lo, y), y_lo)
            y_hi = np.where(crosses, np.maximum(y_hi, y), y_hi)
        j0 = np.maximum(np.ceil((y_lo - y0) / step - _INSIDE_EPS), 0)
        j1 = np.minimum(np.floor((y_hi - y0) / step + _INSIDE_EPS), ny - 1)
        ok = np.isfinite(j0) & np.isfinite(j1)
        count = np.where(ok, np.maximum(j1 - j0 + 1, 0), 0).astype(np.int64)
        j0 = np.where(ok, j0, 0).astype(np.int64)
        # (facet, sample) pairs
        k = np.repeat(np.arange(len(f)), count)
        j = j0[k] + np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
        t, ii = f[k], i[k]
        z = a[t, 2] + slope_x[t] * (x[k] - a[t, 0]) + slope_y[t] * (y0 + j * step - a[t, 1])
        g = ii * ny + j
        np.maximum.at(best_z, g, z)
        top = z >= best_z[g]  # this chunk's facets that are the highest so far
        best_gx[g[top]] = gx[t[top]]
        best_gy[g[top]] = gy[t[top]]
    height = np.where(np.isfinite(best_z), best_z, np.nan).reshape(nx, ny)
    return height, best_gx.reshape(nx, ny), best_gy.reshape(nx, ny)


def read_mesh_triangles(data: bytes, name: str) -> np.ndarray:
    """The triangles (n, 3, 3, mm) of the mesh file ``name`` with contents ``data``.

    Raises MeshFileError for a format other than STL or OBJ, a file trimesh cannot read,
    an empty mesh, a degenerate one (a triangle without area, no volume), one that is not
    closed, or coordinates beyond the cell's extent."""
    import trimesh  # imported here: only cells with a mesh pay for it

    suffix = Path(name).suffix.lower()
    file_type = MESH_FORMATS.get(suffix)
    if file_type is None:
        raise MeshFileError(f"'{suffix or name}' is not a mesh format read here; give an STL (.stl) or OBJ (.obj) file")
    try:
        loaded = trimesh.load(io.BytesIO(data), file_type=file_type, force="mesh", process=True, validate=False)
    except Exception as exc:  # trimesh raises many kinds on a damaged file
        raise MeshFileError(f"not a readable {file_type.upper()} file ({type(exc).__name__}: {exc})") from None
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise MeshFileError(f"holds no triangles; export the part as a closed {file_type.upper()} mesh")
    if len(loaded.faces) > MAX_MESH_TRIANGLES:
        raise MeshFileError(f"{len(loaded.faces)} triangles, more than the {MAX_MESH_TRIANGLES} read; "
                            "export the part coarser")  # fmt: skip
    vertices = np.asarray(loaded.vertices, dtype=float)
    if not np.isfinite(vertices).all():
        raise MeshFileError("has a vertex that is not a finite number")
    if np.abs(vertices).max() > MAX_COORDINATE_MM:
        raise MeshFileError(f"has a vertex beyond {MAX_COORDINATE_MM:g} mm from the workpiece frame's origin; "
                            "the mesh is in mm, in the workpiece frame (workpiece.pose places it)")  # fmt: skip
    areas = np.asarray(loaded.area_faces)
    flat = int(np.count_nonzero(areas <= MIN_TRIANGLE_AREA_MM2))
    if flat:
        raise MeshFileError(f"is degenerate: {flat} triangle{'s have' if flat > 1 else ' has'} no area; "
                            "repair the mesh in the CAD export")  # fmt: skip
    extent = vertices.max(axis=0) - vertices.min(axis=0)
    if (extent < MIN_EXTENT_MM).any():
        raise MeshFileError("is degenerate: it is flat (no extent along one axis) and encloses no volume")
    if not loaded.is_watertight:
        edges = np.sort(np.asarray(loaded.edges), axis=1)
        _, uses = np.unique(edges, axis=0, return_counts=True)
        open_edges = int(np.count_nonzero(uses == 1))
        wrong = int(np.count_nonzero(uses > 2))
        detail = f"{open_edges} edges belong to one triangle only" if open_edges else \
            f"{wrong} edges belong to more than two triangles"  # fmt: skip
        raise MeshFileError(f"is not closed (not watertight: {detail}); the workpiece must be a closed solid, "
                            "export it as one")  # fmt: skip
    if abs(float(loaded.volume)) < MIN_EXTENT_MM**3:
        raise MeshFileError("is degenerate: it encloses no volume")
    # outward winding: the rasterisation draws the facets that face up (_rasterise)
    trimesh.repair.fix_normals(loaded)
    return np.asarray(loaded.triangles, dtype=float)


def load_mesh_surface(path: str | Path, name: str | None = None) -> MeshSurface:
    """The surface of the mesh file at ``path`` (``name``: how messages call it).

    Raises UsageError (rrl.files) for a file that cannot be read, MeshFileError for one
    that is not a usable mesh (read_mesh_triangles)."""
    shown = name or str(path)
    data = read_user_file(path, "mesh file", limit=MAX_MESH_BYTES)
    # The same bytes give the same surface: a sweep loads its cell, and so its mesh, for
    # every run, and reading and rasterising a part costs as much as a short run.
    key = (hashlib.sha256(data).digest(), str(path), shown)
    surface = _LOADED.get(key)
    if surface is None:
        surface = MeshSurface.from_triangles(read_mesh_triangles(data, str(path)), shown)
        if len(_LOADED) >= _LOADED_MAX:
            _LOADED.pop(next(iter(_LOADED)))  # the oldest
        _LOADED[key] = surface
    return surface


#: The surfaces load_mesh_surface made in this process, by (content, path, name); a few:
#: each holds tables of up to MAX_GRID_SAMPLES samples.
_LOADED: dict[tuple[bytes, str, str], MeshSurface] = {}
_LOADED_MAX = 4
