"""Semantic checks of a parsed RRL program.

:func:`check` returns every error and warning it finds, sorted by position. It knows
nothing about lark and runs nothing: the checks are on the AST and its control flow.

Control flow: each statement goes on to the next one, except ``GOTO`` (to its label),
``IF ... THEN GOTO`` (to its label or the next one) and ``END`` (stops). A fact such as
"an FSEL has run", "location P is defined" or "variable N has a value" holds at a
statement when it holds on *every* path from the start of the program to it (a
forward must-analysis). Statements no path reaches are not checked for these facts.
"""

from __future__ import annotations

import math
from typing import Callable, Collection, Iterator

from rrl.errors import Diagnostic, Span
from rrl.lang import ast

__all__ = ["check"]

_FSEL = "\0FSEL"  # facts that are not names (names never hold NUL)
_CALIBRATED = "\0CAL"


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


def _constant(expr: ast.Expr) -> float | None:
    """The value of an expression without variables (None if it has some, or fails)."""
    if isinstance(expr, ast.Number):
        return expr.value
    if isinstance(expr, ast.Variable):
        return None
    if isinstance(expr, ast.Negate):
        v = _constant(expr.operand)
        return None if v is None else -v
    left, right = _constant(expr.left), _constant(expr.right)
    if left is None or right is None:
        return None
    if expr.op == "+":
        return left + right
    if expr.op == "-":
        return left - right
    if expr.op == "*":
        return left * right
    return None if right == 0 else left / right


_NO_EXPRESSIONS: tuple[ast.Expr, ...] = ()
# The expressions of each statement type, by exact type (the common case, and cheaper
# than the isinstance chain of _expressions_of, which handles any other class).
_EXPRESSIONS_BY_TYPE: dict[type, Callable[[ast.Statement], tuple[ast.Expr, ...]]] = {
    ast.Maxsp: lambda s: (s.linear, s.rotational),  # type: ignore[attr-defined]
    ast.Speed: lambda s: (s.percent,),  # type: ignore[attr-defined]
    ast.Tcp: lambda s: s.pose,  # type: ignore[attr-defined]
    ast.Point: lambda s: s.pose or (),  # type: ignore[attr-defined]
    ast.Appro: lambda s: s.offset,  # type: ignore[attr-defined]
    ast.Depart: lambda s: s.offset,  # type: ignore[attr-defined]
    ast.Ftrack: lambda s: s.values + ((s.until.seconds,) if isinstance(s.until, ast.UntilTime) else ()),  # type: ignore
    ast.Delay: lambda s: (s.seconds,),  # type: ignore[attr-defined]
    ast.IfGoto: lambda s: (s.left, s.right),  # type: ignore[attr-defined]
    ast.Assign: lambda s: (s.value,),  # type: ignore[attr-defined]
}
for _cls in (ast.Here, ast.Move, ast.Home, ast.Calibrate, ast.Fsel, ast.Signal, ast.WaitSignal, ast.Goto, ast.End):
    _EXPRESSIONS_BY_TYPE[_cls] = lambda s: _NO_EXPRESSIONS
del _cls


def _expressions(stmt: ast.Statement) -> tuple[ast.Expr, ...]:
    get = _EXPRESSIONS_BY_TYPE.get(type(stmt))
    return get(stmt) if get is not None else _expressions_of(stmt)


def _expressions_of(stmt: ast.Statement) -> tuple[ast.Expr, ...]:
    if isinstance(stmt, ast.Maxsp):
        return (stmt.linear, stmt.rotational)
    if isinstance(stmt, ast.Speed):
        return (stmt.percent,)
    if isinstance(stmt, ast.Tcp):
        return stmt.pose
    if isinstance(stmt, ast.Point):
        return stmt.pose or ()
    if isinstance(stmt, (ast.Appro, ast.Depart)):
        return stmt.offset
    if isinstance(stmt, ast.Ftrack):
        return stmt.values + ((stmt.until.seconds,) if isinstance(stmt.until, ast.UntilTime) else ())
    if isinstance(stmt, ast.Delay):
        return (stmt.seconds,)
    if isinstance(stmt, ast.IfGoto):
        return (stmt.left, stmt.right)
    if isinstance(stmt, ast.Assign):
        return (stmt.value,)
    return ()


def _used_location(stmt: ast.Statement) -> ast.LocationRef | None:
    if isinstance(stmt, (ast.Move, ast.Appro)):
        return stmt.target
    if isinstance(stmt, ast.Point):
        return stmt.copy_of
    return None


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
    return None


def _successors(program: ast.Program, i: int) -> tuple[int, ...]:
    stmt = program.lines[i].statement
    if isinstance(stmt, ast.End):
        return ()
    if isinstance(stmt, ast.Goto):
        target = program.labels.get(stmt.label)
        return () if target is None else (target,)
    if isinstance(stmt, ast.IfGoto):
        target = program.labels.get(stmt.label)
        return (i + 1,) if target is None else (i + 1, target)
    return (i + 1,)


class _Facts:
    """For each statement, the facts holding on every path to it (None: unreachable).

    A set of facts is an int used as a bit set (bit k = fact k), so that unions,
    intersections and comparisons stay cheap when a program defines thousands of
    locations.
    """

    def __init__(self, program: ast.Program) -> None:
        n = len(program.lines)
        self.bit: dict[str, int] = {}
        gen = [0] * n
        for i, line in enumerate(program.lines):
            fact = _defined(line.statement)
            if fact is not None:
                gen[i] = 1 << self.bit.setdefault(fact, len(self.bit))
        successors = [_successors(program, i) for i in range(n)]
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
                    old = facts[s]
                    new = after if old is None else old & after
                    if new != old:
                        facts[s] = new
                        if s <= i:
                            changed = True
        self.facts = facts

    def holds(self, i: int, fact: str) -> bool:
        """Whether ``fact`` holds before statement i (which must be reachable)."""
        k = self.bit.get(fact)
        before = self.facts[i]
        return k is not None and before is not None and (before >> k) & 1 == 1

    def reachable(self, i: int) -> bool:
        return self.facts[i] is not None


class _Checker:
    def __init__(self, program: ast.Program, locations: Collection[str], channels: int) -> None:
        self.program = program
        self.cell_locations = frozenset(locations)
        self.channels = channels
        self.out: list[Diagnostic] = []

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
        facts = _Facts(program)
        for i, line in enumerate(program.lines):
            stmt = line.statement
            exprs = _expressions(stmt)
            self.local(stmt, exprs)
            if facts.reachable(i):
                self.flow(stmt, exprs, lambda fact, i=i: facts.holds(i, fact), defined_anywhere)
        self.out.sort(key=lambda d: (d.span.line, d.span.column) if d.span else (0, 0))
        return self.out

    # ------------------------------------------------------------ one statement

    def local(self, stmt: ast.Statement, exprs: tuple[ast.Expr, ...]) -> None:
        for expr in exprs:
            kind = type(expr)
            if kind is ast.Number:  # the common case, as expression() would check it
                if not math.isfinite(expr.value):  # type: ignore[union-attr]
                    self.error("number too large", expr.span)
            elif kind is not ast.Variable:
                self.expression(expr)
        if isinstance(stmt, ast.Maxsp):
            self.positive(stmt.linear, "MAXSP translational speed", "mm/s")
            self.positive(stmt.rotational, "MAXSP rotational speed", "deg/s")
        elif isinstance(stmt, ast.Speed):
            v = _constant(stmt.percent)
            if v is not None and math.isfinite(v) and not 0 < v <= 100:
                self.error(f"SPEED {v:g} is out of range: 0 < SPEED <= 100 (percent of MAXSP)", stmt.percent.span)
        elif isinstance(stmt, ast.Tcp):
            if stmt.tool < 1:
                self.error(f"tool {stmt.tool} does not exist: tools are numbered from 1", stmt.tool_span)
        elif isinstance(stmt, ast.Fsel):
            self.fsel(stmt)
        elif isinstance(stmt, ast.Ftrack):
            if isinstance(stmt.until, ast.UntilTime):
                self.positive(stmt.until.seconds, "UNTIL TIME", "s")
        elif isinstance(stmt, ast.Delay):
            v = _constant(stmt.seconds)
            if v is not None and math.isfinite(v) and v < 0:
                self.error(f"DELAY {v:g} is out of range: DELAY >= 0 (seconds)", stmt.seconds.span)
        elif isinstance(stmt, ast.Signal):
            if stmt.signal == 0:
                self.error("output 0 does not exist: outputs are numbered from 1", stmt.span,
                           hint="SIGNAL -n switches output n off, and -0 could not")
        elif isinstance(stmt, (ast.Goto, ast.IfGoto)):
            if stmt.label not in self.program.labels:
                self.error(f"GOTO {stmt.label}: no such label", stmt.label_span,
                           hint="a label is the number at the start of a line")

    def expression(self, expr: ast.Expr) -> None:
        for e in _walk(expr):
            if isinstance(e, ast.Number) and not math.isfinite(e.value):
                self.error("number too large", e.span)
            elif isinstance(e, ast.Binary) and e.op == "/" and _constant(e.right) == 0:
                self.error("division by zero", e.span)

    def positive(self, expr: ast.Expr, what: str, unit: str) -> None:
        v = _constant(expr)
        if v is not None and math.isfinite(v) and v <= 0:
            self.error(f"{what} {v:g} is out of range: it must be > 0 ({unit})", expr.span)

    def fsel(self, stmt: ast.Fsel) -> None:
        seen: dict[int, int] = {}
        for k, (s, span) in enumerate(zip(stmt.selection, stmt.value_spans)):
            channel = abs(s)
            if channel == 0:
                continue
            if channel > self.channels:
                self.error(f"FSEL channel {channel}: the sensor has {self.channels} channels", span,
                           hint=f"channels are numbered 1 to {self.channels}; 0 = position control")
            elif channel in seen:
                self.warning(f"FSEL channel {channel} is selected for two directions", span)
            seen.setdefault(channel, k)

    # ------------------------------------------------------------ control flow

    def flow(self, stmt: ast.Statement, exprs: tuple[ast.Expr, ...], holds: Callable[[str], bool],
             anywhere: dict[str, Span]) -> None:
        reported: set[str] = set()
        for expr in exprs:
            if type(expr) is ast.Number:  # no variables in it
                continue
            for e in _walk(expr):
                if isinstance(e, ast.Variable) and not holds("V" + e.name) and e.name not in reported:
                    reported.add(e.name)
                    name = self.spelling(e.span) or e.name
                    if "V" + e.name in anywhere:
                        self.error(f"variable {name} is used before it is given a value", e.span,
                                   hint="a path from the start reaches here without assigning it")
                    else:
                        self.error(f"variable {name} is used but never given a value", e.span,
                                   hint=f"give it one first: {name} = ...")
        loc = _used_location(stmt)
        if loc is not None and not holds("L" + loc.name) and loc.name not in self.cell_locations:
            name = self.spelling(loc.span) or loc.name
            if "L" + loc.name in anywhere:
                self.error(f"location {name} is used before it is defined", loc.span,
                           hint="a path from the start reaches here without POINT or HERE defining it")
            else:
                self.error(f"location {name} is used but never defined", loc.span,
                           hint="define it with POINT or HERE, or in the cell file's [locations]")
        if isinstance(stmt, ast.Ftrack):
            if not holds(_FSEL):
                earlier = _FSEL in anywhere and anywhere[_FSEL].line < stmt.span.line
                self.error("FTRACK needs an FSEL before it", stmt.span,
                           hint="FSEL chooses the force-controlled directions; "
                           + ("a path from the start reaches here without one" if earlier else "put one before it"))
            if not holds(_CALIBRATED):
                self.warning("FTRACK before CALIBRATE FS", stmt.span,
                             hint="CALIBRATE FS zeroes the sensor and activates the adaptation")


def check(program: ast.Program, *, locations: Collection[str] = (), channels: int = 3) -> list[Diagnostic]:
    """Semantic errors and warnings of a program, sorted by position.

    ``locations``: the location names the cell defines (upper-case names or digit
    strings); ``channels``: the number of A/D channels of the cell's force sensor.
    """
    return _Checker(program, locations, channels).run()
