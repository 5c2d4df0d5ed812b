"""The parser: the AST of every statement form, spans, lexical rules, syntax errors."""

from __future__ import annotations

import contextlib
import os
import threading
import time
from pathlib import Path

import pytest
from rrl_text import one  # tests/rrl_text.py

from rrl import cache
from rrl.errors import Source, SourceError, Span
from rrl.lang import ast, parser
from rrl.lang.parser import MAX_DEPTH, MAX_LINE_LENGTH, parse, parse_line

ROOT = Path(__file__).resolve().parents[1]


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
    assert [type(line.statement) for line in p.lines] == [ast.Home, ast.End]
    assert p.lines[0].label == 10 and p.lines[0].line == 5
    assert p.labels == {1: 0, 10: 0, 20: 1, 30: 1}
    assert parse_line("* just a comment") is None
    assert parse_line("") is None
    assert parse_line("10") is None


def test_paper_listing_is_a_program() -> None:
    p = parse(Source("deburr.rrl", (ROOT / "programs/deburr.rrl").read_text()))
    kinds = [ast.keyword(line.statement) for line in p.lines]
    assert kinds == ["MAXSP", "SPEED", "TCP", "APPRO", "CALIBRATE FS", "FSEL", "FTRACK", "DEPART", "HOME"]
    assert [line.label for line in p.lines] == [4, 5, 6, 8, 9, 11, 13, 14, 15]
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
    assert msgs == [
        "FSEL takes 6 values, got 5",
        "unknown statement 'FTRAK' (did you mean FTRACK?)",
        "unexpected '1', expected TO",
    ]


@pytest.mark.parametrize(
    "text, message",
    [
        ("TCP 1 = 1 2 3 4", "TCP takes 6 values, got 4"),
        ("APPRO TO 1 FOR 1 2 3 4", "APPRO ... FOR takes 3 or 6 values, got 4"),
        ("DEPART FOR 1 2", "DEPART FOR takes 3 or 6 values, got 2"),
        ("FSEL 0 1 0 0 2", "FSEL takes 6 values, got 5"),
        ("FSEL 0 1.5 0 0 2 0", "FSEL values are integer literals (A/D channel numbers), got '1.5'"),
        ("FTRACK 1 2 3 4 5 6 UNTIL", "UNTIL needs a condition: UNTIL SIG n or UNTIL TIME t"),
        ("ftrak 1 2 3 4 5 6", "unknown statement 'ftrak' (did you mean FTRACK?)"),
        ("10 HOME\n10 END", "label 10 is used twice (first on line 1)"),
        ("FOR = 1", "unexpected '=', expected a name"),
        ("TO = 1", "'TO' cannot start a statement"),
        ("SIGNAL -0", "SIGNAL -0 cannot switch an output off: outputs are numbered from 1"),
        ("MOVE TO 1.5", "MOVE TO: a location is named by a number or a name, got '1.5'"),
        ("GOTO 99999999999", "GOTO: integer too large, got '99999999999'"),
    ],
)
def test_messages(text: str, message: str) -> None:
    assert message in errors(text)


# ---------------------------------------------------------------- nesting depth and line length

TOO_DEEP = f"expression nested too deeply (more than {MAX_DEPTH} levels)"


def test_depth_counts_parentheses_signs_and_operator_levels_not_terms() -> None:
    # a flat sum or product is one level however many terms it has (issue 9, item 16)
    for op in "+-*/":
        s = one("x = " + f" {op} ".join(["a"] * 101))
        assert isinstance(s, ast.Assign) and isinstance(s.value, ast.Binary)
    assert isinstance(one("x = " + "+".join(["1"] * 498)), ast.Assign)  # a line of 999 characters
    # parentheses and signs are levels: 100 are accepted, 101 are not
    assert isinstance(one("x = " + "(" * MAX_DEPTH + "1" + ")" * MAX_DEPTH), ast.Assign)
    assert errors("x = " + "(" * (MAX_DEPTH + 1) + "1" + ")" * (MAX_DEPTH + 1)) == [TOO_DEEP]
    assert isinstance(one("x = " + "- " * MAX_DEPTH + "1"), ast.Assign)
    assert errors("x = " + "- " * (MAX_DEPTH + 1) + "1") == [TOO_DEEP]
    assert isinstance(one("x = " + "-" * MAX_DEPTH + "a"), ast.Assign)  # the last sign is -a's
    assert errors("x = " + "-" * (MAX_DEPTH + 1) + "a") == [TOO_DEEP]
    # alternating precedence levels nest: a * (b + c * (d + ...)) is two levels per pair
    nested = "a"
    for _ in range(MAX_DEPTH // 3):
        nested = f"a * (b + {nested})"
    assert isinstance(one("x = " + nested), ast.Assign)  # 33 x 3 = 99 levels
    assert errors("x = a * (b + " + nested + ")") == [TOO_DEEP]
    assert errors("DELAY " + "-(" * 51 + "1" + ")" * 51) == [TOO_DEEP]  # a sign and a parenthesis each


def test_too_deep_is_reported_on_the_statement() -> None:
    with pytest.raises(SourceError) as info:
        parse(Source("t", "HOME\n10 x = " + "(" * 101 + "1" + ")" * 101 + "   "))
    (d,) = info.value.diagnostics()
    assert d.message == TOO_DEEP and d.span == Span(2, 4, 2, 4 + 4 + 203)


def test_huge_expressions_are_clean_errors_not_recursion() -> None:
    """10 000 terms or 10 000 parentheses: a line too long, reported at its column."""
    for text in (
        "x = " + "(" * 10_000 + "1" + ")" * 10_000,
        "x = " + "+".join(["1"] * 10_000),
        "x = " + "-" * 10_000 + "1",
        "DELAY " + "-(" * 3_000 + "1" + ")" * 3_000,
    ):
        with pytest.raises(SourceError) as info:
            parse(Source("t", text))
        (d,) = info.value.diagnostics()
        assert d.message == f"line too long: {len(text)} characters, at most {MAX_LINE_LENGTH}"
        assert d.span == Span.point(1, MAX_LINE_LENGTH + 1)
        assert d.hint is not None and "split the statement" in d.hint


def test_line_length_limit_leaves_trailing_blanks_and_comments_alone() -> None:
    statement = "x = " + "1 + " * 248 + "1"  # 997 characters
    assert isinstance(one(statement + " " * 10_000 + "\t"), ast.Assign)
    assert isinstance(one(statement + " +2"), ast.Assign)  # 1000 characters
    assert errors(statement + " + 22") == [f"line too long: 1002 characters, at most {MAX_LINE_LENGTH}"]
    assert parse(Source("t", "* " + "c" * 5000 + "\nHOME")).lines[0].line == 2


def _best_times(*texts: str, repeat: int = 5) -> list[float]:
    """The shortest parse time of each text, the texts timed in turn ``repeat`` times:
    a spell of load on the shared machine then slows every text, not one of them."""
    sources = [Source("t", text) for text in texts]
    best = [float("inf")] * len(texts)
    for _ in range(repeat):
        for i, source in enumerate(sources):
            start = time.perf_counter()
            with contextlib.suppress(SourceError):
                parse(source)
            best[i] = min(best[i], time.perf_counter() - start)
    return best


def test_trailing_blanks_cost_linear_time() -> None:
    """HOME + N blanks against 4N (issue 9, item 7: the old tokenizer was quadratic,
    5.7 s for 10 000 blanks). Linear is a ratio of 4 (less: fixed costs); 16 would be
    quadratic; the bound of 10 leaves room for a loaded machine."""
    parse(Source("warm", "HOME"))
    n = 250_000  # both beyond the processor's caches, whose edge alone looks quadratic
    # 1 MB of blanks at 4N: the old parser never finished
    one_n, four_n = _best_times("HOME" + " " * n, "HOME" + " " * (4 * n))
    assert four_n < 10 * one_n + 0.002, (one_n, four_n)
    assert four_n < 2.0


def test_padded_program_costs_about_the_unpadded_one() -> None:
    """A program padded to 132 columns (old: 13.7 s against 0.26 s for 20 000 lines)."""
    lines = [
        "MOVE TO 1",
        "APPRO TO 1 FOR 0 -10 0",
        "FTRACK 10.0 70.0 0 0 0 0 UNTIL SIG 0",
        "N = N + 1",
        "DEPART FOR 0 (BACK - 5) 0",
        "* comment",
        "",
    ] * 150
    plain = "\n".join(lines)
    padded = "\n".join(line.ljust(132) for line in lines)
    parse(Source("warm", plain))
    padded_s, plain_s = _best_times(padded, plain)
    assert padded_s < 3 * plain_s + 0.01


# ---------------------------------------------------------------- spans and messages (issue 9, item 16)


def test_closing_parenthesis_belongs_to_the_statement_and_the_operation() -> None:
    s = one("x = (1 + 2)")
    assert s.span == Span(1, 1, 1, 12)  # the trace quotes the span: all of "x = (1 + 2)"
    assert isinstance(s, ast.Assign) and s.value.span == Span(1, 6, 1, 11)  # the sum itself: "1 + 2"
    d = one("y = 1 / (2 - 2)")
    assert isinstance(d, ast.Assign) and d.value.span == Span(1, 5, 1, 16) and d.span == Span(1, 1, 1, 16)
    n = one("z = 2 * -(a)")
    assert isinstance(n, ast.Assign) and n.value.span == Span(1, 5, 1, 13)
    i = one("IF (a) > (b + 1) THEN GOTO 10")
    assert isinstance(i, ast.IfGoto) and i.right.span == Span(1, 11, 1, 16)


def test_trace_shows_the_closing_parenthesis() -> None:
    """The trace quotes the statement's span (rrl/sim/interpreter.py): issue 9, item 16
    saw `x = (1 + 2)` traced as `x = (1 + 2`."""
    from rrl.sim.run import run

    trace = run(Source("t.rrl", "x = (1 + 2)\ny = 2 * (x - 1)\n")).trace
    assert [row.split("  ")[-1] for row in trace] == ["x = (1 + 2)", "y = 2 * (x - 1)"]


def test_spans_are_on_their_own_line() -> None:
    p = parse(Source("t", "HOME\n\n* c\n  x = (a + b) * -c / (2)\nDEPART FOR 0 (back - 5) -x"))
    spans: list[Span] = []
    stack: list[object] = [line.statement for line in p.lines[1:]]
    while stack:
        node = stack.pop()
        for name in getattr(node, "__dataclass_fields__", {}):
            value = getattr(node, name)
            for v in value if isinstance(value, tuple) and not isinstance(value, Span) else (value,):
                if isinstance(v, Span):
                    spans.append(v)
                elif hasattr(v, "__dataclass_fields__"):
                    stack.append(v)
    assert len(spans) > 12
    assert {(s.line, s.end_line) for s in spans} <= {(4, 4), (5, 5)}
    assert p.lines[1].statement.span == Span(4, 3, 4, 25)


@pytest.mark.parametrize(
    "text, column, shown",
    [
        ("MOVE TO \u0410point", 9, "'\u0410' (U+0410 CYRILLIC CAPITAL LETTER A)"),
        ("H\u041eME", 2, "'\u041e' (U+041E CYRILLIC CAPITAL LETTER O)"),  # not "unknown statement 'H'"
        ("DELAY \uff11", 7, "'\uff11' (U+FF11 FULLWIDTH DIGIT ONE)"),
        ("HOME\u00a0", 5, "U+00A0 NO-BREAK SPACE"),
        ("x = 1 \u2212 2", 7, "'\u2212' (U+2212 MINUS SIGN)"),
    ],
)
def test_look_alike_characters_are_named_by_code_point(text: str, column: int, shown: str) -> None:
    with pytest.raises(SourceError) as info:
        parse(Source("t", text))
    (d,) = info.value.diagnostics()
    assert d.message == f"unexpected character {shown}"
    assert d.span == Span.point(1, column)
    assert d.hint == "RRL statements are written in ASCII; retype the character"


def test_ascii_characters_keep_their_message() -> None:
    assert errors("x = 1 ; 2") == ["unexpected character ';'"]
    assert errors("HOME \x00") == ["unexpected character U+0000"]


def test_expected_lists_are_what_the_parser_accepts() -> None:
    # lark's LALR state also lists look-aheads of other contexts (FOR, UNTIL, '='); the
    # parser's `accepts` does not, so the message can say what may follow
    assert errors("SPEED = 0  * note") == ["unexpected '* note', expected end of line or a value"]


# ---------------------------------------------------------------- one parser, from the grammar


def test_keywords_and_usages_come_from_the_grammar_and_the_transformer() -> None:
    assert (
        set(parser.STATEMENT_KEYWORDS) | {"TO", "FS", "UNTIL", "SIG", "TIME", "THEN", "SHIFT", "BY", "INVERSE"}
        == parser.KEYWORDS
    )
    assert parser.STATEMENT_KEYWORDS == (
        "MAXSP",
        "SPEED",
        "TCP",
        "POINT",
        "HERE",
        "MOVE",
        "MOVES",
        "APPRO",
        "DEPART",
        "HOME",
        "CALIBRATE",
        "FSEL",
        "FTRACK",
        "DELAY",
        "SIGNAL",
        "WAIT",
        "GOTO",
        "IF",
        "PRINT",
        "GOSUB",
        "RETURN",
        "END",
        "FOR",
        "WHILE",
    )
    assert parser.USAGE["APPRO"] == "APPRO TO p FOR dx dy dz [droll dpitch dyaw]"


def test_parsing_from_threads_needs_no_lock() -> None:
    texts = [(ROOT / "programs/deburr.rrl").read_text()] + [
        "\n" * k + f"x = (a + {k}) * -b\nAPPRO TO 1 FOR 0 -{k} 0\nFSEL 0 1 0 0 2 3" for k in range(7)
    ]
    expected = [parse(Source("t", t)) for t in texts]
    results: dict[int, list[object]] = {}

    def work(k: int) -> None:
        results[k] = [parse(Source("t", t)) for t in texts * 20]

    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert all(results[k] == expected * 20 for k in range(4))


# ---------------------------------------------------------------- the parser tables' cache


@pytest.fixture
def fresh_parser(monkeypatch: pytest.MonkeyPatch):  # type: ignore[no-untyped-def]
    """Each use builds or loads the parser anew; the normal one is restored afterwards."""
    parser.forget_parser()
    yield monkeypatch
    monkeypatch.undo()
    parser.forget_parser()


def _deburr_ok() -> None:
    p = parse(Source("deburr.rrl", (ROOT / "programs/deburr.rrl").read_text()))
    assert len(p.lines) == 9


def test_cache_is_written_then_loaded(tmp_path: Path, fresh_parser: pytest.MonkeyPatch) -> None:
    fresh_parser.setenv(cache.CACHE_ENV, str(tmp_path / "cache"))
    _deburr_ok()
    (cached,) = (tmp_path / "cache").glob("parser-*.lark")
    assert cached.stat().st_size > 1000
    parser.forget_parser()
    import lark.lark

    built = []
    real = lark.lark.load_grammar
    fresh_parser.setattr(lark.lark, "load_grammar", lambda *a, **k: built.append(1) or real(*a, **k))
    _deburr_ok()
    assert built == []  # loaded, not built from the grammar
    assert not list((tmp_path / "cache").glob(".*.tmp"))
    assert errors("FTRAK 1") == ["unknown statement 'FTRAK' (did you mean FTRACK?)"]


def test_damaged_cache_is_rebuilt(tmp_path: Path, fresh_parser: pytest.MonkeyPatch) -> None:
    fresh_parser.setenv(cache.CACHE_ENV, str(tmp_path))
    path = parser.parser_cache_path()
    assert path is not None
    path.write_bytes(b"\x80\x05not a pickle at all")
    _deburr_ok()
    assert path.read_bytes()[:2] != b"\x80\x05n" and path.stat().st_size > 1000  # replaced by good tables


def test_unwritable_cache_directory_is_no_error(tmp_path: Path, fresh_parser: pytest.MonkeyPatch) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    fresh_parser.setenv(cache.CACHE_ENV, str(blocker / "cache"))  # cannot be made: a file is in the way
    _deburr_ok()
    fresh_parser.setenv(cache.CACHE_ENV, "off")
    parser.forget_parser()
    _deburr_ok()
    assert parser.parser_cache_path() is None


def test_no_absolute_home_directory_means_no_cache(tmp_path: Path, fresh_parser: pytest.MonkeyPatch) -> None:
    fresh_parser.delenv(cache.CACHE_ENV, raising=False)
    fresh_parser.delenv("XDG_CACHE_HOME", raising=False)
    fresh_parser.setenv("HOME", "not-a-home")  # relative: a cache there would land in the working directory
    fresh_parser.chdir(tmp_path)
    assert parser.parser_cache_path() is None
    _deburr_ok()
    assert list(tmp_path.iterdir()) == []  # nothing written where the user happens to be
    fresh_parser.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    path = parser.parser_cache_path()
    assert path is not None and path.parent == tmp_path / "xdg" / "rrl"


def test_a_cache_locked_for_long_is_not_waited_for(tmp_path: Path, fresh_parser: pytest.MonkeyPatch) -> None:
    fcntl = pytest.importorskip("fcntl")
    fresh_parser.setenv(cache.CACHE_ENV, str(tmp_path))
    path = parser.parser_cache_path()
    assert path is not None
    fd = os.open(path.with_name(path.name + ".lock"), os.O_RDWR | os.O_CREAT, 0o600)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)  # another start-up that stopped while building
        with parser.exclusive_cache_lock(path, wait_s=0.05) as usable:
            assert usable is False
    finally:
        os.close(fd)
    with parser.exclusive_cache_lock(path, wait_s=0.05) as usable:
        assert usable is True


def test_cache_of_another_user_is_not_loaded(tmp_path: Path, fresh_parser: pytest.MonkeyPatch) -> None:
    if not hasattr(os, "getuid") or os.getuid() != 0:
        pytest.skip("needs to give a file to another user (root)")
    fresh_parser.setenv(cache.CACHE_ENV, str(tmp_path))
    _deburr_ok()
    path = parser.parser_cache_path()
    assert path is not None
    os.chown(path, 12345, -1)
    before = path.read_bytes()
    parser.forget_parser()
    assert not cache.owned(path)
    _deburr_ok()
    assert path.read_bytes() == before and path.stat().st_uid == 12345


def test_another_lark_gets_its_own_cache_file(fresh_parser: pytest.MonkeyPatch) -> None:
    import lark

    fresh_parser.setenv(cache.CACHE_ENV, "/some/dir")
    before = parser.parser_cache_path()
    fresh_parser.setattr(lark, "__version__", lark.__version__ + ".post1")
    after = parser.parser_cache_path()
    assert before is not None and after is not None and before != after
    assert before.parent == after.parent == Path("/some/dir") and before.name.startswith("parser-")
