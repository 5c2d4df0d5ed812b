"""The virtual RIKO 106 controller: main CPU, axis computer and the continuous plant.

Every 0.4 ms base tick belongs to one of three things:

- the **main CPU** (every 25 ticks = 10 ms): samples the force sensor, runs the motion
  in progress (trajectory generation or the force loop), inverse kinematics, checks,
  and hands a joint set point to the axis computer through the shared RAM;
- the **axis computer** (every 4 ticks = 1.6 ms): interpolates the main CPU's set points
  and closes the digital position loop with velocity feed-forward;
- the **plant** in between: motors, gears and the analog velocity loops, stepped exactly
  (rrl.control.servo) from event to event with the contact's joint torques held; the
  contact is evaluated at every main tick at the actual pose, and the sensor's analog
  filter integrates the wrench exactly as a piecewise-linear signal between ticks
  (``controller.fine_contact = true`` evaluates both on every plant step instead).

The set point computed at main tick m is interpolated from m+1 to m+2: together with
the sensor sample this is the paper's 0.02 s delay in the force feedback loop.

Motions (rrl.sim.motions) are objects the main CPU calls every 10 ms; the interpreter
runs one at a time with :meth:`Controller.run`.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple, Protocol, Self

import numpy as np

from rrl.cell import Cell
from rrl.control.adapt import AdaptationSettings, StiffnessAdaptation
from rrl.control.design import design_force_loop
from rrl.control.force import HybridForceLaw, Selection
from rrl.control.servo import JointServos, paper_joint3
from rrl.errors import RobotFault
from rrl.robot.kinematics import Arm, IKResult
from rrl.robot.pose import MM, matrix_to_pose, matrix_to_rpy_many, pose_to_matrix, tool_frame_motion
from rrl.sim.frame import FrameStepper
from rrl.sim.clock import AXIS_TICKS, MAIN_PERIOD_S, MAIN_TICKS, TICK_S
from rrl.world.workpiece import Contact
from rrl.sim.world import build_sensor, build_workpiece, rotational_stiffness_per_n_per_m, tool_face

LOG_COLUMNS: tuple[str, ...] = (
    "t", "line",
    "x", "y", "z", "roll", "pitch", "yaw",
    "q1", "q2", "q3", "q4", "q5", "q6",
    "fx", "fy", "fz", "mx", "my", "mz",
    "f_contact", "contact",
    "kf_x", "kf_y", "kf_z", "kf_roll", "kf_pitch", "kf_yaw",
)  # fmt: skip

IK_FAULT = {"unreachable": "E_UNREACHABLE", "joint_limit": "E_JOINT_LIMIT", "singular": "E_SINGULAR"}

# The contact threshold is at least this many rms of the measured force's noise.
CONTACT_NOISE_SIGMAS = 5.0

# Gains are logged in the user's units: mm/N for translations, deg/Nm for rotations.
_GAIN_TO_USER = np.array([1e3, 1e3, 1e3, math.degrees(1.0), math.degrees(1.0), math.degrees(1.0)])


class Motion(Protocol):
    """What the main CPU runs every 10 ms until it reports that it is done."""

    def tick(self, controller: "Controller") -> bool: ...


class _FastSolve(NamedTuple):
    """The last fast IK solve, to seed the next (Controller.solve)."""

    q: np.ndarray
    target: np.ndarray
    tool: np.ndarray
    jacobian_inverse: np.ndarray


class StopRequested(Exception):
    """A user stop (Ctrl-C in the teach session): the robot holds where it is."""


def _skew(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


class LogStore:
    """The 10 ms log in bounded memory (docs/controller.md, "Output").

    Every main-CPU sample is kept, as a tuple of references (cheap in the 10 ms loop),
    until ``CHUNK_ROWS`` of them are packed into one float array of ``width`` columns.
    The store holds at most ``max_rows`` rows: when packing would pass that, it keeps
    every second row it has and from then on logs every second sample, so a run of any
    length is logged from its start to its end at 10 ms x 2^k, with at most ``max_rows``
    rows (``interval`` says the present k)."""

    MAX_ROWS = 65_536  # 655.36 s at 10 ms: the default limits.run_time (600 s) whole
    CHUNK_ROWS = 1_024

    def __init__(self, n_channels: int, max_rows: int | None = None, chunk_rows: int | None = None) -> None:
        self.n_channels = n_channels
        self.width = 2 + 12 + 6 + n_channels + 2 + 6  # tick line | R p | q | channels | f contact | gains
        self.max_rows = self.MAX_ROWS if max_rows is None else max_rows
        self.chunk_rows = min(self.CHUNK_ROWS if chunk_rows is None else chunk_rows, self.max_rows // 2)
        self.clear()

    def clear(self) -> None:
        self._packed: list[np.ndarray] = []
        self._packed_rows = 0
        self._pending: list[tuple] = []
        self.stride = 1  # samples per logged row
        self._sample = 0  # samples offered since the start

    @property
    def interval(self) -> int:
        """Main-CPU periods between two logged rows."""
        return self.stride

    def __len__(self) -> int:
        return self._packed_rows + len(self._pending)

    def append(self, row: tuple) -> None:
        sample = self._sample
        self._sample = sample + 1
        if sample % self.stride:
            return
        pending = self._pending
        pending.append(row)
        if len(pending) >= self.chunk_rows:
            self._pack()

    def _pack(self) -> None:
        if not self._pending:
            return
        self._packed.append(self._rows_to_array(self._pending))
        self._packed_rows += len(self._pending)
        self._pending = []
        while self._packed_rows > self.max_rows:
            # keep every second row: samples 0, 2s, 4s, ... of the present stride s
            everything = np.concatenate(self._packed)[:: 2]
            self._packed = [everything]
            self._packed_rows = len(everything)
            self.stride *= 2

    def _rows_to_array(self, rows: list[tuple]) -> np.ndarray:
        ticks, lines, poses, qs, channels, f_contact, contact, gains = zip(*rows)
        out = np.empty((len(rows), self.width))
        T = np.array(poses)
        out[:, 0] = ticks
        out[:, 1] = lines
        out[:, 2:11] = T[:, :3, :3].reshape(len(rows), 9)
        out[:, 11:14] = T[:, :3, 3]
        out[:, 14:20] = np.array(qs)
        c = 20 + self.n_channels
        out[:, 20:c] = np.array(channels)
        out[:, c] = f_contact
        out[:, c + 1] = contact
        out[:, c + 2 :] = np.array(gains)
        return out

    def array(self) -> np.ndarray:
        """Every kept row, packed (n_rows, width)."""
        blocks = list(self._packed)
        if self._pending:
            blocks.append(self._rows_to_array(self._pending))
        return np.concatenate(blocks) if blocks else np.zeros((0, self.width))


class Controller:
    """One virtual RIKO 106 in one cell. Internal units SI; see docs/design.md."""

    def __init__(self, cell: Cell, arm: Arm | None = None) -> None:
        self.cell = cell
        self.arm = arm if arm is not None else Arm()
        self.rng = np.random.default_rng(cell.seed)
        self.servos = JointServos(
            paper_joint3(coulomb_friction=cell.joints.coulomb_friction_nm, backlash=math.radians(cell.joints.backlash_deg)),
            n_joints=6, tick_s=TICK_S, max_ticks=MAIN_TICKS,
        )  # fmt: skip
        self.tick = 0
        q_home = np.radians(np.asarray(cell.home_deg, dtype=float))
        self.home_q = q_home
        self.servos.reset(q_home)
        self._frames = FrameStepper(self.servos)
        # largest joint step per 10 ms set point (rad), with room for rounding
        self._joint_speed_limits = (self.arm.limits.velocity_rad_s * MAIN_PERIOD_S * (1.0 + 1e-9)).tolist()
        self.q_cmd = q_home.copy()
        # Set points in the shared RAM: q_{m-2}, q_{m-1}, q_m after main tick m.
        self._setpoints = [q_home.copy(), q_home.copy(), q_home.copy()]
        self._previous_setpoint = q_home.tolist()  # q_m as floats, for the speed check
        self._last_step: _FastSolve | None = None
        self._axis_q = q_home.copy()
        self.servos.command(q_home, np.zeros(6))

        self.tool_number = 1
        self.tool = pose_to_matrix(cell.tools[1].pose)
        self.T_cmd = self.arm.tcp(q_home, self.tool)
        self.locations: dict[str, np.ndarray] = {k: pose_to_matrix(v) for k, v in cell.locations.items()}
        self.max_speed_mm_s = 250.0
        self.max_speed_deg_s = 45.0
        self.speed_percent = 100.0

        self.sensor = build_sensor(cell, cell.tools[1], self.rng)
        self.workpiece = build_workpiece(cell, cell.tools[1])
        self.calibrated = False
        self.selection: Selection | None = None
        loop_gain, k_design = self._design()
        # Contact is sensed where the force rises clear of the sensor's noise: a threshold
        # inside the noise would let noise end the free-space speed limit before contact.
        threshold = max(cell.force.contact_threshold_n, CONTACT_NOISE_SIGMAS * self._force_noise()[0])
        self.force_law = HybridForceLaw(
            loop_gain / k_design, cell.force.pi_zero, self._speed_limits(), MAIN_PERIOD_S,
            threshold, cell.force.contact_speed_limit_mm_s * MM,
        )
        self.adaptive = cell.force.adaptive
        self.adaptation = StiffnessAdaptation(
            loop_gain, k_design, self._force_noise(), np.array([1e-6] * 3 + [1e-5] * 3),
            MAIN_PERIOD_S, cell.sensor.filter_pole_rad_s, AdaptationSettings(forgetting=cell.force.forgetting),
        )  # fmt: skip

        self.inputs: dict[int, bool] = {}
        self.outputs: dict[int, bool] = {}
        self._fired: set[int] = set()  # cell input events already applied
        self.line = 0  # physical source line of the executing statement (for the log)
        self.log_rows = LogStore(len(cell.sensor.channels))
        self.stop_requested = False

        # Pose and Jacobian at the last main tick: the plant linearises the TCP around them.
        self.fine_contact = cell.controller.fine_contact
        self._q_ref = q_home.copy()
        self._T_ref, self._J_ref = self.arm.tcp_and_jacobian(q_home, self.tool)
        self.T_act = self._T_ref
        self.contact = self.workpiece.contact(self._T_ref)
        self._tau = self._joint_torque(self.contact, self._T_ref[:3, :3], self._J_ref)
        self._fine_tau = self._tau  # held over each fine plant step (fine_contact)
        self.sensor.reset(self.contact.wrench, self._T_ref[:3, :3])
        self.channels = np.zeros(self.sensor.n_channels)  # calibrated readings, N / Nm
        self.raw = self.sensor.sample()
        self._force_limit_n = max(cell.force.max_contact_force_n, self.contact.normal_force_n)
        self._saturated_at_start = self.sensor.saturated(self.raw) is not None

    # ------------------------------------------------------------ set-up

    def _design(self) -> tuple[float, np.ndarray]:
        """The root-locus design at the design stiffness: the dimensionless loop gain
        K_0 = K_f k, and the design stiffness of each direction (N/m, Nm/rad). The
        default gains are K_0 / k; the adaptation keeps K_f k_hat = K_0."""
        f = self.cell.force
        design = design_force_loop(f.design_stiffness_n_per_mm, f.damping, pi_zero=f.pi_zero)
        k_lin = f.design_stiffness_n_per_mm * 1e3  # N/m
        k_rot = rotational_stiffness_per_n_per_m(tool_face(self.cell.tools[1])) * k_lin  # Nm/rad
        return design.design_loop_gain, np.array([k_lin] * 3 + [k_rot] * 3)

    def _force_noise(self) -> np.ndarray:
        """rms of one sensor sample per direction: noise and quantisation (N, Nm)."""
        s = self.cell.sensor
        force = math.sqrt(s.noise_n**2 + s.resolution_n**2 / 12.0)
        torque = math.sqrt(s.noise_nm**2 + s.resolution_nm**2 / 12.0)
        return np.array([force] * 3 + [torque] * 3)

    def _speed_limits(self) -> np.ndarray:
        f = self.cell.force
        return np.array([f.speed_limit_mm_s * MM] * 3 + [math.radians(f.speed_limit_rot_deg_s)] * 3)

    # ------------------------------------------------------------ time

    @property
    def time_s(self) -> float:
        return self.tick * TICK_S

    def fault(self, code: str, message: str) -> RobotFault:
        return RobotFault(code, message, time_s=self.time_s)

    def run(self, motion: Motion) -> None:
        """Run ``motion`` to its end, 10 ms at a time; faults propagate as RobotFault."""
        limit_ticks = round(self.cell.limits.run_time_s / TICK_S)
        while True:
            if self.stop_requested:
                self.stop_requested = False
                raise StopRequested()
            # Checked before every period, not only while a motion is unfinished: many
            # short statements use up robot time as surely as one long one.
            if self.tick >= limit_ticks:
                raise self.fault("E_TIMEOUT", f"the program ran past the cell's time limit of {self.cell.limits.run_time_s:g} s")
            self._advance_plant_to_next_main_tick()
            self._main_cpu_begin()
            done = motion.tick(self)
            self._main_cpu_end()
            if done:
                return

    # ------------------------------------------------------------ plant and axis computer

    def _advance_plant_to_next_main_tick(self) -> None:
        target = self.tick + MAIN_TICKS - self.tick % MAIN_TICKS
        if not self.fine_contact and self.servos.is_linear and self.tick % MAIN_TICKS == 0:
            self._axis_q = self._frames.advance(self.tick, self._setpoints[0], self._setpoints[1], self._tau)
            self.tick = target
            return
        fine = self.fine_contact
        while self.tick < target:
            if self.tick % AXIS_TICKS == 0:
                self._axis_computer()
            nxt = min(self.tick + AXIS_TICKS - self.tick % AXIS_TICKS, target)
            if fine:
                self._fine_plant(nxt - self.tick)
            else:
                self.servos.advance(nxt - self.tick, self._tau)  # held over the period
            self.tick = nxt

    def _axis_computer(self) -> None:
        """Linear interpolation q_{m-2} -> q_{m-1} over the 10 ms after main tick m, with
        the interpolated velocity as feed-forward."""
        phase = (self.tick % MAIN_TICKS) / MAIN_TICKS
        q_a, q_b = self._setpoints[0], self._setpoints[1]
        qdot = (q_b - q_a) / MAIN_PERIOD_S
        self._axis_q = q_a + phase * (q_b - q_a)
        self.servos.command(self._axis_q, qdot)

    def _joint_torque(self, contact: Contact, R: np.ndarray, J: np.ndarray) -> np.ndarray:
        """Joint torques of the work pushing back on the tool: J^T of minus what the tool
        exerts, turned from the tool frame into base axes."""
        if not contact.in_contact:
            return np.zeros(6)
        # plain floats: R w for force and torque, then J^T, are 54 multiply-adds but six
        # numpy calls
        fx, fy, fz, mx, my, mz = contact.wrench.tolist()
        rows = R.tolist()
        v = [-(a * fx + b * fy + c * fz) for a, b, c in rows]
        v += [-(a * mx + b * my + c * mz) for a, b, c in rows]
        v0, v1, v2, v3, v4, v5 = v
        J0, J1, J2, J3, J4, J5 = J.tolist()
        return np.array(
            [J0[j] * v0 + J1[j] * v1 + J2[j] * v2 + J3[j] * v3 + J4[j] * v4 + J5[j] * v5 for j in range(6)]
        )

    def _fine_plant(self, ticks: int) -> None:
        """``controller.fine_contact``: contact and sensor filter on every plant step.

        The joint torques of the contact at the start of the step are held over it (the
        stiff servo barely yields to them within 1.6 ms); the contact is evaluated again
        at the end, at the TCP pose from the Jacobian at the last main tick (the arm
        moves well under a millimetre in 10 ms at force-control speeds), and the sensor's
        filter is integrated exactly for the wrench running linearly from the start to
        the end of the step. The default evaluates the contact once per 10 ms instead
        (see :meth:`_sense_contact`); this mode, the more exact one, checks that choice."""
        self.servos.advance(ticks, self._fine_tau)
        twist = self._J_ref @ (self.servos.q - self._q_ref)
        T = self._T_ref.copy()
        T[:3, 3] += twist[:3]
        T[:3, :3] = (np.eye(3) + _skew(twist[3:])) @ self._T_ref[:3, :3]
        contact = self.workpiece.contact(T)
        self.sensor.advance_ramp_to(ticks * TICK_S, contact.wrench, T[:3, :3])
        self._fine_tau = self._joint_torque(contact, T[:3, :3], self._J_ref)
        self.contact = contact

    def _sense_contact(self, T: np.ndarray, J: np.ndarray) -> None:
        """At a main tick: the contact at the actual pose, the joint torques it causes
        over the next 10 ms (held: the stiff servo barely yields to them within one
        period), and the sensor's analog filter integrated exactly over the last 10 ms
        for a wrench that ran linearly from the previous tick's value to this one."""
        contact = self.workpiece.contact(T)
        if not self.fine_contact:
            # from the input of the last tick (self.contact at self._T_ref), kept by the sensor
            self.sensor.advance_ramp_to(MAIN_PERIOD_S, contact.wrench, T[:3, :3])
            self._tau = self._joint_torque(contact, T[:3, :3], J)
        else:
            # the fine plant's next step starts from the contact at the actual pose
            self._fine_tau = self._joint_torque(contact, T[:3, :3], J)
        self.contact = contact

    # ------------------------------------------------------------ main CPU

    def _main_cpu_begin(self) -> None:
        q = self.servos.q  # a new array
        # math.isfinite on six floats: np.all(np.isfinite()) costs several numpy calls
        if not all(map(math.isfinite, q.tolist())):
            raise self.fault("E_DIVERGED", "the simulation diverged (joint state not finite)")
        T, J = self.arm.tcp_and_jacobian(q, self.tool)
        self._sense_contact(T, J)
        self._q_ref = q
        self._T_ref, self._J_ref = T, J
        self.T_act = T
        raw = self.sensor.sample()
        self.raw = raw
        channel = self.sensor.saturated(raw)
        if channel is None:
            self._saturated_at_start = False
        elif not self._saturated_at_start:
            name = self.cell.sensor.channels[channel]
            raise self.fault(
                "E_FORCE_LIMIT",
                f"force sensor channel {channel + 1} ({name}) at the end of its range ({raw[channel]:.1f})",
            )
        R = self._T_ref[:3, :3]
        self.channels = self.sensor.compensated(raw, R, MAIN_PERIOD_S) if self.calibrated else raw.copy()
        force = self.contact.normal_force_n
        # A robot that starts beyond the force limit (the teach session's restart after
        # the fault) may move back: the limit follows the force down, never up, and
        # allows 1 % of the maximum for the servo settling as it starts.
        maximum = self.cell.force.max_contact_force_n
        self._force_limit_n = max(maximum, min(self._force_limit_n, force))
        recovering = self._force_limit_n > maximum
        if force > self._force_limit_n + (0.01 * maximum if recovering else 0.0):
            raise self.fault(
                "E_FORCE_LIMIT",
                f"contact force {self.contact.normal_force_n:.1f} N exceeds the cell's maximum "
                f"{self.cell.force.max_contact_force_n:g} N",
            )
        self._update_inputs()

    def _main_cpu_end(self) -> None:
        q_new = self.q_cmd
        q_list = q_new.tolist()
        if not all(map(math.isfinite, q_list)):
            raise self.fault("E_DIVERGED", "the commanded joint set point is not finite")
        if not self.arm.within_limits(q_new):
            j, value, limit = self.arm.limit_violation(q_new)  # type: ignore[misc]
            raise self.fault(
                "E_JOINT_LIMIT",
                f"joint {j + 1} would reach {math.degrees(value):.1f} deg, its limit is {math.degrees(limit):.1f} deg",
            )
        # A joint move at 100 % runs its slowest joint exactly at the limit: allow rounding.
        for j, (a, b, vmax) in enumerate(zip(q_list, self._previous_setpoint, self._joint_speed_limits)):
            if abs(a - b) > vmax:
                speed, limit = abs(a - b) / MAIN_PERIOD_S, self.arm.limits.velocity_rad_s[j]
                raise self.fault(
                    "E_SPEED_LIMIT",
                    f"joint {j + 1} would move at {math.degrees(speed):.0f} deg/s, "
                    f"its limit is {math.degrees(limit):.0f} deg/s",
                )
        # Servo lag: the TCP's distance from the set point the axis computer follows now
        # (the 20 ms pipeline to that set point is not lag).
        lag = self._J_ref[:3] @ (self._axis_q - self._q_ref)
        lag_mm = math.sqrt(lag.dot(lag)) / MM  # np.linalg.norm's own sum, without its overhead
        if lag_mm > self.cell.controller.max_tracking_error_mm:
            raise self.fault(
                "E_SPEED_LIMIT",
                f"the robot lags {lag_mm:.1f} mm behind its set point "
                f"(cell limit controller.max_tracking_error = {self.cell.controller.max_tracking_error_mm:g} mm)",
            )
        self._setpoints = [self._setpoints[1], self._setpoints[2], q_new.copy()]
        self._previous_setpoint = q_list
        self._log()

    def restarted(self, cell: Cell | None = None) -> Self:
        """The same robot after a controlled stop: a new controller of this class, in
        ``cell`` (default: this one's), holding the present joint angles at rest.
        Locations, tool, speeds, force selection and signal states carry over; the robot
        clock, the sensor calibration, the force loop and the log start afresh; HOME
        stays the cell's home."""
        cell = self.cell if cell is None else cell
        here = tuple(float(v) for v in np.degrees(self.servos.q))
        new = type(self)(dataclasses.replace(cell, home_deg=here), self.arm)
        new.cell = cell
        new.home_q = np.radians(np.asarray(cell.home_deg, dtype=float))
        new.locations = {name: pose.copy() for name, pose in self.locations.items()}
        new.set_tool(self.tool_number, self.tool.copy())
        new.max_speed_mm_s = self.max_speed_mm_s
        new.max_speed_deg_s = self.max_speed_deg_s
        new.speed_percent = self.speed_percent
        new.selection = self.selection
        new.outputs = dict(self.outputs)
        new.inputs = dict(self.inputs)
        return new

    def rearm_inputs(self) -> None:
        """All inputs off and every cell input event pending again, as at the start of
        a run (the teach session's RUN on a controller that has run before)."""
        self.inputs.clear()
        self._fired.clear()

    def _update_inputs(self) -> None:
        for i, event in enumerate(self.cell.inputs):
            if i in self._fired:
                continue
            if event.at_time_s is not None:
                due = self.time_s >= event.at_time_s - 1e-9
            else:
                due = self.workpiece.along_x_mm(self.T_act) >= event.workpiece_x_mm  # type: ignore[operator]
            if due:
                self.inputs[event.signal] = event.on
                self._fired.add(i)

    def _log(self) -> None:
        # Raw state only: poses, units and the wrench layout are converted once, for all
        # rows together, in log_arrays (keeps the 10 ms loop short).
        self.log_rows.append(
            (self.tick, self.line, self.T_act, self._q_ref, self.channels,
             self.contact.normal_force_n, self.contact.in_contact, self.force_law.gains_in_use())
        )  # fmt: skip

    # ------------------------------------------------------------ helpers for motions

    def solve(
        self, target: np.ndarray, *, near: np.ndarray | None = None, fast: bool = False, step: list[float] | None = None
    ) -> np.ndarray:
        """Joint angles for the TCP pose ``target``, or the matching fault.

        ``fast``: the next 10 ms set point of a motion (``Arm.ik_step``). When the last
        set point came from such a solve (same tool), the seed is that solution moved by
        its J^-1 times the motion from its target to this one: Newton then starts next
        to the answer and mostly needs one pose evaluation instead of two. Should the
        predicted seed fail, the step is solved again from the plain one, so the
        prediction changes speed, never whether a pose is reached. ``step``: that motion
        ([dp m, dtheta rad] in the last target's tool frame) when the caller made the
        target from it (the force loop), else it is worked out."""
        if not fast:
            result: IKResult = self.arm.ik(target, self.tool, self.q_cmd if near is None else near)
        else:
            seed = self.q_cmd if near is None else near
            predicted: IKResult | None = None
            last = self._last_step
            if near is None and last is not None and last.q is self.q_cmd and last.tool is self.tool:
                twist = tool_frame_motion(last.target, target) if step is None else step
                predicted = self.arm.ik_step(target, self.tool, seed + np.dot(last.jacobian_inverse, twist))
            result = predicted if predicted is not None and predicted.ok else self.arm.ik_step(target, self.tool, seed)
            q, J_inv = result.q, result.jacobian_inverse
            self._last_step = None
            if result.ok and q is not None and J_inv is not None:
                self._last_step = _FastSolve(q, target, self.tool, J_inv)
        if not result.ok or result.q is None:
            code = IK_FAULT.get(result.reason or "unreachable", "E_UNREACHABLE")
            where = "[" + " ".join(f"{round(v, 1) + 0.0:.1f}" for v in matrix_to_pose(target)) + "]"
            detail = getattr(result, "detail", "") or "no joint solution"
            what = {
                "E_UNREACHABLE": f"pose {where} is out of reach: {detail}",
                "E_JOINT_LIMIT": f"pose {where} is beyond a joint limit: {detail}",
                "E_SINGULAR": f"pose {where} is too close to a singularity: {detail}",
            }[code]
            raise self.fault(code, what)
        return result.q

    def set_tool(self, number: int, pose: np.ndarray) -> None:
        """TCP n: the commanded and the actual pose are now those of this tool frame (the
        actual one at the last main tick's joint angles, as the next tick would see it)."""
        self.tool_number = number
        self.tool = pose
        self.T_cmd = self.arm.tcp(self.q_cmd, self.tool)
        self._T_ref, self._J_ref = self.arm.tcp_and_jacobian(self._q_ref, self.tool)
        self.T_act = self._T_ref

    def log_arrays(self) -> dict[str, np.ndarray]:
        """The log: one array per LOG_COLUMNS name, one row per logged main-CPU sample
        (every 10 ms, or every 10 ms x ``log_rows.interval`` in a long run)."""
        rows = self.log_rows.array()
        n = len(rows)
        if n == 0:
            return {name: np.zeros(0) for name in LOG_COLUMNS}
        out: dict[str, np.ndarray] = {}
        out["t"] = rows[:, 0] * TICK_S
        out["line"] = rows[:, 1].copy()
        rpy = np.degrees(matrix_to_rpy_many(rows[:, 2:11].reshape(n, 3, 3)))
        for i, name in enumerate(("x", "y", "z")):
            out[name] = rows[:, 11 + i] / MM
        for i, name in enumerate(("roll", "pitch", "yaw")):
            out[name] = rpy[:, i]
        q = np.degrees(rows[:, 14:20])
        for j in range(6):
            out[f"q{j + 1}"] = q[:, j]
        c = 20 + self.log_rows.n_channels
        wrench = np.zeros((n, 6))
        wrench[:, list(self.sensor.channel_component)] = rows[:, 20:c]
        for i, name in enumerate(("fx", "fy", "fz", "mx", "my", "mz")):
            out[name] = wrench[:, i]
        out["f_contact"] = rows[:, c].copy()
        out["contact"] = rows[:, c + 1].copy()
        g = rows[:, c + 2 :] * _GAIN_TO_USER
        for i, name in enumerate(("kf_x", "kf_y", "kf_z", "kf_roll", "kf_pitch", "kf_yaw")):
            out[name] = g[:, i]
        return {name: out[name] for name in LOG_COLUMNS}
