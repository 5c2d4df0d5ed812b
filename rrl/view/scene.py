"""What both views draw, computed once: the arm's visual geometry from the URDF (through
Pinocchio, so the page draws the model the controller moves), the workpiece's surface as
a triangle mesh, the colour scale of the contact force and the force arrow's scale.

Pinocchio is imported here only to read the visual geometry (``pin.buildModelsFromUrdf``,
VISUAL); kinematics stay in :mod:`rrl.robot.kinematics`.

Units: metres in the base frame (the simulator's), forces in N.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from rrl.world.mesh import MeshSurface
from rrl.world.mesh_shapes import heightfield_solid
from rrl.world.workpiece import WorkpieceParams

#: Length of the measured-force arrow per newton (m/N): 70 N, the paper's force, is a
#: 140 mm arrow, a seventh of the arm's reach: long enough to see, short enough not to
#: hide the tool.
FORCE_ARROW_M_PER_N = 0.002

#: Below this the force arrow is hidden (N): the sensor's noise in free space.
FORCE_ARROW_MIN_N = 0.5

#: Colour of the TCP path by contact force: viridis' stops (matplotlib's default map),
#: from 0 N to the scale's top; rows without contact are grey.
FORCE_COLOUR_STOPS: tuple[tuple[float, float, float], ...] = (
    (0.267, 0.005, 0.329),
    (0.230, 0.322, 0.546),
    (0.128, 0.567, 0.551),
    (0.369, 0.789, 0.383),
    (0.993, 0.906, 0.144),
)
NO_CONTACT_COLOUR = (0.62, 0.62, 0.62)

#: The colour scale's top is the run's largest contact force rounded up to this (N).
FORCE_SCALE_STEP_N = 10.0

#: Sample spacing of the workpiece mesh along its profile (mm), and its thickness below
#: the profile's lowest point (mm): deep enough to hold the TCP at the paper's 70 N on
#: 1 N/mm (70 mm into the surface, the contact's compression) inside the drawn part.
WORKPIECE_STEP_MM = 2.0
WORKPIECE_DEPTH_MM = 100.0


def force_scale_top_n(f_contact: np.ndarray) -> float:
    """The top of the colour scale: the largest contact force rounded up to
    FORCE_SCALE_STEP_N (at least one step)."""
    peak = float(np.max(f_contact)) if f_contact.size else 0.0
    return max(FORCE_SCALE_STEP_N, FORCE_SCALE_STEP_N * math.ceil(peak / FORCE_SCALE_STEP_N - 1e-9))


def force_colour(force_n: float, contact: bool, top_n: float) -> tuple[float, float, float]:
    """The path's colour for a contact force: linear between FORCE_COLOUR_STOPS over
    [0, top_n], grey without contact. The page's script applies the same rule to the
    same stops (tests/test_view_page.py compares them)."""
    if not contact:
        return NO_CONTACT_COLOUR
    u = min(max(force_n / top_n, 0.0), 1.0) * (len(FORCE_COLOUR_STOPS) - 1)
    i = min(int(u), len(FORCE_COLOUR_STOPS) - 2)
    a, b = FORCE_COLOUR_STOPS[i], FORCE_COLOUR_STOPS[i + 1]
    w = u - i
    return (a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1]), a[2] + w * (b[2] - a[2]))


@dataclass(frozen=True)
class RobotDrawing:
    """The arm as the views draw it. ``joints``: per joint 1..6, its parent joint index
    (0 the base), placement in the parent joint's frame (4x4) and rotation axis (unit,
    joint frame). ``visuals``: shape ("cylinder": radius, length along its z; "box": x y
    z sizes), the joint it moves with (0 the base), placement in that joint's frame,
    RGBA colour. ``flange``: the flange frame's joint and placement."""

    joints: list[dict[str, Any]]
    visuals: list[dict[str, Any]]
    flange: dict[str, Any]


def robot_drawing() -> RobotDrawing:
    """The packaged URDF's joints and visual shapes, read by Pinocchio."""
    import pinocchio as pin

    from rrl.robot.kinematics import FLANGE_FRAME, _default_urdf

    model, _collision, visual = pin.buildModelsFromUrdf(str(_default_urdf()))
    axes = {"RX": [1.0, 0.0, 0.0], "RY": [0.0, 1.0, 0.0], "RZ": [0.0, 0.0, 1.0]}
    joints = []
    for j in range(1, model.njoints):
        shortname = model.joints[j].shortname()  # "JointModelRZ"
        joints.append(
            {
                "parent": int(model.parents[j]),
                "placement": model.jointPlacements[j].homogeneous.tolist(),
                "axis": axes[shortname[-2:]],
            }
        )
    visuals = []
    for g in visual.geometryObjects:
        kind = type(g.geometry).__name__
        if kind == "Cylinder":
            radius, length = float(g.geometry.radius), 2 * float(g.geometry.halfLength)
            shape = {"shape": "cylinder", "radius": radius, "length": length}
        elif kind == "Box":
            shape = {"shape": "box", "size": [2 * float(v) for v in g.geometry.halfSide]}
        else:  # the packaged URDF has cylinders and boxes only (tests/test_view_urdf.py)
            raise ValueError(f"visual {g.name}: a {kind} is not drawn")
        visuals.append(
            {
                "name": g.name,
                "joint": int(g.parentJoint),
                "placement": g.placement.homogeneous.tolist(),
                "rgba": [round(float(c), 3) for c in g.meshColor],
                **shape,
            }
        )
    frame = model.frames[model.getFrameId(FLANGE_FRAME)]
    flange = {"joint": int(frame.parentJoint), "placement": frame.placement.homogeneous.tolist()}
    return RobotDrawing(joints, visuals, flange)


#: A mesh workpiece is drawn as its top surface (what the tool touches) from its height
#: table, at most this many samples along each side (every k-th sample).
WORKPIECE_MESH_SAMPLES = 200


def workpiece_mesh(params: WorkpieceParams) -> tuple[np.ndarray, np.ndarray]:
    """The workpiece as a closed slab: its surface ``z = h(x)`` over the profile's
    extent and ``width_mm`` across, down to WORKPIECE_DEPTH_MM below the profile's lowest
    point; a workpiece from CAD (``params.mesh``) as its top surface, the height table
    the contact reads. Returns vertices (n, 3) in the base frame (m) and triangles (m, 3)."""
    if params.mesh is not None:
        vertices_w, mesh_faces = _mesh_top_surface(params.mesh)
        W = params.frame
        return vertices_w * 1e-3 @ W[:3, :3].T + W[:3, 3], mesh_faces
    profile = params.profile
    n = max(2, math.ceil((profile.x_max_mm - profile.x_min_mm) / WORKPIECE_STEP_MM) + 1)
    x = np.linspace(profile.x_min_mm, profile.x_max_mm, n)
    bottom = float(np.min(profile.height_mm(x))) - WORKPIECE_DEPTH_MM
    half = 0.5 * params.width_mm

    def surface(X: np.ndarray, Y: np.ndarray) -> np.ndarray:
        return np.asarray(profile.height_mm(X), dtype=float)

    vertices_w, faces = heightfield_solid(x, np.array([-half, half]), surface, bottom)
    W = params.frame
    return vertices_w * 1e-3 @ W[:3, :3].T + W[:3, 3], faces


def _mesh_top_surface(mesh: MeshSurface) -> tuple[np.ndarray, np.ndarray]:
    """The mesh's top surface from its height table (mm, workpiece frame): every k-th
    sample (the last row and column kept), two triangles per grid cell whose four corners
    lie over the part."""
    nx, ny = mesh.shape
    stride = max(1, math.ceil(max(nx, ny) / WORKPIECE_MESH_SAMPLES))
    ii = np.unique(np.r_[np.arange(0, nx, stride), nx - 1])
    jj = np.unique(np.r_[np.arange(0, ny, stride), ny - 1])
    h = mesh.height_mm_table[np.ix_(ii, jj)]
    over = np.isfinite(h)
    x, y = np.meshgrid(mesh.x0_mm + ii * mesh.step_mm, mesh.y0_mm + jj * mesh.step_mm, indexing="ij")
    z = np.where(over, h, float(np.nanmin(h)))  # unused vertices get a finite height
    vertices = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)
    m = len(jj)
    cells = over[:-1, :-1] & over[1:, :-1] & over[:-1, 1:] & over[1:, 1:]
    i, j = np.nonzero(cells)
    a = i * m + j  # the cell's corners: a (i, j), b (i+1, j), c (i+1, j+1), d (i, j+1)
    b, c, d = a + m, a + m + 1, a + 1
    faces = np.concatenate([np.stack([a, b, c], axis=1), np.stack([a, c, d], axis=1)]).astype(np.int64)
    return vertices, faces
