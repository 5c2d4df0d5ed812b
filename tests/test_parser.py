"""The parser: the AST of every statement form, spans, lexical rules, syntax errors."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rrl.errors import Source, SourceError, Span
from rrl.lang import ast
from rrl.lang.parser import MAX_DEPTH, _parse, parse, parse_line

ROOT = Path(__file__).resolve().parents[1]


def one(text: str) -> ast.Statement:
    line = parse_line(text)
    assert line is not None
    return line.statement


def errors(text: str) -> list[str]:
    with pytest.raises(SourceError) as info:
        parse(Source("t.rrl", text))
    return [d.message for d in info.value.diagnostics()]


def num(value: float, col: int, end: int, line: int = 1) -> ast.Number:
    return ast.Number(value, Span(line, col, line, end))


# ---------------------------------------------------------------- every statement


def test_maxsp() -> None:
    s = one("MAXSP = 1000 40")
    assert s == ast.Maxsp(num(1000, 9, 13), num(40, 14, 16), Span(1, 1, 1, 16))


def test_speed() -> None:
    assert one("SPEED = 50.0") == ast.Speed(num(50.0, 9, 13), Span(1, 1, 1, 13))


def test_tcp() -> None:
    s = one("TCP 1 = 0 350 0 0 0 0")
    assert isinstance(s, ast.Tcp)
    assert s.tool == 1 and s.tool_span == Span(1, 5, 1, 6)
    assert [e.value for e in s.pose] == [0, 350, 0, 0, 0, 0]  # type: ignore[union-attr]
    assert s.pose[1].span == Span(1, 11, 1, 14)
    assert s.span == Span(1, 1, 1, 22)


def test_point_pose_and_copy() -> None:
    s = one("POINT start = 600 -50 300 -90 0 0")
    assert isinstance(s, ast.Point)
    assert s.location == ast.LocationRef("START", Span(1, 7, 1, 12))
    assert s.copy_of is None and s.pose is not None
    assert [e.value for e in s.pose] == [600, -50, 300, -90, 0, 0]  # type: ignore[union-attr]
    c = one("POINT 2 = 01")
    assert isinstance(c, ast.Point)
    assert c.location.name == "2" and c.pose is None
    assert c.copy_of == ast.LocationRef("1", Span(1, 11, 1, 13))


def test_here() -> None:
    assert one("HERE p1") == ast.Here(ast.LocationRef("P1", Span(1, 6, 1, 8)), Span(1, 1, 1, 8))


def test_move_and_moves() -> None:
    assert one("MOVE TO 1") == ast.Move(ast.LocationRef("1", Span(1, 9, 1, 10)), False, Span(1, 1, 1, 10))
    assert one("moves to a") == ast.Move(ast.LocationRef("A", Span(1, 10, 1, 11)), True, Span(1, 1, 1, 11))


def test_appro_three_and_six() -> None:
    s = one("APPRO TO 1 FOR 0 -10 0")
    assert isinstance(s, ast.Appro)
    assert s.target.name == "1"
    assert s.offset == (num(0, 16, 17), num(-10, 18, 21), num(0, 22, 23))
    s6 = one("APPRO TO 1 FOR 0 0 -10 0 0 5")
    assert isinstance(s6, ast.Appro) and len(s6.offset) == 6


def test_depart() -> None:
    s = one("DEPART FOR 0 -10 0")
    assert s == ast.Depart((num(0, 12, 13), num(-10, 14, 17), num(0, 18, 19)), Span(1, 1, 1, 19))


def test_home_calibrate_end() -> None:
    assert one("HOME") == ast.Home(Span(1, 1, 1, 5))
    assert one("CALIBRATE FS") == ast.Calibrate(Span(1, 1, 1, 13))
    assert one("end") == ast.End(Span(1, 1, 1, 4))


def test_fsel() -> None:
    s = one("FSEL 0 1 0 0 -2 3")
    assert isinstance(s, ast.Fsel)
    assert s.selection == (0, 1, 0, 0, -2, 3)
    assert s.value_spans[4] == Span(1, 14, 1, 16)


def test_ftrack_until_forms() -> None:
    s = one("FTRACK 10.0 70.0 0 0 0 0 UNTIL SIG 0")
    assert isinstance(s, ast.Ftrack)
    assert [e.value for e in s.values] == [10, 70, 0, 0, 0, 0]  # type: ignore[union-attr]
    assert s.until == ast.UntilSignal(0, Span(1, 32, 1, 37))
    assert s.span == Span(1, 1, 1, 37)
    t = one("FTRACK 1 2 3 4 5 6 UNTIL TIME 2.5")
    assert isinstance(t, ast.Ftrack) and isinstance(t.until, ast.UntilTime)
    assert t.until.seconds == num(2.5, 31, 34)
    n = one("FTRACK 1 2 3 4 5 6")
    assert isinstance(n, ast.Ftrack) and n.until is None


def test_delay_signal_wait() -> None:
    assert one("DELAY 0.5") == ast.Delay(num(0.5, 7, 10), Span(1, 1, 1, 10))
    assert one("SIGNAL 3") == ast.Signal(3, True, Span(1, 1, 1, 9))
    assert one("SIGNAL -3") == ast.Signal(3, False, Span(1, 1, 1, 10))
    assert one("WAIT SIG 2") == ast.WaitSignal(2, True, Span(1, 1, 1, 11))
    assert one("WAIT SIG -2") == ast.WaitSignal(2, False, Span(1, 1, 1, 12))
    assert one("WAIT SIG -0") == ast.WaitSignal(0, False, Span(1, 1, 1, 12))


def test_goto_and_if() -> None:
    assert one("GOTO 10") == ast.Goto(10, Span(1, 6, 1, 8), Span(1, 1, 1, 8))
    s = one("IF n + 1 >= 3 THEN GOTO 20")
    assert isinstance(s, ast.IfGoto)
    assert s.op == ">=" and s.label == 20 and s.label_span == Span(1, 25, 1, 27)
    assert s.left == ast.Binary("+", ast.Variable("N", Span(1, 4, 1, 5)), num(1, 8, 9), Span(1, 4, 1, 9))
    for op in ("=", "<>", "<", ">", "<=", ">="):
        s = one(f"IF a {op} b THEN GOTO 1")
        assert isinstance(s, ast.IfGoto) and s.op == op


def test_assign_precedence_and_unary() -> None:
    s = one("x = -(a + 2) * b / 4 - c")
    assert isinstance(s, ast.Assign) and s.name == "X"
    v = s.value
    assert isinstance(v, ast.Binary) and v.op == "-"
    assert isinstance(v.left, ast.Binary) and v.left.op == "/"
    mul = v.left.left
    assert isinstance(mul, ast.Binary) and mul.op == "*"
    assert isinstance(mul.left, ast.Negate) and mul.left.span == Span(1, 5, 1, 13)
    assert one("y = - 5") == ast.Assign("Y", ast.Negate(num(5, 7, 8), Span(1, 5, 1, 8)), Span(1, 1, 1, 8))


# ---------------------------------------------------------------- lexical rules


def test_signs_in_argument_lists() -> None:
    s = one("DEPART FOR 0 -back 0")
    assert isinstance(s, ast.Depart)
    assert s.offset[1] == ast.Negate(ast.Variable("BACK", Span(1, 15, 1, 19)), Span(1, 14, 1, 19))
    p = one("DEPART FOR 0 (back - 5) -(x) +y 0 0")
    assert isinstance(p, ast.Depart)
    assert isinstance(p.offset[1], ast.Binary) and p.offset[1].span == Span(1, 14, 1, 24)
    assert isinstance(p.offset[2], ast.Negate)
    assert p.offset[3] == ast.Variable("Y", Span(1, 31, 1, 32))
    # inside parentheses a minus after an operand is a subtraction
    q = one("x = (a -5)")
    assert isinstance(q, ast.Assign) and isinstance(q.value, ast.Binary) and q.value.op == "-"


def test_arithmetic_between_values_is_an_error() -> None:
    (msg,) = errors("APPRO TO 1 FOR 0 - 10 0")
    assert "write arithmetic in parentheses" in msg
    (msg,) = errors("DEPART FOR 0 back-5 0")
    assert "write arithmetic in parentheses" in msg


def test_case_insensitive_names_upper_case() -> None:
    assert one("Move To Start") == ast.Move(ast.LocationRef("START", Span(1, 9, 1, 14)), False, Span(1, 1, 1, 14))


def test_numbers() -> None:
    s = one("DEPART FOR 1.5e2 .5 +7")
    assert isinstance(s, ast.Depart)
    assert [e.value for e in s.offset] == [150.0, 0.5, 7.0]  # type: ignore[union-attr]


def test_comments_blank_lines_and_labels() -> None:
    text = " 1 * numbered comment\n\n* comment\n  \t \n10 HOME\n20\n30 * c\nEND\n"
    p = parse(Source("t", text))
    assert [type(l.statement) for l in p.lines] == [ast.Home, ast.End]
    assert p.lines[0].label == 10 and p.lines[0].line == 5
    assert p.labels == {1: 0, 10: 0, 20: 1, 30: 1}
    assert parse_line("* just a comment") is None
    assert parse_line("") is None
    assert parse_line("10") is None


def test_paper_listing_is_a_program() -> None:
    p = parse(Source("deburr.rrl", (ROOT / "programs/deburr.rrl").read_text()))
    kinds = [ast.keyword(l.statement) for l in p.lines]
    assert kinds == ["MAXSP", "SPEED", "TCP", "APPRO", "CALIBRATE FS", "FSEL", "FTRACK", "DEPART", "HOME"]
    assert [l.label for l in p.lines] == [4, 5, 6, 8, 9, 11, 13, 14, 15]
    ftrack = p.lines[6].statement
    assert isinstance(ftrack, ast.Ftrack) and ftrack.span == Span(13, 4, 13, 40)


def test_empty_program() -> None:
    p = parse(Source("e", ""))
    assert p.lines == () and p.labels == {}


def test_parse_line_spans_use_the_line_number() -> None:
    line = parse_line("HOME", line=7)
    assert line is not None and line.statement.span == Span(7, 1, 7, 5)
    with pytest.raises(SourceError) as info:
        parse_line("FTRAK 1", line=3)
    (d,) = info.value.diagnostics()
    assert d.span is not None and d.span.line == 3
    assert info.value.source is not None and info.value.source.line_text(3) == "FTRAK 1"
    with pytest.raises(SourceError):
        parse_line("HOME\nHOME")


# ---------------------------------------------------------------- errors


def test_every_line_error_reported_in_order() -> None:
    msgs = errors("FSEL 0 1 0 0 2\nHOME\nFTRAK 1\nMOVE 1\n")
    assert msgs == ["FSEL takes 6 values, got 5", "unknown statement 'FTRAK' (did you mean FTRACK?)",
                    "unexpected '1', expected TO"]


@pytest.mark.parametrize("text, message", [
    ("TCP 1 = 1 2 3 4", "TCP takes 6 values, got 4"),
    ("APPRO TO 1 FOR 1 2 3 4", "APPRO ... FOR takes 3 or 6 values, got 4"),
    ("DEPART FOR 1 2", "DEPART FOR takes 3 or 6 values, got 2"),
    ("FSEL 0 1 0 0 2", "FSEL takes 6 values, got 5"),
    ("FSEL 0 1.5 0 0 2 0", "FSEL values are integer literals (A/D channel numbers), got '1.5'"),
    ("FTRACK 1 2 3 4 5 6 UNTIL", "UNTIL needs a condition: UNTIL SIG n or UNTIL TIME t"),
    ("ftrak 1 2 3 4 5 6", "unknown statement 'ftrak' (did you mean FTRACK?)"),
    ("10 HOME\n10 END", "label 10 is used twice (first on line 1)"),
    ("FOR = 1", "'FOR' cannot start a statement"),
    ("SIGNAL -0", "SIGNAL -0 cannot switch an output off: outputs are numbered from 1"),
    ("MOVE TO 1.5", "MOVE TO: a location is named by a number or a name, got '1.5'"),
    ("GOTO 99999999999", "GOTO: integer too large, got '99999999999'"),
])
def test_messages(text: str, message: str) -> None:
    assert message in errors(text)


def test_deep_nesting_is_a_clean_error() -> None:
    for text in ("x = " + "(" * 10_000 + "1" + ")" * 10_000,
                 "x = " + "-" * 10_000 + "1",
                 "x = " + "+".join(["1"] * 5_000),
                 "DELAY " + "-(" * 3_000 + "1" + ")" * 3_000):
        assert errors(text) == [f"expression nested too deeply (more than {MAX_DEPTH} levels)"]
    assert isinstance(one("x = " + "(" * MAX_DEPTH + "1" + ")" * MAX_DEPTH), ast.Assign)


# ---------------------------------------------------------------- the fast path agrees with lark

_WORDS = ["MAXSP", "SPEED", "TCP", "POINT", "HERE", "MOVE", "MOVES", "TO", "APPRO", "FOR", "DEPART", "HOME",
          "CALIBRATE", "FS", "FSEL", "FTRACK", "UNTIL", "SIG", "TIME", "DELAY", "SIGNAL", "WAIT", "GOTO",
          "IF", "THEN", "END", "=", "1", "-10", "0", "2.5", "+3", "1e3", ".5", "1.", "a", "-b", "+c", "p1",
          "(", ")", "-", "*", "10", "x_2", "Move", "to1", "<>", "\t", "007"]


def _outcome(text: str, fast: bool) -> object:
    try:
        return _parse(Source("t", text), fast=fast)
    except SourceError as exc:
        return list(exc.diagnostics())


@settings(max_examples=400, deadline=None)
@given(st.lists(st.lists(st.sampled_from(_WORDS), max_size=10).map(" ".join), max_size=4).map("\n".join))
def test_fast_path_agrees_with_lark(text: str) -> None:
    assert _outcome(text, True) == _outcome(text, False)


def test_fast_path_agrees_on_shipped_programs() -> None:
    for path in sorted(ROOT.glob("programs/*.rrl")) + sorted(ROOT.glob("tests/check/*.rrl")):
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue
        assert _outcome(text, True) == _outcome(text, False), path


# Statements of every kind, built from the grammar's pieces with random spelling: signs,
# case, blanks and tabs (or none) between tokens, labels, expressions; some of them are
# wrong (value counts, missing words, adjacent values) so that both paths' errors meet.
_BLANK = st.sampled_from(["", " ", " ", " ", "  ", "\t", " \t "])
_NAMES = st.sampled_from(["a", "N", "back", "p1", "x_2", "To1", "_q", "Movez", "TO", "for", "é"])
_NUMBERS = st.sampled_from(["0", "1", "10", "007", "2.5", "1.", ".5", "1e3", "2E-2", "1e", "1.2.3",
                            "99999999999", "1234567890", "-0", "+0"])
_SIGN = st.sampled_from(["", "", "-", "+"])
_OPS = st.sampled_from(["+", "-", "*", "/"])


def _case(text: str, flips: list[bool]) -> str:
    return "".join(c.lower() if f else c for c, f in zip(text, flips + [False] * len(text)))


@st.composite
def _expr(draw: st.DrawFn, depth: int = 0) -> str:
    kind = draw(st.integers(0, 5 if depth < 3 else 1))
    if kind == 0:
        return draw(_SIGN) + draw(_NUMBERS)
    if kind == 1:
        return draw(_SIGN) + draw(_NAMES)
    if kind in (2, 3):
        return draw(_expr(depth + 1)) + draw(_BLANK) + draw(_OPS) + draw(_BLANK) + draw(_expr(depth + 1))
    if kind == 4:
        return draw(_SIGN) + "(" + draw(_BLANK) + draw(_expr(depth + 1)) + draw(_BLANK) + ")"
    return draw(st.sampled_from(["-", "+", "- ", "-\t"])) + draw(_expr(depth + 1))


@st.composite
def _value(draw: st.DrawFn) -> str:
    kind = draw(st.integers(0, 3))
    if kind == 0:
        return draw(_SIGN) + draw(_NUMBERS)
    if kind == 1:
        return draw(_SIGN) + draw(_NAMES)
    return draw(_SIGN) + "(" + draw(_BLANK) + draw(_expr()) + draw(_BLANK) + ")"


_GOOD_ATOMS = st.sampled_from(["0", "1", "10", "007", "2.5", "1.", ".5", "300", "a", "N", "back", "p1", "x_2", "_q"])
_SIMPLE_VALUE = st.builds(lambda s, v: s + v, _SIGN, st.one_of(_GOOD_ATOMS, _GOOD_ATOMS, _GOOD_ATOMS, _NUMBERS, _NAMES))


def _values(n: int, value: st.SearchStrategy[str]) -> st.SearchStrategy[list[str]]:
    return st.one_of(st.lists(value, min_size=n, max_size=n), st.lists(value, min_size=max(n - 1, 0), max_size=n + 1))


def _ints() -> st.SearchStrategy[str]:
    return st.builds(lambda s, n: s + n, _SIGN, st.sampled_from(["0", "1", "3", "20", "007", "2", "1.5", "a", "1234567890"]))


_LOCATION = st.one_of(_NAMES, st.sampled_from(["1", "01", "20", "p", "P12", "1.5", "-1", "1234567890", "(1)"]))


def _statements(value: st.SearchStrategy[str], expr: st.SearchStrategy[str]) -> st.SearchStrategy[list[str]]:
    return st.one_of(
        st.builds(lambda v: ["MAXSP", "=", *v], _values(2, value)),
        st.builds(lambda v: ["SPEED", "=", *v], _values(1, value)),
        st.builds(lambda t, v: ["TCP", t, "=", *v], _ints(), _values(6, value)),
        st.builds(lambda p, v: ["POINT", p, "=", *v], _LOCATION, _values(6, value)),
        st.builds(lambda p, q: ["POINT", p, "=", q], _LOCATION, _LOCATION),
        st.builds(lambda p: ["HERE", p], _LOCATION),
        st.builds(lambda k, p: [k, "TO", p], st.sampled_from(["MOVE", "MOVES"]), _LOCATION),
        st.builds(lambda p, v: ["APPRO", "TO", p, "FOR", *v], _LOCATION, st.one_of(_values(3, value), _values(6, value))),
        st.builds(lambda v: ["DEPART", "FOR", *v], st.one_of(_values(3, value), _values(6, value))),
        st.sampled_from([["HOME"], ["END"], ["CALIBRATE", "FS"], ["CALIBRATE"], ["HOME", "1"]]),
        st.builds(lambda v: ["FSEL", *v], st.lists(_ints(), min_size=5, max_size=7)),
        st.builds(lambda v, u: ["FTRACK", *v, *u], _values(6, value),
                  st.one_of(st.just([]), st.builds(lambda n: ["UNTIL", "SIG", n], _ints()),
                            st.builds(lambda v: ["UNTIL", "TIME", *v], _values(1, value)), st.just(["UNTIL"]))),
        st.builds(lambda v: ["DELAY", *v], _values(1, value)),
        st.builds(lambda n: ["SIGNAL", n], _ints()),
        st.builds(lambda n: ["WAIT", "SIG", n], _ints()),
        st.builds(lambda n: ["GOTO", n], _ints()),
        st.builds(lambda a, op, b, n: ["IF", a, op, b, "THEN", "GOTO", n], expr,
                  st.sampled_from(["=", "<>", "<", ">", "<=", ">=", "=="]), expr, _ints()),
        st.builds(lambda name, e: [name, "=", e], _NAMES, expr),
    )


@st.composite
def _line(draw: st.DrawFn, simple: bool = False) -> str:
    """A line; ``simple``: single blanks and no parentheses or operators (the common case,
    which the parser builds straight from the words) unless a mutation adds some."""
    words = draw(_statements(_SIMPLE_VALUE, _SIMPLE_VALUE) if simple else _statements(_value(), _expr()))
    if draw(st.integers(0, 9)) == 7 and words:  # drop or repeat a word (7: not the value hypothesis starts from)
        k = draw(st.integers(0, len(words) - 1))
        words = words[:k] + words[k + 1 :] if draw(st.booleans()) else words[: k + 1] + words[k:]
    blanks = st.just(" ") if simple and draw(st.integers(0, 4)) != 3 else st.sampled_from([" ", " ", " ", "  ", "\t", ""])
    text = draw(st.sampled_from(["", "", " ", "  "])) if simple else draw(_BLANK)
    for w in words:
        text += w + draw(blanks)
    text = text[:-1] if simple and text.endswith(" ") and draw(st.integers(0, 4)) != 3 else text
    text = _case(text, draw(st.lists(st.booleans(), max_size=len(text))))
    label = draw(st.sampled_from(["", "", "", "10 ", "0020\t", "7", "1234567890 ", "12 "]))
    comment = draw(st.sampled_from(["", "", "", "", " * note", "*"]))
    return label + (comment.lstrip() if comment and not words else text + comment)


# 150 examples keep the suite fast; for a deeper run raise
# max_examples locally (4 000 examples were run when the fast paths were written).
@settings(max_examples=150, deadline=None)
@given(st.lists(_line(), min_size=1, max_size=5).map("\n".join))
def test_fast_path_agrees_with_lark_on_statements(text: str) -> None:
    assert _outcome(text, True) == _outcome(text, False)


@settings(max_examples=150, deadline=None)
@given(st.lists(_line(simple=True), min_size=1, max_size=5).map("\n".join))
def test_fast_path_agrees_with_lark_on_simple_lines(text: str) -> None:
    assert _outcome(text, True) == _outcome(text, False)


def test_fast_path_agrees_on_expressions_and_edge_lines() -> None:
    lines = ["N = N + 1", "N = N +1", "n = n -1", "N = N-1", "N = -N", "N = - N", "N = +N", "N = + 5", "N = -5",
             "N = --5", "N = a * -b", "N = a*-(b)", "N = a -(b)", "N = -(a)", "N = (a)", "N = +(a)", "x = (a -5)",
             "IF N < 3 THEN GOTO 10", "IF n<3 THEN GOTO 10", "IF N <-3 THEN GOTO 10", "if a<>b then goto 1",
             "IF a = b THEN GOTO 1", "IF a == b THEN GOTO 1", "IF a -TO THEN GOTO 1", "N = A -TO",
             "DEPART FOR 0 (BACK - 5) 0", "DEPART FOR 0 -(BACK) +(x) 0 0 0", "DEPART FOR 0 (a)(b) 0",
             "DEPART FOR 0 1-5 0", "DEPART FOR 0 - 5 0", "DEPART FOR 0 -TO 0", "APPRO TO 1FOR 0 0 0",
             "10HOME", "10*x", "10 * café", "10", "1.5 HOME", "MOVE TO é", "N = " + "(" * 60 + "1" + ")" * 60,
             "N = " + "1 + " * 60 + "1", "N = " + "-" * 60 + "1", "DELAY " + "-(" * 45 + "1" + ")" * 45,
             "FTRACK 1 2 3 4 5 6 UNTIL SIG -0", "FTRACK 1 2 3 4 5 6 UNTIL SIG +3", "SIGNAL +0", "WAIT SIG -0",
             "POINT 1 = 1234567890", "POINT 1 = 02", "POINT 1 = -2", "TCP +1 = 1 2 3 4 5 6", "FSEL 0 1 0 0 2 +3"]
    for line in lines:
        assert _outcome(line, True) == _outcome(line, False), line
