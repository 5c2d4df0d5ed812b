"""Every example script runs (fast mode, RRL_EXAMPLES_FAST=1) and writes its figure; the
figures show what docs/reproduction.md says they show (checked on their artists)."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path
from types import ModuleType, SimpleNamespace

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = {
    "fig2_root_locus.py": ["fig2_root_locus.png"],
    "fig5_adaptive_vs_fixed.py": ["fig5_adaptive_vs_fixed.png"],
    "fig6_friction_backlash.py": ["fig6_friction_backlash.png"],
    "fig9_deburring.py": ["fig9_deburring.png"],
    "robustness.py": ["robustness_stability_map.png", "robustness_gradient.png"],
}


def test_every_example_is_listed() -> None:
    assert sorted(p.name for p in (ROOT / "examples").glob("*.py")) == sorted(SCRIPTS)


@pytest.mark.parametrize("script", sorted(SCRIPTS))
def test_example_runs(script: str, tmp_path: Path) -> None:
    env = dict(os.environ, RRL_EXAMPLES_FAST="1", MPLBACKEND="Agg")
    proc = subprocess.run(
        [sys.executable, str(ROOT / "examples" / script), "--out", str(tmp_path)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    for name in SCRIPTS[script]:
        assert (tmp_path / name).stat().st_size > 10_000, name
    assert "wrote" in proc.stdout
    assert "never s" not in proc.stdout  # "never" takes no unit


# --- the figures' content, on the scripts' own figure functions ------------------------


def _example(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(f"example_{name}", ROOT / "examples" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_settle_times_in_prose_have_no_unit_after_never() -> None:
    robustness = _example("robustness")
    assert robustness.format_seconds(None, " s") == "never"
    assert robustness.format_seconds(0.5, " s") == "0.50 s"
    assert robustness.format_seconds(0.5) == "0.50"


def test_stability_map_legend_hides_no_square_and_names_every_colour() -> None:
    robustness = _example("robustness")
    stiffnesses, scales = [0.5, 1.0, 8.0, 32.0], [0.25, 1.0, 4.0]
    codes = np.array([[1, 0, 0, 2], [0, 0, 2, 3], [0, 1, 2, 3]])  # faults in the top right corner
    fig = robustness.stability_map_figure(stiffnesses, scales, codes, 3.41, ["E_FORCE_LIMIT"])
    fig.draw_without_rendering()
    (ax,) = fig.axes
    legend = ax.get_legend()
    assert not legend.get_window_extent().overlaps(ax.get_window_extent())  # beside the axes
    squares = [c for c in ax.collections if str(c.get_gid()).startswith("map-")]
    used = {tuple(np.round(c.get_facecolor()[0], 6)) for c in squares if len(c.get_offsets())}
    shown = {tuple(np.round(h.get_facecolor()[0], 6)) for h in legend.legend_handles if hasattr(h, "get_offsets")}
    assert used == shown and len(used) == 4
    texts = [t.get_text() for t in legend.get_texts()]
    assert "fault (E_FORCE_LIMIT)" in texts and "stable" in texts
    # an outcome no press had is still in the legend, marked so
    fig = robustness.stability_map_figure(stiffnesses, scales, np.zeros((3, 4), dtype=int), 3.41)
    texts = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert texts[:4] == ["stable", "not settled (none)", "bouncing (none)", "fault (none)"]


def test_fig6_curves_differ_in_colour_dash_and_marker_and_their_differences_are_drawn() -> None:
    fig6 = _example("fig6_friction_backlash")
    t = np.arange(0.0, 1.0, 0.01)
    runs = []
    for k in range(5):  # five nearly equal forces, as the five joint models give
        f = 50.0 * (1.0 - np.exp(-t / 0.1)) + 0.2 * k * np.sin(40.0 * t)
        rows = {"t": t + 0.5, "f_contact": f, "kf_y": np.full_like(t, 0.02)}
        runs.append((f"case {k}", rows, SimpleNamespace(contact_s=0.5)))
    fig = fig6.figure(runs, 0.0228, 2.0)
    force = [line for line in fig.axes[0].get_lines() if line.get_label().startswith("case")]
    looks = {(line.get_color(), str(line.get_linestyle()), str(line.get_marker())) for line in force}
    assert len(force) == 5 and len(looks) == 5
    assert len({line.get_color() for line in force}) == 5
    assert len({str(line.get_marker()) for line in force}) == 5
    assert len({str(style["ls"]) for style in fig6.STYLES}) == 5  # (get_linestyle names a custom dash "-.")
    diffs = [line for line in fig.axes[1].get_lines() if line.get_gid() == "difference"]
    assert len(diffs) == 5
    assert np.allclose(diffs[0].get_ydata(), 0.0)
    assert np.allclose(diffs[3].get_ydata(), 0.6 * np.sin(40.0 * t))


def test_fig9_height_panel_shows_the_shape_change_on_a_millimetre_scale() -> None:
    from rrl.reproduce import deburr, shape_tracking

    fig9 = _example("fig9_deburring")
    result, rows, _ = deburr(1.0, True, overrides={"signals.input": [{"signal": 0, "workpiece_x": 95.0}]})
    settled = result.ftracks[0].settled_s
    fig = fig9.figure(result, rows, settled)
    (ax,) = [a for a in fig.axes if a.get_gid() == "height"]
    lo, hi = ax.get_ylim()
    _, _, span = shape_tracking(result, settled)
    assert span > 1.5  # the face-averaged shape change, 1.9 mm
    assert span < hi - lo < 3 * span  # visible: not on the approach's 80 mm scale
    tcp, surface = (line.get_ydata() for line in ax.get_lines()[:2])
    assert np.ptp(surface) == pytest.approx(span, abs=0.1)
    # the TCP rides the surface: on it within the force's noise over the compliance
    assert np.corrcoef(tcp[100:], surface[100:])[0, 1] > 0.9
    assert abs(np.mean(tcp - surface)) < 1e-9
