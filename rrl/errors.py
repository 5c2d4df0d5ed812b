"""The one error hierarchy of rrl, and the one renderer of its messages.

Every problem a user can cause or meet ends up as an :class:`RRLError`. The command
line turns it into text with :func:`render` and into an exit code with
``error.exit_code``; nothing else in the package prints errors or picks exit codes.

Message format (gcc style)::

    prog.rrl:12:6: error: FSEL takes 6 values, got 5
       12 | FSEL 0 1 0 0 2
          |      ^^^^^^^^^
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal, NamedTuple

Severity = Literal["error", "warning", "fault"]

EXIT_OK = 0
EXIT_USER_ERROR = 1  # a program that fails `rrl check`, a bad cell file
EXIT_FAULT = 2  # a robot fault during `rrl run`
EXIT_USAGE = 2  # bad command line, unreadable file
EXIT_INTERRUPTED = 130  # Ctrl-C (128 + SIGINT, as shells report it)


class Span(NamedTuple):
    """A region of one source file. Lines and columns are 1-based; ends are exclusive.

    Columns count characters (code points) of the decoded line, not bytes. Immutable;
    a named tuple because the parser makes several per line and a tuple is the cheapest
    object to build.
    """

    line: int
    column: int
    end_line: int
    end_column: int

    @staticmethod
    def point(line: int, column: int, width: int = 1) -> Span:
        return Span(line, column, line, column + max(width, 1))

    def to(self, other: Span) -> Span:
        """The span from the start of self to the end of other."""
        return Span(self[0], self[1], other[2], other[3])


_LINE_END = re.compile(r"\r\n|\r|\n")


def split_lines(text: str) -> list[str]:
    """The lines of ``text`` as editors and gcc number them: ends are LF, CR LF or CR.

    Not ``str.splitlines``, which also ends a line at form feed, vertical tab, U+001C..1E,
    U+0085, U+2028 and U+2029, so a pasted control character would shift every line
    number after it and cut the quoted line short; here such a character stays in its line,
    where the parser names it. A final line end does not start an empty line.
    """
    lines = _LINE_END.split(text)
    if lines and lines[-1] == "":
        lines.pop()
    return lines


@dataclass(frozen=True, slots=True)
class Source:
    """A program text and the name it is reported under (a path, or '<input>')."""

    name: str
    text: str
    lines: tuple[str, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "lines", tuple(split_lines(self.text)))

    def line_text(self, line: int) -> str:
        if 1 <= line <= len(self.lines):
            return self.lines[line - 1]
        return ""


@dataclass(frozen=True, slots=True)
class Diagnostic:
    """One message about one place in a source."""

    severity: Severity
    message: str
    span: Span | None
    code: str | None = None  # fault code such as E_FORCE_LIMIT
    hint: str | None = None  # what to do about it, printed as 'note:'


class RRLError(Exception):
    """Base of every error rrl reports to a user."""

    exit_code: int = EXIT_USER_ERROR

    def diagnostics(self) -> Sequence[Diagnostic]:
        return (Diagnostic("error", str(self), None),)

    @property
    def source(self) -> Source | None:
        return None


class UsageError(RRLError):
    """A bad command line, or a file that cannot be read (exit 2)."""

    exit_code = EXIT_USAGE


class ConfigError(RRLError):
    """A bad cell file or --set override; names the key and the file (exit 1)."""

    def __init__(self, message: str, *, file: str | None = None, key: str | None = None) -> None:
        where = []
        if file:
            where.append(file)
        if key:
            where.append(f"key '{key}'")
        super().__init__(f"{': '.join(where)}: {message}" if where else message)
        self.file = file
        self.key = key


class SourceError(RRLError):
    """One or more errors located in a program text (exit 1)."""

    def __init__(self, source: Source, diagnostics: Sequence[Diagnostic]) -> None:
        errors = [d for d in diagnostics if d.severity == "error"]
        super().__init__(errors[0].message if errors else "error in program")
        self._source = source
        self._diagnostics = tuple(diagnostics)

    def diagnostics(self) -> Sequence[Diagnostic]:
        return self._diagnostics

    @property
    def source(self) -> Source | None:
        return self._source


class RobotFault(RRLError):
    """The virtual robot stopped in a controlled way (exit 2).

    ``code`` is one of the E_* codes documented in docs/faults.md.
    """

    exit_code = EXIT_FAULT

    def __init__(
        self,
        code: str,
        message: str,
        *,
        source: Source | None = None,
        span: Span | None = None,
        time_s: float | None = None,
    ) -> None:
        super().__init__(f"{code}: {message}")
        self.code = code
        self.message = message
        self._source = source
        self.span = span
        self.time_s = time_s

    def located(self, source: Source, span: Span | None) -> RobotFault:
        """The same fault, attached to the statement that was executing (a span the fault
        already has, e.g. one argument, is kept)."""
        return RobotFault(self.code, self.message, source=source, span=self.span or span, time_s=self.time_s)

    def diagnostics(self) -> Sequence[Diagnostic]:
        msg = self.message if self.time_s is None else f"{self.message} (at t = {self.time_s:.3f} s)"
        return (Diagnostic("fault", msg, self.span, code=self.code),)

    @property
    def source(self) -> Source | None:
        return self._source


def _printable(line: str) -> str:
    """The line as it can be shown on a terminal, one cell per character."""
    return "".join(c if (c.isprintable() or c == "\t") else "?" for c in line)


def render_diagnostic(diag: Diagnostic, source: Source | None) -> str:
    """Text for one diagnostic: header, source line, carets (and a note)."""
    name = source.name if source is not None else "rrl"
    kind = f"fault {diag.code}" if diag.severity == "fault" and diag.code else diag.severity
    if diag.span is None or source is None:
        out = [f"{name}: {kind}: {diag.message}"]
    else:
        span = diag.span
        out = [f"{name}:{span.line}:{span.column}: {kind}: {diag.message}"]
        text = _printable(source.line_text(span.line))
        gutter = f"{span.line:>5} | "
        out.append(gutter + text)
        start = min(max(span.column - 1, 0), len(text))
        end = max(span.end_column - 1, start + 1) if span.end_line == span.line else max(len(text), start + 1)
        # Tabs before the span are copied so the carets line up in any terminal.
        lead = "".join("\t" if c == "\t" else " " for c in text[:start])
        out.append(" " * (len(gutter) - 2) + "| " + lead + "^" * (end - start))
    if diag.hint:
        out.append(f"  note: {diag.hint}")
    return "\n".join(out)


def render(error: RRLError) -> str:
    """Text for every diagnostic of an error, in source order."""
    return "\n".join(render_diagnostic(d, error.source) for d in error.diagnostics())
