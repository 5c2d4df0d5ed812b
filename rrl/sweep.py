"""``rrl sweep``: one program over a grid of cell keys and seeds, one row per run
(docs/sweep.md).

A sweep is a :class:`SweepDefinition`: the program's text, the cell file's text (if
any), the ``--set`` overrides laid over every run, the grids and the number of seeds.
Its runs are the cross product of the grids (the first grid varies slowest) times the
seeds 1..N, numbered from 0 in that order (:meth:`SweepDefinition.runs`).

Every run is a pure function of (definition, run): :func:`run_one` turns the texts into
a run on a fresh controller and the result into a :class:`Row` of fixed-format texts.
Nothing is read from a file on the worker: the files the cell names (a mesh workpiece,
rrl.cell.files_of_cell) travel in the definition as bytes, read once by ``rrl sweep``. So
a Dask worker on another machine gives the row a local process gives, bit for bit.

Runs reach workers through one code path, :class:`distributed.Client`: on an embedded
``LocalCluster`` of worker processes, or on the cluster of ``--scheduler``
(:func:`execute`). Rows are appended to ``DIR/rows.jsonl`` (fsynced) as runs finish;
``DIR/results.csv`` is written from all rows, ordered by ``run``, at the end
(:class:`Journal`). ``--resume`` runs only what the journal lacks and refuses a DIR whose
``DIR/sweep.json`` holds another definition.
"""

from __future__ import annotations

import atexit
import contextlib
import csv
import dataclasses
import hashlib
import io
import itertools
import json
import logging
import math
import os
import shutil
import signal
import sys
import tempfile
import threading
import time
import warnings
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rrl.cell import Setting, command_line_overrides, files_of_cell, load_cell, parse_override
from rrl.errors import ConfigError, RRLError, Source, UsageError, render
from rrl.files import append_durable, atomic_write, read_user_file

#: The layer a grid value comes from in messages (``--grid: key 'x': ...``).
GRID_LAYER = "--grid"
SEEDS_LAYER = "--seeds"

#: Columns of one FTRACK, in this order; the first FTRACK's have no suffix, later ones
#: ``_2``, ``_3``, ... (docs/sweep.md, "Columns").
FTRACK_COLUMNS = ("settle_s", "overshoot_pct", "mean_n", "rms_n", "liftoffs")

#: Fixed formats of the row's numbers: the CSV is the same text on every machine.
FORMATS = {"settle_s": "{:.3f}", "overshoot_pct": "{:.2f}", "mean_n": "{:.3f}", "rms_n": "{:.3f}"}

#: Upper bounds that keep a typo from starting a sweep of a billion runs.
MAX_SEEDS = 1_000_000
MAX_RUNS = 1_000_000

#: Exit code of a run that hit a defect of rrl (as ``rrl run`` exits 3): still a row.
EXIT_INTERNAL = 3

#: The ``fault`` of a run whose worker processes died running it, again and again (a
#: crash, os._exit, out of memory: distributed's KilledWorker), exit EXIT_INTERNAL. Not a
#: robot fault: the run has no result; ``--resume`` runs it again (docs/sweep.md).
WORKER_LOST = "E_WORKER_LOST"

#: Format of sweep.json and rows.jsonl; a DIR written by another format is refused.
JOURNAL_FORMAT = 1


# ------------------------------------------------------------------ the definition


@dataclass(frozen=True)
class Grid:
    """One ``--grid KEY=V1,V2,...``: the key, each value as written and as read (TOML)."""

    key: str
    texts: tuple[str, ...]
    values: tuple[Any, ...]

    @property
    def numeric(self) -> bool:
        return all(isinstance(v, int | float) and not isinstance(v, bool) for v in self.values)


def _split_values(text: str) -> list[str]:
    """``1,2,[3, 4],'a,b'`` → ``["1", "2", "[3, 4]", "'a,b'"]``: commas inside brackets,
    braces or quotes belong to a value (a TOML array or string)."""
    items, depth, quote, start = [], 0, "", 0
    for i, ch in enumerate(text):
        if quote:
            if ch == quote:
                quote = ""
        elif ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth = max(0, depth - 1)
        elif ch == "," and depth == 0:
            items.append(text[start:i])
            start = i + 1
    items.append(text[start:])
    return [item.strip() for item in items]


def parse_grid(text: str) -> Grid:
    """One ``--grid`` option. Raises UsageError for a missing ``=``, an empty key, no
    value, an empty value or a value given twice; the key and the values are checked
    against the cell by :func:`check_grids`."""
    key, sep, rest = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise UsageError(f"--grid {text!r}: expected KEY=V1,V2,..., e.g. --grid workpiece.stiffness=0.5,1,4")
    if not rest.strip():
        raise UsageError(f"--grid {key}=: no values; give one or more, separated by commas, e.g. --grid {key}=1,2")
    if key == "seed":
        raise UsageError("--grid seed=...: the seeds of a sweep are --seeds N (seed 1 to N); a grid cannot set them")
    texts = _split_values(rest)
    values = []
    for position, item in enumerate(texts, start=1):
        if not item:
            raise UsageError(f"--grid {key}={rest}: value {position} is empty (two commas, or one at an end)")
        values.append(parse_override(f"{key}={item}")[1])
    for i, item in enumerate(texts):
        if item in texts[:i]:
            raise UsageError(f"--grid {key}={rest}: value {item!r} is given twice; each value once")
    return Grid(key, tuple(texts), tuple(values))


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: its index, the grid values (key, text) and its seed."""

    run: int
    settings: tuple[tuple[str, str], ...]
    seed: int


@dataclass(frozen=True)
class CarriedFile:
    """A file the cell reads (a mesh), carried to the workers: the cell key, the layer
    that named it (the cell file's name as the user gave it, ``--set`` or ``--grid``), the
    value as written, where ``rrl sweep`` read it (for messages) and its bytes."""

    key: str
    layer: str
    value: str
    path: str
    data: bytes

    @property
    def sha256(self) -> str:
        return hashlib.sha256(self.data).hexdigest()


@dataclass(frozen=True)
class SweepDefinition:
    """What a sweep runs: everything a worker needs, as text and bytes (no shared
    filesystem)."""

    program_name: str
    program_text: str
    cell_name: str | None  # the cell file's path as the user named it; None: built-in cell
    cell_text: str | None
    overrides: tuple[str, ...]  # --set KEY=VALUE, laid over the cell for every run
    grids: tuple[Grid, ...]
    seeds: int
    files: tuple[CarriedFile, ...] = ()  # the files the cell reads, in every run's layers

    @property
    def run_count(self) -> int:
        return math.prod(len(g.texts) for g in self.grids) * self.seeds

    def runs(self) -> list[RunSpec]:
        """Every run, ``run`` 0, 1, ...: the cross product of the grids (the first grid
        slowest), then the seeds 1..N fastest."""
        keys = [g.key for g in self.grids]
        combos = itertools.product(*(g.texts for g in self.grids))
        out: list[RunSpec] = []
        for combo in combos:
            for seed in range(1, self.seeds + 1):
                out.append(RunSpec(len(out), tuple(zip(keys, combo, strict=True)), seed))
        return out

    def description(self) -> dict[str, Any]:
        """What identifies the sweep (DIR/sweep.json): a resumed sweep must have the same.
        ``files`` (the layer, value and SHA-256 of each file the cell reads) only when there
        are any: a sweep.json written before cells named files stays resumable."""
        described: dict[str, Any] = {
            "format": JOURNAL_FORMAT,
            "program": self.program_name,
            "program_sha256": _sha256(self.program_text),
            "cell": self.cell_name,
            "cell_sha256": None if self.cell_text is None else _sha256(self.cell_text),
            "set": list(self.overrides),
            "grids": [[g.key, list(g.texts)] for g in self.grids],
            "seeds": self.seeds,
        }
        if self.files:
            described["files"] = [[f.layer, f.value, f.sha256] for f in self.files]
        return described

    @property
    def columns(self) -> list[str]:
        """The columns before the FTRACK ones."""
        return ["run", *(g.key for g in self.grids), "seed", "exit", "fault"]


def _sha256(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def define(
    program: str | Path,
    grids: Sequence[str],
    *,
    seeds: int = 1,
    cell: str | Path | None = None,
    overrides: Sequence[str] = (),
) -> SweepDefinition:
    """Read the program and its cell (``cell``, else ``P.cell.toml`` beside ``P.rrl``,
    else the built-in cell), check the grids and parse the program; the definition.
    Raises, before anything runs, UsageError for a bad grid, seed count or file,
    ConfigError for a bad cell file or ``--set``, SourceError for a syntax error."""
    from rrl.cell import cell_path_for

    if not 1 <= seeds <= MAX_SEEDS:
        raise UsageError(f"--seeds {seeds}: must be 1 to {MAX_SEEDS}")
    parsed = [parse_grid(text) for text in grids]
    keys = [g.key for g in parsed]
    for i, key in enumerate(keys):
        if key in keys[:i]:
            raise UsageError(f"--grid {key}=...: the key is given twice; give all its values in one --grid")
    program_text = _read_text(program, "program")
    cell_path = cell_path_for(program, cell)
    cell_text = None if cell_path is None else _read_text(cell_path, "cell file")
    definition = SweepDefinition(
        str(program), program_text, None if cell_path is None else str(cell_path), cell_text,
        tuple(overrides), tuple(parsed), seeds,
    )  # fmt: skip
    if definition.run_count > MAX_RUNS:
        raise UsageError(f"the grids and seeds make {definition.run_count} runs; at most {MAX_RUNS}")
    check_grids(definition, cell_path)
    definition = dataclasses.replace(definition, files=carried_files(definition, cell_path))
    # A syntax error is the same in every cell: said once, before anything runs (exit 1).
    # The check against the cell is each run's (a grid point's cell may fail it).
    from rrl.lang.parser import parse

    parse(Source(definition.program_name, program_text))
    return definition


def _read_text(path: str | Path, what: str) -> str:
    data = read_user_file(path, what)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise UsageError(f"{path}: not UTF-8 text (byte {exc.start}); save the {what} as UTF-8") from None


def check_grids(definition: SweepDefinition, cell_path: Path | None) -> None:
    """Every grid value on its own over the cell and ``--set`` (an unknown key, a value
    of the wrong type or out of its range): a UsageError in the words of ``--set``, before
    anything runs. Combinations are checked by the runs (a bad one is a row, exit 1).
    The cell and ``--set`` alone are checked first: their errors are ConfigError."""
    base = _base_settings(definition)
    load_cell(cell_path, base)  # a bad cell file or --set: ConfigError, exit 1, as for rrl run
    for grid in definition.grids:
        for text, value in zip(grid.texts, grid.values, strict=True):
            try:
                load_cell(cell_path, [*base, Setting(grid.key, value, GRID_LAYER)])
            except ConfigError as error:
                raise UsageError(f"{error} (the value {text!r} of --grid {grid.key})") from None


def _base_settings(definition: SweepDefinition) -> list[Setting]:
    return command_line_overrides(definition.overrides)


#: Largest file a cell may name that travels to the workers; load_cell has read it first
#: within its own, smaller limit (a mesh: rrl.world.mesh.MAX_MESH_BYTES).
MAX_CARRIED_BYTES = 1 << 30


def carried_files(definition: SweepDefinition, cell_path: Path | None) -> tuple[CarriedFile, ...]:
    """The files any run's cell reads (rrl.cell.files_of_cell over the cell and ``--set``,
    and over each grid value on its own: a run's file comes from one of these layers), each
    read once, here. Called after :func:`check_grids`, so a missing or bad file has had the
    cell's message already."""
    base = _base_settings(definition)
    layers = [base] + [
        [*base, Setting(grid.key, value, GRID_LAYER)] for grid in definition.grids for value in grid.values
    ]
    found: dict[tuple[str, str], CarriedFile] = {}
    for settings in layers:
        for key, layer, value, path in files_of_cell(cell_path, settings):
            if (layer, value) not in found:
                data = read_user_file(path, f"file of {key}", limit=MAX_CARRIED_BYTES)
                found[layer, value] = CarriedFile(key, layer, value, str(path), data)
    return tuple(found.values())


# ------------------------------------------------------------------ one run → one row

Row = dict[str, str]


@dataclass(frozen=True)
class RunOutcome:
    """What a worker sends back: the row and, for a run that erred, its message."""

    run: int
    row: Row
    message: str = ""

    @property
    def lost(self) -> bool:
        """The run's workers died (:func:`worker_lost`): no result; ``--resume`` runs it again."""
        return self.row.get("fault") == WORKER_LOST


#: Per worker process: cell texts and carried files written to a private temporary
#: file, by digest of name and contents.
_PRIVATE_FILES: dict[str, Path] = {}


def _private_file(name: str, data: bytes) -> Path:
    """A private temporary copy of ``data`` named as the user's file (load_cell reads a
    path; a mesh's format is its suffix); messages then name the user's path
    (:func:`_user_message`)."""
    digest = hashlib.sha256(name.encode("utf-8") + b"\0" + data).hexdigest()
    path = _PRIVATE_FILES.get(digest)
    if path is None or not path.is_file():
        directory = Path(tempfile.mkdtemp(prefix="rrl-sweep-cell-", dir=_worker_directory()))
        atexit.register(shutil.rmtree, directory, ignore_errors=True)  # when this process ends
        path = directory / (Path(name).name or "cell.toml")
        path.write_bytes(data)
        _PRIVATE_FILES[digest] = path
    return path


def _worker_directory() -> str | None:
    """The Dask worker's own scratch directory when this runs on one (distributed removes
    it, also after a worker that was killed, where an exit handler never runs), else None:
    the system's temporary directory."""
    try:
        from distributed import get_worker

        return str(get_worker().local_directory)
    except (ImportError, ValueError):  # not on a worker (a run in this process)
        return None


def _cell_file(name: str, text: str) -> Path:
    return _private_file(name, text.encode("utf-8"))


def _carried_settings(
    definition: SweepDefinition, cell_path: Path | None, settings: Sequence[Setting]
) -> tuple[list[Setting], dict[str, str]]:
    """For each file the run's cell reads, a last setting of its key to the private copy
    of the carried bytes, in the layer that named it (so the cell's checks and messages
    are those of the user's file); and the copies' paths → the user's paths, for messages.
    A file the definition lacks is a defect of rrl (RuntimeError: exit 3, never a read of
    the worker's disk)."""
    carried = {(f.layer, f.value): f for f in definition.files}
    extra: list[Setting] = []
    names: dict[str, str] = {}
    for key, layer, value, _ in files_of_cell(cell_path, settings):
        user_layer = definition.cell_name if cell_path is not None and layer == str(cell_path) else layer
        item = carried.get((str(user_layer), value))
        if item is None:
            raise RuntimeError(f"{key} = {value!r} (from {user_layer}) was not carried to the worker")
        copy = _private_file(value, item.data)
        extra.append(Setting(key, str(copy), layer))
        names[str(copy)] = item.path
    return extra, names


def run_one(definition: SweepDefinition, spec: RunSpec) -> RunOutcome:
    """Run ``spec`` of ``definition`` on a fresh controller; its row. A pure function of
    its arguments: the same row, bit for bit, on any worker, in any order. A robot fault
    is exit 2 with its code, a program or cell error exit 1 (the row has no FTRACK
    columns then), a defect of rrl exit 3: all rows, none raises."""
    from rrl.sim.run import run_text

    grid_values = dict(zip((g.key for g in definition.grids), range(len(definition.grids)), strict=True))
    settings = _base_settings(definition)
    for key, text in spec.settings:
        grid = definition.grids[grid_values[key]]
        settings.append(Setting(key, grid.values[grid.texts.index(text)], GRID_LAYER))
    settings.append(Setting("seed", spec.seed, SEEDS_LAYER))
    row: Row = {"run": str(spec.run), **dict(spec.settings), "seed": str(spec.seed)}
    cell_path = None
    names: dict[str, str] = {}
    if definition.cell_name is not None and definition.cell_text is not None:
        cell_path = _cell_file(definition.cell_name, definition.cell_text)
        names[str(cell_path)] = definition.cell_name
    try:
        if definition.files:
            extra, copies = _carried_settings(definition, cell_path, settings)
            settings += extra
            names.update(copies)
        result = run_text(Source(definition.program_name, definition.program_text), cell_path, settings)
    except RRLError as error:
        message = _user_message(render(error), names)
        return RunOutcome(spec.run, {**row, "exit": str(error.exit_code), "fault": ""}, message)
    except Exception as error:  # a defect of rrl: a row, so the sweep goes on
        return RunOutcome(
            spec.run,
            {**row, "exit": str(EXIT_INTERNAL), "fault": ""},
            f"internal error: {type(error).__name__}: {error}",
        )
    fault = result.faults[0] if result.faults else None
    row["exit"] = "0" if fault is None else str(fault.exit_code)
    row["fault"] = "" if fault is None else fault.code
    row.update(ftrack_columns(result))
    message = "" if fault is None else _user_message(render(fault), names)
    return RunOutcome(spec.run, row, message)


def _user_message(text: str, names: dict[str, str]) -> str:
    """The first line of a run's message, naming the user's files, not the worker's
    private copies (``names``: copy → user's path)."""
    first = text.splitlines()[0] if text else ""
    for copy, user in names.items():
        first = first.replace(copy, user)
    return first


def ftrack_columns(result: Any) -> Row:
    """The FTRACK columns of a run (``rrl.RunResult``): for each FTRACK that controlled a
    force, in the order they ran, its first controlled force direction (N):

    - ``settle_s``: from the FTRACK's start to its settling sample (rrl.control.settling:
      within 5 % of the desired force from then to its end), empty if it never settled;
    - ``overshoot_pct``: the largest measured force beyond the desired one, % of it (0 if
      it never went past);
    - ``mean_n``, ``rms_n``: the measured force's mean and rms error after settling (over
      the whole FTRACK if it never settled), as ``rrl run`` prints them;
    - ``liftoffs``: contact lost after the first contact."""
    row: Row = {}
    t = result.log["t"]
    for index, summary in enumerate(result.ftracks):
        suffix = "" if index == 0 else f"_{index + 1}"
        direction = next((d for d in summary.directions if d.unit == "N"), None)
        values: dict[str, str] = dict.fromkeys(FTRACK_COLUMNS, "")
        values["liftoffs"] = str(summary.contact_lost)
        if direction is not None:
            if summary.settled_s is not None:
                values["settle_s"] = _fixed("settle_s", summary.settled_s - summary.start_s)
            window = (t >= summary.start_s - 1e-9) & (t <= summary.end_s + 1e-9)
            force = result.log["f" + direction.direction][window]
            desired = direction.desired
            if force.size and abs(desired) > 1e-12:
                beyond = float(np.max(force * math.copysign(1.0, desired))) - abs(desired)
                values["overshoot_pct"] = _fixed("overshoot_pct", max(0.0, 100.0 * beyond / abs(desired)))
            values["mean_n"] = _fixed("mean_n", direction.mean)
            values["rms_n"] = _fixed("rms_n", direction.rms_error)
        row.update({name + suffix: v for name, v in values.items()})
    return row


def _fixed(column: str, value: float) -> str:
    if not math.isfinite(value):
        return ""
    text = FORMATS[column].format(value)
    return text[1:] if text.startswith("-") and float(text) == 0.0 else text  # no "-0.000"


# ------------------------------------------------------------------ the journal and results


@dataclass
class Journal:
    """DIR of a sweep: ``sweep.json`` (the definition), ``rows.jsonl`` (one line per
    finished run, appended and fsynced) and ``results.csv`` (written from all rows)."""

    directory: Path
    definition: SweepDefinition
    outcomes: dict[int, RunOutcome] = field(default_factory=dict)

    @property
    def rows_path(self) -> Path:
        return self.directory / "rows.jsonl"

    @property
    def results_path(self) -> Path:
        return self.directory / "results.csv"

    @property
    def definition_path(self) -> Path:
        return self.directory / "sweep.json"

    @classmethod
    def open(cls, directory: Path, definition: SweepDefinition, resume: bool) -> Journal:
        """A new sweep in ``directory`` (missing or empty), or with ``resume`` the rows
        already there. Raises UsageError for a DIR that holds another sweep, or a sweep
        without ``--resume``, so no results are overwritten."""
        journal = cls(directory, definition)
        described = journal.definition_path.is_file()
        if directory.exists() and not directory.is_dir():
            raise UsageError(f"--out {directory}: not a directory")
        if not resume:
            if described:
                raise UsageError(
                    f"--out {directory}: holds a sweep already; add --resume to finish it, or give another --out"
                )
            if directory.is_dir() and any(directory.iterdir()):
                raise UsageError(f"--out {directory}: not empty; give a new or empty directory")
            try:
                directory.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise UsageError(f"--out {directory}: cannot create it: {exc.strerror or exc}") from None
            atomic_write(journal.definition_path, json.dumps(definition.description(), indent=1) + "\n")
            return journal
        if not described:
            raise UsageError(f"--resume: {directory} holds no sweep (no sweep.json); run it without --resume first")
        journal._check_same(definition)
        journal._read_rows()
        return journal

    def _check_same(self, definition: SweepDefinition) -> None:
        try:
            stored = json.loads(read_user_file(self.definition_path, "sweep definition").decode("utf-8"))
        except (ValueError, UnicodeDecodeError):
            raise UsageError(f"{self.definition_path}: damaged (not JSON); start the sweep in a new --out") from None
        current = definition.description()
        if not isinstance(stored, dict):
            stored = {}
        names = {
            "program_sha256": "the program's text", "cell_sha256": "the cell file's text", "set": "--set",
            "files": "the files the cell reads",
        }  # fmt: skip
        keys = [*current, *(k for k in stored if k not in current)]
        differ = [names.get(k, k) for k in keys if stored.get(k) != current.get(k)]
        if differ:
            raise UsageError(
                f"--resume: {self.directory} holds another sweep ({', '.join(differ)} differ); "
                "resume with the same program, cell, --set, --grid and --seeds, or give another --out"
            )

    def _read_rows(self) -> None:
        """The rows of the journal. A line cut short by a killed sweep (or not one of
        this sweep's runs) is dropped, and the journal rewritten without it; so is a lost
        run's line (E_WORKER_LOST) that a later line of the same run replaces."""
        if not self.rows_path.exists():
            return
        data = read_user_file(self.rows_path, "sweep journal", limit=1 << 31).decode("utf-8", errors="replace")
        runs = self.definition.run_count
        kept: dict[int, str] = {}
        dropped = False
        for line in data.splitlines(keepends=True):
            outcome = _parse_line(line, runs)
            if outcome is None or (outcome.run in self.outcomes and not self.outcomes[outcome.run].lost):
                dropped = True
                continue
            dropped = dropped or outcome.run in self.outcomes
            self.outcomes[outcome.run] = outcome
            kept[outcome.run] = line
        if dropped:
            atomic_write(self.rows_path, "".join(kept.values()))

    def add(self, outcome: RunOutcome) -> None:
        """Append a finished run to the journal (fsynced before this returns). The row is
        kept in memory first: a Ctrl-C that lands between the two (KeyboardInterrupt comes
        between any two bytecodes) then leaves results.csv with every row rows.jsonl has,
        at worst one more, which --resume runs again; the other order lost a finished
        run's row from results.csv."""
        line = json.dumps({"run": outcome.run, "row": outcome.row, "message": outcome.message}, sort_keys=True)
        self.outcomes[outcome.run] = outcome
        append_durable(self.rows_path, line + "\n", "sweep journal")

    def missing(self) -> list[RunSpec]:
        """The runs without a row, and the lost ones (their workers died: run them again)."""
        return [s for s in self.definition.runs() if s.run not in self.outcomes or self.outcomes[s.run].lost]

    def write_results(self) -> None:
        """DIR/results.csv from every row so far, ordered by ``run``."""
        atomic_write(
            self.results_path, results_csv(self.definition, [self.outcomes[r].row for r in sorted(self.outcomes)])
        )


def _parse_line(line: str, runs: int) -> RunOutcome | None:
    if not line.endswith("\n"):
        return None
    try:
        item = json.loads(line)
        run, row, message = item["run"], item["row"], item.get("message", "")
    except (ValueError, KeyError, TypeError):
        return None
    ok = isinstance(run, int) and 0 <= run < runs and isinstance(row, dict) and isinstance(message, str)
    if not ok or not all(isinstance(k, str) and isinstance(v, str) for k, v in row.items()):
        return None
    return RunOutcome(run, row, message)


def ftrack_count(rows: Iterable[Row]) -> int:
    """How many FTRACKs the runs had at most: the FTRACK column groups of results.csv."""
    count = 0
    for row in rows:
        while f"liftoffs_{count + 1}" in row or (count == 0 and "liftoffs" in row):
            count += 1
    return count


def results_csv(definition: SweepDefinition, rows: Sequence[Row]) -> str:
    """results.csv: the definition's columns, then the FTRACK columns of as many FTRACKs
    as the runs had at most (a run with fewer leaves them empty)."""
    columns = definition.columns
    for index in range(ftrack_count(rows)):
        suffix = "" if index == 0 else f"_{index + 1}"
        columns += [name + suffix for name in FTRACK_COLUMNS]
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([row.get(c, "") for c in columns])
    return out.getvalue()


# ------------------------------------------------------------------ running on workers


def default_workers() -> int:
    """The cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def client(workers: int | None, scheduler: str | None, worker_log: Path | None = None) -> Any:
    """A ``distributed.Client``: on the cluster at ``scheduler``, or on an embedded
    ``LocalCluster`` of ``workers`` processes with one thread each (the simulator is
    Python-bound: processes, not threads). The caller closes it (a context manager).
    ``worker_log``: where the embedded workers' standard error goes (``rrl sweep``: DIR/
    workers.log), else to this process's."""
    try:
        from distributed import Client
    except ImportError:  # pragma: no cover - a dependency of rrl
        raise UsageError("rrl sweep needs the Python package 'distributed' (pip install distributed)") from None
    logging.getLogger("distributed").setLevel(logging.ERROR)
    if scheduler is not None:
        try:
            remote = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError) as exc:
            raise UsageError(f"--scheduler {scheduler}: cannot connect: {exc}") from None
        except ValueError as exc:
            raise UsageError(f"--scheduler {scheduler}: {exc}; give tcp://HOST:PORT") from None
        try:
            _check_cluster(remote, scheduler)
        except BaseException:
            remote.close()
            raise
        return remote
    _workers_ignore_ctrl_c(worker_log)
    _quiet_embedded_cluster()
    # The client makes the LocalCluster itself, so closing the client closes the cluster.
    return _start_interruptibly(lambda: Client(
        n_workers=workers or default_workers(),
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",  # the embedded cluster listens on this machine only
        silence_logs=logging.ERROR,
        worker_dashboard_address=None,
        # No dashboard; the scheduler's own HTTP server takes a free port, not 8787
        # (taken by any other sweep or Dask session on the machine: a warning each time).
        scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"},
    ))  # fmt: skip


#: The file in DIR that receives the embedded workers' standard error (docs/sweep.md).
WORKER_LOG = "workers.log"

#: Dask settings of the embedded cluster: its bookkeeping is CPU the runs' two cores do
#: not have. The workers' statistical profiler samples the running task every 10 ms; the
#: system and memory monitors of every server read the process state 2 and 10 times a
#: second, the event-loop health tick 50 times (benchmarks/bench_sweep.py prints the
#: CPU of the workers and of the sweep's own process per run, docs/performance.md). Only
#: the embedded cluster: a --scheduler cluster keeps its owner's settings.
EMBEDDED_CLUSTER_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.worker.memory.monitor-interval": "5s",
    "distributed.admin.tick.interval": "1s",
}


def _quiet_embedded_cluster() -> None:
    """EMBEDDED_CLUSTER_CONFIG for this process's clusters (the nannies hand their
    configuration to the workers they start)."""
    import dask.config

    dask.config.set(EMBEDDED_CLUSTER_CONFIG)


#: How long Ctrl-C during the embedded cluster's start waits for the start to end, to
#: stop what it started (a second Ctrl-C stops waiting).
START_WAIT_S = 30.0


#: How long a sweep waits for a cluster's first worker, and for a worker again when all
#: have died.
WORKER_WAIT_S = 60.0

#: How often a sweep looks for finished runs: the delay of a row, not of a run.
RESULT_POLL_S = 0.02


def _check_cluster(remote: Any, scheduler: str) -> None:
    """A cluster with at least one worker, every worker with this rrl: a sweep on none
    would wait for ever, and a worker without rrl (or with another version, whose rows
    could differ) fails each run it takes. UsageError naming what to do."""
    import importlib.metadata

    from rrl import __version__

    try:
        remote.wait_for_workers(1, timeout=WORKER_WAIT_S)
    except TimeoutError:
        raise UsageError(
            f"--scheduler {scheduler}: the cluster has no workers (waited {WORKER_WAIT_S:g} s); "
            f"start some: dask worker {scheduler} --nthreads 1"
        ) from None
    versions = remote.run(importlib.metadata.version, "rrl", on_error="return")
    wrong = sorted(address for address, version in versions.items() if version != __version__)
    if wrong:
        raise UsageError(
            f"--scheduler {scheduler}: {len(wrong)} of {len(versions)} workers have no rrl {__version__} "
            f"(first: {wrong[0]}); install this rrl on every worker machine"
        )


def _workers_ignore_ctrl_c(worker_log: Path | None = None) -> None:
    """Keep SIGINT from the embedded cluster's worker processes: Ctrl-C on a terminal
    reaches the whole process group, and only ``rrl sweep`` should act on it, stopping the
    workers itself, instead of every worker printing its traceback.

    The workers are forked by multiprocessing's fork server (``distributed.worker.
    multiprocessing-method``), started here, once per process, with SIGINT blocked in this
    thread: a blocked signal stays blocked across fork and exec, so the fork server and
    every worker it forks (also those the cluster starts again after a worker died) never
    receive it. In this process SIGINT keeps its handler: a Ctrl-C during the start is held
    until it is unblocked, or taken by another thread's handler, and raises
    KeyboardInterrupt; never lost. (Ignoring SIGINT while the workers start, the other way,
    loses the user's Ctrl-C.)"""
    import dask.config
    from distributed.utils import get_mp_context

    dask.config.set({"distributed.worker.multiprocessing-method": "forkserver"})
    get_mp_context()  # distributed's preload of the fork server, before it starts
    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "pthread_sigmask"):
        return
    from multiprocessing import forkserver, resource_tracker

    # First, unblocked: starting the resource tracker unblocks SIGINT on its way out.
    resource_tracker.ensure_running()
    blocked = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        with _stderr_to(worker_log):  # the fork server's, and so every worker's
            forkserver.ensure_running()
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, blocked)


@contextlib.contextmanager
def _stderr_to(path: Path | None) -> Iterator[None]:
    """File descriptor 2 appended to ``path`` while the block runs (the processes it
    starts keep it), then this process's own again; nothing changes for None. A worker
    that a Ctrl-C interrupts while it starts may print a traceback: it belongs in the
    sweep's log, not on the user's terminal."""
    if path is None:
        yield
        return
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(path, "ab") as log:
            os.dup2(log.fileno(), 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def _start_interruptibly(start: Callable[[], Any]) -> Any:
    """``start()`` (the embedded cluster's client) in another thread while this one waits,
    interruptible: Ctrl-C during the start raises KeyboardInterrupt here at once; the start
    is then waited for (START_WAIT_S; a second Ctrl-C stops waiting: the workers end with
    this process), what it made closed, and KeyboardInterrupt raised."""
    if threading.current_thread() is not threading.main_thread():
        return start()
    made: list[Any] = []
    failed: list[BaseException] = []

    def target() -> None:
        try:
            made.append(start())
        except BaseException as exc:  # handed to the waiting thread
            failed.append(exc)

    thread = threading.Thread(target=target, name="rrl-sweep-start", daemon=True)
    thread.start()
    try:
        while thread.is_alive():
            thread.join(0.05)
    except KeyboardInterrupt:
        with contextlib.suppress(KeyboardInterrupt):
            thread.join(START_WAIT_S)
            for started in made:
                started.close()
        raise
    if failed:
        raise failed[0]
    return made[0]


def execute(
    definition: SweepDefinition,
    specs: Sequence[RunSpec],
    dask_client: Any,
    on_outcome: Callable[[RunOutcome], None],
) -> None:
    """Run ``specs`` on the client's workers, calling ``on_outcome`` in this process as
    each finishes (in the order they finish). The definition goes to each worker once (a
    task every run depends on); each run is one task. A worker that dies costs the re-run of its tasks
    on the others (the scheduler's doing); a run whose workers died too often (the
    scheduler's ``allowed-failures``) is a row, exit EXIT_INTERNAL, fault WORKER_LOST,
    and the other runs go on."""
    from distributed import as_completed
    from distributed.scheduler import KilledWorker

    if not specs:
        return
    tag = _sha256(json.dumps(definition.description(), sort_keys=True))[:12]
    # The definition is a task's result, not scattered data: the scheduler keeps the task
    # and computes it again when every worker that held it has died (scattered data would
    # be lost then, and every run after it cancelled). Workers fetch it from each other.
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "Sending large graph", UserWarning)  # a big mesh: once, on purpose
        shared = dask_client.submit(_the_definition, definition, key=f"rrl-definition-{tag}", pure=False)
    by_key = {f"rrl-run-{tag}-{spec.run}": spec for spec in specs}
    futures = [
        dask_client.submit(run_one, shared, spec, key=key, pure=False, retries=0) for key, spec in by_key.items()
    ]
    ready = as_completed(futures)
    no_workers_since: float | None = None
    checked = 0.0
    try:
        while not ready.is_empty():
            batch = ready.next_batch(block=False)
            for future in batch:
                try:
                    outcome = future.result()
                except KilledWorker as exc:
                    outcome = worker_lost(by_key[future.key], exc.allowed_failures + 1)
                on_outcome(outcome)
            if batch:
                continue
            # Nothing finished: a cluster whose last worker died (and none starts again)
            # would keep the runs waiting for ever. Asked once a second.
            now = time.monotonic()
            if now - checked >= 1.0:
                checked = now
                if dask_client.scheduler_info()["workers"]:
                    no_workers_since = None
                elif no_workers_since is None:
                    no_workers_since = now
                elif now - no_workers_since > WORKER_WAIT_S:
                    raise UsageError(
                        f"the cluster has had no workers for {WORKER_WAIT_S:g} s (they died or were stopped); "
                        "the rows so far are kept: start workers, then run the same rrl sweep command with --resume"
                    )
            time.sleep(RESULT_POLL_S)
    finally:
        for future in futures:
            future.release()


def _the_definition(definition: SweepDefinition) -> SweepDefinition:
    return definition


def worker_lost(spec: RunSpec, deaths: int) -> RunOutcome:
    """The row of a run whose worker processes died ``deaths`` times running it."""
    row: Row = {"run": str(spec.run), **dict(spec.settings), "seed": str(spec.seed)}
    return RunOutcome(
        spec.run,
        {**row, "exit": str(EXIT_INTERNAL), "fault": WORKER_LOST},
        f"{WORKER_LOST}: {deaths} worker processes died running it (a crash, os._exit, out of memory); "
        "rrl sweep ... --resume runs it again",
    )


def parallel_map(function: Callable[[Any], Any], items: Sequence[Any], dask_client: Any | None) -> list[Any]:
    """``[function(item) for item in items]`` on the client's workers, in the order of
    ``items``: the path of :func:`execute` for scripts whose measures are not the sweep's
    row (examples/robustness.py). ``function`` and the items must pickle; a function of
    a script's ``__main__`` travels by value (cloudpickle). With no client, in this
    process, one after the other."""
    if dask_client is None:
        return [function(item) for item in items]
    futures = [dask_client.submit(function, item, pure=False) for item in items]
    try:
        return list(dask_client.gather(futures))
    finally:
        for future in futures:
            future.release()
