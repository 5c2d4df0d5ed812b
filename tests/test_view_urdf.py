"""The RIKO 106 URDF's visual geometry: every link is drawn, Pinocchio loads the shapes,
and the visuals change nothing of the kinematic and dynamic model."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from rrl.robot.kinematics import _default_urdf

URDF = _default_urdf()


def _model_without_visuals(tmp_path: Path) -> pin.Model:
    tree = ET.parse(URDF)
    for link in tree.getroot().iter("link"):
        for visual in link.findall("visual"):
            link.remove(visual)
    for material in tree.getroot().findall("material"):
        tree.getroot().remove(material)
    stripped = tmp_path / "stripped.urdf"
    tree.write(stripped)
    return pin.buildModelFromUrdf(str(stripped))


def test_every_link_has_a_visual() -> None:
    links = ET.parse(URDF).getroot().findall("link")
    drawn = [link.get("name") for link in links if link.find("visual") is not None]
    # The flange is a frame (a link with no body): its face is drawn on link_6.
    assert drawn == [link.get("name") for link in links if link.get("name") != "flange"]
    assert len(drawn) == 7


def test_pinocchio_loads_the_visual_geometry() -> None:
    model, _collision, visual = pin.buildModelsFromUrdf(str(URDF))
    visual_only = pin.buildGeomFromUrdf(model, str(URDF), pin.GeometryType.VISUAL)
    assert visual_only.ngeoms == visual.ngeoms == 12
    joints = {g.parentJoint for g in visual.geometryObjects}
    assert joints == set(range(model.njoints))  # the universe (base) and each of the 6 joints
    for g in visual.geometryObjects:
        assert type(g.geometry).__name__ in ("Cylinder", "Box")
        assert g.meshColor[3] == 1.0


def test_the_sensor_and_tool_are_drawn_up_to_the_paper_tcp() -> None:
    """The burr's end face is the TCP of TCP 1 = 0 350 0 0 0 0: 0.08 m (flange) + 0.35 m
    along link_6's x axis, the flange's y."""
    _model, _c, visual = pin.buildModelsFromUrdf(str(URDF))
    ends = []
    for g in visual.geometryObjects:
        if g.parentJoint == 6 and type(g.geometry).__name__ == "Cylinder":
            axis = g.placement.rotation[:, 2]  # a URDF cylinder's axis is its z
            assert abs(abs(axis[0]) - 1.0) < 1e-12
            ends.append(g.placement.translation[0] + g.geometry.halfLength)
    assert max(ends) == pytest.approx(0.43, abs=1e-12)


def test_the_kinematic_model_is_unchanged(tmp_path: Path) -> None:
    model = pin.buildModelFromUrdf(str(URDF))
    bare = _model_without_visuals(tmp_path)
    assert model.njoints == bare.njoints == 7
    assert [f.name for f in model.frames] == [f.name for f in bare.frames]
    for a, b in zip(model.jointPlacements, bare.jointPlacements, strict=True):
        assert np.array_equal(a.homogeneous, b.homogeneous)
    for a, b in zip(model.frames, bare.frames, strict=True):
        assert np.array_equal(a.placement.homogeneous, b.placement.homogeneous)
    for a, b in zip(model.inertias, bare.inertias, strict=True):
        assert np.array_equal(a.toDynamicParameters(), b.toDynamicParameters())
    for name in ("lowerPositionLimit", "upperPositionLimit", "velocityLimit", "effortLimit"):
        assert np.array_equal(getattr(model, name), getattr(bare, name))
    # The dimensions docs/robot.md gives (m): J1 0.20 up, J2 0.10 forward 0.20 up, upper
    # arm 0.45, J4 0.10 forward 0.04 up, forearm 0.35, J6 at the wrist centre.
    offsets = [p.translation for p in model.jointPlacements[1:]]
    expected = [[0, 0, 0.20], [0.10, 0, 0.20], [0, 0, 0.45], [0.10, 0, 0.04], [0.35, 0, 0], [0, 0, 0]]
    assert np.array_equal(np.array(offsets), np.array(expected))
    flange = model.frames[model.getFrameId("flange")]
    assert np.array_equal(flange.placement.translation, [0.08, 0.0, 0.0])
