"""The Fig. 9 view of a run (``rrl run --plot``): forces, wrist torques and the TCP's
height over the workpiece against time.

What the figure shows, and why (docs/controller.md, "Output"):

- one panel per sensor channel, the true contact force on the first force channel;
- in each FTRACK, the desired value of every force-controlled direction on its panel,
  and for a nonzero desired force its ±5 % band (``rrl.control.settling.BAND``, the
  band the settling is judged in); a torque aimed at 0 has no relative band;
- the start and end of every CALIBRATE and FTRACK, as vertical lines on every panel;
- the vertical axes scaled on the calibrated samples (after the first CALIBRATE):
  before it the sensor reads its offset and the tool's weight (tens of times the
  torques the loop holds), which would squeeze the calibrated signal into one line.
  Samples off that scale are clipped, and the panel says so;
- when an FTRACK ran, the TCP's height and the surface under the tool face in the
  workpiece frame, from the FTRACK's settling on: the TCP curve is shifted by its
  mean height over the surface over that part (the contact's compression, 70 mm at
  70 N on 1 N/mm, stated in the legend), so a tool that rides the shape 1:1 lies on the
  surface curve, on a millimetre scale.

Output is deterministic: matplotlib's built-in defaults (not the user's matplotlibrc),
fixed sizes, and a PNG without the software version in its metadata.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from rrl.files import atomic_write

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from rrl.sim.interpreter import FtrackSummary
    from rrl.sim.run import RunResult
    from rrl.world.workpiece import Workpiece

WRENCH = ("fx", "fy", "fz", "mx", "my", "mz")
_LABELS = {"fx": "fx (N)", "fy": "fy (N)", "fz": "fz (N)", "mx": "mx (Nm)", "my": "my (Nm)", "mz": "mz (Nm)"}
_MARK_STYLE: dict[str, dict[str, Any]] = {
    "CALIBRATE": dict(color="tab:purple", ls=":", lw=1.0),
    "FTRACK": dict(color="0.2", ls="--", lw=0.9),
}
# Smallest span of a panel's vertical axis, per unit: a held force or a flat surface is
# shown as a line with its noise, not its noise blown up to the full panel.
_MIN_SPAN = {"N": 1.0, "Nm": 0.01, "mm": 1.0}
_MARGIN = 0.08  # of the span, above and below the data
_DPI = 110
# The height panel starts at the FTRACK's settling when at least this much of it is left
# (a fault can end an FTRACK a sample after it "settled"), else at its first contact.
_MIN_SETTLED_SHOWN_S = 0.2


@dataclass(frozen=True)
class StatementSpan:
    """When one executed CALIBRATE or FTRACK ran (s of robot time)."""

    keyword: str  # "CALIBRATE" or "FTRACK"
    line: int
    start_s: float
    end_s: float


def statement_spans(result: RunResult) -> list[StatementSpan]:
    """Every execution of a CALIBRATE or FTRACK line, from the log's line column.

    Each log row closes a 10 ms period, so a run of rows with one line number covers
    ``[t_first - 10 ms, t_last]``: the statement's start is the trace's time for it.
    Statements that take no robot time leave no rows; these two always take some.
    """
    from rrl.lang import ast
    from rrl.lang.parser import parse
    from rrl.sim.clock import MAIN_PERIOD_S

    kinds = {
        line.line: ("CALIBRATE" if isinstance(line.statement, ast.Calibrate) else "FTRACK")
        for line in parse(result.source).lines
        if isinstance(line.statement, (ast.Calibrate, ast.Ftrack))
    }
    t, lines = result.log["t"], result.log["line"]
    spans: list[StatementSpan] = []
    if len(t) == 0:
        return spans
    # start of each run of equal line numbers
    starts = np.flatnonzero(np.r_[True, lines[1:] != lines[:-1]])
    ends = np.r_[starts[1:], len(t)] - 1
    for i0, i1 in zip(starts, ends, strict=True):
        number = int(lines[i0])
        if number in kinds:
            spans.append(StatementSpan(kinds[number], number, float(t[i0]) - MAIN_PERIOD_S, float(t[i1])))
    return spans


def calibrated_from_s(spans: Sequence[StatementSpan]) -> float | None:
    """End of the first CALIBRATE (the sensor reads calibrated values after it), or None."""
    ends = [s.end_s for s in spans if s.keyword == "CALIBRATE"]
    return min(ends) if ends else None


def _summary_for(span: StatementSpan, summaries: Sequence[FtrackSummary]) -> FtrackSummary | None:
    from rrl.sim.clock import MAIN_PERIOD_S

    for s in summaries:
        if s.line == span.line and abs(s.start_s - span.start_s) < 0.5 * MAIN_PERIOD_S:
            return s
    return None


def tcp_in_workpiece_mm(result: RunResult) -> np.ndarray:
    """Per log row, the TCP's position in the workpiece frame W (mm), shape (n, 3): x
    along the profile, z along the normal of its flat reference."""
    W = result.cell.workpiece.frame  # the frame the controller's workpiece uses
    p = np.stack([result.log["x"], result.log["y"], result.log["z"]], axis=1)  # mm, base frame
    return (p - W[:3, 3] * 1e3) @ W[:3, :3]


def heights_in_workpiece(result: RunResult) -> tuple[np.ndarray, np.ndarray]:
    """Per log row: the TCP's height along the workpiece normal (W z, mm) and the
    surface height under the tool face (mean of h over the face's sample points, mm;
    NaN where no face point is over the part): of the profile, or of the mesh's top
    surface (rrl.world.mesh) along the path. Each row's face is that of the tool its
    ``tool`` column names, the cell's workpiece under it, as the controller builds them
    (rrl.sim.world)."""
    from rrl.sim.world import build_workpiece, physical_tool

    log = result.log
    if len(log["t"]) == 0:
        return np.zeros(0), np.zeros(0)
    surface = np.full(len(log["t"]), np.nan)
    tools = log["tool"].astype(int)
    for number in np.unique(tools):
        rows = tools == number
        workpiece = build_workpiece(result.cell, physical_tool(result.cell, int(number)))
        surface[rows] = _surface_under_face(log, rows, workpiece)
    return tcp_in_workpiece_mm(result)[:, 2], surface


def _surface_under_face(log: dict[str, np.ndarray], rows: np.ndarray, workpiece: Workpiece) -> np.ndarray:
    """heights_in_workpiece's surface for the log ``rows`` logged with ``workpiece``'s face."""
    from rrl.robot.pose import rpy_to_matrix

    angles = np.radians([log["roll"][rows], log["pitch"][rows], log["yaw"][rows]])
    R = np.moveaxis(rpy_to_matrix(*angles), -1, 0)  # (n, 3, 3)
    p = np.stack([log["x"][rows], log["y"][rows], log["z"][rows]], axis=1)  # mm, base frame
    face = workpiece.face.points_mm()  # (m, 3), tool frame
    points = p[:, None, :] + np.einsum("nij,mj->nmi", R, face)  # (n, m, 3), base frame
    W = workpiece.params.frame
    pts_w = (points - W[:3, 3] * 1e3) @ W[:3, :3]
    x = pts_w[:, :, 0]
    mesh = workpiece.params.mesh
    if mesh is not None:  # the mesh's section under the path: its height table at each face point
        h = mesh.height_mm(x, pts_w[:, :, 1])
        over = np.isfinite(h)
        h = np.where(over, h, 0.0)
    else:
        profile = workpiece.params.profile
        over = (x >= profile.x_min_mm) & (x <= profile.x_max_mm)
        h = np.where(over, profile.height_mm(x), 0.0)
    counts = over.sum(axis=1)
    surface: np.ndarray = np.where(counts > 0, h.sum(axis=1) / np.maximum(counts, 1), np.nan)
    return surface


def _limits(values: Sequence[np.ndarray], unit: str) -> tuple[float, float]:
    finite = [v[np.isfinite(v)] for v in values]
    finite = [v for v in finite if v.size]
    if not finite:
        return -_MIN_SPAN[unit], _MIN_SPAN[unit]
    lo = float(min(v.min() for v in finite))
    hi = float(max(v.max() for v in finite))
    if hi - lo < _MIN_SPAN[unit]:
        mid = 0.5 * (lo + hi)
        lo, hi = mid - 0.5 * _MIN_SPAN[unit], mid + 0.5 * _MIN_SPAN[unit]
    pad = _MARGIN * (hi - lo)
    return lo - pad, hi + pad


def _mark_statements(ax: Axes, spans: Sequence[StatementSpan], legend: bool) -> None:
    """Start and end of each CALIBRATE and FTRACK; with ``legend``, one entry per keyword."""
    labelled: set[str] = set() if legend else {"CALIBRATE", "FTRACK"}
    for s in spans:
        style = _MARK_STYLE[s.keyword]
        for edge, t in (("start", s.start_s), ("end", s.end_s)):
            label = "_mark" if s.keyword in labelled else f"{s.keyword} start, end"
            labelled.add(s.keyword)
            ax.axvline(t, gid=f"{s.keyword.lower()}-{edge}-line{s.line}", label=label, **style)


def forces_figure(result: RunResult) -> Figure:
    """The Fig. 9 view of ``result`` as a matplotlib Figure (no pyplot, no backend)."""
    import matplotlib
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle

    from rrl.control.force import DIRECTIONS, direction_components
    from rrl.control.settling import BAND  # the settling band (rrl.reproduce uses the same)
    from rrl.sim.clock import MAIN_PERIOD_S

    with matplotlib.rc_context():
        matplotlib.rcdefaults()  # the built-in style, whatever the user's matplotlibrc says
        log = result.log
        t = log["t"]
        channels = list(dict.fromkeys(result.cell.sensor.channels))
        spans = statement_spans(result)
        ftracks = [s for s in spans if s.keyword == "FTRACK"]
        calibrated = calibrated_from_s(spans)
        after_cal = np.ones(len(t), dtype=bool) if calibrated is None else t > calibrated + 1e-9
        n_panels = len(channels) + (1 if ftracks else 0)
        fig = Figure(figsize=(11, 2.2 * n_panels + 0.8))
        axes = fig.subplots(n_panels, 1, sharex=True, squeeze=False)[:, 0]
        shaded = False  # the uncalibrated span is in a legend once
        contact_panel = next((c for c in channels if c.startswith("f")), channels[0])
        # strict=False: with an FTRACK there is one panel more than channels (the height panel)
        for ax, name in zip(axes, channels, strict=False):
            unit = "N" if name.startswith("f") else "Nm"
            ax.plot(t, log[name], lw=0.8, color="tab:blue", label=f"measured {name}")
            scale = [log[name][after_cal]]
            if name == contact_panel:
                ax.plot(t, log["f_contact"], lw=0.8, ls="--", color="k", alpha=0.7, label="true normal force")
                scale.append(log["f_contact"])
            first_desired = True
            for span in ftracks:
                summary = _summary_for(span, result.ftracks)
                if summary is None:
                    continue
                components = direction_components(summary.approach)  # the FTRACK's tool's names
                for d in summary.directions:
                    component = components[DIRECTIONS.index(d.direction)]
                    if WRENCH[component] != name:
                        continue
                    if abs(d.desired) > 1e-12:
                        lo, hi = sorted(((1 - BAND) * d.desired, (1 + BAND) * d.desired))
                        ax.add_patch(
                            Rectangle(
                                (span.start_s, lo),
                                span.end_s - span.start_s,
                                hi - lo,
                                color="tab:green",
                                alpha=0.18,
                                lw=0,
                                gid=f"band-line{span.line}",
                                label=f"desired ± {100 * BAND:g} %" if first_desired else "_band",
                            )
                        )
                        scale.append(np.array([lo, hi]))
                    ax.plot(
                        [span.start_s, span.end_s],
                        [d.desired, d.desired],
                        color="tab:green",
                        lw=1.0,
                        gid=f"desired-line{span.line}",
                        label="desired" if first_desired else "_desired",
                    )
                    scale.append(np.array([d.desired]))
                    first_desired = False
            lo, hi = _limits(scale, unit)
            ax.set_ylim(lo, hi)
            clipped = ~after_cal & ((log[name] < lo) | (log[name] > hi))
            if clipped.any():
                ax.axvspan(
                    float(t[0]) - MAIN_PERIOD_S,
                    calibrated,
                    color="0.9",
                    lw=0,
                    zorder=0,
                    gid="uncalibrated",
                    label="_uncalibrated" if shaded else "before CALIBRATE:\nuncalibrated, off scale",
                )
                shaded = True
            ax.set_ylabel(_LABELS[name])
        if ftracks:
            _height_panel(axes[-1], result, ftracks)
        for i, ax in enumerate(axes):
            _mark_statements(ax, spans, legend=i == 0)
            ax.grid(True, lw=0.3)
            if ax.get_legend_handles_labels()[0]:  # matplotlib warns on an empty legend
                ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0.0)
        axes[-1].set_xlabel("robot time (s)")
        shown = "force, wrist torques and TCP height" if ftracks else "force and wrist torques"
        fig.suptitle(f"{result.source.name}: {shown}", fontsize=10)
        fig.tight_layout()
    return fig


def _height_panel(ax: Axes, result: RunResult, ftracks: Sequence[StatementSpan]) -> None:
    """TCP and surface heights in the workpiece frame over each FTRACK, from its settling
    on (from its first contact when it never settled or settled less than
    _MIN_SETTLED_SHOWN_S before its end, from its start when it never touched).

    The TCP curve is shifted by minus its mean height over the surface over that part
    (in contact: up by the contact's compression): at a constant force the two curves then lie on each
    other, and where they part the force changed (by the stiffness times the gap)."""
    t = result.log["t"]
    contact = result.log["contact"] > 0
    tcp, surface = heights_in_workpiece(result)
    scale = []
    for k, span in enumerate(ftracks):
        inside = (t > span.start_s + 1e-9) & (t <= span.end_s + 1e-9)
        summary = _summary_for(span, result.ftracks)
        if (
            summary is not None
            and summary.settled_s is not None
            and span.end_s - summary.settled_s >= _MIN_SETTLED_SHOWN_S - 1e-9
        ):
            ref = summary.settled_s
        elif (inside & contact).any():
            ref = float(t[np.argmax(inside & contact)])
        else:
            ref = span.start_s
        shown = inside & (t >= ref - 1e-9)
        gap = tcp[shown] - surface[shown]
        if not np.isfinite(gap).any():
            continue
        over = float(np.nanmean(gap))
        ax.plot(
            t[shown],
            surface[shown],
            color="k",
            lw=1.4,
            zorder=3,
            gid=f"surface-line{span.line}",
            label="surface under the tool face" if k == 0 else "_surface",
        )
        ax.plot(
            t[shown],
            tcp[shown] - over,
            color="tab:blue",
            lw=0.8,
            gid=f"tcp-line{span.line}",
            label=(
                f"TCP {-over:+.1f} mm\n(shifted: its mean height over\nthe surface, {over:+.1f} mm, is 0)"
                if k == 0
                else "_tcp"
            ),
        )
        if k > 0:
            i = int(np.argmax(shown))
            ax.text(float(t[i]), float(tcp[i] - over), f" TCP {-over:+.1f} mm", fontsize=7, color="tab:blue")
        scale += [surface[shown], tcp[shown] - over]
    if not scale:
        ax.text(
            0.5,
            0.5,
            "the tool face was not over the workpiece during FTRACK",
            transform=ax.transAxes,
            ha="center",
            va="center",
            fontsize=8,
            color="0.3",
        )
    lo, hi = _limits(scale, "mm")
    ax.set_ylim(lo, hi)
    ax.set_ylabel("height in the\nworkpiece frame (mm)")
    ax.set_gid("height-over-surface")


def png_bytes(fig: Figure, dpi: int = _DPI) -> bytes:
    """The figure as PNG bytes, without the software version in the metadata (a PNG has
    no date): the same figure gives the same bytes."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
    return buf.getvalue()


def save_png(fig: Figure, path: str | Path, dpi: int = _DPI) -> None:
    """Write ``fig`` as PNG to ``path`` atomically (rrl.files); UsageError if it cannot."""
    atomic_write(path, png_bytes(fig, dpi))


def plot_forces(result: RunResult, path: str | Path) -> None:
    """The Fig. 9 view of ``result`` as a PNG at ``path`` (UsageError if not writable)."""
    save_png(forces_figure(result), path)
