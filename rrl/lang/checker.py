"""Semantic checks of a parsed RRL program.

:func:`check` returns every error and warning it finds, sorted by position. It knows
nothing about lark and runs nothing: the checks are on the AST and its control flow.

Control flow: each statement goes on to the next one, except ``GOTO`` (to its label),
``IF ... THEN GOTO`` (to its label or the next one) and ``END`` (stops). A fact such as
"an FSEL has run", "location P is defined" or "variable N has a value" holds at a
statement when it holds on *every* path from the start of the program to it (a
forward must-analysis). Statements no path reaches are not checked for these facts.
Loops (FOR, WHILE) go into their body or past their end, and their ends back
(_loop_successors); a jump from outside a loop into its body is an error.

Values: every argument the checker can evaluate (no variables in it) is checked by the
rule of rrl.lang.values that the interpreter applies when it runs; so is constant
arithmetic (division by zero, overflow). FTRACK's values depend on the FSEL and MAXSP
in force: the set of those that can reach an FTRACK is computed (a forward
may-analysis); a constant FTRACK value that breaks its rule under every one of them is
an error, under some of them a warning, and none is reported where a MAXSP cannot be
evaluated (the run checks it).

Locations: every location a statement reads -- its target, and those inside its
location expressions and component functions (a:b, SHIFT, INVERSE, DX(...)) -- must be
defined on every path, as MOVE TO's; HERE always is. SHIFT offsets are values of the
statement with APPRO's rules (rrl.lang.values.SHIFT_OFFSET).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Collection, Iterator, Mapping
from typing import TypeVar

from rrl.control.force import DEFAULT_APPROACH, DIRECTION_COMPONENTS, DIRECTIONS, approach_axis
from rrl.errors import Diagnostic, Span
from rrl.lang import ast, values
from rrl.world.sensor import COMPONENTS  # the sensor's names of the wrench components

__all__ = ["check"]

_FSEL = "\0FSEL"  # facts that are not names (names never hold NUL)
_CALIBRATED = "\0CAL"

# A tool's face presses along its approach axis (cell key tools.N.approach): a force
# along another axis has no face to push, a torque about the approach axis (roll) no
# stiffness to act on, and a ball no torque at all (its force passes through its centre).
_TOOL_KIND_DEFAULT = (DEFAULT_APPROACH, "disc")  # (approach, face) of the paper's tool


def _not_pressable(approach: str, face: str) -> dict[int, str]:
    """The FSEL directions (0..5) a tool approaching along ``approach`` cannot control."""
    axis, _ = approach_axis(approach)
    out = {k: f"force control along {'xyz'[k]}" for k in range(3) if k != axis}
    for k in range(3, 6) if face == "ball" else (3,):
        about = "xyz"[DIRECTION_COMPONENTS[approach][k] - 3]
        out[k] = f"torque control about {DIRECTIONS[k]} (tool {about})"
    return dict(sorted(out.items()))


# How far a tool's approach axis may point from the direction the tool reaches from the flange.
APPROACH_TOLERANCE_DEG = 45.0
# FSEL/MAXSP combinations an FTRACK is checked under; beyond this many the checker
# stops tracking them (no FTRACK value is then checked against MAXSP or the sensor).
_MAX_CONFIGS = 16

_Config = tuple[tuple[int, ...] | None, tuple[float, float] | None]  # FSEL values, MAXSP (None: unknown)
_UNTRACKED: frozenset[_Config] = frozenset({(None, None)})  # compared by identity


def _tool_axis(roll: float, pitch: float, yaw: float, axis: int = 1, sign: float = 1.0) -> tuple[float, float, float]:
    """Tool axis ``sign`` e_axis in the flange frame for fixed-axis angles (deg):
    Rz(yaw) Ry(pitch) Rx(roll) applied to it (axis 1, sign +1: tool +y)."""
    r, p, w = (math.radians(a) for a in (roll, pitch, yaw))
    v = [0.0, 0.0, 0.0]
    v[axis] = sign
    a, b, c = v
    b, c = b * math.cos(r) - c * math.sin(r), b * math.sin(r) + c * math.cos(r)
    a, c = a * math.cos(p) + c * math.sin(p), -a * math.sin(p) + c * math.cos(p)
    return a * math.cos(w) - b * math.sin(w), a * math.sin(w) + b * math.cos(w), c


def _approach_text(approach: str) -> str:
    """``+y``, ``-z``: a tool axis with its sign."""
    return approach if approach.startswith("-") else "+" + approach


def _axis_along(roll: float, pitch: float, yaw: float, direction: tuple[float, float, float]) -> str | None:
    """The tool axis (``z``, ``-x``) that points along ``direction`` (a unit vector in the
    flange frame) for this TCP's angles, if one does."""
    for name in ("x", "y", "z", "-x", "-y", "-z"):
        axis, sign = approach_axis(name)
        v = _tool_axis(roll, pitch, yaw, axis, sign)
        if sum(a * b for a, b in zip(v, direction, strict=True)) > 1.0 - 1e-9:
            return name
    return None


def _direction_text(v: tuple[float, float, float]) -> str:
    for k, name in enumerate("xyz"):
        if abs(abs(v[k]) - 1.0) < 1e-9:
            return f"along flange {'+' if v[k] > 0 else '-'}{name}"
    return "towards [" + " ".join(f"{round(c, 2) + 0.0:g}" for c in v) + "]"


def _approach_suggestion(tool: int, x: float, y: float, z: float, approach: str = "y") -> str | None:
    """The TCP that turns the approach axis onto a tool along a flange axis (None: not
    along one)."""
    if approach != "y":
        return _turn_suggestion(tool, x, y, z, approach)
    turns = {
        (0, 1): "0 0 -90",
        (0, -1): "0 0 90",
        (1, 1): "0 0 0",
        (1, -1): "180 0 0",
        (2, 1): "90 0 0",
        (2, -1): "-90 0 0",
    }  # roll pitch yaw, fmt: skip
    coords = (x, y, z)
    for k in range(3):
        others = [coords[j] for j in range(3) if j != k]
        if coords[k] != 0 and all(o == 0 for o in others):
            turn = turns[(k, 1 if coords[k] > 0 else -1)]
            return f"TCP {tool} = {values.number(x)} {values.number(y)} {values.number(z)} {turn}"
    return None


def _turn_suggestion(tool: int, x: float, y: float, z: float, approach: str) -> str | None:
    """:func:`_approach_suggestion` for any approach axis: the fewest and smallest quarter
    turns (roll first) that bring it onto the tool's direction along a flange axis."""
    coords = (x, y, z)
    nonzero = [k for k in range(3) if coords[k] != 0]
    if len(nonzero) != 1:
        return None
    target = [0.0, 0.0, 0.0]
    target[nonzero[0]] = 1.0 if coords[nonzero[0]] > 0 else -1.0
    axis, sign = approach_axis(approach)
    quarter = (0.0, 90.0, -90.0, 180.0)
    turns = sorted(
        ((r, p, w) for r in quarter for p in quarter for w in quarter),
        key=lambda t: (sum(a != 0 for a in t), sum(abs(a) for a in t), [a == 0 for a in t]),
    )
    for r, p, w in turns:
        v = _tool_axis(r, p, w, axis, sign)
        if sum(a * b for a, b in zip(v, target, strict=True)) > 1.0 - 1e-9:
            angles = " ".join(values.number(a) for a in (r, p, w))
            return f"TCP {tool} = {values.number(x)} {values.number(y)} {values.number(z)} {angles}"
    return None


def _face_text(face: str, approach: str) -> str:
    """What the face is, for a hint: ``a disc normal to tool y``."""
    if face == "ball":
        return f"a ball whose lowest point along tool {_approach_text(approach)} is the TCP"
    return f"a disc normal to tool {approach.lstrip('-')}"


def _press_selection(axis: int, *, ball: bool) -> str:
    """The FSEL that presses along the approach axis (channel 1) and, for a disc,
    controls pitch and yaw on channels 2 and 3: ``0 1 0 0 2 3`` for tool y. (Along a
    minus axis the FTRACK force is negative: the force law moves along +axis for a
    force below the desired one, so the channel keeps its sign.)"""
    selection = ["0"] * 3 + (["0", "0", "0"] if ball else ["0", "2", "3"])
    selection[axis] = "1"
    return " ".join(selection)


_S = TypeVar("_S")  # the value of a forward analysis at a statement


def _forward(
    program: ast.Program,
    successors: list[tuple[int, ...]],
    start: _S,
    transfer: Callable[[ast.Statement, _S], _S],
    join: Callable[[_S, _S], _S],
) -> list[_S | None]:
    """A forward may-analysis: per statement, the value that can hold when it runs, from
    ``start`` at the first; ``transfer`` gives it after a statement, ``join`` merges two
    paths (None: unreachable). One pass per nesting level of backward GOTOs, as _Facts."""
    n = len(program.lines)
    sets: list[_S | None] = [None] * (n + 1)
    if not n:
        return sets
    sets[0] = start
    changed = True
    while changed:
        changed = False
        for i in range(n):
            before = sets[i]
            if before is None:
                continue
            after = transfer(program.lines[i].statement, before)
            for j in successors[i]:
                old = sets[j]
                new = after if old is None else join(old, after)
                if new is not old and new != old:
                    sets[j] = new
                    if j <= i:
                        changed = True
    return sets


class _ActiveTools:
    """For each statement, the tool numbers that can be active when it runs (``start``,
    tool 1 unless the caller knows another, at the start; TCP n makes tool n active)."""

    def __init__(self, program: ast.Program, successors: list[tuple[int, ...]], start: int = 1) -> None:
        def transfer(stmt: ast.Statement, tools: frozenset[int]) -> frozenset[int]:
            return frozenset({stmt.tool}) if isinstance(stmt, ast.Tcp) else tools

        self.sets = _forward(program, successors, frozenset({start}), transfer, frozenset.union)


def _walk(expr: ast.Expr) -> Iterator[ast.Expr]:
    stack = [expr]
    while stack:
        e = stack.pop()
        yield e
        if isinstance(e, ast.Binary):
            stack.append(e.right)
            stack.append(e.left)
        elif isinstance(e, ast.Negate):
            stack.append(e.operand)


def _constant(expr: ast.Expr, problems: list[tuple[str, Span]] | None = None) -> float | None:
    """The value of an expression without variables (None if it has some, or fails).
    Where its arithmetic fails (rrl.lang.values.arithmetic), the message and the
    operation's span go to ``problems``."""
    if isinstance(expr, ast.Number):
        return expr.value if math.isfinite(expr.value) else None
    if isinstance(expr, (ast.Variable, ast.ForceReading, ast.Component)):
        return None
    if isinstance(expr, ast.Negate):
        v = _constant(expr.operand, problems)
        return None if v is None else -v
    left, right = _constant(expr.left, problems), _constant(expr.right, problems)
    if left is None or right is None:
        return None
    result = values.arithmetic(expr.op, left, right)
    if isinstance(result, str):
        if problems is not None:
            problems.append((result, expr.span))
        return None
    return result


def _expressions(stmt: ast.Statement, rules: list[tuple[ast.Expr, values.Rule | None]]) -> tuple[ast.Expr, ...]:
    """The expressions a statement evaluates, in source order: those of its
    ``rules`` (rrl.lang.values.argument_rules), or PRINT's items that are not text."""
    if isinstance(stmt, ast.Print):
        return tuple(item for item in stmt.items if not isinstance(item, ast.Text))
    return tuple(expr for expr, _ in rules)


def _used_location(stmt: ast.Statement) -> ast.Location | None:
    """The location expression a statement reads (MOVE, MOVES, APPRO, POINT p = loc)."""
    if isinstance(stmt, (ast.Move, ast.Appro)):
        return stmt.target
    if isinstance(stmt, ast.Point):
        return stmt.copy_of
    return None


def _location_uses(
    stmt: ast.Statement, exprs: tuple[ast.Expr, ...]
) -> tuple[list[ast.LocationRef], list[tuple[ast.Expr, values.Rule]]]:
    """What the location expressions of a statement use: the locations named in them
    (in its target and in the component functions of its expressions), and the SHIFT
    offsets with their rule (rrl.lang.values.SHIFT_OFFSET), nested ones too. Iterative:
    locations and expressions nest in each other."""
    refs: list[ast.LocationRef] = []
    offsets: list[tuple[ast.Expr, values.Rule]] = []
    used = _used_location(stmt)
    locations: list[ast.Location] = [] if used is None else [used]
    pending = list(exprs)
    while locations or pending:
        if pending:
            locations.extend(e.location for e in _walk(pending.pop()) if isinstance(e, ast.Component))
            continue
        loc = locations.pop()
        if isinstance(loc, ast.LocationRef):
            refs.append(loc)
        elif isinstance(loc, ast.Shift):
            locations.append(loc.location)
            for expr, rule in zip(loc.offset, values.SHIFT_OFFSET, strict=True):
                offsets.append((expr, rule))
                pending.append(expr)
        elif isinstance(loc, ast.Compound):
            locations.extend((loc.frame, loc.relative))
        elif isinstance(loc, ast.Inverse):
            locations.append(loc.location)
    return refs, offsets


def _defined(stmt: ast.Statement) -> str | None:
    """The fact a statement establishes, if any."""
    if isinstance(stmt, ast.Assign):
        return "V" + stmt.name
    if isinstance(stmt, (ast.Point, ast.Here)):
        return "L" + stmt.location.name
    if isinstance(stmt, ast.Fsel):
        return _FSEL
    if isinstance(stmt, ast.Calibrate):
        return _CALIBRATED
    if isinstance(stmt, ast.For):
        return "V" + stmt.variable
    return None


def _loop_bodies(program: ast.Program) -> list[int | None]:
    """For each statement (and the end of the program), the head of the innermost loop
    whose body holds it, its END included (None: in no loop)."""
    inside: list[int | None] = [None] * (len(program.lines) + 1)
    open_heads: list[int] = []
    for i in range(len(program.lines)):
        end = program.loops.get(i)
        if end is not None and end < i:  # an END: in its own loop, which closes
            inside[i] = open_heads.pop()
            continue
        inside[i] = open_heads[-1] if open_heads else None
        if end is not None:
            open_heads.append(i)
    return inside


def _jumps_into_loops(program: ast.Program) -> dict[int, int]:
    """The jumps (GOTO, IF ... THEN GOTO, GOSUB) from outside a loop to a line of its
    body (its END included), by index, each with the head of the outermost loop it
    enters: a loop is entered at its head, which sets it up. Jumps out of a loop, within
    its body and to its head are not among them."""
    if not program.loops:
        return {}
    inside = _loop_bodies(program)
    found: dict[int, int] = {}
    for source, line in enumerate(program.lines):
        stmt = line.statement
        if not isinstance(stmt, (ast.Goto, ast.IfGoto, ast.Gosub)) or stmt.label not in program.labels:
            continue
        head = inside[program.labels[stmt.label]]
        while head is not None:
            if not head < source < program.loops[head]:
                found[source] = head  # the outermost such loop wins: the walk goes outwards
            head = inside[head]
    return found


def _for_runs(stmt: ast.For) -> bool | None:
    """Whether a FOR runs its body at least once, when its start, limit and step are
    constants (None: they are not, or the step is 0)."""
    start, stop = _constant(stmt.start), _constant(stmt.stop)
    step = 1.0 if stmt.step is None else _constant(stmt.step)
    if start is None or stop is None or step is None or step == 0:
        return None
    return values.for_continues(start, stop, step)


def _loop_successors(program: ast.Program, i: int) -> tuple[int, ...]:
    """The successors of a loop statement (V+ semantics, as the interpreter runs it): a
    FOR goes into its body or past its END FOR (only one of them when its values are
    constants), an END FOR back into the body or on; a WHILE into its body or past its
    END WHILE, an END WHILE back to its WHILE."""
    stmt = program.lines[i].statement
    partner = program.loops[i]
    if isinstance(stmt, ast.For):
        runs = _for_runs(stmt)
        return (i + 1, partner + 1) if runs is None else ((i + 1,) if runs else (partner + 1,))
    if isinstance(stmt, ast.EndFor):
        return (partner + 1, i + 1)
    if isinstance(stmt, ast.While):
        return (i + 1, partner + 1)
    return (partner,)


def _successors(
    program: ast.Program, i: int, return_points: tuple[int, ...] = (), into_loops: Collection[int] = ()
) -> tuple[int, ...]:
    """The statements that can run after statement i. A GOSUB goes on at its label; a
    RETURN at the line after any GOSUB (``return_points``): which one is known only
    when it runs, so every one is a successor (what _Facts makes of that: _return_edge).
    The jumps ``into_loops`` (into a loop body from outside, an error of their own) are
    not followed, so that their error is not followed by others the jump alone causes: a
    GOTO there leads nowhere, an IF goes on at the next line, a GOSUB too (as if its
    subroutine had returned)."""
    stmt = program.lines[i].statement
    if i in into_loops:
        return () if isinstance(stmt, ast.Goto) else (i + 1,)
    if isinstance(stmt, ast.End):
        return ()
    if isinstance(stmt, (ast.Goto, ast.Gosub)):
        target = program.labels.get(stmt.label)
        return () if target is None else (target,)
    if isinstance(stmt, ast.IfGoto):
        target = program.labels.get(stmt.label)
        return (i + 1,) if target is None else (i + 1, target)
    if isinstance(stmt, ast.Return):
        return return_points
    if i in program.loops:
        return _loop_successors(program, i)
    return (i + 1,)


def _return_points(program: ast.Program) -> tuple[int, ...]:
    """Where a RETURN can go on: the line after each GOSUB whose label exists."""
    return tuple(
        i + 1
        for i, line in enumerate(program.lines)
        if isinstance(line.statement, ast.Gosub) and line.statement.label in program.labels
    )


def _returns_without_gosub(program: ast.Program, into_loops: Collection[int] = ()) -> list[int]:
    """The RETURNs a path from the start reaches with no GOSUB to return to, by index
    in ``program.lines``: the paths of the main program, where each GOSUB is stepped
    over (its subroutine returns to the next line, where the main program goes on)."""
    seen = [False] * (len(program.lines) + 1)
    todo = [0] if program.lines else []
    found: list[int] = []
    while todo:
        i = todo.pop()
        if i >= len(program.lines) or seen[i]:
            continue
        seen[i] = True
        stmt = program.lines[i].statement
        if isinstance(stmt, ast.Return):
            found.append(i)
        elif isinstance(stmt, ast.Gosub):
            todo.append(i + 1)
        else:
            todo.extend(_successors(program, i, into_loops=into_loops))
    return sorted(found)


class _Facts:
    """For each statement, the facts holding on every path to it (None: unreachable).

    A set of facts is an int used as a bit set (bit k = fact k), so that unions,
    intersections and comparisons stay cheap when a program defines thousands of
    locations.

    Subroutines: a RETURN may go on after any GOSUB (_successors), so the facts at the
    RETURN hold on every path through the subroutine, from whichever call. After a
    GOSUB, the facts that held before it also hold: no statement takes a fact back
    (a variable keeps its value, a location stays defined), so the facts arriving over
    a RETURN's edge are those at the RETURN joined with those before its GOSUB. This is
    conservative: a fact the subroutine establishes on only some calls' paths is not
    known after any call.
    """

    def __init__(self, program: ast.Program, into_loops: Collection[int] = ()) -> None:
        n = len(program.lines)
        self.bit: dict[str, int] = {}
        gen = [0] * n
        for i, line in enumerate(program.lines):
            fact = _defined(line.statement)
            if fact is not None:
                gen[i] = 1 << self.bit.setdefault(fact, len(self.bit))
        return_points = _return_points(program)
        successors = self.successors = [_successors(program, i, return_points, into_loops) for i in range(n)]
        returns = [isinstance(line.statement, ast.Return) for line in program.lines]
        # A RETURN's edges read the facts before their GOSUB, which a later statement of
        # the same pass may still change: with subroutines, a pass that changes anything
        # is followed by another.
        any_change = bool(return_points)
        facts: list[int | None] = [None] * (n + 1)
        if n:
            facts[0] = 0
        changed = True
        while changed:  # one pass per nesting level of backward GOTOs
            changed = False
            for i in range(n):
                before = facts[i]
                if before is None:
                    continue
                after = before | gen[i]
                for s in successors[i]:
                    arriving = after
                    if returns[i]:
                        call = facts[s - 1]  # the GOSUB this edge returns from
                        if call is None:
                            continue  # not called (yet): this edge is no path
                        arriving = after | call | gen[s - 1]
                    old = facts[s]
                    new = arriving if old is None else old & arriving
                    if new != old:
                        facts[s] = new
                        if s <= i or any_change:
                            changed = True
        self.facts = facts

    def holds(self, i: int, fact: str) -> bool:
        """Whether ``fact`` holds before statement i (which must be reachable)."""
        k = self.bit.get(fact)
        before = self.facts[i]
        return k is not None and before is not None and (before >> k) & 1 == 1

    def reachable(self, i: int) -> bool:
        return self.facts[i] is not None


class _Configs:
    """For each statement, the FSEL and MAXSP that can be in force when it runs: the set
    of (FSEL values, MAXSP) pairs over every path to it, a forward may-analysis. A set
    that would exceed _MAX_CONFIGS becomes _UNTRACKED."""

    def __init__(self, program: ast.Program, successors: list[tuple[int, ...]]) -> None:
        def transfer(stmt: ast.Statement, configs: frozenset[_Config]) -> frozenset[_Config]:
            return configs if configs is _UNTRACKED else self.transfer(stmt, configs)

        def join(old: frozenset[_Config], new: frozenset[_Config]) -> frozenset[_Config]:
            if old is _UNTRACKED or new is _UNTRACKED:
                return _UNTRACKED
            both = old | new
            return _UNTRACKED if len(both) > _MAX_CONFIGS else both

        start: frozenset[_Config] = frozenset({(None, values.DEFAULT_MAXSP)})
        self.sets = _forward(program, successors, start, transfer, join)  # None: unreachable

    @staticmethod
    def transfer(stmt: ast.Statement, configs: frozenset[_Config]) -> frozenset[_Config]:
        if isinstance(stmt, ast.Fsel):
            return frozenset((tuple(stmt.selection), m) for _, m in configs)
        if isinstance(stmt, ast.Maxsp):
            linear, rotational = _constant(stmt.linear), _constant(stmt.rotational)
            known: tuple[float, float] | None = None
            if linear is not None and rotational is not None and linear > 0 and rotational > 0:
                known = (linear, rotational)
            return frozenset((s, known) for s, _ in configs)
        return configs

    def at(self, i: int) -> frozenset[_Config] | None:
        """The pairs that can be in force before statement i (None: not tracked)."""
        found = self.sets[i]
        return None if found is _UNTRACKED else found


def _force_readings(stmt: ast.Statement, exprs: tuple[ast.Expr, ...]) -> Iterator[tuple[str, int, Span, Span]]:
    """What a statement reads from the force sensor: (how it is written, direction,
    the direction word's span, the whole span) of its UNTIL FORCE and each FORCE(d)."""
    until = getattr(stmt, "until", None)
    if isinstance(until, ast.UntilForce):
        yield "UNTIL FORCE", until.direction, until.direction_span, until.span
    for expr in exprs:
        for e in _walk(expr):
            if isinstance(e, ast.ForceReading):
                yield "FORCE(d)", e.direction, e.direction_span, e.span


class _Checker:
    def __init__(
        self,
        program: ast.Program,
        locations: Collection[str],
        channels: int,
        sensor_range: tuple[float, float] | None,
        sensor_channels: tuple[str, ...] | None = None,
        tools: Mapping[int, tuple[str, str]] | None = None,
        start_tool: int = 1,
    ) -> None:
        self.program = program
        self.start_tool = start_tool
        # (approach, face) of each tool the cell defines; another number is tool 1's
        self.tools = dict(tools) if tools else {1: _TOOL_KIND_DEFAULT}
        self.active_tools: _ActiveTools | None = None
        self.index = 0  # the program line being checked (run() moves it)
        self.cell_locations = frozenset(locations)
        self.channels = channels
        self.sensor_range = sensor_range
        self.sensor_channels = sensor_channels
        # the rules of one statement's values on their own (no FSEL, no MAXSP known)
        self.context = values.Context(None, None, sensor_range)
        self._ftrack_rules: dict[_Config, list[values.Rule | None]] = {}
        self.out: list[Diagnostic] = []

    def tool_kind(self, number: int) -> tuple[str, str]:
        """(approach, face) of the tool ``TCP number`` mounts (the cell's, else tool 1's)."""
        return self.tools.get(number, self.tools.get(1, _TOOL_KIND_DEFAULT))

    def active_tool(self) -> tuple[int, tuple[str, str]] | None:
        """The tool active at the statement being checked and its kind, when every path
        to it has tools of one kind (the lowest such number); None when it is unknown."""
        numbers = frozenset({self.start_tool})
        if self.active_tools is not None:
            found = self.active_tools.sets[self.index]
            if found is None:
                return None  # unreachable
            numbers = found
        kinds = {self.tool_kind(n) for n in numbers}
        return (min(numbers), kinds.pop()) if len(kinds) == 1 else None

    def spelling(self, span: Span) -> str:
        """The text at a span as the user wrote it."""
        return self.program.source.line_text(span.line)[span.column - 1 : span.end_column - 1]

    def error(self, message: str, span: Span | None, hint: str | None = None) -> None:
        self.out.append(Diagnostic("error", message, span, hint=hint))

    def warning(self, message: str, span: Span | None, hint: str | None = None) -> None:
        self.out.append(Diagnostic("warning", message, span, hint=hint))

    def run(self) -> list[Diagnostic]:
        program = self.program
        defined_anywhere: dict[str, Span] = {}
        for line in program.lines:
            fact = _defined(line.statement)
            if fact is not None and fact not in defined_anywhere:
                defined_anywhere[fact] = line.statement.span
        into_loops = _jumps_into_loops(program)
        for i, head in into_loops.items():
            self.jump_into_loop(program.lines[i].statement, head)
        facts = _Facts(program, into_loops)
        for i in _returns_without_gosub(program, into_loops):
            self.error(
                "RETURN without GOSUB: a path from the start reaches it with no subroutine to return from",
                program.lines[i].statement.span,
                hint="end the main program with END before its subroutines",
            )
        if any(isinstance(line.statement, ast.Tcp) for line in program.lines):
            self.active_tools = _ActiveTools(program, facts.successors, self.start_tool)
        configs = None
        if any(isinstance(line.statement, ast.Ftrack) for line in program.lines):
            configs = _Configs(program, facts.successors)
        for i, line in enumerate(program.lines):
            stmt = line.statement
            self.index = i
            rules = values.argument_rules(stmt, self.context)
            exprs = _expressions(stmt, rules)
            refs, offsets = _location_uses(stmt, exprs)
            if offsets:  # SHIFT offsets are values of the statement too
                rules = rules + [(expr, rule) for expr, rule in offsets]
                exprs = exprs + tuple(expr for expr, _ in offsets)
            self.local(stmt, exprs, rules)
            if facts.reachable(i):
                self.flow(stmt, exprs, functools.partial(facts.holds, i), defined_anywhere, refs)
                if isinstance(stmt, ast.Ftrack) and configs is not None:
                    in_force = configs.at(i)
                    if in_force is not None:
                        self.ftrack_values(stmt, in_force)
        self.out.sort(key=lambda d: (d.span.line, d.span.column) if d.span else (0, 0))
        return self.out

    # ------------------------------------------------------------ one statement

    def local(
        self, stmt: ast.Statement, exprs: tuple[ast.Expr, ...], rules: list[tuple[ast.Expr, values.Rule | None]]
    ) -> None:
        for expr in exprs:
            kind = type(expr)
            if kind is ast.Number:  # the common case, as expression() would check it
                if not math.isfinite(expr.value):  # type: ignore[union-attr]
                    self.error("number too large", expr.span)
            elif kind is not ast.Variable:
                self.expression(expr)
        # FTRACK's values depend on the FSEL and MAXSP in force: ftrack_values checks them
        self.in_range(rules)
        self.force_channels(stmt, exprs)
        if isinstance(stmt, ast.Tcp):
            if stmt.tool < 1:
                self.error(f"tool {stmt.tool} does not exist: tools are numbered from 1", stmt.tool_span)
            self.tool_approach(stmt)
        elif isinstance(stmt, ast.Fsel):
            self.fsel(stmt)
        elif isinstance(stmt, ast.Signal):
            if stmt.signal == 0:
                self.error(
                    "output 0 does not exist: outputs are numbered from 1",
                    stmt.span,
                    hint="SIGNAL -n switches output n off, and -0 could not",
                )
        elif isinstance(stmt, (ast.Goto, ast.IfGoto, ast.Gosub)) and stmt.label not in self.program.labels:
            self.error(
                f"{'GOSUB' if isinstance(stmt, ast.Gosub) else 'GOTO'} {stmt.label}: no such label",
                stmt.label_span,
                hint="a label is the number at the start of a line",
            )
        elif isinstance(stmt, ast.For) and stmt.step is not None:
            step = _constant(stmt.step)
            problem = None if step is None else values.for_step_problem(step)
            if problem is not None:
                self.error(problem, stmt.step.span)

    def jump_into_loop(self, stmt: ast.Statement, head: int) -> None:
        """The error of a jump from outside the loop at ``head`` into its body."""
        program = self.program
        assert isinstance(stmt, (ast.Goto, ast.IfGoto, ast.Gosub))  # _jumps_into_loops finds only these
        loop = program.lines[head].statement
        word = ast.keyword(loop)
        jump = "GOSUB" if isinstance(stmt, ast.Gosub) else "GOTO"
        self.error(
            f"{jump} {stmt.label} jumps into the {word} loop of lines "
            f"{loop.span.line} to {program.lines[program.loops[head]].statement.span.line} from outside it",
            stmt.label_span,
            hint=f"a loop is entered at its {word} line: label that line, or move the label out of the loop",
        )

    def expression(self, expr: ast.Expr) -> None:
        for e in _walk(expr):
            if isinstance(e, ast.Number) and not math.isfinite(e.value):
                self.error("number too large", e.span)
            elif isinstance(e, ast.Binary) and e.op == "/" and _constant(e.right) == 0 and _constant(e.left) is None:
                self.error(f"division by zero: {self.spelling(e.left.span) or 'a value'} / 0", e.span)
        problems: list[tuple[str, Span]] = []
        _constant(expr, problems)
        for message, span in problems:
            self.error(message, span)

    def in_range(self, rules: list[tuple[ast.Expr, values.Rule | None]]) -> None:
        """Constant arguments against their rules."""
        for expr, rule in rules:
            if rule is None:
                continue
            v = _constant(expr)
            if v is not None:
                problem = values.out_of_range(v, rule)
                if problem is not None:
                    self.error(problem, expr.span)

    def ftrack_values(
        self, stmt: ast.Ftrack, configs: frozenset[tuple[tuple[int, ...] | None, tuple[float, float] | None]]
    ) -> None:
        """FTRACK's constant values under every FSEL and MAXSP that can be in force here."""
        for k, expr in enumerate(stmt.values):
            v = _constant(expr)
            if v is None:
                continue
            failed: list[tuple[float, str]] = []
            passes = False
            for config in configs:
                if config[0] is None:
                    continue  # no FSEL on this path: the FTRACK error says so
                rule = self.ftrack_rules(config)[k]
                problem = None if rule is None else values.out_of_range(v, rule)
                if problem is None:
                    passes = True
                else:
                    failed.append((rule.high if rule is not None and rule.high is not None else math.inf, problem))
            if not failed:
                continue
            failed.sort()
            if not passes:
                # the largest limit of any path: the value exceeds even that one
                self.error(failed[-1][1], expr.span)
            else:
                self.warning(
                    failed[0][1] + " on some paths to this line",
                    expr.span,
                    hint="the FSEL or MAXSP in force differs between the paths that reach this FTRACK; "
                    "the run checks the one in force",
                )

    def ftrack_rules(self, config: _Config) -> list[values.Rule | None]:
        """FTRACK's six rules under one FSEL/MAXSP pair (a program has few pairs)."""
        rules = self._ftrack_rules.get(config)
        if rules is None:
            context = values.Context(config[0], config[1], self.sensor_range)
            rules = self._ftrack_rules[config] = [values.ftrack_rule(k, context) for k in range(6)]
        return rules

    def force_channels(self, stmt: ast.Statement, exprs: tuple[ast.Expr, ...]) -> None:
        """A direction FORCE reads must be measured by a channel of the cell's sensor."""
        measured = self.sensor_channels
        if measured is None:
            return
        active = self.active_tool()
        if active is None:
            return
        components = DIRECTION_COMPONENTS[active[1][0]]
        for _, direction, word, _ in _force_readings(stmt, exprs):
            component = COMPONENTS[components[direction]]
            if component not in measured:
                self.error(
                    f"FORCE {self.spelling(word)}: no channel of the sensor measures {component}; "
                    f"the cell's sensor measures {' '.join(measured)}",
                    word,
                    hint="FORCE reads the channel that measures the direction's component (cell key sensor.channels)",
                )

    def tool_approach(self, stmt: ast.Tcp) -> None:
        """A tool whose approach axis does not point away from the flange along the tool."""
        pose = [_constant(e) for e in stmt.pose]
        if any(v is None for v in pose):
            return
        x, y, z, roll, pitch, yaw = (float(v) for v in pose)  # type: ignore[arg-type]
        length = math.sqrt(x * x + y * y + z * z)
        if length == 0.0:
            return  # a tool at the flange has no direction of its own
        approach, face = self.tool_kind(stmt.tool)
        axis = _tool_axis(roll, pitch, yaw, *approach_axis(approach))
        along = (axis[0] * x + axis[1] * y + axis[2] * z) / length
        if along >= math.cos(math.radians(APPROACH_TOLERANCE_DEG)):
            return
        span = stmt.pose[0].span.to(stmt.pose[-1].span)
        reach = (x / length, y / length, z / length)
        suggestion = _approach_suggestion(stmt.tool, x, y, z, approach)
        key = f"tools.{stmt.tool if stmt.tool in self.tools else 1}.approach"
        other = _axis_along(roll, pitch, yaw, reach)
        name, shown = approach.lstrip("-"), _approach_text(approach)
        hint = f"the tool face is {_face_text(face, approach)} (docs/world.md); "
        hint += f"turn tool {name} onto the tool's direction"
        hint += f": {suggestion}" if suggestion else " with roll, pitch, yaw"
        if other is not None:
            hint += f', or make tool {other} its approach axis: {key} = "{other}" in the cell'
        self.warning(
            f"tool {stmt.tool} cannot press on the work: it presses along tool {shown} ({key}), and this TCP's "
            f"{shown} points {_direction_text(axis)} while the tool reaches {_direction_text(reach)}",
            span,
            hint=hint,
        )

    def fsel(self, stmt: ast.Fsel) -> None:
        seen: dict[int, int] = {}
        active = self.active_tool()
        not_pressable = {} if active is None else _not_pressable(*active[1])
        for k, (s, span) in enumerate(zip(stmt.selection, stmt.value_spans, strict=True)):
            channel = abs(s)
            if channel == 0:
                continue
            if channel > self.channels:
                self.error(
                    f"FSEL channel {channel}: the sensor has {self.channels} channels",
                    span,
                    hint=f"channels are numbered 1 to {self.channels}; 0 = position control",
                )
            elif channel in seen:
                self.warning(f"FSEL channel {channel} is selected for two directions", span)
            elif k not in not_pressable:  # (a direction the tool cannot press is warned below)
                self.fsel_wiring(k, channel, span, active)
            seen.setdefault(channel, k)
            if active is not None and k in not_pressable:
                number, (approach, face) = active
                name, shown = approach.lstrip("-"), _approach_text(approach)
                axis, _ = approach_axis(approach)
                if face == "ball" and k >= 3:
                    self.warning(
                        f"FSEL {not_pressable[k]} cannot work: tool {number} is a ball, whose contact force "
                        "passes through its centre (no torque to push)",
                        span,
                        hint=f"control the force along {name} only and keep roll, pitch and yaw under position "
                        f"control (FSEL {_press_selection(axis, ball=True)})",
                    )
                    continue
                self.warning(
                    f"FSEL {not_pressable[k]} cannot work: tool {number} presses along tool {shown} only",
                    span,
                    hint=f"the tool face is {_face_text(face, approach)} (docs/world.md): control the force "
                    f"along {name}"
                    + ("" if face == "ball" else " and the torques pitch and yaw")
                    + f" (FSEL {_press_selection(axis, ball=face == 'ball')}), and make tool {name} the "
                    "approach axis in TCP",
                )

    def fsel_wiring(self, direction: int, channel: int, span: Span, active: tuple[int, tuple[str, str]] | None) -> None:
        """FSEL's value in a direction names the A/D channel the loop reads as that
        direction's force: a channel that measures another component (cell key
        sensor.channels) makes the loop push one way on a force felt another."""
        measured = self.sensor_channels
        if measured is None or active is None or channel > len(measured):
            return
        wanted = COMPONENTS[DIRECTION_COMPONENTS[active[1][0]][direction]]
        if measured[channel - 1] == wanted:
            return
        name = DIRECTIONS[direction]
        right = (
            f"{name} needs channel {measured.index(wanted) + 1}" if wanted in measured else f"none measures {wanted}"
        )
        self.warning(
            f"FSEL {name} reads channel {channel}, which measures {measured[channel - 1]}, not {wanted}: "
            f"the loop would control {name} with a force it does not act on",
            span,
            hint=f"the sensor's channels measure {' '.join(measured)} (cell key sensor.channels); {right}",
        )

    # ------------------------------------------------------------ control flow

    def flow(
        self,
        stmt: ast.Statement,
        exprs: tuple[ast.Expr, ...],
        holds: Callable[[str], bool],
        anywhere: dict[str, Span],
        locations: list[ast.LocationRef],
    ) -> None:
        reported: set[str] = set()
        for expr in exprs:
            if type(expr) is ast.Number:  # no variables in it
                continue
            for e in _walk(expr):
                if isinstance(e, ast.Variable) and not holds("V" + e.name) and e.name not in reported:
                    reported.add(e.name)
                    name = self.spelling(e.span) or e.name
                    if "V" + e.name in anywhere:
                        self.error(
                            f"variable {name} is used before it is given a value",
                            e.span,
                            hint="a path from the start reaches here without assigning it",
                        )
                    else:
                        self.error(
                            f"variable {name} is used but never given a value",
                            e.span,
                            hint=f"give it one first: {name} = ...",
                        )
        reported_locations: set[str] = set()
        for loc in locations:
            if holds("L" + loc.name) or loc.name in self.cell_locations or loc.name in reported_locations:
                continue
            reported_locations.add(loc.name)
            name = self.spelling(loc.span) or loc.name
            if "L" + loc.name in anywhere:
                self.error(
                    f"location {name} is used before it is defined",
                    loc.span,
                    hint="a path from the start reaches here without POINT or HERE defining it",
                )
            else:
                self.error(
                    f"location {name} is used but never defined",
                    loc.span,
                    hint="define it with POINT or HERE, or in the cell file's [locations]",
                )
        if isinstance(stmt, ast.Ftrack):
            if not holds(_FSEL):
                earlier = _FSEL in anywhere and anywhere[_FSEL].line < stmt.span.line
                self.error(
                    "FTRACK needs an FSEL before it",
                    stmt.span,
                    hint="FSEL chooses the force-controlled directions; "
                    + ("a path from the start reaches here without one" if earlier else "put one before it"),
                )
            if not holds(_CALIBRATED):
                self.warning(
                    "FTRACK before CALIBRATE FS",
                    stmt.span,
                    hint="CALIBRATE FS zeroes the sensor and activates the adaptation",
                )
        if not holds(_CALIBRATED):
            for what, _, _, span in _force_readings(stmt, exprs):
                if what == "FORCE(d)":
                    what = self.spelling(span) or what  # as written: FORCE(Y)
                self.warning(
                    f"{what} before CALIBRATE FS on some path to this line",
                    span,
                    hint="until CALIBRATE FS the reading holds the sensor's offset and the tool's weight",
                )


def check(
    program: ast.Program,
    *,
    locations: Collection[str] = (),
    channels: int = 3,
    sensor_range: tuple[float, float] | None = None,
    sensor_channels: tuple[str, ...] | None = None,
    tools: Mapping[int, tuple[str, str]] | None = None,
    start_tool: int = 1,
) -> list[Diagnostic]:
    """Semantic errors and warnings of a program, sorted by position.

    ``locations``: the location names the cell defines (upper-case names or digit
    strings); ``channels``: the number of A/D channels of the cell's force sensor;
    ``sensor_range``: its range (N, Nm), against which constant FTRACK forces are
    checked (None: not checked here; the run checks them); ``sensor_channels``: the
    component each channel measures (``fy``, ``mx`` ...), against which the directions
    FORCE reads are checked (None: not checked here; the run checks them); ``tools``:
    (approach, face) of each tool of the cell (``("y", "disc")``: the paper's tool), by
    which the TCP, FSEL and FORCE directions are checked (None: tool 1 is the paper's);
    ``start_tool``: the tool active when the program starts (1 for a run; the teach
    session's RUN starts with the tool its robot holds).
    """
    return _Checker(program, locations, channels, sensor_range, sensor_channels, tools, start_tool).run()
