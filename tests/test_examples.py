"""Every example script runs (fast mode, RRL_EXAMPLES_FAST=1) and writes its figure."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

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
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    for name in SCRIPTS[script]:
        assert (tmp_path / name).stat().st_size > 10_000, name
    assert "wrote" in proc.stdout
