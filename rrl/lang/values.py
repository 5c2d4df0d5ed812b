"""The values RRL statements take: what each one is, its unit and its allowed range.

One rule per argument of every statement, in one place, used twice: ``rrl check``
applies it to arguments it can evaluate (constants), the interpreter to every value a
statement uses when it runs (a fault E_PROGRAM at the argument). Arithmetic is checked
here too: :func:`arithmetic` refuses a division by zero and a result that is no longer
a finite number (overflow from finite operands), so NaN and infinity never reach a
statement. Numbers in messages are written by :func:`number` (six significant digits).

Bounds that are not physical limits of the cell are "absurd magnitudes": far beyond
anything the robot can use, they catch a mistyped exponent before it becomes a pose a
hundred kilometres away or a force no sensor measures (docs/language.md, "Values").
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from rrl.lang import ast

__all__ = [
    "ANGLE_LIMIT_DEG",
    "DEFAULT_MAXSP",
    "DEFAULT_SENSOR_RANGE",
    "LENGTH_LIMIT_MM",
    "MAXSP_LIMIT_DEG_S",
    "MAXSP_LIMIT_MM_S",
    "POINT_RESULT",
    "SHIFT_OFFSET",
    "TIME_LIMIT_S",
    "Context",
    "Rule",
    "argument_rules",
    "arithmetic",
    "for_continues",
    "for_step_problem",
    "number",
    "out_of_range",
    "printed",
    "until_force_rule",
]  # fmt: skip

# Absurd magnitudes. The arm's wrist centre reaches 0.90 m (rrl.robot.kinematics
# Arm().reach_m): a coordinate or offset beyond 100 m is a typing error, not a place.
LENGTH_LIMIT_MM = 100_000.0
# A pose needs at most +-180 deg; ten turns leave room for any way of writing one.
ANGLE_LIMIT_DEG = 3600.0
# About eleven and a half days: beyond any run time a cell allows (limits.run_time).
TIME_LIMIT_S = 1_000_000.0
# 100 m/s and 100 turns/s: far beyond the joints' speeds (E_SPEED_LIMIT catches those).
MAXSP_LIMIT_MM_S = 100_000.0
MAXSP_LIMIT_DEG_S = 36_000.0

# MAXSP before the program sets one (the controller's start-up values, docs/controller.md).
DEFAULT_MAXSP = (250.0, 45.0)
# The built-in cell's sensor range (sensor.range N, sensor.range_torque Nm).
DEFAULT_SENSOR_RANGE = (300.0, 20.0)

_DIRECTIONS = ("x", "y", "z", "roll", "pitch", "yaw")


def number(value: float) -> str:
    """A number as messages print it: at most six significant digits, short forms for
    huge and tiny ones (1e+300), ``nan`` and ``inf`` as such."""
    return f"{value:.6g}"


def printed(parts: Sequence[str | float]) -> str:
    """What PRINT writes for its items: a text as written, a value as :func:`number`
    writes it (-0 as 0), the items separated by one blank (docs/language.md, PRINT)."""
    return " ".join(part if isinstance(part, str) else number(part + 0.0) for part in parts)


@dataclass(frozen=True)
class Rule:
    """What one value is and the range it must lie in.

    ``what``: its name in a message ("MAXSP translational speed"); ``unit``: "mm/s"
    ("" for plain numbers); ``low``/``high``: bounds (None: none); ``low_open``: the low
    bound itself is not allowed (> rather than >=); ``symmetric``: -high <= value <=
    high; ``limit``: what sets the high bound, said when a value exceeds it ("the MAXSP
    in force here"); ``symbol``: the value's name in the range ("v_rot"; default
    ``what``); ``note``: said with every message ("percent of MAXSP")."""

    what: str
    unit: str = ""
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    symmetric: bool = False
    limit: str | None = None
    symbol: str | None = None
    note: str | None = None


def _with_unit(value: float, unit: str) -> str:
    return f"{number(value)} {unit}" if unit else number(value)


def out_of_range(value: float, rule: Rule) -> str | None:
    """The message for a value its rule does not allow, or None when it is allowed."""
    if not math.isfinite(value):
        return f"{rule.what} is {number(value)}: not a finite number"
    magnitude = abs(value) if rule.symmetric else value
    low_bad = rule.low is not None and (value <= rule.low if rule.low_open else value < rule.low)
    high_bad = rule.high is not None and magnitude > rule.high
    if not (low_bad or high_bad):
        return None
    unit = f" {rule.unit}" if rule.unit else ""
    if rule.symmetric and rule.high is not None:
        bound = f"it must lie between {number(-rule.high)} and {number(rule.high)}{unit}"
    else:
        parts = []
        if rule.low is not None:
            parts.append(f"{number(rule.low)} {'<' if rule.low_open else '<='}")
        parts.append(rule.symbol or rule.what)
        if rule.high is not None:
            parts.append(f"<= {number(rule.high)}")
        bound = " ".join(parts) + unit
    why = [rule.note] if rule.note else []
    if high_bad and rule.limit:
        why.append(rule.limit)
    if why:
        bound += f" ({'; '.join(why)})"
    return f"{rule.what} {_with_unit(value, rule.unit)} is out of range: {bound}"


def arithmetic(op: str, left: float, right: float) -> float | str:
    """``left op right``, or the message why it has no value: a division by zero, or a
    result that is not a finite number (the operands always are)."""
    if op == "+":
        result = left + right
    elif op == "-":
        result = left - right
    elif op == "*":
        result = left * right
    else:
        if right == 0:
            return f"division by zero: {number(left)} / 0"
        result = left / right
    if not math.isfinite(result):
        return f"arithmetic overflow: {number(left)} {op} {number(right)} exceeds the largest number, 1.8e+308"
    return result


@dataclass(frozen=True)
class Context:
    """What the rules of a statement depend on: the FSEL and MAXSP in force (None when
    unknown: no FSEL yet, or a MAXSP the checker cannot evaluate) and the cell's
    sensor range (N, Nm; None when unknown)."""

    selection: tuple[int, ...] | None = None
    max_speed: tuple[float, float] | None = DEFAULT_MAXSP
    sensor_range: tuple[float, float] | None = DEFAULT_SENSOR_RANGE  # None: unknown


_ABSURD_LENGTH = "beyond it is absurd: over a hundred times the arm's reach"
_ABSURD_ANGLE = "beyond it is absurd: ten turns"
_ABSURD_TIME = "beyond it is absurd: eleven days"
_ABSURD_SPEED = "beyond it is absurd: far above what the joints can do"


def _pose_rules(keyword: str, prefix: str = "") -> tuple[Rule, ...]:
    lengths = tuple(
        Rule(f"{keyword} {prefix}{n}", "mm", high=LENGTH_LIMIT_MM, symmetric=True, limit=_ABSURD_LENGTH)
        for n in ("x", "y", "z")
    )
    angles = tuple(
        Rule(f"{keyword} {prefix}{n}", "deg", high=ANGLE_LIMIT_DEG, symmetric=True, limit=_ABSURD_ANGLE)
        for n in ("roll", "pitch", "yaw")
    )
    return lengths + angles


_POINT, _TCP = _pose_rules("POINT"), _pose_rules("TCP")
_APPRO, _DEPART = _pose_rules("APPRO offset", "d"), _pose_rules("DEPART offset", "d")
#: SHIFT(loc BY dx, dy, dz): the offsets (mm) have APPRO's rules for dx dy dz.
SHIFT_OFFSET = _pose_rules("SHIFT offset", "d")[:3]
#: POINT p = <location expression>: the position it computes has POINT's rules for x y z
#: (its angles come from a rotation matrix: always within +-180 deg).
POINT_RESULT = _POINT[:3]
_MAXSP = (
    Rule("MAXSP translational speed", "mm/s", low=0.0, high=MAXSP_LIMIT_MM_S, low_open=True, symbol="v_lin",
         limit=_ABSURD_SPEED),
    Rule("MAXSP rotational speed", "deg/s", low=0.0, high=MAXSP_LIMIT_DEG_S, low_open=True, symbol="v_rot",
         limit=_ABSURD_SPEED),
)  # fmt: skip
_SPEED = Rule("SPEED", "%", low=0.0, high=100.0, low_open=True, note="percent of MAXSP")
_DELAY = Rule("DELAY", "s", low=0.0, high=TIME_LIMIT_S, limit=_ABSURD_TIME)
_UNTIL_TIME = Rule("UNTIL TIME", "s", low=0.0, high=TIME_LIMIT_S, low_open=True, limit=_ABSURD_TIME)


def ftrack_rule(direction: int, ctx: Context) -> Rule | None:
    """The rule of FTRACK's value for a direction (0..5, x y z roll pitch yaw): a force
    within the sensor's range where FSEL selects force control, a speed within MAXSP
    where it does not. None: no rule (no FSEL in force; a MAXSP not known)."""
    name = _DIRECTIONS[direction]
    rotation = direction >= 3
    if ctx.selection is None:
        return None
    if ctx.selection[direction] != 0:
        if ctx.sensor_range is None:
            return None
        force_range = ctx.sensor_range[1 if rotation else 0]
        key = "sensor.range_torque" if rotation else "sensor.range"
        return Rule(
            f"FTRACK {'torque about' if rotation else 'force along'} {name}",
            "Nm" if rotation else "N",
            high=force_range,
            symmetric=True,
            limit=f"the force sensor's range, cell key {key}",
        )
    if ctx.max_speed is None:
        return None
    limit = ctx.max_speed[1 if rotation else 0]
    return Rule(
        f"FTRACK {'speed about' if rotation else 'speed along'} {name}",
        "deg/s" if rotation else "mm/s",
        high=limit,
        symmetric=True,
        limit=f"the MAXSP {'rotational' if rotation else 'translational'} speed in force here",
    )


def until_force_rule(until: ast.UntilForce, ctx: Context | None) -> Rule | None:
    """The rule of UNTIL FORCE's threshold: a force (N) or torque (Nm) within the
    sensor's range, which no reading leaves (beyond it a > never holds, a < always
    does). None: the range is not known."""
    if ctx is None or ctx.sensor_range is None:
        return None
    rotation = until.direction >= 3
    key = "sensor.range_torque" if rotation else "sensor.range"
    return Rule(
        f"UNTIL FORCE {_DIRECTIONS[until.direction].upper()} threshold",
        "Nm" if rotation else "N",
        high=ctx.sensor_range[1 if rotation else 0],
        symmetric=True,
        limit=f"the force sensor's range, cell key {key}: no reading goes beyond it",
    )


def _until_force(s: Any, ctx: Context | None) -> list[tuple[ast.Expr, Rule | None]]:
    """The threshold of a statement's UNTIL FORCE, if it has one (always its last value)."""
    until = s.until
    return [(until.threshold, until_force_rule(until, ctx))] if isinstance(until, ast.UntilForce) else []


_NO_RULES: list[tuple[ast.Expr, Rule | None]] = []
# Per statement type (exact type: the checker calls this for every statement). An
# argument with no range of its own (IF's operands, an assigned value) has None: it only
# has to be a finite number, which checked arithmetic already ensures.
_RULES: dict[type, Callable[[Any, Context | None], list[tuple[ast.Expr, Rule | None]]]] = {
    ast.Maxsp: lambda s, ctx: [(s.linear, _MAXSP[0]), (s.rotational, _MAXSP[1])],
    ast.Speed: lambda s, ctx: [(s.percent, _SPEED)],
    ast.Tcp: lambda s, ctx: list(zip(s.pose, _TCP, strict=True)),
    ast.Point: lambda s, ctx: list(zip(s.pose, _POINT, strict=True)) if s.pose is not None else _NO_RULES,
    # An offset of 3 values (x y z) takes the first 3 of the 6 rules: zip stops at the shorter on purpose.
    ast.Appro: lambda s, ctx: list(zip(s.offset, _APPRO, strict=False)) + _until_force(s, ctx),
    ast.Depart: lambda s, ctx: list(zip(s.offset, _DEPART, strict=False)) + _until_force(s, ctx),
    ast.Ftrack: lambda s, ctx: (
        [(e, None if ctx is None else ftrack_rule(k, ctx)) for k, e in enumerate(s.values)]
        + ([(s.until.seconds, _UNTIL_TIME)] if isinstance(s.until, ast.UntilTime) else [])
        + _until_force(s, ctx)
    ),
    ast.Delay: lambda s, ctx: [(s.seconds, _DELAY)],
    ast.IfGoto: lambda s, ctx: [(s.left, None), (s.right, None)],
    ast.Move: _until_force,
    ast.Assign: lambda s, ctx: [(s.value, None)],
    ast.For: lambda s, ctx: [(s.start, None), (s.stop, None)] + ([] if s.step is None else [(s.step, None)]),
    ast.While: lambda s, ctx: [(s.left, None), (s.right, None)],
}


def argument_rules(stmt: ast.Statement, ctx: Context | None = None) -> list[tuple[ast.Expr, Rule | None]]:
    """Every value a statement uses, with its rule, in the order the statement uses them.

    ``ctx``: the FSEL and MAXSP in force; None when they are not known (the checker's
    view of one statement alone): FTRACK's six values then have no rule (None)."""
    rules = _RULES.get(type(stmt))
    return _NO_RULES if rules is None else rules(stmt, ctx)


# ---------------------------------------------------------------- FOR loops

#: FOR's test allows for the rounding of a fractional step, by this fraction of the step:
#: FOR x = 0 TO 0.3 STEP 0.1 makes four passes, although in binary floating point
#: 0.1 + 0.1 + 0.1 is 0.30000000000000004 (docs/language.md, FOR).
FOR_ROUNDING = 1e-9


def for_step_problem(step: float) -> str | None:
    """The message for a FOR step that cannot be counted with, or None."""
    if step == 0:
        return "FOR STEP 0: the loop variable would never reach its limit; count up with a step > 0, down with < 0"
    return None


def for_continues(value: float, stop: float, step: float) -> bool:
    """Whether a FOR loop runs its body with its variable at ``value`` (V+): while the
    variable has not passed ``stop`` in the direction of ``step`` (not 0)."""
    slack = FOR_ROUNDING * abs(step)
    return value <= stop + slack if step > 0 else value >= stop - slack
