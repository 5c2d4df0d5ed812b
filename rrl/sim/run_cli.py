"""``rrl run FILE [--cell CELL] [--set KEY=VALUE ...] [--log OUT.csv] [--plot OUT.png] [--html OUT.html] [--quiet]``.

The run is always reported. The log, plot and replay page names are checked before the run
(rrl.files.output_target: not the program, not its cell, no program or cell name, not a
pipe or device, a plot format rrl writes, a directory that exists and can be written
in), so a run of minutes is never thrown away for a bad name; the files are written
atomically after the run, and a file that still cannot be written is reported after the
run's summary and faults. Ctrl-C stops the robot (it holds 0.1 s) and ends the run as
its end would: the summary, the log and the plot up to the stop, exit code 130. Exit
code: 2 for a fault, else 130 after Ctrl-C, else 2 if an output was not written, else 0
(docs/reliability.md).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, TextIO

from rrl.cli import add_cell_arguments
from rrl.errors import EXIT_FAULT, EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE, RRLError, UsageError, render
from rrl.files import (
    HTML_FORMATS,
    PLOT_FORMATS,
    OutputTarget,
    distinct_targets,
    os_reason,
    output_target,
    replacing,
)

if TYPE_CHECKING:
    from rrl.sim.run import RunResult


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", help="the RRL program to run")
    add_cell_arguments(parser, "FILE", overrides="workpiece.stiffness=4")
    parser.add_argument("--log", metavar="OUT.csv", help="write one row per 10 ms force-loop sample (CSV)")
    parser.add_argument(
        "--plot", metavar="OUT.png", help="draw normal force and wrist torques against time (.png, .pdf or .svg)"
    )
    parser.add_argument(
        "--html",
        metavar="OUT.html",
        help="write a replay page: the robot in 3D through the run beside the plot (.html)",
    )
    parser.add_argument("--quiet", action="store_true", help="print no trace, only the summary and faults")


class _Trace:
    """Standard output for the trace and the summary. A write that fails (the reader of a
    pipe went away, a full disk, a closed descriptor) stops the printing, not the run,
    when files are still to be written; the error is raised after the run is reported."""

    def __init__(self, stream: TextIO, keep_running: bool) -> None:
        self.stream = stream
        self.keep_running = keep_running
        self.error: OSError | None = None

    def line(self, text: str) -> None:
        if self.error is not None:
            return
        try:
            self.stream.write(text + "\n")
        except OSError as exc:
            self._failed(exc)

    def flush(self) -> None:
        if self.error is not None:
            return
        try:
            self.stream.flush()
        except OSError as exc:
            self._failed(exc)

    def _failed(self, exc: OSError) -> None:
        self.error = exc
        if not self.keep_running:
            raise exc


def check_targets(args: argparse.Namespace) -> tuple[OutputTarget | None, OutputTarget | None]:
    """The checked --log and --plot targets (None where not given); UsageError otherwise."""
    targets = check_all_targets(args)
    return targets["log"], targets["plot"]


def check_all_targets(args: argparse.Namespace) -> dict[str, OutputTarget | None]:
    """The checked --log, --plot and --html targets by output name (None where not
    given), distinct from each other; UsageError otherwise."""
    from rrl.cell import cell_path_for

    program = Path(args.file)
    protected: list[tuple[str | Path, str]] = [(program, "the program")]
    try:
        cell = cell_path_for(program, args.cell)
    except (OSError, ValueError):
        cell = None
    if cell is not None:
        protected.append((cell, "the program's cell file"))
    log = plot = None
    if args.log is not None:
        log = output_target(args.log, "--log", "log", protected=protected, example="out.csv")
    if args.plot is not None:
        plot = output_target(args.plot, "--plot", "plot", formats=PLOT_FORMATS, protected=protected, example="out.png")
    page = None
    if getattr(args, "html", None) is not None:
        page = output_target(
            args.html, "--html", "replay page", formats=HTML_FORMATS, protected=protected, example="out.html"
        )
    given = [(t, option) for t, option in ((log, "--log"), (plot, "--plot"), (page, "--html")) if t is not None]
    distinct_targets(given)
    return {"log": log, "plot": plot, "html": page}


def write_plot(result: RunResult, target: OutputTarget) -> None:
    """The Fig. 9 plot to ``target``, atomically, in the format its extension names."""
    from rrl.sim.plot import forces_figure, plot_forces

    if target.format in (None, "png"):
        plot_forces(result, target.path)  # atomic (rrl.files.atomic_write)
        return
    import matplotlib

    # No dates and fixed SVG ids: the same run gives the same file.
    metadata = {"Date": None} if target.format == "svg" else {"CreationDate": None}
    with matplotlib.rc_context({"svg.hashsalt": "rrl"}):
        figure = forces_figure(result)
        with replacing(target.path, "plot", suffix=f".tmp.{target.format}") as tmp:
            figure.savefig(tmp, format=target.format, metadata=metadata)


def write_page(result: RunResult, target: OutputTarget) -> None:
    """The replay page (rrl.view.page) to ``target``, atomically."""
    from rrl.view.page import write_replay_page

    write_replay_page(result, target.path)


def _not_written(target: OutputTarget, what: str, error: RRLError | OSError) -> UsageError:
    """The error of an output that could not be written, under the name the user gave
    (the writers name the file they wrote: a symlink's target)."""
    reason = os_reason(error) if isinstance(error, OSError) else str(error).rsplit(": ", 1)[-1]
    return UsageError(f"{target.name}: cannot write the {what}: {reason}")


def run(args: argparse.Namespace) -> int:
    from rrl.sim.run import run_file, write_log_csv

    targets = check_all_targets(args)
    log, plot, page = targets["log"], targets["plot"], targets["html"]
    trace = _Trace(sys.stdout, keep_running=any(t is not None for t in targets.values()))
    from rrl.cell import command_line_overrides  # errors name the layer "--set"

    overrides = command_line_overrides(args.overrides)
    result = run_file(args.file, args.cell, overrides, on_trace=None if args.quiet else trace.line, ctrl_c_stops=True)
    # The log and the plot are written also after a fault or a Ctrl-C stop: they show
    # what led to it.
    not_written: list[RRLError] = []
    writers: list[tuple[OutputTarget | None, str, Callable[[OutputTarget], None]]] = [
        (log, "log", lambda target: write_log_csv(result, target.path)),
        (plot, "plot", lambda target: write_plot(result, target)),
        (page, "replay page", lambda target: write_page(result, target)),
    ]
    for target, what, write in writers:
        if target is None or target.discard:
            continue
        try:
            write(target)
        except (UsageError, OSError) as error:  # OSError: a writer's own I/O outside rrl.files
            not_written.append(_not_written(target, what, error))
    trace.line(result.summary())
    trace.flush()
    for fault in result.faults:
        print(render(fault), file=sys.stderr)
    for unwritten in not_written:
        print(render(unwritten), file=sys.stderr)
    if trace.error is not None:
        raise trace.error
    if result.faults:
        return EXIT_FAULT
    if result.stopped_s is not None:
        return EXIT_INTERRUPTED
    return EXIT_USAGE if not_written else EXIT_OK
