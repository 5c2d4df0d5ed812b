"""Nothing taught is lost: the autosave journal and atomic file writes.

The journal is a plain RRL text beside the program (``prog.journal`` for ``prog.rrl``,
``untitled.journal`` in the working directory without a program). Every location or
tool taught at the prompt (``HERE``, ``POINT``, ``TCP``) is appended to it at once as
the statement that recreates it, with the pose resolved to numbers
(``POINT P1 = 450 0 300 -90 0 0``), flushed and fsynced. The next ``rrl repl`` of the
same program offers to replay it. A successful ``SAVE`` removes it.

:func:`atomic_write` writes a file so that a crash leaves the old or the new content,
never part of one: a temporary file in the same directory, fsync, ``os.replace``, then
fsync of the directory.
"""

from __future__ import annotations

import os
import stat
import tempfile
from pathlib import Path

from rrl.errors import UsageError

HEADER = "* rrl repl journal: locations and tools taught since the last SAVE, replayed in order\n"
UNTITLED = "untitled.journal"


def journal_path(program: Path | None) -> Path:
    """Where the journal of ``program`` lives: ``P.journal`` beside ``P.rrl``, else
    ``untitled.journal`` in the working directory."""
    if program is None:
        return Path(UNTITLED)
    stem = program.name[: -len(program.suffix)] if program.suffix else program.name
    return program.with_name(stem + ".journal")


class Journal:
    """The append-only journal at ``path`` (created on the first entry)."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def entries(self) -> list[str]:
        """The statements in the journal, oldest first (comments and blank lines skipped)."""
        try:
            text = self.path.read_text(encoding="utf-8", errors="replace")
        except OSError:
            return []
        return [line.strip() for line in text.splitlines() if line.strip() and not line.lstrip().startswith("*")]

    def append(self, statement: str) -> None:
        """Add one statement and make it durable before returning."""
        new = not self.path.exists()
        try:
            with open(self.path, "a", encoding="utf-8", newline="\n") as f:
                if new:
                    f.write(HEADER)
                f.write(statement.rstrip("\n") + "\n")
                f.flush()
                os.fsync(f.fileno())
        except OSError as exc:
            raise UsageError(f"{self.path}: cannot write the journal: {exc.strerror or exc}") from None

    def remove(self) -> None:
        try:
            self.path.unlink(missing_ok=True)
        except OSError:
            pass


def _fsync_directory(directory: Path) -> None:
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _file_mode(path: Path) -> int:
    """The mode a replaced file keeps, or what a new file gets under the umask."""
    try:
        return stat.S_IMODE(os.stat(path).st_mode)
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


def atomic_write(path: str | Path, text: str) -> None:
    """Write ``text`` (UTF-8, ``\\n`` line ends) to ``path`` atomically.

    Raises UsageError when the file cannot be written; the old file is then untouched.
    """
    target = Path(path)
    directory = target.parent if str(target.parent) else Path(".")
    if target.is_dir():
        raise UsageError(f"{target}: is a directory")
    try:
        fd, tmp_name = tempfile.mkstemp(dir=directory, prefix=f".{target.name}.", suffix=".tmp")
    except OSError as exc:
        raise UsageError(f"{target}: cannot write: {exc.strerror or exc}") from None
    tmp = Path(tmp_name)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, _file_mode(target))
        os.replace(tmp, target)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise UsageError(f"{target}: cannot write: {exc.strerror or exc}") from None
    _fsync_directory(directory)
