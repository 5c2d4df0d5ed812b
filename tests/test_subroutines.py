"""PRINT (issue 12, item 6) and GOSUB/RETURN (item 4): parsing, checking, running."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from rrl_text import check_messages, one, syntax_errors  # tests/rrl_text.py

from rrl.cell import default_cell
from rrl.errors import RobotFault, Source, Span
from rrl.lang import ast, parse
from rrl.repl.session import TeachSession, number_lines
from rrl.sim.controller import Controller
from rrl.sim.interpreter import MAX_GOSUB_DEPTH, PRINT_ARROW, Interpreter
from rrl.sim.run import run_text

ROOT = Path(__file__).resolve().parents[1]


# ---------------------------------------------------------------- PRINT: parsing


def test_print_items_are_texts_and_expressions_in_order_and_texts_keep_their_case() -> None:
    stmt = one('print "Found It", x + 1, -2')
    assert isinstance(stmt, ast.Print)
    text, total, number = stmt.items
    assert text == ast.Text("Found It", Span(1, 7, 1, 17))
    assert isinstance(total, ast.Binary) and total.op == "+"
    assert total.left == ast.Variable("X", Span(1, 19, 1, 20))
    assert number == ast.Number(-2.0, Span(1, 26, 1, 28))
    assert stmt.span == Span(1, 1, 1, 28)


def test_print_alone_has_no_items_and_a_string_may_hold_blanks_commas_and_stars() -> None:
    alone = one("PRINT")
    assert isinstance(alone, ast.Print) and alone.items == ()
    odd = one('PRINT " a, *b "')
    assert isinstance(odd, ast.Print) and odd.items == (ast.Text(" a, *b ", Span(1, 7, 1, 16)),)


def test_an_unterminated_string_is_named_at_its_quote() -> None:
    assert syntax_errors('PRINT "found, x') == [
        ('unterminated string: a string ends with " on the same line', 'e.g. PRINT "found", x', 7)
    ]


def test_print_items_need_commas_and_a_trailing_comma_needs_an_item() -> None:
    usage = 'write PRINT item, item ...  (an item is "text" or an expression)'
    assert syntax_errors('PRINT "a" x') == [("unexpected 'x', expected end of line or ','", usage, 11)]
    assert syntax_errors('PRINT "a",') == [('unexpected end of line, expected "text" or a value', usage, 11)]


# ---------------------------------------------------------------- PRINT: checking


def test_print_uses_variables_only_after_they_have_a_value() -> None:
    assert check_messages("PRINT y\ny = 1\nPRINT y") == ["variable y is used before it is given a value"]


def test_print_of_a_constant_division_by_zero_is_a_check_error() -> None:
    assert check_messages("PRINT 1 / 0") == ["division by zero: 1 / 0"]


# ---------------------------------------------------------------- PRINT: running


def test_print_writes_into_its_trace_line_after_the_time_the_robot_reached() -> None:
    result = run_text('DELAY 0.25\nx = 12.5\nPRINT "found", x, x / 3, -0, 1e20')
    assert result.ok
    printed = '    0.250 s  line    3  PRINT "found", x, x / 3, -0, 1e20   ->  found 12.5 4.16667 0 1e+20'
    assert result.trace[-1] == printed


def test_print_alone_leaves_no_trailing_blanks_in_the_trace() -> None:
    result = run_text("PRINT")
    assert result.trace == ["    0.000 s  line    1  PRINT   ->"]


def test_a_value_print_cannot_compute_is_a_fault_at_it_after_the_plain_trace_line() -> None:
    result = run_text('z = 0\nPRINT "ratio", 1 / z')
    assert [f.code for f in result.faults] == ["E_PROGRAM"]
    assert "division by zero: 1 / 0" in str(result.faults[0])
    assert result.trace[-1] == '    0.000 s  line    2  PRINT "ratio", 1 / z'


def test_the_example_of_docs_language_md_prints_what_the_docs_say() -> None:
    section = (ROOT / "docs/language.md").read_text(encoding="utf-8").split("### PRINT", 1)[1].split("\n### ", 1)[0]
    blocks = re.findall(r"((?:\n    [^\n]+)+)", section)
    program, trace = (textwrap_dedent(b) for b in blocks[:2])
    assert run_text(program).trace == trace.split("\n")


def textwrap_dedent(block: str) -> str:
    """An indented block of markdown, its four blanks of indentation removed."""
    return "\n".join(line[4:] for line in block.strip("\n").split("\n"))


def test_the_teach_session_shows_what_print_writes_and_helps_with_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    session = TeachSession()
    session.start()
    session.execute("x = 2")
    assert session.execute('print "x is", x * 3').strip() == "x is 6"
    help_text = session.execute("HELP PRINT")
    assert "PRINT item, item ..." in help_text and "unterminated string" in help_text


# ---------------------------------------------------------------- GOSUB / RETURN: parsing and checking


def test_gosub_takes_a_label_and_return_nothing() -> None:
    gosub = one("10 gosub 100")
    assert gosub == ast.Gosub(100, Span(1, 10, 1, 13), Span(1, 4, 1, 13))
    assert one("RETURN") == ast.Return(Span(1, 1, 1, 7))
    assert syntax_errors("GOSUB n") == [("GOSUB takes an integer literal, got 'n'", None, 7)]


def test_a_gosub_to_a_missing_label_is_a_check_error_naming_it() -> None:
    assert check_messages("GOSUB 20\nEND") == ["GOSUB 20: no such label"]


def test_a_return_the_main_program_runs_into_is_a_check_error() -> None:
    assert check_messages("GOSUB 100\n100 x = 1\nRETURN") == [
        "RETURN without GOSUB: a path from the start reaches it with no subroutine to return from"
    ]
    assert check_messages("GOSUB 100\nEND\n100 x = 1\nRETURN") == []


def test_what_a_subroutine_sets_on_every_call_is_known_after_each_call() -> None:
    program = "GOSUB 100\nPRINT x\ny = 1\nGOSUB 100\nPRINT x, y\nEND\n100 x = 2\nRETURN"
    assert check_messages(program) == []


def test_what_only_some_calls_set_in_the_subroutine_is_not_known_after_any_call() -> None:
    # the second call's path sets z before the RETURN; the first call's does not
    program = "n = 0\nGOSUB 100\nPRINT z\nEND\n100 IF n = 0 THEN GOTO 110\nz = 1\n110 RETURN"
    assert check_messages(program) == ["variable z is used before it is given a value"]


# ---------------------------------------------------------------- GOSUB / RETURN: running


def test_return_goes_on_after_the_innermost_gosub() -> None:
    program = 'GOSUB 100\nPRINT "back"\nEND\n100 GOSUB 200\nPRINT "in 100"\nRETURN\n200 PRINT "in 200"\nRETURN'
    printed = [row.split(PRINT_ARROW)[1] for row in run_text(program).trace if PRINT_ARROW in row]
    assert printed == ["in 200", "in 100", "back"]


def test_gosub_nests_up_to_its_limit_and_one_more_is_fault_e_gosub_depth() -> None:
    calls = f"n = 0\nGOSUB 100\nEND\n100 n = n + 1\nIF n >= {MAX_GOSUB_DEPTH} THEN GOTO 110\nGOSUB 100\n110 RETURN"
    deepest = run_text(calls)
    assert deepest.ok
    one_more = run_text(calls.replace(f"n >= {MAX_GOSUB_DEPTH}", f"n >= {MAX_GOSUB_DEPTH + 1}"))
    assert [f.code for f in one_more.faults] == ["E_GOSUB_DEPTH"]
    assert f"more than {MAX_GOSUB_DEPTH} subroutine calls nested" in str(one_more.faults[0])
    assert MAX_GOSUB_DEPTH == 32  # V+'s limit, as docs/language.md says


def test_a_return_with_no_call_is_fault_e_return_when_run_without_the_check() -> None:
    interpreter = Interpreter(Controller(default_cell()))
    with pytest.raises(RobotFault) as info:
        interpreter.run_program(parse(Source("t.rrl", "x = 1\nRETURN")))
    assert info.value.code == "E_RETURN"
    assert "RETURN without GOSUB" in str(info.value)


def test_the_teach_session_runs_gosub_only_in_a_program(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    session = TeachSession()
    session.start()
    assert "GOSUB works only in a program" in session.execute("GOSUB 10")
    assert "RETURN works only in a program" in session.execute("RETURN")


def test_load_numbers_a_programs_lines_and_its_gosub_targets_follow_them() -> None:
    source = Source("job.rrl", "GOSUB 7\nEND\n7 RETURN")
    buffer, step = number_lines(source, parse(source))
    assert step == 10
    assert buffer == {10: "GOSUB 30", 20: "END", 30: "RETURN"}
