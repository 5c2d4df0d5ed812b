"""The caret renderer (rrl.errors.render_diagnostic) on parser and checker output."""

from __future__ import annotations

from rrl.errors import Diagnostic, Source, SourceError, Span, render, render_diagnostic
from rrl.lang import parse


def rendered(text: str) -> str:
    try:
        parse(Source("t.rrl", text))
    except SourceError as exc:
        return render(exc)
    raise AssertionError("no error")


def test_header_line_and_carets() -> None:
    assert rendered("FSEL 0 1 0 0 2\n") == (
        "t.rrl:1:6: error: FSEL takes 6 values, got 5\n"
        "    1 | FSEL 0 1 0 0 2\n"
        "      |      ^^^^^^^^^\n"
        "  note: one per direction x y z roll pitch yaw: 0 = position control, n = A/D channel n"
    )


def test_tabs_before_the_span_are_kept() -> None:
    out = rendered("\tMOVE\tTO\t@\n").splitlines()
    assert out[1] == "    1 | \tMOVE\tTO\t@"
    assert out[2] == "      | \t    \t  \t^"


def test_span_at_end_of_line() -> None:
    out = rendered("FTRACK 1 2 3 4 5 6 UNTIL").splitlines()
    assert out[0] == "t.rrl:1:25: error: UNTIL needs a condition: UNTIL SIG n or UNTIL TIME t"
    assert out[2] == "      | " + " " * 24 + "^"


def test_multi_line_span_underlines_to_end_of_first_line() -> None:
    source = Source("m.rrl", "MOVE TO 1\nHOME\n")
    out = render_diagnostic(Diagnostic("error", "across", Span(1, 6, 2, 3)), source).splitlines()
    assert out == ["m.rrl:1:6: error: across", "    1 | MOVE TO 1", "      |      ^^^^"]


def test_unprintable_characters_shown_as_one_cell() -> None:
    out = rendered("DELAY 1\x00 \x07\n").splitlines()
    assert out[0] == "t.rrl:1:8: error: unexpected character U+0000"
    assert out[1] == "    1 | DELAY 1? ?"
    assert out[2] == "      |        ^"


def test_message_quotes_the_users_spelling() -> None:
    assert (
        rendered("  Ftrak 1\n").splitlines()[0] == "t.rrl:1:3: error: unknown statement 'Ftrak' (did you mean FTRACK?)"
    )


def test_warning_and_no_span() -> None:
    source = Source("w.rrl", "HOME\n")
    assert (
        render_diagnostic(Diagnostic("warning", "careful", Span(1, 1, 1, 5)), source).splitlines()[0]
        == "w.rrl:1:1: warning: careful"
    )
    assert render_diagnostic(Diagnostic("error", "no place", None), source) == "w.rrl: error: no place"


def test_wide_line_numbers_keep_the_gutter() -> None:
    text = "\n" * 12344 + "MOVE 1\n"
    out = rendered(text).splitlines()
    assert out[1] == "12345 | MOVE 1"
    assert out[2] == "      |      ^"
