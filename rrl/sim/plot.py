"""The Fig. 9 view of a run: normal force and the two wrist torques against time."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from rrl.errors import UsageError

if TYPE_CHECKING:
    from rrl.sim.run import RunResult

_LABELS = {"fx": "fx (N)", "fy": "fy (N)", "fz": "fz (N)", "mx": "mx (Nm)", "my": "my (Nm)", "mz": "mz (Nm)"}


def plot_forces(result: "RunResult", path: str | Path) -> None:
    """PNG with one panel per sensor channel's wrench component and the true contact force."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    channels = list(dict.fromkeys(result.cell.sensor.channels))
    log = result.log
    fig, axes = plt.subplots(len(channels), 1, sharex=True, figsize=(8, 2.2 * len(channels) + 0.6))
    axes = list(axes) if len(channels) > 1 else [axes]
    for ax, name in zip(axes, channels):
        ax.plot(log["t"], log[name], lw=0.8, label=f"measured {name}")
        if name == channels[0]:
            ax.plot(log["t"], log["f_contact"], lw=0.8, ls="--", label="true normal force")
            ax.legend(loc="best", fontsize=8)
        ax.set_ylabel(_LABELS[name])
        ax.grid(True, lw=0.3)
    axes[-1].set_xlabel("t (s)")
    fig.suptitle(f"{result.source.name}: force and wrist torques", fontsize=10)
    fig.tight_layout()
    try:
        fig.savefig(path, dpi=110)
    except OSError as exc:
        raise UsageError(f"{path}: cannot write the plot: {exc.strerror}") from None
    finally:
        plt.close(fig)
