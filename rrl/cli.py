"""The ``rrl`` command line (also ``python -m rrl``).

Each subcommand is one :class:`Command` in :data:`COMMANDS`: its name, a one-line help,
a function adding its arguments to an argparse sub-parser, and a function running it
that returns the exit code. A module providing a subcommand adds one entry here (import
its module lazily inside ``run`` so ``rrl check`` stays fast).

Errors: subcommands raise :class:`rrl.errors.RRLError`; :func:`main` renders it to
stderr once (:func:`report`) and returns ``error.exit_code``. Exit codes: 0 success,
1 user error (a program that fails checking, a bad cell file), 2 usage or I/O error
(bad command line, missing or unreadable file, an output that cannot be written, stdout
or stderr full or closed) or a robot fault, 3 an internal error (a defect of rrl: one
line names it, the traceback goes to a file in the temporary directory, never to the
screen: :func:`internal_error`), 130 interrupted (Ctrl-C), 141 broken pipe (the reader
of stdout went away; no message, as other Unix tools). docs/reliability.md.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import os
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, NoReturn

from rrl import __version__
from rrl.errors import (
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_USAGE,
    EXIT_USER_ERROR,
    RRLError,
    UsageError,
    render,
    render_diagnostic,
)
from rrl.files import os_reason

if TYPE_CHECKING:
    from _typeshed import SupportsWrite

EXIT_INTERNAL_ERROR = 3  # a defect of rrl: neither the user's program, cell nor command line
EXIT_BROKEN_PIPE = 141

#: Where a defect of rrl is reported (said with every internal error).
REPORT_TO = "the rrl developers (an issue on the project's tracker), with the command line and that file"


@dataclass(frozen=True)
class Command:
    """One subcommand of ``rrl``."""

    name: str
    help: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]


class _ArgumentParser(argparse.ArgumentParser):
    """argparse that raises UsageError instead of printing and exiting."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{message} (see '{self.prog} --help')")

    def _print_message(self, message: str, file: SupportsWrite[str] | None = None) -> None:
        # argparse drops an OSError here: `rrl --help > /dev/full` would exit 0 with no help.
        if message:
            (file or sys.stderr).write(message)


def report(error: RRLError) -> None:
    """Write an error, with all its diagnostics, to stderr. The one place errors print."""
    print(render(error), file=sys.stderr)


# ---------------------------------------------------------------- rrl check


def add_cell_arguments(
    parser: argparse.ArgumentParser, program: str, *, overrides: str | None = None, where: str = ""
) -> None:
    """``--cell`` and, when ``overrides`` gives its help's example, ``--set``: the one
    declaration of the options that choose a command's cell (docs/cell.md, "Which cell
    a run uses"). ``program``: how the command's help names its program argument;
    ``where``: where the override applies, in its help (" in every run")."""
    parser.add_argument(
        "--cell", metavar="CELL", help=f"cell file (default: {program}'s .cell.toml beside it, else the built-in cell)"
    )
    if overrides is not None:
        parser.add_argument(
            "--set", metavar="KEY=VALUE", action="append", default=[], dest="overrides",
            help=f"override a cell key{where}, e.g. --set {overrides} (repeatable)",
        )  # fmt: skip


def _check_one(path: str, cell: str | None, overrides: Sequence[str]) -> int:
    from rrl.cell import cell_for_program, command_line_overrides
    from rrl.lang import check_in_cell, parse, read_source

    source = read_source(path)
    program = parse(source)
    # The cell rrl run would use, read as rrl run reads it: both give one answer.
    diagnostics = check_in_cell(program, cell_for_program(path, cell, command_line_overrides(overrides)))
    for diag in diagnostics:
        print(render_diagnostic(diag, source), file=sys.stderr)
    return EXIT_USER_ERROR if any(d.severity == "error" for d in diagnostics) else EXIT_OK


def _add_check_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("files", nargs="+", metavar="FILE", help="RRL program files")
    add_cell_arguments(parser, "FILE", overrides="sensor.range=500")


def _run_check(args: argparse.Namespace) -> int:
    status = EXIT_OK
    for path in args.files:
        try:
            status = max(status, _check_one(path, args.cell, args.overrides))
        except RRLError as error:  # report it and go on with the next file
            report(error)
            status = max(status, error.exit_code)
    return status


def _add_run_arguments(parser: argparse.ArgumentParser) -> None:
    from rrl.sim.run_cli import add_arguments

    add_arguments(parser)


def _run_run(args: argparse.Namespace) -> int:
    from rrl.sim.run_cli import run

    return run(args)


def _add_design_arguments(parser: argparse.ArgumentParser) -> None:
    from rrl.control.design_cli import add_arguments

    add_arguments(parser)


def _run_design(args: argparse.Namespace) -> int:
    from rrl.control.design_cli import run

    return run(args)


COMMANDS: list[Command] = [
    Command(
        "check",
        "check programs for errors without running them (exit 0: good, 1: errors)",
        _add_check_arguments,
        _run_check,
    ),
    Command(
        "run",
        "run a program on the virtual RIKO 106 (exit 0: done, 1: program errors, 2: robot fault)",
        _add_run_arguments,
        _run_run,
    ),
    Command(
        "design",
        "design the force loop by discrete root locus: critical and design gains",
        _add_design_arguments,
        _run_design,
    ),
    Command(
        "sweep",
        "run a program over a grid of cell keys and seeds, locally or on a Dask cluster: DIR/results.csv",
        lambda parser: __import__("rrl.sweep_cli", fromlist=["add_arguments"]).add_arguments(parser),
        lambda args: __import__("rrl.sweep_cli", fromlist=["run"]).run(args),
    ),
    Command(
        "repl",
        "interactive teach session on the virtual RIKO 106 (reads commands from a pipe too)",
        lambda parser: __import__("rrl.repl.cli", fromlist=["add_arguments"]).add_arguments(parser),
        lambda args: __import__("rrl.repl.cli", fromlist=["run"]).run(args),
    ),
]


# ---------------------------------------------------------------- main


def build_parser(commands: Sequence[Command] | None = None, only: str | None = None) -> argparse.ArgumentParser:
    """The argument parser. ``only``: the subcommand being run; the others get their
    name and help but not their arguments (adding those imports their modules:
    ``rrl run`` would pay for the teach session's prompt-toolkit and more)."""
    parser = _ArgumentParser(prog="rrl", description="RRL interpreter and virtual RIKO 106 controller")
    parser.add_argument("--version", action="version", version=f"rrl {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_ArgumentParser)
    for command in COMMANDS if commands is None else commands:
        p = sub.add_parser(command.name, help=command.help, description=command.help)
        if only is None or command.name == only:
            command.add_arguments(p)
        p.set_defaults(run=command.run)
    return parser


def _subcommand(argv: Sequence[str]) -> str:
    """The subcommand named in argv: its first word that is not an option ("" if none)."""
    for word in argv:
        if not word.startswith("-"):
            return word
    return ""


class _ClosedStream:
    """Stands in for a standard stream whose descriptor was closed when rrl started
    (``rrl run p.rrl >&-``): Python then leaves ``sys.stdout`` None and ``print`` would
    write nothing, or, for stderr, to stdout. Writing to stdout fails as a write to a
    closed descriptor fails; writing to stderr is dropped (there is nowhere to tell)."""

    def __init__(self, fails: bool) -> None:
        self.fails = fails

    def write(self, text: str) -> int:
        if self.fails:
            raise OSError(errno.EBADF, "standard output is closed")
        return len(text)

    def flush(self) -> None:
        pass


def _guard_standard_streams() -> None:
    """Hold descriptors 0, 1 and 2 open (on /dev/null where they were closed) so no file
    rrl opens later takes their number and receives what is meant for a terminal."""
    for fd in (0, 1, 2):
        try:
            os.fstat(fd)
        except OSError:
            try:
                null = os.open(os.devnull, os.O_RDWR)
                if null != fd:
                    os.dup2(null, fd)
                    os.close(null)
            except OSError:
                pass
    if sys.stdout is None:
        sys.stdout = _ClosedStream(fails=True)
    if sys.stderr is None:
        sys.stderr = _ClosedStream(fails=False)


def _discard_stream(fd: int) -> None:
    """Point ``fd`` at /dev/null, so what Python still has buffered for it is flushed
    there at exit instead of failing a second time with a traceback."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, fd)
        os.close(devnull)
    except OSError:
        pass


#: errno values of a write to a standard stream that cannot go on.
_STREAM_ERRORS = {errno.ENOSPC, errno.EBADF, errno.EIO, errno.EPIPE, errno.EDQUOT, errno.EFBIG, errno.EAGAIN}


def _stream_failure(exc: OSError) -> int:
    """One line on stderr (if it can still be written) for a standard stream that could
    not be written (or, failing that, any other system error); the exit code."""
    _discard_stream(1)
    reason = os_reason(exc)
    if exc.errno in _STREAM_ERRORS or exc.errno is None:
        line = f"rrl: error: cannot write the output: {reason}"
    else:
        line = f"rrl: error: {exc.filename + ': ' if exc.filename else ''}{reason}"
    try:
        sys.stderr.write(line + "\n")
        sys.stderr.flush()
    except (OSError, ValueError):
        _discard_stream(2)
    return EXIT_USAGE


def write_traceback(error: BaseException) -> Path | None:
    """The traceback of ``error`` in a new file of the temporary directory (a name of its
    own, created exclusively: nothing of the user's is overwritten); its path, or None
    when it cannot be written."""
    import tempfile
    import traceback

    text = f"rrl {__version__}\nargv: {sys.argv!r}\n\n" + "".join(traceback.format_exception(error))
    try:
        fd, name = tempfile.mkstemp(prefix="rrl-internal-error-", suffix=".txt")
        with os.fdopen(fd, "w", encoding="utf-8", errors="backslashreplace") as out:
            out.write(text)
    except OSError:
        return None
    return Path(name)


def internal_error(error: Exception) -> int:
    """Report a defect of rrl (an exception that is not an RRLError) in one line on
    stderr, ``rrl: internal error: <type>: <message>``, with where the traceback was
    written and where to report it; EXIT_INTERNAL_ERROR. Never a traceback on screen."""
    message = str(error)
    if len(message) > 300:
        message = message[:297] + "..."
    path = write_traceback(error)
    where = f"the traceback is in {path}" if path is not None else "the traceback could not be written"
    print(
        f"rrl: internal error: {type(error).__name__}: {message}\n"
        f"  this is a defect of rrl, not of your program or cell; {where}: please report it to {REPORT_TO}",
        file=sys.stderr,
    )
    return EXIT_INTERNAL_ERROR


def main(argv: list[str] | None = None) -> int:
    """Run ``rrl`` with ``argv`` (default: sys.argv[1:]); return the exit code."""
    _guard_standard_streams()
    try:
        try:
            words = sys.argv[1:] if argv is None else argv
            parser = build_parser(only=_subcommand(words))
            try:
                args = parser.parse_args(words)
            except SystemExit as exit_:  # --help, --version
                args = None
                status = exit_.code if isinstance(exit_.code, int) else EXIT_OK
            if args is None:
                pass
            elif getattr(args, "run", None) is None:
                parser.print_usage(sys.stderr)
                status = EXIT_USAGE
            else:
                status = int(args.run(args))
        except RRLError as error:
            report(error)
            status = error.exit_code
        except OSError:  # a standard stream that cannot be written: below
            raise
        except Exception as error:  # a defect of rrl: one line, no traceback (exit 3)
            status = internal_error(error)
        # Flushed here, not at exit: a full disk or a closed pipe is then reported.
        sys.stdout.flush()
        sys.stderr.flush()
        return status
    except KeyboardInterrupt:
        with contextlib.suppress(OSError, ValueError):
            print("rrl: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # the reader went away (rrl run ... | head -1): end quietly
        _discard_stream(1)
        return EXIT_BROKEN_PIPE
    except OSError as exc:
        # Files go through rrl.files, which raises UsageError: what is left is stdout or
        # stderr on a full device, or closed.
        return _stream_failure(exc)


if __name__ == "__main__":
    sys.exit(main())
