"""Reading and writing the user's files: the one place that touches the file system.

Reading: :func:`read_user_file` opens only regular files (a FIFO with no writer would
block forever, ``/dev/zero`` would fill memory) and reads at most ``limit`` bytes, so
no file a user names can hang rrl or exhaust its memory.

Writing: :func:`atomic_write` writes a file so that a crash (kill -9, a full disk)
leaves the old content or the new, never part of one: a temporary file in the same
directory, fsync, ``os.replace``, then fsync of the directory. The temporary file is
removed on every failure that Python sees.
"""

from __future__ import annotations

import os
import stat
import tempfile
from pathlib import Path

from rrl.errors import UsageError

#: Programs and cells are tens to thousands of lines; 16 MiB is far above any real one
#: and small enough to read into memory at once.
MAX_INPUT_BYTES = 16 * 1024 * 1024


def _os_reason(exc: OSError) -> str:
    return exc.strerror or str(exc)


def read_user_file(path: str | Path, what: str, *, limit: int = MAX_INPUT_BYTES) -> bytes:
    """The bytes of the regular file ``path`` (``what`` names it in messages: "program",
    "cell file").

    Raises UsageError (exit 2) for a missing file, a directory, a FIFO, a device or any
    other file that is not a regular file, a file over ``limit`` bytes, or one that
    cannot be read. Never blocks on a FIFO: the file is opened non-blocking and checked
    with fstat before a byte is read.
    """
    name = str(path)
    try:
        fd = os.open(name, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except FileNotFoundError:
        raise UsageError(f"{name}: no such file") from None
    except IsADirectoryError:
        raise UsageError(f"{name}: is a directory, not a {what}") from None
    except PermissionError:
        raise UsageError(f"{name}: permission denied") from None
    except OSError as exc:
        raise UsageError(f"{name}: cannot read the {what}: {_os_reason(exc)}") from None
    try:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise UsageError(f"{name}: is a directory, not a {what}")
        if not stat.S_ISREG(info.st_mode):
            raise UsageError(f"{name}: not a regular file (a pipe, a device or a socket); "
                             f"give the {what} as a file")
        if info.st_size > limit:
            raise UsageError(f"{name}: {info.st_size} bytes, more than the {limit} bytes "
                             f"a {what} may have")
        chunks = []
        total = 0
        while True:
            chunk = os.read(fd, 1 << 20)
            if not chunk:
                break
            total += len(chunk)
            if total > limit:  # the file grew while being read
                raise UsageError(f"{name}: more than the {limit} bytes a {what} may have")
            chunks.append(chunk)
        return b"".join(chunks)
    except OSError as exc:
        raise UsageError(f"{name}: cannot read the {what}: {_os_reason(exc)}") from None
    finally:
        os.close(fd)


def fsync_directory(directory: Path) -> None:
    """Make a rename in ``directory`` durable (best effort: some file systems refuse)."""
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


def file_mode(path: Path) -> int:
    """The mode a replaced file keeps, or what a new file gets under the umask."""
    try:
        return stat.S_IMODE(os.stat(path).st_mode)
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


def write_temporary(target: Path, data: bytes) -> Path:
    """Write ``data`` to a new temporary file beside ``target``, fsynced, with the mode
    ``target`` has (or would get). Returns its path; the caller renames or removes it.

    Raises UsageError when it cannot be written; no temporary file is then left.
    """
    directory = target.parent if str(target.parent) else Path(".")
    if target.is_dir():
        raise UsageError(f"{target}: is a directory")
    try:
        fd, tmp_name = tempfile.mkstemp(dir=directory, prefix=f".{target.name}.", suffix=".tmp")
    except OSError as exc:
        raise UsageError(f"{target}: cannot write: {_os_reason(exc)}") from None
    tmp = Path(tmp_name)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, file_mode(target))
    except BaseException as exc:  # a full disk, or Ctrl-C: never leave the tmp file
        tmp.unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise UsageError(f"{target}: cannot write: {_os_reason(exc)}") from None
        raise
    return tmp


def atomic_write(path: str | Path, content: str | bytes) -> None:
    """Write ``content`` (text as UTF-8 with ``\\n`` line ends, or bytes) to ``path``
    atomically.

    Raises UsageError when the file cannot be written; the old file is then untouched
    and no temporary file is left.
    """
    target = Path(path)
    data = content.encode("utf-8") if isinstance(content, str) else content
    tmp = write_temporary(target, data)
    try:
        os.replace(tmp, target)
    except BaseException as exc:
        tmp.unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise UsageError(f"{target}: cannot write: {_os_reason(exc)}") from None
        raise
    fsync_directory(target.parent if str(target.parent) else Path("."))


def append_durable(path: str | Path, text: str, what: str) -> None:
    """Append ``text`` (UTF-8) to the regular file ``path`` (created if missing) and
    fsync it before returning. Opened non-blocking and checked with fstat, so a FIFO
    put in its place is refused instead of blocking. Raises UsageError if not written."""
    name = str(path)
    flags = os.O_WRONLY | os.O_APPEND | os.O_CREAT | getattr(os, "O_NONBLOCK", 0)
    try:
        fd = os.open(name, flags, 0o666)
    except OSError as exc:
        raise UsageError(f"{name}: cannot write the {what}: {_os_reason(exc)}") from None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise UsageError(f"{name}: not a regular file (a pipe, a device or a socket); "
                             f"remove it so the {what} can be written")
        os.write(fd, text.encode("utf-8", errors="replace"))
        os.fsync(fd)
    except OSError as exc:
        raise UsageError(f"{name}: cannot write the {what}: {_os_reason(exc)}") from None
    finally:
        os.close(fd)
