"""``rrl.run_file`` / ``rrl.run_text``: check a program against its cell, run it on a
fresh virtual controller, return the :class:`RunResult` (the Python API, docs/api.md).

One path for every run: :func:`rrl.lang.check_in_cell` checks, :func:`execute` runs a
checked program on an interpreter and returns the result whose :meth:`RunResult.summary`
both ``rrl run`` and the teach session's RUN print.
"""

from __future__ import annotations

import functools
import signal
import threading
from collections.abc import Callable, Iterable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rrl.cell import Cell, Override, cell_for_program, load_cell
from rrl.errors import RobotFault, Source, SourceError, UsageError
from rrl.files import replacing
from rrl.lang import ast, check_in_cell, read_source
from rrl.lang.parser import parse
from rrl.sim import motions
from rrl.sim.controller import LOG_COLUMNS, Controller, StopRequested
from rrl.sim.interpreter import FtrackSummary, Interpreter

# After a user stop (Ctrl-C) the robot holds this long, so that it is at rest at the end
# of the log (the teach session holds as long after its Ctrl-C stop).
STOP_HOLD_S = 0.1


@dataclass
class RunResult:
    """What a run did. ``log`` maps every LOG_COLUMNS name to a numpy array (one row per
    10 ms force-loop sample); ``trace`` holds one line per executed statement."""

    source: Source
    cell: Cell
    log: dict[str, np.ndarray]
    trace: list[str]
    faults: list[RobotFault]
    ftracks: list[FtrackSummary]
    outputs: dict[int, bool] = field(default_factory=dict)
    robot_time_s: float = 0.0
    #: Robot time of a user stop (Ctrl-C) that ended the run; None when it was not stopped.
    stopped_s: float | None = None

    @property
    def ok(self) -> bool:
        return not self.faults

    def summary(self) -> str:
        """Robot time, one line per FTRACK, the output signals set: what ``rrl run`` and
        the teach session's RUN print after the trace."""
        rows = [f"robot time {self.robot_time_s:.3f} s"]
        if self.stopped_s is not None:
            rows.append(f"stopped (Ctrl-C) at {self.stopped_s:.3f} s: the robot held {STOP_HOLD_S:g} s at rest")
        rows += [f.text() for f in self.ftracks]
        if self.outputs:
            rows.append("outputs: " + " ".join(f"{n}={'on' if v else 'off'}" for n, v in sorted(self.outputs.items())))
        return "\n".join(rows)


@functools.lru_cache(maxsize=8)
def _parsed(source: Source) -> ast.Program:
    """``parse(source)``, once per process for the same name and text: the runs of a sweep
    run one text again and again (a Program is immutable; a text with syntax errors is
    parsed again each time, and raises)."""
    return parse(source)


def load_program(source: Source, cell: Cell) -> ast.Program:
    """Parse and check against ``cell`` (rrl.lang.check_in_cell); raise SourceError with
    every error (warnings are dropped here)."""
    program = _parsed(source)
    diagnostics = check_in_cell(program, cell)
    if any(d.severity == "error" for d in diagnostics):
        raise SourceError(source, diagnostics)
    return program


def execute(
    program: ast.Program, source: Source, interpreter: Interpreter, *, stop_ends_run: bool = False
) -> RunResult:
    """Run a checked ``program`` with ``interpreter`` on its controller, from wherever the
    robot is; the result. A robot fault ends the run and is returned in ``faults``,
    located in ``source`` (the controlled stop after it is the caller's: ``rrl run``
    ends, the teach session restarts its controller). A user stop
    (``Controller.request_stop``) raises StopRequested, unless ``stop_ends_run``: then
    the robot holds STOP_HOLD_S and the result says when it was stopped
    (``stopped_s``). The one place a run becomes a :class:`RunResult`: ``rrl run`` and
    the teach session's RUN print its summary."""
    interpreter.start(program)
    result = resume(source, interpreter, lambda line: False, stop_ends_run=stop_ends_run)
    assert result is not None  # it never stops before a line
    return result


def resume(
    source: Source,
    interpreter: Interpreter,
    should_stop: Callable[[ast.Line], bool],
    *,
    stop_ends_run: bool = False,
) -> RunResult | None:
    """Go on with the program started on ``interpreter`` (:meth:`Interpreter.start`)
    until ``should_stop(line)`` holds before a line (:meth:`Interpreter.run_until`):
    then None, and the run can go on with another ``resume``; else, when it ended or a
    fault ended it, its result as :func:`execute` returns it (robot time, log, trace
    and FTRACK summaries since the start). A user stop (StopRequested) propagates,
    unless ``stop_ends_run`` (see :func:`execute`)."""
    controller = interpreter.c
    faults: list[RobotFault] = []
    stopped_s: float | None = None
    try:
        if interpreter.run_until(should_stop):
            return None
    except RobotFault as fault:
        faults.append(fault if fault.source is not None else fault.located(source, None))
    except StopRequested:
        if not stop_ends_run:
            raise
        stopped_s = controller.time_s
        try:
            controller.run(motions.Hold(STOP_HOLD_S))
        except StopRequested:  # pressed again during the hold: it holds already
            pass
        except RobotFault as fault:
            faults.append(fault)
    return RunResult(
        source=source,
        cell=controller.cell,
        log=controller.log_arrays(),
        trace=list(interpreter.trace),
        faults=faults,
        ftracks=list(interpreter.ftracks),
        outputs=dict(controller.outputs),
        robot_time_s=controller.time_s,
        stopped_s=stopped_s,
    )


@contextmanager
def ctrl_c_requests_stop(controller: Callable[[], Controller]) -> Iterator[None]:
    """While the block runs (in the main thread), Ctrl-C asks the controller that
    ``controller()`` gives at that moment (the teach session replaces its controller
    after a fault) for a user stop, which it makes before its next 10 ms period; a second
    Ctrl-C interrupts (KeyboardInterrupt), for a program that is stuck elsewhere."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    presses = 0

    def on_sigint(signum: int, frame: object) -> None:
        nonlocal presses
        presses += 1
        if presses > 1:
            raise KeyboardInterrupt
        controller().request_stop()

    previous = signal.signal(signal.SIGINT, on_sigint)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        controller().cancel_stop()


Overrides = Mapping[str, Any] | Iterable[Override] | None


def _cell(cell: Cell | str | Path | None, overrides: Overrides, program: Path | None) -> Cell:
    """The cell of a run: a Cell as given, a cell file, or the program's (P.cell.toml
    beside it, else the built-in cell), with ``overrides`` laid over a file's."""
    items: list[Any] = []
    if overrides is not None:
        items = list(overrides.items()) if isinstance(overrides, Mapping) else list(overrides)
    if isinstance(cell, Cell):
        if items:
            raise UsageError("give overrides with a cell path, not with a Cell object")
        return cell
    if cell is not None:
        return load_cell(cell, items)
    return cell_for_program(program, None, items)


def _run(
    source: Source, the_cell: Cell, on_trace: Callable[[str], None] | None, ctrl_c_stops: bool = False
) -> RunResult:
    program = load_program(source, the_cell)
    interpreter = Interpreter(Controller(the_cell), on_trace=on_trace)
    if not ctrl_c_stops:
        return execute(program, source, interpreter)
    with ctrl_c_requests_stop(lambda: interpreter.c):
        return execute(program, source, interpreter, stop_ends_run=True)


def run_file(
    path: str | Path,
    cell: Cell | str | Path | None = None,
    overrides: Overrides = None,
    *,
    on_trace: Callable[[str], None] | None = None,
    ctrl_c_stops: bool = False,
) -> RunResult:
    """Run the RRL program in file ``path`` on a fresh virtual RIKO 106 (what ``rrl run
    FILE`` does). ``cell``: a Cell, a cell file path, or None for ``P.cell.toml`` beside
    the program, else the built-in cell. ``overrides``: dotted cell keys, e.g.
    ``{"workpiece.stiffness": 4}`` or ``["workpiece.stiffness=4"]``. ``on_trace``: called
    with each trace line as it happens. A file that cannot be read raises UsageError, a
    program that fails the check SourceError; robot faults are returned in
    ``result.faults`` (the log is kept up to the fault). ``ctrl_c_stops``: Ctrl-C stops
    the robot and ends the run with its result (``result.stopped_s``), as ``rrl run``
    does, instead of raising KeyboardInterrupt (main thread only). docs/api.md.
    """
    source = read_source(path)
    return _run(source, _cell(cell, overrides, Path(path)), on_trace, ctrl_c_stops)


def run_text(
    text: str | Source,
    cell: Cell | str | Path | None = None,
    overrides: Overrides = None,
    *,
    name: str = "<input>",
    on_trace: Callable[[str], None] | None = None,
    ctrl_c_stops: bool = False,
) -> RunResult:
    """Run the RRL program ``text`` (or a :class:`~rrl.errors.Source`) on a fresh virtual
    RIKO 106; messages name it ``name``. A string is always program text, never a file
    name: ``run_text("HOME")`` moves the robot home (:func:`run_file` reads a file).
    ``cell`` is a Cell or a cell file path; None is the built-in cell. The rest as for
    :func:`run_file`."""
    source = text if isinstance(text, Source) else Source(name, text)
    return _run(source, _cell(cell, overrides, None), on_trace, ctrl_c_stops)


def run(
    program: str | Path | Source,
    cell: Cell | str | Path | None = None,
    overrides: Overrides = None,
    *,
    on_trace: Callable[[str], None] | None = None,
    ctrl_c_stops: bool = False,
) -> RunResult:
    """``run_file`` for a :class:`~pathlib.Path`, ``run_text`` for a string or a Source.

    The type decides, never the string: a string is program text even when a file of that
    name exists (a program ``HOME`` and a file called ``HOME`` once collided). Give a
    file name as a Path, or call :func:`run_file`."""
    if isinstance(program, Path):
        return run_file(program, cell, overrides, on_trace=on_trace, ctrl_c_stops=ctrl_c_stops)
    return run_text(program, cell, overrides, on_trace=on_trace, ctrl_c_stops=ctrl_c_stops)


def write_log_csv(result: RunResult, path: str | Path) -> None:
    """The log as CSV, fixed formats so files compare across machines.

    Written atomically (rrl.files.replacing): a full disk or a crash leaves the old log
    as it was, never a truncated one. Raises UsageError if it cannot be written. Check
    the name before the run with rrl.files.output_target."""
    formats = {"t": "{:.4f}", "line": "{:.0f}", "tool": "{:.0f}", "contact": "{:.0f}"}
    cols = [result.log[name] for name in LOG_COLUMNS]
    fmt = [formats.get(name, "{:.4f}") for name in LOG_COLUMNS]
    with replacing(Path(path), "log", suffix=".csv.tmp") as tmp, open(tmp, "w", encoding="utf-8", newline="\n") as out:
        out.write(",".join(LOG_COLUMNS) + "\n")
        for row in zip(*cols, strict=True):
            out.write(",".join(f.format(v) for f, v in zip(fmt, row, strict=True)) + "\n")
