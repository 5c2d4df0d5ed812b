"""The prompt-toolkit front end of the teach session.

Highlighting (:class:`RRLLexer`, with the first error of the line underlined while it
is typed), completion of what can follow the words typed so far (:class:`RRLCompleter`),
persistent history (``~/.rrl_history`` or ``$RRL_HISTORY``) and a toolbar showing the
error of the line being typed in the words of ``rrl check`` (:class:`RRLValidator`
finds it). Enter always sends the line, as on a controller's terminal: an error is
reported with its caret and a fresh prompt follows. All the work is done by
:class:`~rrl.repl.session.TeachSession`; this module only reads lines, asks questions
and shows output.
"""

from __future__ import annotations

import os
import re
import sys
from collections.abc import Callable, Iterable
from pathlib import Path

from prompt_toolkit import PromptSession
from prompt_toolkit.completion import CompleteEvent, Completer, Completion, PathCompleter
from prompt_toolkit.document import Document
from prompt_toolkit.formatted_text import StyleAndTextTuples
from prompt_toolkit.history import FileHistory, History, InMemoryHistory
from prompt_toolkit.input import Input
from prompt_toolkit.lexers import Lexer
from prompt_toolkit.output import Output as PTOutput
from prompt_toolkit.styles import Style
from prompt_toolkit.validation import ValidationError, Validator

from rrl.errors import EXIT_OK
from rrl.lang.parser import KEYWORDS, STATEMENT_KEYWORDS
from rrl.repl.commands import COMMANDS, JOG_AXES
from rrl.repl.session import TeachSession

PROMPT = "rrl> "

STATEMENTS = STATEMENT_KEYWORDS
#: The words inside a statement (TO, UNTIL, THEN, ...): the parser's keywords that begin none.
SUBKEYWORDS = tuple(sorted(KEYWORDS - set(STATEMENT_KEYWORDS)))
LOCATION = "<location>"  # stands for the names of the known locations
LABEL = "<label>"  # stands for the line numbers of the program
COMPARISONS = {"=", "<>", "<", ">", "<=", ">="}

STYLE = Style.from_dict(
    {
        "keyword": "bold ansiblue",
        "command": "bold ansimagenta",
        "number": "ansicyan",
        "comment": "italic ansigreen",
        "location": "ansiyellow",
        "linenumber": "ansibrightblack",
        "error": "underline ansired",
        "bottom-toolbar": "noreverse",
        "bottom-toolbar.text": "ansired",
    }
)

_TOKEN = re.compile(r"\s+|[A-Za-z_][A-Za-z0-9_]*|[0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?|.")


def history_path() -> Path:
    """``$RRL_HISTORY`` if set, else ``~/.rrl_history``."""
    return Path(os.environ.get("RRL_HISTORY") or Path.home() / ".rrl_history")


class RRLLexer(Lexer):
    """Colours a monitor line: line number, keywords, commands, numbers, comments and
    the names of known locations."""

    def __init__(self, session: TeachSession) -> None:
        self.session = session

    def lex_document(self, document: Document) -> Callable[[int], StyleAndTextTuples]:
        lines = document.lines

        def get_line(i: int) -> StyleAndTextTuples:
            return self.underline_error(lines[i], self.fragments(lines[i])) if i < len(lines) else []

        return get_line

    def underline_error(self, text: str, fragments: StyleAndTextTuples) -> StyleAndTextTuples:
        """``fragments`` with the characters of the line's first error underlined."""
        problem = self.session.diagnose(text)
        if problem is None or problem[1].span is None or problem[1].span.line != problem[1].span.end_line:
            return fragments
        span = problem[1].span
        start, end = span.column - 1, max(span.end_column - 1, span.column)
        out: StyleAndTextTuples = []
        pos = 0
        for fragment in fragments:  # (style, text) or (style, text, mouse handler)
            style, piece = fragment[0], fragment[1]
            for ch in piece:
                out.append((f"{style} class:error" if start <= pos < end else style, ch))
                pos += 1
        return out

    def fragments(self, text: str) -> StyleAndTextTuples:
        out: StyleAndTextTuples = []
        first_word = True
        locations = set(self.session.controller.locations)
        m = re.match(r"\s*\d+(?=\s|$)", text)
        pos = 0
        if m:
            out.append(("class:linenumber", m.group()))
            pos = m.end()
        for token in _TOKEN.finditer(text, pos):
            t = token.group()
            upper = t.upper()
            if t.isspace():
                style = ""
            elif t == "*" and first_word:
                out.append(("class:comment", text[token.start() :]))
                break
            elif first_word and upper in COMMANDS and not m:
                style = "class:command"
            elif upper in STATEMENTS or upper in SUBKEYWORDS:
                style = "class:keyword"
            elif t[0].isdigit() or t[0] == ".":
                style = "class:number"
            elif upper in locations:
                style = "class:location"
            else:
                style = ""
            if not t.isspace():
                first_word = False
            out.append((style, t))
        return out


def _rrl_or_directory(name: str) -> bool:
    """LOAD and SAVE complete programs: ``.rrl`` files and directories, not cells."""
    return name.endswith(".rrl") or os.path.isdir(name)


def following(words: list[str], numbered: bool) -> tuple[str, ...]:
    """What can follow the complete ``words`` of a line (statement or command first):
    keywords, LOCATION (a location name), LABEL (a line number), or nothing."""
    first = words[0].upper()
    rest = [w.upper() for w in words[1:]]
    n = len(rest)
    if first in ("MOVE", "MOVES"):
        return ("TO",) if n == 0 else (LOCATION,) if rest == ["TO"] else ()
    if first == "APPRO":
        return ("TO",) if n == 0 else (LOCATION,) if n == 1 and rest[0] == "TO" else ("FOR",) if n == 2 else ()
    if first == "DEPART":
        return ("FOR",) if n == 0 else ()
    if first == "HERE":
        return (LOCATION,) if n == 0 else ()
    if first == "POINT":
        return (LOCATION,) if n == 0 else ("=",) if n == 1 else (LOCATION,) if n == 2 and rest[1] == "=" else ()
    if first == "CALIBRATE":
        return ("FS",) if n == 0 else ()
    if first in ("MAXSP", "SPEED"):
        return ("=",) if n == 0 else ()
    if first == "FTRACK":
        if n == 6:
            return ("UNTIL",)
        return ("SIG", "TIME") if n == 7 and rest[6] == "UNTIL" else ()
    if first == "WAIT":
        return ("SIG",) if n == 0 else ()
    if first == "GOTO":
        return (LABEL,) if n == 0 else ()
    if first == "IF":
        if "THEN" in rest:
            return ("GOTO",) if rest[-1] == "THEN" else (LABEL,) if rest[-1] == "GOTO" else ()
        has_comparison = any(op in w for w in rest for op in "<>=")
        return ("THEN",) if rest and has_comparison and rest[-1] not in COMPARISONS else ()
    if numbered:
        return ()
    if first == "JOG":
        return JOG_AXES if n == 0 else ()
    if first in ("BREAK", "UNBREAK"):
        return (LABEL,) if n == 0 else ()
    if first == "HELP":
        return tuple(STATEMENTS) + tuple(COMMANDS) if n == 0 else ()
    return ()


class RRLCompleter(Completer):
    """Statements and commands first on a line; after them what can follow the words
    typed so far (``MOVE`` -> ``TO`` -> a location name, ``FTRACK`` six values ->
    ``UNTIL`` -> ``SIG TIME``, ``GOTO`` -> a line number); JOG axes; program files and
    directories after LOAD and SAVE."""

    def __init__(self, session: TeachSession) -> None:
        self.session = session
        self.paths = PathCompleter(expanduser=True, file_filter=_rrl_or_directory)

    def get_completions(self, document: Document, complete_event: CompleteEvent) -> Iterable[Completion]:
        before = document.text_before_cursor
        numbered = re.match(r"[ \t]*[0-9]+[ \t]+", before)
        body = before[numbered.end() :] if numbered else before
        file_command = re.match(r"[ \t]*(LOAD|SAVE)[ \t]+", body, re.IGNORECASE)
        if file_command and not numbered:
            rest = body[file_command.end() :]
            yield from self.paths.get_completions(Document(rest, len(rest)), complete_event)
            return
        words = body.split()
        current = "" if not body or body[-1].isspace() else words[-1]
        previous = words[:-1] if current else words
        if not previous:
            candidates: Iterable[str] = STATEMENTS if numbered else tuple(STATEMENTS) + tuple(COMMANDS)
        else:
            candidates = []
            for word in following(previous, numbered is not None):
                if word == LOCATION:
                    candidates.extend(sorted(self.session.controller.locations))
                elif word == LABEL:
                    candidates.extend(str(n) for n in sorted(self.session.buffer))
                else:
                    candidates.append(word)
        key = current.upper()
        for word in candidates:
            if word.upper().startswith(key) and word.upper() != key:
                yield Completion(word, start_position=-len(current))


class RRLValidator(Validator):
    """The first error of a line, as a ValidationError at its column with the message of
    ``rrl check``. The prompt does not use it to refuse Enter (a controller's terminal
    sends the line, and the error comes back with its caret); :func:`error_toolbar`
    shows its message while the line is typed."""

    def __init__(self, session: TeachSession) -> None:
        self.session = session

    def validate(self, document: Document) -> None:
        problem = self.session.diagnose(document.text)
        if problem is None:
            return
        _, diag = problem
        column = diag.span.column if diag.span is not None else 1
        raise ValidationError(
            cursor_position=min(column - 1, len(document.text)),
            message=f"column {column}: {diag.severity}: {diag.message}",
        )


def error_message(session: TeachSession, text: str) -> str:
    """The toolbar line: the first error of the line being typed, or nothing."""
    try:
        RRLValidator(session).validate(Document(text))
    except ValidationError as error:
        return error.message
    return ""


def make_prompt(
    session: TeachSession, *, input: Input | None = None, output: PTOutput | None = None, history: History | None = None
) -> PromptSession[str]:
    prompt: PromptSession[str]

    def toolbar() -> str:
        text = prompt.default_buffer.text
        return error_message(session, text) if text.strip() else ""

    prompt = PromptSession(
        PROMPT,
        lexer=RRLLexer(session),
        completer=RRLCompleter(session),
        complete_while_typing=True,
        history=history if history is not None else FileHistory(str(history_path())),
        bottom_toolbar=toolbar,
        style=STYLE,
        input=input,
        output=output,
    )
    return prompt


def run_terminal(
    program: str | None,
    cell: str | None,
    *,
    input: Input | None = None,
    output: PTOutput | None = None,
    history: History | None = None,
    write: Callable[[str], None] | None = None,
    progress: Callable[[str], None] | None = None,
    session: TeachSession | None = None,
) -> int:
    """The interactive loop: prompt, execute, print; until EXIT or Ctrl-D (with the
    question about unsaved work). ``write`` receives the output (default stdout);
    ``progress`` the progress lines of a running motion (default: one status line
    overwritten in place)."""
    show = write if write is not None else (lambda text: print(text, flush=True))
    asked = PromptSession[str](input=input, output=output, history=InMemoryHistory())
    status = {"shown": False}

    def ask(question: str, default: bool) -> bool | None:
        hint = "[Y/n]" if default else "[y/N]"
        while True:
            try:
                answer = asked.prompt(f"{question} {hint} ").strip().lower()
            except KeyboardInterrupt:
                return False
            except EOFError:  # the input ended: nobody can answer (the session must not wait for one)
                return None
            if not answer:
                return default
            if answer in ("y", "yes", "n", "no"):
                return answer.startswith("y")

    def transient(line: str) -> None:
        sys.stdout.write("\r\x1b[K" + line)
        sys.stdout.flush()
        status["shown"] = True

    if session is None:
        session = TeachSession(program, cell, ask=ask, progress=progress or transient)
    else:
        session.ask = session.ask or ask
        session.progress = progress or session.progress or transient
    prompt = make_prompt(session, input=input, output=output, history=history)
    banner = session.start()
    if banner:
        show(banner)
    while not session.finished:
        try:
            try:
                line = prompt.prompt()
            except EOFError:  # Ctrl-D: quit, asking about unsaved work
                text = session.end_of_input()
                if text:
                    show(text)
                continue
            text = session.execute(line)
            if status["shown"]:
                sys.stdout.write("\r\x1b[K")
                sys.stdout.flush()
                status["shown"] = False
            if text:
                show(text)
        except KeyboardInterrupt:  # Ctrl-C at the prompt, or just after a command: drop the line
            continue
    return EXIT_OK
