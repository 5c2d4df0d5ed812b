"""Parse speed of the RRL front end.

Generates a program of N lines (default 100 000) with a realistic mix of statements
(motions, force control, I/O, comments, some variables and loops), then times
``rrl.lang.parse`` and ``parse`` + ``check`` and prints lines per second. It also
prints a machine reference measured in the same run: the time of 10**7 iterations of
``total += i`` in a Python for loop, so figures from different machines (or a loaded
one) can be compared.

    python benchmarks/bench_parse.py [--lines N] [--repeat R]
"""

from __future__ import annotations

import argparse
import random
import time

from machine import reference_s  # benchmarks/machine.py
from rrl.errors import Source
from rrl.lang import check, parse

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


def program(lines: int, seed: int = 1) -> str:
    rng = random.Random(seed)
    weights = [w for w, _ in MIX]
    templates = [t for _, t in MIX]
    out = ["MAXSP = 1000 40", "TCP 1 = 0 350 0 0 0 0", "POINT 1 = 600 0 300 -90 0 0", "N = 0", "BACK = 10",
           "CALIBRATE FS", "FSEL 0 1 0 0 2 3", "10 HOME"]
    for n in range(len(out), lines):
        t = rng.choices(templates, weights)[0]
        text = t.format(n=n, v=rng.randint(1, 9), l=rng.choice(["1", "P" + str(max(n - 50, 0)), "1"]),
                        s=rng.choice(["1", "-1", "2", "-2"]))
        out.append(f"{n + 100} {text}" if n % 10 == 0 and text else text)
    return "\n".join(out[:lines]) + "\n"


def best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lines", type=int, default=100_000, help="program length (default 100000)")
    ap.add_argument("--repeat", type=int, default=3, help="runs per measurement; the best is reported")
    args = ap.parse_args()
    text = program(args.lines)
    source = Source("bench.rrl", text)
    parse(Source("warm-up.rrl", "HOME\nx = (1 + 2)\n"))  # build the lark parser once, outside the timing
    prog = parse(source)  # also makes sure the generated program is valid
    locations = {"1"} | {f"P{n}" for n in range(args.lines)}
    problems = [d for d in check(prog, locations=locations) if d.severity == "error"]
    assert not problems, problems[:3]
    t_parse = best(lambda: parse(source), args.repeat)
    t_both = best(lambda: check(parse(source), locations=locations), args.repeat)
    t_ref = reference_s(args.repeat)
    print(f"{'stage':<14} {'lines':>8} {'seconds':>8} {'lines/s':>10}")
    for name, t in (("parse", t_parse), ("parse+check", t_both)):
        print(f"{name:<14} {args.lines:>8} {t:>8.3f} {args.lines / t:>10.0f}")
    print(f"machine reference: 10**7 iterations of 'total += i' take {t_ref:.3f} s")


if __name__ == "__main__":
    main()
