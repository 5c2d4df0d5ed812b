"""The user's cache: numbers and tables a start-up would otherwise compute again.

One rule for every cache file rrl keeps (the parser's tables, the force-loop design,
the servo's step maps, the workpiece's profile table), written down here once:

- where: the directory ``RRL_CACHE`` names, else ``$XDG_CACHE_HOME/rrl``, else
  ``~/.cache/rrl``; ``RRL_CACHE=off`` (or ``0``, ``no``, ``false``) turns the cache
  off; no absolute home directory means no cache (never one in the working directory);
- the directory is made private (mode 0700);
- a file is named by a digest of everything its contents come from (the exact inputs
  and the versions of the code and libraries that computed them), so an upgrade or an
  edit never meets stale numbers;
- a file another user owns is neither used nor replaced; a damaged, unreadable or
  foreign-format file is computed again and replaced;
- a directory or file that cannot be written is no error: the value is computed.

Files are data (JSON or numpy's .npz loaded without pickles); the one exception is
lark's table cache, which lark reads with pickle itself (rrl.lang.parser keeps it to
the user's own files in the private directory, which is why the ownership rule exists).
docs/reliability.md ("Caches") is the user's account of this.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import importlib.util
import io
import os
import sys
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

#: The environment variable that moves the cache (a directory) or turns it off (``off``).
CACHE_ENV = "RRL_CACHE"
_OFF = ("off", "0", "no", "false")
_ARRAYS_LIMIT_BYTES = 1 << 22


def cache_dir() -> Path | None:
    """The cache directory, or None for no cache (``RRL_CACHE=off``, no absolute home)."""
    setting = os.environ.get(CACHE_ENV, "")
    if setting.lower() in _OFF:
        return None
    if setting:
        return Path(setting)
    base = Path(os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"))
    return base / "rrl" if base.is_absolute() else None


def cache_file(kind: str, made_of: str, suffix: str, digits: int = 24) -> Path | None:
    """The cache file ``KIND-DIGEST.SUFFIX`` for contents made of ``made_of`` (the exact
    inputs and code versions, as text), or None when there is no cache."""
    directory = cache_dir()
    if directory is None:
        return None
    digest = hashlib.sha256(made_of.encode("utf-8")).hexdigest()[:digits]
    return directory / f"{kind}-{digest}.{suffix}"


def owned(path: Path) -> bool:
    """Whether ``path`` exists and is this user's own (another user's is neither used nor
    replaced: for lark's pickles, loading it would run their code)."""
    try:
        info = path.stat()
    except OSError:
        return False
    return not hasattr(os, "getuid") or info.st_uid == os.getuid()


def writable(path: Path) -> bool:
    """Make the private directory of the cache file ``path``; whether the file may be
    written there (the directory exists, the file is missing or the user's own)."""
    try:
        path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    except OSError:
        return False
    return not path.exists() or owned(path)


def read(path: Path, what: str, limit: int) -> bytes | None:
    """The bytes of the user's own cache file ``path``, or None (missing, another user's,
    not a regular file, larger than ``limit``, unreadable)."""
    from rrl.errors import RRLError
    from rrl.files import read_user_file

    if not owned(path):
        return None
    try:
        return read_user_file(path, what, limit=limit)
    except (RRLError, OSError):
        return None


def write(path: Path, data: str | bytes) -> None:
    """Replace the cache file ``path`` atomically; a cache that cannot be written (a
    read-only home, another user's file) is no error: the value is computed next time."""
    from rrl.errors import RRLError
    from rrl.files import atomic_write

    if not writable(path):
        return
    with contextlib.suppress(OSError, RRLError):
        atomic_write(path, data)


@functools.lru_cache(maxsize=16)
def code_versions(*sources: str) -> str:
    """What computed values depend on beside their inputs: the Python, numpy and scipy
    versions and the bytes of the source files ``sources`` (the modules that compute).
    scipy's version is read from its files, without importing scipy."""
    parts = [repr(tuple(sys.version_info[:3])), np.__version__]
    files = list(sources)
    scipy_spec = importlib.util.find_spec("scipy")
    if scipy_spec is not None and scipy_spec.origin:
        files.append(os.path.join(os.path.dirname(scipy_spec.origin), "version.py"))
    for source in files:
        try:
            parts.append(hashlib.sha256(Path(source).read_bytes()).hexdigest())
        except OSError:
            parts.append(f"unreadable {source}")
    return "\n".join(parts)


def cached_arrays(
    kind: str, made_of: str, inputs: tuple, compute: Callable[[], tuple[np.ndarray, ...]]
) -> tuple[np.ndarray, ...]:
    """``compute()`` (float arrays), from the cache file of ``kind`` when it holds them for
    ``inputs`` and ``made_of`` (see :func:`code_versions`), else computed and stored.

    The file is numpy's .npz, loaded without pickles, with the inputs' repr inside (a
    digest collision or a file renamed by hand is recomputed, not trusted); the arrays come
    back as computed, to the bit. ``inputs`` must have an exact repr (floats, ints,
    strings, tuples, dataclasses of those)."""
    inputs_text = repr(inputs)
    path = cache_file(kind, f"{made_of}\n{kind}\n{inputs_text}", "npz")
    if path is None:
        return compute()
    data = read(path, f"{kind} cache", _ARRAYS_LIMIT_BYTES)
    if data is not None:
        try:
            with np.load(io.BytesIO(data), allow_pickle=False) as stored:
                if str(stored["inputs"]) == inputs_text:
                    count = int(stored["count"])
                    return tuple(np.array(stored[f"a{i}"], dtype=float) for i in range(count))
        except (ValueError, TypeError, KeyError, OSError, EOFError, zipfile.BadZipFile):
            pass  # damaged or of another format: computed again below
    arrays = compute()
    buffer = io.BytesIO()
    named = {f"a{i}": np.asarray(a, dtype=float) for i, a in enumerate(arrays)}
    np.savez(buffer, inputs=np.array(inputs_text), count=np.array(len(arrays)), **named)  # type: ignore[arg-type]  # numpy's stubs take the keywords as one positional array
    write(path, buffer.getvalue())
    return arrays
