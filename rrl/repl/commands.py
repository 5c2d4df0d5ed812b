"""The monitor commands of the teach session (VAL / V+ tradition; docs/repl.md).

Each command is a :class:`MonitorCommand`: its usage and one-line summary (what HELP
prints), a ``parse`` that checks the arguments without doing anything (the terminal's
live check of a typed line uses it too) and a ``run`` that does the command on a
:class:`~rrl.repl.session.TeachSession`. Command words are whole words: like RRL's
keywords they are not abbreviated. Arguments that are wrong raise
:class:`~rrl.repl.session.CommandError` with the column of the culprit.
"""

from __future__ import annotations

import copy
import json
import math
import os
import re
import unicodedata
from collections.abc import Callable
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from rrl.cell import cell_toml, load_cell
from rrl.control.force import DIRECTIONS, direction_to_twist
from rrl.errors import RRLError, Source, Span, UsageError, render_diagnostic
from rrl.files import atomic_write, read_user_file, write_temporary
from rrl.lang import ast, check_in_cell, parse
from rrl.lang.values import number as value_text
from rrl.repl.journal import (
    cell_path_beside,
    finish_interrupted_save,
    intent_path,
    is_journal_or_rescue,
    remove_leftovers,
)
from rrl.repl.session import (
    MAX_LINE,
    CommandError,
    Monitor,
    Output,
    TeachSession,
    fmt,
    location_sort_key,
    register_monitor,
)
from rrl.robot.pose import MM, matrix_to_pose, move_in_tool
from rrl.sim import motions

#: The statement reference HELP prints, as package data of rrl: docs/language.md itself,
#: which rrl/data/language.md links to in the source tree (one text; setuptools copies the
#: file into the wheel and the sdist, so a plain ``pip install .`` has it).
HELP_TEXT = "data/language.md"
JOINT_AXES = tuple(f"J{i}" for i in range(1, 7))
JOG_AXES = tuple(d.upper() for d in DIRECTIONS) + JOINT_AXES


@dataclass(frozen=True)
class Word:
    text: str
    column: int  # 1-based

    @property
    def end(self) -> int:
        return self.column + len(self.text)


def words(text: str) -> list[Word]:
    return [Word(m.group(), m.start() + 1) for m in re.finditer(r"\S+", text)]


def _rest(text: str, after: Word) -> tuple[str, int]:
    """The text after a word, stripped, and its column."""
    tail = text[after.end - 1 :]
    stripped = tail.strip()
    return stripped, (after.end + len(tail) - len(tail.lstrip()) if stripped else len(text) + 1)


@dataclass(frozen=True)
class MonitorCommand:
    name: str
    usage: str
    summary: str
    parse: Callable[[str, list[Word]], Any]
    run: Callable[[TeachSession, Any, Output], None]


# ------------------------------------------------------------------ argument parsers


def _no_arguments(text: str, ws: list[Word]) -> None:
    if len(ws) > 1:
        extra = ws[1]
        raise CommandError(f"{ws[0].text.upper()} takes no arguments", extra.column, len(text) - extra.column + 1)


def _line_number(word: Word) -> int:
    # ASCII digits only ('²'.isdigit() is true), compared as text before int(): Python
    # refuses int() of more than 4300 digits.
    text = word.text
    if (
        re.fullmatch(r"[0-9]+", text) is None
        or len(text.lstrip("0")) > len(str(MAX_LINE))
        or not 1 <= int(text) <= MAX_LINE
    ):
        shown = text if len(text) <= 20 else text[:17] + "..."
        raise CommandError(f"a line number is 1 to {MAX_LINE}, got '{shown}'", word.column, len(word.text))
    return int(text)


def _parse_list(text: str, ws: list[Word]) -> tuple[int, int]:
    if len(ws) > 3:
        raise CommandError("LIST [from [to]]: at most two line numbers", ws[3].column, len(ws[3].text))
    first = _line_number(ws[1]) if len(ws) > 1 else 1
    last = _line_number(ws[2]) if len(ws) > 2 else MAX_LINE
    if last < first:
        raise CommandError(f"LIST {first} {last}: the last line is before the first", ws[2].column, len(ws[2].text))
    return first, last


def _file_name(name: str, column: int) -> Path:
    """The path a user typed, refused if it holds bytes that are not UTF-8 (they arrive
    as surrogates) or control characters: such a name can be neither shown nor typed."""
    for i, ch in enumerate(name):
        category = unicodedata.category(ch)
        if category == "Cs":
            raise CommandError(
                "the file name holds bytes that are not UTF-8 text: rename the file or use another name", column + i
            )
        if category[0] == "C":
            raise CommandError(f"the file name holds the control character U+{ord(ch):04X}", column + i)
    return Path(name)


def _parse_file(text: str, ws: list[Word]) -> Path:
    name, column = _rest(text, ws[0])
    if not name:
        raise CommandError(f"{ws[0].text.upper()} needs a file name: {ws[0].text.upper()} FILE.rrl", column)
    return _file_name(name, column)


def _parse_optional_file(text: str, ws: list[Word]) -> Path | None:
    name, column = _rest(text, ws[0])
    return _file_name(name, column) if name else None


def _parse_jog(text: str, ws: list[Word]) -> tuple[str, float, str]:
    if len(ws) < 2:
        raise CommandError(
            f"JOG needs an axis and a distance: JOG axis delta, axis one of {' '.join(JOG_AXES)}", len(text) + 1
        )
    axis = ws[1].text.upper()
    if axis not in JOG_AXES:
        raise CommandError(f"JOG axis '{ws[1].text}' is not one of {' '.join(JOG_AXES)}", ws[1].column, len(ws[1].text))
    if len(ws) < 3:
        raise CommandError(f"JOG {axis} needs a distance ({'mm' if axis in ('X', 'Y', 'Z') else 'deg'})", len(text) + 1)
    if len(ws) > 3:
        raise CommandError("JOG takes an axis and one distance", ws[3].column, len(ws[3].text))
    try:
        delta = float(ws[2].text)
    except ValueError:
        delta = math.nan
    if not math.isfinite(delta):
        raise CommandError(f"JOG distance must be a number, got '{ws[2].text}'", ws[2].column, len(ws[2].text))
    return axis, delta, text


def _parse_help(text: str, ws: list[Word]) -> tuple[str, int] | None:
    topic, column = _rest(text, ws[0])
    return (topic, column) if topic else None


# ------------------------------------------------------------------ program commands


def _list(session: TeachSession, span: tuple[int, int], out: Output) -> None:
    first, last = span
    numbers = [n for n in sorted(session.buffer) if first <= n <= last]
    if not session.buffer:
        out.add("the program is empty")
        return
    width = len(str(max(session.buffer)))
    for n in numbers:
        out.add(f"{n:>{width}} {session.buffer[n]}")


def _discard_confirmed(session: TeachSession, out: Output) -> bool:
    """NEW and LOAD throw the buffer away: asked first when it is not saved."""
    if not (session.program_dirty and session.buffer):
        return True
    return session.confirm("the program is not saved. Discard it?", out, default=False, batch_answer=True)


def _new(session: TeachSession, _: None, out: Output) -> None:
    if not _discard_confirmed(session, out):
        return
    session.new_program()
    out.add("new program")


def _run(session: TeachSession, _: None, out: Output) -> None:
    checked = _checked_program(session, out)
    if checked is None:
        return
    program, source = checked
    result = session.run_program(program, source, out)
    if result is not None:
        out.add(result.summary())


def _checked_program(session: TeachSession, out: Output) -> tuple[ast.Program, Source] | None:
    """The buffer as a program checked as ``rrl check`` checks it (its warnings and
    errors into ``out``), the inputs re-armed for a run; None when it has errors."""
    session.refuse_motion_while_faulted()
    if not session.buffer:
        raise CommandError("the program is empty: type numbered lines or LOAD a file")
    source = session.buffer_source()
    program = parse(source)
    # The session's locations: the cell's and those taught at the prompt.
    diagnostics = check_in_cell(
        program, session.cell, locations=session.controller.locations, start_tool=session.controller.program.tool_number
    )
    for diag in diagnostics:
        out.add(render_diagnostic(diag, source))
    if any(d.severity == "error" for d in diagnostics):
        out.add("not run: the program has errors")
        return None
    _rearm_inputs(session)
    return program, source


# ------------------------------------------------------------------ debugging (docs/repl.md, "Debugging")


def _parse_optional_line(text: str, ws: list[Word]) -> tuple[int, int] | None:
    """``BREAK [n]`` / ``UNBREAK [n]``: the line number and its column, or None."""
    if len(ws) > 2:
        raise CommandError(f"{ws[0].text.upper()} takes one line number", ws[2].column, len(text) - ws[2].column + 1)
    return (_line_number(ws[1]), ws[1].column) if len(ws) == 2 else None


def _break(session: TeachSession, line: tuple[int, int] | None, out: Output) -> None:
    if line is None:
        if not session.breakpoints:
            out.add("no breakpoints: BREAK n sets one before program line n")
            return
        out.add("breakpoints (RUN and PROCEED stop before these lines):")
        width = len(str(max(session.breakpoints)))
        for n in sorted(session.breakpoints):
            out.add(f"{n:>{width}} {session.buffer.get(n, '')}")
        return
    number, column = line
    if number in session.breakpoints:
        out.add(f"breakpoint at {number} is already set")
        return
    try:
        session.set_breakpoint(number)
    except CommandError as error:
        raise CommandError(error.message, column, len(str(number))) from None
    out.add(f"breakpoint at {number}: {session.buffer[number]}")


def _unbreak(session: TeachSession, line: tuple[int, int] | None, out: Output) -> None:
    removed = session.remove_breakpoints(None if line is None else line[0])
    if line is not None:
        out.add(f"breakpoint at {line[0]} removed" if removed else f"no breakpoint at {line[0]}")
    elif removed:
        out.add(f"breakpoints removed: {' '.join(str(n) for n in removed)}")
    else:
        out.add("no breakpoints to remove")


def _step(session: TeachSession, _: None, out: Output) -> None:
    if session.stopped is not None:
        result = session.step(out)
    else:
        checked = _checked_program(session, out)
        if checked is None:
            return
        result = session.step_program(*checked, out)
    if result is not None:
        out.add(result.summary())


def _proceed(session: TeachSession, _: None, out: Output) -> None:
    result = session.proceed(out)
    if result is not None:
        out.add(result.summary())


def _listr(session: TeachSession, _: None, out: Output) -> None:
    variables = session.interpreter.state.variables
    if not variables:
        out.add("no variable has a value yet")
        return
    width = max(len(name) for name in variables)
    for name in sorted(variables):
        out.add(f"{name:<{width}} = {value_text(variables[name] + 0.0)}")


def _rearm_inputs(session: TeachSession) -> None:
    """RUN sees the cell's input signals as ``rrl run`` does: all off, none fired yet."""
    session.controller.rearm_inputs()


def _load(session: TeachSession, path: Path, out: Output) -> None:
    if not _discard_confirmed(session, out):
        return
    session.load(path, out)


def refuse_save_target(session: TeachSession, target: Path) -> None:
    """CommandError unless ``target`` is a name SAVE may write a program to: never a cell
    file, the session's journal or rescue copy, or something that is not a file."""
    name = target.name
    if name.endswith(".toml") or (session.cell_option is not None and _same_file(target, session.cell_option)):
        raise CommandError(
            f"{target} is a cell file name: SAVE writes a program (and its cell beside it); give a .rrl name",
            6,
            max(len(str(target)), 1),
        )
    if is_journal_or_rescue(target):
        raise CommandError(
            f"{target} is a name the session keeps for its journal or rescue copy: give a .rrl name",
            6,
            max(len(str(target)), 1),
        )
    if target.is_dir():
        raise CommandError(f"{target} is a directory: give a file name", 6, max(len(str(target)), 1))
    if target.exists() and not target.is_file():
        raise CommandError(
            f"{target} is not a regular file (a pipe, a device or a socket): give another name",
            6,
            max(len(str(target)), 1),
        )


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


def save_pair(program: Path, program_text: str, cell_path: Path, cell_text: str) -> None:
    """Write a program and its cell so that each is the old file or the new, and the two
    belong together: both are written to temporary files first (a full disk changes
    nothing), a note naming both renames is written, the cell is renamed, then the
    program, then the note is removed. If the program's rename fails the old cell is put
    back. A kill between the renames leaves the note: the next start or SAVE of the
    program finishes them (:func:`finish_interrupted_save`). Raises UsageError."""
    note = intent_path(program)
    old_cell = read_user_file(cell_path, "cell file") if cell_path.is_file() else None
    tmps: list[Path] = []
    try:
        tmps.append(write_temporary(cell_path, cell_text.encode("utf-8")))
        tmps.append(write_temporary(program, program_text.encode("utf-8")))
        # Names only: the note is read back beside the program, wherever the session runs.
        atomic_write(note, json.dumps({"renames": [[tmps[0].name, cell_path.name], [tmps[1].name, program.name]]}))
    except BaseException:
        for tmp in tmps:
            tmp.unlink(missing_ok=True)
        raise
    try:
        os.replace(tmps[0], cell_path)
    except OSError as exc:
        for tmp in tmps:
            tmp.unlink(missing_ok=True)
        note.unlink(missing_ok=True)
        raise UsageError(f"{cell_path}: cannot write: {exc.strerror or exc}; nothing was changed") from None
    try:
        os.replace(tmps[1], program)
    except OSError as exc:
        tmps[1].unlink(missing_ok=True)
        why = exc.strerror or exc
        try:
            if old_cell is None:
                cell_path.unlink()
            else:
                atomic_write(cell_path, old_cell)
        except (OSError, RRLError) as again:
            note.unlink(missing_ok=True)
            raise UsageError(
                f"{program}: cannot write: {why}; {cell_path} is already the new cell and the old one "
                f"could not be put back ({again}): SAVE again"
            ) from None
        note.unlink(missing_ok=True)
        raise UsageError(
            f"{program}: cannot write: {why}; {cell_path} was put back as it was: nothing was changed"
        ) from None
    note.unlink(missing_ok=True)


def _save(session: TeachSession, path: Path | None, out: Output) -> None:
    target = path if path is not None else session.path
    if target is None:
        raise CommandError("SAVE needs a file name: SAVE FILE.rrl (no program was loaded)", 5)
    if not target.suffix:
        target = target.with_suffix(".rrl")
    refuse_save_target(session, target)
    cell_path = cell_path_beside(target)
    finished = finish_interrupted_save(target)
    if finished:
        out.add(finished)
    remove_leftovers(target, cell_path, intent_path(target))
    locations = known_locations(session)
    tools = known_tools(session)
    text = cell_toml(session.cell, locations, tools, target)
    old_journal = session.journal()
    save_pair(target, session.program_text(), cell_path, text)
    session.saved_as(target)
    old_journal.remove()
    session.journal().remove()
    if session.cell_option is None:  # the same cell, now under its new name
        session.adopt_cell(load_cell(cell_path))
    n = len(session.buffer)
    plural = {"lines": "s" if n != 1 else "", "locations": "s" if len(locations) != 1 else "",
              "tools": "s" if len(tools) != 1 else ""}  # fmt: skip
    out.add(
        f"saved {target} ({n} line{plural['lines']}) and {cell_path} "
        f"({len(locations)} location{plural['locations']}, {len(tools)} tool{plural['tools']})"
    )


# ------------------------------------------------------------------ the cell file SAVE writes


def known_locations(session: TeachSession) -> dict[str, tuple[float, ...]]:
    """The cell's locations with those taught in the session laid over them (mm, deg)."""
    table = {name: tuple(pose) for name, pose in session.cell.locations.items()}
    table.update({name: tuple(float(v) for v in matrix_to_pose(T)) for name, T in session.taught.items()})
    return dict(sorted(table.items(), key=lambda kv: location_sort_key(kv[0])))


def known_tools(session: TeachSession) -> dict[int, dict[str, Any]]:
    """Every tool table of the cell, with the poses typed with TCP laid over them."""
    raw = session.cell.data["tools"]
    tools = {int(n): copy.deepcopy(t) for n, t in raw.items()}
    for number, T in session.taught_tools.items():
        table = tools.setdefault(number, copy.deepcopy(raw.get("1", next(iter(raw.values())))))
        table["pose"] = [float(v) for v in matrix_to_pose(T)]
    return dict(sorted(tools.items()))


# ------------------------------------------------------------------ teaching commands


def _jog(session: TeachSession, args: tuple[str, float, str], out: Output) -> None:
    axis, delta, text = args
    c = session.controller
    fraction = c.speed_percent / 100.0
    if axis in JOINT_AXES:
        q = c.q_cmd.copy()
        q[JOINT_AXES.index(axis)] += math.radians(delta)
        motion: Any = motions.JointMove(q, fraction)
    else:
        values = np.zeros(6)
        i = JOG_AXES.index(axis)
        values[i] = delta * (MM if i < 3 else math.pi / 180.0)
        target = move_in_tool(c.T_cmd, direction_to_twist(values, c.physical_tool.approach))
        motion = motions.LinearMove(
            target, c.max_speed_mm_s * fraction * MM, math.radians(c.max_speed_deg_s * fraction)
        )
    source = Source("<input>", text)
    start = len(text) - len(text.lstrip())
    span = Span(1, start + 1, 1, len(text.rstrip()) + 1)
    if session.run_on_robot(lambda: session.controller.run(motion), source, span, out, watch=True):
        out.add(session.reached_text())


def _where(session: TeachSession, _: None, out: Output) -> None:
    c = session.controller
    joints = " ".join(fmt(v).rjust(8) for v in np.degrees(c.servos.q))
    pose = " ".join(fmt(v).rjust(8) for v in matrix_to_pose(c.T_act))
    out.add(f"joints  {joints}  deg (J1..J6)")
    out.add(f"tcp     {pose}  mm, deg (x y z roll pitch yaw), tool {c.tool_number}")
    readings = []
    # Before the first 10 ms step (at start-up, after a controlled stop) the channels
    # are not yet filled: what the sensor reads then is its last sample (the tool's
    # weight and the offsets until CALIBRATE FS), the value the next step would use.
    reading = c.channels if c.calibrated else c.raw
    for name, value in zip(session.cell.sensor.channels, reading, strict=False):
        torque = name.startswith("m")
        readings.append(f"{name} {fmt(value, 3 if torque else 2)} {'Nm' if torque else 'N'}")
    state = "calibrated" if c.calibrated else "not calibrated"
    out.add(f"sensor  {'  '.join(readings)}  ({state})")
    contact = f"yes, {fmt(c.contact.normal_force_n)} N" if c.contact.in_contact else "no"
    out.add(f"contact {contact}")
    if session.fault is not None:
        out.add(f"fault   {session.fault.code}: RESET clears it")


def _listl(session: TeachSession, _: None, out: Output) -> None:
    c = session.controller
    names = sorted(c.locations, key=location_sort_key)
    width = max([8] + [len(n) for n in names])
    header = "".join(h.rjust(9) for h in ("x", "y", "z", "roll", "pitch", "yaw"))
    out.add(f"{'location':<{width}}{header}  from")
    for name in names:
        values = "".join(fmt(v).rjust(9) for v in matrix_to_pose(c.locations[name]))
        out.add(f"{name:<{width}}{values}  {session.origins.get(name, 'program')}")
    tools = {n: tuple(t.pose) for n, t in session.cell.tools.items()}
    tools.update({n: tuple(matrix_to_pose(T)) for n, T in session.taught_tools.items()})
    for number in sorted(tools):
        pose = tools[number]
        if number == c.tool_number:
            pose = tuple(matrix_to_pose(c.tool))
        values = "".join(fmt(v).rjust(9) for v in pose)
        how = "TCP" if number in session.taught_tools else "cell"
        active = ", active" if number == c.tool_number else ""
        out.add(f"{f'tool {number}':<{width}}{values}  {how}{active}")


def _reset(session: TeachSession, _: None, out: Output) -> None:
    fault = session.clear_fault(out)
    out.add("no fault to clear" if fault is None else f"fault {fault.code} cleared")


def _exit(session: TeachSession, _: None, out: Output) -> None:
    session.quit(out)


# ------------------------------------------------------------------ HELP


def language_text() -> str | None:
    """The statement reference (docs/language.md) as installed with rrl; None if missing."""
    try:
        return resources.files("rrl").joinpath(HELP_TEXT).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return None


def language_sections(text: str) -> dict[str, str]:
    """The ``### KEYWORD`` sections under ``## Statements`` of docs/language.md's ``text``,
    keyed by the heading's first word upper-case (``UNTIL`` for "UNTIL FORCE (guarded
    motions)"), as plain text (backticks removed)."""
    sections: dict[str, list[str]] = {}
    current: list[str] | None = None
    in_statements = False
    for line in text.splitlines():
        if line.startswith("## "):
            in_statements = line[3:].strip() == "Statements"
            current = None
        elif line.startswith("### ") and in_statements:
            current = sections.setdefault(line[4:].split()[0].upper(), [line[4:].strip()])
        elif current is not None:
            current.append(line.replace("`", ""))
    return {key: "\n".join(rows).strip() for key, rows in sections.items()}


#: HELP words that are no statements, answered by a chapter of docs/language.md: the
#: location forms and the functions (the list HELP prints stays the statements').
HELP_CHAPTERS: dict[str, str] = {
    "LOCATIONS": "Locations", "SHIFT": "Locations", "BY": "Locations", "INVERSE": "Locations", ":": "Locations",
    "FUNCTIONS": "Functions", "DX": "Functions", "DY": "Functions", "DZ": "Functions", "ROLL": "Functions",
    "PITCH": "Functions", "YAW": "Functions", "FORCE": "Functions",
}  # fmt: skip


def language_chapter(text: str, title: str) -> str | None:
    """The ``## title`` chapter of docs/language.md's ``text`` as plain text (backticks
    removed), or None when it has none."""
    rows: list[str] | None = None
    for line in text.splitlines():
        if line.startswith("## "):
            if rows is not None:
                break
            if line[3:].strip() == title:
                rows = [title]
        elif rows is not None:
            rows.append(line.replace("`", ""))
    return None if rows is None else "\n".join(rows).strip()


def _help_sections() -> dict[str, str] | None:
    """The statement sections HELP prints; None when the text is missing or holds none
    (a checkout without symbolic links has the link's target name in its place)."""
    text = language_text()
    sections = None if text is None else language_sections(text)
    return sections or None


def no_help_text() -> str:
    """Why HELP has no statement reference, and what to do."""
    return f"rrl/{HELP_TEXT} is missing from this installation of rrl: reinstall it (pip install rrl)"


def _help(session: TeachSession, topic: tuple[str, int] | None, out: Output) -> None:
    sections = _help_sections()
    if topic is None:
        out.add("RRL statements (HELP name for one; the text of docs/language.md):")
        if sections is None:
            out.add(f"  (not available: {no_help_text()})")
        else:
            out.add("  " + " ".join(sections))
        out.add("monitor commands:")
        width = max(len(c.usage) for c in COMMANDS.values())
        for command in COMMANDS.values():
            out.add(f"  {command.usage:<{width}}  {command.summary}")
        out.add(f"  {'<n> statement':<{width}}  store or replace program line n")
        out.add(f"  {'<n>':<{width}}  delete program line n")
        out.add(f"  {'statement':<{width}}  run an RRL statement at once")
        return
    text, column = topic
    key = text.split()[0].upper()
    if key == "=":
        key = "ASSIGNMENT"
    if key in COMMANDS:
        command = COMMANDS[key]
        out.add(f"{command.usage}\n\n{command.summary}")
        return
    if sections is None:
        raise CommandError(f"no help text: {no_help_text()}", column)
    if key in sections:
        out.add(sections[key])
        return
    chapter = HELP_CHAPTERS.get(key.split("(")[0])
    whole = language_text() if chapter is not None else None
    found = None if whole is None or chapter is None else language_chapter(whole, chapter)
    if found is not None:
        out.add(found)
        return
    raise CommandError(f"no help for '{text}': HELP lists the statements and commands", column, len(text))


# ------------------------------------------------------------------ the table


COMMANDS: dict[str, MonitorCommand] = {
    c.name: c
    for c in (
        MonitorCommand(
            "LIST", "LIST [from [to]]", "list the program lines (from line 'from' to 'to')", _parse_list, _list
        ),
        MonitorCommand("NEW", "NEW", "clear the program (locations stay)", _no_arguments, _new),
        MonitorCommand("RUN", "RUN", "check the program and run it, with the trace of rrl run", _no_arguments, _run),
        MonitorCommand("LOAD", "LOAD FILE", "read a program (and its cell) into the buffer", _parse_file, _load),
        MonitorCommand(
            "SAVE",
            "SAVE [FILE]",
            "write the program and FILE's .cell.toml with every location and tool",
            _parse_optional_file,
            _save,
        ),
        MonitorCommand(
            "JOG",
            "JOG axis delta",
            "move the robot: X Y Z (mm) ROLL PITCH YAW (deg) in the tool frame, J1..J6 (deg)",
            _parse_jog,
            _jog,
        ),
        MonitorCommand("WHERE", "WHERE", "joints, TCP pose, sensor channels, contact", _no_arguments, _where),
        MonitorCommand("LISTL", "LISTL", "list the locations and tools", _no_arguments, _listl),
        MonitorCommand(
            "BREAK",
            "BREAK [n]",
            "RUN and PROCEED stop before program line n; alone: list them",
            _parse_optional_line,
            _break,
        ),
        MonitorCommand(
            "UNBREAK", "UNBREAK [n]", "remove the breakpoint at line n; alone: all", _parse_optional_line, _unbreak
        ),
        MonitorCommand(
            "STEP", "STEP", "run the next program line and stop (the first when none is stopped)", _no_arguments, _step
        ),
        MonitorCommand(
            "PROCEED",
            "PROCEED",
            "go on after a breakpoint, STEP or Ctrl-C stop, to the next breakpoint or the end",
            _no_arguments,
            _proceed,
        ),
        MonitorCommand("LISTR", "LISTR", "list the program's variables and their values", _no_arguments, _listr),
        MonitorCommand("RESET", "RESET", "clear a fault after the robot stopped", _no_arguments, _reset),
        MonitorCommand(
            "HELP", "HELP [statement]", "this list, or the reference of one statement or command", _parse_help, _help
        ),
        MonitorCommand(
            "EXIT", "EXIT", "quit (asks before unsaved work is thrown away); also Ctrl-D", _no_arguments, _exit
        ),
    )
}


def parse_command(text: str) -> tuple[MonitorCommand, Any]:
    """The command of a monitor line and its parsed arguments; CommandError if bad."""
    ws = words(text)
    command = COMMANDS[ws[0].text.upper()]
    return command, command.parse(text, ws)


def run_command(session: TeachSession, text: str, out: Output) -> None:
    command, args = parse_command(text)
    command.run(session, args, out)


#: The table the session dispatches command lines to (rrl.repl.session.Monitor).
MONITOR = Monitor(frozenset(COMMANDS), parse_command, run_command)
register_monitor(MONITOR)
