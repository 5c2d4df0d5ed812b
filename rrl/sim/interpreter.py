"""The RRL interpreter: executes a checked Program on a Controller.

One statement at a time, in the main CPU's virtual time: motions run to their end
(``Controller.run``), other statements take no robot time. Every executed statement
gives one trace line; every FTRACK leaves a summary of the forces it controlled.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from rrl.control.force import DIRECTIONS, FORCE_UNITS, Selection, direction_to_twist
from rrl.errors import RobotFault
from rrl.lang import ast
from rrl.robot.pose import MM, move_in_tool, pose_to_matrix
from rrl.sim import motions
from rrl.sim.controller import Controller

# A program that loops without moving never advances robot time; this bounds it.
MAX_STATEMENTS = 1_000_000


@dataclass(frozen=True)
class DirectionSummary:
    direction: str
    unit: str
    desired: float
    mean: float
    rms_error: float

    @property
    def mean_error(self) -> float:
        return self.mean - self.desired


@dataclass(frozen=True)
class FtrackSummary:
    """Forces of one FTRACK over its settled part (from ``settled_s`` to ``end_s``; the
    settling rule is rrl.control.settling's: within 5 % from then to the end)."""

    line: int
    start_s: float
    end_s: float
    settled_s: float | None  # None: the forces did not stay within 5 % up to the end
    directions: tuple[DirectionSummary, ...]
    contact_lost: int = 0  # times the tool left the work after its first contact

    def text(self) -> str:
        head = f"FTRACK line {self.line}: {self.start_s:.3f} s to {self.end_s:.3f} s"
        if self.settled_s is None:
            head += ", never settled (within 5 % of the desired force to its end); over the whole FTRACK:"
        else:
            head += f", settled at {self.settled_s:.3f} s (within 5 % from then to its end); after settling:"
        rows = [head]
        for d in self.directions:
            rows.append(
                f"  {d.direction:<5} desired {d.desired:8.3f} {d.unit:<2}  mean {d.mean:8.3f} {d.unit:<2}"
                f"  mean error {d.mean_error:+8.3f} {d.unit:<2}  rms error {d.rms_error:7.3f} {d.unit}"
            )
        if self.contact_lost:
            rows.append(f"  contact lost {self.contact_lost} time{'s' if self.contact_lost != 1 else ''} after the first contact")
        return "\n".join(rows)


def summarise_ftrack(line: int, motion: motions.ForceTrack, start_s: float, end_s: float) -> FtrackSummary | None:
    """The force summary of an FTRACK (measured forces); None when it controlled no force."""
    idx = np.flatnonzero(motion.selection.force_mask)
    if idx.size == 0:
        return None
    stats = motion.stats
    if stats is None or stats.samples == 0:
        return FtrackSummary(line, start_s, end_s, None, (), motion.contact_losses)
    settled = stats.settled_s
    part = settled is not None
    means, rms = stats.means(part), stats.rms_errors(part)
    dirs = tuple(
        DirectionSummary(DIRECTIONS[i], FORCE_UNITS[i], float(motion.values[i]), means[j], rms[j])
        for j, i in enumerate(idx)
    )
    return FtrackSummary(line, start_s, end_s, settled, dirs, motion.contact_losses)


@dataclass
class ExecutionState:
    """What a program knows while it runs: its variables and its position."""

    variables: dict[str, float] = field(default_factory=dict)
    index: int = 0
    executed: int = 0


class Interpreter:
    """Executes RRL statements on a Controller. ``on_trace`` receives each trace line."""

    def __init__(self, controller: Controller, on_trace: Callable[[str], None] | None = None) -> None:
        self.c = controller
        self.on_trace = on_trace
        self.trace: list[str] = []
        self.ftracks: list[FtrackSummary] = []
        self.state = ExecutionState()
        self._source_line: Callable[[int], str] = lambda n: ""
        # The number a trace line shows for a source line: its step number (label) when
        # every line of the program has one (VAL's listing numbers; what the teach
        # session's LIST shows and SAVE writes), else the line number (docs/repl.md).
        self._step: Callable[[int], int] = lambda n: n

    # ------------------------------------------------------------ program

    def run_program(self, program: ast.Program) -> None:
        """Run from the first line to END or the end; a fault propagates, located."""
        self._source_line = program.source.line_text
        if program.lines and all(line.label is not None for line in program.lines):
            steps = {line.statement.span.line: line.label for line in program.lines}
            self._step = lambda n: steps.get(n, n)  # type: ignore[return-value]
        else:
            self._step = lambda n: n
        state = self.state
        state.index = 0
        state.executed = 0
        lines = program.lines
        while state.index < len(lines):
            line = lines[state.index]
            state.index += 1
            state.executed += 1
            if state.executed > MAX_STATEMENTS:
                raise RobotFault(
                    "E_TIMEOUT",
                    f"{MAX_STATEMENTS} statements executed: the program loops without end",
                    source=program.source, span=line.statement.span, time_s=self.c.time_s,
                )
            try:
                target = self.execute(line.statement)
            except RobotFault as fault:
                raise fault.located(program.source, line.statement.span) from None
            if target == "END":
                return
            if isinstance(target, int):
                state.index = program.labels[target]

    # ------------------------------------------------------------ statements

    def _trace(self, statement: ast.Statement) -> None:
        text = self._source_line(statement.span.line)[statement.span.column - 1 : statement.span.end_column - 1]
        if statement.span.end_line != statement.span.line:
            text = self._source_line(statement.span.line)[statement.span.column - 1 :]
        row = f"{self.c.time_s:9.3f} s  line {self._step(statement.span.line):>4}  {text.strip()}"
        self.trace.append(row)
        if self.on_trace is not None:
            self.on_trace(row)

    def execute(self, s: ast.Statement) -> int | str | None:
        """Execute one statement. Returns a label to jump to, "END", or None."""
        c = self.c
        c.line = s.span.line
        self._trace(s)
        match s:
            case ast.Maxsp():
                linear, rotational = self.value(s.linear), self.value(s.rotational)
                if linear <= 0 or rotational <= 0:
                    raise c.fault("E_PROGRAM", f"MAXSP needs positive speeds, got {linear:g} {rotational:g}")
                c.max_speed_mm_s, c.max_speed_deg_s = linear, rotational
            case ast.Speed():
                pct = self.value(s.percent)
                if not 0 < pct <= 100:
                    raise c.fault("E_PROGRAM", f"SPEED must be in (0, 100] percent, got {pct:g}")
                c.speed_percent = pct
            case ast.Tcp():
                c.set_tool(s.tool, pose_to_matrix(self.values(s.pose)))
            case ast.Point():
                if s.copy_of is not None:
                    c.locations[s.location.name] = self.location(s.copy_of).copy()
                else:
                    assert s.pose is not None
                    c.locations[s.location.name] = pose_to_matrix(self.values(s.pose))
            case ast.Here():
                c.locations[s.location.name] = c.T_act.copy()
            case ast.Move(straight=False):
                q = c.solve(self.location(s.target))
                c.run(motions.JointMove(q, c.speed_percent / 100.0))
            case ast.Move(straight=True):
                self._straight(self.location(s.target))
            case ast.Appro():
                self._straight(move_in_tool(self.location(s.target), self._offset(s.offset)))
            case ast.Depart():
                self._straight(move_in_tool(c.T_cmd, self._offset(s.offset)))
            case ast.Home():
                c.run(motions.JointMove(c.home_q.copy(), c.speed_percent / 100.0))
            case ast.Calibrate():
                c.run(motions.Calibrate(c.cell.controller.calibrate_time_s))
            case ast.Fsel():
                for value, span in zip(s.selection, s.value_spans):
                    if value and abs(value) > c.sensor.n_channels:
                        raise RobotFault(
                            "E_PROGRAM", f"FSEL channel {abs(value)}: the sensor has {c.sensor.n_channels} channels",
                            span=span, time_s=c.time_s,
                        )
                c.selection = Selection(tuple(s.selection))
            case ast.Ftrack():
                self._ftrack(s)
            case ast.Delay():
                seconds = self.value(s.seconds)
                if seconds < 0:
                    raise c.fault("E_PROGRAM", f"DELAY needs a time >= 0 s, got {seconds:g}")
                if seconds > 0:
                    c.run(motions.Hold(seconds))
            case ast.Signal():
                c.outputs[s.signal] = s.on
            case ast.WaitSignal():
                c.run(motions.WaitSignal(s.signal, s.on, c.cell.limits.ftrack_timeout_s))
            case ast.Goto():
                return s.label
            case ast.IfGoto():
                if _compare(self.value(s.left), s.op, self.value(s.right)):
                    return s.label
            case ast.Assign():
                self.state.variables[s.name] = self.value(s.value)
            case ast.End():
                return "END"
        return None

    def _straight(self, target: np.ndarray) -> None:
        c = self.c
        # The end must be reachable before the robot sets off (as VAL refuses a motion to
        # a location out of reach); limits and singularities on the way are checked every
        # 10 ms by the motion itself.
        c.solve(target)
        fraction = c.speed_percent / 100.0
        c.run(
            motions.LinearMove(
                target, c.max_speed_mm_s * fraction * MM, math.radians(c.max_speed_deg_s * fraction)
            )
        )

    def _ftrack(self, s: ast.Ftrack) -> None:
        c = self.c
        if c.selection is None:
            raise c.fault("E_NO_FSEL", "FTRACK without an FSEL before it: select the force-controlled directions first")
        until_signal = s.until.signal if isinstance(s.until, ast.UntilSignal) else None
        until_s = self.value(s.until.seconds) if isinstance(s.until, ast.UntilTime) else None
        limits = c.cell.limits
        motion = motions.ForceTrack(
            c.selection, np.array(self.values(s.values)), until_signal, until_s, limits.ftrack_timeout_s,
            limits.contact_lost_time_s,
        )
        start = c.time_s
        try:
            c.run(motion)
        finally:
            summary = summarise_ftrack(self._step(s.span.line), motion, start, c.time_s)
            if summary is not None:
                self.ftracks.append(summary)

    # ------------------------------------------------------------ values

    def _offset(self, exprs: tuple[ast.Expr, ...]) -> np.ndarray:
        """An APPRO/DEPART offset (dx dy dz mm [droll dpitch dyaw deg]) as a tool-frame
        twist (m, rad): the translation, then the rotation by the rotation vector whose
        direction components are droll, dpitch, dyaw."""
        values = self.values(exprs) + [0.0] * (6 - len(exprs))
        scaled = np.array(values) * np.array([MM] * 3 + [math.pi / 180.0] * 3)
        return direction_to_twist(scaled)

    def values(self, exprs: tuple[ast.Expr, ...]) -> list[float]:
        return [self.value(e) for e in exprs]

    def value(self, e: ast.Expr) -> float:
        match e:
            case ast.Number():
                return e.value
            case ast.Variable():
                if e.name not in self.state.variables:
                    raise RobotFault("E_PROGRAM", f"variable {e.name} has no value yet", span=e.span, time_s=self.c.time_s)
                return self.state.variables[e.name]
            case ast.Negate():
                return -self.value(e.operand)
            case ast.Binary():
                a, b = self.value(e.left), self.value(e.right)
                if e.op == "+":
                    return a + b
                if e.op == "-":
                    return a - b
                if e.op == "*":
                    return a * b
                if b == 0:
                    raise RobotFault("E_PROGRAM", "division by zero", span=e.span, time_s=self.c.time_s)
                return a / b
        raise TypeError(f"not an expression: {e!r}")

    def location(self, ref: ast.LocationRef) -> np.ndarray:
        try:
            return self.c.locations[ref.name]
        except KeyError:
            raise RobotFault(
                "E_PROGRAM", f"location {ref.name} is not defined", span=ref.span, time_s=self.c.time_s
            ) from None


def _compare(a: float, op: str, b: float) -> bool:
    return {"=": a == b, "<>": a != b, "<": a < b, ">": a > b, "<=": a <= b, ">=": a >= b}[op]


__all__ = ["Interpreter", "FtrackSummary", "summarise_ftrack", "MAX_STATEMENTS"]
