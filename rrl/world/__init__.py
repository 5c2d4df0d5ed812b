"""The world around the robot: the wrist force sensor and the workpiece it touches."""

from rrl.world.sensor import COMPONENTS, ForceSensor, SensorParams
from rrl.world.workpiece import (
    PAPER_CHANGE_X_MM,
    PAPER_START_X_MM,
    Contact,
    SurfaceProfile,
    ToolFace,
    Workpiece,
    WorkpieceParams,
    paper_profile,
)

__all__ = [
    "COMPONENTS",
    "PAPER_CHANGE_X_MM",
    "PAPER_START_X_MM",
    "Contact",
    "ForceSensor",
    "SensorParams",
    "SurfaceProfile",
    "ToolFace",
    "Workpiece",
    "WorkpieceParams",
    "paper_profile",
]
