"""Robustness of the adaptive force loop, and where the fixed gain goes unstable.

1. Adaptive press (50 N) and deburring run (70 N) across 0.5 to 32 N/mm and sensor
   noise up to 2 N rms: settling, contact lift-offs after settling, force error.
2. Stability map of the non-adaptive press over stiffness and gain (the gain scaled
   through ``force.design_stiffness``: K = K_0 / k_design), against the designer's
   boundary L = L_crit; docs/img/robustness_stability_map.png.
3. A stiffness that changes while the tool stays in contact (programs/stiff_contour.rrl,
   ``workpiece.stiffness_gradient``), adaptive against fixed;
   docs/img/robustness_gradient.png.

"Stable" here: the 0.1 s running mean of the true contact force within 5 % of the
desired force from at most 1 s after the first contact on, and contact never lost after
that. The per-sample figure (no averaging) is printed beside it.

The tables and the map are sweeps: their runs go to the worker processes of ``rrl sweep``
(rrl.sweep.client and parallel_map, one worker per core); each run computes its measures
on the worker, and the lines are printed in the order of the tables. ``--fast`` (a few
runs) runs them in this process: the workers' start-up would take longer than its runs.

    python examples/robustness.py [--fast] [--out DIR]
"""

from __future__ import annotations

import matplotlib

matplotlib.rcdefaults()  # the built-in style: the figures do not depend on a matplotlibrc
import numpy as np
from matplotlib.figure import Figure

import rrl
from rrl.cell import default_cell
from rrl.control.design import design_force_loop
from rrl.reproduce import (
    DEBURR_FORCE_N,
    PRESS_FORCE_N,
    deburr,
    designer_gain_mm_per_n,
    fast_mode,
    force_metrics,
    ftrack_rows,
    output_dir,
    press,
)
from rrl.sim.plot import save_png
from rrl.sweep import client, parallel_map

CONTOUR_LINE = 9  # FTRACK of programs/stiff_contour.rrl
CONTOUR_FORCE_N = 40.0


def format_seconds(v: float | None, unit: str = "") -> str:
    """A settling time for the tables (``unit`` "" under a "(s)" header) and for prose
    (``unit`` " s"): "never" carries no unit."""
    return "never" if v is None else f"{v:.2f}{unit}"


def verdict(m) -> str:
    ok = m.settle_mean_s is not None and m.settle_mean_s <= 1.0 + 1e-9 and m.liftoffs_after_settle_mean == 0
    return "stable" if ok else "NOT met"


def table_line(case: tuple) -> str:
    """One row of a robustness table: one run (on a sweep worker)."""
    kind, k, noise, duration, fast = case
    over = {"sensor.noise": noise}
    if kind == "press":
        result, _, m = press(k, True, duration_s=duration, overrides=over)
    else:
        if fast:
            over["signals.input"] = [{"signal": 0, "workpiece_x": 40.0}]
        result, _, m = deburr(k, True, overrides=over)
    faults = " ".join(f.code for f in result.faults)
    return (
        f"{k:5g} {noise:5g} {format_seconds(m.settle_mean_s):>15} {format_seconds(m.settle_s):>17} "
        f"{m.liftoffs_after_settle_mean:9d} "
        f"{m.rms_after_1s:7.2f} {100 * m.overshoot:8.1f}% {m.kf_final / designer_gain_mm_per_n(k):12.3f}  "
        f"{verdict(m)} {faults}"
    )


def table(kind: str, stiffnesses, noises, duration: float, fast: bool, workers) -> None:
    desired = PRESS_FORCE_N if kind == "press" else DEBURR_FORCE_N
    print(f"\n{kind}, adaptive, desired {desired:g} N")
    print(
        f"{'N/mm':>5} {'noise':>5} {'settle mean (s)':>15} {'settle sample (s)':>17} {'lift-offs':>9} {'rms (N)':>7} "
        f"{'overshoot':>9} {'K_f/designer':>12}  verdict"
    )
    cases = [(kind, k, noise, duration, fast) for k in stiffnesses for noise in noises]
    for line in parallel_map(table_line, cases, workers):
        print(line, flush=True)


def map_outcome(case: tuple) -> tuple[int, list[str]]:
    """The outcome code of one non-adaptive press of the map, and its fault codes."""
    k, s, duration = case
    result, _, m = press(k, False, duration_s=duration, overrides={"force.design_stiffness": 1.0 / s})
    if result.faults:
        return 3, [f.code for f in result.faults]
    if m.liftoffs_after_settle_mean > 0 or (m.settle_mean_s is None and m.liftoffs > 0):
        return 2, []
    if m.settle_mean_s is None or m.settle_mean_s > duration - 1.0:
        return 1, []
    return 0, []


def stability_map(stiffnesses, scales, duration: float, out, workers) -> None:
    f = default_cell().force
    d = design_force_loop(1.0, f.damping, pi_zero=f.pi_zero)
    boundary = d.critical_loop_gain / d.design_loop_gain  # k * scale at L = L_crit
    print(
        f"\nnon-adaptive press: gain scale s (K = s K_0 / 1 N/mm, via force.design_stiffness = 1/s); "
        f"designer boundary k s = {boundary:.2f} N/mm"
    )
    codes = np.zeros((len(scales), len(stiffnesses)), dtype=int)  # 0 stable, 1 oscillating, 2 bouncing, 3 fault
    fault_seen: set[str] = set()
    print("scale \\ N/mm " + " ".join(f"{k:>11g}" for k in stiffnesses))
    outcomes = parallel_map(map_outcome, [(k, s, duration) for s in scales for k in stiffnesses], workers)
    for i, s in enumerate(scales):
        cells = []
        for j in range(len(stiffnesses)):
            codes[i, j], faults = outcomes[i * len(stiffnesses) + j]
            fault_seen.update(faults)
            cells.append(f"{MAP_NAMES[codes[i, j]]:>11}")
        print(f"{s:12g} " + " ".join(cells), flush=True)
    fault_codes = sorted(fault_seen)
    fig = stability_map_figure(stiffnesses, scales, codes, boundary, fault_codes)
    path = out / "robustness_stability_map.png"
    save_png(fig, path, dpi=90)
    print(f"wrote {path}")


MAP_NAMES = ("stable", "not settled", "bouncing", "fault")
MAP_COLORS = ("tab:green", "tab:orange", "tab:red", "k")


def stability_map_figure(stiffnesses, scales, codes: np.ndarray, boundary: float, fault_codes=()) -> Figure:
    """The map: one square per press, coloured by its outcome (``codes``, rows = scales).
    The legend sits outside the axes, so it covers no square, and names every outcome
    (an outcome no press had is marked so)."""
    fig = Figure(figsize=(9.5, 5))
    ax = fig.subplots()
    for code, (name, color) in enumerate(zip(MAP_NAMES, MAP_COLORS, strict=True)):
        ii, jj = np.nonzero(codes == code)
        label = name
        if code == 3 and fault_codes:
            label = f"fault ({', '.join(fault_codes)})"
        if not ii.size:
            label += " (none)"
        ax.scatter(
            np.asarray(stiffnesses)[jj],
            np.asarray(scales)[ii],
            s=90,
            color=color,
            label=label,
            marker="s",
            gid=f"map-{code}",
        )
    kk = np.geomspace(min(stiffnesses) * 0.8, max(stiffnesses) * 1.2, 100)
    ax.plot(kk, boundary / kk, "k--", lw=1, label=f"designer: L = L_crit\n(k s = {boundary:.2f} N/mm)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlim(min(stiffnesses) * 0.7, max(stiffnesses) * 1.4)
    ax.set_ylim(min(scales) * 0.7, max(scales) * 1.4)
    # ticks at the simulated values, written as numbers (not powers of ten)
    ax.set_xticks(list(stiffnesses), [f"{k:g}" for k in stiffnesses])
    ax.set_yticks(list(scales), [f"{s:g}" for s in scales])
    ax.minorticks_off()
    ax.set_xlabel("workpiece stiffness (N/mm)")
    ax.set_ylabel("gain scale (K / K_designed for 1 N/mm)")
    ax.set_title("Non-adaptive press, 50 N: simulated stability against the root-locus boundary", fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    fig.tight_layout()
    return fig


def gradient(gradients, out) -> None:
    print(
        f"\nstiffness growing while in contact: programs/stiff_contour.rrl, {CONTOUR_FORCE_N:g} N, 1 N/mm at the start"
    )
    fig = Figure(figsize=(11, 6.5))
    axes = fig.subplots(2, 1, sharex=True)
    for g, ls in zip(gradients, ("-", "--"), strict=False):  # --fast draws 1 of the 2 gradients
        for adaptive, color in ((False, "tab:red"), (True, "tab:blue")):
            result = rrl.run_file(
                "programs/stiff_contour.rrl", overrides={"workpiece.stiffness_gradient": g, "force.adaptive": adaptive}
            )
            rows = ftrack_rows(result, CONTOUR_LINE)
            m = force_metrics(rows, CONTOUR_FORCE_N)
            travel = rows["x"][-1] - rows["x"][0]
            k_end = 1.0 + g * travel
            faults = " ".join(f.code for f in result.faults)
            print(
                f"  gradient {g:g} N/mm per mm (to {k_end:.1f} N/mm), {'adaptive' if adaptive else 'fixed   '}: "
                f"lift-offs {m.liftoffs:3d}, after settling {m.liftoffs_after_settle_mean:3d}, "
                f"settled (0.1 s mean) {format_seconds(m.settle_mean_s, ' s')}, rms {m.rms_after_1s:6.2f} N, "
                f"K_f at the end {m.kf_final:.4f} mm/N "
                f"(designer for {k_end:.1f} N/mm: {designer_gain_mm_per_n(k_end):.4f}) {faults}"
            )
            t = rows["t"] - rows["t"][0]
            label = f"{'adaptive' if adaptive else 'fixed'}, +{g:g} N/mm per mm"
            axes[0].plot(t, rows["f_contact"], color=color, ls=ls, lw=0.9, label=label)
            axes[1].plot(t, rows["kf_y"], color=color, ls=ls, lw=1.0, label=label)
            if adaptive:
                x = rows["x"] - rows["x"][0]
                axes[1].plot(
                    t,
                    [designer_gain_mm_per_n(1.0 + g * v) for v in x],
                    color="k",
                    ls=ls,
                    lw=0.7,
                    label=f"designer for the local stiffness, +{g:g}",
                )
    axes[0].set_ylabel("contact force (N)")
    axes[0].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    axes[1].set_yscale("log")
    axes[1].set_ylabel("K_f (mm/N)")
    axes[1].set_xlabel("time from the start of FTRACK (s)")
    axes[1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle("Stiffness changing in contact: adaptive re-identifies, fixed gain bounces")
    fig.tight_layout()
    path = out / "robustness_gradient.png"
    save_png(fig, path, dpi=90)
    print(f"wrote {path}")


def main() -> None:
    fast = fast_mode()
    out = output_dir()
    if fast:  # a handful of runs: in this process (the workers' start would take longer)
        table("press", [0.5, 32.0], [2.0], 1.5, fast, None)
        table("deburr", [4.0], [2.0], 0.0, fast, None)
        stability_map([1.0, 8.0], [1.0], 1.5, out, None)
        gradient([0.2], out)
        return
    # The tables and the map are sweeps: their runs go to the worker processes of
    # rrl sweep (rrl.sweep.client: one per core), each run the same function as --fast's.
    with client(None, None) as workers:
        table("press", [0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0], [0.3, 1.0, 2.0], 3.0, fast, workers)
        table("deburr", [0.5, 1.0, 4.0, 16.0, 32.0], [0.3, 2.0], 0.0, fast, workers)
        stability_map([0.5, 1.0, 2.0, 3.0, 4.0, 6.0, 8.0, 16.0, 32.0], [0.25, 0.5, 1.0, 2.0, 4.0], 2.5, out, workers)
    gradient([0.05, 0.2], out)


if __name__ == "__main__":
    main()
