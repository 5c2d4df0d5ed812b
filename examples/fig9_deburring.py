"""Fig. 9 of the paper: the deburring run of Fig. 8 (programs/deburr.rrl).

Normal force and the two wrist torques while the tool moves at 10 mm/s along the
workpiece; between 5 s and 9 s of deburring the shape changes and the tool follows it.
Prints the force statistics and the shape tracking, writes docs/img/fig9_deburring.png.

    python examples/fig9_deburring.py [--fast] [--out DIR]
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from rrl.reproduce import DEBURR_FORCE_N, deburr, fast_mode, output_dir, shape_tracking


def main() -> None:
    fast = fast_mode()
    out = output_dir()
    # fast: stop just after the shape change (input 0 at workpiece x = 95 mm instead of 130)
    overrides = {"signals.input": [{"signal": 0, "workpiece_x": 95.0}]} if fast else None
    result, rows, m = deburr(1.0, True, overrides=overrides)
    (summary,) = result.ftracks
    settled = summary.settled_s
    t = rows["t"] - rows["t"][0]
    after = rows["t"] >= settled
    slope, corr, span = shape_tracking(rows, settled)
    speed = np.polyfit(rows["t"][after], rows["x"][after], 1)[0]
    print("Fig. 9: deburring, programs/deburr.rrl on the built-in cell (1 N/mm)")
    print(f"  FTRACK {summary.end_s - summary.start_s:.2f} s, settled {settled - summary.start_s:.2f} s after its start; "
          f"contact lost after settling: {int(np.count_nonzero(np.diff(rows['contact'][after]) < 0))}")
    for d in summary.directions:
        print(f"  {d.direction:<5} desired {d.desired:6.1f} {d.unit:<2}  mean {d.mean:8.3f}  rms error {d.rms_error:.3f} {d.unit} (sensor)")
    f = rows["f_contact"][after]
    print(f"  true normal force after settling: mean {f.mean():.2f} N, rms error {np.sqrt(np.mean((f - DEBURR_FORCE_N) ** 2)):.2f} N, "
          f"{100 * np.mean(np.abs(f - DEBURR_FORCE_N) <= 0.05 * DEBURR_FORCE_N):.1f} % of samples within 5 %")
    print(f"  speed along the workpiece {speed:.2f} mm/s (programmed 10)")
    print(f"  shape change: surface under the tool spans {span:.2f} mm; TCP height follows it with slope {slope:.3f} "
          f"(1 = 1:1), correlation {corr:.3f}")

    fig, axes = plt.subplots(4, 1, figsize=(9, 9), sharex=True)
    axes[0].plot(t, rows["fy"], lw=0.8, label="sensor fy")
    axes[0].plot(t, rows["f_contact"], lw=0.8, color="k", alpha=0.6, label="true contact force")
    axes[0].set_ylabel("normal force (N)")
    axes[0].legend(fontsize=8, loc="lower right")
    axes[1].plot(t, rows["mx"], lw=0.8)
    axes[1].set_ylabel("torque mx (Nm)")
    axes[2].plot(t, rows["mz"], lw=0.8)
    axes[2].set_ylabel("torque mz (Nm)")
    axes[3].plot(t, rows["z"] - rows["z"][after][0], lw=1.0)
    axes[3].set_ylabel("TCP height (mm)")
    axes[3].set_xlabel("time from the start of FTRACK (s)")
    for ax in axes:
        ax.axvspan(5.0, 9.0, color="0.9")
        ax.grid(alpha=0.3)
    fig.suptitle("Deburring (Figs. 8, 9): shape change between 5 s and 9 s (shaded)")
    fig.tight_layout()
    path = out / "fig9_deburring.png"
    fig.savefig(path, dpi=90)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
