"""Parser of RRL: program text -> :mod:`rrl.lang.ast`.

One parser: the grammar (``grammar.lark``, one RRL line) run by lark's LALR parser with
the contextual lexer, and a transformer (:class:`_Build`) that builds the AST nodes
while lark parses (no parse tree). This is the only module of rrl that imports lark.
Adding a statement is a rule in the grammar and one method here, registered with its
usage by :func:`_statement`.

Each line is parsed on its own (lines are independent, so every error of every line is
reported). Lexical rules applied before lark sees a line:

- RRL is case-insensitive: the ASCII letters are upper-cased (this keeps every column
  where it was, so spans point into the user's text; messages quote the user's own
  spelling).
- Trailing blanks are cut off (they never reach the lexer), and a line longer than
  :data:`MAX_LINE_LENGTH` characters without them is refused at that column.
- Lines are split as :class:`rrl.errors.Source` splits them, so line numbers agree with
  the renderer.

The transformer holds no state: its spans are relative to the line (line 1) and are
moved to the line's number afterwards (:func:`_moved`), and its errors (:class:`_Bad`)
quote the user's text only when the line is finished, so one parser serves every
thread. Semantic rules of a single statement (value counts, integer width, nesting
depth) live in the transformer; rules across statements live in the checker.
"""

from __future__ import annotations

import dataclasses
import difflib
import itertools
import os
import re
import string
import sys
import time
import unicodedata
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any, NamedTuple, TypeVar

import lark as lark_module
from lark import Lark, Token, Transformer, UnexpectedCharacters, UnexpectedInput, UnexpectedToken, v_args

from rrl import cache as user_cache
from rrl.errors import Diagnostic, Source, SourceError, Span, split_lines
from rrl.lang import ast

__all__ = ["MAX_DEPTH", "MAX_LINE_LENGTH", "MAX_LOOP_DEPTH", "STATEMENT_KEYWORDS", "USAGE", "parse", "parse_line"]

#: Deepest expression accepted: each pair of parentheses, each unary sign and each
#: operator level (a chain of + and -, or of * and /, is one level) counts one.
MAX_DEPTH = 100
#: Longest statement line accepted, in characters, not counting trailing blanks (comment
#: lines are not limited: they are never parsed). It also bounds
#: the length of an operator chain (500 terms), so nothing downstream that walks an
#: expression recursively (checker, interpreter) can reach Python's recursion limit.
MAX_LINE_LENGTH = 1000
#: Deepest nesting of loops (FOR and WHILE together), as V+ limits its control
#: structures; one more is an error at its head.
MAX_LOOP_DEPTH = 32
#: Longest integer literal (labels, channels, signals, tools, numbered locations), in
#: significant digits.
_MAX_INT_DIGITS = 9

_GRAMMAR = resources.files("rrl.lang").joinpath("grammar.lark").read_text(encoding="utf-8")
#: The keywords are the grammar's priority-2 terminals (``MOVE.2: /MOVE\b/``).
KEYWORDS: frozenset[str] = frozenset(re.findall(r"^([A-Z]+)\.2:", _GRAMMAR, re.MULTILINE))

_UPPER = str.maketrans(string.ascii_lowercase, string.ascii_uppercase)
_INT_RE = re.compile(r"[+-]?[0-9]+\Z")
_FIRST_WORD = re.compile(r"[ \t]*(?:[0-9]+[ \t]+)?([A-Z_][A-Z0-9_]*)[ \t]*(=?)")
_STATEMENT_START = re.compile(r"[ \t]*(?:[0-9]+[ \t]+)?")

#: How each statement is written, for messages and the teach session's help; filled by
#: :func:`_statement` in the order the transformer defines the statements.
USAGE: dict[str, str] = {}

_F = TypeVar("_F", bound=Callable[..., Any])


def _statement(*usages: str) -> Callable[[_F], _F]:
    """Register the usage of the statement a transformer method builds (one per keyword)."""

    def register(method: _F) -> _F:
        for usage in usages:
            USAGE[usage.split()[0]] = usage
        return method

    return register


_Label = tuple[str, int, int]  # a listing label: its digits, column and end column


def _small_integer(digits: str) -> int | None:
    """The value of the unsigned digits of an integer literal, or None when it has more
    than _MAX_INT_DIGITS significant digits (the one place of the width rule)."""
    significant = digits.lstrip("0") or "0"
    return int(significant) if len(significant) <= _MAX_INT_DIGITS else None


class _Bad:
    """A line that parsed but does not make a statement: its errors, each a message and
    hint that may quote the user's text: ``{0}``, ``{1}`` ... stand for the text under
    ``quotes[0]``, ``quotes[1]`` ..., filled in when the line is finished (the
    transformer sees only the upper-cased text)."""

    __slots__ = ("hint", "message", "quotes", "span")

    def __init__(self, message: str, span: Span, hint: str | None = None, quotes: tuple[Span, ...] = ()) -> None:
        self.message, self.span, self.hint, self.quotes = message, span, hint, quotes

    def diagnostic(self, original: str, line: int) -> Diagnostic:
        quoted = [original[s.column - 1 : s.end_column - 1] for s in self.quotes]
        hint = self.hint.format(*quoted) if self.hint is not None else None
        return Diagnostic("error", self.message.format(*quoted), _moved(self.span, line), hint=hint)


class _TooDeep(Exception):
    """An expression nests deeper than MAX_DEPTH (raised as soon as it does, so the
    nodes never grow deeper)."""


class _BadAtom(Exception):
    """An expression atom that parsed but means nothing (an unknown function, a
    direction FORCE does not know): raised, because an expression cannot carry a _Bad;
    the line reports it."""

    def __init__(self, bad: _Bad) -> None:
        super().__init__(bad.message)
        self.bad = bad


#: The directions of FORCE(d) and UNTIL FORCE, as FSEL names them (the tool frame's x y z
#: roll pitch yaw: rrl.control.force.DIRECTIONS, upper-case).
FORCE_DIRECTIONS = ("X", "Y", "Z", "ROLL", "PITCH", "YAW")


def _direction(tok: Token) -> int | _Bad:
    """The index (0..5) of a force direction's name, or what is wrong with it."""
    if tok in FORCE_DIRECTIONS:
        return FORCE_DIRECTIONS.index(str(tok))
    span = _span(tok)
    return _Bad(
        "'{0}' is not a force direction: write X, Y, Z, ROLL, PITCH or YAW",
        span,
        hint="the directions of the active tool frame as FSEL names them: ROLL turns about the approach "
        "axis y, PITCH about x, YAW about z",
        quotes=(span,),
    )


class _Expr(NamedTuple):
    """An expression while it is built: the node, the span it covers with the
    parentheses around it (the node's own span leaves them out), its nesting depth, and
    which operator chain it is ("+" for + and -, "*" for * and /, "" for none) when it is
    one not closed by parentheses."""

    node: ast.Expr
    outer: Span
    depth: int
    chain: str


class _Loc(NamedTuple):
    """A location expression while it is built: the node, the span it covers and the
    deepest nesting of the expressions in it (its SHIFT offsets, its components)."""

    node: ast.Location
    outer: Span
    depth: int


class _Refused(Exception):
    """A location form or component function of the wrong shape, inside an expression
    or another location (where no _Bad can be returned): the line's error."""

    def __init__(self, bad: _Bad) -> None:
        super().__init__(bad.message)
        self.bad = bad


def _plural(n: int, word: str = "value") -> str:
    return f"{n} {word}" if n == 1 else f"{n} {word}s"


def _span(tok: Token) -> Span:
    """The span of a token, on line 1 (the transformer's spans are relative to the line)."""
    return Span(1, tok.column, 1, tok.end_column)  # type: ignore[arg-type]  # lark types a token's columns Optional; a lexed token always has them


def _nested(node: ast.Expr, outer: Span, depth: int, chain: str = "") -> _Expr:
    if depth > MAX_DEPTH:
        raise _TooDeep
    return _Expr(node, outer, depth, chain)


def _nested_location(node: ast.Location, outer: Span, depth: int) -> _Loc:
    """A location form one level deeper than its parts: SHIFT, INVERSE, each ':' of a
    chain and each pair of parentheses count one level, as operators do (MAX_DEPTH)."""
    if depth > MAX_DEPTH:
        raise _TooDeep
    return _Loc(node, outer, depth)


def _item_span(item: Any) -> Span:
    return _span(item) if isinstance(item, Token) else item.outer


def _expr(item: Any) -> ast.Expr:
    """The expression of an argument-list item (a token or a parenthesised value)."""
    if not isinstance(item, Token):
        return item.node
    if item.type == "NUMBER":
        return ast.Number(float(item), _span(item))
    if item.type == "NAME":
        return ast.Variable(str(item), _span(item))
    return _signed_name(item)


def _signed_name(tok: Token) -> ast.Expr:
    span = _span(tok)
    var = ast.Variable(str(tok)[1:], Span(1, span.column + 1, 1, span.end_column))
    return ast.Negate(var, span) if tok[0] == "-" else var


def _separation(items: Sequence[Any]) -> _Bad | None:
    """Values of an argument list must be separated by blanks."""
    for a, b in itertools.pairwise(items):
        sa, sb = _item_span(a), _item_span(b)
        if sa.end_column >= sb.column:
            both = sa.to(sb)
            return _Bad(
                "'{0}': separate values with blanks; write arithmetic in parentheses",
                both,
                hint="e.g. ({0}) for one value",
                quotes=(both,),
            )
    return None


def _list_span(items: Sequence[Any], after: Token) -> Span:
    if items:
        return _item_span(items[0]).to(_item_span(items[-1]))
    s = _span(after)
    return Span.point(1, s.end_column)


def _end_span(start: Token, items: Sequence[Any], after: Token) -> Span:
    return _span(start).to(_item_span(items[-1]) if items else _span(after))


def _values(what: str, items: Sequence[Any], counts: tuple[int, ...], after: Token) -> tuple[ast.Expr, ...] | _Bad:
    """The values of an argument list, checked for separation and count."""
    bad = _separation(items)
    if bad is not None:
        return bad
    if len(items) not in counts:
        want = " or ".join(str(c) for c in counts)
        noun = "value" if counts == (1,) else "values"
        usage = USAGE.get(what.split()[0])
        return _Bad(
            f"{what} takes {want} {noun}, got {len(items)}",
            _list_span(items, after),
            hint=f"write {usage}" if usage else None,
        )
    return tuple(_expr(i) for i in items)


def _integer_literal(item: Any) -> bool:
    return isinstance(item, Token) and item.type == "NUMBER" and _INT_RE.match(item) is not None


def _int(what: str, items: Sequence[Any], after: Token, *, signed: bool) -> tuple[int, Span, bool] | _Bad:
    """Exactly one integer literal: (value, span, negative)."""
    if len(items) != 1:
        return _Bad(
            f"{what} takes one {'' if signed else 'unsigned '}integer, got {_plural(len(items))}",
            _list_span(items, after),
        )
    item = items[0]
    span = _item_span(item)
    if not _integer_literal(item):
        return _Bad(f"{what} takes an integer literal, got '{{0}}'", span, quotes=(span,))
    text = str(item)
    if not signed and text[0] in "+-":
        return _Bad(f"{what} takes an unsigned integer, got '{{0}}'", span, quotes=(span,))
    value = _small_integer(text.lstrip("+-"))
    if value is None:
        return _Bad(f"{what}: integer too large, got '{{0}}'", span, quotes=(span,))
    negative = text[0] == "-"
    return (-value if negative else value), span, negative


def _jump(what: str, node: type[ast.Goto] | type[ast.Gosub], kw: Token, items: Sequence[Any]) -> Any:
    """GOTO label or GOSUB label: the node, or what is wrong with its label."""
    n = _int(what, items, kw, signed=False)
    if isinstance(n, _Bad):
        return n
    return node(n[0], n[1], _span(kw).to(n[1]))


def _location(what: str, items: Sequence[Any], after: Token) -> ast.LocationRef | _Bad:
    if len(items) != 1:
        return _Bad(
            f"{what} takes one location, got {_plural(len(items))}",
            _list_span(items, after),
            hint="a location is named by a number or a name",
        )
    return _location_item(what, items[0])


def _location_item(what: str, item: Any) -> ast.LocationRef | _Bad:
    span = _item_span(item)
    if isinstance(item, Token):
        if item.type == "NAME":
            return ast.LocationRef(str(item), span)
        if item.type == "NUMBER" and item.isdigit():
            number = _small_integer(item)
            if number is not None:
                return ast.LocationRef(str(number), span)
    return _Bad(f"{what}: a location is named by a number or a name, got '{{0}}'", span, quotes=(span,))


def _location_expression(what: str, items: Sequence[Any], after: Token) -> ast.Location | _Bad:
    """The one location a statement reads: a location form (HERE, SHIFT, a:b, INVERSE)
    or a location named by a number or a name (the messages of :func:`_location`)."""
    if len(items) == 1 and isinstance(items[0], _Loc):
        return items[0].node
    return _location(what, items, after)


def _operand(what: str | None, item: Any) -> _Loc:
    """One location inside a location form or a component function, or _Refused.
    ``what`` prefixes the message (None: a:b, where the item says enough)."""
    if isinstance(item, _Loc):
        return item
    loc = _location_item(what or "", item)
    if isinstance(loc, _Bad):
        if what is None:
            loc = _Bad(
                "a location is named by a number or a name, got '{0}'",
                loc.span,
                hint=f"a:b is location b in the frame of location a; each side is {_LOCATION_FORMS}",
                quotes=loc.quotes,
            )
        raise _Refused(loc)
    return _Loc(loc, loc.span, 0)


def _one_location(what: str, usage: str, opening: Token, items: Sequence[Any], closing: Token) -> _Loc:
    """The single location between the parentheses of ``what(...)``, or _Refused."""
    if len(items) != 1:
        span = _list_span(items, opening) if items else _span(opening).to(_span(closing))
        raise _Refused(_Bad(f"{what} takes one location, got {_plural(len(items))}", span, hint=f"write {usage}"))
    return _operand(what, items[0])


def _is_location(item: Any) -> bool:
    return isinstance(item, Token) and (item.type == "NAME" or (item.type == "NUMBER" and item.isdigit()))


#: APPRO and DEPART take a translation, or a translation and a rotation.
_OFFSET_COUNTS = (3, 6)
# the grammar's operator tokens as the AST's literal types (a lookup, so the types follow)
_OPERATOR_OF: dict[str, ast.BinaryOperator] = {"+": "+", "-": "-", "*": "*", "/": "/"}
_COMPARISONS: dict[str, ast.Comparison] = {c: c for c in ("=", "<>", "<", ">", "<=", ">=")}
_COMPONENT_OF: dict[str, ast.ComponentName] = {"DX": "DX", "DY": "DY", "DZ": "DZ", "ROLL": "ROLL", "PITCH": "PITCH",
                                               "YAW": "YAW"}  # fmt: skip


@v_args(inline=True)
class _Build(Transformer[Token, Any]):
    """Lark callbacks: tokens -> AST nodes, spans on line 1. A bad statement becomes a
    _Bad (never an exception, except _TooDeep, which stops the line at once)."""

    # ------------------------------------------------------------ line

    def line(self, *children: Any) -> tuple[Token | None, Any]:
        if not children:
            return (None, None)
        first = children[0]
        if isinstance(first, Token) and first.type == "LABEL":
            return (first, children[1] if len(children) > 1 else None)
        return (None, first)

    # ------------------------------------------------------------ expressions

    def number(self, tok: Token) -> _Expr:
        span = _span(tok)
        return _Expr(ast.Number(float(tok), span), span, 0, "")

    def variable(self, tok: Token) -> _Expr:
        span = _span(tok)
        return _Expr(ast.Variable(str(tok), span), span, 0, "")

    def signed_variable(self, tok: Token) -> _Expr:
        node = _signed_name(tok)
        return _Expr(node, node.span, 1 if isinstance(node, ast.Negate) else 0, "")

    def negate(self, minus: Token, operand: _Expr) -> _Expr:
        span = _span(minus).to(operand.outer)
        return _nested(ast.Negate(operand.node, span), span, operand.depth + 1)

    def plus(self, plus: Token, operand: _Expr) -> _Expr:
        return _nested(operand.node, _span(plus).to(operand.outer), operand.depth + 1)

    def binary(self, left: _Expr, op: Token, right: _Expr) -> _Expr:
        chain = "+" if op in "+-" else "*"
        # an operand of a chain is one level down; the chain itself grows flat
        depth = max(left.depth if left.chain == chain else left.depth + 1, right.depth + 1)
        span = left.outer.to(right.outer)
        return _nested(ast.Binary(_OPERATOR_OF[str(op)], left.node, right.node, span), span, depth, chain)

    def paren(self, lpar: Token, inner: _Expr, rpar: Token) -> _Expr:
        span = _span(lpar).to(_span(rpar))
        if lpar[0] == "-":  # "-(" is a sign and a parenthesis
            return _nested(ast.Negate(inner.node, span), span, inner.depth + 2)
        return _nested(inner.node, span, inner.depth + 1)

    def arg_paren(self, lpar: Token, inner: _Expr, rpar: Token) -> _Expr:
        """A parenthesised value of an argument list: the node's span takes in the
        parentheses (messages about the value point at all of it)."""
        span = _span(lpar).to(_span(rpar))
        if lpar[0] == "-":
            return _nested(ast.Negate(inner.node, span), span, inner.depth + 2)
        return _nested(dataclasses.replace(inner.node, span=span), span, inner.depth + 1)

    def force_reading(self, name: Token, lpar: Token, direction: Token, rpar: Token) -> Any:
        """FORCE(d): a name before "(" is a function call. The component functions are
        lexed as such only directly before "(", so a name written with a blank before it
        reaches here too; every function is written without one (docs/language.md)."""
        adjacent = lpar.column == name.end_column
        if name in ast.COMPONENTS or (name == "FORCE" and not adjacent):
            example = "p" if name in ast.COMPONENTS else str(direction)
            raise _BadAtom(
                _Bad(
                    "unexpected '(': a function is written without a blank before '('",
                    _span(lpar),
                    hint=f"write {name}({example}), not {name} ({example})",
                )
            )
        if name != "FORCE":
            span = _span(name)
            raise _BadAtom(
                _Bad(
                    "unknown function '{0}'",
                    span,
                    hint="the functions of RRL expressions are FORCE(d) and DX(p) DY(p) DZ(p) ROLL(p) PITCH(p) YAW(p)",
                    quotes=(span,),
                )
            )
        d = _direction(direction)
        if isinstance(d, _Bad):
            raise _BadAtom(d)
        span = _span(name).to(_span(rpar))
        return _Expr(ast.ForceReading(d, _span(direction), span), span, 0, "")

    def signed_force_reading(self, name: Token, lpar: Token, direction: Token, rpar: Token) -> Any:
        """-FORCE(d) (the lexer takes "-FORCE" as one signed name, as it does "-x")."""
        unsigned = Token("NAME", str(name)[1:], column=name.column + 1, end_column=name.end_column)  # type: ignore[operator]  # a lexed token has its columns
        reading: _Expr = self.force_reading(unsigned, lpar, direction, rpar)
        span = _span(name).to(reading.outer)
        if name[0] == "-":
            return _nested(ast.Negate(reading.node, span), span, 1)
        return _Expr(reading.node, span, 0, "")

    def force_op(self, op: Token) -> Token:
        return op

    def args(self, *items: Any) -> list[Any]:
        return list(items)

    # ------------------------------------------------------------ locations

    def loc_args(self, *items: Any) -> list[Any]:
        return list(items)

    def here_value(self, kw: Token) -> _Loc:
        span = _span(kw)
        return _Loc(ast.CurrentPose(span), span, 0)

    def shift(self, kw: Token, lpar: Token, *rest: Any) -> _Loc:
        rpar = rest[-1]
        by = next((i for i, r in enumerate(rest) if isinstance(r, Token) and r.type == "BY"), None)
        span = _span(kw).to(_span(rpar))
        usage = "SHIFT(p BY dx, dy, dz)"
        if by is None:
            raise _Refused(
                _Bad(
                    "SHIFT needs BY between the location and its offsets",
                    span,
                    hint=f"write {usage}: dx dy dz in mm along the base axes, separated by commas",
                )
            )
        base = _one_location("SHIFT", usage, lpar, rest[:by], rest[by])
        offsets: list[_Expr] = rest[by + 1]
        if len(offsets) != 3:
            where = offsets[0].outer.to(offsets[-1].outer)
            raise _Refused(_Bad(f"SHIFT takes 3 offsets (dx, dy, dz in mm), got {len(offsets)}", where,
                                hint=f"write {usage}"))  # fmt: skip
        node = ast.Shift(base.node, tuple(o.node for o in offsets), span)
        return _nested_location(node, span, max(base.depth, *(o.depth for o in offsets)) + 1)

    def shift_offsets(self, *offsets: _Expr) -> list[_Expr]:
        return list(offsets)

    def inverse(self, kw: Token, lpar: Token, *rest: Any) -> _Loc:
        inner = _one_location("INVERSE", "INVERSE(p)", lpar, rest[:-1], rest[-1])
        span = _span(kw).to(_span(rest[-1]))
        return _nested_location(ast.Inverse(inner.node, span), span, inner.depth + 1)

    def compound(self, *parts: Any) -> _Loc:
        """a:b:c, left to right: (a:b):c."""
        left = _operand(None, parts[0])
        for item in parts[2::2]:  # the operands, between the COLON tokens
            right = _operand(None, item)
            span = left.outer.to(right.outer)
            left = _nested_location(ast.Compound(left.node, right.node, span), span, max(left.depth, right.depth) + 1)
        return left

    def location_paren(self, lpar: Token, inner: _Loc, rpar: Token) -> _Loc:
        return _nested_location(inner.node, _span(lpar).to(_span(rpar)), inner.depth + 1)

    def component(self, kw: Token, lpar: Token, *rest: Any) -> _Expr:
        name = str(kw).lstrip("+-")
        inner = _one_location(name, f"{name}(p)", lpar, rest[:-1], rest[-1])
        span = _span(kw).to(_span(rest[-1]))
        node = ast.Component(_COMPONENT_OF[name], inner.node, span)
        if kw[0] == "-":  # "-DX(" is a sign and the function
            return _nested(ast.Negate(node, span), span, inner.depth + 2)
        return _nested(node, span, inner.depth + 1)

    def comparison(self, *tok: Token) -> ast.Comparison:
        return _COMPARISONS[str(tok[0])] if tok else "="

    # ------------------------------------------------------------ statements

    @_statement("MAXSP = v_lin v_rot")
    def maxsp(self, kw: Token, items: list[Any]) -> Any:
        values = _values("MAXSP", items, (2,), kw)
        if isinstance(values, _Bad):
            return values
        return ast.Maxsp(values[0], values[1], _end_span(kw, items, kw))

    @_statement("SPEED = pct")
    def speed(self, kw: Token, items: list[Any]) -> Any:
        values = _values("SPEED", items, (1,), kw)
        if isinstance(values, _Bad):
            return values
        return ast.Speed(values[0], _end_span(kw, items, kw))

    @_statement("TCP n = x y z roll pitch yaw")
    def tcp(self, kw: Token, tool_items: list[Any], items: list[Any]) -> Any:
        tool = _int("TCP tool number", tool_items, kw, signed=False)
        if isinstance(tool, _Bad):
            return tool
        values = _values("TCP", items, (6,), kw if not tool_items else tool_items[-1])
        if isinstance(values, _Bad):
            return values
        return ast.Tcp(tool[0], tool[1], values, _end_span(kw, items, kw))

    @_statement("POINT p = x y z roll pitch yaw  (or POINT p = q)")
    def point(self, kw: Token, loc_items: list[Any], items: list[Any]) -> Any:
        loc = _location("POINT", loc_items, kw)
        if isinstance(loc, _Bad):
            return loc
        if len(items) == 1 and (_is_location(items[0]) or isinstance(items[0], _Loc)):
            copy = _location_expression("POINT", items, kw)
            if isinstance(copy, _Bad):
                return copy
            return ast.Point(loc, None, copy, _span(kw).to(copy.span))
        bad = _separation(items)
        if bad is not None:
            return bad
        for item in items:
            if isinstance(item, _Loc):
                return _Bad(
                    "POINT: '{0}' is a location, not a value",
                    item.outer,
                    hint="write POINT p = x y z roll pitch yaw (six values) or POINT p = q (one location)",
                    quotes=(item.outer,),
                )
        if len(items) != 6:
            return _Bad(
                f"POINT takes 6 values or a location to copy, got {len(items)}",
                _list_span(items, kw),
                hint=f"write {USAGE['POINT']}",
            )
        return ast.Point(loc, tuple(_expr(i) for i in items), None, _end_span(kw, items, kw))

    @_statement("HERE p")
    def here(self, kw: Token, items: list[Any]) -> Any:
        loc = _location("HERE", items, kw)
        if isinstance(loc, _Bad):
            return loc
        return ast.Here(loc, _span(kw).to(loc.span))

    @_statement("MOVE TO p", "MOVES TO p")
    def move(self, kw: Token, to: Token, items: list[Any], until_kw: Token | None = None, until: Any = None) -> Any:
        loc = _location_expression(f"{kw} TO", items, to)
        if isinstance(loc, _Bad):
            return loc
        if isinstance(until, _Bad):
            return until
        span = _span(kw).to(loc.span if until is None else until.span)
        return ast.Move(loc, kw == "MOVES", span, until)

    @_statement("APPRO TO p FOR dx dy dz [droll dpitch dyaw]")
    def appro(
        self,
        kw: Token,
        to: Token,
        loc_items: list[Any],
        for_: Token,
        items: list[Any],
        until_kw: Token | None = None,
        until: Any = None,
    ) -> Any:
        loc = _location_expression("APPRO TO", loc_items, to)
        if isinstance(loc, _Bad):
            return loc
        values = _values("APPRO ... FOR", items, _OFFSET_COUNTS, for_)
        if isinstance(values, _Bad):
            return values
        if isinstance(until, _Bad):
            return until
        span = _end_span(kw, items, for_) if until is None else _span(kw).to(until.span)
        return ast.Appro(loc, values, span, until)

    @_statement("DEPART FOR dx dy dz [droll dpitch dyaw]")
    def depart(self, kw: Token, for_: Token, items: list[Any], until_kw: Token | None = None, until: Any = None) -> Any:
        values = _values("DEPART FOR", items, _OFFSET_COUNTS, for_)
        if isinstance(values, _Bad):
            return values
        if isinstance(until, _Bad):
            return until
        span = _end_span(kw, items, for_) if until is None else _span(kw).to(until.span)
        return ast.Depart(values, span, until)

    @_statement("HOME")
    def home(self, kw: Token) -> ast.Home:
        return ast.Home(_span(kw))

    @_statement("CALIBRATE FS")
    def calibrate(self, kw: Token, fs: Token) -> ast.Calibrate:
        return ast.Calibrate(_span(kw).to(_span(fs)))

    @_statement("FSEL s1 s2 s3 s4 s5 s6")
    def fsel(self, kw: Token, items: list[Any]) -> Any:
        bad = _separation(items)
        if bad is not None:
            return bad
        if len(items) != 6:
            return _Bad(
                f"FSEL takes 6 values, got {len(items)}",
                _list_span(items, kw),
                hint="one per direction x y z roll pitch yaw: 0 = position control, n = A/D channel n",
            )
        selection: list[int] = []
        spans: list[Span] = []
        for item in items:
            span = _item_span(item)
            channel = _small_integer(item.lstrip("+-")) if _integer_literal(item) else None
            if channel is None:
                return _Bad(
                    "FSEL values are integer literals (A/D channel numbers), got '{0}'",
                    span,
                    hint="0 = position control, n = force control on channel n, -n = reversed sign",
                    quotes=(span,),
                )
            selection.append(-channel if item[0] == "-" else channel)
            spans.append(span)
        return ast.Fsel(tuple(selection), tuple(spans), _end_span(kw, items, kw))

    @_statement("FTRACK c1 c2 c3 c4 c5 c6 [UNTIL SIG n | UNTIL TIME t]")
    def ftrack(self, kw: Token, items: list[Any], until_kw: Token | None = None, until: Any = None) -> Any:
        values = _values("FTRACK", items, (6,), kw)
        if isinstance(values, _Bad):
            return values
        if isinstance(until, _Bad):
            return until
        span = _end_span(kw, items, kw) if until is None else _span(kw).to(until.span)
        return ast.Ftrack(values, until, span)

    def until_sig(self, kw: Token, items: list[Any]) -> Any:
        n = _int("UNTIL SIG", items, kw, signed=True)
        if isinstance(n, _Bad):
            return n
        value, span, negative = n
        if negative:
            return _Bad("UNTIL SIG waits for an input to turn on; the input number cannot be negative", span)
        return ast.UntilSignal(value, _span(kw).to(span))

    def until_time(self, kw: Token, items: list[Any]) -> Any:
        values = _values("UNTIL TIME", items, (1,), kw)
        if isinstance(values, _Bad):
            return values
        return ast.UntilTime(values[0], _end_span(kw, items, kw))

    def until_force(self, force: Token, direction: Token, op: Token, value: _Expr) -> Any:
        """UNTIL FORCE d op v: FORCE and d are names (never reserved), checked here."""
        if force != "FORCE":
            span = _span(force)
            return _Bad(
                "unknown condition '{0}'",
                span,
                hint="a motion stops with UNTIL FORCE d op v; FTRACK also ends with UNTIL SIG n or UNTIL TIME t",
                quotes=(span,),
            )
        d = _direction(direction)
        if isinstance(d, _Bad):
            return d
        if op in ("=", "<>"):
            span = _span(op)
            return _Bad(
                f"UNTIL FORCE cannot wait for '{op}': a measured force is noisy and quantised, "
                "it may pass any one value without ever equalling it",
                span,
                hint="write > or >= (< or <= for a force that falls) with the threshold, e.g. UNTIL FORCE Y > 10",
            )
        comparison = _COMPARISONS[str(op)]
        return ast.UntilForce(d, _span(direction), comparison, value.node, _span(force).to(value.outer))

    @_statement("DELAY t")
    def delay(self, kw: Token, items: list[Any]) -> Any:
        values = _values("DELAY", items, (1,), kw)
        if isinstance(values, _Bad):
            return values
        return ast.Delay(values[0], _end_span(kw, items, kw))

    @_statement("SIGNAL n  (or SIGNAL -n)")
    def signal(self, kw: Token, items: list[Any]) -> Any:
        n = _int("SIGNAL", items, kw, signed=True)
        if isinstance(n, _Bad):
            return n
        value, span, negative = n
        if negative and value == 0:
            return _Bad("SIGNAL -0 cannot switch an output off: outputs are numbered from 1", span)
        return ast.Signal(abs(value), not negative, _span(kw).to(span))

    @_statement("WAIT SIG n  (or WAIT SIG -n)")
    def wait(self, kw: Token, sig: Token, items: list[Any]) -> Any:
        n = _int("WAIT SIG", items, sig, signed=True)
        if isinstance(n, _Bad):
            return n
        value, span, negative = n
        return ast.WaitSignal(abs(value), not negative, _span(kw).to(span))

    @_statement("GOTO label")
    def goto(self, kw: Token, items: list[Any]) -> Any:
        return _jump("GOTO", ast.Goto, kw, items)

    @_statement("IF expr op expr THEN GOTO label")
    def ifgoto(
        self, kw: Token, left: _Expr, op: ast.Comparison, right: _Expr, _then: Token, goto: Token, items: list[Any]
    ) -> Any:
        n = _int("GOTO", items, goto, signed=False)
        if isinstance(n, _Bad):
            return n
        return ast.IfGoto(left.node, op, right.node, n[0], n[1], _span(kw).to(n[1]))

    def assign(self, name: Token, value: _Expr) -> Any:
        return ast.Assign(str(name), value.node, _span(name).to(value.outer))

    @_statement('PRINT item, item ...  (an item is "text" or an expression)')
    def print(self, kw: Token, *items: Any) -> ast.Print:
        # a string's letters are upper-cased here; _parse_line puts back the user's text
        nodes = tuple(ast.Text(str(i)[1:-1], _span(i)) if isinstance(i, Token) else i.node for i in items)
        end = _span(items[-1]) if items and isinstance(items[-1], Token) else (items[-1].outer if items else None)
        return ast.Print(nodes, _span(kw) if end is None else _span(kw).to(end))

    @_statement("GOSUB label")
    def gosub(self, kw: Token, items: list[Any]) -> Any:
        return _jump("GOSUB", ast.Gosub, kw, items)

    @_statement("RETURN")
    def return_(self, kw: Token) -> ast.Return:
        return ast.Return(_span(kw))

    @_statement("END")
    def end(self, kw: Token) -> ast.End:
        return ast.End(_span(kw))

    @_statement("FOR var = start TO stop [STEP step]  ...  END FOR")
    def for_(self, kw: Token, name: Token, start: _Expr, _to: Token, stop: _Expr, *step: Any) -> ast.For:
        last = step[-1] if step else stop
        return ast.For(
            str(name), _span(name), start.node, stop.node, step[-1].node if step else None, _span(kw).to(last.outer)
        )

    def end_for(self, kw: Token, for_: Token) -> ast.EndFor:
        return ast.EndFor(_span(kw).to(_span(for_)))

    @_statement("WHILE expr op expr DO  ...  END WHILE")
    def while_(self, kw: Token, left: _Expr, op: ast.Comparison, right: _Expr, do: Token) -> ast.While:
        return ast.While(left.node, op, right.node, _span(kw).to(_span(do)))

    def end_while(self, kw: Token, while_: Token) -> ast.EndWhile:
        return ast.EndWhile(_span(kw).to(_span(while_)))


STATEMENT_KEYWORDS: tuple[str, ...] = tuple(USAGE)


# ---------------------------------------------------------------- spans moved to their line


def _moved(value: Any, line: int) -> Any:
    """``value`` (a node, a span, a tuple of them, or a plain field) with its spans on
    ``line``. Recursive, one frame per level of an expression: MAX_LINE_LENGTH bounds
    the levels to 500."""
    if isinstance(value, Span):
        return Span(line, value.column, line, value.end_column)
    if isinstance(value, tuple):
        moved = []
        for item in value:
            moved.append(_moved(item, line))
        return tuple(moved)
    fields = _FIELDS.get(type(value))
    if fields is None:
        return value  # str, int, float, bool, None
    args = []
    for name in fields:
        args.append(_moved(getattr(value, name), line))
    return type(value)(*args)


_FIELDS: dict[type, tuple[str, ...]] = {
    cls: tuple(f.name for f in dataclasses.fields(cls))
    for cls in vars(ast).values()
    if isinstance(cls, type) and dataclasses.is_dataclass(cls)
}


# ---------------------------------------------------------------- the lark parser


class _KeywordsEverywhere:
    """A no-op post-lexer whose only job is ``always_accept``: every state's lexer knows
    every keyword, so a keyword is never taken for a NAME (``FOR = 1`` is an error, not
    a variable called FOR)."""

    always_accept = tuple(sorted(KEYWORDS))

    def process(self, stream: Any) -> Any:
        return stream


_OPTIONS: dict[str, Any] = {"parser": "lalr", "lexer": "contextual", "start": "line", "maybe_placeholders": False}


def parser_cache_path() -> Path | None:
    """Where the parser tables are cached (rrl.cache's directory), or None (``RRL_CACHE=off``).

    A cache file is lark's pickle, and loading a pickle someone else wrote runs their code
    (lark's own ``cache=True`` uses the shared temporary directory): rrl.cache's directory
    is private to the user and another user's file is never loaded. The file name holds a
    digest of everything the tables are made from (grammar, keywords, options, lark and
    Python versions), so an edited grammar never meets stale tables.
    """
    made_of = "\n".join([_GRAMMAR, repr(sorted(KEYWORDS)), repr(sorted(_OPTIONS.items())),
                         lark_module.__version__, repr(tuple(sys.version_info[:2]))])  # fmt: skip
    return user_cache.cache_file("parser", made_of, "lark", digits=20)


def _build(cache: str | bool) -> Lark:
    return Lark(_GRAMMAR, transformer=_Build(), postlex=_KeywordsEverywhere(), cache=cache, **_OPTIONS)


@contextmanager
def exclusive_cache_lock(path: Path, wait_s: float = 5.0) -> Iterator[bool]:
    """Hold an advisory lock beside the cache file ``path``: lark writes its cache file
    in place, and the lock keeps a concurrent start-up from reading half of one. Yields
    whether the cache may be used: True when locked, or when locking is impossible here
    (no ``fcntl``, an unwritable directory: lark then only reads); False when another
    process has held the lock for ``wait_s`` (a stopped one: never wait on it for ever)."""
    try:
        import fcntl

        fd = os.open(path.with_name(path.name + ".lock"), os.O_RDWR | os.O_CREAT, 0o600)
    except (ImportError, OSError):
        yield True
        return
    try:
        deadline = time.monotonic() + wait_s
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except OSError:
                if time.monotonic() > deadline:
                    yield False
                    return
                time.sleep(0.01)
        yield True
    finally:
        os.close(fd)  # releases the lock


def forget_parser() -> None:
    """Forget the parser this process has built or loaded: the next parse takes it from
    the cache in :func:`parser_cache_path` (as it is set then) or builds it anew."""
    _parser.cache_clear()


@lru_cache(maxsize=1)
def _parser() -> Lark:
    """The parser, its tables from lark's cache (``cache=``) in :func:`parser_cache_path`.

    lark loads a cache file it can read and silently rebuilds from the grammar when it
    cannot (missing, damaged, written by another lark), and ignores a failed write
    (a read-only directory).
    """
    path = parser_cache_path()
    if path is None or not user_cache.writable(path):  # no cache, or someone else's file: never loaded
        return _build(False)
    with exclusive_cache_lock(path) as usable:
        return _build(str(path) if usable else False)


# ---------------------------------------------------------------- syntax errors

# Names of terminals as a user reads them in "expected ..." lists.
_SHOWN = {
    "_VALUE": "a value",
    "NUMBER": "a number",
    "NAME": "a name",
    "LPAR": "'('",
    "RPAR": "')'",
    "$END": "end of line",
    "_NL": "end of line",
    "_EQ": "'='",
    "_COMMA": "','",
    "COLON": "':'",
    "STRING": '"text"',
    "CMP": "a comparison (= <> < > <= >=)",
    "PLUS": "an operator",
    "MINUS": "an operator",
    "STAR": "an operator",
    "SLASH": "an operator",
    "STEP": "STEP",  # words of FOR and WHILE that are not keywords (grammar.lark)
    "DO": "DO",
}
_NOT_SHOWN = {"NUMBER", "SNAME", "SLPAR", "LABEL", "_COMMENT", "COMPONENT", "SCOMPONENT"}
_OPERATORS = {"PLUS", "MINUS", "STAR", "SLASH"}


def _shown(expected: set[str]) -> list[str]:
    out: list[str] = []
    if "NUMBER" in expected:  # an operand may start here: say so once
        expected = (expected - {"NAME", "LPAR", "PLUS", "MINUS"}) | {"_VALUE"}
    if "CMP" in expected:
        expected = expected - {"_EQ"}
    for name in sorted(expected):
        if name in _NOT_SHOWN:
            continue
        text = _SHOWN.get(name, name if name in KEYWORDS else name.lower())
        if text not in out:
            out.append(text)
    return out


#: What may follow ":" of a:b (the parser accepts exactly these there).
_LOCATION_START = frozenset({"NAME", "NUMBER", "HERE", "SHIFT", "INVERSE", "LPAR"})
_LOCATION_FORMS = "a name, a number, HERE, SHIFT(p BY dx, dy, dz), a:b or INVERSE(p)"
_FUNCTIONS = frozenset({"COMPONENT", "SCOMPONENT", "SHIFT", "INVERSE"})
_COMPONENT_NAME = re.compile(r"(?<![A-Z0-9_])(DX|DY|DZ|ROLL|PITCH|YAW)[ \t]+\Z")


def _open_function(exc: UnexpectedToken) -> tuple[str, bool] | None:
    """The function whose parentheses the error is directly inside (its name, and
    whether a SHIFT's BY has been read), from the parser's stack; None when the
    innermost open parenthesis is a plain one (arithmetic is allowed there)."""
    parser = getattr(exc, "interactive_parser", None)
    stack = getattr(getattr(parser, "parser_state", None), "value_stack", None) or []
    seen_by = False
    for k in range(len(stack) - 1, -1, -1):
        item = stack[k]
        if not isinstance(item, Token):
            continue
        if item.type == "BY":
            seen_by = True
        elif item.type in ("LPAR", "SLPAR"):
            before = stack[k - 1] if k else None
            if isinstance(before, Token) and before.type in _FUNCTIONS:
                return str(before).lstrip("+-"), seen_by
            return None
    return None


def _usage_hint(upper: str) -> str | None:
    m = _FIRST_WORD.match(upper)
    if m and m.group(1) in USAGE:
        return f"write {USAGE[m.group(1)]}"
    return None


def _character(ch: str) -> str:
    """A character as a message names it: itself if it is printable ASCII, else its code
    point and, where Unicode has one, its name (a Cyrillic 'А' looks like an 'A')."""
    if ch.isascii() and ch.isprintable() and not ch.isspace():
        return f"'{ch}'"
    name = unicodedata.name(ch, "")
    code = f"U+{ord(ch):04X}" + (f" {name}" if name else "")
    return f"'{ch}' ({code})" if ch.isprintable() and not ch.isspace() else code


#: How other robot languages end a loop (RAPID ENDFOR/ENDWHILE, BASIC NEXT/WEND), and RRL's word.
_OTHER_LOOP_WORDS = {"ENDFOR": "END FOR", "ENDWHILE": "END WHILE", "NEXT": "END FOR", "WEND": "END WHILE"}


def _syntax_error(original: str, upper: str, lineno: int, exc: UnexpectedInput) -> Diagnostic:
    """A friendly diagnostic for a line lark rejected."""
    m = _FIRST_WORD.match(upper)
    col = getattr(exc, "column", 0)
    if isinstance(exc, UnexpectedCharacters) and 0 < col <= len(original) and not original[col - 1].isascii():
        # a look-alike of an ASCII character: name it, even inside the first word
        return Diagnostic(
            "error",
            f"unexpected character {_character(original[col - 1])}",
            Span.point(lineno, col),
            hint="RRL statements are written in ASCII; retype the character",
        )
    if m and m.group(1) not in KEYWORDS and not m.group(2):
        word_span = Span(lineno, m.start(1) + 1, lineno, m.end(1) + 1)
        word = original[m.start(1) : m.end(1)]
        close = [_OTHER_LOOP_WORDS[m.group(1)]] if m.group(1) in _OTHER_LOOP_WORDS else []
        close = close or difflib.get_close_matches(m.group(1), STATEMENT_KEYWORDS, n=1, cutoff=0.6)
        message = f"unknown statement '{word}'" + (f" (did you mean {close[0]}?)" if close else "")
        return Diagnostic(
            "error", message, word_span, hint=None if close else "a variable is given a value with name = expr"
        )
    hint = _usage_hint(upper)
    if m and m.group(1) not in USAGE and isinstance(exc, UnexpectedToken) and exc.token.column == m.start(1) + 1:
        word_span = Span(lineno, m.start(1) + 1, lineno, m.end(1) + 1)
        return Diagnostic(
            "error",
            f"'{original[m.start(1) : m.end(1)]}' cannot start a statement",
            word_span,
            hint=f"{m.group(1)} is a keyword; statements are {', '.join(STATEMENT_KEYWORDS)}",
        )
    if isinstance(exc, UnexpectedCharacters):
        ch = original[col - 1] if 0 < col <= len(original) else ""
        if ch == '"':
            return Diagnostic(
                "error",
                'unterminated string: a string ends with " on the same line',
                Span.point(lineno, col),
                hint='e.g. PRINT "found", x',
            )
        shown = _character(ch) if ch else "character"
        return Diagnostic("error", f"unexpected character {shown}", Span.point(lineno, col), hint=hint)
    if isinstance(exc, UnexpectedToken):
        tok = exc.token
        expected = set(exc.accepts or exc.expected)  # what the parser, not the lexer, accepts here
        if tok.type in ("$END", "_NL"):
            span = Span.point(lineno, len(original.rstrip()) + 1)
            got = "end of line"
        else:
            span = Span(lineno, tok.column, lineno, tok.end_column)
            got = f"'{original[span.column - 1 : span.end_column - 1]}'"
        function = _open_function(exc)
        if function is not None and tok.type in _OPERATORS and not function[1]:
            name = function[0]
            usage = "SHIFT(p BY dx, dy, dz)" if name == "SHIFT" else f"{name}(p)"
            return Diagnostic(
                "error",
                f"{name}(...) takes a location, not arithmetic: {_LOCATION_FORMS}",
                span,
                hint=f"write {usage}"
                + ("" if name in ("SHIFT", "INVERSE") else f"; arithmetic goes outside: {name}(p) + 5"),
            )
        if function is not None and function == ("SHIFT", True) and "_COMMA" in expected and tok.type != "$END":
            return Diagnostic(
                "error", "SHIFT's offsets are separated by commas", span, hint="write SHIFT(p BY dx, dy, dz)"
            )
        if function is not None and tok.type in ("$END", "_COMMA") and not function[1]:
            name = function[0]
            usage = "SHIFT(p BY dx, dy, dz)" if name == "SHIFT" else f"{name}(p)"
            problem = "is not closed" if tok.type == "$END" else "takes one location"
            return Diagnostic("error", f"unexpected {got}: {name}(...) {problem}", span, hint=f"write {usage}")
        if "NAME" in expected and expected <= _LOCATION_START and upper[: span.column - 1].rstrip().endswith(":"):
            return Diagnostic(
                "error",
                f"unexpected {got}, expected a location after ':'",
                span,
                hint=f"a:b is location b in the frame of location a; each side is {_LOCATION_FORMS}",
            )
        if tok.type in ("HERE", "SHIFT", "INVERSE") and "NUMBER" in expected:
            return Diagnostic(
                "error",
                f"{tok} is a location, not a value",
                span,
                hint="read one of its numbers with DX(...) DY(...) DZ(...) ROLL(...) PITCH(...) YAW(...)",
            )
        written = _COMPONENT_NAME.search(upper[: span.column - 1]) if tok.type == "LPAR" else None
        if written is not None:
            name = original[written.start(1) : written.end(1)]
            return Diagnostic(
                "error",
                f"unexpected {got}: a function is written without a blank before '('",
                span,
                hint=f"write {name}(p), not {name} (p)",
            )
        if tok.type in _OPERATORS and "NUMBER" in expected and "MINUS" not in expected:
            before = re.search(r"(\S+)[ \t]*\Z", original[: span.column - 1])
            after = re.match(r"[ \t]*([^\s()]+)", original[span.end_column - 1 :])
            example = f"({before.group(1) if before else 'a'} {tok} {after.group(1) if after else 'b'})"
            note = "values are separated by blanks"
            if tok in "+-" and after:
                note += f"; a sign belongs directly before its number: {tok}{after.group(1)}"
            return Diagnostic(
                "error", f"'{tok}' between values: write arithmetic in parentheses: {example}", span, hint=note
            )
        if expected and expected <= {"SIG", "TIME", "NAME"} and upper[: span.column - 1].rstrip().endswith("UNTIL"):
            if "SIG" in expected:  # FTRACK's (its message as before UNTIL FORCE; docs/language.md shows all three)
                return Diagnostic("error", "UNTIL needs a condition: UNTIL SIG n or UNTIL TIME t", span)
            if tok.type in ("SIG", "TIME"):
                return Diagnostic(
                    "error",
                    f"a motion stops with UNTIL FORCE d op v; UNTIL {tok.type} ends an FTRACK only",
                    span,
                    hint="e.g. UNTIL FORCE Y > 10",
                )
            return Diagnostic(
                "error", "UNTIL needs a condition: UNTIL FORCE d op v", span, hint="e.g. UNTIL FORCE Y > 10"
            )
        guard = _guard_error(upper[: span.column - 1], tok.type, span)
        if guard is not None:
            return guard
        names = _shown(expected)
        message = f"unexpected {got}"
        if 0 < len(names) <= 4:
            message += ", expected " + " or ".join(names)
        return Diagnostic("error", message, span, hint=hint)
    return Diagnostic("error", "syntax error", Span.point(lineno, max(col, 1)), hint=hint)


_GUARD_HINT = "a guard is written UNTIL FORCE d op v: d one of X Y Z ROLL PITCH YAW, op one of > < >= <="


def _guard_error(before: str, token: str, span: Span) -> Diagnostic | None:
    """A syntax error inside UNTIL FORCE or FORCE( ), said in their words (None: not
    inside one). ``before``: the upper-cased line before the unexpected token."""
    if re.search(r"\bFORCE[ \t]*\([ \t]*\Z", before):
        return Diagnostic(
            "error", "FORCE( ) takes a direction: X, Y, Z, ROLL, PITCH or YAW", span, hint="e.g. FORCE(Y)"
        )
    if re.search(r"\bUNTIL[ \t]+FORCE[ \t]*\Z", before) and token == "LPAR":
        return Diagnostic(
            "error", "UNTIL FORCE takes its direction without parentheses", span, hint="e.g. UNTIL FORCE Y > 10"
        )
    if re.search(r"\bUNTIL[ \t]+FORCE[ \t]*\Z", before):
        return Diagnostic("error", "UNTIL FORCE needs a direction: X, Y, Z, ROLL, PITCH or YAW", span, hint=_GUARD_HINT)
    if token == "UNTIL" and re.search(r"\bUNTIL\b", before):
        return Diagnostic("error", "one UNTIL condition per statement", span)
    if re.search(r"\bUNTIL[ \t]+FORCE[ \t]+[A-Z_][A-Z0-9_]*[ \t]*\Z", before):
        return Diagnostic("error", "UNTIL FORCE d needs a comparison: > < >= <=", span, hint=_GUARD_HINT)
    return None


# ---------------------------------------------------------------- lines and programs


def _parse_line(original: str, lineno: int) -> tuple[_Label | None, Any] | Diagnostic | None:
    """One line: (label, statement or _Bad or None) with spans on ``lineno``, a
    Diagnostic for a line lark rejects, or None for a blank or comment line."""
    upper = original.rstrip(" \t").translate(_UPPER)
    stripped = upper.lstrip(" \t")
    if not stripped or stripped[0] == "*":
        return None
    if len(upper) > MAX_LINE_LENGTH:
        return Diagnostic(
            "error",
            f"line too long: {len(upper)} characters, at most {MAX_LINE_LENGTH}",
            Span.point(lineno, MAX_LINE_LENGTH + 1),
            hint="split the statement: give parts of a long expression to variables first",
        )
    try:
        # the transformer runs inside parse, so lark returns its (label, statement) pair,
        # not the Tree its annotation promises
        parsed: Any = _parser().parse(upper, start="line")
        tok, stmt = parsed
    except UnexpectedInput as exc:
        return _syntax_error(original, upper, lineno, exc)
    except _Refused as refused:
        return refused.bad.diagnostic(original, lineno)
    except _TooDeep:
        start = _STATEMENT_START.match(upper).end() + 1  # type: ignore[union-attr]  # the pattern matches any text (all its parts are optional)
        return Diagnostic(
            "error",
            f"expression nested too deeply (more than {MAX_DEPTH} levels)",
            Span(lineno, start, lineno, len(upper) + 1),
            hint="assign parts of it to variables first",
        )
    except _BadAtom as exc:
        return exc.bad.diagnostic(original, lineno)
    label = None if tok is None else (str(tok), tok.column, tok.end_column)
    if isinstance(stmt, ast.Print):
        stmt = _with_user_text(stmt, original)
    if isinstance(stmt, _Bad):
        return label, stmt.diagnostic(original, lineno)
    return label, (stmt if stmt is None or lineno == 1 else _moved(stmt, lineno))


def _with_user_text(stmt: ast.Print, original: str) -> ast.Print:
    """PRINT with its string literals as the user wrote them (the lexer saw them upper-cased)."""
    items = tuple(
        ast.Text(original[i.span.column : i.span.end_column - 2], i.span) if isinstance(i, ast.Text) else i
        for i in stmt.items
    )
    return ast.Print(items, stmt.span)


_LOOP_WORDS = {ast.For: ("FOR", "END FOR"), ast.While: ("WHILE", "END WHILE")}


def _match_loops(lines: Sequence[ast.Line]) -> tuple[dict[int, int], list[Diagnostic]]:
    """Which END FOR / END WHILE closes which FOR / WHILE (indexes of ``lines``, both
    ways), and the errors of loops that do not nest: an end with no loop open, an end of
    the other kind than the innermost open loop, a loop still open at the end of the
    program, a loop nested deeper than MAX_LOOP_DEPTH. After a wrong end the matching
    goes on as the user most likely meant it (one error per mistake): it closes the
    innermost loop of its kind and the loops inside that one, else the innermost loop."""
    partners: dict[int, int] = {}
    errors: list[Diagnostic] = []
    open_loops: list[int] = []  # indexes of the heads, innermost last
    for i, line in enumerate(lines):
        stmt = line.statement
        if isinstance(stmt, ast.LOOP_HEADS):
            open_loops.append(i)
            if len(open_loops) == MAX_LOOP_DEPTH + 1:
                errors.append(
                    Diagnostic(
                        "error",
                        f"{_LOOP_WORDS[type(stmt)][0]}: loops nested too deeply (more than {MAX_LOOP_DEPTH})",
                        stmt.span,
                        hint="move the inner loops into a subroutine (GOSUB)",
                    )
                )
            continue
        if not isinstance(stmt, ast.LOOP_ENDS):
            continue
        kind = ast.For if isinstance(stmt, ast.EndFor) else ast.While
        head_word, end_word = _LOOP_WORDS[kind]
        if not open_loops:
            errors.append(
                Diagnostic(
                    "error",
                    f"{end_word} without {head_word}: no loop is open here",
                    stmt.span,
                    hint=f"a loop starts with {USAGE[head_word]}",
                )
            )
            continue
        innermost = open_loops[-1]
        inner_stmt = lines[innermost].statement
        if not isinstance(inner_stmt, kind):
            inner_head, inner_end = _LOOP_WORDS[type(inner_stmt)]
            inner_line = inner_stmt.span.line
            same = [k for k in open_loops if isinstance(lines[k].statement, kind)]
            if same:
                hint = (
                    f"close the {inner_head} of line {inner_line} with {inner_end} before this line; "
                    f"this {end_word} then closes the {head_word} of line {lines[same[-1]].statement.span.line}"
                )
                del open_loops[open_loops.index(same[-1]) + 1 :]
            else:
                hint = f"write {inner_end} to close the {inner_head} of line {inner_line}"
            errors.append(
                Diagnostic(
                    "error",
                    f"{end_word} cannot close the {inner_head} loop of line {inner_line}: "
                    "loops nest, the last one opened closes first",
                    stmt.span,
                    hint=hint,
                )
            )
        head = open_loops.pop()
        partners[head], partners[i] = i, head
    for head in open_loops:
        stmt = lines[head].statement
        head_word, end_word = _LOOP_WORDS[type(stmt)]
        hint = f"close the loop with {end_word} after its last statement"
        # V+ closes every block with END; in RRL END ends the program: say so at the first one
        inside = next((ln for ln in lines[head + 1 :] if isinstance(ln.statement, ast.End)), None)
        if inside is not None:
            hint = (
                f"the END of line {inside.statement.span.line} ends the program, it does not close a loop: "
                f"write {end_word} there"
            )
        message = f"{head_word} without {end_word}: the program ends inside the loop"
        errors.append(Diagnostic("error", message, stmt.span, hint=hint))
    return partners, errors


def _assemble(source: Source, lines: Sequence[str], first: int, *, whole: bool = True) -> ast.Program:
    """Parse ``lines`` (the first is line ``first``) and build the program, or raise
    SourceError with every error, in line order. ``whole``: the lines are a whole
    program, whose loops must nest (not a single line of the teach session)."""
    program: list[ast.Line] = []
    labels: dict[int, int] = {}
    first_seen: dict[int, int] = {}
    errors: list[Diagnostic] = []
    for lineno, original in enumerate(lines, first):
        result = _parse_line(original, lineno)
        if result is None:
            continue
        if isinstance(result, Diagnostic):
            errors.append(result)
            continue
        label_tok, stmt = result
        label: int | None = None
        if label_tok is not None:
            label_text, label_column, label_end = label_tok
            span = Span(lineno, label_column, lineno, label_end)
            number = _small_integer(label_text)
            if number is None:
                errors.append(Diagnostic("error", f"label too large, got '{label_text}'", span))
            else:
                label = number
                if label in labels:
                    message = f"label {label} is used twice (first on line {first_seen[label]})"
                    errors.append(Diagnostic("error", message, span, hint="labels must be unique"))
                else:
                    labels[label] = len(program)
                    first_seen[label] = lineno
            if stmt is not None and not isinstance(stmt, Diagnostic) and stmt.span.column <= label_end:
                errors.append(Diagnostic("error", "put a blank between the label and the statement", span))
        if isinstance(stmt, Diagnostic):
            errors.append(stmt)
        elif stmt is not None:
            program.append(ast.Line(label, stmt))
    loops: dict[int, int] = {}
    if whole and not errors:  # a line that does not parse may be a loop's head or end
        loops, loop_errors = _match_loops(program)
        errors.extend(loop_errors)
    if errors:
        errors.sort(key=lambda d: (d.span.line, d.span.column) if d.span else (0, 0))
        raise SourceError(source, errors)
    return ast.Program(source, tuple(program), labels, loops)


def parse(source: Source) -> ast.Program:
    """Parse a whole program.

    Raises :class:`rrl.errors.SourceError` carrying every syntax error of every line, in
    line order. An empty text is a valid, empty program.
    """
    return _assemble(source, source.lines, 1)


def parse_line(text: str, line: int = 1, name: str = "<input>") -> ast.Line | None:
    """Parse one line typed at the teach session; ``line`` is its number for spans.

    Returns None for a blank line, a comment or a lone label. Raises SourceError (whose
    source shows ``text`` as line ``line``).
    """
    line = max(int(line), 1)
    source = Source(name, "\n" * (line - 1) + text)
    physical = split_lines(text)
    if len(physical) > 1:
        raise SourceError(source, [Diagnostic("error", "one statement per line", Span.point(line, 1))])
    if not physical:
        return None
    program = _assemble(source, physical, line, whole=False)
    return program.lines[0] if program.lines else None
