"""Fig. 9 of the paper: the deburring run of Fig. 8 (programs/deburr.rrl).

Normal force and the two wrist torques while the tool moves at 10 mm/s along the
workpiece; between workpiece x = 50 and 90 mm (5 s to 9 s of deburring at 10 mm/s) the
shape changes and the tool follows it: the bottom panel draws the TCP's height in the
workpiece frame, raised by its mean compression, on the surface under the tool face.
Prints the force statistics and the shape tracking, writes docs/img/fig9_deburring.png.

    python examples/fig9_deburring.py [--fast] [--out DIR]
"""

from __future__ import annotations

import matplotlib

matplotlib.rcdefaults()  # the built-in style: the figure does not depend on a matplotlibrc
import numpy as np
from matplotlib.figure import Figure

from rrl.reproduce import BAND, DEBURR_FORCE_N, DEBURR_FTRACK_LINE, deburr, fast_mode, output_dir, shape_tracking
from rrl.sim.clock import MAIN_PERIOD_S
from rrl.sim.plot import heights_in_workpiece, save_png, tcp_in_workpiece_mm
from rrl.world.workpiece import PAPER_CHANGE_X_MM


def main() -> None:
    fast = fast_mode()
    out = output_dir()
    # fast: stop just after the shape change (input 0 at workpiece x = 95 mm instead of 130)
    overrides = {"signals.input": [{"signal": 0, "workpiece_x": 95.0}]} if fast else None
    result, rows, _ = deburr(1.0, True, overrides=overrides)
    (summary,) = result.ftracks
    settled = summary.settled_s
    after = rows["t"] >= settled
    slope, corr, span = shape_tracking(result, settled)
    speed = np.polyfit(rows["t"][after], rows["x"][after], 1)[0]
    print("Fig. 9: deburring, programs/deburr.rrl on the built-in cell (1 N/mm)")
    print(
        f"  FTRACK {summary.end_s - summary.start_s:.2f} s, settled {settled - summary.start_s:.2f} s after its start; "
        f"contact lost after settling: {int(np.count_nonzero(np.diff(rows['contact'][after]) < 0))}"
    )
    for d in summary.directions:
        print(
            f"  {d.direction:<5} desired {d.desired:6.1f} {d.unit:<2}  mean {d.mean:8.3f}  "
            f"rms error {d.rms_error:.3f} {d.unit} (sensor)"
        )
    f = rows["f_contact"][after]
    print(
        f"  true normal force after settling: mean {f.mean():.2f} N, "
        f"rms error {np.sqrt(np.mean((f - DEBURR_FORCE_N) ** 2)):.2f} N, "
        f"{100 * np.mean(np.abs(f - DEBURR_FORCE_N) <= BAND * DEBURR_FORCE_N):.1f} % of samples within {100 * BAND:g} %"
    )
    print(f"  speed along the workpiece {speed:.2f} mm/s (programmed 10)")
    print(
        f"  shape change: surface under the tool spans {span:.2f} mm; TCP height follows it with slope {slope:.3f} "
        f"(1 = 1:1), correlation {corr:.3f}"
    )

    tcp, surface = heights_in_workpiece(result)
    held = (result.log["line"] == DEBURR_FTRACK_LINE) & (result.log["t"] >= settled)
    over = tcp[held] - surface[held]
    print(
        f"  TCP height over the surface under the tool face after settling: mean {over.mean():.1f} mm, "
        f"std {over.std():.2f} mm (the contact's compression, {DEBURR_FORCE_N:g} N / 1 N/mm = {DEBURR_FORCE_N:g} mm)"
    )

    fig = figure(result, rows, settled)
    path = out / "fig9_deburring.png"
    save_png(fig, path, dpi=90)
    print(f"wrote {path}")


def figure(result, rows, settled_abs_s: float) -> Figure:
    """Force, the two wrist torques, and the TCP's height against the surface under the
    tool, over the FTRACK; the shape change (workpiece x 50 to 90 mm) shaded."""
    start = rows["t"][0] - MAIN_PERIOD_S  # the FTRACK's start: its first row closes its first period
    t = rows["t"] - start
    m = result.log["line"] == DEBURR_FTRACK_LINE
    tcp, surface = heights_in_workpiece(result)
    tcp, surface = tcp[m], surface[m]
    x = tcp_in_workpiece_mm(result)[m, 0]
    after = rows["t"] >= settled_abs_s
    over = float(np.mean(tcp[after] - surface[after]))  # the contact's mean compression, mm
    changing = (x >= PAPER_CHANGE_X_MM[0]) & (x <= PAPER_CHANGE_X_MM[1])
    t_change = (float(t[changing][0]), float(t[changing][-1])) if changing.any() else None

    fig = Figure(figsize=(9, 9.5))
    axes = fig.subplots(4, 1, sharex=True)
    axes[0].axhspan(
        (1 - BAND) * DEBURR_FORCE_N,
        (1 + BAND) * DEBURR_FORCE_N,
        color="tab:green",
        alpha=0.18,
        lw=0,
        label=f"desired {DEBURR_FORCE_N:g} N ± {100 * BAND:g} %",
    )
    axes[0].plot(t, rows["fy"], lw=0.8, label="sensor fy")
    axes[0].plot(t, rows["f_contact"], lw=0.8, color="k", alpha=0.6, label="true contact force")
    axes[0].set_ylabel("normal force (N)")
    axes[0].legend(fontsize=8, loc="lower right")
    axes[1].plot(t, rows["mx"], lw=0.8)
    axes[1].set_ylabel("torque mx (Nm)")
    axes[2].plot(t, rows["mz"], lw=0.8)
    axes[2].set_ylabel("torque mz (Nm)")
    axes[3].plot(
        t[after],
        tcp[after] - over,
        lw=0.8,
        color="tab:blue",
        label=f"TCP, raised by its mean compression {-over:.1f} mm",
    )
    axes[3].plot(t[after], surface[after], lw=1.5, color="k", label="surface under the tool face")
    both = np.r_[tcp[after] - over, surface[after]]
    pad = 0.1 * np.ptp(both)
    axes[3].set_ylim(both.min() - pad, both.max() + pad)
    axes[3].set_ylabel("height in the\nworkpiece frame (mm)")
    axes[3].set_gid("height")
    axes[3].legend(fontsize=8, loc="upper left")
    axes[3].set_xlabel("time from the start of FTRACK (s)")
    for ax in axes:
        if t_change is not None:
            ax.axvspan(*t_change, color="0.9", zorder=0)
        ax.grid(alpha=0.3)
    fig.suptitle(
        f"Deburring (Figs. 8, 9): shape change at workpiece x = {PAPER_CHANGE_X_MM[0]:g} to "
        f"{PAPER_CHANGE_X_MM[1]:g} mm (shaded); height from settling on"
    )
    fig.tight_layout()
    return fig


if __name__ == "__main__":
    main()
