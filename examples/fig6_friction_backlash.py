"""Fig. 6 of the paper: the adaptive loop on a stiff environment, with the gears'
nonlinear Coulomb friction and backlash switched on (cell keys ``joints.*``).

The paper's real robot found the right gain and stayed stable, with an oscillation at
impact that its (linear) simulation did not show; the paper blames friction and
backlash. Prints the impact ringing, settling and gain with and without them, and
writes docs/img/fig6_friction_backlash.png.

    python examples/fig6_friction_backlash.py [--fast] [--out DIR]
"""

from __future__ import annotations

import matplotlib

matplotlib.rcdefaults()  # the built-in style: the figure does not depend on a matplotlibrc
import numpy as np
from matplotlib.figure import Figure

from rrl.reproduce import (
    BAND,
    PRESS_FORCE_N,
    designer_gain_mm_per_n,
    fast_mode,
    oscillation_after_contact,
    output_dir,
    press,
)
from rrl.sim.plot import save_png

STIFFNESS = 32.0  # N/mm: stiff (32 x the design stiffness)
FRICTION_NM = 10.0  # Nm at each joint
BACKLASH_DEG = 0.1  # deg of play at each joint


def main() -> None:
    fast = fast_mode()
    out = output_dir()
    duration = 0.8 if fast else 2.0
    cases = [
        ("linear joints", 0.0, 0.0),
        (f"friction {FRICTION_NM:g} Nm + backlash {BACKLASH_DEG:g} deg", FRICTION_NM, BACKLASH_DEG),
    ]
    if not fast:
        cases += [
            (f"friction {FRICTION_NM:g} Nm only", FRICTION_NM, 0.0),
            (f"backlash {BACKLASH_DEG:g} deg only", 0.0, BACKLASH_DEG),
            ("friction 50 Nm + backlash 0.5 deg", 50.0, 0.5),
        ]
    target = designer_gain_mm_per_n(STIFFNESS)
    print(f"Fig. 6: adaptive press, {PRESS_FORCE_N:g} N on {STIFFNESS:g} N/mm (design 1 N/mm), {duration:g} s")
    print(
        f"{'joints':<40} {'ringing p-p (N)':>15} {'overshoot':>9} {'settle (s)':>10} "
        f"{'lift-offs':>9} {'K_f / designer':>14}"
    )
    runs = []
    for name, fr, bl in cases:
        result, rows, m = press(
            STIFFNESS, True, duration_s=duration, overrides={"joints.coulomb_friction": fr, "joints.backlash": bl}
        )
        ring = oscillation_after_contact(rows)
        settle = "never" if m.settle_s is None else f"{m.settle_s:.2f}"
        faults = " ".join(f.code for f in result.faults)
        print(
            f"{name:<40} {ring:15.1f} {100 * m.overshoot:8.1f}% {settle:>10} "
            f"{m.liftoffs:9d} {m.kf_final / target:14.3f} {faults}"
        )
        runs.append((name, rows, m))

    fig = figure(runs, target, duration)
    path = out / "fig6_friction_backlash.png"
    save_png(fig, path, dpi=90)
    print(f"wrote {path}")


# One look per case, told apart by colour, dash and marker: the five force curves lie
# within a few newtons of each other, so the middle panel draws each one's difference
# from the linear joints, where they separate.
STYLES = (
    dict(color="tab:blue", ls="-", marker=None),
    dict(color="tab:red", ls="--", marker="o"),
    dict(color="tab:orange", ls="-.", marker="s"),
    dict(color="tab:green", ls=":", marker="^"),
    dict(color="tab:purple", ls=(0, (5, 1, 1, 1, 1, 1)), marker="D"),
)


def figure(runs, target: float, duration: float) -> Figure:
    """Force, force minus the linear joints' force, and gain against time from contact."""
    fig = Figure(figsize=(10, 8.5))
    axes = fig.subplots(3, 1, sharex=True)
    t_lin = runs[0][1]["t"] - runs[0][2].contact_s
    f_lin = runs[0][1]["f_contact"]
    # --fast runs 2 of the 5 styled cases: the styles outnumber the runs
    for k, ((name, rows, m), style) in enumerate(zip(runs, STYLES, strict=False)):
        t = rows["t"] - m.contact_s
        # markers staggered in time so that coinciding curves still show each marker;
        # the first curves drawn widest, so a later one on top leaves their edges visible
        kw = dict(
            color=style["color"],
            ls=style["ls"],
            lw=2.4 - 0.35 * k,
            marker=style["marker"],
            markevery=(2 + 2 * k, 10),
            ms=5,
            label=name,
        )
        axes[0].plot(t, rows["f_contact"], **kw)
        axes[1].plot(t, rows["f_contact"] - np.interp(t, t_lin, f_lin), gid="difference", **kw)
        axes[2].plot(t, rows["kf_y"], **{**kw, "label": "_" + name})
    axes[0].axhspan(
        (1 - BAND) * PRESS_FORCE_N,
        (1 + BAND) * PRESS_FORCE_N,
        color="0.88",
        zorder=0,
        label=f"desired ± {100 * BAND:g} %",
    )
    axes[0].set_ylabel("contact force (N)")
    axes[1].axhline(0.0, color="k", lw=0.6)
    axes[1].set_ylabel("force minus the\nlinear joints' (N)")
    axes[2].axhline(target, color="k", ls="--", lw=0.8, label=f"designer, {STIFFNESS:g} N/mm")
    axes[2].set_yscale("log")
    axes[2].set_ylabel("K_f (mm/N)")
    axes[2].set_xlabel("time from first contact (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    axes[2].legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    axes[0].set_xlim(-0.1, min(duration - 0.3, 1.2))
    fig.suptitle(f"Adaptive loop on {STIFFNESS:g} N/mm with gear friction and backlash (Fig. 6)")
    fig.tight_layout()
    return fig


if __name__ == "__main__":
    main()
