"""What the main CPU does every 10 ms while a statement executes.

Each motion is called once per main-CPU period with the controller, sets the commanded
set point (``controller.q_cmd``, and ``controller.T_cmd`` for Cartesian motions) and
returns True when it is finished. Faults are raised as RobotFault by the controller.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from rrl.control.force import DIRECTIONS, Selection
from rrl.control.settling import SettlingStatistics
from rrl.robot.pose import MM, PoseInterpolation, move_in_tool, tool_frame_motion
from rrl.sim.clock import MAIN_PERIOD_S
from rrl.sim.controller import Controller
from rrl.sim.trajectory import RAMP_S, Profile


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
        s = self.profile.s(self.t)
        self.place(c, s)
        return s >= 1.0

    def place(self, c: Controller, s: float) -> None:
        """The set point at path parameter ``s`` (0 = start, 1 = target)."""
        assert self.start_q is not None
        c.q_cmd = self.start_q + s * (self.target_q - self.start_q)
        c.T_cmd = c.arm.tcp(c.q_cmd, c.tool)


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
        s = self.profile.s(self.t)
        self.place(c, s)
        return s >= 1.0

    def place(self, c: Controller, s: float) -> None:
        """The set point at path parameter ``s`` (0 = start, 1 = target)."""
        assert self._path is not None
        c.T_cmd = self._path(s)
        c.q_cmd = c.solve(c.T_cmd, fast=True)


_FORCE_TESTS: dict[str, Callable[[float, float], bool]] = {
    ">": operator.gt,
    "<": operator.lt,
    ">=": operator.ge,
    "<=": operator.le,
}


@dataclass(frozen=True)
class ForceCondition:
    """UNTIL FORCE d op v: ``direction`` 0..5 (x y z roll pitch yaw of the tool frame),
    ``op`` one of > < >= <=, ``threshold`` in N or Nm; it holds when
    ``Controller.force_reading(direction) op threshold``."""

    direction: int
    op: str
    threshold: float

    def holds(self, reading: float) -> bool:
        return _FORCE_TESTS[self.op](reading, self.threshold)


def _stop_travel(t_s: float) -> float:
    """Path travel, per unit of path rate, after ``t_s`` of a stop: the speed falls from
    its value at the stop to rest as the trajectory's sin^2 ramp does (cos^2 over
    RAMP_S): integral of cos^2(pi t / (2 RAMP_S)); RAMP_S / 2 at rest."""
    t = min(max(t_s, 0.0), RAMP_S)
    return t / 2.0 + RAMP_S / (2.0 * math.pi) * math.sin(math.pi * t / RAMP_S)


@dataclass
class GuardedMove:
    """MOVE, MOVES, APPRO or DEPART with UNTIL FORCE: the motion, its condition tested
    every 10 ms on the period's sensor sample before the set point is computed.

    When it holds, the motion stops: the path's speed falls from that of the last set
    point to rest along the trajectory generator's own end ramp (sin^2 over RAMP_S,
    0.25 s): the travel is v RAMP_S / 2 and the deceleration at most pi v / (2 RAMP_S),
    the deceleration a move that cruises at v has at its end, so no joint exceeds what
    the move itself asked of it. A condition that holds in the motion's own end ramp
    lets the motion finish: it comes to rest sooner so. The robot then holds the last
    set point. ``held_s`` and ``reading``: when the condition held and the reading then
    (None: the motion ended first).
    """

    motion: JointMove | LinearMove
    condition: ForceCondition
    held_s: float | None = None
    reading: float | None = None
    _stop: tuple[float, float] | None = None  # path parameter and its rate when stopping began
    _stop_s: float = 0.0  # time since then

    @property
    def cut_short(self) -> bool:
        """The condition stopped the motion: it held before the motion's end ramp, or
        before it set off (False: the motion ended first, or in its end ramp, at its end)."""
        return self.held_s is not None and (self._stop is not None or self.motion.profile is None)

    def tick(self, c: Controller) -> bool:
        m = self.motion
        if self.held_s is None:
            reading = c.force_reading(self.condition.direction)
            if self.condition.holds(reading):
                self.held_s, self.reading = c.time_s, reading
                p = m.profile
                if p is None:
                    return True  # it holds before the motion sets off: the robot stays
                if m.t < p.duration_s - p.ramp_s:
                    self._stop = (p.s(m.t), p.sdot(m.t))
        if self._stop is None:
            return m.tick(c)
        s0, rate = self._stop
        self._stop_s += MAIN_PERIOD_S
        m.place(c, min(1.0, s0 + rate * _stop_travel(self._stop_s)))
        return self._stop_s >= RAMP_S - 1e-9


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
        c.calibrate_sensor(np.mean(self.readings, axis=0))
        return True


_RAMP_PERIODS = round(RAMP_S / MAIN_PERIOD_S)  # an FTRACK's speed ramp in whole 10 ms periods


def _ramp_travel(t_s: float) -> float:
    """Integral of the sin^2 speed ramp of the trajectory generator from 0 to ``t_s``
    (in seconds at full speed): the distance, per unit speed, covered while ramping."""
    t = min(max(t_s, 0.0), RAMP_S)
    return t / 2.0 - RAMP_S / (2.0 * math.pi) * math.sin(math.pi * t / RAMP_S)


@dataclass
class ForceTrack:
    """FTRACK: programmed velocities in position directions, the PI force law in force ones.

    ``until_signal``: input number that ends it (when on); ``until_s``: duration;
    ``until_force``: a force condition (UNTIL FORCE, tested on each period's sample;
    ``force_held_s`` and ``force_reading`` say when it held and the reading then). An
    FTRACK without a condition, or waiting for a signal or a force, gives up after
    ``timeout_s`` (E_TIMEOUT); one with a duration is bounded by the program's run time
    only.

    The position directions' speeds ramp up over the trajectory generator's sin^2 ramp
    (RAMP_S, as a MOVES starts) and, once the end condition holds, down again the same
    way while the force loop goes on: the FTRACK ends when they are at rest. A pure
    press (no programmed speed) ends at its condition.

    Contact is held while the force law senses it in a translational force direction (a
    measured force above its contact threshold) with the whole tool face over the part
    (Workpiece.face_over_part: overhanging an end, the pressure cannot be centred on the
    TCP and the torque loops tilt the tool over the edge without end). Having held it,
    an FTRACK that does not for ``contact_lost_s`` stops with E_CONTACT_LOST, naming
    where the tool left the work.
    """

    selection: Selection
    values: np.ndarray  # user units: mm/s, deg/s, N, Nm
    until_signal: int | None
    until_s: float | None
    timeout_s: float
    contact_lost_s: float = math.inf
    elapsed_s: float = 0.0
    started: bool = False
    stats: SettlingStatistics | None = None  # the forces measured, for the summary
    contact_losses: int = 0  # true contact lost after the first contact (the summary)
    _in_contact: bool = False
    _held: bool = False  # contact held since the start (see the docstring)
    _free_s: float = 0.0  # time since contact was last held
    _lost_by_force: bool = True  # the force went (else the face overhung the part)
    _last_contact_pose: np.ndarray | None = None
    _ramp_periods: int = 0  # position on the speed ramp: 0 at rest .. _RAMP_PERIODS at full speed
    _stopping: bool = False
    _previous_pose: np.ndarray = field(default_factory=lambda: np.eye(4))  # set at the start
    _travel: list[float] = field(default_factory=lambda: [0.0] * 6)  # actual motion, tool frame, integrated
    _mask: np.ndarray = field(default_factory=lambda: np.zeros(6, dtype=bool))
    _force_index: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    _translational: list[int] = field(default_factory=list)
    _velocity: list[float] = field(default_factory=lambda: [0.0] * 6)  # programmed, m/s / rad/s
    _moves: bool = False
    until_force: ForceCondition | None = None
    force_held_s: float | None = None
    force_reading: float | None = None

    def tick(self, c: Controller) -> bool:
        if not self.started:
            mask = self._mask = self.selection.force_mask
            c.force_law.start(self.selection, np.where(mask, self.values, 0.0))
            c.adaptation.reset()
            velocity = np.where(mask, 0.0, self.values) * np.array([MM] * 3 + [math.pi / 180.0] * 3)
            self._velocity = velocity.tolist()
            self._moves = bool(np.any(velocity != 0.0))
            self._force_index = np.flatnonzero(mask)
            self._translational = [i for i in range(3) if mask[i]]
            self.stats = SettlingStatistics(self.values[self._force_index])
            self._previous_pose = c.T_act
            self.started = True
        mask = self._mask
        measured = self.selection.measured(c.channels)
        # direction order on floats (one 6-vector per 10 ms: numpy calls cost more than the adds)
        moved = tool_frame_motion(self._previous_pose, c.T_act).tolist()
        travel = self._travel
        for i, k in enumerate(c.direction_components):  # the active tool's names
            travel[i] += moved[k]
        self._previous_pose = c.T_act
        gains = c.adaptation.update(measured, self._travel, mask)
        if c.adaptation.active:
            c.force_law.set_gains(gains)
        if not self._stopping and self._end_condition(c):
            if not self._moves or self._ramp_periods == 0:
                return True
            self._stopping = True
        if self.until_s is None and self.elapsed_s >= self.timeout_s:
            what = f"input {self.until_signal} never came on" if self.until_signal is not None else "no end condition"
            if self.until_force is not None:
                f = self.until_force
                what = f"FORCE {DIRECTIONS[f.direction].upper()} {f.op} {f.threshold:g} never held"
            raise c.fault(
                "E_TIMEOUT", f"FTRACK ran {self.timeout_s:g} s ({what}); the cell's limit is limits.ftrack_timeout"
            )
        increment = c.force_law.step(c.channels).tolist()
        self._watch_contact(c)
        scale = self._advance_ramp()
        twist = [0.0] * 6
        for i, (k, v) in enumerate(zip(c.direction_components, self._velocity, strict=True)):
            twist[k] = v * scale + increment[i]
        c.T_cmd = move_in_tool(c.T_cmd, twist)
        c.q_cmd = c.solve(c.T_cmd, fast=True, step=twist)
        assert self.stats is not None
        self.stats.add(c.time_s, measured[self._force_index])
        self.elapsed_s += MAIN_PERIOD_S
        return self._stopping and self._ramp_periods == 0

    def _end_condition(self, c: Controller) -> bool:
        if self.until_signal is not None and c.inputs.get(self.until_signal, False):
            return True
        if self.until_force is not None:
            reading = c.force_reading(self.until_force.direction)
            if self.until_force.holds(reading):
                self.force_held_s, self.force_reading = c.time_s, reading
                return True
        return self.until_s is not None and self.elapsed_s >= self.until_s - 1e-9

    def _advance_ramp(self) -> float:
        """Seconds at full speed that this 10 ms period's motion in the position
        directions amounts to (MAIN_PERIOD_S at cruise, less on the ramps)."""
        if not self._moves:
            return 0.0
        k = self._ramp_periods
        if self._stopping:
            self._ramp_periods = max(0, k - 1)
        elif k >= _RAMP_PERIODS:
            return MAIN_PERIOD_S
        else:
            self._ramp_periods = k + 1
        return abs(_ramp_travel(self._ramp_periods * MAIN_PERIOD_S) - _ramp_travel(k * MAIN_PERIOD_S))

    def _watch_contact(self, c: Controller) -> None:
        """The summary's count of true contact losses, and E_CONTACT_LOST on the force
        law's sensed contact."""
        touching = c.contact.in_contact
        if self._in_contact and not touching:
            self.contact_losses += 1
        self._in_contact = touching
        if not self._translational:
            return  # a torque cannot tell free space from contact
        free = c.force_law.free_space
        sensed = not all(free[i] for i in self._translational)
        if sensed and c.contact.face_over_part:  # the contact at T_act looked at the face's points
            self._held = True
            self._free_s = 0.0
            self._last_contact_pose = c.T_act
            return
        if not self._held:
            return  # still approaching
        if self._free_s == 0.0:
            self._lost_by_force = not sensed
        self._free_s += MAIN_PERIOD_S
        if self._free_s >= self.contact_lost_s - 1e-9:
            raise c.fault("E_CONTACT_LOST", self._lost_message(c))

    def _lost_message(self, c: Controller) -> str:
        pose = self._last_contact_pose if self._last_contact_pose is not None else c.T_act
        where = " ".join(f"{round(v / MM, 1) + 0.0:.1f}" for v in pose[:3, 3])
        at = f"at [{where}] mm (workpiece x {c.workpiece.along_x_mm(pose):.1f} mm)"
        within = f"{self.contact_lost_s:g} s (limits.contact_lost_time)"
        if self._lost_by_force:
            return (
                f"contact lost {at}: no force above the contact threshold "
                f"({c.force_law.contact_threshold_n:g} N) for {within}"
            )
        return f"the tool ran off the part {at}: its face overhung the part's end or side for {within}"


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
