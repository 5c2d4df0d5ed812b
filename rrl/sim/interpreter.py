"""The RRL interpreter: executes a checked Program on a Controller.

One statement at a time, in the main CPU's virtual time: motions run to their end
(``Controller.run``), other statements take no robot time. Every executed statement
gives one trace line; every FTRACK leaves a summary of the forces it controlled.

Every value a statement uses is checked where it is used, by the rule of
rrl.lang.values (the one ``rrl check`` applies to constants): a fault E_PROGRAM at the
argument. Statements that take no robot time share a budget of STATEMENTS_PER_PERIOD
between two 10 ms periods of the main CPU; a loop that never lets the robot time
advance exhausts it and faults (E_TIMEOUT), so it stops within a fraction of a second
of wall time. The trace keeps its last TRACE_KEPT lines (docs/language.md, "Run-time
bounds").

A run can stop between two lines and go on later (the teach session's BREAK, STEP and
PROCEED): ``start`` begins a program, ``run_until`` and ``step`` run it, ``run_program``
is the two without a stop; the interpreter keeps everything the run needs to go on.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from rrl.control.force import DEFAULT_APPROACH, DIRECTIONS, FORCE_UNITS, Selection, direction_to_twist
from rrl.errors import RobotFault, Span
from rrl.lang import ast, values
from rrl.robot.pose import MM, inverse, matrix_to_pose, move_in_tool, pose_to_matrix, shifted
from rrl.sim import motions
from rrl.sim.controller import Controller, StopRequested

# The main CPU's execution time, as rrl models it: statements that take no robot time
# (assignments, IF, GOTO, POINT, ...) cost none up to this many between two 10 ms
# periods; one more is a loop that never lets the robot time advance (E_TIMEOUT). No
# program that stays within it runs a tick longer or shorter than before.
STATEMENTS_PER_PERIOD = 10_000
# The trace (RunResult.trace) keeps the last TRACE_KEPT lines after a line that says how
# many came before them; on_trace still receives every line as it happens.
TRACE_KEPT = 10_000
# Deepest nesting of GOSUB (V+ allows 32 nested subroutine calls); one more is the
# fault E_GOSUB_DEPTH at the GOSUB.
MAX_GOSUB_DEPTH = 32
# Between a PRINT's statement and its output in the trace line.
PRINT_ARROW = "   ->  "
# FTRACK summaries kept (the last ones); ``ftracks_dropped`` counts the others.
FTRACKS_KEPT = 1_000
# Decimals a component function (DX(p) ... YAW(p)) keeps, mm or deg (docs/language.md).
COMPONENT_DECIMALS = 9
_ANY_VALUE = values.Rule("the value")  # a value with no range of its own: finite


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
    approach: str = DEFAULT_APPROACH  # the active tool's approach axis: what the directions name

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
            times = "time" if self.contact_lost == 1 else "times"
            rows.append(f"  contact lost {self.contact_lost} {times} after the first contact")
        return "\n".join(rows)


def summarise_ftrack(
    line: int, motion: motions.ForceTrack, start_s: float, end_s: float, approach: str = DEFAULT_APPROACH
) -> FtrackSummary | None:
    """The force summary of an FTRACK (measured forces) with a tool approaching along
    ``approach``; None when it controlled no force."""
    idx = np.flatnonzero(motion.selection.force_mask)
    if idx.size == 0:
        return None
    stats = motion.stats
    if stats is None or stats.samples == 0:
        return FtrackSummary(line, start_s, end_s, None, (), motion.contact_losses, approach)
    settled = stats.settled_s
    part = settled is not None
    means, rms = stats.means(part), stats.rms_errors(part)
    dirs = tuple(
        DirectionSummary(DIRECTIONS[i], FORCE_UNITS[i], float(motion.values[i]), means[j], rms[j])
        for j, i in enumerate(idx)
    )
    return FtrackSummary(line, start_s, end_s, settled, dirs, motion.contact_losses, approach)


@dataclass
class ExecutionState:
    """What a program knows while it runs: its variables and its position."""

    variables: dict[str, float] = field(default_factory=dict)
    index: int = 0
    executed: int = 0
    #: Where each RETURN goes on (indexes of program lines), innermost GOSUB last.
    returns: list[int] = field(default_factory=list)
    #: The limit and step of each FOR loop that has started, by the index of its FOR
    #: (evaluated once, at the FOR; its END FOR counts with them).
    counters: dict[int, tuple[float, float]] = field(default_factory=dict)


@dataclass
class _Budget:
    """The statements that take no robot time (STATEMENTS_PER_PERIOD): how many ran
    since the robot time last advanced (at ``tick``), and the lines they came from."""

    tick: int
    instant: int = 0
    first_line: int = 0
    last_line: int = 0


def _never(line: ast.Line) -> bool:
    return False


def _always(line: ast.Line) -> bool:
    return True


def after_first(should_stop: Callable[[ast.Line], bool]) -> Callable[[ast.Line], bool]:
    """``should_stop`` asked from the second line on: a run that goes on from a stop
    executes the line it stopped before (a breakpoint's line) whatever it says."""
    asked = [False]

    def stop(line: ast.Line) -> bool:
        if not asked[0]:
            asked[0] = True
            return False
        return should_stop(line)

    return stop


class Interpreter:
    """Executes RRL statements on a Controller. ``on_trace`` receives each trace line."""

    def __init__(self, controller: Controller, on_trace: Callable[[str], None] | None = None) -> None:
        self.c = controller
        self.on_trace = on_trace
        self.trace: list[str] = []
        self._trace_dropped = 0
        self._trace_marker: str | None = None  # trace[0] when earlier lines were dropped
        self.ftracks: list[FtrackSummary] = []
        self.ftracks_dropped = 0
        self.state = ExecutionState()
        #: What the last PRINT wrote (the teach session shows it), None before any.
        self.printed: str | None = None
        #: How the last statement with UNTIL FORCE ended (its trace note, the teach
        #: session shows it), None before any.
        self.until_text: str | None = None
        self._source_line: Callable[[int], str] = lambda n: ""
        # The number a trace line shows for a source line: its step number (label) when
        # every line of the program has one (VAL's listing numbers; what the teach
        # session's LIST shows and SAVE writes), else the line number (docs/repl.md).
        self._step: Callable[[int], int] = lambda n: n
        # The program start() began and run_until() goes on with; None when none is
        # started or it has ended (a resumable run: docs/repl.md, "Debugging").
        self._program: ast.Program | None = None
        self._budget = _Budget(tick=controller.tick)
        # The running program's lines and loops (ast.Program.loops: head <-> end).
        self._lines: tuple[ast.Line, ...] = ()
        self._loops: dict[int, int] = {}

    # ------------------------------------------------------------ program

    def run_program(self, program: ast.Program) -> None:
        """Run from the first line to END or the end; a fault propagates, located."""
        self.start(program)
        self.run_until(_never)

    def start(self, program: ast.Program) -> None:
        """Make ``program`` the started program, before its first line, with an empty
        GOSUB return stack and a fresh statement budget; the variables stay (the teach
        session's are the program's). Nothing runs until :meth:`run_until` or
        :meth:`step`."""
        self._source_line = program.source.line_text
        self._lines, self._loops = program.lines, program.loops
        if program.lines and all(line.label is not None for line in program.lines):
            steps = {line.statement.span.line: line.label for line in program.lines if line.label is not None}
            self._step = lambda n: steps.get(n, n)
        else:
            self._step = lambda n: n
        state = self.state
        state.index = 0
        state.executed = 0
        state.returns.clear()
        state.counters.clear()
        self._program = program
        self._budget = _Budget(tick=self.c.tick)

    @property
    def next_line(self) -> ast.Line | None:
        """The line the started program executes next; None when no program is started
        or it has ended (END, its last line, a fault)."""
        program = self._program
        if program is None or self.state.index >= len(program.lines):
            return None
        return program.lines[self.state.index]

    def step(self) -> bool:
        """Execute the next line of the started program (a motion to its end); True when
        the program goes on after it (:meth:`run_until`)."""
        return self.run_until(after_first(_always))

    def run_until(self, should_stop: Callable[[ast.Line], bool]) -> bool:
        """Execute the started program until ``should_stop(line)`` holds for the line it
        is about to execute (asked before every line, the first too), or to END or its
        end. True when it stopped before a line: it goes on from there with the same
        variables, GOSUB returns and statement budget at the next call, as if it had not
        stopped (no robot time passes in between unless the caller moves the robot).
        False when the program ended. A fault ends it and propagates, located; a user
        stop (StopRequested) propagates and leaves the interrupted statement to run
        again from its beginning. The one loop that runs a program's statements."""
        program = self._program
        if program is None:
            return False
        state = self.state
        lines = program.lines
        budget = self._budget  # statements since the robot time last advanced, their lines
        running = 0
        try:
            while state.index < len(lines):
                line = lines[state.index]
                if should_stop(line):
                    return True
                running = state.index
                state.index += 1
                state.executed += 1
                if budget.instant >= STATEMENTS_PER_PERIOD:
                    first_line, last_line = budget.first_line, budget.last_line
                    where = f"line {first_line}" if first_line == last_line else f"lines {first_line} to {last_line}"
                    raise RobotFault(
                        "E_TIMEOUT",
                        f"{STATEMENTS_PER_PERIOD} statements ran without the robot time advancing "
                        f"({where}): the main CPU runs at most {STATEMENTS_PER_PERIOD} "
                        "between two 10 ms periods; a loop needs a motion or a DELAY > 0",
                        source=program.source,
                        span=line.statement.span,
                        time_s=self.c.time_s,
                    )
                try:
                    target = self.execute(line.statement)
                except RobotFault as fault:
                    raise fault.located(program.source, line.statement.span) from None
                if self.c.tick != budget.tick:
                    budget.tick, budget.instant = self.c.tick, 0
                else:
                    # the lines of the second half of the budget: the loop, not its lead-in
                    number = line.statement.span.line
                    fresh = budget.instant == 0 or budget.instant == STATEMENTS_PER_PERIOD // 2
                    budget.first_line = number if fresh else min(budget.first_line, number)
                    budget.last_line = number if fresh else max(budget.last_line, number)
                    budget.instant += 1
                if target == "END":
                    break
                if isinstance(target, int):
                    state.index = program.labels[target]
        except StopRequested:
            state.index = running  # stopped inside its statement: it runs again from its beginning
            raise
        except BaseException:
            self._program = None
            raise
        finally:
            self._trim_trace(TRACE_KEPT)
        self._program = None
        return False

    # ------------------------------------------------------------ statements

    def _trace(self, statement: ast.Statement, printed: str | None = None) -> None:
        """One trace line: the time, the line (or step) and the statement as written;
        PRINT's output after an arrow (PRINT_ARROW)."""
        text = self._source_line(statement.span.line)[statement.span.column - 1 : statement.span.end_column - 1]
        if statement.span.end_line != statement.span.line:
            text = self._source_line(statement.span.line)[statement.span.column - 1 :]
        row = f"{_trace_head(self.c.time_s, self._step(statement.span.line))}{text.strip()}"
        if printed is not None:
            row = (row + PRINT_ARROW + printed).rstrip()  # no trailing blanks in a trace
        self._emit(row)

    def _trace_note(self, statement: ast.Statement, note: str) -> None:
        """A line after a statement's trace line: what happened as it ended, at the time
        it ended (the guarded motions' UNTIL FORCE)."""
        self._emit(f"{_trace_head(self.c.time_s, self._step(statement.span.line))}{note}")

    def _emit(self, row: str) -> None:
        self.trace.append(row)
        if len(self.trace) > 2 * TRACE_KEPT:  # trimmed in halves: amortised O(1) per line
            self._trim_trace(TRACE_KEPT)
        if self.on_trace is not None:
            self.on_trace(row)

    def _trim_trace(self, keep: int) -> None:
        """Keep the last ``keep`` lines of the trace, after a line counting the others."""
        trace = self.trace
        marked = self._trace_marker is not None and bool(trace) and trace[0] is self._trace_marker
        lines = len(trace) - marked
        if lines <= keep:
            return
        dropped = (self._trace_dropped if marked else 0) + lines - keep
        self._trace_dropped = dropped
        self._trace_marker = f"{'...':>9}    {dropped} earlier lines of the trace are not kept (the last {keep} follow)"
        trace[:] = [self._trace_marker, *trace[-keep:]]

    def execute(self, s: ast.Statement) -> int | str | None:
        """Execute one statement. Returns a label to jump to, "END", or None."""
        c = self.c
        c.executing(s.span.line)
        if isinstance(s, ast.Print):
            self._print(s)
            return None
        if isinstance(s, (ast.For, ast.EndFor)):
            self._counted_loop(s)
            return None
        self._trace(s)
        if isinstance(s, ast.Ftrack) and c.selection is None:
            raise c.fault("E_NO_FSEL", "FTRACK without an FSEL before it: select the force-controlled directions first")
        args = self.arguments(s)
        program = c.program  # the program's state: what its statements set
        match s:
            case ast.Maxsp():
                program.max_speed_mm_s, program.max_speed_deg_s = args
            case ast.Speed():
                program.speed_percent = args[0]
            case ast.Tcp():
                c.set_tool(s.tool, pose_to_matrix(args))
            case ast.Point():
                if s.copy_of is not None:
                    program.locations[s.location.name] = self.point_pose(s.copy_of)
                else:
                    program.locations[s.location.name] = pose_to_matrix(args)
            case ast.Here():
                program.locations[s.location.name] = c.T_act.copy()
            case ast.Move(straight=False):
                q = c.solve(self.pose(s.target))
                self._guarded(s, motions.JointMove(q, c.speed_percent / 100.0), args)
            case ast.Move(straight=True):
                self._straight(self.pose(s.target), s, args)
            case ast.Appro():
                target = move_in_tool(self.pose(s.target), self._offset(args[: len(s.offset)]))
                self._straight(target, s, args)
            case ast.Depart():
                self._straight(move_in_tool(c.T_cmd, self._offset(args[: len(s.offset)])), s, args)
            case ast.Home():
                c.run(motions.JointMove(c.home_q.copy(), c.speed_percent / 100.0))
            case ast.Calibrate():
                c.run(motions.Calibrate(c.cell.controller.calibrate_time_s))
            case ast.Fsel():
                for value, span in zip(s.selection, s.value_spans, strict=True):
                    if value and abs(value) > c.sensor.n_channels:
                        raise RobotFault(
                            "E_PROGRAM",
                            f"FSEL channel {abs(value)}: the sensor has {c.sensor.n_channels} channels",
                            span=span,
                            time_s=c.time_s,
                        )
                program.selection = Selection(tuple(s.selection))
            case ast.Ftrack():
                self._ftrack(s, args)
            case ast.Delay():
                if args[0] > 0:
                    c.run(motions.Hold(args[0]))
            case ast.Signal():
                program.outputs[s.signal] = s.on
            case ast.WaitSignal():
                c.run(motions.WaitSignal(s.signal, s.on, c.cell.limits.ftrack_timeout_s))
            case ast.Goto():
                return s.label
            case ast.Gosub():
                returns = self.state.returns
                if len(returns) >= MAX_GOSUB_DEPTH:
                    raise c.fault(
                        "E_GOSUB_DEPTH",
                        f"GOSUB {s.label}: more than {MAX_GOSUB_DEPTH} subroutine calls nested "
                        "(a subroutine that calls itself, or GOTO out of a subroutine instead of RETURN)",
                    )
                returns.append(self.state.index)  # the line after this one
                return s.label
            case ast.Return():
                if not self.state.returns:
                    raise c.fault("E_RETURN", "RETURN without GOSUB: no subroutine call to return from")
                self.state.index = self.state.returns.pop()
            case ast.IfGoto():
                if _compare(args[0], s.op, args[1]):
                    return s.label
            case ast.Assign():
                self.state.variables[s.name] = args[0]
            case ast.End():
                return "END"
            case ast.While():
                if not _compare(args[0], s.op, args[1]):
                    self.state.index = self._loop_partner(s) + 1  # after its END WHILE
            case ast.EndWhile():
                self.state.index = self._loop_partner(s)  # its WHILE tests again
        return None

    def _loop_partner(self, s: ast.Statement) -> int:
        """The index of the statement that opens or closes the loop of ``s``, the
        statement of the running program that is executing (state.index is past it)."""
        here = self.state.index - 1
        partner = self._loops.get(here)
        if partner is None or not 0 <= here < len(self._lines) or self._lines[here].statement is not s:
            raise self.c.fault("E_PROGRAM", f"{ast.keyword(s)} works only in a program (a loop runs with RUN)")
        return partner

    def _counted_loop(self, s: ast.For | ast.EndFor) -> None:
        """FOR and END FOR (V+): the FOR sets the variable to the start and evaluates the
        limit and the step once; the END FOR adds the step. While the variable has not
        passed the limit (rrl.lang.values.for_continues), the body runs (again); else
        the program goes on after the END FOR, the variable keeping the value that
        failed. The trace line shows the variable's value after an arrow (", done" when
        the loop ends there)."""
        state = self.state
        c = self.c
        try:
            partner = self._loop_partner(s)
            if isinstance(s, ast.For):
                head, start = state.index - 1, s
                args = self.arguments(s)
                value, stop = args[0], args[1]
                step = args[2] if s.step is not None else 1.0
                problem = values.for_step_problem(step)
                if problem is not None:
                    raise RobotFault("E_PROGRAM", problem, span=s.step.span if s.step else s.span, time_s=c.time_s)
                state.counters[head] = (stop, step)
            else:
                head = partner
                opened = self._lines[head].statement  # a FOR: the parser pairs an END FOR with one
                if not isinstance(opened, ast.For) or head not in state.counters:
                    raise c.fault("E_PROGRAM", "END FOR reached without its FOR: a loop is entered at its head")
                start = opened
                stop, step = state.counters[head]
                added = values.arithmetic("+", state.variables[start.variable], step)
                if isinstance(added, str):
                    raise RobotFault("E_PROGRAM", added, span=s.span, time_s=c.time_s)
                value = added
        except RobotFault:
            self._trace(s)
            raise
        state.variables[start.variable] = value
        runs = values.for_continues(value, stop, step)
        name = self._source_line(start.span.line)[start.variable_span.column - 1 : start.variable_span.end_column - 1]
        self._trace(s, f"{name or start.variable} = {values.number(value + 0.0)}" + ("" if runs else ", done"))
        if runs and isinstance(s, ast.EndFor):
            state.index = head + 1  # the body again
        elif not runs and isinstance(s, ast.For):
            state.index = partner + 1  # after the END FOR

    def _print(self, s: ast.Print) -> None:
        """PRINT: its items' values into the statement's trace line. A value that cannot
        be computed is a fault at it, after the trace line without output."""
        try:
            parts = [item.value if isinstance(item, ast.Text) else self.value(item) for item in s.items]
        except RobotFault:
            self._trace(s)
            raise
        self.printed = values.printed(parts)
        self._trace(s, self.printed)

    def _straight(
        self, target: np.ndarray, s: ast.Move | ast.Appro | ast.Depart | None = None, args: list[float] | None = None
    ) -> None:
        c = self.c
        # The end must be reachable before the robot sets off (as VAL refuses a motion to
        # a location out of reach); limits and singularities on the way are checked every
        # 10 ms by the motion itself.
        c.solve(target)
        fraction = c.speed_percent / 100.0
        motion = motions.LinearMove(
            target, c.max_speed_mm_s * fraction * MM, math.radians(c.max_speed_deg_s * fraction)
        )
        if s is None or args is None:
            c.run(motion)
        else:
            self._guarded(s, motion, args)

    def _force_condition(self, s: ast.Statement, args: list[float]) -> motions.ForceCondition | None:
        """A statement's UNTIL FORCE with its threshold (its last value), None without
        one; a direction no channel of the sensor measures is E_PROGRAM at the word."""
        until = getattr(s, "until", None)
        if not isinstance(until, ast.UntilForce):
            return None
        self.force_reading(until.direction, until.direction_span)  # a channel measures it
        return motions.ForceCondition(until.direction, until.op, args[-1])

    def _guarded(
        self, s: ast.Move | ast.Appro | ast.Depart, motion: motions.JointMove | motions.LinearMove, args: list[float]
    ) -> None:
        """Run a motion, guarded by the statement's UNTIL FORCE if it has one, and note
        how the guard ended in the trace."""
        condition = self._force_condition(s, args)
        if condition is None:
            self.c.run(motion)
            return
        guarded = motions.GuardedMove(motion, condition)
        self.until_text = None
        self.c.run(guarded)
        self._note_until(s, condition, guarded.held_s, guarded.reading, cut_short=guarded.cut_short)

    def _note_until(
        self,
        s: ast.Statement,
        condition: motions.ForceCondition,
        held_s: float | None,
        reading: float | None,
        *,
        cut_short: bool = True,
    ) -> None:
        """The trace note of a statement's UNTIL FORCE: ``-> stopped: FORCE Y 10.50 N > 10
        at 1.230 s`` (the reading when the condition held, N to 0.01, Nm to 0.001);
        ``-> reached its end: FORCE Y 10.50 N > 10 at 1.230 s, in its end ramp`` when it
        held only as the motion was coming to rest at its target (``cut_short`` False); or
        ``-> ended before FORCE Y > 10``."""
        name = DIRECTIONS[condition.direction].upper()
        threshold = values.number(condition.threshold + 0.0)
        if held_s is None or reading is None:
            text = f"-> ended before FORCE {name} {condition.op} {threshold}"
        else:
            unit = FORCE_UNITS[condition.direction]
            shown = f"{round(reading, 2 if unit == 'N' else 3) + 0.0:.{2 if unit == 'N' else 3}f}"
            held = f"FORCE {name} {shown} {unit} {condition.op} {threshold} at {held_s:.3f} s"
            text = f"-> stopped: {held}" if cut_short else f"-> reached its end: {held}, in its end ramp"
        self.until_text = text
        self._trace_note(s, text)

    def _ftrack(self, s: ast.Ftrack, args: list[float]) -> None:
        c = self.c
        assert c.selection is not None  # checked before the arguments (E_NO_FSEL)
        until_signal = s.until.signal if isinstance(s.until, ast.UntilSignal) else None
        until_s = args[6] if isinstance(s.until, ast.UntilTime) else None
        until_force = self._force_condition(s, args)
        limits = c.cell.limits
        motion = motions.ForceTrack(
            c.selection,
            np.array(args[:6]),
            until_signal,
            until_s,
            limits.ftrack_timeout_s,
            limits.contact_lost_time_s,
            until_force=until_force,
        )
        start = c.time_s
        if until_force is not None:
            self.until_text = None
        try:
            c.run(motion)
            if until_force is not None:
                self._note_until(s, until_force, motion.force_held_s, motion.force_reading)
        finally:
            summary = summarise_ftrack(self._step(s.span.line), motion, start, c.time_s, c.physical_tool.approach)
            if summary is not None:
                self.ftracks.append(summary)
                if len(self.ftracks) > 2 * FTRACKS_KEPT:
                    self.ftracks_dropped += len(self.ftracks) - FTRACKS_KEPT
                    del self.ftracks[:-FTRACKS_KEPT]

    # ------------------------------------------------------------ values

    def _offset(self, offset: list[float]) -> np.ndarray:
        """An APPRO/DEPART offset (dx dy dz mm [droll dpitch dyaw deg]) as a tool-frame
        twist (m, rad): the translation, then the rotation by the rotation vector whose
        direction components are droll, dpitch, dyaw."""
        full = offset + [0.0] * (6 - len(offset))
        scaled = np.array(full) * np.array([MM] * 3 + [math.pi / 180.0] * 3)
        return direction_to_twist(scaled, self.c.physical_tool.approach)

    def context(self) -> values.Context:
        """What the rules of the next statement's values depend on, as the robot is now."""
        c = self.c
        return values.Context(
            selection=None if c.selection is None else tuple(c.selection.values),
            max_speed=(c.max_speed_mm_s, c.max_speed_deg_s),
            sensor_range=(c.cell.sensor.range_n, c.cell.sensor.range_nm),
        )

    def arguments(self, s: ast.Statement) -> list[float]:
        """The values of a statement's arguments, each checked by its rule: a value out
        of range is the fault E_PROGRAM at the argument, naming the value."""
        out = []
        for expr, rule in values.argument_rules(s, self.context()):
            v = self.value(expr)
            problem = values.out_of_range(v, rule if rule is not None else _ANY_VALUE)
            if problem is not None:
                raise RobotFault("E_PROGRAM", problem, span=expr.span, time_s=self.c.time_s)
            out.append(v)
        return out

    def value(self, e: ast.Expr) -> float:
        """The value of an expression; a division by zero or a result that is not a
        finite number is the fault E_PROGRAM at the operation."""
        match e:
            case ast.Number():
                if not math.isfinite(e.value):
                    raise RobotFault("E_PROGRAM", "number too large", span=e.span, time_s=self.c.time_s)
                return e.value
            case ast.Variable():
                if e.name not in self.state.variables:
                    raise RobotFault(
                        "E_PROGRAM", f"variable {e.name} has no value yet", span=e.span, time_s=self.c.time_s
                    )
                return self.state.variables[e.name]
            case ast.Negate():
                return -self.value(e.operand)
            case ast.ForceReading():
                return self.force_reading(e.direction, e.direction_span)
            case ast.Binary():
                result = values.arithmetic(e.op, self.value(e.left), self.value(e.right))
                if isinstance(result, str):
                    raise RobotFault("E_PROGRAM", result, span=e.span, time_s=self.c.time_s)
                return result
            case ast.Component():
                # rounded to 1e-9 mm or deg: below that a component is the rounding of the
                # matrix products (f:INVERSE(f) has DZ 3e-15), and PRINT would show it
                return round(float(matrix_to_pose(self.pose(e.location))[e.index]), COMPONENT_DECIMALS) + 0.0
        raise TypeError(f"not an expression: {e!r}")

    def force_reading(self, direction: int, span: Span) -> float:
        """FORCE(d) now (Controller.force_reading); a direction no channel of the sensor
        measures is E_PROGRAM at its word (``span``)."""
        try:
            return self.c.force_reading(direction)
        except RobotFault as fault:
            raise RobotFault(fault.code, fault.message, span=span, time_s=self.c.time_s) from None

    def pose(self, loc: ast.Location) -> np.ndarray:
        """The pose (4x4, m) of a location expression, a new array: a location by name,
        HERE (the active tool's pose now), SHIFT (translated along the base axes),
        a:b (T_a @ T_b) or INVERSE. A SHIFT offset has APPRO's rule (E_PROGRAM at it)."""
        match loc:
            case ast.LocationRef():
                return self.location(loc).copy()
            case ast.CurrentPose():
                return self.c.T_act.copy()
            case ast.Shift():
                offset = []
                for expr, rule in zip(loc.offset, values.SHIFT_OFFSET, strict=True):
                    v = self.value(expr)
                    problem = values.out_of_range(v, rule)
                    if problem is not None:
                        raise RobotFault("E_PROGRAM", problem, span=expr.span, time_s=self.c.time_s)
                    offset.append(v)
                return shifted(self.pose(loc.location), offset)
            case ast.Compound():
                return self.pose(loc.frame) @ self.pose(loc.relative)
            case ast.Inverse():
                return inverse(self.pose(loc.location))
        raise TypeError(f"not a location: {loc!r}")

    def point_pose(self, loc: ast.Location) -> np.ndarray:
        """What POINT p = loc stores: the pose of the expression, whose position has
        POINT's rules (a computed location absurdly far away is E_PROGRAM at it; one
        within them but out of reach is E_UNREACHABLE when a motion goes there)."""
        T = self.pose(loc)
        for v, rule in zip(T[:3, 3] / MM, values.POINT_RESULT, strict=True):
            problem = values.out_of_range(float(v), rule)
            if problem is not None:
                raise RobotFault("E_PROGRAM", problem, span=loc.span, time_s=self.c.time_s)
        return T

    def location(self, ref: ast.LocationRef) -> np.ndarray:
        try:
            return self.c.locations[ref.name]
        except KeyError:
            raise RobotFault(
                "E_PROGRAM", f"location {ref.name} is not defined", span=ref.span, time_s=self.c.time_s
            ) from None


def _trace_head(time_s: float, step: int) -> str:
    """The start of every trace line: the robot time and the line (or step) number."""
    return f"{time_s:9.3f} s  line {step:>4}  "


def _compare(a: float, op: str, b: float) -> bool:
    return {"=": a == b, "<>": a != b, "<": a < b, ">": a > b, "<=": a <= b, ">=": a >= b}[op]


__all__ = ["STATEMENTS_PER_PERIOD", "TRACE_KEPT", "FtrackSummary", "Interpreter", "after_first", "summarise_ftrack"]
