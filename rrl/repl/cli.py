"""``rrl repl [PROGRAM.rrl] [--cell CELL]``: the teach session.

On a terminal it runs the prompt-toolkit front end (:mod:`rrl.repl.terminal`). When
standard input or output is not a terminal (``rrl repl < session.txt``) it reads one
command per line, echoes it after the prompt (``rrl> LIST``) and prints the result, with
no screen control; questions get their documented default answers. The exit status is
0 at EXIT or the end of input, also after errors it reported; a cell file that cannot be
used stops it before it starts (exit 1 or 2, as for ``rrl run``); a closed standard
input is a usage error (exit 2).
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from collections.abc import Callable, Iterable, Iterator
from typing import TYPE_CHECKING, BinaryIO

from rrl.cli import add_cell_arguments
from rrl.errors import EXIT_OK, UsageError

if TYPE_CHECKING:
    from rrl.repl.session import TeachSession

PROMPT = "rrl> "
#: A typed line is a statement or a command: far below this. A longer "line" is not a
#: session text (``rrl repl < /dev/zero``): reading stops there instead of filling memory.
MAX_INPUT_LINE_BYTES = 64 * 1024


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "program",
        nargs="?",
        metavar="PROGRAM.rrl",
        help="program to load (a file that does not exist yet is the name SAVE writes)",
    )
    add_cell_arguments(parser, "PROGRAM")
    parser.add_argument(
        "--view",
        action="store_true",
        help="show the robot in a browser as it moves (a live view on localhost; needs pip install -e '.[view]')",
    )
    parser.add_argument(
        "--view-port",
        metavar="PORT",
        type=int,
        default=None,
        help="the live view's port (default 8080, or the next free one)",
    )


class InputTooLong(Exception):
    """A line of piped input over MAX_INPUT_LINE_BYTES."""


def input_lines(stream: BinaryIO, limit: int = MAX_INPUT_LINE_BYTES) -> Iterator[str]:
    """The lines of a byte stream, decoded as UTF-8; bytes that are not UTF-8 are kept
    as surrogates (the session names them). Raises InputTooLong for a line over
    ``limit`` bytes, after at most ``limit + 1`` bytes of it were read."""
    while True:
        raw = stream.readline(limit + 1)
        if not raw:
            return
        if len(raw) > limit and not raw.endswith(b"\n"):
            raise InputTooLong
        yield raw.decode("utf-8", errors="surrogateescape").rstrip("\r\n")


def run_lines(session: TeachSession, lines: Iterable[str], write: Callable[[str], None]) -> int:
    """The reader for input that is not a terminal: each line echoed after the prompt,
    then its output; at the end of input the session quits as after EXIT.

    A Ctrl-C that comes while no command runs (just after one that stopped the robot,
    say) does not end the session: it is said, and the next line is read."""
    with _ctrl_c_between_commands() as presses:
        banner = session.start()
        if banner:
            write(banner)
        iterator = iter(lines)
        while True:
            try:
                raw = next(iterator)
            except StopIteration:
                break
            except InputTooLong:
                write(
                    f"rrl: an input line longer than {MAX_INPUT_LINE_BYTES} bytes: this is not a session "
                    "text; reading stops here"
                )
                break
            if presses[0]:
                write("Ctrl-C: no command was running (EXIT or the end of input quits)")
                presses[0] = 0
            line = raw.rstrip("\r\n")
            write(PROMPT + line)
            out = session.execute(line)
            if out:
                write(out)
            if session.finished:
                return EXIT_OK
        out = session.end_of_input()
        if out:
            write(out)
    return EXIT_OK


class _ctrl_c_between_commands:
    """While the piped session runs, a Ctrl-C outside a command is counted, not raised
    (the session's own handler makes a Ctrl-C during a command stop the robot)."""

    def __enter__(self) -> list[int]:
        self.presses = [0]
        self.previous = None
        if threading.current_thread() is threading.main_thread():

            def count(signum: int, frame: object) -> None:
                self.presses[0] += 1

            self.previous = signal.signal(signal.SIGINT, count)
        return self.presses

    def __exit__(self, *exc: object) -> None:
        if self.previous is not None:
            signal.signal(signal.SIGINT, self.previous)


def run(args: argparse.Namespace) -> int:
    from rrl.repl.session import TeachSession

    if sys.stdin is None:
        raise UsageError(
            "standard input is closed: rrl repl reads its commands from it "
            "(type them on a terminal, or give a file: rrl repl < session.txt)"
        )
    if sys.stdout is None or not hasattr(sys.stdout, "isatty"):
        raise UsageError("standard output is closed: rrl repl writes its answers to it")
    if getattr(args, "view", False):
        return _run_with_view(args)
    interactive = sys.stdin.isatty() and sys.stdout.isatty()
    if interactive:
        from rrl.repl.terminal import run_terminal

        return run_terminal(args.program, args.cell)
    session = TeachSession(args.program, args.cell)
    return _run_piped(session)


def _run_with_view(args: argparse.Namespace) -> int:
    """The session with a live view (rrl.view.live) following its robot; the view's
    address is printed first, and the view stops when the session ends."""
    from rrl.repl.session import TeachSession
    from rrl.view.live import DEFAULT_PORT, start_live_view

    port = DEFAULT_PORT if args.view_port is None else args.view_port
    if not 0 < port < 65536:
        raise UsageError(f"--view-port {port}: a port is 1 to 65535, e.g. --view-port {DEFAULT_PORT}")
    session = TeachSession(args.program, args.cell)  # a bad cell stops here, before a server starts
    view = start_live_view(port)
    try:
        session.on_tick = view.follow
        view.follow(session.controller)
        print(f"live view: {view.address} (open it in a browser; it follows JOG, MOVE and RUN)", flush=True)
        if sys.stdin.isatty() and sys.stdout.isatty():
            from rrl.repl.terminal import run_terminal

            code = run_terminal(args.program, args.cell, session=session)
        else:
            code = _run_piped(session)
    finally:
        view.close()
    if view.error is not None:
        print(f"rrl: {view.error}", file=sys.stderr)
    return code


def _run_piped(session: TeachSession) -> int:
    reconfigure = getattr(sys.stdout, "reconfigure", None)
    if reconfigure is not None:
        reconfigure(errors="backslashreplace")  # a typed byte that is not UTF-8 is shown, not fatal

    def write(text: str) -> None:
        print(text, flush=True)

    stream = getattr(sys.stdin, "buffer", None)
    if stream is None:  # a text stream (tests replace sys.stdin with io.StringIO)
        return run_lines(session, sys.stdin, write)
    return run_lines(session, input_lines(stream), write)
