"""The teach session engine: one virtual RIKO 106, a program buffer, taught locations.

:class:`TeachSession` has no terminal code. ``execute(line)`` runs one line typed at the
monitor and returns its output text; both front ends (the prompt-toolkit terminal and
the line-by-line reader for piped input) only pass lines in and print what comes back.
It drives the same :class:`~rrl.sim.controller.Controller` and
:class:`~rrl.sim.interpreter.Interpreter` as ``rrl run``.

A line is one of (docs/repl.md):

- a monitor command (``LIST``, ``RUN``, ``JOG``, ... in :mod:`rrl.repl.commands`),
- ``<n> <statement>`` / ``<n>``: store / delete program line n,
- an RRL statement: executed at once on the controller.

Nothing raises out of :meth:`TeachSession.execute`: errors and faults become text with
the caret under the place, as ``rrl check`` and ``rrl run`` print them.
"""

from __future__ import annotations

import dataclasses
import difflib
import itertools
import math
import re
import unicodedata
from collections.abc import Callable
from contextlib import AbstractContextManager
from pathlib import Path

import numpy as np

from rrl.cell import Cell, cell_for_program
from rrl.errors import (
    Diagnostic,
    RobotFault,
    RRLError,
    Source,
    SourceError,
    Span,
    UsageError,
    render,
    render_diagnostic,
)
from rrl.lang import ast, parse, parse_line, read_source
from rrl.lang.parser import STATEMENT_KEYWORDS
from rrl.repl.journal import (
    Journal,
    cell_path_beside,
    finish_interrupted_save,
    intent_path,
    journal_path,
    read_journal_safely,
    remove_leftovers,
    rescue_path,
)
from rrl.robot.pose import matrix_to_pose, pose_to_matrix
from rrl.sim import motions
from rrl.sim.controller import Controller, StopRequested
from rrl.sim.interpreter import Interpreter, after_first
from rrl.sim.run import STOP_HOLD_S, RunResult, ctrl_c_requests_stop, resume

MAX_LINE = 99999  # program line numbers are 1 .. MAX_LINE
PROGRESS_EVERY_S = 1.0  # a motion reports its pose every second of robot time
INPUT_NAME = "<input>"  # source name of a line typed without a number
BUFFER_NAME = "<buffer>"  # source name of the program buffer before it has a file

# Statements that move the robot: refused while a fault is active (JOG is not).
MOTIONS = (ast.Move, ast.Appro, ast.Depart, ast.Home, ast.Calibrate, ast.Ftrack)
# Errors of the statement itself, raised before anything moves: no controlled stop.
PROGRAM_ERRORS = frozenset({"E_PROGRAM", "E_NO_FSEL"})

# (question, default when Enter is pressed) -> answer; None when the input ended
# before an answer came (a closed terminal, Ctrl-D at the question)
Ask = Callable[[str, bool], bool | None]

BLANKS = " \t"  # what separates words of a line, as in a program file
DIGITS = "0123456789"  # line numbers are ASCII digits ('²' and '١' are not)

# Words of VAL / V+ monitors a RIKO user may type, and what this monitor offers instead.
OTHER_MONITORS = {
    "EDIT": "type program lines as '<n> statement' (and '<n>' deletes line n); LIST shows them",
    "TYPE": "LIST lists the program",
    "LISTP": "LIST lists the program",
    "CONT": "PROCEED goes on with a stopped program (after a breakpoint, STEP or Ctrl-C); RUN starts it again",
    "RETRY": "PROCEED runs a statement stopped by Ctrl-C again from its beginning, and goes on",
    "SSTEP": "STEP runs the next program line",
    "XSTEP": "STEP runs the next program line",
    "BPT": "BREAK n sets a breakpoint on line n, UNBREAK n removes it",
    "EXECUTE": "RUN runs the program",
    "EXEC": "RUN runs the program",
    "DO": "type the statement itself: a line without a number runs at once",
    "TEACH": "HERE p records the present pose as location p",
    "STORE": "SAVE FILE.rrl writes the program and its cell",
    "DIRECTORY": "LISTL lists the locations; the shell lists files",
    "DIR": "LISTL lists the locations; the shell lists files",
    "STATUS": "WHERE shows the robot's state",
    "ABORT": "Ctrl-C stops a running motion or program",
    "QUIT": "EXIT quits",
    "BYE": "EXIT quits",
    # how other robot languages end a loop (RAPID, BASIC)
    "ENDFOR": "a FOR loop ends with END FOR, two words",
    "ENDWHILE": "a WHILE loop ends with END WHILE, two words",
    "NEXT": "a FOR loop ends with END FOR",
    "WEND": "a WHILE loop ends with END WHILE",
}


@dataclasses.dataclass(frozen=True)
class StoppedRun:
    """A program RUN or STEP started and that stopped between two lines (a breakpoint,
    a STEP, Ctrl-C): PROCEED and STEP go on with it (docs/repl.md, "Debugging")."""

    program: ast.Program
    source: Source


class CommandError(RRLError):
    """A monitor command or program line that cannot be done, at ``column`` (1-based)
    of the typed line."""

    def __init__(self, message: str, column: int = 1, width: int = 1, hint: str | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.column = max(column, 1)
        self.width = max(width, 1)
        self.hint = hint

    def diagnostic(self) -> Diagnostic:
        return Diagnostic("error", self.message, Span.point(1, self.column, self.width), hint=self.hint)


def shorten(text: str, limit: int = 20) -> str:
    """A piece of the user's line quoted in a message, cut to ``limit`` characters."""
    return text if len(text) <= limit else text[: limit - 3] + "..."


def odd_character(text: str) -> None:
    """CommandError at the first character a program line cannot hold: a control
    character, or a blank that is not a space or a tab (a no-break space pasted from a
    document). Comments may hold anything printable."""
    body = text.lstrip(BLANKS + DIGITS)
    if body.lstrip(BLANKS).startswith("*"):
        return
    for i, ch in enumerate(text):
        if ch in BLANKS:
            continue
        category = unicodedata.category(ch)
        if category == "Cs":  # a byte of the input that is not UTF-8 (kept as a surrogate)
            raise CommandError(
                f"byte 0x{ord(ch) - 0xDC00:02X} is not UTF-8 text: type the line in UTF-8 (or plain ASCII)", i + 1
            )
        if category[0] == "C" or category[0] == "Z":
            name = unicodedata.name(ch, "")
            shown = f"U+{ord(ch):04X} ({name.lower()})" if name else f"U+{ord(ch):04X}"
            what = "a blank that is not a space" if category[0] == "Z" else "a control character"
            raise CommandError(
                f"{shown} is {what}: a line holds printable characters, words separated by spaces or tabs",
                i + 1,
                hint="retype the line, or replace it with a space",
            )


def unknown_word(text: str, start: int, *, numbered: bool) -> None:
    """CommandError when the statement at ``start`` (0-based) begins with a word that is
    no statement and no monitor command and is not a variable being assigned: the
    message names the nearest statements and (at the prompt) commands apart, and the
    command of this monitor for a word of another robot monitor (VAL's EDIT, STEP)."""
    COMMANDS = monitor().names
    m = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)[ \t]*(=?)").match(text, start)
    if m is None or m.group(2):
        return
    word = m.group(1).upper()
    if word in STATEMENT_KEYWORDS or (word in COMMANDS and not numbered):
        return
    column, width = start + 1, len(m.group(1))
    if word in COMMANDS:  # a command after a line number
        raise CommandError(
            f"{word} is a monitor command: a program line holds a statement",
            column,
            width,
            hint=f"type {word} without a line number",
        )
    hint = OTHER_MONITORS.get(word)
    if hint is None:
        near_statements = difflib.get_close_matches(word, STATEMENT_KEYWORDS, n=2, cutoff=0.75)
        near_commands = [] if numbered else difflib.get_close_matches(word, list(COMMANDS), n=2, cutoff=0.75)
        parts = []
        if near_statements:
            parts.append(f"the statement{'s' if len(near_statements) > 1 else ''} {' or '.join(near_statements)}")
        if near_commands:
            parts.append(f"the monitor command{'s' if len(near_commands) > 1 else ''} {' or '.join(near_commands)}")
        hint = f"did you mean {' or '.join(parts)}?" if parts else "HELP lists the statements and the monitor commands"
    what = "a statement" if numbered else "a statement or a monitor command"
    raise CommandError(f"'{shorten(m.group(1))}' is not {what}", column, width, hint=hint)


def fmt(value: float, digits: int = 2) -> str:
    """A fixed-format number without a negative zero."""
    return f"{round(float(value), digits) + 0.0:.{digits}f}"


def pose_numbers(values: np.ndarray | tuple[float, ...], digits: int = 2) -> str:
    return " ".join(fmt(v, digits) for v in values)


def exact_number(value: float) -> str:
    """A number as a program or cell file stores it: up to 6 decimals, no trailing zeros."""
    text = f"{round(float(value), 6) + 0.0:.6f}".rstrip("0").rstrip(".")
    return "0" if text in ("", "-0") else text


def exact_pose(values: np.ndarray | tuple[float, ...]) -> str:
    return " ".join(exact_number(v) for v in values)


class Output:
    """Lines of one command's output."""

    def __init__(self) -> None:
        self.lines: list[str] = []

    def add(self, text: str) -> None:
        if text:
            self.lines.append(text)

    def text(self) -> str:
        return "\n".join(self.lines)


@dataclasses.dataclass(frozen=True)
class Monitor:
    """The monitor commands a session dispatches command lines to. The table lives in
    :mod:`rrl.repl.commands`, which imports this module and registers it
    (:func:`register_monitor`); this module never imports it: one way."""

    names: frozenset[str]  # the command words, upper case
    parse: Callable[[str], object]  # check a command line without doing it: CommandError if bad
    run: Callable[[TeachSession, str, Output], None]  # do it


_MONITOR: list[Monitor] = []


def register_monitor(table: Monitor) -> None:
    """Make ``table`` the monitor commands of every session (rrl.repl.commands does, and
    the package rrl.repl imports it, so a session always has them)."""
    _MONITOR[:] = [table]


def monitor() -> Monitor:
    """The registered monitor commands."""
    if not _MONITOR:  # rrl.repl imports rrl.repl.commands: only a broken install gets here
        raise RuntimeError("rrl.repl.commands is not loaded: import rrl.repl")
    return _MONITOR[0]


def location_sort_key(name: str) -> tuple[int, int, str]:
    return (0, int(name), "") if name.isdigit() else (1, 0, name)


LABEL = re.compile(r"[ \t]*([0-9]+)(?=[ \t]|$)")
NUMBERING_STEPS = (10, 5, 2, 1)  # LOAD numbers lines 10, 20, ... or, for a long file, closer


def number_lines(source: Source, program: ast.Program) -> tuple[dict[int, str], int]:
    """The program buffer of a file: (line number -> statement text, numbering step;
    0 when the file's own labels are kept).

    When every non-blank line starts with a label and the labels increase (1 to
    MAX_LINE), the labels are the line numbers. Otherwise the lines are numbered 10,
    20, ... (5, 2 or 1 apart for files of more than 9 999 lines: the widest step that
    fits) and the targets of GOTO and IF ... THEN GOTO follow their lines. Blank
    lines are dropped; a lone label becomes the comment ``*`` (it labels the next
    statement, as before).
    """
    rows: list[tuple[int, int | None, str]] = []  # (physical line, label, text)
    for i, text in enumerate(source.lines, 1):
        if not text.strip():
            continue
        m = LABEL.match(text)
        rows.append((i, int(m.group(1)) if m else None, text))
    labelled = [(label, text) for _, label, text in rows if label is not None]
    keep = (
        len(labelled) == len(rows)
        and all(1 <= label <= MAX_LINE for label, _ in labelled)
        and all(a < b for (a, _), (b, _) in itertools.pairwise(labelled))
    )
    if keep:
        return {label: _strip_label(text) for label, text in labelled}, 0
    if len(rows) > MAX_LINE:
        raise UsageError(
            f"{source.name}: {len(rows)} lines; a program in the teach session has at most "
            f"{MAX_LINE} (its line numbers are 1 to {MAX_LINE}): rrl run runs it"
        )
    # The widest step that fits leaves room to insert lines between two (VAL's 10, 20, ...).
    step = next(k for k in NUMBERING_STEPS if len(rows) * k <= MAX_LINE)
    number_of_line = {i: (k + 1) * step for k, (i, _, _) in enumerate(rows)}
    number_of_label = {label: number_of_line[i] for i, label, _ in rows if label is not None}
    jumps = {
        line.statement.span.line: line.statement
        for line in program.lines
        if isinstance(line.statement, (ast.Goto, ast.IfGoto, ast.Gosub))
    }
    buffer: dict[int, str] = {}
    for i, label, text in rows:
        jump = jumps.get(i)
        if jump is not None and jump.label in number_of_label:
            s = jump.label_span
            text = text[: s.column - 1] + str(number_of_label[jump.label]) + text[s.end_column - 1 :]
        buffer[number_of_line[i]] = _strip_label(text) if label is not None else text.strip()
    return buffer, step


def _strip_label(text: str) -> str:
    m = LABEL.match(text)
    rest = text[m.end() :].strip() if m else text.strip()
    return rest or "*"


def _both(
    first: Callable[[Controller], None] | None, second: Callable[[Controller], None] | None
) -> Callable[[Controller], None] | None:
    """One tick callback calling ``first`` then ``second`` (None for neither)."""
    if first is None or second is None:
        return first or second

    def both(c: Controller) -> None:
        first(c)
        second(c)

    return both


class TeachSession:
    """One teach session: the virtual controller, the program buffer and what was taught.

    ``program``: a program file to load at :meth:`start` (it need not exist yet: then it
    is the name a later ``SAVE`` writes). ``cell``: the cell file (``--cell``); without
    it the cell is the program's (``P.cell.toml`` beside it) or the built-in one.
    ``ask``: how to ask the user a yes/no question (the terminal); None when input is
    not a terminal: every question then gets its documented default answer, and the
    output says so. ``progress``: where progress lines of a running motion go as they
    happen; None puts them into the command's output.
    """

    def __init__(
        self,
        program: str | Path | None = None,
        cell: str | Path | None = None,
        *,
        ask: Ask | None = None,
        progress: Callable[[str], None] | None = None,
    ) -> None:
        self.cell_option = Path(cell) if cell is not None else None
        self.start_program = Path(program) if program is not None else None
        self.cell: Cell = cell_for_program(self.start_program, self.cell_option)
        self.controller = Controller(self.cell)
        self.interpreter = Interpreter(self.controller)
        self.ask = ask
        self.progress = progress
        # A live view (rrl.view.live): called after every 10 ms step of JOG, MOVE and RUN.
        self.on_tick: Callable[[Controller], None] | None = None
        self.buffer: dict[int, str] = {}  # line number -> statement text (without the number)
        self.path: Path | None = None  # the program file LOAD read or SAVE wrote
        self.program_dirty = False
        self.taught: dict[str, np.ndarray] = {}  # locations taught at the prompt (4x4, m)
        self.taught_tools: dict[int, np.ndarray] = {}  # tools typed with TCP (4x4, m)
        self.unsaved: list[str] = []  # what was taught since the last SAVE ("P1", "tool 1")
        self.origins: dict[str, str] = {name: "cell" for name in self.cell.locations}
        self.fault: RobotFault | None = None  # active fault: motions refused until RESET
        self.breakpoints: set[int] = set()  # program line numbers RUN and PROCEED stop before
        self.stopped: StoppedRun | None = None  # the program that stopped between two lines
        self.run_ended = "no program has been started"  # why nothing is stopped (PROCEED says it)
        self.finished = False
        self._started = False

    # ------------------------------------------------------------ public

    def start(self) -> str:
        """Load the program given at construction and offer the journal; the banner.
        Never raises: a defect of rrl while starting is said, and the session starts."""
        if self._started:
            return ""
        self._started = True
        out = Output()
        try:
            self._start(out)
        except Exception as error:  # the session starts all the same: nothing is lost yet
            out.add(
                f"rrl: a defect of rrl stopped the start-up ({type(error).__name__}: "
                f"{shorten(str(error), 200)}); please report it. The session starts without it"
            )
        return out.text()

    def _start(self, out: Output) -> None:
        out.add(f"rrl teach session: virtual RIKO 106, cell {self.cell.source}. HELP lists the commands.")
        if self.start_program is not None:
            out.add(finish_interrupted_save(self.start_program) or "")
            # While a note of an unfinished save is there, its temporary files are the
            # new pair: they are kept for the user (the message above names the note).
            unfinished = intent_path(self.start_program).exists()
            for path in (
                []
                if unfinished
                else remove_leftovers(
                    self.start_program, cell_path_beside(self.start_program), intent_path(self.start_program)
                )
            ):
                out.add(f"removed {path}: left by a save that was killed before it ended")
            try:
                self.load(self.start_program, out, missing_ok=True)
            except RRLError as error:
                out.add(render(error))
                out.add("starting with an empty program")
        rescued = rescue_path(self.start_program)
        if rescued.is_file():
            out.add(f"{rescued} holds a program rescued from an earlier session: LOAD {rescued} brings it back")
        self._offer_journal(out)

    def execute(self, line: str) -> str:
        """Run one line typed at the monitor; its output text. Never raises."""
        out = Output()
        text = line.rstrip("\r\n")
        try:
            with self._ctrl_c_stops_robot():
                self._dispatch(text, out)
        except CommandError as error:
            out.add(render_diagnostic(error.diagnostic(), Source(INPUT_NAME, text)))
        except RRLError as error:
            out.add(render(error))
        except KeyboardInterrupt:
            out.add("interrupted")
        except Exception as error:  # the loop never dies, and the program is not lost
            out.add(
                f"rrl: a defect of rrl stopped this command ({type(error).__name__}: {shorten(str(error), 200)}); "
                "please report it with the line typed"
            )
            out.add(self.rescue("the session goes on with the program and the locations as they were"))
        return out.text()

    def end_of_input(self) -> str:
        """Input ended (Ctrl-D, end of a piped file): quit, asking about unsaved work."""
        out = Output()
        try:
            self.quit(out)
        except Exception as error:  # quitting must not lose the program either
            out.add(
                f"rrl: a defect of rrl stopped the quit ({type(error).__name__}); " + self.rescue("the session ends")
            )
            self.finished = True
        return out.text()

    def diagnose(self, text: str) -> tuple[Source, Diagnostic] | None:
        """The first error of a typed line without running it (for the validator of the
        terminal); None when the line is acceptable."""
        try:
            kind = self.classify(text)
            if kind == "command":
                monitor().parse(text)
            elif kind == "numbered":
                self._parse_numbered(text)
            elif kind == "statement":
                odd_character(text)
                unknown_word(text, len(text) - len(text.lstrip(BLANKS)), numbered=False)
                parse_line(text, 1, INPUT_NAME)
        except CommandError as error:
            return Source(INPUT_NAME, text), error.diagnostic()
        except SourceError as error:
            errors = [d for d in error.diagnostics() if d.severity == "error"]
            if errors and error.source is not None:
                return error.source, errors[0]
        except Exception:  # the validator must never end the session; execute() reports it
            return None
        return None

    @staticmethod
    def classify(text: str) -> str:
        """ "empty", "numbered" (starts with a line number), "command" or "statement"."""
        if not text.strip():
            return "empty"
        stripped = text.strip(BLANKS)
        if stripped[0] in DIGITS:
            return "numbered"
        first = stripped.split(None, 1)[0] if stripped.split() else ""
        if first.upper() in monitor().names:
            return "command"
        return "statement"

    # ------------------------------------------------------------ state questions

    @property
    def dirty(self) -> bool:
        return self.program_dirty or bool(self.unsaved)

    def unsaved_description(self) -> str:
        parts = []
        if self.program_dirty:
            parts.append("the program")
        names = list(dict.fromkeys(self.unsaved))
        locations = [n for n in names if not n.startswith("tool ")]
        tools = [n[5:] for n in names if n.startswith("tool ")]
        if locations:
            parts.append(
                f"{len(locations)} taught location{'s' if len(locations) != 1 else ''} ({' '.join(locations)})"
            )
        if tools:
            parts.append(f"tool{'s' if len(tools) != 1 else ''} {' '.join(tools)}")
        return " and ".join(parts)

    def confirm(self, question: str, out: Output, *, default: bool, batch_answer: bool) -> bool:
        """Ask a yes/no question. Interactively Enter gives ``default``, and an input that
        ends before the answer gives no (nothing is thrown away on a closed terminal);
        without a terminal the answer is ``batch_answer``. The output says which."""
        answer = self.ask(question, default) if self.ask is not None else None
        if answer is not None:
            return answer
        given = batch_answer if self.ask is None else False
        out.add(self._unanswered(question, given))
        return given

    def _unanswered(self, question: str, given: bool) -> str:
        """The line saying which answer a question nobody answered was given."""
        why = "input is not a terminal" if self.ask is None else "the input ended"
        return f"{question} -> {'yes' if given else 'no'} ({why})"

    def journal(self) -> Journal:
        return Journal(journal_path(self.path if self.path is not None else self.start_program))

    def rescue(self, why: str) -> str:
        """Write the program buffer to the rescue file; the sentence saying where (or
        why it could not be written)."""
        target = rescue_path(self.path if self.path is not None else self.start_program)
        if not self.buffer:
            return why
        from rrl.files import atomic_write

        try:
            atomic_write(target, self.program_text())  # as SAVE writes it: LOAD keeps the numbers
        except RRLError as error:
            return f"{why}; the copy of the program could not be written: {error}"
        return f"{why}; a copy of the program is in {target} (LOAD {target} brings it back)"

    def source_name(self) -> str:
        return str(self.path) if self.path is not None else BUFFER_NAME

    def quit(self, out: Output) -> None:
        """EXIT / end of input: quit, asking before unsaved work is thrown away."""
        if self.dirty:
            what = self.unsaved_description()
            # Nobody answering quits too (a closed terminal must not keep the session
            # waiting); the program is then kept in the rescue copy.
            question = f"not saved: {what}. Quit without saving?"
            answer = self.ask(question, False) if self.ask is not None else None
            if answer is None:
                out.add(self._unanswered(question, True))
            elif not answer:
                return
            if self.program_dirty and self.buffer and answer is None:  # nobody answered: keep it
                out.add(self.rescue("the program is not saved"))
            if self.unsaved:
                out.add(
                    f"the taught locations stay in the journal {self.journal().path}: the next rrl repl offers them"
                )
        self.finished = True

    # ------------------------------------------------------------ changes of state (the commands')

    def new_program(self) -> None:
        """NEW: an empty buffer with no file name; taught locations stay."""
        self.end_stopped_run("NEW cleared the program")
        self.breakpoints.clear()
        self.buffer = {}
        self.path = None
        self.program_dirty = False

    def saved_as(self, target: Path) -> None:
        """SAVE wrote the buffer to ``target`` and every location and tool to its cell:
        nothing is unsaved, and ``target`` is the program's name from now on."""
        self.path = target
        self.program_dirty = False
        self.unsaved.clear()

    def adopt_cell(self, cell: Cell) -> None:
        """The same cell, read back from the file SAVE wrote: its new name, nothing else."""
        self.cell = cell
        self.controller.adopt_cell(cell)

    def clear_fault(self, out: Output | None = None) -> RobotFault | None:
        """RESET: the active fault is cleared (motions are allowed again); it, or None.
        A stopped program ends too (nothing to PROCEED; said in ``out``)."""
        self.end_stopped_run("RESET ended the stopped program", out)
        fault, self.fault = self.fault, None
        return fault

    def load(self, path: Path, out: Output, *, missing_ok: bool = False) -> None:
        """LOAD: the program at ``path`` into the buffer, and its cell (unless --cell);
        ``missing_ok``: a file that does not exist yet is the name SAVE writes."""
        if missing_ok and not path.exists():
            self.path = path
            out.add(f"new program {path}")
            return
        source = read_source(path)
        program = parse(source)  # a file with syntax errors is not loaded
        buffer, renumbered = number_lines(source, program)
        cell = cell_for_program(path, self.cell_option)
        self.end_stopped_run("LOAD replaced the program", out)
        self.breakpoints.clear()
        self.buffer = buffer
        self.path = path
        self.program_dirty = False
        if cell.source != self.cell.source:
            self.switch_cell(cell)
            out.add(f"cell {cell.source}")
        how = ""
        if renumbered:
            first = ", ".join(str(renumbered * k) for k in (1, 2, 3))
            how = f", numbered {first}, ... (GOTO targets follow)"
            if renumbered == 1:
                how += "; no room to insert lines between them"
        out.add(f"loaded {path}: {len(buffer)} line{'s' if len(buffer) != 1 else ''}{how}")

    def switch_cell(self, cell: Cell) -> None:
        """Another cell: a controller in it holding the current joint angles; its locations
        are the cell's and those taught in the session."""
        self.restart(cell)
        c = self.controller
        locations = {name: pose_to_matrix(pose) for name, pose in cell.locations.items()}
        c.set_locations(locations | {name: pose.copy() for name, pose in self.taught.items()})
        old = self.origins
        self.origins = {name: "cell" for name in cell.locations}
        self.origins.update({name: old.get(name, "HERE") for name in self.taught})

    # ------------------------------------------------------------ dispatch

    def _dispatch(self, text: str, out: Output) -> None:
        kind = self.classify(text)
        if kind == "empty":
            return
        if kind == "command":
            monitor().run(self, text, out)
        elif kind == "numbered":
            self._edit_line(text, out)
        else:
            self._immediate(text, out)

    # ------------------------------------------------------------ program lines

    def _parse_numbered(self, text: str) -> tuple[int, str | None]:
        """``<n> <statement>`` -> (n, statement text), ``<n>`` -> (n, None); the
        statement is checked for syntax errors (SourceError, as rrl check reports them)."""
        m = re.match(r"[ \t]*([0-9]+)", text)
        if m is None:  # classify() sends only lines starting with an ASCII digit here
            raise CommandError("a program line starts with its line number: <n> statement")
        digits = m.group(1)
        column = m.start(1) + 1
        rest = text[m.end() :]
        if rest and rest[0] not in BLANKS:
            odd_character(text)
            raise CommandError("put a blank between the line number and the statement", m.end() + 1)
        # Compared as text first: int() of thousands of digits is refused by Python.
        if len(digits.lstrip("0")) > len(str(MAX_LINE)) or not 1 <= int(digits) <= MAX_LINE:
            raise CommandError(f"line numbers are 1 to {MAX_LINE}, got {shorten(digits)}", column, len(digits))
        number = int(digits)
        statement = rest.strip(BLANKS)
        if not statement:
            return number, None
        odd_character(text)
        if statement[0] in DIGITS:
            at = len(text) - len(rest.lstrip(BLANKS)) + 1
            raise CommandError(
                "one line number per line: a statement does not start with a number",
                at,
                hint="the leading number is the line number; GOTO goes to it",
            )
        unknown_word(text, len(text) - len(rest.lstrip(BLANKS)), numbered=True)
        parse_line(text, number, BUFFER_NAME)  # SourceError shows <buffer>:n:col
        return number, statement

    def _edit_line(self, text: str, out: Output) -> None:
        number, statement = self._parse_numbered(text)
        if statement is None:
            if self.buffer.pop(number, None) is None:
                out.add(f"no line {number} to delete")
            else:
                self.program_dirty = True
                out.add(f"deleted line {number}")
                self._program_changed(number, out)
            return
        self.buffer[number] = statement
        self.program_dirty = True
        self._program_changed(number, out)

    def _program_changed(self, number: int, out: Output) -> None:
        """Line ``number`` was stored or deleted: a stopped run cannot go on in a changed
        program, and a breakpoint follows its line (gone with it, or with its statement)."""
        self.end_stopped_run("the program was changed", out)
        problem = self.breakpoint_problem(number) if number in self.breakpoints else None
        if problem is not None:
            gone = number not in self.buffer
            out.add(f"breakpoint at {number} removed{' with its line' if gone else ': ' + problem}")
            self.breakpoints.discard(number)

    def buffer_source(self) -> Source:
        """The buffer as a program text in which physical line n is program line n,
        written ``n statement`` so the line numbers are its labels (GOTO goes to them)."""
        if not self.buffer:
            return Source(self.source_name(), "")
        last = max(self.buffer)
        rows = [""] * last
        for n, statement in self.buffer.items():
            rows[n - 1] = f"{n} {statement}"
        return Source(self.source_name(), "\n".join(rows) + "\n")

    def program_text(self) -> str:
        """The buffer as SAVE writes it: ``n statement`` with the numbers right-aligned."""
        if not self.buffer:
            return ""
        width = len(str(max(self.buffer)))
        return "".join(f"{n:>{width}} {self.buffer[n]}\n" for n in sorted(self.buffer))

    # ------------------------------------------------------------ immediate statements

    def _immediate(self, text: str, out: Output) -> None:
        odd_character(text)
        unknown_word(text, len(text) - len(text.lstrip(BLANKS)), numbered=False)
        parsed = parse_line(text, 1, INPUT_NAME)
        if parsed is None:  # a comment
            return
        statement = parsed.statement
        span = statement.span
        if isinstance(statement, (ast.Goto, ast.IfGoto, ast.Gosub, ast.Return, *ast.LOOP_HEADS, *ast.LOOP_ENDS)):
            raise CommandError(
                f"{ast.keyword(statement)} works only in a program: store it with a line number and RUN",
                span.column,
                span.end_column - span.column,
            )
        if isinstance(statement, MOTIONS):
            self.refuse_motion_while_faulted(span.column, span.end_column - span.column)
        source = Source(INPUT_NAME, text)
        c = self.controller
        moving = isinstance(statement, (*MOTIONS, ast.Delay, ast.WaitSignal))
        ftracks_before = [0]
        before = self._teach_state(statement)

        def action() -> None:
            # counted once the command has begun (it empties the list, unless a program is stopped)
            ftracks_before[0] = len(self.interpreter.ftracks)
            self.interpreter.execute(statement)

        done = self.run_on_robot(action, source, span, out, watch=isinstance(statement, MOTIONS))
        if not done:
            return
        c = self.controller
        match statement:
            case ast.Here() | ast.Point():
                name = statement.location.name
                self.record_location(name, "HERE" if isinstance(statement, ast.Here) else "POINT", before, span, out)
                out.add(f"{name} = {pose_numbers(matrix_to_pose(c.locations[name]))}")
            case ast.Tcp():
                self.record_tool(c.tool_number, c.tool, before, span, out)
                out.add(f"tool {c.tool_number} = {pose_numbers(matrix_to_pose(c.tool))}")
            case ast.Assign():
                out.add(f"{statement.name} = {self.interpreter.state.variables[statement.name]:g}")
            case ast.Calibrate():
                out.add("force sensor calibrated")
            case ast.Print() if self.interpreter.printed is not None:
                out.add(self.interpreter.printed)
        if isinstance(getattr(statement, "until", None), ast.UntilForce) and self.interpreter.until_text is not None:
            out.add(self.interpreter.until_text)  # how the guard ended, as the trace says it
        for summary in self.interpreter.ftracks[ftracks_before[0] :]:
            out.add(summary.text())
        if moving:
            out.add(self.reached_text())

    def reached_text(self) -> str:
        c = self.controller
        return f"at {pose_numbers(matrix_to_pose(c.T_act))} (mm, deg) after {c.time_s:.3f} s"

    def refuse_motion_while_faulted(self, column: int = 1, width: int = 1) -> None:
        if self.fault is not None:
            raise CommandError(
                f"the robot is stopped by fault {self.fault.code}: RESET clears it (JOG is allowed meanwhile)",
                column,
                width,
            )

    # ------------------------------------------------------------ running on the robot

    def begin_command(self) -> None:
        """Every command starts the robot clock at 0 (as ``rrl run`` does) with an empty
        log: times printed are times since the command started. While a program is
        stopped its clock, log and trace run on through the commands typed meanwhile
        (PROCEED goes on with them; docs/repl.md, "Debugging")."""
        c = self.controller
        if self.stopped is not None:
            c.cancel_stop()
            return
        c.new_command()
        self.interpreter.trace.clear()
        self.interpreter.ftracks.clear()

    def run_on_robot(
        self, action: Callable[[], object], source: Source, span: Span | None, out: Output, *, watch: bool
    ) -> bool:
        """Run ``action`` (which drives the controller); report a fault or a user stop.
        True when it ran to its end."""
        self.begin_command()
        c = self.controller
        progress = self._progress_watcher(out) if watch else None
        c.watch(_both(progress, self.on_tick))  # the progress lines, a live view: either, both or none
        try:
            action()
            return True
        except RobotFault as fault:
            self.robot_fault(fault if fault.source is not None else fault.located(source, span), out)
        except StopRequested:
            self.user_stop(out)
        finally:
            c.watch(None)
            c.cancel_stop()
        return False

    def run_program(self, program: ast.Program, source: Source, out: Output) -> RunResult | None:
        """RUN: a checked program on the session's robot, from where it stands, its trace
        into ``out`` as it happens (rrl.sim.run, as ``rrl run``), from its first line
        (a stopped run is ended) until a breakpoint's line or its end; the result at its
        end, else None (stopped before a breakpoint, by Ctrl-C, or a fault: said)."""
        self.end_stopped_run("RUN started it again")
        return self._go_on(StoppedRun(program, source), out, self._at_breakpoint, "break at", start=True)

    def step_program(self, program: ast.Program, source: Source, out: Output) -> RunResult | None:
        """STEP with nothing stopped: start ``program`` (checked) and run its first line."""
        return self._go_on(StoppedRun(program, source), out, after_first(lambda line: True), "next", start=True)

    def step(self, out: Output) -> RunResult | None:
        """STEP: the stopped program's next line (a motion to its end), then it stops
        again; the result if the program ended. CommandError when nothing is stopped."""
        return self._go_on(self._stopped_run(), out, after_first(lambda line: True), "next", start=False)

    def proceed(self, out: Output) -> RunResult | None:
        """PROCEED: the stopped program goes on with its next line (the breakpoint's, or
        the statement a Ctrl-C stopped, from its beginning) until the next breakpoint or
        its end; the result if it ended. CommandError when nothing is stopped."""
        return self._go_on(self._stopped_run(), out, after_first(self._at_breakpoint), "break at", start=False)

    def end_stopped_run(self, why: str, out: Output | None = None) -> None:
        """A stopped program ends (nothing to PROCEED): ``why``, a sentence, is said in
        ``out`` and to a later PROCEED; nothing happens when none is stopped."""
        if self.stopped is None:
            return
        self.stopped = None
        self.run_ended = why
        if out is not None:
            out.add(f"{why}: RUN starts it again")

    def set_breakpoint(self, number: int) -> None:
        """BREAK n: RUN and PROCEED stop before program line ``number``; CommandError
        (at column 1, the command's caller places it) when the line holds no statement."""
        problem = self.breakpoint_problem(number)
        if problem is not None:
            raise CommandError(f"no breakpoint at {number}: {problem}")
        self.breakpoints.add(number)

    def remove_breakpoints(self, number: int | None) -> list[int]:
        """UNBREAK n / UNBREAK: the breakpoint at ``number`` or, with None, all; the
        line numbers removed."""
        removed = sorted(self.breakpoints) if number is None else sorted(self.breakpoints & {number})
        self.breakpoints.difference_update(removed)
        return removed

    def breakpoint_problem(self, number: int) -> str | None:
        """Why line ``number`` cannot hold a breakpoint (no such line, or a comment); None
        when it can."""
        text = self.buffer.get(number)
        if text is None:
            return f"there is no line {number} in the program (LIST shows its lines)"
        try:
            parsed = parse_line(text, number, BUFFER_NAME)
        except SourceError:
            return None  # a statement with an error: RUN reports it
        if parsed is None:
            return f"line {number} is a comment: it holds no statement"
        return None

    def _stopped_run(self) -> StoppedRun:
        if self.stopped is None:
            raise CommandError(
                f"nothing to PROCEED: {self.run_ended}; RUN starts the program, STEP runs its first line"
            )
        return self.stopped

    def _at_breakpoint(self, line: ast.Line) -> bool:
        return line.line in self.breakpoints  # the buffer's physical line n is program line n

    def _go_on(
        self, run: StoppedRun, out: Output, should_stop: Callable[[ast.Line], bool], how: str, *, start: bool
    ) -> RunResult | None:
        """Run ``run``'s program (from its first line when ``start``, else from where it
        stopped) until ``should_stop`` before a line: it is then stopped (said: ``how``
        and the line it goes on with, the pose the robot holds), else it ended and its
        result is returned (a fault: said, None)."""
        results: list[RunResult] = []

        def action() -> None:
            if start:
                self.interpreter.start(run.program)
            self.stopped = run  # a Ctrl-C stop leaves it stopped, before the statement it interrupted
            result = resume(run.source, self.interpreter, should_stop)
            if result is None:
                return
            self.stopped = None
            if result.faults:  # the session's controlled stop: robot_fault
                self.run_ended = f"fault {result.faults[0].code} ended the program"
                raise result.faults[0]
            self.run_ended = "the program ran to its end"
            results.append(result)

        self.interpreter.on_trace = out.add
        try:
            done = self.run_on_robot(action, run.source, None, out, watch=False)
        except BaseException:  # a second Ctrl-C (KeyboardInterrupt), a defect: it cannot go on
            self.end_stopped_run("the program was interrupted")
            raise
        finally:
            self.interpreter.on_trace = None
        line = self.interpreter.next_line
        if self.stopped is not None and line is not None:
            if done:
                self._say_stopped(out, how, line)
            else:  # Ctrl-C: user_stop said where the robot holds
                out.add(f"PROCEED runs line {line.line} again from its beginning: {self.buffer.get(line.line, '')}")
        return results[0] if results else None

    def _say_stopped(self, out: Output, how: str, line: ast.Line) -> None:
        """Where a stopped program goes on (``line``), and where the robot holds."""
        number = line.line
        out.add(f"{how} {number}: {self.buffer.get(number, '')}")
        c = self.controller
        out.add(
            f"holding at {pose_numbers(matrix_to_pose(c.T_act))} (mm, deg) after {c.time_s:.3f} s: "
            "PROCEED goes on, STEP runs one line"
        )

    def _progress_watcher(self, out: Output) -> Callable[[Controller], None]:
        # the next whole second of the clock (it runs on while a program is stopped)
        next_report = [(math.floor(self.controller.time_s / PROGRESS_EVERY_S + 1e-9) + 1) * PROGRESS_EVERY_S]

        def watch(c: Controller) -> None:
            if c.time_s >= next_report[0] - 1e-9:
                next_report[0] += PROGRESS_EVERY_S
                line = f"  ... {c.time_s:7.3f} s  {pose_numbers(matrix_to_pose(c.T_act))}"
                if self.progress is not None:
                    self.progress(line)
                else:
                    out.add(line)

        return watch

    def robot_fault(self, fault: RobotFault, out: Output) -> None:
        """Print the fault; unless it is an error of the statement itself (nothing
        moved), the robot makes a controlled stop and the fault stays until RESET."""
        out.add(render(fault))
        if fault.code in PROGRAM_ERRORS:
            return
        old = self.controller
        self.end_stopped_run(f"fault {fault.code} ended the stopped program", out)
        self.restart(self.cell)
        self.fault = fault
        note = "; the force sensor needs CALIBRATE FS again" if old.calibrated else ""
        out.add(
            f"robot stopped at {pose_numbers(matrix_to_pose(self.controller.T_act))}: "
            f"RESET clears the fault (JOG is allowed meanwhile){note}"
        )

    def user_stop(self, out: Output) -> None:
        """Ctrl-C: the motion was stopped between two 10 ms steps; the robot holds."""
        c = self.controller
        stopped_at = c.time_s
        try:
            c.run(motions.Hold(STOP_HOLD_S))
        except StopRequested:
            pass
        except RobotFault as fault:
            self.robot_fault(fault, out)
            return
        out.add(
            f"stopped (Ctrl-C) after {stopped_at:.3f} s at {pose_numbers(matrix_to_pose(c.T_act))}: the robot holds"
        )

    def restart(self, cell: Cell) -> None:
        """A fresh controller in ``cell`` holding the present joint angles: the state of
        the robot after a controlled stop (:meth:`Controller.restarted`); the session's
        variables stay with the interpreter."""
        self.end_stopped_run("the controller was restarted")
        self.cell = cell
        self.controller = self.controller.restarted(cell)
        self.interpreter.c = self.controller

    # ------------------------------------------------------------ teaching

    def _teach_state(self, statement: ast.Statement) -> tuple[str, np.ndarray | None, str | None] | None:
        """What a HERE / POINT / TCP is about to replace (to put it back if the result
        cannot be taught): ("location", old pose or None, old origin) or ("tool", old
        tool, old tool number)."""
        c = self.controller
        if isinstance(statement, (ast.Here, ast.Point)):
            old = c.locations.get(statement.location.name)
            return ("location", None if old is None else old.copy(), self.origins.get(statement.location.name))
        if isinstance(statement, ast.Tcp):
            return ("tool", c.tool.copy(), str(c.tool_number))
        return None

    def _refuse_taught(self, what: str, values: np.ndarray, span: Span | None) -> None:
        """CommandError unless ``values`` (a pose, mm/deg) can be journalled and replayed."""
        if all(math.isfinite(v) for v in values) and all(abs(v) < 1e9 for v in values):
            return
        shown = pose_numbers(values)
        column, width = (span.column, span.end_column - span.column) if span is not None else (1, 1)
        raise CommandError(
            f"{what} not taught: its pose {shorten(shown, 80)} is not a pose the robot can have "
            "(not finite, or beyond 1e9 mm/deg): nothing is recorded",
            column,
            width,
        )

    def record_location(
        self, name: str, how: str, before: tuple | None = None, span: Span | None = None, out: Output | None = None
    ) -> None:
        """A location taught at the prompt: checked, remembered for SAVE and journalled.

        A pose that could not be replayed (not finite) is refused and the old value put
        back; replacing a location of the cell (or the journal) is said, with the old pose.
        """
        c = self.controller
        pose = c.locations[name].copy()
        values = matrix_to_pose(pose)
        old_pose, old_origin = (before[1], before[2]) if before is not None else (None, None)
        try:
            self._refuse_taught(f"location {name}", values, span)
        except CommandError:
            c.put_location(name, old_pose)
            raise
        self.taught[name] = pose
        self.origins[name] = how
        self.unsaved.append(name)
        if out is not None and old_pose is not None and old_origin in ("cell", "journal"):
            whose = "the cell's" if old_origin == "cell" else "the journal's"
            out.add(
                f"note: replaces {whose} location {name} (was {pose_numbers(matrix_to_pose(old_pose))}); "
                "a program that moves to it now goes to the new pose"
            )
        self._journal_entry(f"POINT {name} = {exact_pose(values)}", out)

    def record_tool(
        self,
        number: int,
        tool: np.ndarray,
        before: tuple | None = None,
        span: Span | None = None,
        out: Output | None = None,
    ) -> None:
        values = matrix_to_pose(tool)
        try:
            self._refuse_taught(f"tool {number}", values, span)
        except CommandError:
            if before is not None and before[1] is not None:
                self.controller.set_tool(int(before[2]), before[1])
            raise
        self.taught_tools[number] = tool.copy()
        self.unsaved.append(f"tool {number}")
        self._journal_entry(f"TCP {number} = {exact_pose(values)}", out)

    def _journal_entry(self, entry: str, out: Output | None) -> None:
        """Append ``entry`` to the journal; a journal that cannot be written is said, not fatal."""
        try:
            self.journal().append(entry)
        except RRLError as error:
            if out is not None:
                out.add(f"warning: not in the journal ({error}): SAVE keeps it")

    def _offer_journal(self, out: Output) -> None:
        journal = self.journal()
        entries, unreadable = read_journal_safely(journal)
        if unreadable is not None:
            out.add(f"the journal cannot be read: {unreadable}")
            return
        if not entries:
            return
        question = (
            f"{journal.path} holds {len(entries)} entr{'ies' if len(entries) != 1 else 'y'} taught in an "
            "earlier session. Restore them?"
        )
        if not self.confirm(question, out, default=False, batch_answer=False):
            out.add(f"{journal.path} kept; new entries are added to it, SAVE removes it")
            return
        restored: list[str] = []
        replaced: list[str] = []
        skipped = 0
        for number, entry in entries:
            source = Source(str(journal.path), "\n" * (number - 1) + entry)  # entry n on line n
            try:
                parsed = parse_line(entry, number, str(journal.path))
                if parsed is None:
                    continue
                stmt = parsed.statement
                if not isinstance(stmt, (ast.Point, ast.Tcp)):
                    raise CommandError("a journal holds POINT and TCP entries only", 1, len(entry))
                before = self._teach_state(stmt)
                self.begin_command()
                self.interpreter.execute(stmt)
                if isinstance(stmt, ast.Point):
                    name = stmt.location.name
                    pose = self.controller.locations[name]
                    try:
                        self._refuse_taught(f"location {name}", matrix_to_pose(pose), None)
                    except CommandError:
                        self.controller.put_location(name, before[1] if before is not None else None)
                        raise
                    if before is not None and before[1] is not None and before[2] == "cell":
                        replaced.append(f"{name} (was {pose_numbers(matrix_to_pose(before[1]))})")
                    self.taught[name] = pose.copy()
                    self.origins[name] = "journal"
                    self.unsaved.append(name)
                    restored.append(name)
                else:
                    self._refuse_taught(f"tool {stmt.tool}", matrix_to_pose(self.controller.tool), None)
                    self.taught_tools[stmt.tool] = self.controller.tool.copy()
                    self.unsaved.append(f"tool {stmt.tool}")
                    restored.append(f"tool {stmt.tool}")
            except CommandError as error:
                skipped += 1
                diag = dataclasses.replace(error.diagnostic(), span=Span.point(number, error.column, error.width))
                out.add(render_diagnostic(diag, source))
                out.add("  skipped")
            except RobotFault as fault:  # a value the interpreter refuses
                skipped += 1
                out.add(render(fault if fault.source is not None else fault.located(source, stmt.span)))
                out.add("  skipped")
            except RRLError as error:
                skipped += 1
                out.add(render(error) if error.source is not None else f"{journal.path}:{number}: {error}")
                out.add("  skipped")
            except Exception as error:  # a defect must not stop every later start
                skipped += 1
                out.add(f"{journal.path}:{number}: {shorten(entry, 60)}: not restored ({type(error).__name__})")
                out.add("  skipped")
        if restored:
            out.add(f"restored from {journal.path}: {' '.join(dict.fromkeys(restored))}")
        if replaced:
            out.add(
                f"note: the journal replaces the cell's location{'s' if len(replaced) > 1 else ''} "
                f"{', '.join(replaced)}"
            )
        if skipped:
            out.add(
                f"{skipped} journal entr{'ies' if skipped != 1 else 'y'} skipped; "
                f"{journal.path} stays as it is until SAVE"
            )

    # ------------------------------------------------------------ Ctrl-C

    def _ctrl_c_stops_robot(self) -> AbstractContextManager[None]:
        """While a command runs, Ctrl-C asks the controller for a controlled stop (it
        checks every 10 ms); a second Ctrl-C interrupts whatever is running."""
        return ctrl_c_requests_stop(lambda: self.controller)
