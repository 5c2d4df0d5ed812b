"""``rrl run FILE [--cell CELL] [--set KEY=VALUE ...] [--log OUT.csv] [--plot OUT.png] [--quiet]``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rrl.errors import EXIT_FAULT, EXIT_OK, render


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", help="the RRL program to run")
    parser.add_argument("--cell", metavar="CELL", help="cell file (default: FILE's .cell.toml beside it, else the built-in cell)")
    parser.add_argument(
        "--set", metavar="KEY=VALUE", action="append", default=[], dest="overrides",
        help="override a cell key, e.g. --set workpiece.stiffness=4 (repeatable)",
    )  # fmt: skip
    parser.add_argument("--log", metavar="OUT.csv", help="write one row per 10 ms force-loop sample")
    parser.add_argument("--plot", metavar="OUT.png", help="draw normal force and wrist torques against time")
    parser.add_argument("--quiet", action="store_true", help="print no trace, only the summary and faults")


def run(args: argparse.Namespace) -> int:
    from rrl.sim.run import run as run_program
    from rrl.sim.run import write_log_csv

    def show(line: str) -> None:
        print(line, flush=False)

    result = run_program(Path(args.file), args.cell, args.overrides, on_trace=None if args.quiet else show)
    # The log and the plot are written also after a fault: they show what led to it.
    if args.log:
        write_log_csv(result, args.log)
    if args.plot:
        from rrl.sim.plot import plot_forces

        plot_forces(result, args.plot)
    print(result.summary())
    sys.stdout.flush()
    for fault in result.faults:
        print(render(fault), file=sys.stderr)
    return EXIT_FAULT if result.faults else EXIT_OK
