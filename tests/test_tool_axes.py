"""Any tool approach axis and a ball-end tool (cell keys tools.N.approach, tools.N.face).

Physics against physics: the z, -z and x tools press like the paper's y tool on the
same workpiece (the same force law, so the same settled force and settling time within
the run's noise); a ball on a flat plate pushes along the normal with F = k depth and no
torque about its centre, on a tilted plate along the plate's normal whatever the tool's
orientation.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from rrl.cell import load_cell
from rrl.cli import main
from rrl.control.force import DIRECTION_COMPONENTS, direction_to_twist, twist_to_direction
from rrl.errors import ConfigError, Source
from rrl.lang import check_in_cell, parse
from rrl.robot.pose import pose_to_matrix, rpy_to_matrix
from rrl.sim.loop import design
from rrl.sim.run import run_text
from rrl.sim.world import rotational_stiffness_per_n_per_m, tool_face
from rrl.world.mesh import load_mesh_surface
from rrl.world.workpiece import SurfaceProfile, ToolFace, Workpiece, WorkpieceParams

MM = 1e-3
PARTS = Path(__file__).resolve().parents[1] / "examples" / "parts"


# ------------------------------------------------------------------ the direction names


def test_direction_names_follow_the_approach_axis() -> None:
    # roll about the approach axis, pitch about the other axis first in x y z, yaw the rest
    assert DIRECTION_COMPONENTS["y"] == (0, 1, 2, 4, 3, 5)  # the paper's tool: unchanged
    assert DIRECTION_COMPONENTS["z"] == (0, 1, 2, 5, 3, 4)
    assert DIRECTION_COMPONENTS["x"] == (0, 1, 2, 3, 4, 5)
    for axis in "xyz":
        assert DIRECTION_COMPONENTS["-" + axis] == DIRECTION_COMPONENTS[axis]  # the sign names nothing
    d = np.arange(6.0)
    for approach in DIRECTION_COMPONENTS:
        assert np.array_equal(twist_to_direction(direction_to_twist(d, approach), approach), d)


# ------------------------------------------------------------------ pressing along any axis

PRESS = """MAXSP = 500 30
SPEED = 40
TCP 1 = {tcp}
APPRO TO 1 FOR {back}
CALIBRATE FS
FSEL {fsel}
FTRACK {ftrack} UNTIL TIME 4
"""

# per tool: the TCP, the back-off of the approach, FSEL, FTRACK, the cell's tool and
# sensor keys, and location 1 with the approach axis pointing down onto the plate
TOOLS = {
    "y": ("0 350 0 0 0 0", "0 -10 0", "0 1 0 0 2 3", "10 40 0 0 0 0", {}),
    "z": (
        "0 0 300 0 0 0", "0 0 -10", "0 0 1 0 2 3", "10 0 40 0 0 0",
        {"tools.1.pose": [0, 0, 300, 0, 0, 0], "tools.1.approach": "z", "tools.1.cog": [0, 0, -150],
         "sensor.channels": ["fz", "mx", "my"], "locations.1": [450, 0, 300, 180, 0, 0]},
    ),
    "-z": (
        "0 0 300 180 0 0", "0 0 10", "0 0 1 0 2 3", "10 0 -40 0 0 0",
        {"tools.1.pose": [0, 0, 300, 180, 0, 0], "tools.1.approach": "-z", "tools.1.cog": [0, 0, 150],
         "sensor.channels": ["fz", "mx", "my"], "locations.1": [450, 0, 300, 0, 0, 0]},
    ),
    "x": (
        "300 0 0 0 0 0", "-10 0 0", "1 0 0 0 2 3", "40 0 10 0 0 0",
        {"tools.1.pose": [300, 0, 0, 0, 0, 0], "tools.1.approach": "x", "tools.1.cog": [-150, 0, 0],
         "sensor.channels": ["fx", "my", "mz"], "locations.1": [450, 0, 300, 0, 90, 0]},
    ),
}  # fmt: skip


def _press(approach: str, force_only: bool = False) -> tuple[float, float, float]:
    """(settled mean force N, settling time after the FTRACK's start s, rms error N);
    ``force_only``: the FSEL without the torque loops (``0 0 1 0 0 0`` along z)."""
    tcp, back, fsel, ftrack, keys = TOOLS[approach]
    if force_only:
        fsel = fsel[:-3] + "0 0"
    result = run_text(PRESS.format(tcp=tcp, back=back, fsel=fsel, ftrack=ftrack), overrides=keys)
    assert result.faults == []
    (summary,) = result.ftracks
    assert summary.settled_s is not None and summary.approach == approach
    force = summary.directions[0]
    return force.mean, summary.settled_s - summary.start_s, force.rms_error


@pytest.fixture(scope="module")
def y_press() -> tuple[float, float, float]:
    return _press("y")


@pytest.mark.parametrize("approach", ["z", "-z", "x"])
def test_a_tool_along_any_axis_presses_like_the_paper_tool(approach: str, y_press: tuple[float, float, float]) -> None:
    mean, settle_s, rms = _press(approach)
    y_mean, y_settle_s, y_rms = y_press
    sign = -1.0 if approach.startswith("-") else 1.0
    # the same force law on the same plate: the same settled force within the noise
    # (rms ~0.45 N over ~300 samples: the mean is good to ~0.1 N) ...
    assert abs(sign * mean - 40.0) < 0.3 and abs(sign * mean - y_mean) < 0.3
    assert abs(rms - y_rms) < 0.15
    # ... and the same settling, within a few 10 ms periods
    assert abs(settle_s - y_settle_s) < 0.1


def test_the_issues_z_tool_presses_like_the_paper_tool_with_force_control_alone() -> None:
    # TCP 1 = 0 0 300 0 0 0, approach z, channels fz mx my, FSEL 0 0 1 0 0 0, FTRACK 10 0 40
    mean, settle_s, rms = _press("z", force_only=True)
    y_mean, y_settle_s, y_rms = _press("y", force_only=True)
    assert abs(mean - 40.0) < 0.3 and abs(mean - y_mean) < 0.3
    assert abs(rms - y_rms) < 0.15 and abs(settle_s - y_settle_s) < 0.1


# ------------------------------------------------------------------ the ball


def _tool_pose(x_mm: float, y_mm: float, z_mm: float, rpy_deg: tuple[float, float, float]) -> np.ndarray:
    return pose_to_matrix((x_mm, y_mm, z_mm, *rpy_deg))


def _flat(k: float = 2.0) -> WorkpieceParams:
    return WorkpieceParams(np.eye(4), SurfaceProfile.from_points([(-100.0, 0.0), (100.0, 0.0)]), k, width_mm=200.0)


def _centre_torque(face: ToolFace, wrench: np.ndarray) -> np.ndarray:
    """The torque about the ball's centre (tool frame) of a wrench given at the TCP."""
    c = face.centre_mm() * MM
    return wrench[3:] - np.cross(c, wrench[:3])


# tool orientations whose +y points down (-W z) in different ways, and tilted ones
DOWN_Y = [(-90.0, 0.0, 0.0), (-90.0, 0.0, 37.0), (-90.0, 0.0, -120.0)]
TILTED = [(-70.0, 10.0, 30.0), (-110.0, -15.0, 200.0)]


@pytest.mark.parametrize("rpy", DOWN_Y + TILTED)
def test_a_ball_on_a_flat_plate_pushes_along_the_normal_with_f_k_depth(rpy: tuple[float, float, float]) -> None:
    face = ToolFace(radius_mm=6.0, shape="ball")
    work = Workpiece(_flat(k=2.0), face)
    R = rpy_to_matrix(*np.radians(rpy))
    # the ball's lowest point 3 mm below the plate (its centre 6 mm above the TCP along
    # the approach, so a tilted ball's lowest point is not the TCP)
    centre = np.array([10.0, -5.0, -3.0 + 6.0]) * MM
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = centre - R @ (face.centre_mm() * MM)
    contact = work.contact(T)
    assert contact.in_contact
    assert contact.penetration_mm == pytest.approx(3.0, abs=1e-9)
    assert contact.normal_force_n == pytest.approx(2.0 * 3.0, rel=1e-12)  # F = k depth, N/mm * mm
    force_w = R @ contact.wrench[:3]  # the tool pushes the work along -W z only
    assert np.allclose(force_w, [0.0, 0.0, -6.0], atol=1e-12)
    assert np.allclose(_centre_torque(face, contact.wrench), 0.0, atol=1e-12)  # Nm


@pytest.mark.parametrize("rpy", DOWN_Y + TILTED)
@pytest.mark.parametrize("approach", ["y", "-z"])
def test_a_ball_on_a_tilted_plate_pushes_along_the_plate_normal(rpy: tuple[float, float, float], approach: str) -> None:
    slope_deg = 20.0
    s = math.tan(math.radians(slope_deg))
    plate = WorkpieceParams(
        np.eye(4), SurfaceProfile.from_points([(-100.0, -100.0 * s), (100.0, 100.0 * s)]), 1.5, width_mm=200.0
    )
    face = tool_face(load_cell(None, [("tools.1.face", "ball"), ("tools.1.face_radius", 5.0),
                                      ("tools.1.approach", approach)]).tools[1])  # fmt: skip
    work = Workpiece(plate, face)
    R = rpy_to_matrix(*np.radians(rpy))
    r = 5.0
    # the ball's centre at distance r - 2 mm from the plate along its normal: 2 mm into
    # it along the normal, 2 mm / cos(slope) along W z (the contact's compliance axis)
    normal = np.array([-math.sin(math.radians(slope_deg)), 0.0, math.cos(math.radians(slope_deg))])
    foot = np.array([12.0, 3.0, 12.0 * s])
    centre = (foot + (r - 2.0) * normal) * MM
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = centre - R @ (face.centre_mm() * MM)
    contact = work.contact(T)
    depth_z = 2.0 / math.cos(math.radians(slope_deg))
    assert contact.penetration_mm == pytest.approx(depth_z, rel=1e-9)
    assert contact.normal_force_n == pytest.approx(1.5 * depth_z, rel=1e-9)  # its W z part: k depth
    force_w = R @ contact.wrench[:3]
    # along the plate's normal (into the plate), whatever the tool's orientation
    assert np.allclose(np.cross(force_w, normal), 0.0, atol=1e-12)
    assert force_w @ normal < 0.0
    assert np.allclose(_centre_torque(face, contact.wrench), 0.0, atol=1e-12)


def test_a_ball_on_a_tilted_mesh_plate_pushes_along_its_normal() -> None:
    mesh = load_mesh_surface(PARTS / "tilted_plate.stl", "tilted_plate.stl")
    work = Workpiece(WorkpieceParams(np.eye(4), mesh=mesh), ToolFace(radius_mm=5.0, shape="ball"))
    for x_mm in (-20.0, 0.0, 25.0):
        n = mesh.normal(x_mm, 0.0)
        h = float(mesh.height_mm(x_mm, 0.0))
        centre = (np.array([x_mm, 0.0, h]) + (5.0 - 1.0) * n) * MM
        T = pose_to_matrix((0.0, 0.0, 0.0, -90.0, 0.0, 15.0))
        T[:3, 3] = centre - T[:3, :3] @ (np.array([0.0, -5.0, 0.0]) * MM)
        contact = work.contact(T)
        force_w = T[:3, :3] @ contact.wrench[:3]
        assert contact.in_contact
        # the height table is bilinear on a 0.25 mm grid: the normal to 1e-6
        assert np.linalg.norm(np.cross(force_w / np.linalg.norm(force_w), n)) < 1e-6
        assert contact.penetration_mm == pytest.approx(1.0 / n[2], rel=1e-4)


def test_a_ball_clear_of_the_plate_has_no_contact() -> None:
    work = Workpiece(_flat(), ToolFace(radius_mm=5.0, shape="ball"))
    T = _tool_pose(0.0, 0.0, 2.0, (-90.0, 0.0, 0.0))  # lowest point 2 mm above the plate
    contact = work.contact(T)
    assert not contact.in_contact and contact.penetration_mm == pytest.approx(-2.0)
    off = work.contact(_tool_pose(500.0, 0.0, -1.0, (-90.0, 0.0, 0.0)))  # beyond the part's end
    assert not off.in_contact and off.penetration_mm == -math.inf


def test_a_disc_along_z_is_the_y_disc_turned() -> None:
    profile = SurfaceProfile.from_points([(-100.0, 0.0), (0.0, 2.0), (100.0, -1.0)])
    params = WorkpieceParams(np.eye(4), profile, 1.0, width_mm=200.0)
    y_disc = Workpiece(params, ToolFace(radius_mm=15.0, normal_axis=1))
    z_disc = Workpiece(params, ToolFace(radius_mm=15.0, normal_axis=2, approach_sign=-1.0))
    T_y = _tool_pose(5.0, 1.0, -4.0, (-80.0, 5.0, 10.0))
    # the tool frame whose -z is the y tool's +y and whose x is its x: rotate by Rx(-90)
    turn = np.eye(4)
    turn[:3, :3] = rpy_to_matrix(math.radians(-90.0), 0.0, 0.0)
    T_z = T_y @ turn
    wy, wz = y_disc.contact(T_y), z_disc.contact(T_z)
    assert wy.normal_force_n == pytest.approx(wz.normal_force_n, rel=1e-12)
    R = turn[:3, :3]  # tool-z components = R^T tool-y components
    assert np.allclose(wz.wrench[:3], R.T @ wy.wrench[:3], atol=1e-12)
    assert np.allclose(wz.wrench[3:], R.T @ wy.wrench[3:], atol=1e-12)


def test_a_ball_has_no_tilt_stiffness_and_the_loop_design_stays_finite() -> None:
    cell = load_cell(None, [("tools.1.face", "ball"), ("tools.1.face_radius", 5.0)])
    assert rotational_stiffness_per_n_per_m(tool_face(cell.tools[1])) == 0.0
    _, k = design(cell)
    assert np.all(np.isfinite(k)) and np.all(k > 0.0)  # a disc of the ball's radius
    assert k[3] == pytest.approx(rotational_stiffness_per_n_per_m(ToolFace(radius_mm=5.0)) * k[0])


# ------------------------------------------------------------------ TCP n mounts tool n


def test_tcp_n_mounts_the_cells_tool_n() -> None:
    keys = {"tools.2.face": "ball", "tools.2.face_radius": 4.0, "tools.2.approach": "z",
            "tools.3.mass": 3.0, "tools.4.face_radius": 10.0}  # fmt: skip
    result = run_text("TCP 2 = 0 0 300 0 0 0\nDELAY 0.05\n", overrides=keys)
    assert result.faults == []
    from rrl.sim.controller import Controller

    cell = load_cell(None, list(keys.items()))
    c = Controller(cell)
    assert not c.workpiece.face.is_ball and c.direction_components == DIRECTION_COMPONENTS["y"]
    c.calibrated = True
    c.set_tool(2, pose_to_matrix((0.0, 0.0, 300.0, 0.0, 0.0, 0.0)))
    assert c.workpiece.face.is_ball and c.workpiece.face.radius_mm == 4.0
    assert c.direction_components == DIRECTION_COMPONENTS["z"]
    assert c.calibrated  # the same load: the calibration holds
    c.set_tool(3, pose_to_matrix((0.0, 350.0, 0.0, 0.0, 0.0, 0.0)))
    assert not c.workpiece.face.is_ball and c.sensor.params.tool_mass_kg == 3.0
    assert not c.calibrated  # another load: a tool change, CALIBRATE FS again
    c.set_tool(7, pose_to_matrix((0.0, 350.0, 0.0, 0.0, 0.0, 0.0)))  # not in the cell: tool 1's
    assert c.physical_tool == cell.tools[1]
    # the torque loops are designed for the mounted face; what the adaptation learned stays
    k_lin = c.adaptation.k_design[0]
    c.adaptation.k_hat = c.adaptation.k_design * 2.0  # as if it had found a work twice as stiff
    c.adaptation.active = True
    c.set_tool(4, pose_to_matrix((0.0, 350.0, 0.0, 0.0, 0.0, 0.0)))
    k_rot = rotational_stiffness_per_n_per_m(ToolFace(radius_mm=10.0)) * k_lin
    assert c.adaptation.k_design[3:] == pytest.approx([k_rot] * 3, rel=1e-12)
    assert c.force_law.gains[3] / c.force_law.gains[0] == pytest.approx(k_lin / k_rot, rel=1e-12)
    assert c.adaptation.k_hat == pytest.approx(c.adaptation.k_design * 2.0, rel=1e-12) and c.adaptation.active


# ------------------------------------------------------------------ the cell and the checker


@pytest.mark.parametrize(
    ("key", "value", "wanted"),
    [
        ("tools.1.approach", "w", 'must be one of "x", "y", "z", "-x", "-y", "-z"'),
        ("tools.2.approach", "+z", 'must be one of "x", "y", "z", "-x", "-y", "-z"'),
        ("tools.1.approach", 2, "must be a string"),
        ("tools.1.face", "cube", 'must be one of "disc", "ball"'),
        ("tools.1.face", True, "must be a string"),
    ],
)
def test_bad_tool_keys_are_cell_errors(key: str, value: object, wanted: str) -> None:
    with pytest.raises(ConfigError) as info:
        load_cell(None, [(key, value)])
    assert wanted in str(info.value) and key in str(info.value)


def test_a_bad_tool_key_in_a_file_names_file_line_and_key(tmp_path: Path) -> None:
    path = tmp_path / "c.cell.toml"
    path.write_text('[tools.1]\napproach = "up"\n')
    with pytest.raises(ConfigError) as info:
        load_cell(path)
    text = info.value.render() if hasattr(info.value, "render") else str(info.value)
    assert str(path) in text and "tools.1.approach" in text and '"-z"' in text


def _warnings(program: str, **keys: object) -> list[str]:
    cell = load_cell(None, list(keys.items()))
    return [d.message for d in check_in_cell(parse(Source("t.rrl", program)), cell)]


def test_the_checker_follows_the_active_tools_approach() -> None:
    z = {"tools.1.approach": "z", "sensor.channels": ["fz", "mx", "my"]}
    assert _warnings("TCP 1 = 0 0 300 0 0 0\nCALIBRATE FS\nFSEL 0 0 1 0 2 3\nA = FORCE(PITCH)\n", **z) == []
    assert _warnings("TCP 1 = 0 0 300 0 0 0\nFSEL 0 1 0 2 0 0\n", **z) == [
        "FSEL force control along y cannot work: tool 1 presses along tool +z only",
        "FSEL torque control about roll (tool z) cannot work: tool 1 presses along tool +z only",
    ]
    # FORCE(ROLL) of a z tool is mz, which a sensor of fz mx my does not measure
    assert _warnings("CALIBRATE FS\nX = FORCE(ROLL)\n", **z) == [
        "FORCE ROLL: no channel of the sensor measures mz; the cell's sensor measures fz mx my"
    ]
    # the paper's TCP on a z tool: tool z points sideways
    (tcp,) = _warnings("TCP 1 = 0 350 0 0 0 0\n", **z)
    assert tcp.startswith("tool 1 cannot press on the work: it presses along tool +z (tools.1.approach)")


def test_the_checker_warns_at_torque_control_of_a_ball() -> None:
    ball = {"tools.2.face": "ball"}
    found = _warnings("TCP 2 = 0 350 0 0 0 0\nFSEL 0 1 0 0 2 3\n", **ball)
    assert found == [
        f"FSEL torque control about {name} (tool {axis}) cannot work: tool 2 is a ball, whose contact force "
        "passes through its centre (no torque to push)"
        for name, axis in (("pitch", "x"), ("yaw", "z"))
    ]
    assert _warnings("TCP 2 = 0 350 0 0 0 0\nFSEL 0 1 0 0 0 0\n", **ball) == []
    # tool 1 (a disc) before the TCP: the torques are fine there
    assert _warnings("FSEL 0 1 0 0 2 3\nTCP 2 = 0 350 0 0 0 0\n", **ball) == []
    # a path where either tool may be active: unknown, no warning either way
    program = "A = 1\nIF A = 1 THEN GOTO 10\nTCP 2 = 0 350 0 0 0 0\n10 FSEL 0 1 0 0 2 3\n"
    assert _warnings(program, **ball) == []


# ------------------------------------------------------------------ the example


def test_the_ball_deburring_example_runs_as_its_golden_file(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, golden: Callable[[Path, str], None]
) -> None:
    """examples/ball_deburr: a ball along tool z over the top of the round bar
    examples/parts/cylinder.obj, as `rrl run` prints it (the cell beside the program)."""
    root = PARTS.parents[1]
    monkeypatch.chdir(root)
    code = main(["run", "examples/ball_deburr/ball_deburr.rrl"])
    captured = capsys.readouterr()
    golden(root / "examples" / "ball_deburr" / "ball_deburr.run.out",
           captured.out + "--- stderr\n" + captured.err + f"exit status: {code}\n")  # fmt: skip
    assert code == 0 and "settled at" in captured.out


def test_the_ball_follows_the_bar_at_its_deflection() -> None:
    """On the bar of radius R = 150 mm the ball's lowest point (the TCP, tool z down)
    sits at h(x) - f/k: the contact's deflection along W z is f/k (F = k depth), and
    the ball's geometry adds r (|n| - 1) <= 0.15 mm at the path's steepest (slope 0.24)
    and the bar's 256 facets 0.01 mm. Tolerance 0.25 mm over the settled part."""
    from rrl.sim.run import run_file

    result = run_file(PARTS.parent / "ball_deburr" / "ball_deburr.rrl")
    assert result.faults == []
    (summary,) = result.ftracks
    assert summary.settled_s is not None
    log = result.log
    W = result.cell.workpiece.frame
    rows = (log["t"] > summary.settled_s) & (log["t"] < summary.end_s) & (log["contact"] > 0)
    x = log["x"][rows] - W[0, 3] / MM
    z = log["z"][rows] - W[2, 3] / MM
    assert x.min() < -20.0 and x.max() > 20.0  # over the top of the bar
    radius = 150.0
    surface = np.sqrt(radius**2 - x**2) - radius
    k = result.cell.workpiece.stiffness_n_per_mm
    assert np.max(np.abs(z - (surface - log["f_contact"][rows] / k))) < 0.25


def test_the_cell_writer_writes_approach_and_face_back(tmp_path: Path) -> None:
    from rrl.cell import cell_toml

    cell = load_cell(None, [("tools.1.approach", "-z"), ("tools.2.face", "ball"), ("tools.2.face_radius", 3.0)])
    tools = {int(n): t for n, t in cell.data["tools"].items()}
    text = cell_toml(cell, dict(cell.locations), tools, tmp_path / "job.rrl")
    path = tmp_path / "job.cell.toml"
    path.write_text(text)
    again = load_cell(path)
    assert again.tools == cell.tools
    assert again.tools[1].approach == "-z" and again.tools[2].face == "ball" and again.tools[2].approach == "y"
    # the paper's tool is written as before the keys existed
    assert 'approach = "-z"' in text and text.count("approach") == 1 and text.count('face = "ball"') == 1


@pytest.mark.parametrize(("approach", "axis"), [("y", 1), ("z", 2), ("-x", 0)])
def test_jog_roll_turns_about_the_active_tools_approach_axis(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, approach: str, axis: int
) -> None:
    from rrl.repl.session import TeachSession

    monkeypatch.chdir(tmp_path)
    (tmp_path / "z.cell.toml").write_text(f'[tools.1]\napproach = "{approach}"\n')
    session = TeachSession(None, "z.cell.toml")
    session.start()
    before = session.controller.T_cmd.copy()
    assert "error" not in session.execute("JOG ROLL 10")
    turn = before[:3, :3].T @ session.controller.T_cmd[:3, :3]  # in the tool frame
    angle = math.degrees(math.acos(max(-1.0, min(1.0, (np.trace(turn) - 1.0) / 2.0))))
    assert angle == pytest.approx(10.0, abs=1e-6)
    assert turn[axis, axis] == pytest.approx(1.0, abs=1e-9)  # the approach axis stays put


def test_a_sliding_ball_drags_the_work_at_its_contact_point() -> None:
    """Coulomb friction mu f along the sliding, at the contact point r below the centre:
    its torque about the centre is (-r z) x (mu f x) = -mu f r y (W axes)."""
    params = WorkpieceParams(
        np.eye(4), SurfaceProfile.from_points([(-100.0, 0.0), (100.0, 0.0)]), 2.0, width_mm=200.0, friction=0.3
    )
    face = ToolFace(radius_mm=5.0, shape="ball")
    work = Workpiece(params, face)
    T = _tool_pose(0.0, 0.0, -4.0, (-90.0, 0.0, 30.0))  # tool y down, 4 mm deep
    contact = work.contact(T, velocity=np.array([0.01, 0.0, 0.0]))  # 10 mm/s along W x
    R = T[:3, :3]
    f = 2.0 * 4.0
    assert np.allclose(R @ contact.wrench[:3], [0.3 * f, 0.0, -f], atol=1e-12)
    torque_w = R @ _centre_torque(face, contact.wrench)
    assert np.allclose(torque_w, [0.0, -0.3 * f * 5.0 * MM, 0.0], atol=1e-12)


def test_a_ball_on_the_round_bar_pushes_along_its_radius() -> None:
    """A ball of r = 5 mm on the bar of R = 150 mm (examples/parts/cylinder.obj, 256
    facets, 1.4 deg apart): the exact clearance along W z of a ball centred at x = a,
    R + r - d from the axis is sqrt((R + r)^2 - a^2) - R - z_c, and the force of the
    ball lifted by it acts along the radius through its centre. The model works on the
    local plane of the mesh's height table: depth within 0.02 mm, direction within
    0.8 deg (the facets' normals, interpolated bilinearly, are 1.4 deg apart)."""
    mesh = load_mesh_surface(PARTS / "cylinder.obj", "cylinder.obj")
    r, R = 5.0, 150.0
    work = Workpiece(WorkpieceParams(np.eye(4), mesh=mesh), ToolFace(radius_mm=r, shape="ball"))
    for a in np.linspace(-70.0, 70.0, 15):
        for d in (0.5, 3.0, 10.0):
            cz = math.sqrt((R + r - d) ** 2 - a * a) - R
            T = _tool_pose(0.0, 0.0, 0.0, (-90.0, 0.0, 0.0))
            T[:3, 3] = (np.array([a, 0.0, cz]) - T[:3, :3] @ np.array([0.0, -r, 0.0])) * MM
            contact = work.contact(T)
            lift = math.sqrt((R + r) ** 2 - a * a) - R - cz
            assert contact.penetration_mm == pytest.approx(lift, abs=0.02)
            radius = np.array([a, 0.0, cz + lift + R]) / (R + r)
            force = T[:3, :3] @ contact.wrench[:3]
            cosine = -(force @ radius) / np.linalg.norm(force)
            assert math.degrees(math.acos(min(cosine, 1.0))) < 0.8


def test_the_sessions_run_checks_with_the_tool_its_robot_holds(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """RUN in the teach session starts with the tool the robot holds (TCP 2 typed at the
    prompt stays active), so the check reads the program's directions for that tool: FSEL
    along z is right for a z tool 2 and wrong for the paper's tool 1."""
    from rrl.repl.session import TeachSession

    monkeypatch.chdir(tmp_path)
    (tmp_path / "z.cell.toml").write_text('[tools.2]\npose = [0, 0, 300, 0, 0, 0]\napproach = "z"\n')
    session = TeachSession(None, "z.cell.toml")
    session.start()
    session.execute("10 FSEL 0 0 1 0 0 0")
    assert "presses along tool +y only" in session.execute("RUN")  # tool 1, the paper's
    session.execute("TCP 2 = 0 0 300 0 0 0")
    assert "presses along" not in session.execute("RUN")  # tool 2, along z


def test_fsel_names_channels_that_measure_the_directions_force() -> None:
    """FSEL's value is the channel the loop reads as the direction's force: a channel of
    another component is a warning that names the right one (or says none measures it)."""
    swapped = {"sensor.channels": ["mx", "fy", "mz"]}
    assert _warnings("FSEL 0 2 0 0 1 3\n", **swapped) == []
    assert _warnings("FSEL 0 1 0 0 2 3\n", **swapped) == [
        "FSEL y reads channel 1, which measures mx, not fy: the loop would control y with a force it does not act on",
        "FSEL pitch reads channel 2, which measures fy, not mx: "
        "the loop would control pitch with a force it does not act on",
    ]
    (diag,) = check_in_cell(parse(Source("t.rrl", "FSEL 0 1 0 0 0 0\n")), load_cell(None, list(swapped.items())))
    assert diag.hint is not None and diag.hint.endswith("y needs channel 2")
    # the paper's wiring on the built-in sensor (fy mx mz) is right
    assert _warnings("FSEL 0 1 0 0 2 3\n") == []
    # a z tool's sensor (fz mx my) for the paper's y tool: no channel measures fy
    (missing,) = check_in_cell(
        parse(Source("t.rrl", "FSEL 0 1 0 0 0 0\n")), load_cell(None, [("sensor.channels", ["fz", "mx", "my"])])
    )
    assert missing.hint is not None and missing.hint.endswith("none measures fy")
