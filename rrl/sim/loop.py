"""The cell's force loop as control objects: the PI force law and its adaptive gain.

The companion of rrl.sim.world (which builds the cell's sensor and workpiece): the
controller takes both from here and assembles nothing itself. The design gain comes
from the root-locus designer at the cell's design stiffness; a cell whose loop the
designer cannot place is the cell's error, naming the force keys, not a traceback.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import numpy as np

from rrl.cell import Cell, Tool
from rrl.control.adapt import AdaptationSettings, StiffnessAdaptation
from rrl.control.design import design_force_loop
from rrl.control.force import HybridForceLaw
from rrl.errors import ConfigError
from rrl.robot.pose import MM
from rrl.sim.clock import MAIN_PERIOD_S
from rrl.sim.world import rotational_stiffness_per_n_per_m, tool_face

# The contact threshold is at least this many rms of the measured force's noise.
CONTACT_NOISE_SIGMAS = 5.0

# The force keys the root-locus design depends on (named when it fails).
DESIGN_KEYS = ("force.design_stiffness", "force.damping", "force.pi_zero")


class ForceLoop(NamedTuple):
    """The force loop of one cell: the PI law (default gains) and the adaptation."""

    law: HybridForceLaw
    adaptation: StiffnessAdaptation


def build_force_loop(cell: Cell, tool: Tool | None = None) -> ForceLoop:
    """The force loop for ``tool``'s face (default: the cell's tool 1, mounted at the start)."""
    loop_gain, k_design = design(cell, tool)
    noise = force_noise(cell)
    f = cell.force
    # Contact is sensed where the force rises clear of the sensor's noise: a threshold
    # inside the noise would let noise end the free-space speed limit before contact.
    threshold = max(f.contact_threshold_n, CONTACT_NOISE_SIGMAS * noise[0])
    law = HybridForceLaw(
        loop_gain / k_design, f.pi_zero, speed_limits(cell), MAIN_PERIOD_S,
        threshold, f.contact_speed_limit_mm_s * MM,
    )  # fmt: skip
    adaptation = StiffnessAdaptation(
        loop_gain, k_design, noise, np.array([1e-6] * 3 + [1e-5] * 3),
        MAIN_PERIOD_S, cell.sensor.filter_pole_rad_s, AdaptationSettings(forgetting=f.forgetting), threshold,
    )  # fmt: skip
    return ForceLoop(law, adaptation)


def force_loop_for_tool(cell: Cell, tool: Tool, old: ForceLoop) -> ForceLoop:
    """The force loop after TCP n mounted ``tool`` with another face: designed for its
    face, with what the adaptation has learned about the work carried over (the
    estimated stiffness of each direction relative to its design value) and its
    activation kept (CALIBRATE FS switched it on)."""
    new = build_force_loop(cell, tool)
    adaptation = new.adaptation
    adaptation.k_hat = np.clip(
        adaptation.k_design * (old.adaptation.k_hat / old.adaptation.k_design), adaptation.k_min, adaptation.k_max
    )
    adaptation.active = old.adaptation.active
    adaptation.reset()  # its gains from the carried estimate
    return new


def design(cell: Cell, tool: Tool | None = None) -> tuple[float, np.ndarray]:
    """The root-locus design at the design stiffness: the dimensionless loop gain
    K_0 = K_f k, and the design stiffness of each direction (N/m, Nm/rad), the torque
    directions' from the face of ``tool`` (default: the cell's tool 1, the tool mounted
    at the start). The default gains are K_0 / k; the adaptation keeps K_f k_hat = K_0."""
    f = cell.force
    try:
        result = design_force_loop(f.design_stiffness_n_per_mm, f.damping, pi_zero=f.pi_zero)
    except ValueError as exc:  # a combination rrl.cell's ranges let through
        raise ConfigError(
            f"the force loop cannot be designed for this cell: {exc}; change {', '.join(DESIGN_KEYS)} "
            f"(design_stiffness {f.design_stiffness_n_per_mm:g} N/mm, damping {f.damping:g}, pi_zero {f.pi_zero:g})",
            file=cell.source,
            key="force",
        ) from None
    k_lin = f.design_stiffness_n_per_mm * 1e3  # N/m
    face = tool_face(cell.tools[1] if tool is None else tool)
    if face.is_ball:
        # A ball has no tilt stiffness (its force passes through its centre): no torque
        # loop can work on it, and the checker warns at such an FSEL. The rotational
        # gains only need to be finite: those of a disc of the ball's radius.
        face = dataclasses.replace(face, shape="disc")
    k_rot = rotational_stiffness_per_n_per_m(face) * k_lin  # Nm/rad
    return result.design_loop_gain, np.array([k_lin] * 3 + [k_rot] * 3)


def force_noise(cell: Cell) -> np.ndarray:
    """rms of one sensor sample per direction: noise and quantisation (N, Nm)."""
    s = cell.sensor
    force = math.sqrt(s.noise_n**2 + s.resolution_n**2 / 12.0)
    torque = math.sqrt(s.noise_nm**2 + s.resolution_nm**2 / 12.0)
    return np.array([force] * 3 + [torque] * 3)


def speed_limits(cell: Cell) -> np.ndarray:
    f = cell.force
    return np.array([f.speed_limit_mm_s * MM] * 3 + [math.radians(f.speed_limit_rot_deg_s)] * 3)
