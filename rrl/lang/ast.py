"""AST of RRL programs: frozen dataclasses, each carrying the span it came from.

The parser builds these; the checker, the interpreter and the teach session read them.
Nothing here knows about lark. Units are those of the language: mm, degrees, seconds,
N, Nm (see docs/language.md).

Names (variables, locations given by identifier) are stored upper-case: RRL, like VAL,
is case-insensitive. Locations named by a number are stored as the decimal digits
("1", "20").
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from rrl.errors import Source, Span

# ---------------------------------------------------------------- expressions


@dataclass(frozen=True, slots=True)
class Number:
    value: float
    span: Span


@dataclass(frozen=True, slots=True)
class Variable:
    name: str  # upper-case
    span: Span


@dataclass(frozen=True, slots=True)
class Negate:
    operand: Expr
    span: Span


BinaryOperator = Literal["+", "-", "*", "/"]


@dataclass(frozen=True, slots=True)
class Binary:
    op: BinaryOperator
    left: Expr
    right: Expr
    span: Span


@dataclass(frozen=True, slots=True)
class ForceReading:
    """FORCE(d): the calibrated force sensor's reading in direction d now (N or Nm);
    ``direction`` 0..5 for x y z roll pitch yaw (rrl.control.force.DIRECTIONS)."""

    direction: int
    direction_span: Span
    span: Span


#: The component functions, in the order of a pose's six numbers (x y z mm, roll pitch
#: yaw deg: what ``POINT p = x y z roll pitch yaw`` writes and WHERE shows).
COMPONENTS = ("DX", "DY", "DZ", "ROLL", "PITCH", "YAW")
ComponentName = Literal["DX", "DY", "DZ", "ROLL", "PITCH", "YAW"]


@dataclass(frozen=True, slots=True)
class Component:
    """DX(loc) DY(loc) DZ(loc) (mm), ROLL(loc) PITCH(loc) YAW(loc) (deg): one number of
    a location's pose, base frame, fixed-axis roll pitch yaw (docs/language.md)."""

    name: ComponentName
    location: Location
    span: Span

    @property
    def index(self) -> int:
        """Its place among the pose's six numbers (0 = x ... 5 = yaw)."""
        return COMPONENTS.index(self.name)


Expr = Number | Variable | Negate | Binary | ForceReading | Component

Comparison = Literal["=", "<>", "<", ">", "<=", ">="]

# ---------------------------------------------------------------- statements


@dataclass(frozen=True, slots=True)
class LocationRef:
    """A location named by a number ("1") or an identifier ("START")."""

    name: str
    span: Span


# ---------------------------------------------------------------- location expressions
# Wherever a statement reads a location (MOVE TO, MOVES TO, APPRO TO, POINT p = ..., the
# component functions) it takes a location expression: a name or number (LocationRef),
# HERE, SHIFT, a compound a:b or INVERSE (docs/language.md, "Locations").


@dataclass(frozen=True, slots=True)
class CurrentPose:
    """HERE as a value: the current pose of the active tool."""

    span: Span


@dataclass(frozen=True, slots=True)
class Shift:
    """SHIFT(loc BY dx, dy, dz): loc translated in the base frame by dx dy dz mm (VAL II)."""

    location: Location
    offset: tuple[Expr, ...]  # 3
    span: Span


@dataclass(frozen=True, slots=True)
class Compound:
    """frame:relative: ``relative`` expressed in the frame of ``frame``, T = T_frame @ T_relative (V+)."""

    frame: Location
    relative: Location
    span: Span


@dataclass(frozen=True, slots=True)
class Inverse:
    """INVERSE(loc): the inverse transformation of loc (V+)."""

    location: Location
    span: Span


Location = LocationRef | CurrentPose | Shift | Compound | Inverse


@dataclass(frozen=True, slots=True)
class Maxsp:
    """MAXSP = v_lin v_rot: maximal speeds, mm/s and deg/s."""

    linear: Expr
    rotational: Expr
    span: Span


@dataclass(frozen=True, slots=True)
class Speed:
    """SPEED = pct: actual speed, percent of MAXSP."""

    percent: Expr
    span: Span


@dataclass(frozen=True, slots=True)
class Tcp:
    """TCP n = x y z roll pitch yaw: tool n in the flange frame (mm, deg); makes it active."""

    tool: int
    tool_span: Span
    pose: tuple[Expr, ...]  # 6
    span: Span


@dataclass(frozen=True, slots=True)
class Point:
    """POINT p = x y z roll pitch yaw (base frame, mm, deg), or POINT p = loc (a copy of
    a location expression's pose: q, SHIFT(q BY ...), a:b, ...)."""

    location: LocationRef
    pose: tuple[Expr, ...] | None  # 6 values, or None for a copy
    copy_of: Location | None
    span: Span


@dataclass(frozen=True, slots=True)
class Here:
    """HERE p: record the current TCP pose as location p."""

    location: LocationRef
    span: Span


@dataclass(frozen=True, slots=True)
class Move:
    """MOVE TO p (joint-interpolated) or MOVES TO p (straight line, straight=True)."""

    target: Location
    straight: bool
    span: Span
    until: UntilForce | None = None


@dataclass(frozen=True, slots=True)
class Appro:
    """APPRO TO p FOR dx dy dz [droll dpitch dyaw]: p shifted in tool coordinates."""

    target: Location
    offset: tuple[Expr, ...]  # 3 or 6
    span: Span
    until: UntilForce | None = None


@dataclass(frozen=True, slots=True)
class Depart:
    """DEPART FOR dx dy dz [droll dpitch dyaw]: from the current pose, in tool coordinates."""

    offset: tuple[Expr, ...]  # 3 or 6
    span: Span
    until: UntilForce | None = None


@dataclass(frozen=True, slots=True)
class Home:
    span: Span


@dataclass(frozen=True, slots=True)
class Calibrate:
    """CALIBRATE FS: zero the force sensor; activates the adaptation."""

    span: Span


@dataclass(frozen=True, slots=True)
class Fsel:
    """FSEL s1..s6: 0 = position control, |s| = A/D channel, s < 0 = reversed sign."""

    selection: tuple[int, ...]  # 6
    value_spans: tuple[Span, ...]  # 6, one per value, for channel errors
    span: Span


@dataclass(frozen=True, slots=True)
class UntilSignal:
    signal: int
    span: Span


@dataclass(frozen=True, slots=True)
class UntilTime:
    seconds: Expr
    span: Span


@dataclass(frozen=True, slots=True)
class UntilForce:
    """UNTIL FORCE d op v: the motion stops when FORCE(d) op v holds (a guarded motion);
    ``direction`` 0..5 for x y z roll pitch yaw, ``op`` one of > < >= <=."""

    direction: int
    direction_span: Span
    op: Comparison
    threshold: Expr
    span: Span


Until = UntilSignal | UntilTime | UntilForce


@dataclass(frozen=True, slots=True)
class Ftrack:
    """FTRACK c1..c6 [UNTIL ...]: mm/s or deg/s where position-, N or Nm where force-controlled."""

    values: tuple[Expr, ...]  # 6
    until: Until | None
    span: Span


@dataclass(frozen=True, slots=True)
class Delay:
    seconds: Expr
    span: Span


@dataclass(frozen=True, slots=True)
class Signal:
    """SIGNAL n (output n on) / SIGNAL -n (off)."""

    signal: int
    on: bool
    span: Span


@dataclass(frozen=True, slots=True)
class WaitSignal:
    """WAIT SIG n (wait until input n is on) / WAIT SIG -n (until it is off)."""

    signal: int
    on: bool
    span: Span


@dataclass(frozen=True, slots=True)
class Goto:
    label: int
    label_span: Span
    span: Span


@dataclass(frozen=True, slots=True)
class IfGoto:
    """IF left op right THEN GOTO label."""

    left: Expr
    op: Comparison
    right: Expr
    label: int
    label_span: Span
    span: Span


@dataclass(frozen=True, slots=True)
class Assign:
    """name = expr: a numeric variable."""

    name: str  # upper-case
    value: Expr
    span: Span


@dataclass(frozen=True, slots=True)
class Text:
    """A string literal of PRINT: its characters as the user wrote them, quotes left out."""

    value: str
    span: Span


@dataclass(frozen=True, slots=True)
class Print:
    """PRINT item, item ...: text and values into the run's trace (docs/language.md)."""

    items: tuple[Text | Expr, ...]
    span: Span


@dataclass(frozen=True, slots=True)
class Gosub:
    """GOSUB label: call the subroutine at label; its RETURN goes on after this line."""

    label: int
    label_span: Span
    span: Span


@dataclass(frozen=True, slots=True)
class Return:
    """RETURN: back to the line after the GOSUB that called the subroutine."""

    span: Span


@dataclass(frozen=True, slots=True)
class End:
    span: Span


@dataclass(frozen=True, slots=True)
class For:
    """FOR var = start TO stop [STEP step]: the head of a counted loop closed by END FOR
    (V+). start, stop and step are evaluated once, here; step None is 1."""

    variable: str  # upper-case
    variable_span: Span
    start: Expr
    stop: Expr
    step: Expr | None
    span: Span


@dataclass(frozen=True, slots=True)
class EndFor:
    """END FOR: adds the step to the loop variable and goes back into the body while
    the variable has not passed the limit."""

    span: Span


@dataclass(frozen=True, slots=True)
class While:
    """WHILE left op right DO: the head of a loop closed by END WHILE, tested before
    each pass."""

    left: Expr
    op: Comparison
    right: Expr
    span: Span


@dataclass(frozen=True, slots=True)
class EndWhile:
    """END WHILE: back to the WHILE, which tests again."""

    span: Span


Statement = (
    Maxsp
    | Speed
    | Tcp
    | Point
    | Here
    | Move
    | Appro
    | Depart
    | Home
    | Calibrate
    | Fsel
    | Ftrack
    | Delay
    | Signal
    | WaitSignal
    | Goto
    | IfGoto
    | Assign
    | Print
    | Gosub
    | Return
    | End
    | For
    | EndFor
    | While
    | EndWhile
)

#: The statements that open and close a loop.
LOOP_HEADS = (For, While)
LOOP_ENDS = (EndFor, EndWhile)


@dataclass(frozen=True, slots=True)
class Line:
    """One executable line: its optional listing label and its statement."""

    label: int | None
    statement: Statement

    @property
    def line(self) -> int:
        """1-based physical source line."""
        return self.statement.span.line


@dataclass(frozen=True, slots=True)
class Program:
    """A parsed program. ``lines`` holds only lines with a statement, in source order.

    ``labels`` maps each listing label to the index in ``lines`` where execution goes on
    (a label on a comment or blank line points at the next statement).

    ``loops`` maps the index of each loop head (FOR, WHILE) to the index of the END FOR
    or END WHILE that closes it, and each end to its head (the parser matches them: a
    program whose loops do not nest is refused).
    """

    source: Source
    lines: tuple[Line, ...]
    labels: dict[int, int]
    loops: dict[int, int] = field(default_factory=dict)


# Which statement keyword names each node, for messages and the trace.
KEYWORD: dict[type, str] = {
    Maxsp: "MAXSP",
    Speed: "SPEED",
    Tcp: "TCP",
    Point: "POINT",
    Here: "HERE",
    Appro: "APPRO",
    Depart: "DEPART",
    Home: "HOME",
    Calibrate: "CALIBRATE FS",
    Fsel: "FSEL",
    Ftrack: "FTRACK",
    Delay: "DELAY",
    Signal: "SIGNAL",
    WaitSignal: "WAIT",
    Goto: "GOTO",
    IfGoto: "IF",
    Assign: "=",
    Print: "PRINT",
    Gosub: "GOSUB",
    Return: "RETURN",
    End: "END",
    For: "FOR",
    EndFor: "END FOR",
    While: "WHILE",
    EndWhile: "END WHILE",
}


def keyword(statement: Statement) -> str:
    if isinstance(statement, Move):
        return "MOVES" if statement.straight else "MOVE"
    return KEYWORD[type(statement)]
