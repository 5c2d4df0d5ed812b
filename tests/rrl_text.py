"""Helpers the language tests share: a statement parsed alone, the parser's and the
checker's messages for a program text."""

from __future__ import annotations

import pytest

from rrl.errors import Diagnostic, Source, SourceError
from rrl.lang import ast, check, parse
from rrl.lang.parser import parse_line


def one(text: str) -> ast.Statement:
    """The statement of one line (it must parse and hold one)."""
    line = parse_line(text)
    assert line is not None
    return line.statement


def parse_diagnostics(text: str) -> list[Diagnostic]:
    """Every diagnostic the parser gives the program ``text`` (it must fail)."""
    with pytest.raises(SourceError) as info:
        parse(Source("t.rrl", text))
    return list(info.value.diagnostics())


def syntax_errors(text: str) -> list[tuple[str, str | None, int]]:
    """(message, hint, column) of each error the parser gives ``text``."""
    return [(d.message, d.hint, d.span.column if d.span else 0) for d in parse_diagnostics(text)]


def check_messages(text: str, locations: tuple[str, ...] = ()) -> list[str]:
    """The checker's messages for ``text`` (which parses), ``locations`` defined by the cell."""
    return [d.message for d in check(parse(Source("t.rrl", text)), locations=locations)]
