"""Fig. 5 of the paper: both loops tuned for 1 N/mm, pressing on 4 N/mm.

The fixed gain is 4 x too high on the stiffer surface: it bounces into a limit cycle.
The adaptive gain follows the stiffness and settles. Prints the measured figures
against the targets and writes docs/img/fig5_adaptive_vs_fixed.png.

    python examples/fig5_adaptive_vs_fixed.py [--fast] [--out DIR]
"""

from __future__ import annotations

import matplotlib

matplotlib.rcdefaults()  # the built-in style: the figure does not depend on a matplotlibrc
from matplotlib.figure import Figure

from rrl.reproduce import BAND, PRESS_FORCE_N, designer_gain_mm_per_n, fast_mode, gain_settle_s, output_dir, press
from rrl.sim.plot import save_png

STIFFNESS = 4.0  # N/mm, actual; the design is for 1 N/mm (cell force.design_stiffness)


def main() -> None:
    fast = fast_mode()
    out = output_dir()
    duration = 1.5 if fast else 3.0
    target_gain = designer_gain_mm_per_n(STIFFNESS)
    runs = {}
    for adaptive in (False, True):
        _, rows, m = press(STIFFNESS, adaptive, duration_s=duration)
        runs[adaptive] = (rows, m)
    fixed, adapt = runs[False][1], runs[True][1]
    rows_a = runs[True][0]
    gain_err = adapt.kf_final / target_gain - 1.0
    gsettle = gain_settle_s(rows_a, target_gain)
    gsettle15 = gain_settle_s(rows_a, target_gain, band=0.15)
    print(f"Fig. 5: tuned for 1 N/mm, pressing {PRESS_FORCE_N:g} N on {STIFFNESS:g} N/mm for {duration:g} s")
    print(
        f"  non-adaptive: contact lost {fixed.liftoffs} times after the first contact; "
        f"force {fixed.force[fixed.t >= fixed.contact_s].min():.1f} to {fixed.force.max():.1f} N; "
        f"settled: {'no' if fixed.settle_s is None else f'{fixed.settle_s:.2f} s'}"
    )
    print(
        f"  adaptive: within 5 % of {PRESS_FORCE_N:g} N from {adapt.settle_s:.2f} s after contact on "
        f"(target <= 1 s, and staying there: {'yes' if adapt.settle_s is not None else 'no'})"
    )
    print(
        f"  adaptive: overshoot {100 * adapt.overshoot:.1f} % (target < 25 %); contact lost after settling: "
        f"{adapt.liftoffs_after_settle}"
    )
    print(
        f"  adaptive: gain {adapt.kf_final:.4f} mm/N at the end, designer for {STIFFNESS:g} N/mm "
        f"{target_gain:.4f} mm/N: {100 * gain_err:+.1f} % (target within 15 %); "
        f"within 15 % from {gsettle15 if gsettle15 is None else round(gsettle15, 2)} s, "
        f"within 5 % {'never for good' if gsettle is None else f'from {gsettle:.2f} s'}"
    )

    fig = Figure(figsize=(10.5, 8))
    axes = fig.subplots(3, 1, sharex=True)
    for adaptive, style, label in (
        (False, "tab:red", "fixed gain (designed for 1 N/mm)"),
        (True, "tab:blue", "adaptive"),
    ):
        rows, m = runs[adaptive]
        t = rows["t"] - m.contact_s
        axes[0].plot(t, rows["f_contact"], color=style, lw=1.2, label=label)
        axes[1].plot(t, rows["kf_y"], color=style, lw=1.2, label=label)
        axes[2].plot(t, rows["z"] - rows["z"][0], color=style, lw=1.0, label=label)
    axes[0].axhspan(
        (1 - BAND) * PRESS_FORCE_N,
        (1 + BAND) * PRESS_FORCE_N,
        color="0.85",
        zorder=0,
        label=f"desired ± {100 * BAND:g} %",
    )
    axes[0].set_ylabel("contact force (N)")
    axes[1].axhline(target_gain, color="k", ls="--", lw=0.8, label=f"designer, {STIFFNESS:g} N/mm")
    axes[1].set_yscale("log")
    axes[1].set_ylabel("K_f (mm/N)")
    axes[2].set_ylabel("TCP height change (mm)")
    axes[2].set_xlabel("time from first contact (s)")
    for ax in axes[:2]:  # beside the axes: the fixed gain's swing fills the force panel
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].set_xlim(-0.4, duration - 0.3)
    fig.suptitle(f"Tuned for 1 N/mm, actual {STIFFNESS:g} N/mm (Fig. 5)")
    fig.tight_layout()
    path = out / "fig5_adaptive_vs_fixed.png"
    save_png(fig, path, dpi=90)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
