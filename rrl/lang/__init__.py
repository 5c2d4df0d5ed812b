"""The RRL language front end: grammar, parser, AST and checker.

- :func:`parse` (``rrl.lang.parser.parse``): ``Source -> Program``, raises SourceError.
- :func:`parse_line`: one line for the teach session.
- :func:`check` (``rrl.lang.checker.check``): semantic errors and warnings.
- :func:`read_source`: a program file as a :class:`~rrl.errors.Source`.
- :func:`check_in_cell`: :func:`check` against a cell: its locations, A/D channels (how
  many, and what each measures) and sensor range. The one call ``rrl check``,
  ``rrl run`` (``rrl.run_file``) and the teach session's RUN make, so the three give
  one answer for one program in one cell.
- :func:`check_file`: read, parse and check a file in one call.
"""

from __future__ import annotations

from collections.abc import Collection
from pathlib import Path
from typing import TYPE_CHECKING

from rrl.errors import Diagnostic, Source, SourceError, Span, split_lines
from rrl.files import read_user_file
from rrl.lang.ast import Program
from rrl.lang.checker import check
from rrl.lang.parser import parse, parse_line

if TYPE_CHECKING:
    from rrl.cell import Cell

__all__ = ["check", "check_file", "check_in_cell", "parse", "parse_line", "read_source"]


def check_in_cell(
    program: Program, cell: Cell, *, locations: Collection[str] | None = None, start_tool: int = 1
) -> list[Diagnostic]:
    """The diagnostics of ``program`` run in ``cell``: the locations it may move to (the
    cell's, or ``locations`` when the caller knows more, as the teach session knows those
    taught at its prompt), the cell's A/D channel count, its sensor range (N, Nm) and its
    tools, with ``start_tool`` active at the start (the teach session's robot may hold
    another tool than a run's tool 1)."""
    sensor = cell.sensor
    return check(
        program,
        locations=tuple(cell.locations) if locations is None else tuple(locations),
        channels=len(sensor.channels),
        sensor_range=(sensor.range_n, sensor.range_nm),
        sensor_channels=tuple(sensor.channels),
        tools={number: (tool.approach, tool.face) for number, tool in cell.tools.items()},
        start_tool=start_tool,
    )


def _decode(name: str, data: bytes) -> Source:
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    try:
        return Source(name, data.decode("utf-8"))
    except UnicodeDecodeError as exc:
        prefix = data[: exc.start].decode("utf-8")
        parts = split_lines(prefix + "x")  # "x" stands where the bad byte is
        line, column = len(parts), len(parts[-1])
        source = Source(name, data.decode("utf-8", errors="replace"))
        diag = Diagnostic(
            "error",
            f"the file is not UTF-8 text: byte 0x{data[exc.start]:02x}",
            Span.point(line, column),
            hint="save the program as UTF-8 (or plain ASCII)",
        )
        raise SourceError(source, [diag]) from None


def read_source(path: str | Path) -> Source:
    """The program in file ``path``, reported under the name ``str(path)``.

    Raises UsageError (exit 2) if the file cannot be read (missing, a directory, no
    permission, not a regular file, too large: :func:`rrl.files.read_user_file`),
    SourceError (exit 1) if it is not UTF-8 (with the line and column of the first bad
    byte). A UTF-8 byte order mark is skipped.
    """
    name = str(path)
    data = read_user_file(path, "program file")
    return _decode(name, data)


def check_file(
    path: str | Path, *, locations: Collection[str] = (), channels: int = 3
) -> tuple[Source, Program | None, list[Diagnostic]]:
    """Read, parse and check a program file.

    Returns ``(source, program, diagnostics)``; ``program`` is None when the text has
    syntax errors (then ``diagnostics`` are those errors). Raises UsageError when the
    file cannot be read. ``locations`` and ``channels`` are as for :func:`check`.
    """
    try:
        source = read_source(path)
    except SourceError as exc:
        assert exc.source is not None
        return exc.source, None, list(exc.diagnostics())
    try:
        program = parse(source)
    except SourceError as exc:
        return source, None, list(exc.diagnostics())
    return source, program, check(program, locations=locations, channels=channels)
