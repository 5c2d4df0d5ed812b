"""A workpiece from CAD: the cell's workpiece.mesh, its height table, and the contact of
the tool face against it (rrl/world/mesh.py, docs/world.md "A mesh workpiece")."""

from __future__ import annotations

import math
import struct
from pathlib import Path

import numpy as np
import pytest

from rrl.cell import load_cell
from rrl.errors import ConfigError
from rrl.robot.pose import rpy_to_matrix
from rrl.sim.plot import forces_figure, heights_in_workpiece
from rrl.sim.run import RunResult, run
from rrl.world import ToolFace, Workpiece, WorkpieceParams, paper_profile
from rrl.world.mesh import MeshSurface, read_mesh_triangles
from rrl.world.mesh_shapes import cylinder, heightfield_solid, plate, write_mesh
from rrl.world.workpiece import SurfaceProfile

ROOT = Path(__file__).resolve().parents[1]
PARTS = ROOT / "examples" / "parts"
MM = 1e-3
R_DOWN = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])  # tool y = -Z of W, tool x = +X

# ------------------------------------------------------------------ the cell key


def _cell_with_mesh(tmp_path: Path, mesh_name: str, extra: str = "") -> Path:
    cell = tmp_path / "part.cell.toml"
    cell.write_text(f'[workpiece]\nmesh = "{mesh_name}"\n{extra}', encoding="utf-8")
    return cell


def _error(cell: Path) -> str:
    with pytest.raises(ConfigError) as info:
        load_cell(cell)
    text = str(info.value)
    assert text.startswith(f"{cell}: key 'workpiece.mesh': "), text
    return text


def test_the_mesh_path_is_relative_to_the_cell_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "parts").mkdir()
    write_mesh(*plate((-40.0, 200.0), 60.0, 20.0), tmp_path / "parts" / "plate.stl")
    cell = _cell_with_mesh(tmp_path, "parts/plate.stl")
    monkeypatch.chdir(ROOT)  # not the cell's folder
    mesh = load_cell(cell).workpiece.mesh
    assert mesh is not None and mesh.triangles == 12 and mesh.source == "parts/plate.stl"
    assert load_cell().workpiece.mesh is None  # the built-in cell: the profile
    # --set and overrides= are relative to the current directory
    monkeypatch.chdir(tmp_path)
    assert load_cell(overrides={"workpiece.mesh": "parts/plate.stl"}).workpiece.mesh is not None


def test_missing_unreadable_empty_open_and_degenerate_meshes_are_cell_errors(tmp_path: Path) -> None:
    assert "no such file (relative to the cell file)" in _error(_cell_with_mesh(tmp_path, "nothere.stl"))
    (tmp_path / "folder.stl").mkdir()
    assert "is a directory" in _error(_cell_with_mesh(tmp_path, "folder.stl"))
    (tmp_path / "empty.stl").write_bytes(b"")
    assert "empty.stl" in _error(_cell_with_mesh(tmp_path, "empty.stl"))
    (tmp_path / "junk.stl").write_bytes(b"\x00\x01 this is not a mesh " * 10)
    assert "junk.stl" in _error(_cell_with_mesh(tmp_path, "junk.stl"))
    (tmp_path / "part.ply").write_text("ply\n", encoding="ascii")
    assert "give an STL (.stl) or OBJ (.obj) file" in _error(_cell_with_mesh(tmp_path, "part.ply"))
    # open: the plate without its last triangle
    vertices, faces = plate((-40.0, 200.0), 60.0, 20.0)
    write_mesh(vertices, faces[:-1], tmp_path / "open.stl")
    text = _error(_cell_with_mesh(tmp_path, "open.stl"))
    assert "open.stl: is not closed (not watertight: 3 edges belong to one triangle only)" in text
    # degenerate: a triangle without area (three points on a line) added to the plate
    line = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]])
    write_mesh(np.vstack([vertices, line]), np.vstack([faces, [[8, 9, 10]]]), tmp_path / "sliver.obj")
    assert "sliver.obj: is degenerate: 1 triangle has no area" in _error(_cell_with_mesh(tmp_path, "sliver.obj"))
    # degenerate: flat, two triangles back to back (closed, but no volume)
    flat = np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [0.0, 10.0, 0.0]])
    write_mesh(flat, np.array([[0, 1, 2], [0, 2, 1]]), tmp_path / "flat.stl")
    assert "is degenerate: it is flat" in _error(_cell_with_mesh(tmp_path, "flat.stl"))
    # too small to touch: a part exported in metres
    write_mesh(vertices * 0.001, faces, tmp_path / "metres.stl")
    assert "is too small: it covers no cell of the 0.25 mm height table" in _error(
        _cell_with_mesh(tmp_path, "metres.stl")
    )
    # beyond the cell's extent (the mesh is in mm: a part exported in um)
    write_mesh(vertices * 1000.0, faces, tmp_path / "micrometres.stl")
    assert "beyond 5000 mm" in _error(_cell_with_mesh(tmp_path, "micrometres.stl"))


def test_an_stl_that_lies_about_its_triangle_count_is_an_error(tmp_path: Path) -> None:
    write_mesh(*plate((-40.0, 200.0), 60.0, 20.0), tmp_path / "plate.stl")
    data = bytearray((tmp_path / "plate.stl").read_bytes())
    data[80:84] = struct.pack("<I", 1_000_000)  # says a million, holds 12
    (tmp_path / "liar.stl").write_bytes(bytes(data))
    assert "liar.stl" in _error(_cell_with_mesh(tmp_path, "liar.stl"))


def test_mesh_and_profile_or_width_exclude_each_other(tmp_path: Path) -> None:
    write_mesh(*plate((-40.0, 200.0), 60.0, 20.0), tmp_path / "plate.stl")
    for extra, other in (("profile = [[0, 0], [10, 0]]\n", "profile"), ("width = 30\n", "width")):
        cell = _cell_with_mesh(tmp_path, "plate.stl", extra)
        with pytest.raises(ConfigError, match=f"workpiece.mesh .* and workpiece.{other} .* both shape the workpiece"):
            load_cell(cell)
    # the later layer is blamed: the --set of a profile over a cell with a mesh
    cell = _cell_with_mesh(tmp_path, "plate.stl")
    with pytest.raises(ConfigError, match=r"^overrides=: key 'workpiece.profile': "):
        load_cell(cell, overrides={"workpiece.profile": [[0, 0], [10, 0]]})


def test_the_example_parts_are_what_their_script_writes(tmp_path: Path) -> None:
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_parts", PARTS / "make_parts.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    for path in module.write_parts(tmp_path):
        assert path.read_bytes() == (PARTS / path.name).read_bytes(), path.name


# ------------------------------------------------------------------ the height table


def _surface(vertices: np.ndarray, faces: np.ndarray, path: Path) -> MeshSurface:
    write_mesh(vertices, faces, path)
    return MeshSurface.from_triangles(read_mesh_triangles(path.read_bytes(), path.name), path.name)


def test_height_table_of_a_tilted_plate_and_a_cylinder(tmp_path: Path) -> None:
    tilted = _surface(*plate((-40.0, 200.0), 60.0, 20.0, tilt_deg=10.0), tmp_path / "tilted.stl")
    x = np.linspace(-39.0, 199.0, 57)
    y = np.linspace(-29.0, 29.0, 57)
    slope = math.tan(math.radians(10.0))
    # a plane is reproduced exactly by bilinear interpolation (float32 vertices of the STL)
    assert np.allclose(tilted.height_mm(x, y), slope * x, atol=1e-4)
    assert np.allclose(tilted.normal(x, y), [-math.sin(math.radians(10.0)), 0.0, math.cos(math.radians(10.0))])
    assert np.isnan(tilted.height_mm(np.array([-41.0, 201.0, 0.0]), np.array([0.0, 0.0, 31.0]))).all()
    # the cylinder's top is its upper half: the bottom half lies below, never drawn
    radius, sections = 150.0, 256
    bar = _surface(*cylinder(radius, 80.0, sections), tmp_path / "bar.obj")
    x = np.linspace(-120.0, 120.0, 49)
    exact = np.sqrt(radius**2 - x**2) - radius
    # deepest a facet lies below the circle, radially; seen along z, 1/cos(slope) more
    chord = radius * (1.0 - math.cos(math.pi / sections)) * radius / (exact + radius)
    h = bar.height_mm(x, np.zeros_like(x))
    assert np.all(h <= exact + 1e-4) and np.all(h >= exact - chord - 1e-4)
    # facet normals: within half a facet's angle of the circle's normal
    angle = np.degrees(np.arccos(np.clip(np.sum(bar.normal(x, 0 * x) * np.c_[x, 0 * x, exact + radius], 1)
                                         / radius, -1.0, 1.0)))  # fmt: skip
    assert angle.max() <= 180.0 / sections + 1e-6


def test_a_large_part_gets_a_coarser_table(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """At most MAX_GRID_SAMPLES samples (here lowered to 10 000 to keep the test fast)."""
    import rrl.world.mesh

    monkeypatch.setattr(rrl.world.mesh, "MAX_GRID_SAMPLES", 10_000)
    surface = _surface(*plate((-300.0, 300.0), 600.0, 20.0), tmp_path / "large.stl")
    nx, ny = surface.shape
    assert 9_000 < nx * ny <= 10_000 and surface.step_mm > 6.0
    assert surface.height_mm(299.0, -299.0) == 0.0


def test_the_highest_of_two_solids_is_the_surface(tmp_path: Path) -> None:
    """Two boxes in one file, the upper one smaller: over it the surface is its top."""
    lower = plate((-40.0, 40.0), 40.0, 10.0)
    upper = heightfield_solid(np.array([-10.0, 10.0]), np.array([-5.0, 5.0]), lambda X, Y: X * 0 + 30.0, 20.0)
    vertices = np.vstack([lower[0], upper[0]])
    faces = np.vstack([lower[1], upper[1] + len(lower[0])])
    surface = _surface(vertices, faces, tmp_path / "stack.stl")
    assert surface.height_mm(0.0, 0.0) == pytest.approx(30.0)
    assert surface.height_mm(20.0, 0.0) == pytest.approx(0.0)


def test_the_paper_profile_as_a_mesh_lies_within_its_chord_error() -> None:
    """The 700-triangle example part: straight segments of 2.76 mm between points of the
    PCHIP curve, so it deviates by at most max|h''| dx^2 / 8."""
    surface = MeshSurface.from_triangles(
        read_mesh_triangles((PARTS / "paper_profile.stl").read_bytes(), "paper_profile.stl")
    )
    profile = paper_profile()
    x = np.linspace(-39.0, 199.0, 4000)
    dx = 240.0 / 87
    curvature = np.abs(np.gradient(profile.slope(x), x)).max()
    error = np.abs(surface.height_mm(x, np.zeros_like(x)) - profile.height_mm(x))
    assert error.max() <= curvature * dx**2 / 8 + 1e-4


# ------------------------------------------------------------------ the contact


def _flat_pair(tmp_path: Path, **params: float) -> tuple[Workpiece, Workpiece]:
    """The flat profile and the flat plate mesh over the same extent (x -40..200, y ±30)."""
    mesh = _surface(*plate((-40.0, 200.0), 60.0, 20.0), tmp_path / "plate.stl")
    W = np.eye(4)
    W[:3, 3] = (0.45, 0.0, 0.3)
    face = ToolFace(radius_mm=25.0)
    flat = SurfaceProfile.from_points([(-40.0, 0.0), (200.0, 0.0)])
    profile = Workpiece(WorkpieceParams(W, flat, **params), face)  # type: ignore[arg-type]
    return profile, Workpiece(WorkpieceParams(W, flat, mesh=mesh, **params), face)  # type: ignore[arg-type]


def _random_tcp(rng: np.random.Generator) -> np.ndarray:
    T = np.eye(4)
    tilt = rpy_to_matrix(*np.radians(rng.uniform(-8.0, 8.0, 3)))
    T[:3, :3] = R_DOWN @ tilt
    # x, y over the whole part and beyond its ends and sides (the face reaches 25 mm out)
    T[:3, 3] = (0.45 + rng.uniform(-0.07, 0.23), rng.uniform(-0.02, 0.02), 0.3 - rng.uniform(-0.005, 0.08))
    return T


@pytest.mark.parametrize(
    "params",
    [{}, {"friction": 0.3}, {"stiffness_gradient_n_per_mm_per_mm": 0.02}, {"stiffness_n_per_mm": 4.0}],
    ids=["plain", "friction", "gradient", "stiff"],
)
def test_a_flat_plate_mesh_gives_the_flat_profiles_wrench(tmp_path: Path, params: dict[str, float]) -> None:
    """The plane's height table is exactly 0 and its slope 0, as the profile's: the same
    forces to rounding, in and out of contact, tilted, with friction and a gradient."""
    profile, mesh = _flat_pair(tmp_path, **params)
    rng = np.random.default_rng(14)
    velocity = np.array([0.01, 0.002, -0.001])
    touching = overhanging = 0
    for _ in range(400):
        T = _random_tcp(rng)
        a, b = profile.contact(T, velocity), mesh.contact(T, velocity)
        assert a.in_contact == b.in_contact
        assert np.allclose(a.wrench, b.wrench, rtol=1e-12, atol=1e-12)
        assert a.normal_force_n == pytest.approx(b.normal_force_n, rel=1e-12, abs=1e-12)
        assert a.penetration_mm == pytest.approx(b.penetration_mm, rel=1e-12, abs=1e-12)
        assert profile.face_over_part(T) == mesh.face_over_part(T)
        touching += a.in_contact
        overhanging += not mesh.face_over_part(T)
    assert touching > 200 and overhanging > 100  # the sample is mostly in contact, often over an edge


def test_a_face_parallel_to_a_tilted_plate_feels_no_torque(tmp_path: Path) -> None:
    """A face lying on a 10 deg plate, pressed d_z along W's z: each point's spring takes
    k/n d_z as the z part of a push along the normal, so fy = k d_z / cos(10 deg) along
    the tool's approach axis, no sideways force and no torque; sliding, the friction of
    docs/world.md; tilted by a further theta about tool z, the rotational stiffness."""
    tilt = math.radians(10.0)
    mesh = _surface(*plate((-40.0, 200.0), 60.0, 20.0, tilt_deg=10.0), tmp_path / "tilted.stl")
    face = ToolFace(radius_mm=25.0)
    wp = Workpiece(WorkpieceParams(np.eye(4), mesh=mesh, stiffness_n_per_mm=2.0), face)
    d_z = 30.0
    x = 50.0
    T = np.eye(4)
    T[:3, :3] = rpy_to_matrix(0.0, -tilt, 0.0) @ R_DOWN  # rising along +x: turned about -y
    T[:3, 3] = np.array([x, 0.0, x * math.tan(tilt) - d_z]) * MM
    c = wp.contact(T)
    assert c.wrench[1] == pytest.approx(2.0 * d_z / math.cos(tilt), rel=1e-4)
    assert np.allclose(c.wrench[[0, 2]], 0.0, atol=1e-6)
    assert np.allclose(c.wrench[3:], 0.0, atol=1e-6)
    # sliding up the plate at 10 mm/s with friction 0.3: each point drags the work along
    # the sliding with 0.3 times its spring force, 0.3 k d_z in all, along tool x
    rubbing = Workpiece(WorkpieceParams(np.eye(4), mesh=mesh, stiffness_n_per_mm=2.0, friction=0.3), face)
    velocity = 0.01 * np.array([math.cos(tilt), 0.0, math.sin(tilt)])
    c = rubbing.contact(T, velocity)
    assert c.wrench[0] == pytest.approx(0.3 * 2.0 * d_z, rel=1e-4)
    assert c.wrench[1] == pytest.approx(2.0 * d_z / math.cos(tilt), rel=1e-4)
    assert np.allclose(c.wrench[[2, 3, 4, 5]], 0.0, atol=1e-6)
    theta = math.radians(2.0)
    T2 = T.copy()
    T2[:3, :3] = T[:3, :3] @ rpy_to_matrix(0.0, 0.0, theta)  # about tool z
    n = face.rings * face.points_per_ring + 1
    k_rot = 2.0 / MM * face.points_per_ring * (25.0 * MM) ** 2 / (2 * n)  # Nm/rad, docs/world.md
    # the points' lever arms along the surface are 1/cos(10 deg) longer seen along W's z
    mz = wp.contact(T2).wrench[5]
    assert abs(mz) == pytest.approx(k_rot * math.sin(theta) * math.cos(theta) / math.cos(tilt) ** 2, rel=0.03)
    assert mz * theta > 0  # the work is turned the way the tool tilts


# ------------------------------------------------------------------ FTRACK on meshes

FTRACK = """MAXSP = 1000 40
SPEED = 50.0
TCP 1 = 0 350 0 0 0 0
APPRO TO 1 FOR 0 -10 0
CALIBRATE FS
FSEL 0 1 0 0 2 3
FTRACK {speed} 70.0 0 0 0 0 UNTIL TIME {seconds}
"""


def _approach_to_normal_deg(result: RunResult, rows: np.ndarray) -> np.ndarray:
    """Angle between the tool's approach axis (tool +y, into the work) and the inward
    surface normal under the TCP, per log row (deg)."""
    mesh = result.cell.workpiece.mesh
    assert mesh is not None
    W = result.cell.workpiece.frame
    log = result.log
    angles = []
    for i in rows:
        R = rpy_to_matrix(*np.radians([log["roll"][i], log["pitch"][i], log["yaw"][i]]))
        p = (np.array([log["x"][i], log["y"][i], log["z"][i]]) - W[:3, 3] / MM) @ W[:3, :3]
        normal = W[:3, :3] @ mesh.normal(p[0], p[1])
        angles.append(math.degrees(math.acos(min(1.0, -float(R[:, 1] @ normal)))))
    return np.array(angles)


def _last_second(result: RunResult) -> np.ndarray:
    t = np.asarray(result.log["t"])
    return np.flatnonzero(t >= t[-1] - 1.0)


def test_ftrack_on_a_tilted_plate_turns_the_tool_to_its_normal() -> None:
    """Starting 10 deg off the normal, the zero-torque loops turn the tool onto the plate.
    Without crosstalk (which makes the standing tilt of the flat plate, docs/world.md)
    the loops stop where the torque reads zero to within its resolution: 0.005 Nm per
    count over the rotational stiffness 0.278 Nm/rad (25 mm face, 1 N/mm) is 1.0 deg per
    count, so 1 deg is the tolerance; the force holds 70 N within 1 N (0.5 N counts and
    0.3 N rms noise, averaged over 1 s)."""
    overrides = {"workpiece.mesh": str(PARTS / "tilted_plate.stl"), "sensor.cross_coupling": 0.0}
    result = run(FTRACK.format(speed=10.0, seconds=7), overrides=overrides)
    assert not result.faults
    rows = _last_second(result)
    assert np.max(_approach_to_normal_deg(result, rows)) < 1.0
    assert np.mean(result.log["fy"][rows]) == pytest.approx(70.0, abs=1.0)
    touch = np.flatnonzero(result.log["contact"] > 0)[0]
    assert _approach_to_normal_deg(result, np.array([touch]))[0] == pytest.approx(10.0, abs=0.5)  # started off
    # --plot's height panel: the mesh's section under the face. On a plane the mean height
    # over the face's symmetric points is the height under the TCP, tan(10 deg) x.
    _, surface = heights_in_workpiece(result)
    x_w = result.log["x"][rows] - result.cell.workpiece.frame[0, 3] / MM
    assert np.allclose(surface[rows], math.tan(math.radians(10.0)) * x_w, atol=1e-3)
    figure = forces_figure(result)
    (line,) = [a for ax in figure.axes for a in ax.get_lines() if a.get_gid() == "surface-line7"]
    assert np.nanmax(line.get_ydata()) > 10.0  # the rising plate, drawn


def test_ftrack_over_a_cylinder_follows_its_normal() -> None:
    """Along the top of a 150 mm bar at 10 mm/s the normal turns 3.8 deg/s, 22 deg in 6 s.
    On 10 N/mm the compression is 7 mm; a flat face pressed d below a curved surface
    settles at tan(tilt) = tan(slope) / (1 + d/R) (docs/world.md: the sideways pushes
    differ across the face), 1.0 deg behind the normal at the end; the zero-torque loop lags the turn by
    about 0.03 Nm over 2.8 Nm/rad, 0.6 deg; facets are 1.4 deg apart. Tolerance 3 deg."""
    overrides = {
        "workpiece.mesh": str(PARTS / "cylinder.obj"),
        "workpiece.stiffness": 10.0,
        "force.design_stiffness": 10.0,
        "sensor.cross_coupling": 0.0,
    }
    result = run(FTRACK.format(speed=10.0, seconds=6), overrides=overrides)
    assert not result.faults
    rows = _last_second(result)
    W = result.cell.workpiece.frame
    x_end = result.log["x"][rows[-1]] - W[0, 3] / MM
    assert x_end > 50.0  # it went round: the normal has turned by asin(50/150) = 19 deg or more
    assert np.max(_approach_to_normal_deg(result, rows)) < 3.0
    assert np.mean(result.log["fy"][rows]) == pytest.approx(70.0, abs=1.0)


def test_deburring_on_a_flat_plate_mesh_is_the_run_on_the_flat_profile() -> None:
    """The whole deburring program on the plate mesh and on the flat profile of the same
    extent. The two contacts compute the same floats (the plane's table is exactly 0 in
    height and slope, test above), so the runs may differ only by rounding, far inside
    0.3 mm of path, 1e-6 N of force and 1e-6 Nm of torque."""
    program = ROOT / "programs" / "deburr.rrl"
    on_profile = run(program, overrides={"workpiece.profile": [[-40, 0], [200, 0]]})
    on_mesh = run(program, overrides={"workpiece.mesh": str(PARTS / "plate.stl")})
    assert len(on_profile.log["t"]) == len(on_mesh.log["t"]) > 1000
    for key in ("x", "y", "z"):
        assert np.max(np.abs(on_profile.log[key] - on_mesh.log[key])) <= 0.3
    for key in ("fy", "f_contact", "mx", "mz"):
        assert np.max(np.abs(on_profile.log[key] - on_mesh.log[key])) <= 1e-6
    assert on_profile.summary() == on_mesh.summary()


def test_a_face_on_a_curved_part_settles_behind_the_normal_as_docs_derive(tmp_path: Path) -> None:
    """On a convex bar of radius R, at a point of slope angle alpha, a face compressed d
    (along W's z, at its centre) has zero torque at tan(tilt) = tan(alpha) / (1 + d / (R
    cos(alpha))) (docs/world.md; first order in the face radius r: the neglected terms
    are of order (r / R)^2 = 3 %, so 5 % is the tolerance)."""
    radius, d, x = 150.0, 30.0, 60.0
    bar = _surface(*cylinder(radius, 80.0, 2048), tmp_path / "bar.obj")
    wp = Workpiece(WorkpieceParams(np.eye(4), mesh=bar), ToolFace(radius_mm=25.0))
    h = float(bar.height_mm(x, 0.0))

    def mz(tilt: float) -> float:
        T = np.eye(4)
        T[:3, :3] = rpy_to_matrix(0.0, tilt, 0.0) @ R_DOWN  # sloping down along +x: about +y
        T[:3, 3] = np.array([x, 0.0, h - d]) * MM
        return float(wp.contact(T).wrench[5])

    lo, hi = 0.0, math.radians(40.0)
    assert mz(lo) * mz(hi) < 0
    for _ in range(40):  # bisection on the sign of the torque
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if mz(mid) * mz(lo) > 0 else (lo, mid)
    alpha = math.asin(x / radius)
    expected = math.tan(alpha) / (1.0 + d / (radius * math.cos(alpha)))
    assert math.tan(lo) == pytest.approx(expected, rel=0.05)
    assert math.degrees(alpha - lo) > 3.0  # behind the normal, by much more than the tolerance


def test_the_example_cells_load_their_parts_from_beside_them() -> None:
    for name, triangles in (("plate", 12), ("paper_profile", 700)):
        mesh = load_cell(PARTS / f"{name}.cell.toml").workpiece.mesh
        assert mesh is not None and mesh.triangles == triangles


def test_ftrack_off_the_end_of_a_mesh_part_stops_with_contact_lost(tmp_path: Path) -> None:
    """A plate ending at x = 40 mm: the 25 mm face overhangs its end from x = 15 mm on
    (Workpiece.face_over_part on the table), and the FTRACK stops with E_CONTACT_LOST
    after limits.contact_lost_time, as at the end of a profile."""
    write_mesh(*plate((-40.0, 40.0), 60.0, 20.0), tmp_path / "short.stl")
    result = run(FTRACK.format(speed=10.0, seconds=10), overrides={"workpiece.mesh": str(tmp_path / "short.stl")})
    assert [f.code for f in result.faults] == ["E_CONTACT_LOST"]
    assert "its face overhung the part's end or side" in result.faults[0].message
    x_end = result.log["x"][-1] - result.cell.workpiece.frame[0, 3] / MM
    assert 15.0 < x_end < 20.0  # 0.2 s at 10 mm/s past the place the face left the part
