"""The cell's world as simulation objects: the force sensor and the workpiece.

rrl.cell validates every value against its range (rrl.cell.BOUNDS), so the world's
constructors accept every cell load_cell returns (tests/test_cell_fuzz.py checks it).
Should one still refuse a value, that is reported as the cell's error, naming the cell
and the section, rather than as a traceback.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

import numpy as np

from rrl.cell import Cell, Tool
from rrl.errors import ConfigError
from rrl.robot.pose import pose_to_matrix
from rrl.world.sensor import ForceSensor, SensorParams
from rrl.world.workpiece import SurfaceProfile, ToolFace, Workpiece, WorkpieceParams, paper_profile


T = TypeVar("T")


def _built(cell: Cell, section: str, make: Callable[[], T]) -> T:
    try:
        return make()
    except ValueError as exc:  # a value rrl.cell let through: its ranges need tightening
        raise ConfigError(f"the simulated {section} refuses this cell: {exc}", file=cell.source, key=section) from None


def tool_face(tool: Tool) -> ToolFace:
    return ToolFace(radius_mm=tool.face_radius_mm)


def rotational_stiffness_per_n_per_m(face: ToolFace) -> float:
    """Tilt stiffness of the flat face per unit normal stiffness (Nm/rad per N/m = m^2).

    Each of the face's n points carries k/n; tilting by a small angle about an axis in
    the face plane compresses a point by its lever arm times the angle, so the torque
    stiffness is k times the mean squared lever arm.
    """
    pts = face.points_mm() * 1e-3
    u = (face.normal_axis + 1) % 3
    return float(np.mean(pts[:, u] ** 2))


def build_workpiece(cell: Cell, tool: Tool) -> Workpiece:
    return _built(cell, "workpiece", lambda: _workpiece(cell, tool))


def _workpiece(cell: Cell, tool: Tool) -> Workpiece:
    w = cell.workpiece
    profile = paper_profile() if w.profile == "paper" else SurfaceProfile.from_points(w.profile)
    params = WorkpieceParams(
        pose=pose_to_matrix(w.pose),
        profile=profile,
        stiffness_n_per_mm=w.stiffness_n_per_mm,
        stiffness_gradient_n_per_mm_per_mm=w.stiffness_gradient_n_per_mm_per_mm,
        width_mm=w.width_mm,
        friction=w.friction,
    )
    return Workpiece(params, tool_face(tool))


def build_sensor(cell: Cell, tool: Tool, rng: np.random.Generator) -> ForceSensor:
    return _built(cell, "sensor", lambda: _sensor(cell, tool, rng))


def _sensor(cell: Cell, tool: Tool, rng: np.random.Generator) -> ForceSensor:
    s = cell.sensor
    params = SensorParams(
        channels=s.channels,
        offset=s.offset,
        noise_n=s.noise_n,
        noise_nm=s.noise_nm,
        resolution_n=s.resolution_n,
        resolution_nm=s.resolution_nm,
        range_n=s.range_n,
        range_nm=s.range_nm,
        cross_coupling=s.cross_coupling,
        filter_pole_rad_s=s.filter_pole_rad_s,
        tool_mass_kg=tool.mass_kg,
        tool_cog_mm=tool.cog_mm,
    )
    return ForceSensor(params, rng)
