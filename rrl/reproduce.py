"""Scenarios and measures of the paper's results (docs/reproduction.md).

The example scripts in ``examples/`` and ``tests/test_reproduction.py`` share these
functions, so the numbers the documentation quotes and the numbers the tests check
come from one place. Every scenario is an ordinary ``rrl.run`` of an RRL program on a
cell overridden by dotted keys; nothing here reaches into the controller.

Measures are taken on the **true contact force** (``f_contact`` of the log), not on the
noisy sensor reading: "on the desired force within 5 %" is a statement about what the
tool does to the work. ``sensor_*`` figures give the same on the measured force.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import rrl
from rrl.cell import default_cell
from rrl.control.design import design_force_loop
from rrl.control.settling import BAND, outside_band, settle_index

PRESS_FORCE_N = 50.0
DEBURR_FORCE_N = 70.0
DEBURR_FTRACK_LINE = 13  # line of FTRACK in programs/deburr.rrl

# A pure press: 10 mm above the surface, calibrate, approach along tool y under force
# control and hold the force. The FTRACK is line 4.
PRESS_PROGRAM = """\
APPRO TO 1 FOR 0 -10 0
CALIBRATE FS
FSEL 0 1 0 0 0 0
FTRACK 0 {force:g} 0 0 0 0 UNTIL TIME {duration:g}
"""
PRESS_FTRACK_LINE = 4


def designer_gain_mm_per_n(stiffness_n_per_mm: float) -> float:
    """K (mm/N) the root-locus designer gives for this stiffness with the built-in
    cell's damping and PI zero: the gain the adaptation should converge to."""
    f = default_cell().force
    # The design is one loop gain L = K k for every stiffness: design once, divide by k.
    return design_force_loop(1.0, f.damping, pi_zero=f.pi_zero).design_loop_gain / stiffness_n_per_mm


def ftrack_rows(result: rrl.RunResult, line: int) -> dict[str, np.ndarray]:
    """The log rows of one FTRACK line."""
    m = result.log["line"] == line
    return {k: v[m] for k, v in result.log.items()}


@dataclass
class ForceMetrics:
    """How one FTRACK held its force. Times in s from the first contact."""

    desired: float
    contact_s: float | None  # absolute time of the first contact (None: never touched)
    settle_s: float | None  # from contact to the first sample after which the force stays in the band
    overshoot: float  # (max force - desired) / desired after contact, fraction (0 if none)
    liftoffs: int  # contact losses after the first contact
    liftoffs_after_settle: int
    max_error_after_settle: float  # N, largest |f - F_d| after settling (nan if never settled)
    mean_after_settle: float  # N
    fraction_in_band: float  # of the samples from contact + 1 s to the end
    sensor_fraction_in_band: float  # the same on the measured force
    kf_final: float  # mm/N at the end of the FTRACK, force direction
    rms_after_1s: float = math.nan  # N rms of f - F_d from contact + 1 s to the end
    settle_mean_s: float | None = None  # settle_s of the 0.1 s running mean of the force
    liftoffs_after_settle_mean: int = 0  # contact losses after settle_mean_s
    t: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    force: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))

    @property
    def stable(self) -> bool:
        """On the desired force within 5 % and contact never lost after settling."""
        return self.settle_s is not None and self.liftoffs_after_settle == 0

    @property
    def settled_within_1s(self) -> bool:
        return self.settle_s is not None and self.settle_s <= 1.0 + 1e-9

    @property
    def stable_mean(self) -> bool:
        """As :attr:`stable`, on the 0.1 s running mean of the force (sensor noise)."""
        return self.settle_mean_s is not None and self.liftoffs_after_settle_mean == 0


def force_metrics(rows: Mapping[str, np.ndarray], desired: float, axis: str = "y", band: float = BAND) -> ForceMetrics:
    """Measures of one FTRACK's force in direction ``axis`` (true force: ``f_contact``)."""
    t, f, contact = rows["t"], rows["f_contact"], rows["contact"]
    measured = rows.get("f" + axis, f)
    kf = rows["kf_" + axis]
    touched = contact > 0
    if not touched.any():
        return ForceMetrics(desired, None, None, 0.0, 0, 0, math.nan, math.nan, 0.0, 0.0, float(kf[-1]), t=t, force=f)
    i0 = int(np.argmax(touched))
    t0 = float(t[i0])
    out = outside_band(f, desired, band)
    settle_i = settle_index(out, i0)
    liftoff = np.flatnonzero(np.diff(contact) < 0) + 1  # first sample without contact
    liftoffs = int(np.count_nonzero(liftoff > i0))
    after1 = t >= t0 + 1.0
    frac = float(np.mean(~out[after1])) if after1.any() else 0.0  # after1 starts after i0
    sensor_frac = float(np.mean(~outside_band(measured[after1], desired, band))) if after1.any() else 0.0
    n = 10  # 0.1 s causal running mean
    mean_f = np.convolve(f, np.ones(n) / n)[: len(f)]
    settle_m = settle_index(outside_band(mean_f, desired, band), min(i0 + n, len(f) - 1))
    settle_mean_s = None if settle_m is None else float(t[settle_m] - t0)
    lift_after_mean = liftoffs if settle_m is None else int(np.count_nonzero(liftoff > settle_m))
    rms = float(np.sqrt(np.mean((f[after1] - desired) ** 2))) if after1.any() else math.nan
    if settle_i is None:
        settle_s, lift_after, max_err, mean_after = None, liftoffs, math.nan, math.nan
    else:
        settle_s = float(t[settle_i] - t0)
        lift_after = int(np.count_nonzero(liftoff > settle_i))
        max_err = float(np.max(np.abs(f[settle_i:] - desired)))
        mean_after = float(np.mean(f[settle_i:]))
    overshoot = max(0.0, float((f[i0:].max() - desired) / desired))
    return ForceMetrics(desired, t0, settle_s, overshoot, liftoffs, lift_after, max_err, mean_after,
                        frac, sensor_frac, float(kf[-1]), rms, settle_mean_s, lift_after_mean, t, f)  # fmt: skip


def gain_settle_s(rows: Mapping[str, np.ndarray], target: float, band: float = BAND, axis: str = "y") -> float | None:
    """Seconds from the first contact until the gain stays within ``band`` of ``target``."""
    t, kf, contact = rows["t"], rows["kf_" + axis], rows["contact"]
    if not (contact > 0).any():
        return None
    i0 = int(np.argmax(contact > 0))
    settled = settle_index(outside_band(kf, target, band), i0)
    return None if settled is None else float(t[settled] - t[i0])


# ------------------------------------------------------------------ scenarios


def press(
    stiffness: float = 4.0,
    adaptive: bool = True,
    *,
    duration_s: float = 3.0,
    force_n: float = PRESS_FORCE_N,
    overrides: Mapping[str, Any] | None = None,
) -> tuple[rrl.RunResult, dict[str, np.ndarray], ForceMetrics]:
    """The pure press on a workpiece of ``stiffness`` N/mm."""
    cell = {"workpiece.stiffness": float(stiffness), "force.adaptive": bool(adaptive)}
    cell.update(overrides or {})
    result = rrl.run(PRESS_PROGRAM.format(force=force_n, duration=duration_s), overrides=cell)
    rows = ftrack_rows(result, PRESS_FTRACK_LINE)
    return result, rows, force_metrics(rows, force_n)


def deburr(
    stiffness: float = 1.0,
    adaptive: bool = True,
    *,
    overrides: Mapping[str, Any] | None = None,
    program: str = "programs/deburr.rrl",
) -> tuple[rrl.RunResult, dict[str, np.ndarray], ForceMetrics]:
    """The paper's deburring run (Fig. 8) on a workpiece of ``stiffness`` N/mm."""
    cell = {"workpiece.stiffness": float(stiffness), "force.adaptive": bool(adaptive)}
    cell.update(overrides or {})
    result = rrl.run_file(program, overrides=cell)
    rows = ftrack_rows(result, DEBURR_FTRACK_LINE)
    return result, rows, force_metrics(rows, DEBURR_FORCE_N)


def shape_tracking(
    result: rrl.RunResult, settled_abs_s: float, line: int = DEBURR_FTRACK_LINE
) -> tuple[float, float, float]:
    """(slope, correlation, surface span mm) of the TCP height against the surface height
    under the tool face, over the rows of the FTRACK on ``line`` after ``settled_abs_s``:
    1:1 is tracking. Heights along the workpiece normal, of the run's own workpiece (the
    profile or mesh of its cell, where its cell puts it) under its tool's face, as the
    ``--plot`` height panel draws them (rrl.sim.plot.heights_in_workpiece)."""
    from rrl.sim.plot import heights_in_workpiece

    tcp, surface = heights_in_workpiece(result)
    log = result.log
    window = (log["line"] == line) & (log["t"] > settled_abs_s) & np.isfinite(surface)
    z, surface = tcp[window], surface[window]
    n = 50  # 0.5 s running mean: the force noise
    if len(z) <= 2 * n + 2:
        return math.nan, math.nan, 0.0
    smooth = np.convolve(z, np.ones(n) / n, mode="same")[n:-n]
    surface = surface[n:-n]
    slope = float(np.polyfit(surface, smooth, 1)[0])
    corr = float(np.corrcoef(surface, smooth)[0, 1])
    return slope, corr, float(np.ptp(surface))


def oscillation_after_contact(rows: Mapping[str, np.ndarray], window_s: float = 0.5) -> float:
    """Peak-to-peak (N) of the true force from contact + 0.1 s over ``window_s``, minus
    its linear trend: the ringing right after impact."""
    t, f, contact = rows["t"], rows["f_contact"], rows["contact"]
    if not (contact > 0).any():
        return math.nan
    t0 = t[int(np.argmax(contact > 0))]
    m = (t >= t0 + 0.1) & (t <= t0 + 0.1 + window_s)
    if np.count_nonzero(m) < 3:
        return math.nan
    trend = np.polyval(np.polyfit(t[m], f[m], 1), t[m])
    return float(np.ptp(f[m] - trend))


def liftoff_durations_s(rows: Mapping[str, np.ndarray]) -> list[float]:
    """How long (s) each loss of the true contact after the first contact lasted (one
    FTRACK's rows; a loss still open at the end counts up to the last sample)."""
    t, contact = rows["t"], rows["contact"] > 0
    if not contact.any():
        return []
    i0 = int(np.argmax(contact))
    off = ~contact[i0:]
    edges = np.flatnonzero(np.diff(np.concatenate([[0], off.astype(int), [0]])))
    starts, ends = edges[0::2], edges[1::2]  # first sample off, first sample on again
    period = float(t[1] - t[0]) if len(t) > 1 else 0.01
    return [float((e - b) * period) for b, e in zip(starts, ends, strict=True)]


# An ideal sensor: the decay of a fixed-gain press is then the loop's alone.
QUIET_SENSOR = {
    "sensor.noise": 0.0,
    "sensor.resolution": 0.0,
    "sensor.noise_torque": 0.0,
    "sensor.resolution_torque": 0.0,
}


def press_decay_rate(stiffness: float, fine_contact: bool, *, window_s: tuple[float, float] = (0.5, 3.5)) -> float:
    """Growth rate (1/s; < 0: decaying) of the force error of a noise-free fixed-gain
    press on ``stiffness`` N/mm: a log-linear fit of the error's largest magnitude per
    0.25 s over ``window_s`` after the first contact (before the contact speed limit
    bounds a growing oscillation)."""
    overrides = dict(QUIET_SENSOR, **{"controller.fine_contact": bool(fine_contact)})
    _, rows, m = press(stiffness, adaptive=False, duration_s=window_s[1] + 1.0, overrides=overrides)
    if m.contact_s is None:
        return math.nan
    t, e = rows["t"] - m.contact_s, rows["f_contact"] - PRESS_FORCE_N
    starts = np.arange(window_s[0], window_s[1], 0.25)
    envelope = [float(np.max(np.abs(e[(t >= a) & (t < a + 0.25)]))) for a in starts]
    return float(np.polyfit(starts + 0.125, np.log(envelope), 1)[0])


def fixed_gain_boundary(fine_contact: bool, bracket: tuple[float, float] = (3.2, 3.5), steps: int = 4) -> float:
    """Stiffness (N/mm) at which the fixed-gain loop designed for 1 N/mm stops decaying,
    from simulated presses: false position on :func:`press_decay_rate`."""
    lo, hi = bracket
    r_lo, r_hi = press_decay_rate(lo, fine_contact), press_decay_rate(hi, fine_contact)
    for _ in range(steps):
        mid = lo - r_lo * (hi - lo) / (r_hi - r_lo)
        r_mid = press_decay_rate(mid, fine_contact)
        if r_mid < 0.0:
            lo, r_lo = mid, r_mid
        else:
            hi, r_hi = mid, r_mid
    return lo - r_lo * (hi - lo) / (r_hi - r_lo)


def fast_mode(argv: list[str] | None = None) -> bool:
    """Example scripts' fast flag: ``--fast`` or the environment ``RRL_EXAMPLES_FAST=1``."""
    import os
    import sys

    args = sys.argv[1:] if argv is None else argv
    return "--fast" in args or os.environ.get("RRL_EXAMPLES_FAST", "") not in ("", "0")


def output_dir(argv: list[str] | None = None) -> Path:
    """Where example scripts write figures: ``--out DIR`` or the environment
    ``RRL_EXAMPLES_OUT``, else docs/img of the repository."""
    import os
    import sys

    args = sys.argv[1:] if argv is None else argv
    if "--out" in args:
        d = Path(args[args.index("--out") + 1])
    elif os.environ.get("RRL_EXAMPLES_OUT"):
        d = Path(os.environ["RRL_EXAMPLES_OUT"])
    else:
        d = Path(__file__).resolve().parents[1] / "docs" / "img"
    d.mkdir(parents=True, exist_ok=True)
    return d
