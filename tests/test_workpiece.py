"""Workpiece: contact physics against hand-derived physics, and the profile shape."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from rrl.world.workpiece import (
    PAPER_CHANGE_X_MM,
    SurfaceProfile,
    ToolFace,
    Workpiece,
    WorkpieceParams,
    paper_profile,
)

MM = 1e-3
# Tool pointing straight down into W (approach +y = -Z_W), tool x = X_W, tool z = Y_W.
R_DOWN = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
FLAT = SurfaceProfile.from_points([(-100.0, 0.0), (300.0, 0.0)])


def rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def pose(R: np.ndarray, p_mm) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = np.asarray(p_mm, dtype=float) * MM
    return T


def make(profile=FLAT, k=1.0, face: ToolFace | None = None, W: np.ndarray | None = None, **kw) -> Workpiece:
    frame = np.eye(4) if W is None else W
    return Workpiece(WorkpieceParams(frame, profile, k, **kw), ToolFace() if face is None else face)


def test_face_layout():
    pts = ToolFace(radius_mm=10.0, rings=1, points_per_ring=8).points_mm()
    assert pts.shape == (9, 3)
    assert np.all(pts[:, 1] == 0.0)  # in the plane normal to tool y
    np.testing.assert_allclose(np.hypot(pts[1:, 0], pts[1:, 2]), 10.0)
    assert ToolFace(rings=2, points_per_ring=6).points_mm().shape == (13, 3)


@pytest.mark.parametrize("k, d", [(1.0, 2.0), (4.0, 0.5), (32.0, 3.0)])
def test_flat_press_gives_k_times_depth_and_no_torque(k, d):
    wp = make(k=k)
    c = wp.contact(pose(R_DOWN, (50.0, 0.0, -d)))
    assert c.in_contact
    np.testing.assert_allclose(c.wrench[:3], [0.0, k * d, 0.0], atol=1e-12, rtol=1e-12)
    np.testing.assert_allclose(c.wrench[3:], 0.0, atol=1e-12)
    assert c.normal_force_n == pytest.approx(k * d, rel=1e-12)
    assert c.penetration_mm == pytest.approx(d, rel=1e-12)


def test_workpiece_pose_moves_the_surface():
    W = pose(rot_z(math.radians(30.0)) @ rot_x(math.radians(10.0)), (580.0, -20.0, 300.0))
    wp = make(k=2.0, W=W)
    T = np.eye(4)
    T[:3, :3] = W[:3, :3] @ R_DOWN
    T[:3, 3] = wp.surface_point(40.0) - 1.5 * MM * wp.surface_normal(40.0)
    c = wp.contact(T)
    np.testing.assert_allclose(c.wrench, [0.0, 3.0, 0.0, 0.0, 0.0, 0.0], atol=1e-9)
    assert wp.along_x_mm(T) == pytest.approx(40.0, abs=1e-9)


def ring_sum_sq(radius_mm: float, n: int) -> float:
    """sum over the ring points of the squared in-plane coordinate (m^2): n r^2 / 2."""
    phi = 2.0 * math.pi * np.arange(n) / n
    return float(np.sum((radius_mm * MM * np.cos(phi)) ** 2))


@pytest.mark.parametrize("theta_deg", [-3.0, 1.0, 2.5])
def test_tilt_about_tool_z_gives_analytic_torque(theta_deg):
    # Rotating by theta about tool z sinks the points at +x by x sin(theta): depth_i =
    # d + x_i sin(theta). With all points in contact the torque on the work is
    # (k/N) sin cos sum x_i^2 about tool z, and the force keeps magnitude k d along -Z_W.
    k, d, th = 2.0, 3.0, math.radians(theta_deg)
    wp = make(k=k)
    c = wp.contact(pose(R_DOWN @ rot_z(th), (50.0, 0.0, -d)))
    k_point = k / MM / 9  # N/m per point
    expected_mz = k_point * math.sin(th) * math.cos(th) * ring_sum_sq(10.0, 8)
    assert c.wrench[5] == pytest.approx(expected_mz, rel=1e-9)
    assert math.copysign(1.0, c.wrench[5]) == math.copysign(1.0, th)
    assert c.wrench[3] == pytest.approx(0.0, abs=1e-12)
    assert c.wrench[4] == pytest.approx(0.0, abs=1e-12)
    # force on the work is straight down in W: (k d sin, k d cos, 0) in the tool frame
    np.testing.assert_allclose(c.wrench[:3], [k * d * math.sin(th), k * d * math.cos(th), 0.0], atol=1e-9)


def test_tilt_about_tool_x_gives_analytic_torque():
    k, d, th = 1.0, 2.0, math.radians(2.0)
    wp = make(k=k)
    c = wp.contact(pose(R_DOWN @ rot_x(th), (50.0, 0.0, -d)))
    expected = k / MM / 9 * math.sin(th) * math.cos(th) * ring_sum_sq(10.0, 8)
    assert c.wrench[3] == pytest.approx(expected, rel=1e-9)
    assert c.wrench[5] == pytest.approx(0.0, abs=1e-12)


def test_partial_contact_only_pushes():
    # Tilted by 5 deg with 0.3 mm depth: the points at x < -0.3 / sin(5 deg) = -3.4 mm
    # are clear and carry nothing; no point pulls.
    k, d, th = 1.0, 0.3, math.radians(5.0)
    wp = make(k=k)
    c = wp.contact(pose(R_DOWN @ rot_z(th), (50.0, 0.0, -d)))
    x = ToolFace().points_mm()[:, 0] * MM
    depth_m = np.maximum(d * MM + x * math.sin(th), 0.0)
    f = k / MM / 9 * depth_m
    assert np.count_nonzero(depth_m) == 6
    assert c.normal_force_n == pytest.approx(f.sum(), rel=1e-9)
    assert c.wrench[5] == pytest.approx(math.cos(th) * np.sum(f * x), rel=1e-9)
    assert c.penetration_mm == pytest.approx((d * MM + 10.0 * MM * math.sin(th)) / MM, rel=1e-9)


@pytest.mark.parametrize("gap_mm", [1e-6, 0.5, 7.0])
def test_pulling_away_gives_exactly_zero(gap_mm):
    wp = make(k=32.0)
    c = wp.contact(pose(R_DOWN, (50.0, 0.0, gap_mm)))
    assert not c.in_contact
    assert np.all(c.wrench == 0.0)
    assert c.normal_force_n == 0.0
    assert c.penetration_mm == pytest.approx(-gap_mm, rel=1e-9)


@pytest.mark.parametrize("slope", [0.1, -0.25])
def test_force_along_local_normal_on_a_slope(slope):
    plane = SurfaceProfile.from_points([(-100.0, -100.0 * slope), (300.0, 300.0 * slope)])
    k, d = 2.0, 1.5
    wp = make(plane, k=k)
    alpha = math.atan(slope)
    n = np.array([-math.sin(alpha), 0.0, math.cos(alpha)])
    x_c = 50.0
    on_surface = np.array([x_c, 0.0, x_c * slope])
    # The compliance acts along W's z: a point pressed by d along the normal overlaps the
    # surface by d / cos(alpha) along z; the spring force k * overlap is the z component
    # of a force along the normal, so its magnitude is k d / cos^2(alpha).
    R_aligned = rot_y(-alpha) @ R_DOWN  # rot_y(-alpha) turns Z_W into n
    c = wp.contact(pose(R_aligned, on_surface - d * n))
    np.testing.assert_allclose(c.wrench, [0.0, k * d / math.cos(alpha) ** 2, 0.0, 0.0, 0.0, 0.0], atol=1e-9)
    # tool upright on the slope: the force on the work still points along -n, and the
    # reported normal force is its z component, k times the overlap
    c = wp.contact(pose(R_DOWN, on_surface - d * n))
    F_w = R_DOWN @ c.wrench[:3]
    np.testing.assert_allclose(F_w / np.linalg.norm(F_w), -n, atol=1e-12)
    # (rel 1e-9: cos and sin come from linear interpolation in the profile table)
    assert c.normal_force_n == pytest.approx(np.linalg.norm(F_w) * math.cos(alpha), rel=1e-9)


def test_stiffness_gradient():
    wp = make(k=1.0, stiffness_gradient_n_per_mm_per_mm=0.01)
    assert wp.stiffness_n_per_mm(100.0) == pytest.approx(2.0)
    # the face spans x = 90..110 mm; k is linear and the layout symmetric, so the
    # mean point stiffness is the stiffness at the centre
    c = wp.contact(pose(R_DOWN, (100.0, 0.0, -2.0)))
    assert c.wrench[1] == pytest.approx(4.0, rel=1e-9)
    c0 = wp.contact(pose(R_DOWN, (0.0, 0.0, -2.0)))
    assert c0.wrench[1] == pytest.approx(2.0, rel=1e-9)
    # the stiffer side (+x) pushes harder: torque about tool z
    assert c.wrench[5] > 0.0


def test_points_off_the_ends_and_sides_see_no_surface():
    k, d = 1.0, 2.0
    wp = make(k=k, width_mm=60.0)
    full = k * d
    # ring points at x offsets 10, 7.07, 7.07 mm lie beyond the end at 300 mm
    c = wp.contact(pose(R_DOWN, (295.0, 0.0, -d)))
    assert c.normal_force_n == pytest.approx(full * 6 / 9, rel=1e-9)
    assert c.wrench[5] < 0.0  # the part left under the face is at -x
    # tool z = W y: points at z offsets 7.07, 10, 7.07 mm beyond the side at y = 30 mm
    c = wp.contact(pose(R_DOWN, (50.0, 25.0, -d)))
    assert c.normal_force_n == pytest.approx(full * 6 / 9, rel=1e-9)
    # wholly beside the part
    c = wp.contact(pose(R_DOWN, (50.0, 60.0, -d)))
    assert not c.in_contact and c.penetration_mm == -math.inf
    c = wp.contact(pose(R_DOWN, (-150.0, 0.0, -d)))
    assert not c.in_contact and np.all(c.wrench == 0.0)


def test_friction_opposes_sliding():
    k, d, mu = 1.0, 5.0, 0.3
    wp = make(k=k, friction=mu)
    T = pose(R_DOWN, (50.0, 0.0, -d))
    v = np.array([0.01, 0.0, -0.002])  # 10 mm/s along X_W, 2 mm/s into the surface
    c = wp.contact(T, velocity=v)
    # the tool drags the work along +X_W = tool x; the normal part is unchanged
    np.testing.assert_allclose(c.wrench[:3], [mu * k * d, k * d, 0.0], rtol=1e-9, atol=1e-12)
    # friction acts in the face plane through the TCP: no torque on a flat press
    np.testing.assert_allclose(c.wrench[3:], 0.0, atol=1e-12)
    np.testing.assert_allclose(wp.contact(T).wrench[:3], [0.0, k * d, 0.0], atol=1e-12)
    np.testing.assert_allclose(wp.contact(T, velocity=np.zeros(3)).wrench[0], 0.0, atol=1e-12)


def test_friction_path_agrees_with_fast_path_without_sliding():
    wp_mu = make(paper_profile(), k=3.0, friction=0.2)
    wp = make(paper_profile(), k=3.0)
    T = pose(R_DOWN @ rot_z(0.05) @ rot_x(-0.03), (70.0, 3.0, 1.0))
    np.testing.assert_allclose(wp_mu.contact(T, velocity=np.zeros(3)).wrench, wp.contact(T).wrench, atol=1e-12)


def test_paper_profile_shape():
    prof = paper_profile()
    wp = make(prof)
    start, end = PAPER_CHANGE_X_MM
    assert wp.length_mm >= 12 * 10.0 + 2 * 20.0  # 12 s at 10 mm/s plus margins
    before = np.linspace(prof.x_min_mm, start, 500)
    after = np.linspace(end, prof.x_max_mm, 500)
    during = np.linspace(start, end, 2001)
    assert np.all(prof.height_mm(before) == 0.0) and np.all(prof.slope(before) == 0.0)
    assert np.ptp(prof.height_mm(after)) == 0.0 and np.all(prof.slope(after) == 0.0)
    h = prof.height_mm(during)
    assert 2.0 <= h.max() <= 6.0  # a few mm of change, all of it between 50 and 90 mm
    assert np.all(np.abs(prof.slope(during)) < 0.5)


def test_profile_is_c1():
    prof = SurfaceProfile.from_points([(0, 0), (10, 2), (15, -1), (30, 4), (40, 4)])
    # slope is the derivative of the height (central differences over 0.1 mm; the
    # table is linear between 0.05 mm nodes and PCHIP curvature jumps at the points,
    # so allow curvature jump (< 0.4 /mm) * dx) ...
    x = np.linspace(1.0, 39.0, 3801)
    dx = 0.05
    central = (prof.height_mm(x + dx) - prof.height_mm(x - dx)) / (2 * dx)
    np.testing.assert_allclose(central, prof.slope(x), atol=1e-2)
    # ... and continuous: over 1 um steps no jump beyond curvature (< 1 /mm) * step
    s = prof.slope(np.linspace(0.0, 40.0, 40001))
    assert np.max(np.abs(np.diff(s))) < 1e-3
    # passes through the points, no overshoot past the flat top
    np.testing.assert_allclose(prof.height_mm([0.0, 10.0, 15.0, 30.0]), [0.0, 2.0, -1.0, 4.0], atol=1e-12)
    assert prof.height_mm(np.linspace(30, 40, 100)).max() <= 4.0 + 1e-12


def test_profile_rejects_bad_points():
    with pytest.raises(ValueError):
        SurfaceProfile.from_points([(0, 0)])
    with pytest.raises(ValueError):
        SurfaceProfile.from_points([(0, 0), (0, 1)])
    with pytest.raises(ValueError):
        SurfaceProfile.from_points([(0, 0), (1, float("nan"))])


def test_surface_point_and_along_x():
    W = pose(rot_z(math.radians(90.0)), (500.0, 0.0, 200.0))
    wp = make(paper_profile(), W=W)
    p = wp.surface_point(72.0)
    h = float(paper_profile().height_mm(72.0))
    np.testing.assert_allclose(p, np.array([500.0, 72.0, 200.0 + h]) * MM, atol=1e-12)
    T = pose(np.eye(3), p / MM)
    assert wp.along_x_mm(T) == pytest.approx(72.0, abs=1e-9)


# --- the profile table from the user's cache (issue 11, item 7) ---------------------


def _scipy_table(points: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    from scipy.interpolate import PchipInterpolator

    curve = PchipInterpolator(points[:, 0], points[:, 1])
    return curve(x), curve.derivative()(x)


def _profiles() -> list[np.ndarray]:
    rng = np.random.default_rng(7)
    cases = [np.array(paper_profile().points_mm)]
    for n in (2, 3, 7):
        xk = np.cumsum(rng.uniform(0.1, 30.0, n))
        cases.append(np.c_[xk, rng.normal(size=n) * 10.0])
    return cases


@pytest.fixture
def profile_cache(tmp_path, monkeypatch):
    from rrl import cache
    from rrl.world import workpiece

    directory = tmp_path / "cache"
    monkeypatch.setenv(cache.CACHE_ENV, str(directory))
    # the process keeps the profiles it made (SurfaceProfile.from_points): start without
    # them, so these tests see the user's cache
    workpiece._memo_profile.cache_clear()
    return directory


def test_cached_profile_table_is_scipy_pchip_to_the_bit(profile_cache, monkeypatch):
    from rrl import cache
    from rrl.world import workpiece

    for points in _profiles():
        computed = SurfaceProfile.from_points(points)  # cache miss: computed and stored
        workpiece._memo_profile.cache_clear()  # as a new process would
        loaded = SurfaceProfile.from_points(points)  # from the file
        height, slope = _scipy_table(points, computed.table_x_mm)
        for profile in (computed, loaded):
            assert np.array_equal(profile.table_h_mm, height) and np.array_equal(profile.table_slope, slope)
    assert len(list(profile_cache.glob("profile-*.npz"))) == len(_profiles())
    monkeypatch.setenv(cache.CACHE_ENV, "off")
    workpiece._memo_profile.cache_clear()
    off = SurfaceProfile.from_points(_profiles()[0])
    assert np.array_equal(off.table_h_mm, _scipy_table(_profiles()[0], off.table_x_mm)[0])


def test_profile_table_cache_is_keyed_by_the_exact_points_and_grid(profile_cache):
    points = np.array([(0.0, 0.0), (10.0, 1.0), (20.0, 0.5)])
    SurfaceProfile.from_points(points)
    SurfaceProfile.from_points(points, step_mm=0.1)  # another grid
    nudged = points.copy()
    nudged[1, 1] = np.nextafter(1.0, 2.0)  # one ulp higher: another curve
    table = SurfaceProfile.from_points(nudged)
    assert len(list(profile_cache.glob("profile-*.npz"))) == 3
    assert np.array_equal(table.table_h_mm, _scipy_table(nudged, table.table_x_mm)[0])


def test_damaged_profile_table_cache_is_computed_again(profile_cache):
    from rrl.world import workpiece

    points = np.array([(0.0, 0.0), (10.0, 1.0), (20.0, 0.5)])
    first = SurfaceProfile.from_points(points)
    (path,) = profile_cache.glob("profile-*.npz")
    path.write_bytes(b"PK\x03\x04 not a zip")
    workpiece._memo_profile.cache_clear()  # as a new process would
    again = SurfaceProfile.from_points(points)
    assert np.array_equal(again.table_h_mm, first.table_h_mm) and np.array_equal(again.table_slope, first.table_slope)
    assert path.read_bytes()[:4] == b"PK\x03\x04" and path.stat().st_size > 100  # replaced by a whole file


def _poses_around_the_part(rng: np.random.Generator, n: int) -> list[np.ndarray]:
    """Tool poses pointing down, tilted up to 40 degrees, from 20 mm into the paper
    profile to 60 mm above its highest point, along and beyond it and across its sides."""
    poses = []
    for _ in range(n):
        R = R_DOWN @ rot_x(math.radians(rng.uniform(-40, 40))) @ rot_z(math.radians(rng.uniform(-40, 40)))
        poses.append(pose(R @ rot_y(rng.uniform(-math.pi, math.pi)), rng.uniform([-80, -50, -20], [260, 50, 65])))
    return poses


@pytest.mark.parametrize("part", ["profile", "mesh"])
def test_a_face_clear_of_the_part_is_the_points_loop_without_its_points(part: str, monkeypatch) -> None:
    """Workpiece.contact skips the face's points where the face is above the part's highest
    point: the same contact as the loop over them (which never found a point in contact
    there), its penetration worked out when asked, bit for bit; near the part it loops."""
    from rrl.world.mesh import load_mesh_surface

    mesh = None
    if part == "mesh":
        mesh = load_mesh_surface(Path(__file__).resolve().parents[1] / "examples" / "parts" / "paper_profile.stl")
    wp = make(paper_profile(), k=2.0, mesh=mesh, friction=0.3)
    poses = _poses_around_the_part(np.random.default_rng(7), 600)
    velocity = np.array([0.02, -0.01, 0.005])
    fast = [wp.contact(T, velocity) for T in poses]
    skipped = [wp._clear(wp._in_workpiece(T)) for T in poses]
    monkeypatch.setattr(Workpiece, "_clear", lambda self, T_wt: False)
    plain = [wp.contact(T, velocity) for T in poses]
    assert 150 < sum(skipped) < 500  # both ways taken, often
    assert sum(c.in_contact for c in plain) > 50
    for a, b, skip in zip(fast, plain, skipped, strict=True):
        assert not (skip and b.in_contact)
        assert (a.in_contact, a.normal_force_n) == (b.in_contact, b.normal_force_n)
        assert np.array_equal(a.wrench, b.wrench) and a.penetration_mm == b.penetration_mm
        assert a.face_over_part == b.face_over_part


@pytest.mark.parametrize("part", ["profile", "mesh", "ball"])
def test_the_contact_says_whether_the_whole_face_is_over_the_part(part: str) -> None:
    """Contact.face_over_part and Workpiece.face_over_part: every face point has the part
    under it, checked here the plain way, point by point in numpy: within the profile's
    ends and sides, or where the mesh has a surface."""
    from rrl.world.mesh import load_mesh_surface

    mesh = None
    if part == "mesh":
        mesh = load_mesh_surface(Path(__file__).resolve().parents[1] / "examples" / "parts" / "paper_profile.stl")
    face = ToolFace(shape="ball") if part == "ball" else ToolFace()
    profile = paper_profile()
    wp = make(profile, k=2.0, mesh=mesh, face=face, width_mm=60.0)
    over = []
    for T in _poses_around_the_part(np.random.default_rng(11), 400):
        points = (T[:3, :3] @ (face.points_mm() * MM).T).T + T[:3, 3]  # W = base here
        x_mm, y_mm = points[:, 0] / MM, points[:, 1] / MM
        if mesh is None:
            expected = bool(np.all((x_mm >= profile.x_min_mm) & (x_mm < profile.x_max_mm) & (np.abs(y_mm) <= 30.0)))
        else:
            expected = bool(np.all(np.isfinite(mesh.height_mm(x_mm, y_mm))))
        assert wp.contact(T).face_over_part == wp.face_over_part(T) == expected
        over.append(expected)
    assert 50 < sum(over) < 350  # both answers, often
