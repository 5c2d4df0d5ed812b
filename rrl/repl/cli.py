"""``rrl repl [PROGRAM.rrl] [--cell CELL]``: the teach session.

On a terminal it runs the prompt-toolkit front end (:mod:`rrl.repl.terminal`). When
standard input or output is not a terminal (``rrl repl < session.txt``) it reads one
command per line, echoes it after the prompt (``rrl> LIST``) and prints the result, with
no screen control; questions get their documented default answers. The exit status is
0 at EXIT or the end of input, also after errors it reported; a cell file that cannot be
used stops it before it starts (exit 1 or 2, as for ``rrl run``).
"""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING, Callable, Iterable

from rrl.errors import EXIT_OK

if TYPE_CHECKING:
    from rrl.repl.session import TeachSession

PROMPT = "rrl> "


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("program", nargs="?", metavar="PROGRAM.rrl",
                        help="program to load (a file that does not exist yet is the name SAVE writes)")
    parser.add_argument("--cell", metavar="CELL",
                        help="cell file (default: PROGRAM's .cell.toml beside it, else the built-in cell)")


def run_lines(session: "TeachSession", lines: Iterable[str], write: Callable[[str], None]) -> int:
    """The reader for input that is not a terminal: each line echoed after the prompt,
    then its output; at the end of input the session quits as after EXIT."""
    banner = session.start()
    if banner:
        write(banner)
    for raw in lines:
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


def run(args: argparse.Namespace) -> int:
    from rrl.repl.session import TeachSession

    interactive = sys.stdin.isatty() and sys.stdout.isatty()
    if interactive:
        from rrl.repl.terminal import run_terminal

        return run_terminal(args.program, args.cell)
    session = TeachSession(args.program, args.cell)

    def write(text: str) -> None:
        print(text, flush=True)

    return run_lines(session, sys.stdin, write)
