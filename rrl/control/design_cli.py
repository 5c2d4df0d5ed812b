"""`rrl design`: the force-loop root-locus design on the command line.

rrl/cli.py registers :func:`add_arguments` and :func:`run`; this module only parses
its own options, calls :mod:`rrl.control.design` and writes the summary to stdout.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import TextIO

import numpy as np

from rrl.cell import BOUNDS
from rrl.control import design as fd
from rrl.errors import UsageError
from rrl.files import PLOT_FORMATS, OutputTarget, output_target, replacing

# The ranges of the options (docs/reliability.md). The designer's work grows with the
# delay (each sample is one more closed-loop pole to find at every gain it tries:
# design_force_loop(delay_samples=500) had not finished after 150 s on a 2-core machine);
# 20 samples, 0.2 s, is ten times the paper's loop delay. The
# stiffness is that of a cell's workpiece (rrl.cell.BOUNDS, the one rule): a loop can be
# designed for every workpiece a cell may hold.
_STIFFNESS = BOUNDS["workpiece.stiffness"]
STIFFNESS_RANGE_N_PER_MM = (_STIFFNESS.low, _STIFFNESS.high)
DELAY_RANGE_SAMPLES = (0, 20)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of `rrl design`."""
    parser.add_argument(
        "--stiffness",
        type=float,
        default=1.0,
        metavar="N_PER_MM",
        help="environment stiffness the loop is designed for, N/mm, {:g} to {:g} (default 1)".format(
            *STIFFNESS_RANGE_N_PER_MM
        ),
    )
    parser.add_argument(
        "--zeta",
        type=float,
        default=0.5,
        help="damping of the dominant closed-loop pole pair, in (0, 1) (default 0.5)",
    )
    parser.add_argument(
        "--delay",
        type=int,
        default=None,
        metavar="SAMPLES",
        help="force-loop delay in 10 ms samples, {:d} to {:d} (default: 2 for the physical model, "
        "none beyond the printed G(z) for the paper model)".format(*DELAY_RANGE_SAMPLES),
    )
    parser.add_argument(
        "--model",
        choices=fd.MODELS,
        default="physical",
        help="physical: the joint model of rrl.control.servo; paper: the paper's printed G(z)",
    )
    parser.add_argument(
        "--pi-zero",
        type=float,
        default=None,
        metavar="ZETA_PI",
        help="zero of the PI force law, eq. (9), in [0, 1) (default: the built-in cell's force.pi_zero "
        "for the physical model, the paper's 0.997 for the paper model)",
    )
    parser.add_argument(
        "--plot", metavar="OUT.png", default=None, help="draw the discrete root locus to a file (.png, .pdf or .svg)"
    )
    parser.add_argument("--json", action="store_true", help="print the design as JSON")


def _validate(args: argparse.Namespace) -> None:
    low, high = STIFFNESS_RANGE_N_PER_MM
    if not (math.isfinite(args.stiffness) and args.stiffness > 0.0):
        raise UsageError(f"--stiffness must be a positive number of N/mm, got {args.stiffness:g}")
    if not low <= args.stiffness <= high:
        raise UsageError(f"--stiffness must lie between {low:g} and {high:g} N/mm, got {args.stiffness:g}")
    if not (math.isfinite(args.zeta) and 0.0 < args.zeta < 1.0):
        raise UsageError(f"--zeta must lie strictly between 0 and 1, got {args.zeta:g}")
    if args.pi_zero is not None and not (math.isfinite(args.pi_zero) and 0.0 <= args.pi_zero < 1.0):
        raise UsageError(f"--pi-zero must lie in [0, 1), got {args.pi_zero:g}")
    if args.delay is not None and args.delay < 0:
        raise UsageError(f"--delay must be 0 or more samples, got {args.delay}")
    if args.delay is not None and args.delay > DELAY_RANGE_SAMPLES[1]:
        raise UsageError(
            f"--delay must be at most {DELAY_RANGE_SAMPLES[1]} samples "
            f"({DELAY_RANGE_SAMPLES[1] * fd.SAMPLE_S:g} s), got {args.delay}"
        )


def _fmt_roots(values: tuple[complex, ...]) -> str:
    out = []
    for v in values:
        re, im = round(v.real, 4) + 0.0, round(v.imag, 4) + 0.0  # no "-0.0000"
        out.append(f"{re:.4f}" if abs(v.imag) < 1e-9 else f"{re:.4f}{im:+.4f}j")
    return ", ".join(out)


def _fmt_opt(value: float) -> str:
    return "n/a" if math.isnan(value) else f"{value:.6f}"


def format_summary(d: fd.ForceLoopDesign) -> str:
    """The plain-text summary `rrl design` prints."""
    lines = [
        f"force-loop design: model {d.model}, stiffness {d.stiffness_n_per_mm:g} N/mm, "
        f"zeta {d.damping:g}, delay {d.delay_samples} samples, T_s {d.sample_s:g} s",
    ]
    if d.model == "physical":
        lines.append(f"  PI zero {d.pi_zero:g}, anti-alias filter pole {d.filter_pole_rad_s:g} rad/s")
    else:
        lines.append(f"  PI zero {d.pi_zero:g}, printed G(z) of the paper (filter and delay inside)")
    lines += [
        f"  open-loop poles: {_fmt_roots(d.poles)}",
        f"  open-loop zeros: {_fmt_roots(d.zeros)}",
        f"  {'':<22}{'loop gain K*k':>14}{'K mm/N':>12}{'K rad/N':>12}",
        f"  {'critical (unstable)':<22}{d.critical_loop_gain:>14.4f}{d.critical_gain_mm_per_n:>12.4f}"
        f"{_fmt_opt(d.critical_gain_rad_per_n):>12}",
        f"  {f'design (zeta {d.damping:g})':<22}{d.design_loop_gain:>14.4f}{d.design_gain_mm_per_n:>12.4f}"
        f"{_fmt_opt(d.design_gain_rad_per_n):>12}",
        f"  design / critical = {d.design_loop_gain / d.critical_loop_gain:.3f}"
        + (f"; rad/N at K_se = {d.joint_stiffness_n_per_rad:g} N/rad" if d.model == "physical" else ""),
        f"  units: {d.units}",
    ]
    return "\n".join(lines)


def plot_root_locus(d: fd.ForceLoopDesign, path: str | OutputTarget) -> None:
    """Discrete root locus with unit circle, the constant-zeta curve and both gains."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    def locus(gains: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return fd.root_locus(
            gains,
            delay_samples=d.delay_samples,
            model=d.model,
            pi_zero=d.pi_zero,
            sample_s=d.sample_s,
            filter_pole_rad_s=d.filter_pole_rad_s if d.model == "physical" else None,
        )

    gains = np.r_[0.0, np.geomspace(d.critical_loop_gain * 1e-4, d.critical_loop_gain * 1.6, 1500)]
    _, branches = locus(gains)
    fig = Figure(figsize=(6.4, 6.0))
    ax = fig.add_subplot(1, 1, 1)
    t = np.linspace(0.0, 2.0 * np.pi, 400)
    ax.plot(np.cos(t), np.sin(t), color="0.6", lw=0.8, label="unit circle")
    th = np.linspace(0.0, np.pi, 200)
    zc = np.exp(-d.damping * th / math.sqrt(1.0 - d.damping**2)) * np.exp(1j * th)
    ax.plot(zc.real, zc.imag, "--", color="tab:green", lw=0.8, label=f"zeta = {d.damping:g}")
    ax.plot(zc.real, -zc.imag, "--", color="tab:green", lw=0.8)
    for b in branches.T:
        ax.plot(b.real, b.imag, color="tab:blue", lw=1.0)
    ax.plot([p.real for p in d.poles], [p.imag for p in d.poles], "x", color="k", label="open-loop poles")
    ax.plot([z.real for z in d.zeros], [z.imag for z in d.zeros], "o", mfc="none", color="k", label="zeros")
    _, crit = locus(np.array([d.critical_loop_gain]))
    ax.plot(crit[0].real, crit[0].imag, "s", color="tab:red", label=f"critical L = {d.critical_loop_gain:.3f}")
    ax.plot(
        [p.real for p in d.design_poles],
        [p.imag for p in d.design_poles],
        "D",
        color="tab:orange",
        label=f"design L = {d.design_loop_gain:.3f}",
    )
    ax.set_aspect("equal")
    ax.set_xlim(-1.3, 1.3)
    ax.set_ylim(-1.3, 1.3)
    ax.set_xlabel("Re z")
    ax.set_ylabel("Im z")
    ax.set_title(f"force loop root locus ({d.model}, {d.stiffness_n_per_mm:g} N/mm, delay {d.delay_samples})")
    ax.grid(True, lw=0.3)
    ax.legend(loc="lower left", fontsize=7)
    target = (
        path
        if isinstance(path, OutputTarget)
        else output_target(path, "--plot", "plot", formats=PLOT_FORMATS, example="locus.png")
    )
    if target.discard:
        return
    # savefig raises OSError for the file, which replacing turns into a UsageError.
    with replacing(target.path, "plot", suffix=f".tmp.{target.format}") as tmp:
        fig.savefig(tmp, dpi=120, format=target.format)


def run(args: argparse.Namespace, out: TextIO | None = None) -> int:
    """Run `rrl design`; returns the exit code. Bad options raise UsageError."""
    out = out if out is not None else sys.stdout
    _validate(args)
    # The plot's name is checked before the design, which takes seconds.
    plot = None
    if args.plot is not None:
        plot = output_target(args.plot, "--plot", "plot", formats=PLOT_FORMATS, example="locus.png")
    try:
        pi_zero = args.pi_zero
        if pi_zero is None:
            if args.model == "physical":
                from rrl.cell import default_cell

                pi_zero = default_cell().force.pi_zero
            else:
                pi_zero = fd.PAPER_PI_ZERO
        d = fd.design_force_loop(args.stiffness, args.zeta, delay_samples=args.delay, model=args.model, pi_zero=pi_zero)
    except fd.DampingUnreachable as exc:  # --zeta is in range, but this loop never has it
        raise UsageError(f"{exc}: with this loop choose another --zeta (the default is 0.5)") from None
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    if plot is not None:
        plot_root_locus(d, plot)
    if args.json:
        out.write(json.dumps(d.to_dict(), indent=2, sort_keys=True) + "\n")
    else:
        out.write(format_summary(d) + "\n")
        if plot is not None and not plot.discard:
            out.write(f"  root locus written to {plot.name}\n")
    return 0
