"""``rrl.run``: check a program, run it on a fresh virtual controller, return the result."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

import numpy as np

from rrl.cell import Cell, cell_for_program, load_cell
from rrl.errors import RobotFault, Source, SourceError, UsageError
from rrl.files import replacing
from rrl.lang import ast, read_source
from rrl.lang.checker import check
from rrl.lang.parser import parse
from rrl.sim.controller import LOG_COLUMNS, Controller
from rrl.sim.interpreter import FtrackSummary, Interpreter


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

    @property
    def ok(self) -> bool:
        return not self.faults

    def summary(self) -> str:
        rows = [f"robot time {self.robot_time_s:.3f} s"]
        rows += [f.text() for f in self.ftracks]
        if self.outputs:
            rows.append("outputs: " + " ".join(f"{n}={'on' if v else 'off'}" for n, v in sorted(self.outputs.items())))
        return "\n".join(rows)


def load_program(source: Source, cell: Cell) -> ast.Program:
    """Parse and check; raise SourceError with every error (warnings are dropped here)."""
    program = parse(source)
    diagnostics = check(program, locations=tuple(cell.locations), channels=len(cell.sensor.channels),
                        sensor_range=(cell.sensor.range_n, cell.sensor.range_nm))
    if any(d.severity == "error" for d in diagnostics):
        raise SourceError(source, diagnostics)
    return program


def run(
    source_or_path: str | Path | Source,
    cell: Cell | str | Path | None = None,
    overrides: Mapping[str, Any] | Iterable[str] | None = None,
    *,
    on_trace: Callable[[str], None] | None = None,
) -> RunResult:
    """Run an RRL program on the virtual RIKO 106.

    ``source_or_path``: a Path, a Source, or a string: a string with no newline that names
    an existing file or ends in ``.rrl`` is a path (a missing one is a UsageError), any
    other string is program text. ``cell``: a Cell, a cell file path, or
    None for ``P.cell.toml`` beside the program / the built-in cell. ``overrides``: dotted
    cell keys, e.g. ``{"workpiece.stiffness": 4}`` or ``["workpiece.stiffness=4"]``.
    A program that fails the check raises SourceError; robot faults are returned in
    ``result.faults`` (the log is kept up to the fault).
    """
    path: Path | None = None
    if isinstance(source_or_path, Source):
        source = source_or_path
    elif isinstance(source_or_path, Path) or (
        "\n" not in source_or_path and (source_or_path.endswith(".rrl") or Path(source_or_path).is_file())
    ):
        path = Path(source_or_path)
        source = read_source(path)
    else:
        source = Source("<input>", source_or_path)
    items: list[Any] = []
    if overrides is not None:
        items = list(overrides.items()) if isinstance(overrides, Mapping) else list(overrides)
    if isinstance(cell, Cell):
        if items:
            raise UsageError("give overrides with a cell path, not with a Cell object")
        the_cell = cell
    elif cell is not None:
        the_cell = load_cell(cell, items)
    else:
        the_cell = cell_for_program(path, None, items)
    program = load_program(source, the_cell)
    controller = Controller(the_cell)
    interpreter = Interpreter(controller, on_trace=on_trace)
    faults: list[RobotFault] = []
    try:
        interpreter.run_program(program)
    except RobotFault as fault:
        faults.append(fault if fault.source is not None else fault.located(source, None))
    return RunResult(
        source=source,
        cell=the_cell,
        log=controller.log_arrays(),
        trace=interpreter.trace,
        faults=faults,
        ftracks=interpreter.ftracks,
        outputs=dict(controller.outputs),
        robot_time_s=controller.time_s,
    )


def write_log_csv(result: RunResult, path: str | Path) -> None:
    """The log as CSV, fixed formats so files compare across machines.

    Written atomically (rrl.files.replacing): a full disk or a crash leaves the old log
    as it was, never a truncated one. Raises UsageError if it cannot be written. Check
    the name before the run with rrl.files.output_target."""
    formats = {"t": "{:.4f}", "line": "{:.0f}", "contact": "{:.0f}"}
    cols = [result.log[name] for name in LOG_COLUMNS]
    fmt = [formats.get(name, "{:.4f}") for name in LOG_COLUMNS]
    with replacing(Path(path), "log", suffix=".csv.tmp") as tmp:
        with open(tmp, "w", encoding="utf-8", newline="\n") as out:
            out.write(",".join(LOG_COLUMNS) + "\n")
            for row in zip(*cols):
                out.write(",".join(f.format(v) for f, v in zip(fmt, row)) + "\n")
