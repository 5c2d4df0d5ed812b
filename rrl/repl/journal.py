"""Nothing taught is lost: the autosave journal, the rescue copy of the program, and
the leftovers of a crashed save.

The journal is a plain RRL text beside the program: ``prog.rrl.journal`` for
``prog.rrl`` (the program's whole name and ``.journal``, so it is never the program
itself nor any other file the user named: ``rrl repl x.journal`` journals to
``x.journal.journal``), ``untitled.journal`` in the working directory without a program.
Every location or tool taught at the prompt (``HERE``, ``POINT``, ``TCP``) is appended
to it at once as the statement that recreates it, with the pose resolved to numbers
(``POINT P1 = 450 0 300 -90 0 0``), flushed and fsynced. The next ``rrl repl`` of the
same program offers to replay it. A successful ``SAVE`` removes it.

The rescue copy (``prog.rrl.rescue.rrl``, ``untitled.rescue.rrl``) holds the program
buffer when it could not be kept otherwise: after an internal error of the session, or
when a session without a terminal ends with the program unsaved. It is a program
``LOAD`` reads.

Every file is read with :func:`rrl.files.read_user_file` and written with
:func:`rrl.files.atomic_write` / :func:`rrl.files.append_durable`.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
from pathlib import Path

from rrl.errors import RRLError
from rrl.files import append_durable, atomic_write, read_user_file

HEADER = "* rrl repl journal: locations and tools taught since the last SAVE, replayed in order\n"
UNTITLED = "untitled"
JOURNAL_SUFFIX = ".journal"
RESCUE_SUFFIX = ".rescue.rrl"
#: A journal is a few lines per taught location; 1 MiB is thousands of them.
MAX_JOURNAL_BYTES = 1024 * 1024

__all__ = ["Journal", "atomic_write", "is_leftover", "journal_path", "remove_leftovers", "rescue_path"]


def journal_path(program: Path | None) -> Path:
    """Where the journal of ``program`` lives: ``P.rrl.journal`` beside ``P.rrl``, else
    ``untitled.journal`` in the working directory."""
    if program is None:
        return Path(UNTITLED + JOURNAL_SUFFIX)
    return program.with_name(program.name + JOURNAL_SUFFIX)


def rescue_path(program: Path | None) -> Path:
    """Where the rescue copy of the program buffer goes: ``P.rrl.rescue.rrl`` beside
    ``P.rrl``, else ``untitled.rescue.rrl`` in the working directory."""
    if program is None:
        return Path(UNTITLED + RESCUE_SUFFIX)
    return program.with_name(program.name + RESCUE_SUFFIX)


def is_journal_or_rescue(path: Path) -> bool:
    """A name the session writes for itself: never a program SAVE may write."""
    return path.name.endswith(JOURNAL_SUFFIX) or path.name.endswith(RESCUE_SUFFIX)


def is_leftover(path: Path, target: Path) -> bool:
    """A temporary file a crashed write of ``target`` left: ``.NAME.XXXXXXXX.tmp``, the
    pattern of :func:`rrl.files.write_temporary` (``tempfile.mkstemp``)."""
    pattern = re.escape(f".{target.name}.") + r"[A-Za-z0-9_]{8}" + re.escape(".tmp")
    return path.parent == target.parent and re.fullmatch(pattern, path.name) is not None


def remove_leftovers(*targets: Path) -> list[Path]:
    """Remove what a save killed mid-way (kill -9 runs no cleanup code) left beside each
    of ``targets``: their temporary files. Returns the files removed."""
    removed: list[Path] = []
    for target in targets:
        directory = target.parent if str(target.parent) else Path(".")
        try:
            candidates = list(directory.glob(f".{glob_escape(target.name)}.*.tmp"))
        except OSError:
            continue
        for path in candidates:
            if is_leftover(path, directory / target.name) and path.is_file() and not path.is_symlink():
                try:
                    path.unlink()
                    removed.append(path)
                except OSError:
                    pass
    return removed


def glob_escape(name: str) -> str:
    return re.sub(r"([*?\[])", r"[\1]", name)


class Journal:
    """The append-only journal at ``path`` (created on the first entry)."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def entries(self) -> list[str]:
        """The statements in the journal, oldest first (comments and blank lines skipped).

        Raises UsageError when the journal exists but is not a regular file or cannot
        be read (a FIFO put in its place is refused, not waited on)."""
        return [text for _, text in self.numbered_entries()]

    def numbered_entries(self) -> list[tuple[int, str]]:
        """(line number in the file, statement) of every entry, oldest first."""
        if not self.path.exists() and not self.path.is_symlink():
            return []
        data = read_user_file(self.path, "journal", limit=MAX_JOURNAL_BYTES)
        text = data.decode("utf-8", errors="replace")
        return [
            (i, line.strip())
            for i, line in enumerate(text.splitlines(), 1)
            if line.strip() and not line.lstrip().startswith("*")
        ]

    def append(self, statement: str) -> None:
        """Add one statement and make it durable before returning (UsageError if not)."""
        new = not self.path.exists()
        append_durable(self.path, (HEADER if new else "") + statement.rstrip("\n") + "\n", "journal")

    def remove(self) -> None:
        with contextlib.suppress(OSError):
            self.path.unlink(missing_ok=True)


def read_journal_safely(journal: Journal) -> tuple[list[tuple[int, str]], str | None]:
    """(numbered entries, None), or ([], why) when the journal cannot be read."""
    try:
        return journal.numbered_entries(), None
    except RRLError as error:
        return [], str(error)


# ------------------------------------------------------------------ the files of a SAVE


def cell_path_beside(program: Path) -> Path:
    stem = program.name[: -len(program.suffix)] if program.suffix else program.name
    return program.with_name(stem + ".cell.toml")


def intent_path(program: Path) -> Path:
    """The note a SAVE leaves while it renames its two files (``.P.rrl.saving``)."""
    return program.with_name(f".{program.name}.saving")


def finish_interrupted_save(program: Path) -> str | None:
    """Complete a SAVE of ``program`` that was killed between its renames: every
    temporary file its note names is complete (fsynced before the note was written), so
    the renames are done now. A sentence saying what was done, or None."""
    note = intent_path(program)
    if not note.is_file():
        return None
    try:
        pairs = json.loads(read_user_file(note, "save note", limit=64 * 1024).decode("utf-8"))["renames"]
        done = []
        for tmp_name, final_name in pairs:
            if Path(tmp_name).name != tmp_name or Path(final_name).name != final_name:
                raise ValueError("a note naming another directory")
            tmp, final = program.with_name(tmp_name), program.with_name(final_name)
            if tmp.is_file():
                os.replace(tmp, final)
                done.append(final.name)
        note.unlink()
    except (OSError, ValueError, KeyError, TypeError, RRLError) as error:
        return f"{note}: a SAVE was interrupted and could not be completed ({error}); remove the note"
    if done:
        return f"completed the SAVE of {program} that was interrupted: {' and '.join(done)} renamed into place"
    return None
