"""The force-loop designer: paper check, marginal critical gain, damping, CLI."""

from __future__ import annotations

import argparse
import io
import json
import math

import numpy as np
import pytest
from scipy import signal

from rrl.control import design as fd
from rrl.control import design_cli, model_table
from rrl.control.servo import g1_tf, paper_joint3
from rrl.errors import UsageError


def polys(**kw):
    return fd._open_loop_polys(kw.get("delay_samples"), kw.get("model", "physical"), 0.997, None, 0.01,
                               kw.get("filter_pole_rad_s"))


def max_pole(num, den, gain):
    return float(np.max(np.abs(np.roots(np.polyadd(den, gain * num)))))


def test_paper_model_reproduces_printed_root_locus():
    d = fd.design_force_loop(model="paper")
    assert d.critical_loop_gain == pytest.approx(78.6, rel=0.01)
    assert d.design_loop_gain == pytest.approx(34.9, rel=0.01)
    # the ratio the paper's text gives, 0.06 / 0.132 = 0.455
    assert d.design_loop_gain / d.critical_loop_gain == pytest.approx(0.455, abs=0.015)


@pytest.mark.parametrize("kw", [{}, {"model": "paper"}, {"delay_samples": 0, "filter_pole_rad_s": 70.0},
                                {"delay_samples": 4}])
def test_critical_gain_is_marginal(kw):
    num, den = polys(**kw)
    crit = fd._critical_gain(num, den)
    assert abs(max_pole(num, den, crit) - 1.0) < 1e-6
    assert max_pole(num, den, crit * (1 - 1e-3)) < 1.0
    assert max_pole(num, den, crit * (1 + 1e-3)) > 1.0


@pytest.mark.parametrize("zeta", [0.3, 0.5, 0.7])
@pytest.mark.parametrize("model", ["physical", "paper"])
def test_design_gain_gives_dominant_damping(zeta, model):
    d = fd.design_force_loop(1.0, zeta, model=model)
    poles = np.array(d.design_poles)
    pair = poles[poles.imag > 1e-9]
    z = pair[np.argmax(np.abs(pair))]
    s = np.log(z) / 0.01
    assert -s.real / abs(s) == pytest.approx(zeta, abs=0.01)
    assert np.max(np.abs(poles)) < 1.0


def test_gains_per_unit_stiffness():
    d1 = fd.design_force_loop(1.0)
    for k in (0.25, 2.0, 4.0, 10.0):
        dk = fd.design_force_loop(k)
        assert dk.critical_loop_gain == pytest.approx(d1.critical_loop_gain, rel=1e-12)
        assert dk.critical_gain_mm_per_n == pytest.approx(d1.critical_gain_mm_per_n / k, rel=1e-12)
        assert dk.design_gain_mm_per_n == pytest.approx(d1.design_gain_mm_per_n / k, rel=1e-12)
        assert dk.design_gain_rad_per_n == pytest.approx(d1.design_gain_rad_per_n / k, rel=1e-12)
    assert d1.joint_stiffness_n_per_rad == pytest.approx(350.0)
    assert d1.design_gain_m_per_n == pytest.approx(d1.design_gain_mm_per_n / 1000.0)


def test_default_design_figures():
    d = fd.default_design()
    assert d is fd.default_design()  # cached
    assert (d.stiffness_n_per_mm, d.damping, d.delay_samples, d.model) == (1.0, 0.5, 2, "physical")
    assert d.critical_loop_gain == pytest.approx(1.886, rel=1e-3)
    assert d.design_loop_gain == pytest.approx(0.502, rel=1e-3)


def test_four_times_stiffer_than_designed_is_unstable():
    """Paper Fig. 5: tuned for 1 N/mm, run at 4 N/mm -> the fixed-gain loop is unstable."""
    d = fd.design_force_loop(1.0)
    num, den = polys()
    assert max_pole(num, den, 4.0 * d.design_loop_gain) > 1.0
    assert max_pole(num, den, 1.0 * d.design_loop_gain) < 1.0


def test_plant_dc_gain_one_and_matches_independent_discretisation():
    num, den = fd.servo_force_plant_z(filter_pole_rad_s=math.inf)
    assert np.polyval(num, 1.0) / np.polyval(den, 1.0) == pytest.approx(1.0, rel=1e-9)
    # the same G1 through scipy's own ZOH of the transfer function
    n1, d1 = g1_tf(paper_joint3())
    zn, zd, _ = signal.cont2discrete((n1, d1), 0.01, method="zoh")
    for w in (0.01, 0.3, 1.0, 2.5):
        z = np.exp(1j * w)
        ours = np.polyval(num, z) / np.polyval(den, z)
        ref = np.polyval(zn[0], z) / np.polyval(zd, z)
        assert abs(ours - ref) < 1e-7 * abs(ref)
    num_f, den_f = fd.servo_force_plant_z()
    assert np.polyval(num_f, 1.0) / np.polyval(den_f, 1.0) == pytest.approx(1.0, rel=1e-9)


def test_open_and_closed_loop_objects():
    ol = fd.open_loop()
    assert isinstance(ol, signal.dlti) and ol.dt == 0.01
    cl = fd.closed_loop(fd.default_design().design_loop_gain)
    # integral action: the desired force is reached
    assert np.polyval(cl.num, 1.0) / np.polyval(cl.den, 1.0) == pytest.approx(1.0, rel=1e-9)
    # ...but slowly: the PI zero 0.997 leaves a closed-loop pole near 0.999 (~10 s)
    _, y = cl.step(n=8000)
    assert y[0][10, 0] == pytest.approx(0.5023 / 1.5023, abs=0.05)
    assert y[0][-1, 0] == pytest.approx(1.0, abs=2e-3)


def test_root_locus_branches():
    gains, poles = fd.root_locus(np.array([0.0, 0.5, 1.0]))
    num, den = polys()
    np.testing.assert_allclose(np.sort_complex(poles[0]), np.sort_complex(np.roots(den)), atol=1e-9)
    assert poles.shape == (3, len(den) - 1)


def test_design_rejects_bad_values():
    with pytest.raises(ValueError):
        fd.design_force_loop(-1.0)
    with pytest.raises(ValueError):
        fd.design_force_loop(1.0, 1.0)
    with pytest.raises(ValueError):
        fd.design_force_loop(1.0, delay_samples=-1)
    with pytest.raises(ValueError):
        fd.design_force_loop(1.0, model="other")


def test_to_dict_is_json():
    data = json.loads(json.dumps(fd.design_force_loop(model="paper").to_dict()))
    assert data["open_loop_poles"][0] == [pytest.approx(1.0), 0.0]
    assert data["critical_gain_rad_per_n"] is None


# --- command line -----------------------------------------------------------------


def run_cli(*argv: str) -> str:
    parser = argparse.ArgumentParser(prog="rrl design")
    design_cli.add_arguments(parser)
    out = io.StringIO()
    assert design_cli.run(parser.parse_args(list(argv)), out=out) == 0
    return out.getvalue()


def test_cli_text_summary():
    text = run_cli()
    assert "model physical, stiffness 1 N/mm, zeta 0.5, delay 2 samples" in text
    assert "critical (unstable)           1.8861      1.8861    0.005389" in text
    assert "design (zeta 0.5)             0.5023      0.5023    0.001435" in text
    paper = run_cli("--model", "paper")
    assert "78.5552" in paper and "34.8409" in paper


def test_cli_json():
    data = json.loads(run_cli("--json", "--stiffness", "4", "--zeta", "0.5", "--delay", "2"))
    for key in ("critical_gain", "design_gain", "zeta", "stiffness_n_per_mm", "units"):
        assert key in data
    assert data["stiffness_n_per_mm"] == 4.0
    assert data["critical_gain"] == pytest.approx(1.8861 / 4.0, rel=1e-4)


def test_cli_plot(tmp_path):
    out = tmp_path / "locus.png"
    text = run_cli("--plot", str(out))
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert str(out) in text


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--stiffness", "-1"], "--stiffness must be a positive"),
        (["--zeta", "1.2"], "--zeta must lie strictly between 0 and 1"),
        (["--zeta", "0"], "--zeta must lie"),
        (["--delay", "-1"], "--delay must be 0 or more"),
    ],
)
def test_cli_bad_values(argv, message):
    parser = argparse.ArgumentParser()
    design_cli.add_arguments(parser)
    with pytest.raises(UsageError, match=message):
        design_cli.run(parser.parse_args(argv), out=io.StringIO())


def test_cli_plot_unwritable(tmp_path):
    parser = argparse.ArgumentParser()
    design_cli.add_arguments(parser)
    args = parser.parse_args(["--plot", str(tmp_path / "no" / "such" / "dir.png")])
    with pytest.raises(UsageError, match="cannot write plot"):
        design_cli.run(args, out=io.StringIO())


def test_model_table_updates_block(tmp_path):
    doc = tmp_path / "model.md"
    doc.write_text(f"# Model\n\nbefore\n{model_table.BEGIN}\nold\n{model_table.END}\nafter\n", encoding="utf-8")
    model_table.main(["--write", str(doc)])
    text = doc.read_text(encoding="utf-8")
    assert "old" not in text and text.startswith("# Model\n\nbefore\n") and text.endswith("after\n")
    assert "| this model (default) | 1.8861 | 0.5023 |" in text
    assert "0.9521, 0.4948, 0.0102, -0.0083" in text
