"""The workpiece: an irregular surface and the contact wrench a flat tool face gets from it.

Workpiece frame W (a 4x4 pose in the base frame, metres): X runs along the profile, Z is
the outward normal of the flat reference, and the surface is ``z = h(x)``, uniform along
Y over ``width_mm``. The profile is a C1 curve through user points (PCHIP), tabulated
once on a uniform 0.05 mm grid (height and slope), so the hot path only interpolates
linearly in a table and never calls scipy.

The tool face is a disc normal to the tool's approach axis (+y for the paper's tool;
any tool axis, ToolFace.normal_axis), centred at the TCP and sampled by a fixed set of
points (a centre and rings), or a ball (``Workpiece._ball_contact``: one contact point).
Each point of a disc is a unilateral spring of stiffness ``k(x) / n_points``: it
pushes, never pulls, so a bouncing tool really leaves the surface. The spring is
compressed by the point's overlap with the surface along W's z, and its force acts
along the local surface normal with z component ``k/n * overlap`` (frictionless
contact pushes along the normal; the slope adds a sideways part). The compliance
stands for the sensor, tool and work in series, whose deflection at the paper's 1 N/mm
is tens of mm at the working force: it acts along the work's normal direction, so a
step in the surface moves the tool by the step, and a slope does not read as a softer
surface. The summed wrench is the one the tool exerts ON the work, at the TCP, in the
tool frame (docs/design.md): pressing along +y gives ``fy > 0``; a face tilted against
the surface gives torques about the two axes in the face plane. docs/world.md derives
the numbers.

A workpiece from CAD (``WorkpieceParams.mesh``, rrl.world.mesh) replaces the profile by
the height table h(x, y) of the mesh's top surface; the contact is the same rule in two
dimensions (``Workpiece._mesh_contact``), and the profile's path is left as it was.
"""

from __future__ import annotations

import functools
import math
from array import array
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from rrl import cache
from rrl.robot.pose import matrix_to_pose, pose_to_matrix
from rrl.world.mesh import MeshSurface

MM = 1e-3  # metres per millimetre

# Spacing of the profile table (mm). Linear interpolation of a PCHIP curve with
# curvature radius >= a few mm on this grid is exact to well below a micrometre.
_TABLE_STEP_MM = 0.05

# The ball's contact search (Workpiece._ball_contact): at most this many evaluations of
# the surface, stopping when the contact point moves less than the tolerance (m).
_BALL_SEARCH_STEPS = 6
_BALL_SEARCH_TOLERANCE_M = 1.0e-7

# Sliding speed (m/s) below which Coulomb friction grows linearly from zero instead of
# jumping: keeps a resting tool from chattering on the sign of a zero velocity.
_FRICTION_SPEED_EPS_M_S = 1.0e-4

# Workpiece._clear: how far above the part's highest point the face must be to skip its
# points (m): far below the contact's own scale, far above the points' rounding.
_CLEAR_MARGIN_M = 1e-9

# Deburring path of paper_profile(): it starts at x = 0 and the shape changes between
# these x (mm), i.e. t = 5 s .. 9 s at 10 mm/s (paper, Fig. 9).
PAPER_START_X_MM = 0.0
PAPER_CHANGE_X_MM = (50.0, 90.0)

# (x mm, h mm) of the default workpiece: flat, a 3 mm ramp (up to 15 deg), a 1 mm bump
# on top, a slope down (up to -12.5 deg) to a 1 mm step, flat again. 40 mm of approach
# margin before the start, 110 mm of flat after the change (200 mm = 20 s of deburring).
_PAPER_POINTS_MM = (
    (-40.0, 0.0),
    (50.0, 0.0),
    (65.0, 3.0),
    (72.0, 4.0),
    (78.0, 3.0),
    (90.0, 1.0),
    (200.0, 1.0),
)


@dataclass(frozen=True, eq=False)
class SurfaceProfile:
    """Height ``h(x)`` (mm) of the surface along the workpiece X axis (mm).

    Build with :meth:`from_points` or :func:`paper_profile`. ``height_mm`` and ``slope``
    accept scalars or arrays; outside ``[x_min_mm, x_max_mm]`` they return the end values
    (the workpiece itself treats those points as off the part).
    """

    points_mm: tuple[tuple[float, float], ...]
    table_x_mm: np.ndarray = field(repr=False)
    table_h_mm: np.ndarray = field(repr=False)
    table_slope: np.ndarray = field(repr=False)  # dh/dx, mm/mm

    @staticmethod
    def from_points(points_mm: Sequence[Sequence[float]], step_mm: float = _TABLE_STEP_MM) -> SurfaceProfile:
        """Profile through ``[(x_mm, h_mm), ...]`` (x strictly increasing, at least 2 points).

        The curve is a PCHIP interpolant: C1, no overshoot, so flat stretches stay flat.
        The same points give the same (immutable) profile object: a sweep loads its cell
        for every run, and the profile's tables need not be made again.
        """
        try:
            key = (tuple((float(x), float(h)) for x, h in points_mm), float(step_mm))
        except (TypeError, ValueError):
            return SurfaceProfile._build(points_mm, step_mm)  # not numbers: it says what is wrong
        return _memo_profile(key)

    @staticmethod
    def _build(points_mm: Sequence[Sequence[float]], step_mm: float) -> SurfaceProfile:
        pts = np.asarray(points_mm, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 2:
            raise ValueError("a profile needs at least 2 points [x_mm, h_mm]")
        if not np.all(np.isfinite(pts)):
            raise ValueError("profile points must be finite numbers")
        if np.any(np.diff(pts[:, 0]) <= 0.0):
            raise ValueError("profile x values must be strictly increasing")
        if step_mm <= 0.0:
            raise ValueError("profile table step must be > 0 mm")
        n = math.ceil((pts[-1, 0] - pts[0, 0]) / step_mm) + 1
        x = np.linspace(pts[0, 0], pts[-1, 0], max(n, 2))
        height, slope = _profile_table(pts[:, 0], pts[:, 1], x)
        for table in (x, height, slope):
            table.setflags(write=False)  # shared by every user of the memoized profile
        return SurfaceProfile(
            points_mm=tuple((float(a), float(b)) for a, b in pts),
            table_x_mm=x,
            table_h_mm=height,
            table_slope=slope,
        )

    @property
    def x_min_mm(self) -> float:
        return float(self.table_x_mm[0])

    @property
    def x_max_mm(self) -> float:
        return float(self.table_x_mm[-1])

    def height_mm(self, x_mm: float | npt.NDArray[np.float64]) -> npt.NDArray[np.float64] | np.float64:
        """Surface height (mm) at x (mm); vectorised."""
        return np.interp(x_mm, self.table_x_mm, self.table_h_mm)

    def slope(self, x_mm: float | npt.NDArray[np.float64]) -> npt.NDArray[np.float64] | np.float64:
        """Surface slope dh/dx (mm/mm) at x (mm); vectorised."""
        return np.interp(x_mm, self.table_x_mm, self.table_slope)

    @functools.cached_property
    def contact_table(self) -> tuple[float, float, int, list[tuple[float, float, float, float, float, float]]]:
        """The table Workpiece.contact reads, in metres and plain floats: (x of the first
        grid point m, 1 / grid step 1/m, number of intervals, per interval the start value
        and increment of height (m), of cos and of sin of the slope angle). Made once per
        profile (a few milliseconds for the paper's 4 800 intervals, which every run of a
        sweep would pay again)."""
        tx = self.table_x_mm * MM
        steps = np.diff(tx)
        if not np.allclose(steps, steps[0], rtol=1e-9, atol=0.0):
            raise ValueError("the profile table must be on a uniform grid")
        h = self.table_h_mm * MM
        cos_a = 1.0 / np.sqrt(1.0 + self.table_slope**2)
        sin_a = self.table_slope * cos_a
        rows = list(
            zip(
                h[:-1].tolist(),
                np.diff(h).tolist(),
                cos_a[:-1].tolist(),
                np.diff(cos_a).tolist(),
                sin_a[:-1].tolist(),
                np.diff(sin_a).tolist(),
                strict=True,
            )
        )
        return float(tx[0]), float(1.0 / steps[0]), len(tx) - 1, rows


@functools.lru_cache(maxsize=32)
def _memo_profile(key: tuple[tuple[tuple[float, float], ...], float]) -> SurfaceProfile:
    return SurfaceProfile._build(key[0], key[1])


def _profile_table(xk: np.ndarray, yk: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(h, dh/dx) at ``x`` of the PCHIP curve through (xk, yk), from the user's cache when
    it holds this profile on this grid (rrl.cache): scipy.interpolate, whose import is a
    third of a start-up, is imported only to compute a table the cache does not hold."""

    def compute() -> tuple[np.ndarray, np.ndarray]:
        from scipy.interpolate import PchipInterpolator

        curve = PchipInterpolator(xk, yk)
        return curve(x), curve.derivative()(x)

    # The exact points and grid (floats by repr) are the key; the grid is linspace's.
    inputs = (tuple(float(v) for v in xk), tuple(float(v) for v in yk), float(x[0]), float(x[-1]), int(x.size))
    height, slope = cache.cached_arrays("profile", cache.code_versions(__file__), inputs, compute)
    return height, slope


def paper_profile() -> SurfaceProfile:
    """The default workpiece of the deburring example (Fig. 9); shape in docs/world.md."""
    return SurfaceProfile.from_points(_PAPER_POINTS_MM)


#: The shapes of a tool face (the cell's tools.N.face).
FACE_SHAPES = ("disc", "ball")


@dataclass(frozen=True)
class ToolFace:
    """The tool's face: a flat disc centred at the TCP, or a ball whose lowest point
    along the approach is the TCP.

    ``normal_axis`` (0, 1, 2: tool x, y, z) is the approach axis the face looks along
    and ``approach_sign`` (+1.0 or -1.0) which way along it (the cell's
    tools.N.approach; 1 and +1.0 is the paper's tool, +y). ``radius_mm`` is the disc's
    or the ball's radius (mm).

    ``shape`` "disc": the disc lies in the plane through the TCP normal to the approach
    axis, sampled by its centre plus ``rings`` concentric rings of ``points_per_ring``
    points each (rings at radius ``radius_mm * j / rings``); a disc is symmetric, so the
    sign does not change its contact. ``shape`` "ball": a sphere of ``radius_mm``
    centred at TCP - radius * approach (:meth:`centre_mm`), so that the TCP touches the
    work as the disc's centre does; its contact is one point (Workpiece, docs/world.md)
    and its sample point is the TCP.
    """

    radius_mm: float = 10.0
    rings: int = 1
    points_per_ring: int = 8
    normal_axis: int = 1
    shape: str = "disc"
    approach_sign: float = 1.0

    def __post_init__(self) -> None:
        if not self.radius_mm > 0.0:
            raise ValueError("tool face radius must be > 0 mm")
        if self.rings < 0 or (self.rings > 0 and self.points_per_ring < 3):
            raise ValueError("a tool face needs rings >= 0 of at least 3 points")
        if self.normal_axis not in (0, 1, 2):
            raise ValueError("tool face normal_axis is 0, 1 or 2 (tool x, y, z)")
        if self.shape not in FACE_SHAPES:
            raise ValueError(f"tool face shape is one of {', '.join(FACE_SHAPES)}")
        if self.approach_sign not in (1.0, -1.0):
            raise ValueError("tool face approach_sign is +1 or -1")

    @property
    def is_ball(self) -> bool:
        return self.shape == "ball"

    def centre_mm(self) -> np.ndarray:
        """The ball's centre in the tool frame (mm): TCP - radius * approach."""
        c = np.zeros(3)
        c[self.normal_axis] = -self.approach_sign * self.radius_mm
        return c

    def points_mm(self) -> np.ndarray:
        """Sample points in the tool frame (mm), shape (n_points, 3); the centre first
        (a ball: the TCP alone)."""
        if self.is_ball:
            return np.zeros((1, 3))
        u, v = (self.normal_axis + 1) % 3, (self.normal_axis + 2) % 3
        pts = [np.zeros(3)]
        for j in range(1, self.rings + 1):
            r = self.radius_mm * j / self.rings
            for k in range(self.points_per_ring):
                phi = 2.0 * math.pi * k / self.points_per_ring
                p = np.zeros(3)
                p[u] = r * math.cos(phi)
                p[v] = r * math.sin(phi)
                pts.append(p)
        return np.array(pts)


@dataclass(frozen=True, eq=False)
class WorkpieceParams:
    """A workpiece: frame, shape, stiffness and friction — the cell's ``[workpiece]``
    section (rrl.cell builds it from the file, each key's range checked there: BOUNDS).

    ``pose``: the workpiece frame W in the base frame, ``(x, y, z, roll, pitch, yaw)`` in
    mm and deg as the cell writes it; a 4x4 matrix in metres is taken as the frame itself.
    ``frame``: the same as a 4x4 matrix (m). ``profile``: the surface along W's X.
    ``stiffness_n_per_mm``: total contact stiffness at W x = 0 (N/mm, > 0); it grows by
    ``stiffness_gradient_n_per_mm_per_mm`` per mm along X (never below 0). ``width_mm``:
    extent across the profile, centred on W's y = 0. ``friction``: Coulomb coefficient
    (needs the TCP velocity). ``mesh``: a closed mesh's top surface (rrl.world.mesh) that
    replaces ``profile`` and ``width_mm`` (the mesh has its own extent), or None. The
    defaults are the built-in cell's (tests/test_cell.py).
    """

    pose: tuple[float, ...] | np.ndarray = (450.0, 0.0, 300.0, 0.0, 0.0, 0.0)
    profile: SurfaceProfile = field(default_factory=paper_profile)
    stiffness_n_per_mm: float = 1.0
    stiffness_gradient_n_per_mm_per_mm: float = 0.0
    width_mm: float = 60.0
    friction: float = 0.0
    mesh: MeshSurface | None = None
    frame: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        given = np.asarray(self.pose, dtype=float)
        if given.shape == (4, 4):
            frame, pose = given, tuple(float(v) for v in matrix_to_pose(given))
        elif given.shape == (6,):
            pose = tuple(float(v) for v in given)
            frame = pose_to_matrix(pose)
        else:
            raise ValueError("workpiece pose is x y z roll pitch yaw (mm, deg) or a 4x4 matrix (m)")
        R = frame[:3, :3]
        if not np.allclose(R.T @ R, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0:
            raise ValueError("workpiece pose rotation must be a proper rotation matrix")
        object.__setattr__(self, "pose", pose)
        object.__setattr__(self, "frame", frame)
        # A workpiece without stiffness is no contact at all; the cell's range starts above 0.
        if not self.stiffness_n_per_mm > 0.0:
            raise ValueError("workpiece stiffness must be > 0 N/mm")
        if not self.width_mm > 0.0:
            raise ValueError("workpiece width must be > 0 mm")
        if not self.friction >= 0.0:
            raise ValueError("friction coefficient must be >= 0")


def _bilinear(table: array, g: int, ny: int, r: float, q: float) -> float:
    """A mesh table's value at fraction (r, q) of the cell whose first corner is index
    ``g`` (rows of ``ny``): the bilinear blend of its four corners. (The mesh contact's
    inner loop writes the same blend out, for speed.)"""
    v00, v01, v10, v11 = table[g], table[g + 1], table[g + ny], table[g + ny + 1]
    return v00 + r * (v10 - v00) + q * (v01 - v00 + r * (v11 - v10 - v01 + v00))


def _drag(mu_f: float, hx: float, hy: float, vx: float, vy: float, vz: float) -> tuple[float, float, float]:
    """Coulomb friction on a surface of slopes (hx, hy): the force (W components) with
    which a tool sliding at (vx, vy, vz) drags the work, ``mu_f`` (mu times the normal
    force) along the sliding's part tangent to the surface, normal n ~ (-hx, -hy, 1)."""
    norm = math.sqrt(1.0 + hx * hx + hy * hy)
    nx, ny, nz = -hx / norm, -hy / norm, 1.0 / norm
    vn = nx * vx + ny * vy + nz * vz
    tvx, tvy, tvz = vx - nx * vn, vy - ny * vn, vz - nz * vn  # tangential sliding
    scale = mu_f / max(math.sqrt(tvx * tvx + tvy * tvy + tvz * tvz), _FRICTION_SPEED_EPS_M_S)
    return scale * tvx, scale * tvy, scale * tvz


@dataclass(frozen=True, slots=True, eq=False)
class Contact:
    """The contact state for one tool pose.

    ``wrench``: [fx fy fz mx my mz] the tool exerts on the work, at the TCP, in the tool
    frame (N, Nm). ``normal_force_n``: the contact force along W's z, the sum of the point
    springs (N, >= 0). ``penetration_mm``: deepest overlap along W's z (mm); negative is
    the gap when clear, ``-inf`` when no face point is over the workpiece.

    ``face_over_part``: whether every face point has the part under it
    (Workpiece.face_over_part), found by the same look at the points.

    ``depth`` and ``over``: those two, or for a face whose points the contact did not
    look at (found clear of the whole part, or a ball) the functions that work them out:
    the 10 ms loop asks for ``face_over_part`` only in contact and never for the depth.
    """

    wrench: np.ndarray
    normal_force_n: float
    in_contact: bool
    depth: float | Callable[[], float]
    over: bool | Callable[[], bool]

    @property
    def penetration_mm(self) -> float:
        return self.depth() if callable(self.depth) else self.depth

    @property
    def face_over_part(self) -> bool:
        return self.over() if callable(self.over) else self.over


class Workpiece:
    """Contact of a flat tool face with a workpiece; see the module docstring.

    Everything the hot path needs is converted once here, to metres and plain Python
    floats: for the 9 to 13 face points a scalar loop beats numpy calls, whose fixed
    cost per call dominates on arrays this small.
    """

    def __init__(self, params: WorkpieceParams, face: ToolFace = ToolFace()) -> None:
        self.params = params
        self.face = face
        pose = params.frame
        self._R_bw = pose[:3, :3].copy()  # W in base
        self._t_bw = pose[:3, 3].copy()
        self._T_wb = np.linalg.inv(pose)  # base in W
        self._T_wb[3] = (0.0, 0.0, 0.0, 1.0)
        self._R_wb = self._T_wb[:3, :3].copy()
        self._wb_rows = [tuple(row) for row in self._T_wb[:3].tolist()]
        pts = face.points_mm() * MM
        self._n_points = len(pts)
        # the two in-plane coordinates (m) of each face point; the third is 0
        self._u_axis = (face.normal_axis + 1) % 3
        self._v_axis = (face.normal_axis + 2) % 3
        self._face_uv = [(float(p[self._u_axis]), float(p[self._v_axis])) for p in pts]
        # how far a face point lies from the TCP (m): no point is lower than the TCP by
        # more than this times the face plane's tilt (Workpiece._clear)
        self._reach = max(math.hypot(pu, pv) for pu, pv in self._face_uv)
        self._x0, self._inv_dx, self._n_seg, self._table = params.profile.contact_table
        # the part's highest point (m): the interpolation between two grid heights stays
        # within them (to rounding, far inside _CLEAR_MARGIN_M)
        self._top = float(np.max(params.profile.table_h_mm)) * MM
        self._half_width = 0.5 * params.width_mm * MM
        # |TCP y| in W up to which no face point can reach beyond the sides
        self._y_clear = self._half_width - face.radius_mm * MM
        self._k0_point = params.stiffness_n_per_mm / MM / self._n_points  # N/m per point
        self._g_point = params.stiffness_gradient_n_per_mm_per_mm / MM / MM / self._n_points
        self._mu = params.friction
        self._mesh = params.mesh
        if self._mesh is not None:
            self._init_mesh(self._mesh)
        # a ball: its radius (m) and where its centre sits on the approach axis (0: a disc)
        self._ball_radius = face.radius_mm * MM if face.is_ball else 0.0
        self._ball_axis, self._ball_sign = face.normal_axis, face.approach_sign

    def _init_mesh(self, mesh: MeshSurface) -> None:
        """The mesh's height table for the hot path: metres, flat float arrays (row i of
        the table is W x = x0 + i step), read by index like the profile's table."""
        self._grid, self._mesh_h, self._mesh_gx, self._mesh_gy = mesh.contact_tables
        self._top = mesh.top_m

    @property
    def length_mm(self) -> float:
        """Length of the workpiece along its X axis (mm)."""
        if self._mesh is not None:
            return self._mesh.x_max_mm - self._mesh.x_min_mm
        return self.params.profile.x_max_mm - self.params.profile.x_min_mm

    @property
    def n_points(self) -> int:
        """Number of sample points of the tool face."""
        return self._n_points

    def stiffness_n_per_mm(self, x_mm: float) -> float:
        """Total contact stiffness (N/mm) at workpiece x (mm)."""
        p = self.params
        return max(p.stiffness_n_per_mm + p.stiffness_gradient_n_per_mm_per_mm * x_mm, 0.0)

    def surface_point(self, x_mm: float) -> np.ndarray:
        """Point of the surface at workpiece x (mm), W's y = 0, in the base frame (m)."""
        if self._mesh is not None:
            h = float(self._mesh.height_mm(x_mm, 0.0))
            if not math.isfinite(h):
                raise ValueError(f"the mesh has no surface at workpiece x {x_mm:g} mm, y 0")
            return self._R_bw @ (np.array([x_mm, 0.0, h]) * MM) + self._t_bw
        h = float(self.params.profile.height_mm(x_mm))
        return self._R_bw @ (np.array([x_mm, 0.0, h]) * MM) + self._t_bw

    def surface_normal(self, x_mm: float) -> np.ndarray:
        """Outward unit normal of the surface at workpiece x (mm), in the base frame."""
        if self._mesh is not None:
            normal: np.ndarray = self._R_bw @ self._mesh.normal(x_mm, 0.0)
            return normal
        s = float(self.params.profile.slope(x_mm))
        return self._R_bw @ (np.array([-s, 0.0, 1.0]) / math.sqrt(1.0 + s * s))

    def along_x_mm(self, tcp: np.ndarray) -> float:
        """Position of the TCP (4x4 pose in base, m) along the workpiece X axis (mm)."""
        a0, a1, a2, a3 = self._wb_rows[0]
        return float(a0 * tcp[0, 3] + a1 * tcp[1, 3] + a2 * tcp[2, 3] + a3) / MM

    def face_over_part(self, tcp: np.ndarray) -> bool:
        """Whether the whole tool face lies over the part (every face point within its
        ends along X and its sides across): where the pressure on the face can be
        centred on the TCP. Overhanging an end or a side, it cannot, and the zero-torque
        loops tilt the tool over the edge without end. The contact at ``tcp`` finds the
        same (Contact.face_over_part): a point is over the part where the contact looks
        up the surface under it."""
        return self._face_over_part_of(self._in_workpiece(tcp))

    def _face_over_part_of(self, T_wt: list[list[float]]) -> bool:
        return self._points_contact(T_wt, None).face_over_part

    def _in_workpiece(self, tcp: np.ndarray) -> list[list[float]]:
        """Rows 0..2 of T_wb @ tcp (the tool frame in W) as floats: 36 multiply-adds on
        floats cost less than the numpy product and its conversion to lists."""
        (t00, t01, t02, t03), (t10, t11, t12, t13), (t20, t21, t22, t23) = tcp.tolist()[:3]
        return [
            [a0 * t00 + a1 * t10 + a2 * t20, a0 * t01 + a1 * t11 + a2 * t21, a0 * t02 + a1 * t12 + a2 * t22,
             a0 * t03 + a1 * t13 + a2 * t23 + a3]
            for a0, a1, a2, a3 in self._wb_rows
        ]  # fmt: skip

    def contact(self, tcp: np.ndarray, velocity: np.ndarray | None = None) -> Contact:
        """Contact wrench for the tool frame at ``tcp`` (4x4 in base, m).

        ``velocity``: linear TCP velocity in the base frame (m/s, first 3 entries used);
        only needed for friction, which is zero without it.
        """
        if self._ball_radius:
            return self._ball_contact(tcp, velocity)
        T_wt = self._in_workpiece(tcp)  # tool frame in W
        if self._clear(T_wt):  # in free space, most of a program: the points need no look
            looked = functools.partial(self._points_contact, T_wt, None)
            return Contact(np.zeros(6), 0.0, False, lambda: looked().penetration_mm, lambda: looked().face_over_part)
        return self._points_contact(T_wt, velocity)

    def _points_contact(self, T_wt: list[list[float]], velocity: np.ndarray | None) -> Contact:
        """The contact from a look at each face point: the mesh's loop or the profile's
        (``T_wt``: the tool frame in W)."""
        if self._mesh is not None:
            return self._mesh_contact(T_wt, velocity)
        return self._profile_contact(T_wt, velocity)

    def _clear(self, T_wt: list[list[float]]) -> bool:
        """Whether the whole face is above the part's highest point: every face point
        lies within ``_reach`` of the TCP in the face plane, so none is lower (W z) than
        the TCP by more than ``_reach`` times the plane's slope; clear by a nanometre,
        beyond any rounding of the points' own sums. The contact then has no force, as
        the points' loop would find."""
        u, v = self._u_axis, self._v_axis
        az_u, az_v, tz = T_wt[2][u], T_wt[2][v], T_wt[2][3]
        return tz - self._reach * math.sqrt(az_u * az_u + az_v * az_v) > self._top + _CLEAR_MARGIN_M

    def _profile_contact(self, T_wt: list[list[float]], velocity: np.ndarray | None) -> Contact:
        """contact() on the profile, from the tool frame in W: the points' loop."""
        u, v = self._u_axis, self._v_axis
        ax_u, ax_v, tx = T_wt[0][u], T_wt[0][v], T_wt[0][3]  # W x of a face point
        ay_u, ay_v, ty = T_wt[1][u], T_wt[1][v], T_wt[1][3]
        az_u, az_v, tz = T_wt[2][u], T_wt[2][v], T_wt[2][3]
        x0, inv_dx, n_seg, table = self._x0, self._inv_dx, self._n_seg, self._table
        half_width, k0, g = self._half_width, self._k0_point, self._g_point
        friction = self._mu > 0.0 and velocity is not None
        if friction:
            vx, vy, vz = (self._R_wb @ np.asarray(velocity, dtype=float)[:3]).tolist()
            mu = self._mu
        deepest = -math.inf
        # sums over the points in contact of the force on the work (W components) and of
        # that force times the in-plane coordinates of the point (tool frame, m)
        fx = fy = fz = fn = 0.0
        xu = xv = yu = yv = zu = zv = 0.0
        # Whether some face point can be beyond the sides: else skip the y test.
        near_side = abs(ty) > self._y_clear
        over = True  # every point over the part so far
        for pu, pv in self._face_uv:
            x = ax_u * pu + ax_v * pv + tx
            s = (x - x0) * inv_dx
            if not 0.0 <= s < n_seg:
                over = False
                continue  # beyond the ends of the workpiece
            if near_side and abs(ay_u * pu + ay_v * pv + ty) > half_width:
                over = False
                continue
            i = int(s)
            r = s - i
            h0, dh, c0, dc, s0, ds = table[i]
            # Overlap along W's z, the axis the contact's compliance acts along (see the
            # module docstring: the deflection is tens of mm at 1 N/mm, so measuring it
            # from the local tangent plane would make a slope look like a softer surface).
            depth = h0 + r * dh - (az_u * pu + az_v * pv + tz)
            if depth > deepest:
                deepest = depth
            if depth <= 0.0:
                continue
            f = depth * k0 if g == 0.0 else depth * max(k0 + g * x, 0.0)
            cos_a = c0 + r * dc
            sin_a = s0 + r * ds
            # The surface pushes the tool along its normal n = (-sin, 0, cos) with the
            # magnitude whose z component is the spring force f; the tool pushes the work
            # the other way.
            px = f * sin_a / cos_a
            pz = -f
            if friction:
                vn = cos_a * vz - sin_a * vx
                tvx, tvy, tvz = vx + sin_a * vn, vy, vz - cos_a * vn  # tangential sliding
                scale = mu * f / max(math.sqrt(tvx * tvx + tvy * tvy + tvz * tvz), _FRICTION_SPEED_EPS_M_S)
                px += scale * tvx  # the tool drags the work along its sliding
                py = scale * tvy
                pz += scale * tvz
                fy += py
                yu += py * pu
                yv += py * pv
            fn += f
            fx += px
            fz += pz
            xu += px * pu
            xv += px * pv
            zu += pz * pu
            zv += pz * pv
        if fn == 0.0:
            return Contact(np.zeros(6), 0.0, False, deepest / MM, over)
        return Contact(self._tool_wrench(T_wt, fx, fy, fz, xu, xv, yu, yv, zu, zv), fn, True, deepest / MM, over)

    def _mesh_contact(self, T_wt: list[list[float]], velocity: np.ndarray | None) -> Contact:
        """contact() on a mesh: the profile's model on the mesh's height table h(x, y).

        Per face point: the overlap along W's z with the bilinear height under it, the
        spring force k/n times it, pushing along the local normal n ~ (-h_x, -h_y, 1)
        with that force as its z part (the profile's rule in two dimensions); friction
        along the tangential sliding direction. ``T_wt``: the tool frame in W."""
        u, v = self._u_axis, self._v_axis
        ax_u, ax_v, tx = T_wt[0][u], T_wt[0][v], T_wt[0][3]
        ay_u, ay_v, ty = T_wt[1][u], T_wt[1][v], T_wt[1][3]
        az_u, az_v, tz = T_wt[2][u], T_wt[2][v], T_wt[2][3]
        x0, y0, inv, nx1, ny1, ny = self._grid
        H, GX, GY = self._mesh_h, self._mesh_gx, self._mesh_gy
        k0, kg = self._k0_point, self._g_point
        friction = self._mu > 0.0 and velocity is not None
        if friction:
            vx, vy, vz = (self._R_wb @ np.asarray(velocity, dtype=float)[:3]).tolist()
            mu = self._mu
        deepest = -math.inf
        fx = fy = fz = fn = 0.0
        xu = xv = yu = yv = zu = zv = 0.0
        over = True  # every point over the part so far
        for pu, pv in self._face_uv:
            x = ax_u * pu + ax_v * pv + tx
            s = (x - x0) * inv
            t = (ay_u * pu + ay_v * pv + ty - y0) * inv
            if not (0.0 <= s < nx1 and 0.0 <= t < ny1):
                over = False
                continue  # beyond the mesh's extent
            i, j = int(s), int(t)
            r, q = s - i, t - j
            g = i * ny + j
            h00, h01, h10, h11 = H[g], H[g + 1], H[g + ny], H[g + ny + 1]
            h = h00 + r * (h10 - h00) + q * (h01 - h00 + r * (h11 - h10 - h01 + h00))
            if h != h:
                over = False
                continue  # NaN: a corner of the cell has no surface above it (off the part)
            depth = h - (az_u * pu + az_v * pv + tz)  # along W's z, as on the profile
            if depth > deepest:
                deepest = depth
            if depth <= 0.0:
                continue
            f = depth * k0 if kg == 0.0 else depth * max(k0 + kg * x, 0.0)
            g00, g01, g10, g11 = GX[g], GX[g + 1], GX[g + ny], GX[g + ny + 1]
            hx = g00 + r * (g10 - g00) + q * (g01 - g00 + r * (g11 - g10 - g01 + g00))
            g00, g01, g10, g11 = GY[g], GY[g + 1], GY[g + ny], GY[g + ny + 1]
            hy = g00 + r * (g10 - g00) + q * (g01 - g00 + r * (g11 - g10 - g01 + g00))
            # the surface pushes the tool along (-hx, -hy, 1) with z part f; the tool
            # pushes the work the other way
            px, py, pz = f * hx, f * hy, -f
            if friction:
                qx, qy, qz = _drag(mu * f, hx, hy, vx, vy, vz)
                px += qx
                py += qy
                pz += qz
            fn += f
            fx += px
            fy += py
            fz += pz
            xu += px * pu
            xv += px * pv
            yu += py * pu
            yv += py * pv
            zu += pz * pu
            zv += pz * pv
        if fn == 0.0:
            return Contact(np.zeros(6), 0.0, False, deepest / MM, over)
        return Contact(self._tool_wrench(T_wt, fx, fy, fz, xu, xv, yu, yv, zu, zv), fn, True, deepest / MM, over)

    def _surface_at(self, x: float, y: float) -> tuple[float, float, float] | None:
        """(height m, dh/dx, dh/dy) of the surface at W (x, y) in m, None off the part:
        the profile's table, or the mesh's bilinear height and gradient tables."""
        if self._mesh is None:
            s = (x - self._x0) * self._inv_dx
            if not 0.0 <= s < self._n_seg or abs(y) > self._half_width:
                return None
            i = int(s)
            r = s - i
            h0, dh, c0, dc, s0, ds = self._table[i]
            return h0 + r * dh, (s0 + r * ds) / (c0 + r * dc), 0.0
        x0, y0, inv, nx1, ny1, ny = self._grid
        s, t = (x - x0) * inv, (y - y0) * inv
        if not (0.0 <= s < nx1 and 0.0 <= t < ny1):
            return None
        i, j = int(s), int(t)
        r, q = s - i, t - j
        g = i * ny + j
        h = _bilinear(self._mesh_h, g, ny, r, q)
        if h != h:
            return None  # NaN: a corner of the cell has no surface above it
        return h, _bilinear(self._mesh_gx, g, ny, r, q), _bilinear(self._mesh_gy, g, ny, r, q)

    def _ball_contact(self, tcp: np.ndarray, velocity: np.ndarray | None) -> Contact:
        """contact() of a ball face (docs/world.md, "A ball-end tool").

        A sphere touches a smooth surface at one point, where the surface normal passes
        through its centre c: found by a fixed-point search on the surface's local plane
        (start below c; the tangent point of the sphere on the plane at rho is
        c_xy + r (h_x, h_y) / |(-h_x, -h_y, 1)|; a plane needs one step, a surface curved
        with radius R > r converges as (r/R)^k). The deflection is, as for the disc, along
        W's z: how far the sphere must rise along W z to clear that local plane,
        r |n| + h_plane(c_xy) - c_z (the TCP's own overlap on a flat plate), and the
        whole stiffness k acts on it, so F = k depth. The surface pushes along its normal
        through c with that force as its z part: no torque about the ball's centre,
        whatever the tool's orientation; friction acts at the contact point."""
        T_wt = self._in_workpiece(tcp)
        over = functools.partial(self._face_over_part_of, T_wt)  # the points' rule, when asked
        r, a, sign = self._ball_radius, self._ball_axis, self._ball_sign
        # the approach direction in W, and the ball's centre c = TCP - r * approach
        dx, dy, dz = sign * T_wt[0][a], sign * T_wt[1][a], sign * T_wt[2][a]
        cx, cy, cz = T_wt[0][3] - r * dx, T_wt[1][3] - r * dy, T_wt[2][3] - r * dz
        px, py = cx, cy  # where the surface is evaluated
        surface = None
        for step in range(_BALL_SEARCH_STEPS):
            surface = self._surface_at(px, py)
            if surface is None:
                return Contact(np.zeros(6), 0.0, False, -math.inf, over)
            h, hx, hy = surface
            norm = math.sqrt(1.0 + hx * hx + hy * hy)
            nxt_x, nxt_y = cx + r * hx / norm, cy + r * hy / norm
            if step == _BALL_SEARCH_STEPS - 1 or abs(nxt_x - px) + abs(nxt_y - py) < _BALL_SEARCH_TOLERANCE_M:
                break
            px, py = nxt_x, nxt_y
        assert surface is not None
        h, hx, hy = surface  # the local plane, at (px, py), the last point evaluated
        norm = math.sqrt(1.0 + hx * hx + hy * hy)
        depth = h + hx * (cx - px) + hy * (cy - py) + r * norm - cz
        if depth <= 0.0:
            return Contact(np.zeros(6), 0.0, False, depth / MM, over)
        x_contact = cx + r * hx / norm
        k = self._k0_point if self._g_point == 0.0 else max(self._k0_point + self._g_point * x_contact, 0.0)
        f = k * depth
        if f == 0.0:  # no stiffness left here (the gradient): as the disc, no contact
            return Contact(np.zeros(6), 0.0, False, depth / MM, over)
        # the tool pushes the work against the normal (-hx, -hy, 1) with z part f
        fx, fy, fz = f * hx, f * hy, -f
        # lever arms from the TCP (W): to the centre, through which the normal force acts
        lx, ly, lz = -r * dx, -r * dy, -r * dz
        mx = ly * fz - lz * fy
        my = lz * fx - lx * fz
        mz = lx * fy - ly * fx
        if self._mu > 0.0 and velocity is not None:
            vx, vy, vz = (self._R_wb @ np.asarray(velocity, dtype=float)[:3]).tolist()
            qx, qy, qz = _drag(self._mu * f, hx, hy, vx, vy, vz)
            # at the contact point c - r n, n = (-hx, -hy, 1) / norm
            kx, ky, kz = lx - r * (-hx / norm), ly - r * (-hy / norm), lz - r * (1.0 / norm)
            mx += ky * qz - kz * qy
            my += kz * qx - kx * qz
            mz += kx * qy - ky * qx
            fx, fy, fz = fx + qx, fy + qy, fz + qz
        # W components into the tool frame: row j of R_wt is W's axis j seen from the tool
        (a0, a1, a2, _), (e0, e1, e2, _), (b0, b1, b2, _) = T_wt[:3]
        wrench = np.array(
            (
                fx * a0 + fy * e0 + fz * b0,
                fx * a1 + fy * e1 + fz * b1,
                fx * a2 + fy * e2 + fz * b2,
                mx * a0 + my * e0 + mz * b0,
                mx * a1 + my * e1 + mz * b1,
                mx * a2 + my * e2 + mz * b2,
            )
        )
        return Contact(wrench, f, True, depth / MM, over)

    def _tool_wrench(
        self,
        T_wt: list[list[float]],
        fx: float,
        fy: float,
        fz: float,
        xu: float,
        xv: float,
        yu: float,
        yv: float,
        zu: float,
        zv: float,
    ) -> np.ndarray:
        """[f; m] in the tool frame from the sums of contact() (W components)."""
        # Row j of R_wt is W's axis j seen from the tool (a, e, b for X, Y, Z): a force
        # with W components F is sum_j F_j row_j, and sum_i r_i x F_i is
        # X x a + Y x e + Z x b with X = sum_i F_ix r_i (tool-frame vectors) etc.
        (a0, a1, a2, _), (e0, e1, e2, _), (b0, b1, b2, _) = T_wt[:3]
        X, Y, Z = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
        u, v = self._u_axis, self._v_axis
        X[u], X[v], Y[u], Y[v], Z[u], Z[v] = xu, xv, yu, yv, zu, zv
        X0, X1, X2 = X
        Y0, Y1, Y2 = Y
        Z0, Z1, Z2 = Z
        return np.array(
            (
                fx * a0 + fy * e0 + fz * b0,
                fx * a1 + fy * e1 + fz * b1,
                fx * a2 + fy * e2 + fz * b2,
                (X1 * a2 - X2 * a1) + (Y1 * e2 - Y2 * e1) + (Z1 * b2 - Z2 * b1),
                (X2 * a0 - X0 * a2) + (Y2 * e0 - Y0 * e2) + (Z2 * b0 - Z0 * b2),
                (X0 * a1 - X1 * a0) + (Y0 * e1 - Y1 * e0) + (Z0 * b1 - Z1 * b0),
            )
        )
