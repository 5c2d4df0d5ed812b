"""Speed of a run at two git revisions of rrl, measured side by side.

On a shared machine an absolute time says as much about the other jobs as about the code,
and the machine reference (benchmarks/machine.py) does not follow every kind of load. Two
revisions timed in turn, in the same minutes, compare the code: each revision is checked
out into a temporary git worktree and timed in a fresh subprocess that imports rrl from
that tree (not the installed one), the subprocesses alternating ``--rounds`` times. Each
subprocess runs the press of benchmarks/bench_sweep.py (``PRESS_5S``: 5 s of robot time,
a 2 s FTRACK) ``--runs`` times after one warm-up run, as ``rrl sweep`` runs it
(``rrl.sweep.run_one``), three times over, and reports its best time per run (the
benchmarks' one timer, ``machine.best_time``).

Prints per revision the best and the median of the rounds, and the ratio.

``--instructions``: instead of timing, count the machine instructions of the runs
(valgrind's callgrind, counting only while the runs run: the warm-up, the imports and the
start-up are left out): the same count whatever else the machine does, so one
measurement per revision compares them; cache misses and the like are not in it.

Run: python benchmarks/compare_revisions.py OLD [NEW] [--rounds 3] [--runs 6] [--instructions]
(NEW defaults to the working tree as it is.)
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent

# Runs in the subprocess: rrl from the tree given as argv[1], the press from this folder;
# then one of the two measurements below.
_SETUP = r"""
import sys, tempfile
sys.meta_path = [f for f in sys.meta_path if "editable" not in repr(f).lower()]  # not the installed rrl
sys.path.insert(0, sys.argv[1])
sys.path.insert(1, sys.argv[2])
import rrl
assert rrl.__file__.startswith(sys.argv[1]), rrl.__file__
from pathlib import Path
from bench_sweep import sweep_definition
from machine import best_time
from rrl.sweep import run_one
runs = int(sys.argv[3])
definition = sweep_definition(Path(tempfile.mkdtemp()), runs)
specs = definition.runs()[:runs]
run_one(definition, specs[0])
"""
_CHILD = (
    _SETUP
    + r"""
print(best_time(lambda: [run_one(definition, spec) for spec in specs], 3) / len(specs))
"""
)
# The same runs, counted: callgrind starts with counting off and callgrind_control turns it
# on for the runs alone.
_COUNTED_CHILD = (
    _SETUP
    + r"""
import os, subprocess
subprocess.run(["callgrind_control", "-i", "on", str(os.getpid())], check=True, capture_output=True)
for spec in specs:
    run_one(definition, spec)
subprocess.run(["callgrind_control", "-i", "off", str(os.getpid())], check=True, capture_output=True)
"""
)


def count_tree(tree: Path, runs: int, directory: Path) -> float:
    """Machine instructions per run of the press in ``tree`` (callgrind)."""
    out = subprocess.run(
        ["valgrind", "--tool=callgrind", "--instr-atstart=no", f"--callgrind-out-file={directory / 'cg.out'}",
         sys.executable, "-c", _COUNTED_CHILD, str(tree), str(HERE), str(runs)],
        capture_output=True, text=True, check=False, env={"PATH": "/usr/bin:/bin", "RRL_CACHE": "off"},
    )  # fmt: skip
    collected = [line for line in out.stderr.splitlines() if "Collected :" in line]
    if out.returncode != 0 or not collected:
        raise SystemExit(f"{tree}: the counted run failed:\n{out.stderr[-3000:]}")
    return int(collected[-1].split()[-1]) / runs


def time_tree(tree: Path, runs: int) -> float:
    out = subprocess.run(
        [sys.executable, "-c", _CHILD, str(tree), str(HERE), str(runs)],
        capture_output=True,
        text=True,
        check=False,
        env={"PATH": "/usr/bin:/bin", "RRL_CACHE": "off"},
    )
    if out.returncode != 0:
        raise SystemExit(f"{tree}: the timed run failed:\n{out.stderr[-3000:]}")
    return float(out.stdout.split()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("old", help="a git revision (commit, tag, branch)")
    parser.add_argument("new", nargs="?", help="another revision (default: the working tree)")
    parser.add_argument("--rounds", type=int, default=3, help="alternations (default 3)")
    parser.add_argument("--runs", type=int, default=6, help="runs per timing (default 6)")
    parser.add_argument("--instructions", action="store_true", help="count instructions (callgrind), once per tree")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="rrl-compare-") as tmp:
        trees: dict[str, Path] = {}
        for label, rev in (("old", args.old), ("new", args.new)):
            if rev is None:
                trees[f"{label} (working tree)"] = REPO
                continue
            path = Path(tmp) / label
            subprocess.run(["git", "-C", str(REPO), "worktree", "add", "-q", "--detach", str(path), rev], check=True)
            trees[f"{label} ({rev})"] = path
        try:
            if args.instructions:
                counts = {name: count_tree(tree, args.runs, Path(tmp)) for name, tree in trees.items()}
                for name, count in counts.items():
                    print(f"{name:<40} {count / 1e6:9.2f} million instructions per run")
                old_c, new_c = counts.values()
                print(f"new against old: {new_c / old_c:.4f} of the instructions ({100 * (new_c / old_c - 1):+.2f} %)")
                return
            times: dict[str, list[float]] = {name: [] for name in trees}
            for _ in range(args.rounds):
                for name, tree in trees.items():
                    times[name].append(time_tree(tree, args.runs))
        finally:
            for tree in trees.values():
                if tree != REPO:
                    subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force", str(tree)], check=False)
    for name, values in times.items():
        print(f"{name:<40} best {min(values) * 1e3:7.1f} ms per run, median {statistics.median(values) * 1e3:7.1f} ms")
    old_t, new_t = times.values()
    print(
        f"new against old: {min(old_t) / min(new_t):.3f}x as fast (best), "
        f"{statistics.median(old_t) / statistics.median(new_t):.3f}x (median)"
    )


if __name__ == "__main__":
    main()
