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
runs one at a time with :meth:`Controller.run`, and they set the period's set point
(``q_cmd``, ``T_cmd``). What the program has set (tool, locations, speeds, FSEL,
signals) is a :class:`ProgramState`, the interpreter's to change. The cell's sensor,
workpiece and force loop are built by rrl.sim.world and rrl.sim.loop, the log is a
rrl.sim.log.LogStore. Everything else here is the controller's own: other modules read
it and act through its methods (:meth:`Controller.watch` for a per-period callback).
"""

from __future__ import annotations

import dataclasses
import math
import threading
from collections.abc import Callable
from typing import NamedTuple, NoReturn, Protocol

import numpy as np

from rrl.cell import Cell
from rrl.control.force import DIRECTIONS, Selection, direction_components
from rrl.control.servo import JointServos, paper_joint3
from rrl.errors import RobotFault
from rrl.robot.kinematics import Arm, IKResult
from rrl.robot.pose import MM, matrix_to_pose, pose_to_matrix, tool_frame_motion
from rrl.sim.clock import AXIS_TICKS, MAIN_PERIOD_S, MAIN_TICKS, TICK_S
from rrl.sim.frame import FrameStepper
from rrl.sim.log import LOG_COLUMNS, LogStore, log_arrays
from rrl.sim.loop import ForceLoop, build_force_loop, force_loop_for_tool
from rrl.sim.world import build_sensor, build_workpiece, physical_tool
from rrl.world.sensor import COMPONENTS
from rrl.world.workpiece import Contact

__all__ = [
    "LOG_COLUMNS",
    "Controller",
    "FastSolve",
    "LogStore",
    "Motion",
    "ProgramState",
    "StopRequested",
    "TickCallback",
]

IK_FAULT = {"unreachable": "E_UNREACHABLE", "joint_limit": "E_JOINT_LIMIT", "singular": "E_SINGULAR"}


class Motion(Protocol):
    """What the main CPU runs every 10 ms until it reports that it is done."""

    def tick(self, controller: Controller) -> bool: ...


class FastSolve(NamedTuple):
    """A fast IK solve of a 10 ms set point, kept to seed the next (Controller.solve)."""

    q: np.ndarray
    target: np.ndarray
    tool: np.ndarray
    jacobian_inverse: np.ndarray


class StopRequested(Exception):
    """A user stop (Ctrl-C in the teach session): the robot holds where it is."""


TickCallback = Callable[["Controller"], None]


@dataclasses.dataclass
class ProgramState:
    """What the program has set on the robot and a controlled stop keeps: the tool,
    the locations, the speeds, the force selection and the signals. The interpreter
    changes it as statements run; the controller reads it (and sets inputs from the
    cell's input events). Poses are 4x4 in metres."""

    tool_number: int
    tool: np.ndarray
    locations: dict[str, np.ndarray]
    max_speed_mm_s: float = 250.0  # MAXSP
    max_speed_deg_s: float = 45.0
    speed_percent: float = 100.0  # SPEED
    selection: Selection | None = None  # FSEL
    outputs: dict[int, bool] = dataclasses.field(default_factory=dict)
    inputs: dict[int, bool] = dataclasses.field(default_factory=dict)

    @classmethod
    def of_cell(cls, cell: Cell) -> ProgramState:
        """At the start of a run: tool 1 and the cell's locations, default speeds."""
        return cls(1, pose_to_matrix(cell.tools[1].pose), {k: pose_to_matrix(v) for k, v in cell.locations.items()})

    def copy(self) -> ProgramState:
        return dataclasses.replace(
            self,
            tool=self.tool.copy(),
            locations={name: pose.copy() for name, pose in self.locations.items()},
            outputs=dict(self.outputs),
            inputs=dict(self.inputs),
        )


_ARMS = threading.local()


def _thread_arm() -> Arm:
    """The packaged RIKO 106 for controllers made without an arm, one per thread: an Arm
    keeps no state between its calls but its scratch buffer (not thread safe), and
    loading the URDF costs milliseconds that every run of a sweep would pay again."""
    arm: Arm | None = getattr(_ARMS, "arm", None)
    if arm is None:
        arm = _ARMS.arm = Arm()
    return arm


def _skew(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


class Controller:
    """One virtual RIKO 106 in one cell. Internal units SI; see docs/design.md.

    ``program``: the program state to start with (default: that of a fresh run in
    ``cell``, :meth:`ProgramState.of_cell`); ``start_deg``: the joint angles (deg) the
    robot holds at rest at the start (default: the cell's home). The controller owns
    its fields: other modules read them and act through its methods."""

    def __init__(
        self,
        cell: Cell,
        arm: Arm | None = None,
        *,
        program: ProgramState | None = None,
        start_deg: tuple[float, ...] | None = None,
    ) -> None:
        self.cell = cell
        self.arm = arm if arm is not None else _thread_arm()
        self.rng = np.random.default_rng(cell.seed)
        joint = paper_joint3(
            coulomb_friction=cell.joints.coulomb_friction_nm, backlash=math.radians(cell.joints.backlash_deg)
        )
        self.servos = JointServos(joint, n_joints=6, tick_s=TICK_S, max_ticks=MAIN_TICKS)
        self.tick = 0
        self.home_q = np.radians(np.asarray(cell.home_deg, dtype=float))
        q_start = self.home_q if start_deg is None else np.radians(np.asarray(start_deg, dtype=float))
        self.servos.reset(q_start)
        self._frames = FrameStepper(self.servos)
        # largest joint step per 10 ms set point (rad), with room for rounding
        self._joint_speed_limits = (self.arm.limits.velocity_rad_s * MAIN_PERIOD_S * (1.0 + 1e-9)).tolist()
        self.q_cmd = q_start.copy()
        # Set points in the shared RAM: q_{m-2}, q_{m-1}, q_m after main tick m.
        self._setpoints = [q_start.copy(), q_start.copy(), q_start.copy()]
        self._previous_setpoint = q_start.tolist()  # q_m as floats, for the speed check
        # the last set point's fast solve (None after any other solve): read it, never set it
        self.last_fast_solve: FastSolve | None = None
        self._axis_q = q_start.copy()
        self.servos.command(q_start, np.zeros(6))

        # The sensor's load, the contact face and the direction names are those of the
        # active tool (rrl.sim.world.physical_tool): the cell's tool 1, or the program's
        # tool of a restarted controller (which may stand in contact); set_tool follows
        # TCP n. The start-up contact is evaluated at the active tool's TCP.
        self.program = ProgramState.of_cell(cell) if program is None else program
        self.T_cmd = self.arm.tcp(q_start, self.tool)

        self.physical_tool = physical_tool(cell, self.program.tool_number)
        #: twist/wrench component of each direction x y z roll pitch yaw for the active tool
        self.direction_components = direction_components(self.physical_tool.approach)
        self.sensor = build_sensor(cell, self.physical_tool, self.rng)
        self.workpiece = build_workpiece(cell, self.physical_tool)
        self.calibrated = False
        self._calibrated_tick = -1  # the tick CALIBRATE FS ended at (force_reading)
        self.force_law, self.adaptation = build_force_loop(cell, self.physical_tool)
        self.adaptive = cell.force.adaptive

        self._fired: set[int] = set()  # cell input events already applied
        self.line = 0  # physical source line of the executing statement (for the log)
        self.log_rows = LogStore(len(cell.sensor.channels))
        self.stop_requested = False
        self._on_tick: TickCallback | None = None

        # The plant-advance strategy, chosen once (docs/controller.md, "Timing"): linear
        # servos step a whole period as one map (rrl.sim.frame); friction or backlash
        # step event by event; fine_contact also evaluates contact on every plant step.
        self.fine_contact = cell.controller.fine_contact
        self._advance_plant = (
            self._advance_period_map if not self.fine_contact and self.servos.is_linear else self._advance_events
        )

        # Pose and Jacobian at the last main tick: the plant linearises the TCP around them.
        self._q_ref = q_start.copy()
        self._T_ref, self._J_ref = self.arm.tcp_and_jacobian(q_start, self.tool)
        self.T_act = self._T_ref
        self.contact = self.workpiece.contact(self._T_ref)
        self._tau = self._joint_torque(self.contact, self._T_ref[:3, :3], self._J_ref)
        self._fine_tau = self._tau  # held over each fine plant step (fine_contact)
        self.sensor.reset(self.contact.wrench, self._T_ref[:3, :3])
        self.channels = np.zeros(self.sensor.n_channels)  # calibrated readings, N / Nm
        self.raw = self.sensor.sample()
        self._force_limit_n = max(cell.force.max_contact_force_n, self.contact.normal_force_n)
        self._saturated_at_start = self.sensor.saturated_channel is not None

    # ------------------------------------------------------------ the program's state

    @property
    def tool(self) -> np.ndarray:
        """The active tool frame in the flange frame (4x4, m); change it with set_tool."""
        return self.program.tool

    @property
    def tool_number(self) -> int:
        return self.program.tool_number

    @property
    def locations(self) -> dict[str, np.ndarray]:
        return self.program.locations

    @property
    def selection(self) -> Selection | None:
        return self.program.selection

    @property
    def speed_percent(self) -> float:
        return self.program.speed_percent

    @property
    def max_speed_mm_s(self) -> float:
        return self.program.max_speed_mm_s

    @property
    def max_speed_deg_s(self) -> float:
        return self.program.max_speed_deg_s

    @property
    def inputs(self) -> dict[int, bool]:
        return self.program.inputs

    @property
    def outputs(self) -> dict[int, bool]:
        return self.program.outputs

    # ------------------------------------------------------------ the teach session's hooks

    def new_command(self) -> None:
        """The robot clock back to 0 with an empty log and no stop pending (every teach
        session command starts so, as ``rrl run`` does)."""
        self.tick = 0
        self.log_rows.clear()
        self.stop_requested = False

    def request_stop(self) -> None:
        """A user stop: :meth:`run` raises StopRequested before the next 10 ms period."""
        self.stop_requested = True

    def cancel_stop(self) -> None:
        self.stop_requested = False

    def watch(self, callback: TickCallback | None) -> None:
        """Call ``callback`` after every 10 ms step of a motion (after the motion's step,
        before the main CPU's checks of its set point); None stops watching."""
        self._on_tick = callback

    def executing(self, line: int) -> None:
        """The physical source line of the statement now executing (logged with every
        10 ms row)."""
        self.line = line

    def set_locations(self, locations: dict[str, np.ndarray]) -> None:
        """The program's locations replaced by ``locations`` (4x4, m), as the teach
        session's switch to another cell makes them."""
        self.program.locations = locations

    def put_location(self, name: str, pose: np.ndarray | None) -> None:
        """The program's location ``name`` set to ``pose`` (4x4, m), or forgotten with
        None: the teach session putting back what a refused HERE or POINT replaced."""
        if pose is None:
            self.program.locations.pop(name, None)
        else:
            self.program.locations[name] = pose

    def adopt_cell(self, cell: Cell) -> None:
        """``cell`` is this controller's cell under another name (the teach session's
        SAVE of the cell to a new file): limits and messages now refer to it; nothing
        is rebuilt."""
        self.cell = cell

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
                raise self.fault(
                    "E_TIMEOUT", f"the program ran past the cell's time limit of {self.cell.limits.run_time_s:g} s"
                )
            self._advance_plant()
            self._main_cpu_begin()
            done = motion.tick(self)
            if self._on_tick is not None:
                self._on_tick(self)
            self._main_cpu_end()
            if done:
                return

    # ------------------------------------------------------------ plant and axis computer

    # Every period starts at a main tick: the clock moves only here, a whole period at a
    # time, and new_command() sets it back to 0.

    def _advance_period_map(self) -> None:
        """Linear servos, contact held over the period: the period as one map."""
        self._axis_q = self._frames.advance(self.tick, self._setpoints[0], self._setpoints[1], self._tau)
        self.tick += MAIN_TICKS

    def _advance_events(self) -> None:
        """Event by event: the axis computer's samples and the plant between them
        (friction and backlash are not linear; fine_contact senses on every step)."""
        target = self.tick + MAIN_TICKS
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
        return np.array([J0[j] * v0 + J1[j] * v1 + J2[j] * v2 + J3[j] * v3 + J4[j] * v4 + J5[j] * v5 for j in range(6)])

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
        T, J = self.arm.tcp_and_jacobian(q, self.program.tool)
        self._sense_contact(T, J)
        self._q_ref = q
        self._T_ref, self._J_ref = T, J
        self.T_act = T
        raw = self.sensor.sample()
        self.raw = raw
        channel = self.sensor.saturated_channel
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
        # One pass over the joints for the three checks of the set point (a NaN fails every
        # comparison); only a set point that fails it goes through them one by one, for
        # the fault and its message.
        lower, upper = self.arm.lower_list_rad, self.arm.upper_list_rad
        for x, lo, hi, previous, step in zip(
            q_list, lower, upper, self._previous_setpoint, self._joint_speed_limits, strict=True
        ):
            if not (lo <= x <= hi and -step <= x - previous <= step):
                self._refuse_set_point(q_new, q_list)
        # Servo lag: the TCP's distance from the set point the axis computer follows now
        # (the 20 ms pipeline to that set point is not lag).
        lag = self._J_ref[:3].dot(self._axis_q - self._q_ref)  # ndarray.dot: less call overhead than @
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

    def _refuse_set_point(self, q_new: np.ndarray, q_list: list[float]) -> NoReturn:
        """The fault of a set point that failed _main_cpu_end's pass: not finite, beyond
        a joint limit, or too fast for a joint, checked in that order."""
        if not all(map(math.isfinite, q_list)):
            raise self.fault("E_DIVERGED", "the commanded joint set point is not finite")
        violation = None if self.arm.within_limits(q_list) else self.arm.limit_violation(q_new)
        if violation is not None:
            j, value, limit = violation
            raise self.fault(
                "E_JOINT_LIMIT",
                f"joint {j + 1} would reach {math.degrees(value):.1f} deg, its limit is {math.degrees(limit):.1f} deg",
            )
        # A joint move at 100 % runs its slowest joint exactly at the limit: allow rounding.
        for j, (a, b, vmax) in enumerate(zip(q_list, self._previous_setpoint, self._joint_speed_limits, strict=True)):
            if abs(a - b) > vmax:
                speed, limit = abs(a - b) / MAIN_PERIOD_S, self.arm.limits.velocity_rad_s[j]
                raise self.fault(
                    "E_SPEED_LIMIT",
                    f"joint {j + 1} would move at {math.degrees(speed):.0f} deg/s, "
                    f"its limit is {math.degrees(limit):.0f} deg/s",
                )
        raise AssertionError("a set point that failed the joint checks passed them one by one")

    def restarted(self, cell: Cell | None = None) -> Controller:
        """The same robot after a controlled stop: a new controller in ``cell`` (default:
        this one's), holding the present joint angles at rest. The program's state
        (tool, locations, speeds, force selection, signals) carries over; the robot
        clock, the sensor calibration, the force loop and the log start afresh; HOME
        stays the cell's home."""
        here = tuple(float(v) for v in np.degrees(self.servos.q))
        return type(self)(self.cell if cell is None else cell, self.arm, program=self.program.copy(), start_deg=here)

    def rearm_inputs(self) -> None:
        """All inputs off and every cell input event pending again, as at the start of
        a run (the teach session's RUN on a controller that has run before)."""
        self.program.inputs.clear()
        self._fired.clear()

    def _update_inputs(self) -> None:
        for i, event in enumerate(self.cell.inputs):
            if i in self._fired:
                continue
            if event.at_time_s is not None:
                due = self.time_s >= event.at_time_s - 1e-9
            else:  # the cell gives every input a time or a workpiece x
                assert event.workpiece_x_mm is not None
                due = self.workpiece.along_x_mm(self.T_act) >= event.workpiece_x_mm
            if due:
                self.program.inputs[event.signal] = event.on
                self._fired.add(i)

    def _log(self) -> None:
        # Raw state only: poses, units and the wrench layout are converted once, for all
        # rows together, in log_arrays (keeps the 10 ms loop short).
        self.log_rows.append(
            (self.tick, self.line, self.program.tool_number, self.T_act, self._q_ref, self.channels,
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
        tool = self.program.tool
        if not fast:
            result: IKResult = self.arm.ik(target, tool, self.q_cmd if near is None else near)
        else:
            seed = self.q_cmd if near is None else near
            predicted: IKResult | None = None
            last = self.last_fast_solve
            if near is None and last is not None and last.q is self.q_cmd and last.tool is tool:
                twist = tool_frame_motion(last.target, target) if step is None else step
                predicted = self.arm.ik_step(target, tool, seed + np.dot(last.jacobian_inverse, twist))
            result = predicted if predicted is not None and predicted.ok else self.arm.ik_step(target, tool, seed)
            q, J_inv = result.q, result.jacobian_inverse
            self.last_fast_solve = None
            if result.ok and q is not None and J_inv is not None:
                self.last_fast_solve = FastSolve(q, target, tool, J_inv)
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
        actual one at the last main tick's joint angles, as the next tick would see it).

        ``pose`` is the frame; the tool itself (approach, face, mass, centre of gravity)
        is the cell's tools.n (rrl.sim.world.physical_tool). Another face or approach
        changes the contact face, the direction names and the torque loops' design (the
        adaptation's estimate of the work carried over) from here on; another mass or
        centre of gravity is a tool change: the sensor carries the new load, settled at
        this pose, and reads uncalibrated until the next CALIBRATE FS."""
        self.program.tool_number = number
        self.program.tool = pose
        tool = physical_tool(self.cell, number)
        old, self.physical_tool = self.physical_tool, tool
        if (tool.face, tool.face_radius_mm, tool.approach) != (old.face, old.face_radius_mm, old.approach):
            self.workpiece = build_workpiece(self.cell, tool)
            self.direction_components = direction_components(tool.approach)
            # the torque loops' design stiffness is the face's (rrl.sim.loop)
            loop = force_loop_for_tool(self.cell, tool, ForceLoop(self.force_law, self.adaptation))
            self.force_law, self.adaptation = loop
        self.T_cmd = self.arm.tcp(self.q_cmd, pose)
        self._T_ref, self._J_ref = self.arm.tcp_and_jacobian(self._q_ref, pose)
        self.T_act = self._T_ref
        if (tool.mass_kg, tool.cog_mm) != (old.mass_kg, old.cog_mm):
            self.sensor = build_sensor(self.cell, tool, self.rng)
            self.contact = self.workpiece.contact(self._T_ref)
            self.sensor.reset(self.contact.wrench, self._T_ref[:3, :3])
            self.calibrated = False

    def force_channel(self, direction: int) -> int | None:
        """The A/D channel (0-based) that measures ``direction`` (0..5: x y z roll pitch
        yaw of the tool frame, rrl.control.force.DIRECTIONS), or None when no channel of
        the cell's sensor measures it (SensorParams.channels)."""
        component = self.direction_components[direction]
        if component not in self.sensor.channel_component:
            return None
        return self.sensor.channel_component.index(component)

    def force_reading(self, direction: int) -> float:
        """What FORCE(d) and UNTIL FORCE read: this 10 ms period's sample of the channel
        that measures ``direction`` (:meth:`force_channel`), in N or Nm, as the force
        loop sees it: after CALIBRATE FS with the zero removed and the tool's weight
        compensated (``channels``; in the period CALIBRATE FS ends, the sample with the
        new zero removed), before it the raw sample with its offset. The wrench the tool
        exerts on the work at the TCP in the tool frame, FSEL's sign not applied. Raises
        E_PROGRAM when no channel measures the direction."""
        channel = self.force_channel(direction)
        if channel is None:
            measured = " ".join(self.cell.sensor.channels)
            raise self.fault(
                "E_PROGRAM",
                f"FORCE {DIRECTIONS[direction].upper()}: no channel of the sensor measures "
                f"{COMPONENTS[self.direction_components[direction]]}; the cell's sensor measures {measured}",
            )
        if not self.calibrated:
            return float(self.raw[channel])
        if self._calibrated_tick == self.tick:  # this period's channels were read before the zero
            return float(self.sensor.calibrated(self.raw, self.T_act[:3, :3])[channel])
        return float(self.channels[channel])

    def calibrate_sensor(self, zero: np.ndarray) -> None:
        """CALIBRATE FS's end: ``zero`` (the mean raw reading at rest, out of contact) is
        the sensor's zero at the present orientation; readings are compensated from the
        next sample on, and calibration activates the adaptation (paper, sec. 3) when
        the cell's force.adaptive is on."""
        self.sensor.calibrate(zero, self.T_act[:3, :3])
        self.calibrated = True
        self._calibrated_tick = self.tick
        self.adaptation.active = self.adaptive

    def log_arrays(self) -> dict[str, np.ndarray]:
        """The log: one array per LOG_COLUMNS name (rrl.sim.log.log_arrays)."""
        return log_arrays(self.log_rows, self.sensor.channel_component)
