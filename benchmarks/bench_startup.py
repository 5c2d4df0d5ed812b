"""Start-up of ``rrl``: whole commands as new processes, against importing numpy and pinocchio.

Prints the best of ``--repeat`` wall times, each command in a fresh Python process:

- ``python -c "import numpy, pinocchio"`` — the floor: the two imports a run cannot do
  without (the arm is Pinocchio's);
- ``rrl run`` of a one-line program (``HOME``), its trace to a pipe;
- ``rrl check programs/deburr.rrl``;
- the same ``rrl run`` with an empty cache (``RRL_CACHE`` a new directory each time:
  the parser tables built, the design, the servo's step maps and the workpiece's
  profile table computed, scipy's signal, optimize, linalg and interpolate imported),
  what the first run after an installation or an upgrade costs;

and the ratio of each to the floor (issue 11, item 7: a whole ``rrl run`` of one line
within 2.5 times the floor). The other runs take everything from the user's cache (rrl.cache;
one run before the timed ones writes it); the machine reference of benchmarks/machine.py is
printed beside the figures, because this shared machine's speed drifts.

    python benchmarks/bench_startup.py [--repeat R] [--tree DIR]

``--tree DIR`` measures the rrl package of another checkout instead of the installed one
(before and after a change: ``git worktree add /tmp/old COMMIT``, then ``--tree
/tmp/old``). ``--imports`` also lists the modules of scipy and matplotlib a plain run
imports (none is the goal).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from machine import reference_s  # benchmarks/machine.py

ROOT = Path(__file__).resolve().parents[1]
DEBURR = ROOT / "programs" / "deburr.rrl"

# Put first on the path the rrl of --tree (an editable install's finder would win over
# the path: it is taken out); the same lines start every rrl process.
_TREE_SETUP = """import sys
tree = {tree!r}
if tree:
    sys.meta_path[:] = [f for f in sys.meta_path if "editable" not in repr(f).lower()]
    sys.path.insert(0, tree)
"""
_RRL_MAIN = "from rrl.cli import main\nstatus = main(sys.argv[1:])\n"
_HEAVY = ("scipy", "matplotlib")


def best_s(command: list[str], repeat: int, cold_cache_in: Path | None = None) -> float:
    """The shortest wall time of ``repeat`` runs of ``command`` (its output discarded);
    with ``cold_cache_in``, each run gets a new, empty cache directory there (named by
    ``RRL_CACHE`` and by the per-cache variables of checkouts before rrl.cache, so that
    ``--tree`` of one of those measures the same empty cache)."""
    best = float("inf")
    for n in range(repeat):
        env = None
        if cold_cache_in is not None:
            empty = str(cold_cache_in / f"cache{n}")
            env = dict(os.environ, RRL_CACHE=empty, RRL_DESIGN_CACHE=empty, RRL_PARSER_CACHE=empty)
        start = time.perf_counter()
        subprocess.run(command, check=True, stdout=subprocess.DEVNULL, env=env)
        best = min(best, time.perf_counter() - start)
    return best


def rrl_command(tree: str, *args: str) -> list[str]:
    return [sys.executable, "-c", _TREE_SETUP.format(tree=tree) + _RRL_MAIN + "sys.exit(status)", *args]


def heavy_imports(tree: str, *args: str) -> list[str]:
    """Top-level names of the heavy packages (``_HEAVY``) imported by ``rrl ARGS``."""
    report = (
        "import sys as _s\n"
        f"print(' '.join(sorted({{m for m in _s.modules if m.split('.')[0] in {_HEAVY!r}}})), file=_s.stderr)\n"
    )
    code = _TREE_SETUP.format(tree=tree) + _RRL_MAIN + report
    done = subprocess.run([sys.executable, "-c", code, *args], check=True, stdout=subprocess.DEVNULL,
                          stderr=subprocess.PIPE, text=True)  # fmt: skip
    return done.stderr.split()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7, help="runs of each command; the best counts (default 7)")
    parser.add_argument("--tree", default="", help="measure the rrl package of this checkout")
    parser.add_argument("--imports", action="store_true", help="list the scipy/matplotlib modules a plain run imports")
    args = parser.parse_args()
    if args.repeat < 1:
        parser.error("--repeat must be >= 1")
    with tempfile.TemporaryDirectory() as tmp:
        home = Path(tmp) / "home.rrl"
        home.write_text("HOME\n", encoding="utf-8")
        run = rrl_command(args.tree, "run", str(home))
        check = rrl_command(args.tree, "check", str(DEBURR))
        subprocess.run(run, check=True, stdout=subprocess.DEVNULL)  # fills the user's cache
        reference = reference_s()
        floor = best_s([sys.executable, "-c", "import numpy, pinocchio"], args.repeat)
        run_s = best_s(run, args.repeat)
        check_s = best_s(check, args.repeat)
        cold_s = best_s(run, args.repeat, cold_cache_in=Path(tmp))
        reference = min(reference, reference_s())
        print(f"machine reference            {reference:7.3f} s  (benchmarks/machine.py, best of 2)")
        print(f"import numpy, pinocchio      {floor:7.3f} s  best of {args.repeat}")
        print(f"rrl run (HOME, one line)     {run_s:7.3f} s  {run_s / floor:5.2f} x the imports")
        print(f"rrl check programs/deburr.rrl{check_s:7.3f} s  {check_s / floor:5.2f} x the imports")
        print(f"rrl run, empty cache         {cold_s:7.3f} s  {cold_s / floor:5.2f} x the imports")
        if args.imports:
            names = heavy_imports(args.tree, "run", str(home))
            tops = sorted({name for name in names if name.count(".") <= 1})
            print(f"scipy/matplotlib modules of the plain run: {len(names)}: {' '.join(tops) or '-'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
