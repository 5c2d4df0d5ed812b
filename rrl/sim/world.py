"""The cell's world as simulation objects: the force sensor and the workpiece.

The cell's [sensor] and [workpiece] sections are the simulation's own parameter
classes (SensorParams, WorkpieceParams), validated once by rrl.cell.load_cell; here
they only meet the tool that carries the sensor and touches the work.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from rrl.cell import Cell, Tool
from rrl.control.force import approach_axis
from rrl.world.sensor import ForceSensor
from rrl.world.workpiece import ToolFace, Workpiece


def tool_face(tool: Tool) -> ToolFace:
    """The face of ``tool``: its shape and radius, normal to (disc) or centred behind
    (ball) its approach axis (cell keys tools.N.face, face_radius, approach)."""
    axis, sign = approach_axis(tool.approach)
    return ToolFace(radius_mm=tool.face_radius_mm, normal_axis=axis, shape=tool.face, approach_sign=sign)


def rotational_stiffness_per_n_per_m(face: ToolFace) -> float:
    """Tilt stiffness of the face per unit normal stiffness (Nm/rad per N/m = m^2).

    Each of a flat face's n points carries k/n; tilting by a small angle about an axis
    in the face plane compresses a point by its lever arm times the angle, so the torque
    stiffness is k times the mean squared lever arm. A ball's contact force passes
    through its centre whatever its orientation: 0, no torque to push against.
    """
    if face.is_ball:
        return 0.0
    pts = face.points_mm() * 1e-3
    u = (face.normal_axis + 1) % 3
    return float(np.mean(pts[:, u] ** 2))


def physical_tool(cell: Cell, number: int) -> Tool:
    """The tool ``TCP number`` mounts: the cell's tools.number, else the cell's tool 1
    (a program may define a tool the cell does not: it is tool 1's hardware in another
    frame)."""
    return cell.tools.get(number, cell.tools[1])


def build_workpiece(cell: Cell, tool: Tool) -> Workpiece:
    """The cell's workpiece under ``tool``'s face."""
    return Workpiece(cell.workpiece, tool_face(tool))


def build_sensor(cell: Cell, tool: Tool, rng: np.random.Generator) -> ForceSensor:
    """The cell's sensor carrying ``tool`` (its weight loads the channels)."""
    params = dataclasses.replace(cell.sensor, tool_mass_kg=tool.mass_kg, tool_cog_mm=tool.cog_mm)
    return ForceSensor(params, rng)
