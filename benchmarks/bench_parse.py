"""Start-up and parse speed of the RRL front end.

Prints, each beside the machine reference measured in the same run (benchmarks/machine.py:
the seconds of 10**7 iterations of ``total += i``; a time divided by it carries from
machine to machine):

- start-up: the wall time of ``rrl check programs/deburr.rrl`` as a new process (the
  best of ``--repeat``), with the parser tables loaded from the cache and built from
  the grammar (removed from the cache before each run);
- ``rrl.lang.parse`` of programs/deburr.rrl (15 lines), per call;
- throughput: ``parse`` and ``parse`` + ``check`` of a generated program of ``--lines``
  lines with a realistic mix of statements (motions, force control, I/O, comments,
  labels, variables, IF, parenthesised arguments);
- trailing blanks (issue 9, item 7): ``HOME`` followed by N and 4N blanks, and the
  generated program with every line padded to 132 columns, against the unpadded one;
  linear parsing keeps both ratios near 4 and 1.

    python benchmarks/bench_parse.py [--lines N] [--repeat R] [--blanks N] [--tree DIR]

``--tree DIR`` measures the rrl package of another checkout instead of the installed
one (before and after a change: ``git worktree add /tmp/old COMMIT``, then ``--tree
/tmp/old``); ``--no-startup`` skips the process start-ups.
"""

from __future__ import annotations

import argparse
import os
import random
import subprocess
import sys
import tempfile
from pathlib import Path

from machine import best_time, reference_s  # benchmarks/machine.py

# Put first on the path the rrl of --tree (an editable install's finder would win over
# the path: it is taken out). The same lines start the `rrl check` processes.
_TREE_SETUP = """import sys
tree = {tree!r}
if tree:
    sys.meta_path[:] = [f for f in sys.meta_path if "editable" not in repr(f).lower()]
    sys.path.insert(0, tree)
"""
_TREE = sys.argv[sys.argv.index("--tree") + 1] if "--tree" in sys.argv[:-1] else ""
exec(_TREE_SETUP.format(tree=_TREE))

from rrl.errors import Source  # noqa: E402
from rrl.lang import check, parse  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DEBURR = ROOT / "programs" / "deburr.rrl"

# (weight, template); {n} is a running number, {v} a small value, {l} a location
MIX = [
    (10, "MOVE TO {l}"),
    (6, "MOVES TO {l}"),
    (8, "APPRO TO {l} FOR 0 -{v} 0"),
    (6, "DEPART FOR 0 -{v} 0"),
    (4, "POINT P{n} = {v}00 {v} 300 -90 0 0"),
    (3, "HERE H{n}"),
    (4, "SPEED = {v}0"),
    (4, "FSEL 0 1 0 0 2 3"),
    (8, "FTRACK 10.0 70.0 0 0 0 0 UNTIL SIG 0"),
    (3, "FTRACK 10 {v}0 0 0 0 0 UNTIL TIME 2.5"),
    (2, "CALIBRATE FS"),
    (4, "SIGNAL {s}"),
    (2, "WAIT SIG 1"),
    (2, "DELAY 0.{v}"),
    (8, "* comment: pass {n} of the deburring path"),
    (4, ""),
    (3, "N = N + 1"),
    (2, "IF N < {v} THEN GOTO 10"),
    (2, "DEPART FOR 0 (BACK - {v}) 0"),
    (2, "HOME"),
]


def program(lines: int, seed: int = 1, pad: int = 0) -> str:
    """A valid program of ``lines`` lines; ``pad``: blanks to make every line that long."""
    rng = random.Random(seed)
    weights = [w for w, _ in MIX]
    templates = [t for _, t in MIX]
    out = [
        "MAXSP = 1000 40",
        "TCP 1 = 0 350 0 0 0 0",
        "POINT 1 = 600 0 300 -90 0 0",
        "N = 0",
        "BACK = 10",
        "CALIBRATE FS",
        "FSEL 0 1 0 0 2 3",
        "10 HOME",
    ]
    for n in range(len(out), lines):
        t = rng.choices(templates, weights)[0]
        text = t.format(
            n=n,
            v=rng.randint(1, 9),
            l=rng.choice(["1", "P" + str(max(n - 50, 0)), "1"]),
            s=rng.choice(["1", "-1", "2", "-2"]),
        )
        out.append(f"{n + 100} {text}" if n % 10 == 0 and text else text)
    return "\n".join(line.ljust(pad) for line in out[:lines]) + "\n"


best = best_time  # benchmarks/machine.py


def startup_s(repeat: int, cache: bool) -> float:
    """Wall time of ``rrl check programs/deburr.rrl`` in a new process (best of repeat)."""
    env = dict(os.environ)
    own = tempfile.TemporaryDirectory()
    if not cache:
        env["RRL_PARSER_CACHE"] = "off"  # a checkout from before rrl.cache
        env["RRL_CACHE"] = own.name  # rrl.cache: the other caches kept, the parser tables removed per run
    code = _TREE_SETUP.format(tree=_TREE) + "from rrl.cli import main\nsys.exit(main(sys.argv[1:]))\n"
    command = [sys.executable, "-c", code, "check", str(DEBURR)]
    subprocess.run(command, env=env, check=True)  # writes the cache

    def once() -> None:
        for tables in Path(own.name).glob("parser-*"):
            tables.unlink()
        subprocess.run(command, env=env, check=True)

    with own:
        return best(once, repeat)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lines", type=int, default=20_000, help="generated program length (default 20000)")
    ap.add_argument("--repeat", type=int, default=5, help="runs per measurement; the best is reported")
    ap.add_argument("--blanks", type=int, default=10_000, help="trailing blanks after HOME (default 10000; also 4x)")
    ap.add_argument("--tree", default="", help="a checkout whose rrl package is measured (default: the installed one)")
    ap.add_argument("--no-startup", action="store_true", help="skip the rrl check start-ups")
    args = ap.parse_args()
    t_ref0 = reference_s(args.repeat)

    rows: list[tuple[str, float, str]] = []
    if not args.no_startup:
        rows.append(("rrl check deburr.rrl, cached tables", startup_s(args.repeat, True), "process"))
        rows.append(("rrl check deburr.rrl, tables built", startup_s(args.repeat, False), "process"))

    deburr = Source(str(DEBURR), DEBURR.read_text(encoding="utf-8"))
    parse(deburr)  # build the parser once, outside the timing
    rows.append(("parse deburr.rrl", best(lambda: parse(deburr), args.repeat * 20), "call"))

    text = program(args.lines)
    source = Source("bench.rrl", text)
    prog = parse(source)  # also makes sure the generated program is valid
    locations = {"1"} | {f"P{n}" for n in range(args.lines)}
    problems = [d for d in check(prog, locations=locations) if d.severity == "error"]
    assert not problems, problems[:3]
    t_parse = best(lambda: parse(source), args.repeat)
    t_both = best(lambda: check(parse(source), locations=locations), args.repeat)
    padded = Source("padded.rrl", program(args.lines, pad=132))
    t_padded = best(lambda: parse(padded), args.repeat)
    rows.append((f"parse {args.lines} lines", t_parse, f"{args.lines / t_parse:.0f} lines/s"))
    rows.append((f"parse + check {args.lines} lines", t_both, f"{args.lines / t_both:.0f} lines/s"))
    rows.append((f"parse {args.lines} lines padded to 132", t_padded, f"{t_padded / t_parse:.2f}x unpadded"))

    n = args.blanks
    one = Source("blanks.rrl", "HOME" + " " * n)
    four = Source("blanks.rrl", "HOME" + " " * (4 * n))
    t_one = best(lambda: parse(one), args.repeat)
    t_four = best(lambda: parse(four), args.repeat)
    rows.append((f"parse HOME + {n} blanks", t_one, "call"))
    rows.append((f"parse HOME + {4 * n} blanks", t_four, f"{t_four / t_one:.2f}x the {n}"))
    t_ref = min(t_ref0, reference_s(args.repeat))

    print(f"{'measurement':<42} {'seconds':>9} {'/ reference':>12}  note")
    for name, t, note in rows:
        print(f"{name:<42} {t:>9.4f} {t / t_ref:>12.4f}  {note}")
    print(f"rrl from {Path(sys.modules['rrl'].__file__).parent}")
    print(f"machine reference: 10**7 iterations of 'total += i' take {t_ref:.3f} s (best before and after)")


if __name__ == "__main__":
    main()
