"""Reading and writing the user's files: the one place that touches the file system.

Reading: :func:`read_user_file` opens only regular files (a FIFO with no writer would
block forever, ``/dev/zero`` would fill memory) and reads at most ``limit`` bytes, so
no file a user names can hang rrl or exhaust its memory.

Writing: :func:`atomic_write` writes a file so that a crash (kill -9, a full disk)
leaves the old content or the new, never part of one: a temporary file in the same
directory, fsync, ``os.replace``, then fsync of the directory. The temporary file is
removed on every failure that Python sees.

Outputs (a log, a plot): :func:`output_target` checks a name before the work that
fills it (never a program or cell, never a pipe or device, a writable directory);
:func:`replacing` writes through a temporary path for writers that want one.
docs/reliability.md says what is guaranteed.
"""

from __future__ import annotations

import os
import stat
import tempfile
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from rrl.errors import UsageError

#: Programs and cells are tens to thousands of lines; 16 MiB is far above any real one
#: and small enough to read into memory at once.
MAX_INPUT_BYTES = 16 * 1024 * 1024


def os_reason(exc: OSError) -> str:
    """What went wrong, in the system's words ("No space left on device"), for messages
    that name the file themselves."""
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
    if "\0" in name:  # os.open would raise ValueError
        raise UsageError(f"{name!r}: a file name cannot contain a NUL character")
    try:
        fd = os.open(name, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except FileNotFoundError:
        raise UsageError(f"{name}: no such file") from None
    except IsADirectoryError:
        raise UsageError(f"{name}: is a directory, not a {what}") from None
    except PermissionError:
        raise UsageError(f"{name}: permission denied") from None
    except OSError as exc:
        raise UsageError(f"{name}: cannot read the {what}: {os_reason(exc)}") from None
    try:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise UsageError(f"{name}: is a directory, not a {what}")
        if not stat.S_ISREG(info.st_mode):
            raise UsageError(f"{name}: not a regular file (a pipe, a device or a socket); give the {what} as a file")
        if info.st_size > limit:
            raise UsageError(f"{name}: {info.st_size} bytes, more than the {limit} bytes a {what} may have")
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
        raise UsageError(f"{name}: cannot read the {what}: {os_reason(exc)}") from None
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
        raise UsageError(f"{target}: cannot write: {os_reason(exc)}") from None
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
            raise UsageError(f"{target}: cannot write: {os_reason(exc)}") from None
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
            raise UsageError(f"{target}: cannot write: {os_reason(exc)}") from None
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
        raise UsageError(f"{name}: cannot write the {what}: {os_reason(exc)}") from None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise UsageError(
                f"{name}: not a regular file (a pipe, a device or a socket); remove it so the {what} can be written"
            )
        os.write(fd, text.encode("utf-8", errors="replace"))
        os.fsync(fd)
    except OSError as exc:
        raise UsageError(f"{name}: cannot write the {what}: {os_reason(exc)}") from None
    finally:
        os.close(fd)


# ---------------------------------------------------------------- output targets
#
# A log or a plot is named by the user before a run of seconds or minutes; every way the
# name can be wrong is found before the run (:func:`output_target`), so the run is never
# lost for a typo, and the file is then written through :func:`replacing`, so a full disk
# leaves the old file as it was.

#: The figure formats rrl writes, by the extension of the name (matplotlib writes them
#: with no extra dependency).
PLOT_FORMATS = ("png", "pdf", "svg")

#: The replay page's format (``rrl run --html``, rrl.view.page).
HTML_FORMATS = ("html",)

#: Names an output never takes: they are the user's programs and cells.
_SOURCE_SUFFIXES = {".rrl": "an RRL program", ".toml": "a cell file"}


@dataclass(frozen=True)
class OutputTarget:
    """A checked output file. ``path`` is where it is written: the name with symlinks
    resolved (a symlink stays a symlink, its file is replaced). ``discard`` is set for
    ``/dev/null``: the output is accepted and not written. ``format`` is the plot format
    (None for other outputs)."""

    name: str
    path: Path
    discard: bool = False
    format: str | None = None


def _same_file(a: os.stat_result, b: os.stat_result) -> bool:
    return (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino)


def _is_devnull(info: os.stat_result) -> bool:
    try:
        null = os.stat(os.devnull)
    except OSError:
        return False
    return stat.S_ISCHR(info.st_mode) and info.st_rdev == null.st_rdev


def output_target(
    name: str,
    option: str,
    what: str,
    *,
    formats: Sequence[str] | None = None,
    protected: Sequence[tuple[str | Path, str]] = (),
    example: str = "out.csv",
) -> OutputTarget:
    """Check the output file ``name`` given with ``option`` (``--log``) for the ``what``
    ("log") before anything is computed; raise UsageError saying what to do otherwise.

    Refused: an empty name; a directory; a FIFO, device or socket (except ``/dev/null``,
    which discards); a file in ``protected`` (``(path, "the program")`` pairs), compared
    by device and inode so symlinks and hard links are caught; a name (or symlink
    target) ending in ``.rrl`` or ``.toml``; with ``formats``, a name whose extension is
    not one of them; a directory that does not exist or cannot be written in.
    """
    if not name.strip():
        raise UsageError(f"{option} needs a file name, e.g. {option} {example} (leave {option} out to write no {what})")
    if "\0" in name:
        raise UsageError(f"{option} {name!r}: a file name cannot contain a NUL character")
    real = Path(os.path.realpath(name))
    try:
        info: os.stat_result | None = os.stat(name)
    except FileNotFoundError:
        info = None  # a new file (or a dangling symlink: its target is created)
    except OSError as exc:
        raise UsageError(f"{name}: cannot write the {what} there: {os_reason(exc)}") from None
    if info is not None:
        if _is_devnull(info):
            return OutputTarget(name, Path(os.devnull), discard=True, format=None)
        if stat.S_ISDIR(info.st_mode):
            raise UsageError(
                f"{name}: is a directory; give a file name for the {what}, e.g. {option} {os.path.join(name, example)}"
            )
        if not stat.S_ISREG(info.st_mode):
            raise UsageError(
                f"{name}: not a regular file (a pipe, a device or a socket); give a file name for the {what}"
            )
        for path, description in protected:
            try:
                if _same_file(info, os.stat(path)):
                    raise UsageError(
                        f"{name}: is {description} ({path}); writing the {what} would "
                        f"destroy it: give another file name"
                    )
            except (OSError, ValueError):  # a protected file that is not there (or no file name)
                continue
    for candidate in (Path(name), real):
        for suffix, description in _SOURCE_SUFFIXES.items():
            if candidate.name.lower().endswith(suffix):
                raise UsageError(
                    f"{name}: names {description} ({candidate.name}); writing the {what} "
                    f"would destroy it: give another file name, e.g. {option} {example}"
                )
    fmt: str | None = None
    if formats is not None:
        ext = Path(name).suffix.lower().lstrip(".")
        choices = ", ".join(f".{f}" for f in formats)
        if not ext:
            raise UsageError(f"{name}: no extension to tell the {what}'s format; give a name ending in {choices}")
        if ext not in formats:
            raise UsageError(f"{name}: cannot write a {what} as .{ext}; give a name ending in {choices}")
        fmt = ext
    directory = real.parent
    if not directory.is_dir():
        if os.path.islink(name):  # a dangling link into a directory that is not there
            raise UsageError(f"{name}: links to {real}, in no such directory; create {str(directory)!r} first")
        raise UsageError(f"{name}: no such directory {str(Path(name).parent)!r}; create it first")
    try:  # the one sure test that the file can be created there (read-only mounts, permissions)
        fd, probe = tempfile.mkstemp(dir=directory, prefix=f".{real.name}.", suffix=".probe")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise UsageError(f"{name}: cannot write the {what} in {str(directory)!r}: {os_reason(exc)}") from None
    return OutputTarget(name, real, format=fmt)


def distinct_targets(targets: Sequence[tuple[OutputTarget, str]]) -> None:
    """Refuse two outputs (``(target, "--log")`` pairs) that would write one file."""
    for i, (a, option_a) in enumerate(targets):
        for b, option_b in targets[i + 1 :]:
            if a.discard or b.discard:
                continue
            same = a.path == b.path
            if not same:
                try:
                    same = _same_file(os.stat(a.path), os.stat(b.path))
                except OSError:
                    same = False
            if same:
                raise UsageError(
                    f"{option_a} {a.name} and {option_b} {b.name} name the same file; give each its own name"
                )


@contextmanager
def replacing(target: Path, what: str = "file", *, suffix: str = ".tmp") -> Iterator[Path]:
    """A temporary file beside ``target`` for a writer that wants a path (matplotlib):
    yields its path; when the block ends without error the file is fsynced, given the
    mode ``target`` has (or would get) and renamed over ``target``. On any error it is
    removed and ``target`` is untouched; an OSError becomes a UsageError naming ``what``.
    ``suffix`` ends the temporary name (``.png``: writers that choose the format by it).
    """
    directory = target.parent if str(target.parent) else Path(".")
    try:
        fd, tmp_name = tempfile.mkstemp(dir=directory, prefix=f".{target.name}.", suffix=suffix)
        os.close(fd)
    except OSError as exc:
        raise UsageError(f"{target}: cannot write the {what}: {os_reason(exc)}") from None
    tmp = Path(tmp_name)
    try:
        yield tmp
        os.chmod(tmp, file_mode(target))
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, target)
    except BaseException as exc:  # a full disk, a writer's error, or Ctrl-C: never leave the tmp file
        tmp.unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise UsageError(f"{target}: cannot write the {what}: {os_reason(exc)}") from None
        raise
    fsync_directory(directory)
