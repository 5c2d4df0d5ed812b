"""Line numbering: one rule (rrl.errors.split_lines) for the renderer, the parser and
the teach session, the rule of editors and gcc."""

from __future__ import annotations

import pytest

from rrl.errors import Source, SourceError, split_lines
from rrl.lang import parse


@pytest.mark.parametrize(
    ("text", "lines"),
    [
        ("HOME\nEND\n", ["HOME", "END"]),
        ("HOME\r\nEND", ["HOME", "END"]),
        ("HOME\rEND\r", ["HOME", "END"]),
        ("HOME\n\nEND\n", ["HOME", "", "END"]),
        ("", []),
        ("\n", [""]),
        # characters str.splitlines would end a line at stay in it
        ("A\x1cB\fC\vD\x85E\u2028F\n", ["A\x1cB\fC\vD\x85E\u2028F"]),
    ],
)
def test_lines_end_at_lf_crlf_and_cr_only(text: str, lines: list[str]) -> None:
    assert split_lines(text) == lines
    assert list(Source("p", text).lines) == lines


def test_a_control_character_keeps_the_line_numbers_after_it() -> None:
    source = Source("p.rrl", "HOME\nDELAY 1\x1c\nFOO 1\n")
    with pytest.raises(SourceError) as err:
        parse(source)
    diagnostics = err.value.diagnostics()
    assert [(d.span.line, d.span.column) for d in diagnostics if d.span] == [(2, 8), (3, 1)]
    assert "U+001C" in diagnostics[0].message
    # the quoted line is the whole line, as an editor shows it
    assert source.line_text(2) == "DELAY 1\x1c"
