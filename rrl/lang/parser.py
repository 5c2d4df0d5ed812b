"""Parser of RRL: program text -> :mod:`rrl.lang.ast`.

The grammar (``grammar.lark``, one RRL line) is run by lark's LALR parser with the
contextual lexer; a transformer builds the AST nodes while parsing (no parse tree).
This is the only module of rrl that imports lark.

Lexical rules applied here, before lark sees the text:

- RRL is case-insensitive: the ASCII letters of the text are upper-cased (this keeps
  every column where it was, so spans point into the user's text; messages quote the
  user's own spelling).
- Lines are split as :class:`rrl.errors.Source` splits them, so line numbers agree with
  the renderer.

Each line is parsed on its own (lines are independent, so every error of every line
is reported). Speed: lark is the reference, but a valid line is normally built without
it. A simple line (single blanks between keywords, plain numbers, names and "=") is
built straight from its words (:func:`_simple_line`); any other line is tokenised with
one regular expression and parsed by a small recursive-descent parser of the same
grammar (:func:`_general_line`). Both build the nodes and spans the lark callbacks
build, and leave every unusual line, every line with an error among them, to lark, so
messages come from one place. tests/test_parser.py checks all three agree.
"""

from __future__ import annotations

import dataclasses
import difflib
import gc
import re
import string
import threading
from functools import lru_cache
from importlib import resources
from typing import Any, Sequence

from lark import Lark, Token, Transformer, UnexpectedCharacters, UnexpectedInput, UnexpectedToken, v_args

from rrl.errors import Diagnostic, Source, SourceError, Span
from rrl.lang import ast

__all__ = ["parse", "parse_line", "MAX_DEPTH", "STATEMENT_KEYWORDS", "USAGE"]

#: Deepest expression accepted (levels of parentheses / operators).
MAX_DEPTH = 100
#: Longest integer literal (labels, channels, signals, tools), in digits.
_MAX_INT_DIGITS = 9

_UPPER = str.maketrans(string.ascii_lowercase, string.ascii_uppercase)

#: How each statement is written, for messages and the teach session's help.
USAGE: dict[str, str] = {
    "MAXSP": "MAXSP = v_lin v_rot",
    "SPEED": "SPEED = pct",
    "TCP": "TCP n = x y z roll pitch yaw",
    "POINT": "POINT p = x y z roll pitch yaw  (or POINT p = q)",
    "HERE": "HERE p",
    "MOVE": "MOVE TO p",
    "MOVES": "MOVES TO p",
    "APPRO": "APPRO TO p FOR dx dy dz [droll dpitch dyaw]",
    "DEPART": "DEPART FOR dx dy dz [droll dpitch dyaw]",
    "HOME": "HOME",
    "CALIBRATE": "CALIBRATE FS",
    "FSEL": "FSEL s1 s2 s3 s4 s5 s6",
    "FTRACK": "FTRACK c1 c2 c3 c4 c5 c6 [UNTIL SIG n | UNTIL TIME t]",
    "DELAY": "DELAY t",
    "SIGNAL": "SIGNAL n  (or SIGNAL -n)",
    "WAIT": "WAIT SIG n  (or WAIT SIG -n)",
    "GOTO": "GOTO label",
    "IF": "IF expr op expr THEN GOTO label",
    "END": "END",
}
STATEMENT_KEYWORDS: tuple[str, ...] = tuple(USAGE)
KEYWORDS: frozenset[str] = frozenset(STATEMENT_KEYWORDS) | {"TO", "FOR", "FS", "UNTIL", "SIG", "TIME", "THEN"}

_INT_RE = re.compile(r"[+-]?[0-9]+\Z")
_FIRST_WORD = re.compile(r"[ \t]*(?:[0-9]+[ \t]+)?([A-Z_][A-Z0-9_]*)[ \t]*(=?)")


_Label = tuple[str, int, int]  # a listing label: its digits, column and end column


class _Bad:
    """A line that parsed but does not make a statement; carries its diagnostics."""

    __slots__ = ("diagnostics",)

    def __init__(self, *diagnostics: Diagnostic) -> None:
        self.diagnostics = diagnostics


def _plural(n: int, word: str = "value") -> str:
    return f"{n} {word}" if n == 1 else f"{n} {word}s"


class _Build(Transformer):  # type: ignore[type-arg]
    """Lark callbacks: tokens -> AST nodes. Never raises: a bad line becomes a _Bad.

    Lark calls them through :class:`_LarkBuild` (children as arguments); the fast path
    calls these plain functions directly (``_Build.fsel(build, ...)``), which avoids
    the per-call wrapping of ``v_args``.
    """

    def __init__(self) -> None:
        super().__init__()
        self.offset = 0  # physical line of the first line of the text being parsed, minus 1
        self.original: Sequence[str] = ()  # the user's lines, for quoting

    # ------------------------------------------------------------ helpers

    def _span(self, tok: Token) -> Span:
        off = self.offset
        return Span(tok.line + off, tok.column, tok.end_line + off, tok.end_column)  # type: ignore[operator]

    def _item_span(self, item: Any) -> Span:
        return self._span(item) if isinstance(item, Token) else item.span

    def _quote(self, span: Span) -> str:
        if 1 <= span.line <= len(self.original):
            return self.original[span.line - 1][span.column - 1 : span.end_column - 1]
        return ""

    def _error(self, message: str, span: Span, hint: str | None = None) -> _Bad:
        return _Bad(Diagnostic("error", message, span, hint=hint))

    def _expr(self, item: Any) -> ast.Expr:
        if not isinstance(item, Token):
            return item
        if item.type == "NUMBER":
            return ast.Number(float(item), self._span(item))
        if item.type == "NAME":
            return ast.Variable(str(item), self._span(item))
        return _Build.signed_variable(self, item)

    def _values(
        self, what: str, items: list[Any], counts: tuple[int, ...], after: Token
    ) -> tuple[ast.Expr, ...] | _Bad:
        """Check the count and separation of an argument list; the values as Exprs."""
        bad = self._separation(items)
        if bad is not None:
            return bad
        if len(items) not in counts:
            want = " or ".join(str(c) for c in counts)
            span = self._list_span(items, after)
            noun = "value" if counts == (1,) else "values"
            usage = USAGE.get(what.split()[0])
            return self._error(f"{what} takes {want} {noun}, got {len(items)}", span,
                               hint=f"write {usage}" if usage else None)
        return tuple(self._expr(i) for i in items)

    def _separation(self, items: list[Any]) -> _Bad | None:
        for a, b in zip(items, items[1:]):
            sa, sb = self._item_span(a), self._item_span(b)
            if sa.end_line == sb.line and sa.end_column >= sb.column:
                text = self._quote(sa.to(sb))
                return self._error(
                    f"'{text}': separate values with blanks; write arithmetic in parentheses",
                    sa.to(sb), hint=f"e.g. ({text}) for one value",
                )
        return None

    def _list_span(self, items: list[Any], after: Token) -> Span:
        if items:
            return self._item_span(items[0]).to(self._item_span(items[-1]))
        s = self._span(after)
        return Span.point(s.end_line, s.end_column)

    def _end_span(self, start: Token, items: list[Any], after: Token) -> Span:
        last = self._item_span(items[-1]) if items else self._span(after)
        return self._span(start).to(last)

    def _int(self, what: str, items: list[Any], after: Token, *, signed: bool) -> tuple[int, Span, bool] | _Bad:
        """Exactly one integer literal: (value, span, negative)."""
        if len(items) != 1:
            return self._error(f"{what} takes one {'' if signed else 'unsigned '}integer, got {_plural(len(items))}",
                               self._list_span(items, after))
        item = items[0]
        span = self._item_span(item)
        if not (isinstance(item, Token) and item.type == "NUMBER" and _INT_RE.match(item)):
            return self._error(f"{what} takes an integer literal, got '{self._quote(span)}'", span)
        text = str(item)
        negative = text.startswith("-")
        if not signed and text[0] in "+-":
            return self._error(f"{what} takes an unsigned integer, got '{self._quote(span)}'", span)
        digits = text.lstrip("+-")
        if len(digits.lstrip("0")) > _MAX_INT_DIGITS:
            return self._error(f"{what}: integer too large, got '{self._quote(span)}'", span)
        return int(text), span, negative

    def _location(self, what: str, items: list[Any], after: Token) -> ast.LocationRef | _Bad:
        if len(items) != 1:
            return self._error(f"{what} takes one location, got {_plural(len(items))}", self._list_span(items, after),
                               hint="a location is named by a number or a name")
        return self._location_item(what, items[0])

    def _location_item(self, what: str, item: Any) -> ast.LocationRef | _Bad:
        span = self._item_span(item)
        if isinstance(item, Token):
            if item.type == "NAME":
                return ast.LocationRef(str(item), span)
            if item.type == "NUMBER" and item.isdigit():
                digits = item.lstrip("0") or "0"
                if len(digits) <= _MAX_INT_DIGITS:
                    return ast.LocationRef(digits, span)
        return self._error(f"{what}: a location is named by a number or a name, got '{self._quote(span)}'", span)

    @staticmethod
    def _is_location(item: Any) -> bool:
        return isinstance(item, Token) and (item.type == "NAME" or (item.type == "NUMBER" and item.isdigit()))

    def _depth_checked(self, stmt: Any, exprs: Sequence[ast.Expr]) -> Any:
        """The statement, or a _Bad if an expression nests deeper than MAX_DEPTH."""
        if stmt.span.end_column <= MAX_DEPTH:  # too short to be that deep
            return stmt
        depth = deepest = 0
        for ch in self._quote(stmt.span):
            if ch == "(":
                depth += 1
                deepest = max(deepest, depth)
            elif ch == ")":
                depth -= 1
        if deepest > MAX_DEPTH:
            return self._error(f"expression nested too deeply (more than {MAX_DEPTH} levels)", stmt.span)
        stack = [(e, 1) for e in exprs]
        while stack:
            e, d = stack.pop()
            if d > MAX_DEPTH:
                return self._error(f"expression nested too deeply (more than {MAX_DEPTH} levels)", stmt.span)
            if isinstance(e, ast.Binary):
                stack.append((e.left, d + 1))
                stack.append((e.right, d + 1))
            elif isinstance(e, ast.Negate):
                stack.append((e.operand, d + 1))
        return stmt

    # ------------------------------------------------------------ program and line

    def program(self, *lines: Any) -> list[Any]:
        return list(lines)

    def line(self, *children: Any) -> tuple[Token | None, Any]:
        if not children:
            return (None, None)
        first = children[0]
        if isinstance(first, Token) and first.type == "LABEL":
            return (first, children[1] if len(children) > 1 else None)
        return (None, first)

    # ------------------------------------------------------------ expressions

    def number(self, tok: Token) -> ast.Number:
        return ast.Number(float(tok), self._span(tok))

    def variable(self, tok: Token) -> ast.Variable:
        return ast.Variable(str(tok), self._span(tok))

    def signed_variable(self, tok: Token) -> ast.Expr:
        span = self._span(tok)
        var = ast.Variable(str(tok)[1:], Span(span.line, span.column + 1, span.end_line, span.end_column))
        return ast.Negate(var, span) if tok[0] == "-" else var

    def negate(self, minus: Token, operand: ast.Expr) -> ast.Negate:
        return ast.Negate(operand, self._span(minus).to(operand.span))

    def plus(self, _plus: Token, operand: ast.Expr) -> ast.Expr:
        return operand

    def binary(self, left: ast.Expr, op: Token, right: ast.Expr) -> ast.Binary:
        return ast.Binary(str(op), left, right, left.span.to(right.span))  # type: ignore[arg-type]

    def paren(self, lpar: Token, inner: ast.Expr, rpar: Token) -> ast.Expr:
        if lpar[0] == "-":
            return ast.Negate(inner, self._span(lpar).to(self._span(rpar)))
        return inner

    def arg_paren(self, lpar: Token, inner: ast.Expr, rpar: Token) -> ast.Expr:
        span = self._span(lpar).to(self._span(rpar))
        if lpar[0] == "-":
            return ast.Negate(inner, span)
        return dataclasses.replace(inner, span=span)

    def args(self, *items: Any) -> list[Any]:
        return list(items)

    def comparison(self, *tok: Token) -> str:
        return str(tok[0]) if tok else "="

    # ------------------------------------------------------------ statements

    def maxsp(self, kw: Token, items: list[Any]) -> Any:
        values = self._values("MAXSP", items, (2,), kw)
        if isinstance(values, _Bad):
            return values
        return self._depth_checked(ast.Maxsp(values[0], values[1], self._end_span(kw, items, kw)), values)

    def speed(self, kw: Token, items: list[Any]) -> Any:
        values = self._values("SPEED", items, (1,), kw)
        if isinstance(values, _Bad):
            return values
        return self._depth_checked(ast.Speed(values[0], self._end_span(kw, items, kw)), values)

    def tcp(self, kw: Token, tool_items: list[Any], items: list[Any]) -> Any:
        tool = self._int("TCP tool number", tool_items, kw, signed=False)
        if isinstance(tool, _Bad):
            return tool
        values = self._values("TCP", items, (6,), kw if not tool_items else tool_items[-1])
        if isinstance(values, _Bad):
            return values
        return self._depth_checked(ast.Tcp(tool[0], tool[1], values, self._end_span(kw, items, kw)), values)

    def point(self, kw: Token, loc_items: list[Any], items: list[Any]) -> Any:
        loc = self._location("POINT", loc_items, kw)
        if isinstance(loc, _Bad):
            return loc
        if len(items) == 1 and self._is_location(items[0]):
            copy = self._location_item("POINT", items[0])
            if isinstance(copy, _Bad):
                return copy
            return ast.Point(loc, None, copy, self._span(kw).to(copy.span))
        bad = self._separation(items)
        if bad is not None:
            return bad
        if len(items) != 6:
            return self._error(f"POINT takes 6 values or a location to copy, got {len(items)}",
                               self._list_span(items, kw), hint=f"write {USAGE['POINT']}")
        values = tuple(self._expr(i) for i in items)
        return self._depth_checked(ast.Point(loc, values, None, self._end_span(kw, items, kw)), values)

    def here(self, kw: Token, items: list[Any]) -> Any:
        loc = self._location("HERE", items, kw)
        if isinstance(loc, _Bad):
            return loc
        return ast.Here(loc, self._span(kw).to(loc.span))

    def move(self, kw: Token, to: Token, items: list[Any]) -> Any:
        what = f"{kw} TO"
        loc = self._location(what, items, to)
        if isinstance(loc, _Bad):
            return loc
        return ast.Move(loc, kw == "MOVES", self._span(kw).to(loc.span))

    def appro(self, kw: Token, to: Token, loc_items: list[Any], for_: Token, items: list[Any]) -> Any:
        loc = self._location("APPRO TO", loc_items, to)
        if isinstance(loc, _Bad):
            return loc
        values = self._values("APPRO ... FOR", items, (3, 6), for_)
        if isinstance(values, _Bad):
            return values
        return self._depth_checked(ast.Appro(loc, values, self._end_span(kw, items, for_)), values)

    def depart(self, kw: Token, for_: Token, items: list[Any]) -> Any:
        values = self._values("DEPART FOR", items, (3, 6), for_)
        if isinstance(values, _Bad):
            return values
        return self._depth_checked(ast.Depart(values, self._end_span(kw, items, for_)), values)

    def home(self, kw: Token) -> ast.Home:
        return ast.Home(self._span(kw))

    def calibrate(self, kw: Token, fs: Token) -> ast.Calibrate:
        return ast.Calibrate(self._span(kw).to(self._span(fs)))

    def end(self, kw: Token) -> ast.End:
        return ast.End(self._span(kw))

    def fsel(self, kw: Token, items: list[Any]) -> Any:
        bad = self._separation(items)
        if bad is not None:
            return bad
        if len(items) != 6:
            return self._error(f"FSEL takes 6 values, got {len(items)}", self._list_span(items, kw),
                               hint="one per direction x y z roll pitch yaw: 0 = position control, n = A/D channel n")
        selection: list[int] = []
        spans: list[Span] = []
        for item in items:
            span = self._item_span(item)
            if not (isinstance(item, Token) and item.type == "NUMBER" and _INT_RE.match(item)) or \
                    len(item.lstrip("+-").lstrip("0")) > _MAX_INT_DIGITS:
                return self._error(f"FSEL values are integer literals (A/D channel numbers), got '{self._quote(span)}'",
                                   span, hint="0 = position control, n = force control on channel n, -n = reversed sign")
            selection.append(int(item))
            spans.append(span)
        return ast.Fsel(tuple(selection), tuple(spans), self._end_span(kw, items, kw))

    def until_sig(self, kw: Token, items: list[Any]) -> Any:
        n = self._int("UNTIL SIG", items, kw, signed=True)
        if isinstance(n, _Bad):
            return n
        value, span, negative = n
        if negative:
            return self._error("UNTIL SIG waits for an input to turn on; the input number cannot be negative", span)
        return ast.UntilSignal(value, self._span(kw).to(span))

    def until_time(self, kw: Token, items: list[Any]) -> Any:
        values = self._values("UNTIL TIME", items, (1,), kw)
        if isinstance(values, _Bad):
            return values
        return ast.UntilTime(values[0], self._end_span(kw, items, kw))

    def ftrack(self, kw: Token, items: list[Any], until_kw: Token | None = None, until: Any = None) -> Any:
        values = self._values("FTRACK", items, (6,), kw)
        if isinstance(values, _Bad):
            return values
        if isinstance(until, _Bad):
            return until
        if until is None:
            span = self._end_span(kw, items, kw)
            exprs = values
        else:
            span = self._span(kw).to(until.span)
            exprs = values + ((until.seconds,) if isinstance(until, ast.UntilTime) else ())
        return self._depth_checked(ast.Ftrack(values, until, span), exprs)

    def delay(self, kw: Token, items: list[Any]) -> Any:
        values = self._values("DELAY", items, (1,), kw)
        if isinstance(values, _Bad):
            return values
        return self._depth_checked(ast.Delay(values[0], self._end_span(kw, items, kw)), values)

    def signal(self, kw: Token, items: list[Any]) -> Any:
        n = self._int("SIGNAL", items, kw, signed=True)
        if isinstance(n, _Bad):
            return n
        value, span, negative = n
        if negative and value == 0:
            return self._error("SIGNAL -0 cannot switch an output off: outputs are numbered from 1", span)
        return ast.Signal(abs(value), not negative, self._span(kw).to(span))

    def wait(self, kw: Token, sig: Token, items: list[Any]) -> Any:
        n = self._int("WAIT SIG", items, sig, signed=True)
        if isinstance(n, _Bad):
            return n
        value, span, negative = n
        return ast.WaitSignal(abs(value), not negative, self._span(kw).to(span))

    def goto(self, kw: Token, items: list[Any]) -> Any:
        n = self._int("GOTO", items, kw, signed=False)
        if isinstance(n, _Bad):
            return n
        return ast.Goto(n[0], n[1], self._span(kw).to(n[1]))

    def ifgoto(self, kw: Token, left: ast.Expr, op: str, right: ast.Expr, _then: Token, goto: Token,
               items: list[Any]) -> Any:
        n = self._int("GOTO", items, goto, signed=False)
        if isinstance(n, _Bad):
            return n
        stmt = ast.IfGoto(left, op, right, n[0], n[1], self._span(kw).to(n[1]))  # type: ignore[arg-type]
        return self._depth_checked(stmt, (left, right))

    def assign(self, name: Token, value: ast.Expr) -> Any:
        return self._depth_checked(ast.Assign(str(name), value, self._span(name).to(value.span)), (value,))


# ---------------------------------------------------------------- the lark parser


# The callbacks as lark calls them (children as arguments). v_args only wraps methods a
# class defines itself, so the subclass gets its own copies of the callbacks.
_LarkBuild = v_args(inline=True)(type("_LarkBuild", (_Build,), {
    name: f for name, f in vars(_Build).items() if not name.startswith("_") and callable(f)
}))

class _KeywordsEverywhere:
    """A no-op post-lexer whose only job is ``always_accept``: every state's lexer knows
    every keyword, so a keyword is never taken for a NAME (``FOR = 1`` is an error, not
    a variable called FOR)."""

    always_accept = tuple(sorted(KEYWORDS))

    def process(self, stream: Any) -> Any:
        return stream


_lock = threading.Lock()  # the transformer holds per-call state (offset, original lines)


@lru_cache(maxsize=1)
def _parser() -> tuple[Lark, _Build]:
    grammar = resources.files("rrl.lang").joinpath("grammar.lark").read_text(encoding="utf-8")
    build = _LarkBuild()
    lark = Lark(grammar, parser="lalr", lexer="contextual", start=["program", "line"], transformer=build,
                maybe_placeholders=False, postlex=_KeywordsEverywhere())
    return lark, build


# Names of terminals as a user reads them in "expected ..." lists.
_SHOWN = {
    "_VALUE": "a value", "NUMBER": "a number", "NAME": "a name", "LPAR": "'('", "RPAR": "')'", "$END": "end of line",
    "_NL": "end of line", "_EQ": "'='", "CMP": "a comparison (= <> < > <= >=)",
    "PLUS": "an operator", "MINUS": "an operator", "STAR": "an operator", "SLASH": "an operator",
}
_NOT_SHOWN = {"NUMBER", "SNAME", "SLPAR", "LABEL", "_COMMENT"}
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


def _usage_hint(upper: str) -> str | None:
    m = _FIRST_WORD.match(upper)
    if m and m.group(1) in USAGE:
        return f"write {USAGE[m.group(1)]}"
    return None


def _syntax_error(original: str, upper: str, lineno: int, exc: UnexpectedInput) -> Diagnostic:
    """A friendly diagnostic for a line lark rejected."""
    m = _FIRST_WORD.match(upper)
    if m and m.group(1) not in KEYWORDS and not m.group(2):
        word_span = Span(lineno, m.start(1) + 1, lineno, m.end(1) + 1)
        word = original[m.start(1) : m.end(1)]
        close = difflib.get_close_matches(m.group(1), STATEMENT_KEYWORDS, n=1, cutoff=0.6)
        message = f"unknown statement '{word}'" + (f" (did you mean {close[0]}?)" if close else "")
        return Diagnostic("error", message, word_span,
                          hint=None if close else "a variable is given a value with name = expr")
    hint = _usage_hint(upper)
    if m and m.group(1) not in USAGE and isinstance(exc, UnexpectedToken) and exc.token.column == m.start(1) + 1:
        word_span = Span(lineno, m.start(1) + 1, lineno, m.end(1) + 1)
        return Diagnostic("error", f"'{original[m.start(1) : m.end(1)]}' cannot start a statement", word_span,
                          hint=f"{m.group(1)} is a keyword; statements are {', '.join(STATEMENT_KEYWORDS)}")
    if isinstance(exc, UnexpectedCharacters):
        col = exc.column
        ch = original[col - 1] if 0 < col <= len(original) else ""
        shown = f"'{ch}'" if ch.isprintable() and not ch.isspace() else f"U+{ord(ch):04X}" if ch else "character"
        return Diagnostic("error", f"unexpected character {shown}", Span.point(lineno, col), hint=hint)
    if isinstance(exc, UnexpectedToken):
        tok = exc.token
        expected = set(exc.expected)
        try:  # what the parser (not the lexer, which knows every keyword) accepts here
            state = exc.state
            expected = {t for t in state.parse_conf.states[state.position] if t.isupper()}  # type: ignore[union-attr]
        except (AttributeError, KeyError, TypeError):
            pass
        if tok.type in ("$END", "_NL"):
            col = len(original.rstrip()) + 1
            span = Span.point(lineno, col)
            got = "end of line"
        else:
            span = Span(lineno, tok.column, lineno, tok.end_column)  # type: ignore[arg-type]
            got = f"'{original[span.column - 1 : span.end_column - 1]}'"
        if tok.type in _OPERATORS and "NUMBER" in expected and "MINUS" not in expected:
            before = re.search(r"(\S+)[ \t]*\Z", original[: span.column - 1])
            after = re.match(r"[ \t]*([^\s()]+)", original[span.end_column - 1 :])
            example = f"({before.group(1) if before else 'a'} {tok} {after.group(1) if after else 'b'})"
            note = "values are separated by blanks"
            if tok in "+-" and after:
                note += f"; a sign belongs directly before its number: {tok}{after.group(1)}"
            return Diagnostic("error", f"'{tok}' between values: write arithmetic in parentheses: {example}", span,
                              hint=note)
        if expected and expected <= {"SIG", "TIME"}:
            return Diagnostic("error", "UNTIL needs a condition: UNTIL SIG n or UNTIL TIME t", span)
        names = _shown(expected)
        message = f"unexpected {got}"
        if 0 < len(names) <= 4:
            message += ", expected " + " or ".join(names)
        return Diagnostic("error", message, span, hint=hint)
    return Diagnostic("error", "syntax error", Span.point(lineno, max(getattr(exc, "column", 1), 1)), hint=hint)


# ---------------------------------------------------------------- the direct builder

# Building the nodes is a large part of parsing, so the direct builder skips the
# per-field object.__setattr__ of the frozen dataclasses' __init__ (and the Python-level
# __new__ of the Span named tuple): the objects are the same (tests/test_parser.py
# compares them with the lark path's).
_new = tuple.__new__  # _new(Span, (line, column, end_line, end_column)) is Span(...)


def _constructor(cls: Any) -> Any:
    """A faster ``cls(*fields)`` for a frozen slots dataclass without __post_init__
    (``cls`` itself for any other class): a new object whose slots are set directly."""
    names = [f.name for f in dataclasses.fields(cls)]
    if getattr(cls, "__slots__", None) != tuple(names) or hasattr(cls, "__post_init__") or len(names) > 4:
        return cls
    new = object.__new__
    setters = [getattr(cls, name).__set__ for name in names]
    if len(names) == 1:
        (s0,) = setters

        def make1(a: Any) -> Any:
            obj = new(cls)
            s0(obj, a)
            return obj
        return make1
    if len(names) == 2:
        s0, s1 = setters

        def make2(a: Any, b: Any) -> Any:
            obj = new(cls)
            s0(obj, a)
            s1(obj, b)
            return obj
        return make2
    if len(names) == 3:
        s0, s1, s2 = setters

        def make3(a: Any, b: Any, c: Any) -> Any:
            obj = new(cls)
            s0(obj, a)
            s1(obj, b)
            s2(obj, c)
            return obj
        return make3
    s0, s1, s2, s3 = setters

    def make4(a: Any, b: Any, c: Any, d: Any) -> Any:
        obj = new(cls)
        s0(obj, a)
        s1(obj, b)
        s2(obj, c)
        s3(obj, d)
        return obj
    return make4


_Appro = _constructor(ast.Appro)
_Assign = _constructor(ast.Assign)
_Binary = _constructor(ast.Binary)
_Calibrate = _constructor(ast.Calibrate)
_Delay = _constructor(ast.Delay)
_Depart = _constructor(ast.Depart)
_End = _constructor(ast.End)
_Fsel = _constructor(ast.Fsel)
_Ftrack = _constructor(ast.Ftrack)
_Goto = _constructor(ast.Goto)
_Here = _constructor(ast.Here)
_Home = _constructor(ast.Home)
_IfGoto = _constructor(ast.IfGoto)
_LocationRef = _constructor(ast.LocationRef)
_Maxsp = _constructor(ast.Maxsp)
_Move = _constructor(ast.Move)
_Negate = _constructor(ast.Negate)
_Number = _constructor(ast.Number)
_Point = _constructor(ast.Point)
_Signal = _constructor(ast.Signal)
_Speed = _constructor(ast.Speed)
_Tcp = _constructor(ast.Tcp)
_UntilSignal = _constructor(ast.UntilSignal)
_UntilTime = _constructor(ast.UntilTime)
_Variable = _constructor(ast.Variable)
_WaitSignal = _constructor(ast.WaitSignal)
_Line = _constructor(ast.Line)


# One token of a line: (kind, text, column, end_column). Kinds: "NUM" (a number, signed
# or not), "NAME", "SNAME" (a signed name), "LPAR", "SLPAR" (a signed "("), "RPAR",
# "+", "-", "*", "/", "=", "CMP", a keyword (its own text), "$END" (after the last one).
_Tok = tuple[str, str, int, int]

# Blanks, then one token: a number, a (signed) word, a (signed) "(", a two-character
# comparison or any other single character. Every character of a line is in a match.
_TOKEN = re.compile(
    r"([ \t]*)([+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:E[+-]?[0-9]+)?|[+-]?[A-Z_][A-Z0-9_]*|[+-]?\(|<>|<=|>=|[^ \t])"
)
_CLASS: dict[str, str] = {c: "NUM" for c in string.digits}
_CLASS.update({c: "W" for c in string.ascii_uppercase + "_"})
_CLASS.update({"+": "S", "-": "S", ".": ".", "(": "LPAR", ")": "RPAR", "*": "*", "/": "/", "=": "=",
               "<": "CMP", ">": "CMP"})
_WORD_START = frozenset(string.ascii_uppercase + "_")
_NOT_FAST = object()
_PAREN_LIMIT = 40  # deeper nesting is left to lark (and its MAX_DEPTH check)
_DEPTH_CHECKED_FROM = MAX_DEPTH  # a statement ending before this column cannot nest too deeply


class _Decline(Exception):
    """The direct builder leaves this line to lark."""


# A line of only plain numbers (digits and a point, perhaps signed), (signed) names and
# "=", separated by single blanks, is simple (the common case): its words are its
# tokens. _NOT_SIMPLE finds a character that rules a line out: the others are the ASCII
# ones such words are made of.
_NOT_SIMPLE = re.compile(r"[^0-9A-Z_.+=\- ]")
_DIGIT_OR_POINT = frozenset(string.digits + ".")
_KEYWORD_KIND: dict[str, str] = {k: k for k in KEYWORDS}


def _tokens(upper: str) -> list[_Tok] | None:
    """The tokens of any line as lark's contextual lexer makes them in an argument list
    or where an operand may start; None for a character RRL has no token for."""
    out: list[_Tok] = []
    pos = 0
    classes = _CLASS
    keywords = KEYWORDS
    for blanks, text in _TOKEN.findall(upper):
        pos += len(blanks)
        kind = classes.get(text[0])
        if kind is None:
            return None
        if kind == "*" and (not out or (len(out) == 1 and out[0][0] == "NUM")):
            return out  # a comment, or a comment after a label: the rest does not matter
        n = len(text)
        if kind == "W":
            if text in keywords:
                kind = text
            else:
                kind = "NAME"
        elif kind == "S":
            if n == 1:
                kind = text
            else:
                second = text[1]
                kind = "SLPAR" if second == "(" else "SNAME" if second in _WORD_START else "NUM"
        elif kind == ".":
            if n == 1:
                return None
            kind = "NUM"
        out.append((kind, text, pos + 1, pos + 1 + n))
        pos += n
    return out


def _operand(toks: list[_Tok], i: int, line: int, depth: int) -> tuple[ast.Expr, int]:
    """``unary`` of the grammar, at an operand position."""
    t = toks[i]
    kind = t[0]
    if kind == "NUM":
        return _Number(float(t[1]), _new(Span, (line, t[2], line, t[3]))), i + 1
    if kind == "NAME":
        return _Variable(t[1], _new(Span, (line, t[2], line, t[3]))), i + 1
    if kind == "SNAME":
        var = _Variable(t[1][1:], _new(Span, (line, t[2] + 1, line, t[3])))
        return (_Negate(var, _new(Span, (line, t[2], line, t[3]))) if t[1][0] == "-" else var), i + 1
    if depth > _PAREN_LIMIT:
        raise _Decline
    if kind == "LPAR" or kind == "SLPAR":
        inner, i = _sum(toks, i + 1, line, depth + 1)
        r = toks[i]
        if r[0] != "RPAR":
            raise _Decline
        if t[1][0] == "-":
            return _Negate(inner, _new(Span, (line, t[2], line, r[3]))), i + 1
        return inner, i + 1
    if kind == "-":
        operand, i = _operand(toks, i + 1, line, depth + 1)
        return _Negate(operand, _new(Span, (line, t[2], line, operand.span.end_column))), i
    if kind == "+":
        return _operand(toks, i + 1, line, depth + 1)
    raise _Decline


def _product(toks: list[_Tok], i: int, line: int, depth: int) -> tuple[ast.Expr, int]:
    left, i = _operand(toks, i, line, depth)
    while True:
        op = toks[i][0]
        if op != "*" and op != "/":
            return left, i
        right, i = _operand(toks, i + 1, line, depth)
        left = _Binary(op, left, right, _new(Span, (line, left.span.column, line, right.span.end_column)))


def _sum(toks: list[_Tok], i: int, line: int, depth: int) -> tuple[ast.Expr, int]:
    """``expr`` of the grammar. After an operand only operators are acceptable, so lark
    lexes a sign written before a number, a name or "(" as a binary + or -."""
    left, i = _product(toks, i, line, depth)
    while True:
        t = toks[i]
        kind = t[0]
        if kind == "+" or kind == "-":
            i += 1
        elif (kind == "NUM" or kind == "SNAME" or kind == "SLPAR") and t[1][0] in "+-":
            rest = t[1][1:]
            if kind == "SNAME":
                if rest in KEYWORDS:
                    raise _Decline
                kind_rest = "NAME"
            else:
                kind_rest = "NUM" if kind == "NUM" else "LPAR"
            toks[i] = (kind_rest, rest, t[2] + 1, t[3])
            kind = t[1][0]
        else:
            return left, i
        right, i = _product(toks, i, line, depth)
        span = _new(Span, (line, left.span.column, line, right.span.end_column))
        left = _Binary(kind, left, right, span)


def _arg_values(toks: list[_Tok], i: int, line: int) -> tuple[list[ast.Expr], int]:
    """An argument list (``args``) of values separated by blanks, up to the next other token."""
    out: list[ast.Expr] = []
    prev_end = -1
    while True:
        t = toks[i]
        kind = t[0]
        if t[2] == prev_end:  # values must be separated (lark would report it)
            if kind in ("NUM", "NAME", "SNAME", "LPAR", "SLPAR"):
                raise _Decline
        if kind == "NUM":
            out.append(_Number(float(t[1]), _new(Span, (line, t[2], line, t[3]))))
            prev_end = t[3]
            i += 1
        elif kind == "NAME":
            out.append(_Variable(t[1], _new(Span, (line, t[2], line, t[3]))))
            prev_end = t[3]
            i += 1
        elif kind == "SNAME":
            var = _Variable(t[1][1:], _new(Span, (line, t[2] + 1, line, t[3])))
            out.append(_Negate(var, _new(Span, (line, t[2], line, t[3]))) if t[1][0] == "-" else var)
            prev_end = t[3]
            i += 1
        elif kind == "LPAR" or kind == "SLPAR":
            inner, i = _sum(toks, i + 1, line, 1)
            r = toks[i]
            if r[0] != "RPAR":
                raise _Decline
            span = _new(Span, (line, t[2], line, r[3]))
            out.append(_Negate(inner, span) if t[1][0] == "-" else dataclasses.replace(inner, span=span))
            prev_end = r[3]
            i += 1
        else:
            return out, i


def _int_literal(t: _Tok, line: int, *, signed: bool) -> tuple[int, Span]:
    text = t[1]
    digits = text[1:] if text[0] in "+-" else text  # a NUM token holds only ASCII characters
    if t[0] != "NUM" or not digits.isdigit() or (not signed and digits is not text):
        raise _Decline
    if len(digits) > _MAX_INT_DIGITS and len(digits.lstrip("0")) > _MAX_INT_DIGITS:
        raise _Decline
    return int(text), _new(Span, (line, t[2], line, t[3]))


def _location(t: _Tok, line: int) -> ast.LocationRef:
    if t[0] == "NAME":
        return _LocationRef(t[1], _new(Span, (line, t[2], line, t[3])))
    if t[0] == "NUM" and t[1].isdigit():
        digits = t[1].lstrip("0") or "0"
        if len(digits) <= _MAX_INT_DIGITS:
            return _LocationRef(digits, _new(Span, (line, t[2], line, t[3])))
    raise _Decline


def _expect(toks: list[_Tok], i: int, kind: str) -> int:
    if toks[i][0] != kind:
        raise _Decline
    return i + 1


def _count(values: list[ast.Expr], *counts: int) -> tuple[ast.Expr, ...]:
    if len(values) not in counts:
        raise _Decline
    return tuple(values)


def _statement(toks: list[_Tok], s: int, line: int) -> tuple[Any, tuple[ast.Expr, ...]]:
    """The statement starting at toks[s] and the expressions to depth-check."""
    kw = toks[s]
    kind = kw[0]
    col = kw[2]
    i = s + 1
    if kind in ("MOVE", "MOVES"):
        i = _expect(toks, i, "TO")
        loc = _location(toks[i], line)
        _expect(toks, i + 1, "$END")
        return _Move(loc, kind == "MOVES", _new(Span, (line, col, line, loc.span.end_column))), ()
    if kind == "APPRO":
        i = _expect(toks, i, "TO")
        loc = _location(toks[i], line)
        i = _expect(toks, i + 1, "FOR")
        values, i = _arg_values(toks, i, line)
        _expect(toks, i, "$END")
        offset = _count(values, 3, 6)
        return _Appro(loc, offset, _new(Span, (line, col, line, offset[-1].span.end_column))), offset
    if kind == "DEPART":
        i = _expect(toks, i, "FOR")
        values, i = _arg_values(toks, i, line)
        _expect(toks, i, "$END")
        offset = _count(values, 3, 6)
        return _Depart(offset, _new(Span, (line, col, line, offset[-1].span.end_column))), offset
    if kind == "FTRACK":
        values, i = _arg_values(toks, i, line)
        ftrack = _count(values, 6)
        t = toks[i]
        if t[0] == "$END":
            return _Ftrack(ftrack, None, _new(Span, (line, col, line, ftrack[-1].span.end_column))), ftrack
        i = _expect(toks, i, "UNTIL")
        cond = toks[i]
        if cond[0] == "SIG":
            n = toks[i + 1]
            _expect(toks, i + 2, "$END")
            value, span = _int_literal(n, line, signed=True)
            if n[1][0] == "-":
                raise _Decline
            until: Any = _UntilSignal(value, _new(Span, (line, cond[2], line, span.end_column)))
            exprs = ftrack
        elif cond[0] == "TIME":
            values, i = _arg_values(toks, i + 1, line)
            _expect(toks, i, "$END")
            (seconds,) = _count(values, 1)
            until = _UntilTime(seconds, _new(Span, (line, cond[2], line, seconds.span.end_column)))
            exprs = ftrack + (seconds,)
        else:
            raise _Decline
        return _Ftrack(ftrack, until, _new(Span, (line, col, line, until.span.end_column))), exprs
    if kind == "FSEL":
        selection: list[int] = []
        spans: list[Span] = []
        prev_end = -1
        t = toks[i]
        while t[0] != "$END":
            if t[2] == prev_end:
                raise _Decline
            value, span = _int_literal(t, line, signed=True)
            selection.append(value)
            spans.append(span)
            prev_end = t[3]
            i += 1
            t = toks[i]
        if len(selection) != 6:
            raise _Decline
        return _Fsel(tuple(selection), tuple(spans), _new(Span, (line, col, line, prev_end))), ()
    if kind == "POINT":
        loc = _location(toks[i], line)
        i = _expect(toks, i + 1, "=")
        t = toks[i]
        if toks[i + 1][0] == "$END" and (t[0] == "NAME" or (t[0] == "NUM" and t[1].isdigit())):
            copy = _location(t, line)
            return _Point(loc, None, copy, _new(Span, (line, col, line, copy.span.end_column))), ()
        values, i = _arg_values(toks, i, line)
        _expect(toks, i, "$END")
        pose = _count(values, 6)
        return _Point(loc, pose, None, _new(Span, (line, col, line, pose[-1].span.end_column))), pose
    if kind == "NAME":
        i = _expect(toks, i, "=")
        value, i = _sum(toks, i, line, 1)
        _expect(toks, i, "$END")
        return _Assign(kw[1], value, _new(Span, (line, col, line, value.span.end_column))), (value,)
    if kind in ("HOME", "END"):
        _expect(toks, i, "$END")
        span = _new(Span, (line, col, line, kw[3]))
        return (_Home(span) if kind == "HOME" else _End(span)), ()
    if kind == "CALIBRATE":
        fs = toks[i]
        _expect(toks, _expect(toks, i, "FS"), "$END")
        return _Calibrate(_new(Span, (line, col, line, fs[3]))), ()
    if kind in ("MAXSP", "SPEED", "DELAY"):
        if kind != "DELAY":
            i = _expect(toks, i, "=")
        values, i = _arg_values(toks, i, line)
        _expect(toks, i, "$END")
        if kind == "MAXSP":
            v = _count(values, 2)
            return _Maxsp(v[0], v[1], _new(Span, (line, col, line, v[1].span.end_column))), v
        (v1,) = _count(values, 1)
        span = _new(Span, (line, col, line, v1.span.end_column))
        return (_Speed(v1, span) if kind == "SPEED" else _Delay(v1, span)), (v1,)
    if kind == "TCP":
        tool, tool_span = _int_literal(toks[i], line, signed=False)
        i = _expect(toks, i + 1, "=")
        values, i = _arg_values(toks, i, line)
        _expect(toks, i, "$END")
        pose = _count(values, 6)
        return _Tcp(tool, tool_span, pose, _new(Span, (line, col, line, pose[-1].span.end_column))), pose
    if kind == "HERE":
        loc = _location(toks[i], line)
        _expect(toks, i + 1, "$END")
        return _Here(loc, _new(Span, (line, col, line, loc.span.end_column))), ()
    if kind in ("SIGNAL", "WAIT"):
        if kind == "WAIT":
            i = _expect(toks, i, "SIG")
        t = toks[i]
        _expect(toks, i + 1, "$END")
        value, span = _int_literal(t, line, signed=True)
        negative = t[1][0] == "-"
        if kind == "SIGNAL":
            if negative and value == 0:
                raise _Decline
            return _Signal(abs(value), not negative, _new(Span, (line, col, line, span.end_column))), ()
        return _WaitSignal(abs(value), not negative, _new(Span, (line, col, line, span.end_column))), ()
    if kind == "GOTO":
        t = toks[i]
        _expect(toks, i + 1, "$END")
        label, span = _int_literal(t, line, signed=False)
        return _Goto(label, span, _new(Span, (line, col, line, span.end_column))), ()
    if kind == "IF":
        left, i = _sum(toks, i, line, 1)
        t = toks[i]
        if t[0] == "=":
            op = "="
        elif t[0] == "CMP":
            op = t[1]
        else:
            raise _Decline
        right, i = _sum(toks, i + 1, line, 1)
        i = _expect(toks, _expect(toks, i, "THEN"), "GOTO")
        t = toks[i]
        _expect(toks, i + 1, "$END")
        label, span = _int_literal(t, line, signed=False)
        stmt = _IfGoto(left, op, right, label, span, _new(Span, (line, col, line, span.end_column)))
        return stmt, (left, right)
    raise _Decline


# ---------------------------------------------------------------- simple lines

# Most lines are simple (see _NOT_SIMPLE): their words are their tokens, so the nodes are
# built straight from the words, each word's column following from the lengths of the
# words before it. Anything the functions below do not expect sends the line to the
# general tokeniser and _statement (which decline what lark would reject).


def _simple_values(words: list[str], k: int, col: int, line: int) -> tuple[list[ast.Expr], int, int] | None:
    """The values words[k], words[k+1], ... up to a keyword, "=" or the end (column of
    words[k] is col): (values, index of the word after them, its column); None for a
    word that is not a value's token."""
    out: list[ast.Expr] = []
    append = out.append
    n = len(words)
    keyword = _KEYWORD_KIND
    while k < n:
        w = words[k]
        end = col + len(w)
        c = w[0]
        if c in _DIGIT_OR_POINT:
            if not (w.isdigit() or w.replace(".", "", 1).isdigit()):
                return None
            append(_Number(float(w), _new(Span, (line, col, line, end))))
        elif c in _WORD_START:
            if w in keyword:
                break
            if not w.isidentifier():
                return None
            append(_Variable(w, _new(Span, (line, col, line, end))))
        elif c == "=":
            break
        else:  # a sign
            rest = w[1:]
            if rest.isdigit() or rest.replace(".", "", 1).isdigit():
                append(_Number(float(w), _new(Span, (line, col, line, end))))
            elif rest.isidentifier():
                var = _Variable(rest, _new(Span, (line, col + 1, line, end)))
                append(_Negate(var, _new(Span, (line, col, line, end))) if c == "-" else var)
            else:
                return None
        col = end + 1
        k += 1
    return out, k, col


def _simple_location(w: str, col: int, line: int) -> ast.LocationRef | None:
    if w[0] in _WORD_START:
        if w.isidentifier() and w not in _KEYWORD_KIND:
            return _LocationRef(w, _new(Span, (line, col, line, col + len(w))))
    elif w.isdigit():
        digits = w.lstrip("0") or "0"
        if len(digits) <= _MAX_INT_DIGITS:
            return _LocationRef(digits, _new(Span, (line, col, line, col + len(w))))
    return None


def _simple_int(w: str, *, signed: bool) -> int | None:
    digits = w[1:] if w[0] in "+-" else w
    if not digits.isdigit() or (not signed and digits is not w):
        return None
    if len(digits) > _MAX_INT_DIGITS and len(digits.lstrip("0")) > _MAX_INT_DIGITS:
        return None
    return int(w)


def _simple_line(upper: str, line: int) -> tuple[_Label | None, Any] | None:
    """(label, statement) of a simple line, or None (any other line, or one to leave to
    the general path)."""
    if _NOT_SIMPLE.search(upper) is not None or "  " in upper or upper[-1] == " ":
        return None
    stripped = upper.lstrip(" ")
    col = len(upper) - len(stripped) + 1
    words = stripped.split(" ")
    n = len(words)
    label: _Label | None = None
    k = 0
    first = words[0]
    if first[0] in _DIGIT_OR_POINT:
        if not first.isdigit():
            return None
        label = (first, col, col + len(first))
        col += len(first) + 1
        k = 1
        if n == 1:
            return (label, None)
        first = words[1]
    kw = first
    at = col + len(kw) + 1  # column of the next word
    rest = n - k - 1  # words after the keyword
    if kw == "MOVE" or kw == "MOVES" or kw == "HERE":
        if kw == "HERE":
            if rest != 1:
                return None
            loc = _simple_location(words[k + 1], at, line)
            if loc is None:
                return None
            return (label, _Here(loc, _new(Span, (line, col, line, loc.span.end_column))))
        if rest != 2 or words[k + 1] != "TO":
            return None
        loc = _simple_location(words[k + 2], at + 3, line)
        if loc is None:
            return None
        return (label, _Move(loc, kw == "MOVES", _new(Span, (line, col, line, loc.span.end_column))))
    if kw == "FTRACK":
        got = _simple_values(words, k + 1, at, line)
        if got is None or len(got[0]) != 6:
            return None
        values, j, at = got
        ftrack = tuple(values)
        if j == n:
            return (label, _Ftrack(ftrack, None, _new(Span, (line, col, line, ftrack[5].span.end_column))))
        if words[j] != "UNTIL" or j + 2 >= n:
            return None
        cond = words[j + 1]
        at += 6  # "UNTIL "
        if cond == "SIG":
            if j + 3 != n:
                return None
            w = words[j + 2]
            signal = _simple_int(w, signed=True)
            if signal is None or w[0] == "-":
                return None
            until: Any = _UntilSignal(signal, _new(Span, (line, at, line, at + 4 + len(w))))
        elif cond == "TIME":
            got = _simple_values(words, j + 2, at + 5, line)
            if got is None or got[1] != n or len(got[0]) != 1:
                return None
            seconds = got[0][0]
            until = _UntilTime(seconds, _new(Span, (line, at, line, seconds.span.end_column)))
        else:
            return None
        return (label, _Ftrack(ftrack, until, _new(Span, (line, col, line, until.span.end_column))))
    if kw == "APPRO" or kw == "DEPART":
        loc = None
        if kw == "APPRO":
            if rest < 3 or words[k + 1] != "TO" or words[k + 3] != "FOR":
                return None
            loc = _simple_location(words[k + 2], at + 3, line)
            if loc is None:
                return None
            got = _simple_values(words, k + 4, loc.span.end_column + 5, line)
        else:
            if rest < 1 or words[k + 1] != "FOR":
                return None
            got = _simple_values(words, k + 2, at + 4, line)
        if got is None or got[1] != n or (len(got[0]) != 3 and len(got[0]) != 6):
            return None
        offset = tuple(got[0])
        span = _new(Span, (line, col, line, offset[-1].span.end_column))
        return (label, _Appro(loc, offset, span) if kw == "APPRO" else _Depart(offset, span))
    if kw == "FSEL":
        if rest != 6:
            return None
        selection: list[int] = []
        spans: list[Span] = []
        for j in range(k + 1, n):
            w = words[j]
            s = _simple_int(w, signed=True)
            if s is None:
                return None
            selection.append(s)
            end = at + len(w)
            spans.append(_new(Span, (line, at, line, end)))
            at = end + 1
        return (label, _Fsel(tuple(selection), tuple(spans), _new(Span, (line, col, line, end))))
    if kw == "POINT" or kw == "TCP":
        if rest < 3 or words[k + 2] != "=":
            return None
        w = words[k + 1]
        at2 = at + len(w) + 3  # column of the first word after "="
        if kw == "POINT":
            loc = _simple_location(w, at, line)
            if loc is None:
                return None
            if rest == 3:
                w2 = words[k + 3]
                if w2[0] in _WORD_START or w2.isdigit():  # a location: a copy
                    copy = _simple_location(w2, at2, line)
                    if copy is None:
                        return None
                    return (label, _Point(loc, None, copy, _new(Span, (line, col, line, copy.span.end_column))))
        else:
            tool = _simple_int(w, signed=False)
            if tool is None:
                return None
        got = _simple_values(words, k + 3, at2, line)
        if got is None or got[1] != n or len(got[0]) != 6:
            return None
        pose = tuple(got[0])
        span = _new(Span, (line, col, line, pose[5].span.end_column))
        if kw == "POINT":
            return (label, _Point(loc, pose, None, span))
        return (label, _Tcp(tool, _new(Span, (line, at, line, at + len(w))), pose, span))
    if kw == "SPEED" or kw == "MAXSP" or kw == "DELAY":
        if kw == "DELAY":
            got = _simple_values(words, k + 1, at, line)
        else:
            if rest < 1 or words[k + 1] != "=":
                return None
            got = _simple_values(words, k + 2, at + 2, line)
        if got is None or got[1] != n:
            return None
        values = got[0]
        if kw == "MAXSP":
            if len(values) != 2:
                return None
            return (label, _Maxsp(values[0], values[1], _new(Span, (line, col, line, values[1].span.end_column))))
        if len(values) != 1:
            return None
        span = _new(Span, (line, col, line, values[0].span.end_column))
        return (label, _Speed(values[0], span) if kw == "SPEED" else _Delay(values[0], span))
    if kw == "SIGNAL" or kw == "GOTO" or kw == "WAIT":
        if kw == "WAIT":
            if rest != 2 or words[k + 1] != "SIG":
                return None
            w = words[k + 2]
            at += 4
        else:
            if rest != 1:
                return None
            w = words[k + 1]
        value = _simple_int(w, signed=kw != "GOTO")
        if value is None:
            return None
        end = at + len(w)
        span = _new(Span, (line, col, line, end))
        if kw == "GOTO":
            return (label, _Goto(value, _new(Span, (line, at, line, end)), span))
        negative = w[0] == "-"
        if kw == "WAIT":
            return (label, _WaitSignal(abs(value), not negative, span))
        if negative and value == 0:
            return None
        return (label, _Signal(abs(value), not negative, span))
    if kw == "HOME" or kw == "END":
        if rest != 0:
            return None
        span = _new(Span, (line, col, line, col + len(kw)))
        return (label, _Home(span) if kw == "HOME" else _End(span))
    if kw == "CALIBRATE":
        if rest != 1 or words[k + 1] != "FS":
            return None
        return (label, _Calibrate(_new(Span, (line, col, line, at + 2))))
    if rest == 2 and words[k + 1] == "=" and kw[0] in _WORD_START and kw not in _KEYWORD_KIND and kw.isidentifier():
        got = _simple_values(words, k + 2, at + 2, line)  # one operand: the same nodes as an expr
        if got is None or got[1] != n or len(got[0]) != 1:
            return None
        value = got[0][0]
        return (label, _Assign(kw, value, _new(Span, (line, col, line, value.span.end_column))))
    return None


def _general_line(build: _Build, upper: str, line: int) -> Any:
    """The parse of any line (1-based number ``line``) without lark, or _NOT_FAST.

    A hand-written recursive-descent parser for the grammar, building the AST nodes
    directly from one regular-expression tokenisation of the line. Like _simple_line,
    it makes the nodes and spans the lark callbacks make, and declines (returns
    _NOT_FAST) every line with anything unusual — every line lark or the callbacks
    would reject among them — so every message comes from the lark path.
    tests/test_parser.py checks that both agree with lark.
    """
    toks = _tokens(upper)
    if toks is None:
        return _NOT_FAST
    label: tuple[str, int, int] | None = None
    s = 0
    n = len(toks)
    if n and toks[0][0] == "NUM":
        first = toks[0]
        if not first[1].isdigit() or (n > 1 and toks[1][2] == first[3]):
            return _NOT_FAST
        label = (first[1], first[2], first[3])
        s = 1
    if s == n:  # a lone label, or a (labelled) comment ('*' stopped the tokeniser)
        return (label, None)
    end = toks[-1][3]
    sentinel = ("$END", "", end, end)
    toks += (sentinel, sentinel, sentinel)  # look-ahead past the end finds end of line
    try:
        stmt, exprs = _statement(toks, s, line)
    except (_Decline, IndexError):
        return _NOT_FAST
    if exprs and stmt.span.end_column > _DEPTH_CHECKED_FROM:
        stmt = build._depth_checked(stmt, exprs)
    return (label, stmt)


def _parse_lines(original: Sequence[str], upper: Sequence[str], first: int, count: int,
                 out: list[tuple[int, _Label | None, Any]], errors: list[Diagnostic], *, fast: bool = True) -> None:
    """Parse lines first..first+count-1 (0-based), each on its own; append the results."""
    lark, build = _parser()
    build.original = original
    simple_line = _simple_line
    for i in range(first, first + count):
        text = upper[i]
        stripped = text.lstrip(" \t")
        if not stripped or stripped[0] == "*":
            continue
        if fast:
            result = simple_line(text, i + 1)
            if result is None:
                result = _general_line(build, text, i + 1)
        else:
            result = _NOT_FAST
        if result is _NOT_FAST:
            build.offset = i
            try:
                tok, stmt = lark.parse(text, start="line")
            except UnexpectedInput as exc:
                errors.append(_syntax_error(original[i], text, i + 1, exc))
                continue
            label = None if tok is None else (str(tok), tok.column, tok.end_column)
        else:
            label, stmt = result
        if label is not None or stmt is not None:
            out.append((i + 1, label, stmt))


def _assemble(source: Source, results: list[tuple[int, _Label | None, Any]],
              errors: list[Diagnostic]) -> ast.Program:
    lines: list[ast.Line] = []
    labels: dict[int, int] = {}
    first_seen: dict[int, int] = {}
    for lineno, label_tok, stmt in results:
        label: int | None = None
        if label_tok is not None:
            label_text, label_column, label_end = label_tok
            span = Span(lineno, label_column, lineno, label_end)
            digits = label_text.lstrip("0") or "0"
            if len(digits) > _MAX_INT_DIGITS:
                errors.append(Diagnostic("error", f"label too large, got '{label_text}'", span))
            else:
                label = int(digits)
                if label in labels:
                    errors.append(Diagnostic("error", f"label {label} is used twice (first on line {first_seen[label]})",
                                             span, hint="labels must be unique"))
                else:
                    labels[label] = len(lines)
                    first_seen[label] = lineno
            if stmt is not None and not isinstance(stmt, _Bad) and stmt.span.column <= label_end:
                errors.append(Diagnostic("error", "put a blank between the label and the statement", span))
        if isinstance(stmt, _Bad):
            errors.extend(stmt.diagnostics)
        elif stmt is not None:
            lines.append(_Line(label, stmt))
    if errors:
        errors.sort(key=lambda d: (d.span.line, d.span.column) if d.span else (0, 0))
        raise SourceError(source, errors)
    return ast.Program(source, tuple(lines), labels)


def parse(source: Source) -> ast.Program:
    """Parse a whole program.

    Raises :class:`rrl.errors.SourceError` carrying every syntax error of every line, in
    line order. An empty text is a valid, empty program.
    """
    return _parse(source)


def _parse(source: Source, *, fast: bool = True) -> ast.Program:
    """parse(); ``fast=False`` sends every line through lark (tests compare the two)."""
    original = source.lines
    upper = source.text.translate(_UPPER).splitlines()
    results: list[tuple[int, _Label | None, Any]] = []
    errors: list[Diagnostic] = []
    # Parsing allocates several objects per line, none in a reference cycle: the cyclic
    # garbage collector, left on, would traverse them again and again (a third of the
    # parse time of a long program). It is paused while the nodes are built.
    collecting = gc.isenabled()
    gc.disable()
    try:
        with _lock:
            _parse_lines(original, upper, 0, len(upper), results, errors, fast=fast)
        return _assemble(source, results, errors)
    finally:
        if collecting:
            gc.enable()


def parse_line(text: str, line: int = 1, name: str = "<input>") -> ast.Line | None:
    """Parse one line typed at the teach session; ``line`` is its number for spans.

    Returns None for a blank line, a comment or a lone label. Raises SourceError (whose
    source shows ``text`` as line ``line``).
    """
    line = max(int(line), 1)
    source = Source(name, "\n" * (line - 1) + text)
    physical = text.splitlines()
    if len(physical) > 1:
        raise SourceError(source, [Diagnostic("error", "one statement per line", Span.point(line, 1))])
    if not physical:
        return None
    original = source.lines
    upper = source.text.translate(_UPPER).splitlines()
    out: list[tuple[int, _Label | None, Any]] = []
    errors: list[Diagnostic] = []
    with _lock:
        _parse_lines(original, upper, line - 1, 1, out, errors)
    program = _assemble(source, out, errors)
    return program.lines[0] if program.lines else None
