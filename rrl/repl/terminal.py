"""The prompt-toolkit front end of the teach session.

Highlighting (:class:`RRLLexer`), completion of statements, monitor commands, location
names and file names after LOAD/SAVE (:class:`RRLCompleter`), persistent history
(``~/.rrl_history`` or ``$RRL_HISTORY``) and a validator that refuses a bad line
before it is accepted, with the cursor on the error and the message of ``rrl check``
(:class:`RRLValidator`). All the work is done by :class:`~rrl.repl.session.TeachSession`;
this module only reads lines, asks questions and shows output.
"""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path
from typing import Callable, Iterable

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
from rrl.repl.commands import COMMANDS, JOG_AXES
from rrl.repl.session import TeachSession

PROMPT = "rrl> "

STATEMENTS = ("MAXSP", "SPEED", "TCP", "POINT", "HERE", "MOVE", "MOVES", "APPRO", "DEPART", "HOME",
              "CALIBRATE", "FSEL", "FTRACK", "DELAY", "SIGNAL", "WAIT", "GOTO", "IF", "END")
SUBKEYWORDS = ("TO", "FOR", "UNTIL", "SIG", "TIME", "FS", "THEN", "GOTO")
# Statements after whose keyword (and TO) a location name comes.
LOCATION_AFTER = {"MOVE", "MOVES", "APPRO", "HERE", "POINT"}

STYLE = Style.from_dict({
    "keyword": "bold ansiblue",
    "command": "bold ansimagenta",
    "number": "ansicyan",
    "comment": "italic ansigreen",
    "location": "ansiyellow",
    "linenumber": "ansibrightblack",
})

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
            return self.fragments(lines[i]) if i < len(lines) else []

        return get_line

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
                out.append(("class:comment", text[token.start():]))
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


class RRLCompleter(Completer):
    """Statements and commands first on a line; location names and the words of a
    statement after it; JOG axes; file names after LOAD and SAVE."""

    def __init__(self, session: TeachSession) -> None:
        self.session = session
        self.paths = PathCompleter(expanduser=True)

    def get_completions(self, document: Document, complete_event: CompleteEvent) -> Iterable[Completion]:
        before = document.text_before_cursor
        numbered = re.match(r"\s*\d+\s+", before)
        body = before[numbered.end():] if numbered else before
        file_command = re.match(r"\s*(LOAD|SAVE)\s+", body, re.IGNORECASE)
        if file_command and not numbered:
            rest = body[file_command.end():]
            yield from self.paths.get_completions(Document(rest, len(rest)), complete_event)
            return
        words = body.split()
        current = "" if not body or body[-1].isspace() else words[-1]
        previous = words[:-1] if current else words
        if not previous:
            candidates: Iterable[str] = STATEMENTS if numbered else STATEMENTS + tuple(COMMANDS)
        elif previous[0].upper() == "JOG" and not numbered:
            candidates = JOG_AXES if len(previous) == 1 else ()
        else:
            names = sorted(self.session.controller.locations)
            candidates = tuple(names) + SUBKEYWORDS if previous[0].upper() in LOCATION_AFTER else SUBKEYWORDS
        key = current.upper()
        for word in candidates:
            if word.upper().startswith(key) and word.upper() != key:
                yield Completion(word, start_position=-len(current))


class RRLValidator(Validator):
    """Refuses a line with an error before it is accepted: the cursor goes to the
    error's column, the message is that of ``rrl check``."""

    def __init__(self, session: TeachSession) -> None:
        self.session = session

    def validate(self, document: Document) -> None:
        problem = self.session.diagnose(document.text)
        if problem is None:
            return
        _, diag = problem
        column = diag.span.column if diag.span is not None else 1
        raise ValidationError(cursor_position=min(column - 1, len(document.text)),
                              message=f"column {column}: {diag.severity}: {diag.message}")


def make_prompt(session: TeachSession, *, input: Input | None = None, output: PTOutput | None = None,
                history: History | None = None) -> PromptSession[str]:
    return PromptSession(
        PROMPT,
        lexer=RRLLexer(session),
        completer=RRLCompleter(session),
        complete_while_typing=True,
        history=history if history is not None else FileHistory(str(history_path())),
        validator=RRLValidator(session),
        validate_while_typing=False,
        style=STYLE,
        input=input,
        output=output,
    )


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

    def ask(question: str, default: bool) -> bool:
        hint = "[Y/n]" if default else "[y/N]"
        while True:
            try:
                answer = asked.prompt(f"{question} {hint} ").strip().lower()
            except (EOFError, KeyboardInterrupt):
                return False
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
            line = prompt.prompt()
        except KeyboardInterrupt:  # Ctrl-C at the prompt: drop the line
            continue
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
    return EXIT_OK
