"""Fig. 2 of the paper: the discrete root locus of joint 3's force loop.

Prints the critical gain and the gain for dominant damping 0.5 of our physical model
(joint 3's parameter table, docs/model.md) and of the paper's printed G(z) (eq. 7),
against the paper's 0.132 and 0.06 rad/N and their ratio; writes
docs/img/fig2_root_locus.png.

    python examples/fig2_root_locus.py [--fast] [--out DIR]
"""

from __future__ import annotations

import matplotlib

matplotlib.rcdefaults()  # the built-in style: the figure does not depend on a matplotlibrc
import numpy as np
from matplotlib.figure import Figure

from rrl.cell import default_cell
from rrl.control.design import PAPER_PI_ZERO, design_force_loop, root_locus
from rrl.reproduce import fast_mode, output_dir
from rrl.sim.plot import save_png

PAPER_CRITICAL_RAD_PER_N = 0.132
PAPER_DESIGN_RAD_PER_N = 0.06


def main() -> None:
    fast = fast_mode()
    out = output_dir()
    cell_zero = default_cell().force.pi_zero
    cases = [
        ("physical, PI zero 0.997 (paper's)", dict(model="physical", pi_zero=PAPER_PI_ZERO)),
        (f"physical, PI zero {cell_zero:g} (simulator)", dict(model="physical", pi_zero=cell_zero)),
        ("paper's printed G(z), PI zero 0.997", dict(model="paper", pi_zero=PAPER_PI_ZERO)),
    ]
    print("Fig. 2: force loop of joint 3 at 1 N/mm (K_se = 350 N/rad), dominant damping 0.5")
    print(
        f"{'model':<40} {'critical L':>11} {'zeta=0.5 L':>11} {'ratio':>6} "
        f"{'critical rad/N':>15} {'zeta=0.5 rad/N':>15}"
    )
    designs = []
    for name, kw in cases:
        d = design_force_loop(1.0, 0.5, **kw)
        designs.append((name, kw, d))
        ratio = d.design_loop_gain / d.critical_loop_gain
        if kw["model"] == "physical":
            rad = f"{d.critical_gain_rad_per_n:15.5f} {d.design_gain_rad_per_n:15.5f}"
        else:
            rad = f"{'(printed units)':>15} {'':>15}"
        print(f"{name:<40} {d.critical_loop_gain:11.4f} {d.design_loop_gain:11.4f} {ratio:6.3f} {rad}")
    ratio_paper = PAPER_DESIGN_RAD_PER_N / PAPER_CRITICAL_RAD_PER_N
    print(
        f"{'paper, text (Fig. 2)':<40} {PAPER_CRITICAL_RAD_PER_N * 350:11.1f} {PAPER_DESIGN_RAD_PER_N * 350:11.1f} "
        f"{ratio_paper:6.3f} {PAPER_CRITICAL_RAD_PER_N:15.5f} {PAPER_DESIGN_RAD_PER_N:15.5f}"
    )
    phys = designs[0][2]
    print(
        "paper's gains / ours (PI zero 0.997): "
        f"critical {PAPER_CRITICAL_RAD_PER_N / phys.critical_gain_rad_per_n:.1f}x, "
        f"design {PAPER_DESIGN_RAD_PER_N / phys.design_gain_rad_per_n:.1f}x"
    )

    n_gains = 150 if fast else 800
    fig = Figure(figsize=(15, 5))
    axes = fig.subplots(1, 3)
    theta = np.linspace(0, 2 * np.pi, 400)
    for ax, (name, kw, d) in zip(axes, designs, strict=True):
        gains = np.r_[0.0, np.geomspace(d.critical_loop_gain * 1e-3, d.critical_loop_gain * 1.5, n_gains)]
        _, poles = root_locus(gains, **kw)
        ax.plot(np.cos(theta), np.sin(theta), "k:", lw=0.8)
        for b in range(poles.shape[1]):
            ax.plot(poles[:, b].real, poles[:, b].imag, lw=1.2)
        ol = poles[0]
        ax.plot(ol.real, ol.imag, "kx", ms=8, label="open-loop poles")
        zeros = np.array(d.zeros)
        ax.plot(zeros.real, zeros.imag, "ko", mfc="none", ms=7, label="zeros")
        for gain, style, label in ((d.design_loop_gain, "bs", "zeta = 0.5"), (d.critical_loop_gain, "r^", "critical")):
            _, p = root_locus(np.array([gain]), **kw)
            ax.plot(p[0].real, p[0].imag, style, ms=6, label=f"{label}: L = {gain:.3g}")
        ax.set_xlim(-1.6, 1.3)
        ax.set_ylim(-1.3, 1.3)
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
        ax.set_title(name, fontsize=10)
        ax.set_xlabel("Re z")
        ax.legend(fontsize=7, loc="lower left")
    axes[0].set_ylabel("Im z")
    fig.suptitle("Discrete root locus of the force loop of joint 3 (T = 10 ms, 1 N/mm)")
    fig.tight_layout()
    path = out / "fig2_root_locus.png"
    save_png(fig, path, dpi=90)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
