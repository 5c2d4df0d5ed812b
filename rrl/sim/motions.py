"""What the main CPU does every 10 ms while a statement executes.

Each motion is called once per main-CPU period with the controller, sets the commanded
set point (``controller.q_cmd``, and ``controller.T_cmd`` for Cartesian motions) and
returns True when it is finished. Faults are raised as RobotFault by the controller.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from rrl.control.force import DIRECTION_COMPONENT, Selection
from rrl.robot.pose import MM, PoseInterpolation, move_in_tool, tool_frame_motion
from rrl.sim.clock import MAIN_PERIOD_S
from rrl.sim.controller import Controller
from rrl.sim.trajectory import Profile


@dataclass
class Hold:
    """Hold the commanded pose for ``duration_s`` (DELAY; also the stop after a motion)."""

    duration_s: float
    elapsed_s: float = 0.0

    def tick(self, c: Controller) -> bool:
        self.elapsed_s += MAIN_PERIOD_S
        return self.elapsed_s >= self.duration_s - 1e-9


@dataclass
class JointMove:
    """MOVE / HOME: all joints start and stop together; the slowest joint sets the pace."""

    target_q: np.ndarray
    speed_fraction: float
    start_q: np.ndarray | None = None
    profile: Profile | None = None
    t: float = 0.0

    def tick(self, c: Controller) -> bool:
        if self.profile is None:
            self.start_q = c.q_cmd.copy()
            travel = np.abs(self.target_q - self.start_q) / (c.arm.limits.velocity_rad_s * self.speed_fraction)
            self.profile = Profile.for_move(float(travel.max(initial=0.0)), 1.0)
        self.t += MAIN_PERIOD_S
        assert self.start_q is not None
        s = self.profile.s(self.t)
        c.q_cmd = self.start_q + s * (self.target_q - self.start_q)
        c.T_cmd = c.arm.tcp(c.q_cmd, c.tool)
        return s >= 1.0


@dataclass
class LinearMove:
    """MOVES / APPRO / DEPART: position on a straight line, orientation by slerp."""

    target: np.ndarray  # 4x4, m
    speed_m_s: float
    speed_rad_s: float
    start: np.ndarray | None = None
    profile: Profile | None = None
    t: float = 0.0
    _path: PoseInterpolation | None = None

    def tick(self, c: Controller) -> bool:
        if self.profile is None:
            self.start = c.T_cmd.copy()
            self._path = PoseInterpolation(self.start, self.target)
            distance = float(np.linalg.norm(self.target[:3, 3] - self.start[:3, 3]))
            R_rel = self.start[:3, :3].T @ self.target[:3, :3]
            angle = math.acos(max(-1.0, min(1.0, (np.trace(R_rel) - 1.0) / 2.0)))
            # The slower of translation and rotation sets the duration.
            duration = max(distance / self.speed_m_s, angle / self.speed_rad_s)
            self.profile = Profile.for_move(duration, 1.0)
        self.t += MAIN_PERIOD_S
        assert self._path is not None
        s = self.profile.s(self.t)
        c.T_cmd = self._path(s)
        c.q_cmd = c.solve(c.T_cmd, fast=True)
        return s >= 1.0


@dataclass
class Calibrate:
    """CALIBRATE FS: hold still out of contact, average the sensor, store its zero."""

    duration_s: float
    readings: list[np.ndarray] = field(default_factory=list)

    def tick(self, c: Controller) -> bool:
        if c.contact.in_contact:
            raise c.fault(
                "E_CALIBRATE_CONTACT",
                f"CALIBRATE FS while the tool touches the workpiece ({c.contact.normal_force_n:.1f} N): "
                "move away from the work first",
            )
        self.readings.append(c.raw.copy())
        if len(self.readings) * MAIN_PERIOD_S < self.duration_s - 1e-9:
            return False
        c.sensor.calibrate(np.mean(self.readings, axis=0), c.T_act[:3, :3])
        c.calibrated = True
        c.adaptation.active = c.adaptive  # calibration activates the adaptation (paper, sec. 3)
        return True


@dataclass
class ForceTrack:
    """FTRACK: programmed velocities in position directions, the PI force law in force ones.

    ``until_signal``: input number that ends it (when on); ``until_s``: duration.
    Without a condition it runs until the cell's FTRACK time limit (E_TIMEOUT).
    """

    selection: Selection
    values: np.ndarray  # user units: mm/s, deg/s, N, Nm
    until_signal: int | None
    until_s: float | None
    timeout_s: float
    elapsed_s: float = 0.0
    started: bool = False
    samples: list[tuple[float, np.ndarray]] = field(default_factory=list)  # (t, measured) for the summary
    _previous_pose: np.ndarray | None = None
    _travel: list[float] = field(default_factory=lambda: [0.0] * 6)  # actual motion, tool frame, integrated
    _mask: np.ndarray = field(default_factory=lambda: np.zeros(6, dtype=bool))
    _position_step: list[float] = field(default_factory=lambda: [0.0] * 6)  # per 10 ms, m / rad

    def tick(self, c: Controller) -> bool:
        if not self.started:
            mask = self._mask = self.selection.force_mask
            c.force_law.start(self.selection, np.where(mask, self.values, 0.0))
            c.adaptation.reset()
            velocity = np.where(mask, 0.0, self.values) * np.array([MM] * 3 + [math.pi / 180.0] * 3)
            self._position_step = (velocity * MAIN_PERIOD_S).tolist()
            self._previous_pose = c.T_act
            self.started = True
        mask = self._mask
        measured = self.selection.measured(c.channels)
        # direction order on floats (one 6-vector per 10 ms: numpy calls cost more than the adds)
        moved = tool_frame_motion(self._previous_pose, c.T_act).tolist()
        travel = self._travel
        for i, k in enumerate(DIRECTION_COMPONENT):
            travel[i] += moved[k]
        self._previous_pose = c.T_act
        gains = c.adaptation.update(measured, self._travel, mask)
        if c.adaptation.active:
            c.force_law.set_gains(gains)
        if self.until_signal is not None and c.inputs.get(self.until_signal, False):
            return True
        if self.until_s is not None and self.elapsed_s >= self.until_s - 1e-9:
            return True
        if self.elapsed_s >= self.timeout_s:
            what = f"input {self.until_signal} never came on" if self.until_signal is not None else "no end condition"
            raise c.fault("E_TIMEOUT", f"FTRACK ran {self.timeout_s:g} s ({what}); the cell's limit is limits.ftrack_timeout")
        increment = c.force_law.step(c.channels).tolist()
        twist = [0.0] * 6
        for i, (k, p) in enumerate(zip(DIRECTION_COMPONENT, self._position_step)):
            twist[k] = p + increment[i]
        c.T_cmd = move_in_tool(c.T_cmd, twist)
        c.q_cmd = c.solve(c.T_cmd, fast=True, step=twist)
        self.samples.append((c.time_s, measured))
        self.elapsed_s += MAIN_PERIOD_S
        return False


@dataclass
class WaitSignal:
    """WAIT SIG n: hold until input n is on (or off), at most ``timeout_s``."""

    signal: int
    on: bool
    timeout_s: float
    elapsed_s: float = 0.0

    def tick(self, c: Controller) -> bool:
        if c.inputs.get(self.signal, False) == self.on:
            return True
        self.elapsed_s += MAIN_PERIOD_S
        if self.elapsed_s >= self.timeout_s:
            state = "on" if self.on else "off"
            raise c.fault("E_TIMEOUT", f"input {self.signal} did not turn {state} within {self.timeout_s:g} s")
        return False
