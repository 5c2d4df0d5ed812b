"""Loops (issue 12, item 5): FOR ... END FOR and WHILE ... END WHILE, parsed, checked, run."""

from __future__ import annotations

import math
import re
import time
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rrl_text import check_messages, one, parse_diagnostics  # tests/rrl_text.py

from rrl.cell import default_cell
from rrl.errors import RobotFault, Source, SourceError, Span, render
from rrl.lang import ast, check, parse
from rrl.lang.parser import MAX_LOOP_DEPTH
from rrl.repl.session import TeachSession
from rrl.sim.controller import Controller
from rrl.sim.interpreter import PRINT_ARROW, STATEMENTS_PER_PERIOD, Interpreter
from rrl.sim.run import RunResult, run_text

ROOT = Path(__file__).resolve().parents[1]


def syntax_errors(text: str) -> list[tuple[str, str | None, int, int]]:
    """(message, hint, line, column) of each error the parser gives ``text``."""
    return [
        (d.message, d.hint, d.span.line if d.span else 0, d.span.column if d.span else 0)
        for d in parse_diagnostics(text)
    ]


def printed(result: RunResult) -> list[str]:
    """What the run's PRINTs wrote, in order."""
    return [row.split(PRINT_ARROW)[1] for row in result.trace if " PRINT " in row and PRINT_ARROW in row]


def run_ok(text: str) -> RunResult:
    result = run_text(text)
    assert result.ok, result.faults
    return result


# ---------------------------------------------------------------- parsing


def test_for_takes_a_variable_start_stop_and_an_optional_step_as_expressions() -> None:
    stmt = one("for i = a + 1 TO n * 2 step -0.5")
    assert isinstance(stmt, ast.For)
    assert stmt.variable == "I" and stmt.variable_span == Span(1, 5, 1, 6)
    assert isinstance(stmt.start, ast.Binary) and isinstance(stmt.stop, ast.Binary)
    assert stmt.step == ast.Number(-0.5, Span(1, 29, 1, 33))
    assert stmt.span == Span(1, 1, 1, 33)
    plain = one("FOR k = 1 TO 3")
    assert isinstance(plain, ast.For) and plain.step is None


def test_step_and_do_are_no_keywords_a_variable_may_be_called_so() -> None:
    stmt = one("FOR step = 1 TO step STEP step")
    assert isinstance(stmt, ast.For) and stmt.variable == "STEP"
    assert stmt.step == ast.Variable("STEP", Span(1, 27, 1, 31))
    assert one("do = 2") == ast.Assign("DO", ast.Number(2.0, Span(1, 6, 1, 7)), Span(1, 1, 1, 7))
    assert printed(run_ok("step = 2\ndo = 0\nWHILE do < 4 DO\ndo = do + step\nEND WHILE\nPRINT do")) == ["4"]
    assert (
        syntax_errors("FOR i = 1 TO 3 STP 2\nEND FOR")[0][0]
        == "unexpected 'STP', expected end of line or an operator or STEP"
    )
    assert syntax_errors("WHILE a < b\nEND WHILE")[0][0] == "unexpected end of line, expected DO"


def test_while_takes_a_comparison_and_do_and_the_ends_are_two_words() -> None:
    stmt = one("WHILE n <= limit DO")
    assert isinstance(stmt, ast.While) and stmt.op == "<=" and stmt.span == Span(1, 1, 1, 20)
    assert one("end for") == ast.EndFor(Span(1, 1, 1, 8))
    assert one("END  WHILE") == ast.EndWhile(Span(1, 1, 1, 11))
    assert one("END") == ast.End(Span(1, 1, 1, 4))


@pytest.mark.parametrize(
    "text, message",
    [
        ("FOR i = 1 TO", "unexpected end of line, expected a value"),
        ("FOR 1 = 1 TO 3", "unexpected '1', expected a name"),
        ("FOR i = 1 TO 3 STEP", "unexpected end of line, expected a value"),
        ("WHILE n < 3", "unexpected end of line"),
        ("WHILE n DO", "unexpected 'DO', expected a comparison (= <> < > <= >=)"),
    ],
)
def test_a_malformed_head_says_what_was_expected_and_how_to_write_it(text: str, message: str) -> None:
    # loops are matched once every line parses: the END of a head with an error is no error
    (error,) = syntax_errors(text + "\nEND FOR" if text.startswith("FOR") else text + "\nEND WHILE")
    assert error[0].startswith(message)
    assert error[1] is not None and error[1].startswith("write " + text.split()[0])


def test_an_end_for_that_closes_a_while_names_the_while_and_the_for_it_then_closes() -> None:
    errors = syntax_errors("FOR i = 1 TO 3\n  WHILE i < 2 DO\n  END FOR\nPRINT i")
    assert errors == [
        (
            "END FOR cannot close the WHILE loop of line 2: loops nest, the last one opened closes first",
            "close the WHILE of line 2 with END WHILE before this line; this END FOR then closes the FOR of line 1",
            3,
            3,
        )
    ]


def test_a_wrong_end_with_no_loop_of_its_kind_open_closes_the_innermost_one() -> None:
    assert syntax_errors("WHILE 1 = 1 DO\nEND FOR") == [
        (
            "END FOR cannot close the WHILE loop of line 1: loops nest, the last one opened closes first",
            "write END WHILE to close the WHILE of line 1",
            2,
            1,
        )
    ]


def test_an_end_with_no_open_loop_and_a_loop_open_at_the_end_are_errors_at_them() -> None:
    errors = syntax_errors("END WHILE\nx = 1\n  FOR i = 1 TO 2\nx = 2")
    assert [(m, line, col) for m, _, line, col in errors] == [
        ("END WHILE without WHILE: no loop is open here", 1, 1),
        ("FOR without END FOR: the program ends inside the loop", 3, 3),
    ]
    assert errors[1][1] == "close the loop with END FOR after its last statement"


def test_loops_nest_up_to_the_limit_and_one_more_is_an_error_at_its_head() -> None:
    def nested(depth: int) -> str:
        return "\n".join([f"FOR i{k} = 1 TO 1" for k in range(depth)] + ["END FOR"] * depth)

    assert MAX_LOOP_DEPTH == 32
    assert check_messages(nested(MAX_LOOP_DEPTH)) == []
    errors = syntax_errors(nested(MAX_LOOP_DEPTH + 1))
    assert [(m, line) for m, _, line, _ in errors] == [("FOR: loops nested too deeply (more than 32)", 33)]


def test_a_single_line_of_the_teach_session_is_not_a_whole_program() -> None:
    # a stored line "10 FOR ..." is matched with its END FOR when the program is RUN
    assert isinstance(one("10 FOR i = 1 TO 3"), ast.For)
    assert isinstance(one("END FOR"), ast.EndFor)


@pytest.mark.parametrize(
    "word, meant", [("endfor", "END FOR"), ("ENDWHILE", "END WHILE"), ("Next i", "END FOR"), ("wend", "END WHILE")]
)
def test_the_ends_of_other_languages_loops_are_named_rrls_way(
    word: str, meant: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    (error,) = syntax_errors(word)
    assert error[0] == f"unknown statement '{word.split()[0]}' (did you mean {meant}?)"
    monkeypatch.chdir(tmp_path)
    session = TeachSession()
    session.start()
    assert f"loop ends with {meant}" in session.execute(f"10 {word}")


def test_the_parser_pairs_each_head_with_its_end_both_ways() -> None:
    program = parse(Source("t.rrl", "FOR i = 1 TO 2\nWHILE i < 0 DO\nEND WHILE\nEND FOR\nEND"))
    assert program.loops == {0: 3, 3: 0, 1: 2, 2: 1}


# ---------------------------------------------------------------- checking: jumps


def test_a_jump_into_a_loop_body_from_outside_is_an_error_naming_the_outermost_loop_entered() -> None:
    program = "GOTO 20\nFOR i = 1 TO 3\n  FOR j = 1 TO 2\n20  x = 1\n  END FOR\nEND FOR"
    diagnostics = check(parse(Source("t.rrl", program)))
    assert [(d.message, d.span) for d in diagnostics] == [
        ("GOTO 20 jumps into the FOR loop of lines 2 to 6 from outside it", Span(1, 6, 1, 8))
    ]
    hint = "a loop is entered at its FOR line: label that line, or move the label out of the loop"
    assert diagnostics[0].hint == hint


def test_if_goto_and_gosub_into_a_loop_are_errors_too_and_its_end_is_inside_it() -> None:
    program = "x = 0\nIF x = 0 THEN GOTO 30\nGOSUB 20\nEND\nWHILE x < 3 DO\n20 x = x + 1\n30 END WHILE"
    assert check_messages(program) == [
        "GOTO 30 jumps into the WHILE loop of lines 5 to 7 from outside it",
        "GOSUB 20 jumps into the WHILE loop of lines 5 to 7 from outside it",
    ]


def test_a_jump_into_a_loop_is_one_error_not_followed_by_those_it_alone_causes() -> None:
    # followed, the GOTO would reach "x = i" with no i: the flow does not take that jump
    program = "n = 1\nIF n > 0 THEN GOTO 20\nGOSUB 20\nGOTO 20\nFOR i = 1 TO 3\n20 x = i\nEND FOR\nPRINT z"
    assert check_messages(program) == [
        "GOTO 20 jumps into the FOR loop of lines 5 to 7 from outside it",
        "GOSUB 20 jumps into the FOR loop of lines 5 to 7 from outside it",
        "GOTO 20 jumps into the FOR loop of lines 5 to 7 from outside it",
    ]
    # the rest of the program is still checked: an IF and a GOSUB go on at the next line
    assert check_messages(program.replace("GOTO 20\nFOR", "FOR")) == [
        "GOTO 20 jumps into the FOR loop of lines 4 to 6 from outside it",
        "GOSUB 20 jumps into the FOR loop of lines 4 to 6 from outside it",
        "variable z is used but never given a value",
    ]


def test_jumps_out_of_a_loop_within_its_body_and_to_its_head_are_allowed() -> None:
    program = (
        "10 FOR i = 1 TO 3\n"
        "  FOR j = 1 TO 3\n"
        "    IF j = 2 THEN GOTO 20\n"  # out of the inner loop, within the outer one
        "    IF i = 3 THEN GOTO 30\n"  # out of both
        "  END FOR\n"
        "20 x = i\n"
        "END FOR\n"
        "IF x < 0 THEN GOTO 10\n"  # to the head from outside: the loop starts anew
        "30 END"
    )
    assert check_messages(program) == []


def test_a_subroutine_called_from_a_loop_returns_into_it() -> None:
    program = "FOR i = 1 TO 2\nGOSUB 100\nEND FOR\nEND\n100 PRINT i\nRETURN"
    assert check_messages(program) == []
    assert printed(run_ok(program)) == ["1", "2"]


# ---------------------------------------------------------------- checking: values and flow


def test_a_constant_step_0_is_an_error_at_the_step_and_a_variable_one_is_left_to_the_run() -> None:
    diagnostics = check(parse(Source("t.rrl", "FOR i = 1 TO 3 STEP 0\nEND FOR")))
    assert [(d.message.split(";")[0], d.span) for d in diagnostics] == [
        ("FOR STEP 0: the loop variable would never reach its limit", Span(1, 21, 1, 22))
    ]
    assert check_messages("s = 0\nFOR i = 1 TO 3 STEP s\nEND FOR") == []


def test_the_loop_variable_has_a_value_in_the_body_and_after_the_loop() -> None:
    assert check_messages("n = 2\nFOR i = 1 TO n\nPRINT i\nEND FOR\nPRINT i") == []


def test_the_head_uses_variables_before_the_loop_sets_its_own() -> None:
    assert check_messages("FOR i = i TO 3\nEND FOR") == ["variable i is used before it is given a value"]


def test_what_a_body_that_may_run_no_pass_sets_is_not_known_after_the_loop() -> None:
    assert check_messages("n = 0\nFOR i = 1 TO n\ny = i\nEND FOR\nPRINT y") == [
        "variable y is used before it is given a value"
    ]
    assert check_messages("n = 0\nWHILE n < 2 DO\ny = n\nn = n + 1\nEND WHILE\nPRINT y") == [
        "variable y is used before it is given a value"
    ]


def test_a_for_with_constants_that_make_it_run_sets_what_its_body_sets() -> None:
    assert check_messages("FOR i = 1 TO 3\ny = i\nEND FOR\nPRINT y") == []
    assert check_messages("FOR i = 3 TO 1 STEP -1\ny = i\nEND FOR\nPRINT y") == []
    # constants that make it run no pass: the body is never reached, y never set on the way
    never = "variable y is used before it is given a value"
    assert check_messages("FOR i = 3 TO 1\ny = i\nEND FOR\nPRINT y") == [never]


def test_the_fsel_in_force_at_an_ftrack_follows_the_loop_back_to_its_head() -> None:
    # on the first pass no FSEL has run before the FTRACK; the second pass has one
    body_late = "CALIBRATE FS\nn = 2\nFOR i = 1 TO n\nFTRACK 0 10 0 0 0 0 UNTIL TIME 1\nFSEL 0 1 0 0 0 0\nEND FOR"
    assert check_messages(body_late) == ["FTRACK needs an FSEL before it"]
    body_first = "CALIBRATE FS\nn = 2\nFOR i = 1 TO n\nFSEL 0 1 0 0 0 0\nFTRACK 0 10 0 0 0 0 UNTIL TIME 1\nEND FOR"
    assert check_messages(body_first) == []


def test_a_maxsp_set_in_a_loop_body_reaches_the_ftrack_before_it_on_the_next_pass() -> None:
    program = (
        "FSEL 0 1 0 0 0 0\nCALIBRATE FS\nn = 2\nFOR i = 1 TO n\n"
        "FTRACK 100 10 0 0 0 0 UNTIL TIME 1\nMAXSP = 50 10\nEND FOR"
    )
    diagnostics = check(parse(Source("t.rrl", program)))
    assert [(d.severity, d.message) for d in diagnostics] == [
        (
            "warning",
            "FTRACK speed along x 100 mm/s is out of range: it must lie between -50 and 50 mm/s "
            "(the MAXSP translational speed in force here) on some paths to this line",
        )
    ]


def test_a_return_reached_through_a_loop_of_the_main_program_is_still_refused() -> None:
    program = "FOR i = 1 TO 2\nGOSUB 100\nEND FOR\n100 RETURN"
    assert check_messages(program) == [
        "RETURN without GOSUB: a path from the start reaches it with no subroutine to return from"
    ]


# ---------------------------------------------------------------- running


def test_for_counts_from_start_to_stop_and_the_variable_keeps_the_first_value_that_failed() -> None:
    result = run_ok("n = 0\nFOR i = 1 TO 5\nn = n + 1\nEND FOR\nPRINT n, i")
    assert printed(result) == ["5 6"]


@pytest.mark.parametrize(
    "head, values, after",
    [
        ("FOR x = 10 TO 1 STEP -3", "10 7 4 1", "-2"),
        ("FOR x = 0 TO 1 STEP 0.25", "0 0.25 0.5 0.75 1", "1.25"),
        # 0.1 + 0.1 + 0.1 is 0.30000000000000004: the test allows for the rounding
        ("FOR x = 0 TO 0.3 STEP 0.1", "0 0.1 0.2 0.3", "0.4"),
        ("FOR x = -1 TO -3 STEP -1", "-1 -2 -3", "-4"),
        ("FOR x = 2 TO 2", "2", "3"),
    ],
)
def test_negative_and_fractional_steps(head: str, values: str, after: str) -> None:
    result = run_ok(f"{head}\nPRINT x\nEND FOR\nPRINT x")
    assert printed(result) == [*values.split(), after]


@pytest.mark.parametrize("head", ["FOR i = 5 TO 3", "FOR i = 1 TO 3 STEP -1", "n = 0\nFOR i = 1 TO n"])
def test_a_loop_whose_body_never_runs_goes_on_after_its_end_for(head: str) -> None:
    result = run_ok(f'{head}\nPRINT "body"\nEND FOR\nPRINT "after", i')
    assert [p.split()[0] for p in printed(result)] == ["after"]


def test_start_stop_and_step_are_evaluated_once_at_the_for() -> None:
    result = run_ok("n = 3\ns = 1\nFOR i = 1 TO n STEP s\nn = 10\ns = 5\nEND FOR\nPRINT i")
    assert printed(result) == ["4"]


def test_the_body_may_change_the_variable_and_end_for_counts_on_from_it() -> None:
    result = run_ok("FOR i = 1 TO 10\nPRINT i\ni = i * 2\nEND FOR")
    assert printed(result) == ["1", "3", "7"]


def test_nested_loops_run_the_inner_loop_in_full_on_every_pass_of_the_outer_one() -> None:
    program = "n = 0\nFOR i = 1 TO 3\nFOR j = 1 TO 4\nn = n + 1\nEND FOR\nEND FOR\nPRINT n, i, j"
    assert printed(run_ok(program)) == ["12 4 5"]


def test_while_is_tested_before_each_pass_and_may_run_none() -> None:
    assert printed(run_ok("n = 0\nWHILE n < 3 DO\nn = n + 1\nEND WHILE\nPRINT n")) == ["3"]
    assert printed(run_ok('n = 5\nWHILE n < 3 DO\nPRINT "body"\nEND WHILE\nPRINT n')) == ["5"]


def test_goto_out_of_a_loop_leaves_it_and_its_head_starts_it_anew() -> None:
    program = (
        "k = 0\n10 FOR i = 1 TO 100\nk = k + 1\nIF i = 2 THEN GOTO 20\nEND FOR\n20 PRINT i, k\nIF k < 4 THEN GOTO 10\n"
    )
    assert printed(run_ok(program)) == ["2 2", "2 4"]


def test_end_inside_a_loop_ends_the_program() -> None:
    result = run_ok('FOR i = 1 TO 3\nIF i = 2 THEN GOTO 10\nEND FOR\n10 END\nPRINT "never"')
    assert check_messages("FOR i = 1 TO 3\nEND\nEND FOR") == []
    assert printed(run_ok('FOR i = 1 TO 3\nPRINT i\nEND\nEND FOR\nPRINT "never"')) == ["1"]
    assert result.trace[-1].endswith("END")


def test_the_trace_shows_the_loop_variable_on_for_and_end_for_and_done_on_the_last() -> None:
    result = run_ok("FOR i = 1 TO 2\nEND FOR\nWHILE i < 4 DO\ni = i + 1\nEND WHILE")
    rows = [re.sub(r"^ +0\.000 s  ", "", row) for row in result.trace]
    assert rows == [
        "line    1  FOR i = 1 TO 2   ->  i = 1",
        "line    2  END FOR   ->  i = 2",
        "line    2  END FOR   ->  i = 3, done",
        "line    3  WHILE i < 4 DO",
        "line    4  i = i + 1",
        "line    5  END WHILE",
        "line    3  WHILE i < 4 DO",
    ]


def test_a_zero_trip_for_says_done_on_its_own_line_with_the_users_spelling() -> None:
    assert run_ok("for Count = 3 TO 1\nEND FOR").trace[0].endswith("for Count = 3 TO 1   ->  Count = 3, done")


def test_a_motion_in_the_body_takes_robot_time_on_every_pass() -> None:
    result = run_ok("FOR i = 1 TO 4\nDELAY 0.25\nEND FOR")
    assert result.robot_time_s == pytest.approx(1.0, abs=1e-9)


def test_a_step_that_is_0_when_the_for_runs_is_fault_e_program_at_the_step() -> None:
    result = run_text("s = 0\nFOR i = 1 TO 3 STEP s\nEND FOR")
    (fault,) = result.faults
    assert fault.code == "E_PROGRAM" and "FOR STEP 0" in str(fault)
    assert fault.span == Span(2, 21, 2, 22)
    assert result.trace[-1].endswith("FOR i = 1 TO 3 STEP s")  # the line, without a value


def test_end_for_reached_without_its_for_is_fault_e_program_when_run_without_the_check() -> None:
    # rrl check refuses the GOTO into the loop; the interpreter still stops cleanly
    interpreter = Interpreter(Controller(default_cell()))
    with pytest.raises(RobotFault) as info:
        interpreter.run_program(parse(Source("t.rrl", "GOTO 10\nFOR i = 1 TO 3\n10 END FOR")))
    assert info.value.code == "E_PROGRAM" and "END FOR reached without its FOR" in str(info.value)


def test_a_motionless_endless_while_is_fault_e_timeout_at_once() -> None:
    started = time.perf_counter()
    result = run_text("n = 0\nWHILE 1 = 1 DO\nn = n + 1\nEND WHILE")
    elapsed = time.perf_counter() - started
    (fault,) = result.faults
    assert fault.code == "E_TIMEOUT"
    assert f"{STATEMENTS_PER_PERIOD} statements ran without the robot time advancing (lines 2 to 4)" in str(fault)
    assert result.robot_time_s == 0.0
    assert elapsed < 5.0


def test_a_long_motionless_for_loop_is_bounded_by_the_budget_too() -> None:
    count = STATEMENTS_PER_PERIOD  # FOR and END FOR: two statements a pass
    result = run_text(f"FOR i = 1 TO {count}\nEND FOR")
    assert [f.code for f in result.faults] == ["E_TIMEOUT"]
    assert run_ok(f"FOR i = 1 TO {count // 2 - 1}\nEND FOR").ok


# ---------------------------------------------------------------- the teach session


def test_the_teach_session_runs_loops_only_in_a_program(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    session = TeachSession()
    session.start()
    for typed in ("FOR i = 1 TO 3", "END FOR", "WHILE 1 = 1 DO", "END WHILE"):
        message = f"{ast.keyword(one(typed))} works only in a program: store it with a line number and RUN"
        assert message in session.execute(typed)
    for line in ("10 n = 0", "20 FOR i = 1 TO 3", "30 n = n + i", "40 END FOR", "50 PRINT n, i"):
        session.execute(line)
    shown = session.execute("RUN")
    assert "6 4" in shown and "fault" not in shown


def test_the_teach_session_refuses_to_run_a_program_whose_loops_do_not_nest(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    session = TeachSession()
    session.start()
    session.execute("10 FOR i = 1 TO 3")
    shown = session.execute("RUN")
    assert "FOR without END FOR: the program ends inside the loop" in shown


# ---------------------------------------------------------------- the docs


def test_the_examples_of_docs_language_md_run_as_the_docs_say() -> None:
    text = (ROOT / "docs/language.md").read_text(encoding="utf-8")
    for heading in ("### FOR", "### WHILE"):
        section = text.split(heading + "\n", 1)[1].split("\n### ", 1)[0]
        blocks = re.findall(r"((?:\n    [^\n]+)+)", section)
        program, trace = ("\n".join(row[4:] for row in b.strip("\n").split("\n")) for b in blocks[:2])
        assert run_ok(program).trace == trace.split("\n"), heading


# ---------------------------------------------------------------- random loops


_HALVES = st.integers(-12, 12).map(lambda k: k / 2)  # exact in binary: no rounding in the count


@settings(max_examples=40, deadline=None)
@given(_HALVES, _HALVES, _HALVES.filter(lambda v: v != 0), st.booleans())
def test_for_runs_the_number_of_passes_of_the_closed_formula(
    start: float, stop: float, step: float, through_variables: bool
) -> None:
    # passes = floor((stop - start) / step) + 1 when that is positive, else none; the
    # variable ends at start + passes * step
    passes = max(0, math.floor((stop - start) / step) + 1)
    head = f"FOR v = {start:g} TO {stop:g} STEP {step:g}"
    if through_variables:
        head = f"s0 = {start:g}\ns1 = {stop:g}\ns2 = {step:g}\nFOR v = s0 TO s1 STEP s2"
    result = run_ok(f"{head}\nPRINT v\nEND FOR\nPRINT v")
    assert [float(p) for p in printed(result)] == [start + k * step for k in range(passes)] + [start + passes * step]


_LOOP_LINES = st.sampled_from(
    [
        "FOR i = 1 TO 2",
        "END FOR",
        "WHILE n < 2 DO",
        "END WHILE",
        "n = n + 1",
        "END",
        "IF n > 1 THEN GOTO 99",
        "99 n = 0",
    ]
)


@settings(max_examples=60, deadline=None)
@given(st.lists(_LOOP_LINES, max_size=10))
def test_random_loop_structures_run_or_give_located_errors(lines: list[str]) -> None:
    text = "\n".join(["n = 0", *lines]) + "\n"
    try:
        result = run_text(text)
    except SourceError as error:
        diagnostics = list(error.diagnostics())
        assert diagnostics and all(d.span is not None for d in diagnostics)
        assert "<input>:" in render(error)
        return
    for fault in result.faults:  # a loop that never advances the robot time
        assert fault.code == "E_TIMEOUT" and fault.span is not None


def test_an_end_meant_to_close_a_loop_is_named_in_the_hint() -> None:
    """V+ closes a loop with END; in RRL END ends the program. A FOR left open with an
    END after it says which END to make END FOR."""
    with pytest.raises(SourceError) as caught:
        parse(Source("p.rrl", "FOR i = 1 TO 3\n  DELAY 0.1\nEND\n"))
    (d,) = caught.value.diagnostics()
    assert d.message == "FOR without END FOR: the program ends inside the loop"
    assert d.hint == "the END of line 3 ends the program, it does not close a loop: write END FOR there"
    with pytest.raises(SourceError) as caught:  # no END: the plain hint
        parse(Source("p.rrl", "WHILE 1 = 1 DO\n  DELAY 0.1\n"))
    assert caught.value.diagnostics()[0].hint == "close the loop with END WHILE after its last statement"
