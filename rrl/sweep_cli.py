"""``rrl sweep PROGRAM --grid KEY=V1,V2,... [--seeds N] [--out DIR] [--workers N]
[--scheduler ADDRESS] [--resume] [--plot]``: the arguments, the progress bar, the summary
table and the stability map (docs/sweep.md). The runs and their rows are rrl.sweep's.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import signal
import sys
from collections.abc import Sequence
from pathlib import Path
from types import FrameType
from typing import Any

from rrl.cli import add_cell_arguments
from rrl.errors import EXIT_INTERRUPTED, EXIT_OK, UsageError
from rrl.sweep import (
    EXIT_INTERNAL,
    WORKER_LOG,
    WORKER_LOST,
    Journal,
    RunOutcome,
    SweepDefinition,
    client,
    define,
    execute,
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", metavar="PROGRAM", help="the RRL program to run in every run")
    parser.add_argument(
        "--grid", metavar="KEY=V1,V2,...", action="append", default=[],
        help="a cell key and its values (any --set key; repeatable: the runs are the cross product)",
    )  # fmt: skip
    parser.add_argument(
        "--seeds", metavar="N", type=int, default=1, help="run every grid point with seed 1 to N (default 1)"
    )
    parser.add_argument("--out", metavar="DIR", help="where results.csv goes (default: PROGRAM's name + .sweep)")
    parser.add_argument("--workers", metavar="N", type=int, help="local worker processes (default: the cores)")
    parser.add_argument(
        "--scheduler", metavar="ADDRESS", help="run on the Dask cluster of this scheduler, e.g. tcp://10.0.0.5:8786"
    )
    parser.add_argument("--resume", action="store_true", help="finish the sweep in DIR: run only the missing runs")
    parser.add_argument("--plot", action="store_true", help="draw DIR/map.png (needs exactly two numeric grid keys)")
    add_cell_arguments(parser, "PROGRAM", overrides="force.adaptive=false", where=" in every run")


def default_out(program: str) -> Path:
    """``press.sweep`` for ``programs/press.rrl``: in the working directory."""
    return Path(Path(program).stem + ".sweep")


def run(args: argparse.Namespace) -> int:
    if not args.grid:
        raise UsageError("rrl sweep: give at least one --grid KEY=V1,V2,..., e.g. --grid workpiece.stiffness=1,4")
    if args.workers is not None and args.scheduler is not None:
        raise UsageError("--workers is for local workers; with --scheduler the cluster's workers run the sweep")
    if args.workers is not None and not 1 <= args.workers <= 1024:
        raise UsageError(f"--workers {args.workers}: must be 1 to 1024")
    definition = define(args.file, args.grid, seeds=args.seeds, cell=args.cell, overrides=args.overrides)
    if args.plot:
        plot_keys(definition)  # before anything runs
    out = Path(args.out) if args.out else default_out(args.file)
    journal = Journal.open(out, definition, args.resume)
    missing = journal.missing()
    earlier = len(journal.outcomes) - sum(o.lost for o in journal.outcomes.values())
    _terminate_as_interrupt()
    dask_client = None
    try:
        if missing:
            # The cluster before the bar: no thread of the bar exists while the workers start.
            dask_client = client(args.workers, args.scheduler, out / WORKER_LOG)
            with _progress(len(missing)) as bar:

                def finished(outcome: RunOutcome) -> None:
                    journal.add(outcome)
                    bar.update(1)

                execute(definition, missing, dask_client, finished)
    except KeyboardInterrupt:
        return _interrupted(definition, journal, dask_client)
    finally:
        journal.write_results()  # what is done so far, also after Ctrl-C
    dask_client and dask_client.close()
    print(summary(definition, journal, earlier))
    if args.plot:
        path = out / "map.png"
        save_map(definition, journal, path)
        print(f"wrote {path}")
    return sweep_exit(journal)


def sweep_exit(journal: Journal) -> int:
    """The sweep's exit once every run has a row: 0, whatever the programs and the robot
    did in them (exits 1 and 2 are what a sweep studies); EXIT_INTERNAL (3) when some row
    has exit 3, a run without a result: rrl failed in it, or its workers died
    (E_WORKER_LOST, which ``--resume`` runs again). A script that runs sweeps then knows
    the table has holes without reading it."""
    holes = sum(o.row.get("exit") == str(EXIT_INTERNAL) for o in journal.outcomes.values())
    return EXIT_INTERNAL if holes else EXIT_OK


def _interrupted(definition: SweepDefinition, journal: Journal, dask_client: Any) -> int:
    """Ctrl-C (or SIGTERM) at any moment once DIR is open: results.csv from the rows so far
    first, then one line saying how to go on, the workers stopped; exit 130. A further
    Ctrl-C or SIGTERM while the workers stop ends the sweep at once, with the same exit:
    the rows are fsynced already and the workers end with this process."""

    def now(signum: int, frame: FrameType | None) -> None:
        with contextlib.suppress(OSError, ValueError):
            sys.stderr.flush()
        os._exit(EXIT_INTERRUPTED)

    signal.signal(signal.SIGINT, now)
    signal.signal(signal.SIGTERM, now)
    journal.write_results()
    done = sum(not o.lost for o in journal.outcomes.values())
    print(
        f"rrl: interrupted: {done} of {definition.run_count} runs done, in {journal.directory}; "
        "the same rrl sweep command with --resume runs the others",
        file=sys.stderr,
        flush=True,
    )
    _quiet_cluster_shutdown()
    if dask_client is not None:
        with contextlib.suppress(Exception):
            dask_client.close()
    # Stopped: what is left is the interpreter's exit, where Python puts back the default
    # action of a signal whose handler is Python's (a Ctrl-C would then kill the process
    # by SIGINT instead of exit 130); an ignored signal stays ignored.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    return EXIT_INTERRUPTED


def _quiet_cluster_shutdown() -> None:
    """After Ctrl-C the client and the cluster are closed with their tasks pending; Dask's
    event loop then logs the cancelled calls as tracebacks ("tornado.application"): the
    user asked for the stop, and says so with one line (rrl: interrupted)."""
    families = ("tornado", "distributed", "asyncio")
    names = [n for n in logging.root.manager.loggerDict if n.split(".")[0] in families]  # each may set its own level
    for name in (*families, *names):
        logging.getLogger(name).setLevel(logging.CRITICAL + 1)


def _terminate_as_interrupt() -> None:
    """``kill`` (SIGTERM) ends the sweep as Ctrl-C does: the workers are stopped and
    results.csv written from the rows so far."""

    def handler(signum: int, frame: FrameType | None) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, handler)


def _progress(total: int) -> Any:
    """A tqdm bar on stderr when it is a terminal; otherwise nothing is drawn."""
    from tqdm import tqdm

    return tqdm(total=total, unit="run", file=sys.stderr, disable=not sys.stderr.isatty(), dynamic_ncols=True)


# ------------------------------------------------------------------ summary


def _mean(values: Sequence[float]) -> str:
    return f"{sum(values) / len(values):.3f}" if values else "-"


def summary(definition: SweepDefinition, journal: Journal, earlier: int) -> str:
    """The table printed at the end: one line per grid point (its seeds together):
    runs, exits 0/1/2, faults, how many first FTRACKs settled, their mean settle time,
    the largest overshoot, mean rms error, lift-offs. Fixed formats."""
    outcomes = [journal.outcomes[r] for r in sorted(journal.outcomes)]
    done = len(outcomes)
    lines = [
        f"sweep of {definition.program_name}: {definition.run_count} runs "
        f"({' x '.join(str(len(g.texts)) for g in definition.grids)} grid points x {definition.seeds} seeds), "
        f"{done - earlier} run now, {earlier} before; {journal.results_path}"
    ]
    if done < definition.run_count:
        lines.append(f"  {definition.run_count - done} runs missing: rrl sweep ... --resume runs them")
    lost = sum(o.lost for o in outcomes)
    if lost:
        lines.append(
            f"  {lost} runs lost their worker processes ({WORKER_LOST}: they died running them, "
            "docs/sweep.md): rrl sweep ... --resume runs them again"
        )
    keys = [g.key for g in definition.grids]
    widths = [max(len(k), *(len(t) for t in g.texts)) for k, g in zip(keys, definition.grids, strict=True)]
    head = "  ".join(k.rjust(w) for k, w in zip(keys, widths, strict=True))
    lines.append(
        f"{head}  {'runs':>4} {'ok':>4} {'err':>4} {'fault':>5} {'settled':>7} {'settle_s':>8} "
        f"{'max over%':>9} {'rms_n':>7} {'liftoffs':>8}  faults"
    )
    groups: dict[tuple[str, ...], list[RunOutcome]] = {}
    for o in outcomes:
        groups.setdefault(tuple(o.row.get(k, "") for k in keys), []).append(o)
    for point, group in groups.items():
        rows = [o.row for o in group]
        settles = [float(r["settle_s"]) for r in rows if r.get("settle_s")]
        overs = [float(r["overshoot_pct"]) for r in rows if r.get("overshoot_pct")]
        rms = [float(r["rms_n"]) for r in rows if r.get("rms_n")]
        lifts = sum(int(r["liftoffs"]) for r in rows if r.get("liftoffs"))
        faults = sorted({r["fault"] for r in rows if r.get("fault")})
        cells = "  ".join(v.rjust(w) for v, w in zip(point, widths, strict=True))
        lines.append(
            f"{cells}  {len(rows):4d} {sum(r['exit'] == '0' for r in rows):4d} "
            f"{sum(r['exit'] in ('1', '3') for r in rows):4d} {sum(r['exit'] == '2' for r in rows):5d} "
            f"{len(settles):7d} {_mean(settles):>8} {(f'{max(overs):.2f}' if overs else '-'):>9} "
            f"{_mean(rms):>7} {lifts:8d}  {' '.join(faults)}".rstrip()
        )
    errors = [o for o in outcomes if o.row.get("exit") in ("1", "3") and o.message]
    for o in errors[:3]:
        lines.append(f"run {o.run}: exit {o.row['exit']}: {o.message}")
    if len(errors) > 3:
        lines.append(f"... and {len(errors) - 3} more runs with errors (exit 1 or 3)")
    return "\n".join(lines)


# ------------------------------------------------------------------ the stability map

MAP_NAMES = ("stable", "not settled", "bouncing", "fault", "error")
MAP_COLORS = ("tab:green", "tab:orange", "tab:red", "k", "tab:gray")


def plot_keys(definition: SweepDefinition) -> tuple[int, int]:
    """The two numeric grids ``--plot`` draws; UsageError before the run if there are not two."""
    numeric = [i for i, g in enumerate(definition.grids) if g.numeric]
    if len(definition.grids) != 2 or len(numeric) != 2:
        raise UsageError(
            "--plot draws a map of two numeric grid keys: give exactly two --grid options with numbers "
            f"(given: {', '.join(g.key for g in definition.grids)})"
        )
    return numeric[0], numeric[1]


def outcome_code(rows: Sequence[dict[str, str]]) -> int:
    """One grid point's outcome over its seeds (the worst counts): 4 a program or cell
    error, 3 a fault, 2 bouncing (contact lost in the first FTRACK), 1 not settled,
    0 stable (settled, contact kept)."""
    code = 0
    for r in rows:
        if r["exit"] in ("1", "3"):
            c = 4
        elif r["exit"] == "2":
            c = 3
        elif r.get("liftoffs", "0") not in ("", "0"):
            c = 2
        elif not r.get("settle_s"):
            c = 1
        else:
            c = 0
        code = max(code, c)
    return code


def save_map(definition: SweepDefinition, journal: Journal, path: Path) -> None:
    """DIR/map.png: one square per grid point, coloured by :func:`outcome_code`; the axes
    logarithmic where a key's values are positive and span a factor of 10 or more."""
    from matplotlib.figure import Figure

    from rrl.sim.plot import save_png

    ix, iy = plot_keys(definition)
    gx, gy = definition.grids[ix], definition.grids[iy]
    groups: dict[tuple[str, str], list[dict[str, str]]] = {}
    for o in journal.outcomes.values():
        groups.setdefault((o.row[gx.key], o.row[gy.key]), []).append(o.row)
    fig = Figure(figsize=(9.5, 5))
    ax = fig.subplots()
    points = {(tx, ty): outcome_code(rows) for (tx, ty), rows in groups.items()}
    for code, (name, color) in enumerate(zip(MAP_NAMES, MAP_COLORS, strict=True)):
        chosen = [
            (gx.values[gx.texts.index(tx)], gy.values[gy.texts.index(ty)])
            for (tx, ty), c in points.items()
            if c == code
        ]
        label = name if chosen else f"{name} (none)"
        xs = [float(x) for x, _ in chosen]
        ys = [float(y) for _, y in chosen]
        ax.scatter(xs, ys, s=90, color=color, label=label, marker="s", gid=f"map-{code}")
    for grid, set_scale, set_ticks in ((gx, ax.set_xscale, ax.set_xticks), (gy, ax.set_yscale, ax.set_yticks)):
        values = [float(v) for v in grid.values]
        if min(values) > 0 and max(values) / min(values) >= 10:
            set_scale("log")
        set_ticks(values, list(grid.texts))
    ax.minorticks_off()
    ax.margins(0.08)
    ax.set_xlabel(gx.key)
    ax.set_ylabel(gy.key)
    seeds = f", worst of {definition.seeds} seeds" if definition.seeds > 1 else ""
    ax.set_title(f"{definition.program_name}: outcome of the first FTRACK{seeds}", fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    fig.tight_layout()
    save_png(fig, path, dpi=90)
