"""Speed of ``rrl sweep``: runs of a 5 s press program (a 2 s FTRACK) on 1 and 2 workers.

The issue's targets: 1000 runs in at most 60 s on a 2-core machine, and 2 workers at
least 1.6 times as fast as 1. Figures:

  in-process  rrl.sweep.run_one run by run in this process: the simulation alone, the
              floor any number of workers divides;
  workers=N   the whole sweep through distributed.Client on an embedded LocalCluster of
              N worker processes: cluster start, the runs (each a task), the journal
              (rows.jsonl appended and fsynced per run) and results.csv; "start" is the
              cluster's start-up, "runs" the rest.

Each figure is measured between two runs of the machine reference (benchmarks/machine.py)
and also given in references (wall / reference), the figure that carries from run to run
on this shared machine. The projection for 1000 runs adds the measured start to 1000 times
the measured per-run time.

``--profile`` prints instead where the time of one in-process run goes (cProfile, the
functions with the most cumulative time).

Run: python benchmarks/bench_sweep.py [--runs 1000] [--workers 1,2] [--profile]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from machine import reference_s  # benchmarks/machine.py

import rrl
from rrl.sweep import Journal, client, define, execute, run_one

# A 5.00 s press: 1.91 s to approach and calibrate, the 2 s FTRACK, 0.55 s to withdraw
# 60 mm and 0.53 s of standing still.
PRESS_5S = """\
MAXSP = 500 30
SPEED = 40
TCP 1 = 0 350 0 0 0 0
APPRO TO 1 FOR 0 -10 0
CALIBRATE FS
FSEL 0 1 0 0 0 0
FTRACK 0 50 0 0 0 0 UNTIL TIME 2
DEPART FOR 0 -60 0
DELAY 0.53
"""
STIFFNESSES = "0.5,1,2,4,8"  # N/mm; the seeds make up the rest of the runs


def sweep_definition(directory: Path, runs: int):  # -> SweepDefinition
    program = directory / "press5.rrl"
    program.write_text(PRESS_5S, encoding="utf-8")
    count = len(STIFFNESSES.split(","))
    seeds = max(1, -(-runs // count))
    return define(program, [f"workpiece.stiffness={STIFFNESSES}"], seeds=seeds)


def in_process(definition, runs: int) -> float:
    specs = definition.runs()[:runs]
    run_one(definition, specs[0])  # warm: imports, the design cache
    start = time.perf_counter()
    for spec in specs:
        outcome = run_one(definition, spec)
        assert outcome.row["exit"] == "0", outcome
    return (time.perf_counter() - start) / len(specs)


def whole_sweep(definition, runs: int, workers: int, directory: Path) -> tuple[float, float, int, float, float]:
    """(start s, runs s, rows, CPU s of the workers, CPU s of this process) of one sweep.
    The CPU seconds carry over to a machine whose cores are free: on a shared machine the
    wall time of 2 workers says more about the other jobs than about the sweep."""
    specs = definition.runs()[:runs]
    journal = Journal.open(directory / f"out{workers}", definition, resume=False)
    t0 = time.perf_counter()
    with client(workers, None) as dask_client:
        dask_client.wait_for_workers(workers)
        cpu0 = sum(dask_client.run(time.process_time).values())
        own0 = time.process_time()
        t1 = time.perf_counter()
        execute(definition, specs, dask_client, journal.add)
        journal.write_results()
        t2 = time.perf_counter()
        own = time.process_time() - own0
        cpu = sum(dask_client.run(time.process_time).values()) - cpu0
    return t1 - t0, t2 - t1, len(journal.outcomes), cpu, own


def profile_one() -> None:
    import cProfile
    import pstats

    with tempfile.TemporaryDirectory(prefix="bench-sweep-") as tmp:
        definition = sweep_definition(Path(tmp), 1)
        spec = definition.runs()[0]
        run_one(definition, spec)  # warm
        profiler = cProfile.Profile()
        profiler.runcall(run_one, definition, spec)
    pstats.Stats(profiler).sort_stats("cumulative").print_stats(25)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1000, help="runs per sweep (default 1000, the issue's)")
    parser.add_argument("--workers", default="1,2", help="worker counts to measure (default 1,2)")
    parser.add_argument("--in-process", type=int, default=10, help="runs timed in this process (default 10)")
    parser.add_argument("--profile", action="store_true", help="profile one in-process run and stop")
    args = parser.parse_args()
    if args.profile:
        profile_one()
        return
    counts = [int(w) for w in args.workers.split(",")]
    with tempfile.TemporaryDirectory(prefix="bench-sweep-") as tmp:
        directory = Path(tmp)
        definition = sweep_definition(directory, max(args.runs, args.in_process))
        probe = run_one(definition, definition.runs()[0])
        robot_s = rrl.run_text(PRESS_5S).robot_time_s
        print(f"press program: {robot_s:.2f} s of robot time, a 2 s FTRACK; first run: {probe.row}")
        before = reference_s()
        per_run = in_process(definition, args.in_process)
        ref = 0.5 * (before + reference_s())
        print(f"{'what':<12} {'start s':>8} {'runs s':>8} {'s per run':>10} {'reference s':>12} "
              f"{'refs per run':>13} {'1000 runs s':>12}")  # fmt: skip
        print(f"{'in-process':<12} {'-':>8} {per_run * args.in_process:8.2f} {per_run:10.4f} {ref:12.3f} "
              f"{per_run / ref:13.4f} {1000 * per_run:12.1f}")  # fmt: skip
        per_worker: dict[int, float] = {}
        total: dict[int, float] = {}
        in_refs: dict[int, tuple[float, float]] = {}  # (start, per run) in references
        cpu_lines = []
        for workers in counts:
            before = reference_s()
            start_s, runs_s, done, cpu, own = whole_sweep(definition, args.runs, workers, directory)
            ref = 0.5 * (before + reference_s())
            assert done == args.runs
            per_worker[workers] = runs_s / done
            total[workers] = start_s + runs_s
            in_refs[workers] = (start_s / ref, runs_s / done / ref)
            print(f"{'workers=' + str(workers):<12} {start_s:8.2f} {runs_s:8.2f} {runs_s / done:10.4f} {ref:12.3f} "
                  f"{runs_s / done / ref:13.4f} {start_s + 1000 * runs_s / done:12.1f}")  # fmt: skip
            cpu_lines.append(
                f"workers={workers}: CPU per run {cpu / done:.4f} s in the workers ({cpu / done / ref:.4f} refs), "
                f"{own / done:.4f} s in this process (scheduler, client, journal)"
            )
        for line in cpu_lines:
            print(line)
        if 2 in in_refs:
            # The target in the machine's own unit: 1000 runs take start + 1000 x per run
            # references, so they fit in 60 s while a reference takes at most this long.
            start_refs, run_refs = in_refs[2]
            projected = start_refs + 1000 * run_refs
            print(
                f"1000 runs on 2 workers: {projected:.1f} references; within 60 s while the machine "
                f"reference is below {60.0 / projected:.3f} s"
            )
        if 1 in per_worker and 2 in per_worker:
            print(
                f"2 workers against 1: {per_worker[1] / per_worker[2]:.2f}x as fast over the runs, "
                f"{total[1] / total[2]:.2f}x over the whole sweep (start included)"
            )


if __name__ == "__main__":
    main()
