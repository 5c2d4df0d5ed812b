"""The force-loop designer: paper check, marginal critical gain, damping, CLI."""

from __future__ import annotations

import argparse
import io
import json
import math
import os
import stat

import numpy as np
import pytest
from scipy import signal

from rrl import cache
from rrl.cell import default_cell
from rrl.control import design as fd
from rrl.control import design_cli, model_table
from rrl.control.servo import g1_tf, paper_joint3
from rrl.errors import UsageError


def polys(**kw):
    return fd.open_loop_polys(
        kw.get("delay_samples"),
        kw.get("model", "physical"),
        kw.get("pi_zero", 0.997),
        None,
        0.01,
        kw.get("filter_pole_rad_s"),
    )


CELL_PI_ZERO = default_cell().force.pi_zero


def dominant_damping(poles):
    poles = np.asarray(poles)
    pair = poles[poles.imag > 1e-9]
    z = pair[np.argmax(np.abs(pair))]
    s = np.log(z) / 0.01
    return float(-s.real / abs(s))


def max_pole(num, den, gain):
    return float(np.max(np.abs(np.roots(np.polyadd(den, gain * num)))))


def test_paper_model_reproduces_printed_root_locus():
    d = fd.design_force_loop(model="paper")
    assert d.critical_loop_gain == pytest.approx(78.6, rel=0.01)
    assert d.design_loop_gain == pytest.approx(34.9, rel=0.01)
    # the ratio the paper's text gives, 0.06 / 0.132 = 0.455
    assert d.design_loop_gain / d.critical_loop_gain == pytest.approx(0.455, abs=0.015)


@pytest.mark.parametrize(
    "kw",
    [
        {},
        {"model": "paper"},
        {"delay_samples": 1, "filter_pole_rad_s": 70.0},
        {"delay_samples": 4},
        {"pi_zero": CELL_PI_ZERO},
    ],
)
def test_critical_gain_is_marginal(kw):
    num, den = polys(**kw)
    crit = fd.critical_loop_gain(num, den)
    assert abs(max_pole(num, den, crit) - 1.0) < 1e-6
    assert max_pole(num, den, crit * (1 - 1e-3)) < 1.0
    assert max_pole(num, den, crit * (1 + 1e-3)) > 1.0


@pytest.mark.parametrize("zeta", [0.3, 0.5, 0.7])
@pytest.mark.parametrize("model", ["physical", "paper"])
def test_design_gain_gives_dominant_damping(zeta, model):
    d = fd.design_force_loop(1.0, zeta, model=model)
    poles = np.array(d.design_poles)
    assert dominant_damping(poles) == pytest.approx(zeta, abs=0.01)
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


@pytest.mark.parametrize("pi_zero", [fd.PAPER_PI_ZERO, CELL_PI_ZERO])
def test_default_design_properties(pi_zero):
    d = fd.default_design() if pi_zero == fd.PAPER_PI_ZERO else fd.design_force_loop(pi_zero=pi_zero)
    assert (d.stiffness_n_per_mm, d.damping, d.delay_samples, d.model, d.pi_zero) == (1.0, 0.5, 2, "physical", pi_zero)
    num, den = polys(pi_zero=pi_zero)
    assert abs(max_pole(num, den, d.critical_loop_gain) - 1.0) < 1e-6
    assert dominant_damping(d.design_poles) == pytest.approx(0.5, abs=0.01)
    assert max_pole(num, den, d.design_loop_gain) < 1.0
    assert 0.0 < d.design_loop_gain < d.critical_loop_gain
    np.testing.assert_allclose(
        np.sort_complex(np.array(d.design_poles)),
        np.sort_complex(np.roots(np.polyadd(den, d.design_loop_gain * num))),
        atol=1e-9,
    )


def test_default_design_is_cached_and_uses_the_paper_pi_zero():
    d = fd.default_design()
    assert d is fd.default_design()
    assert d == fd.design_force_loop()
    assert d.pi_zero == fd.PAPER_PI_ZERO == 0.997


def test_physical_model_needs_a_delay():
    with pytest.raises(ValueError, match="physical model needs a delay of at least 1 sample"):
        fd.design_force_loop(1.0, delay_samples=0)
    with pytest.raises(ValueError, match="at least 1 sample"):
        fd.open_loop(delay_samples=0)
    # the printed G(z) has its delay inside: no extra sample is the paper model's default
    assert fd.design_force_loop(model="paper", delay_samples=0).delay_samples == 0
    assert fd.design_force_loop(delay_samples=1).critical_loop_gain > fd.design_force_loop().critical_loop_gain


def test_four_times_stiffer_than_designed_is_unstable():
    """Paper Fig. 5: tuned for 1 N/mm, run at 4 N/mm -> the fixed-gain loop is unstable."""
    for pi_zero in (fd.PAPER_PI_ZERO, CELL_PI_ZERO):
        d = fd.design_force_loop(1.0, pi_zero=pi_zero)
        num, den = polys(pi_zero=pi_zero)
        assert max_pole(num, den, 4.0 * d.design_loop_gain) > 1.0
        assert max_pole(num, den, 1.0 * d.design_loop_gain) < 1.0


@pytest.mark.parametrize("filter_pole", [math.inf, fd.FILTER_POLE_RAD_S, 70.0])
def test_plant_dc_gain_one_and_matches_independent_discretisation(filter_pole):
    num, den = fd.servo_force_plant_z(filter_pole_rad_s=filter_pole)
    assert np.polyval(num, 1.0) / np.polyval(den, 1.0) == pytest.approx(1.0, rel=1e-9)
    # first-order hold: the output at k depends on the input sample k (direct feed-through)
    assert len(num) == len(den) and abs(num[0]) > 1e-6 * np.max(np.abs(num))
    # independent construction: G1(s) a/(s+a) from the transfer functions, driven by a
    # piecewise-linear input (the axis computer's interpolation), simulated on a grid 10x
    # finer than the samples, read at the samples
    n_c, d_c = g1_tf(paper_joint3())
    if math.isfinite(filter_pole):
        n_c, d_c = np.polymul(n_c, [filter_pole]), np.polymul(d_c, [1.0, filter_pole])
    rng = np.random.default_rng(7)
    u = np.r_[0.0, 0.0, rng.normal(size=60), np.ones(20)]
    t = np.arange(u.size) * 0.01
    t_fine = np.linspace(0.0, t[-1], 10 * (u.size - 1) + 1)
    _, y_fine, _ = signal.lsim((n_c, d_c), np.interp(t_fine, t, u), t_fine)
    ref = y_fine[::10]
    _, y = signal.dlsim((num, den, 0.01), u)
    assert np.max(np.abs(y[:, 0] - ref)) < 1e-9 * np.max(np.abs(ref))


def test_open_and_closed_loop_objects():
    ol = fd.open_loop()
    assert isinstance(ol, signal.dlti) and ol.dt == 0.01
    num, den = polys()
    np.testing.assert_allclose(np.polymul(ol.num, den), np.polymul(num, ol.den), atol=1e-12)
    settled = {}
    for pi_zero in (fd.PAPER_PI_ZERO, CELL_PI_ZERO):
        d = fd.design_force_loop(pi_zero=pi_zero)
        cl = fd.closed_loop(d.design_loop_gain, pi_zero=pi_zero)
        # integral action: the desired force is reached
        assert np.polyval(cl.num, 1.0) / np.polyval(cl.den, 1.0) == pytest.approx(1.0, rel=1e-9)
        slowest = max(np.roots(cl.den), key=abs)
        assert abs(slowest.imag) < 1e-9  # a real pole sets the creep
        settled[pi_zero] = (-0.01 / math.log(abs(slowest)), cl.step(n=100)[1][0][-1, 0])
    # the paper's PI zero leaves a closed-loop pole near z = 1 (seconds); the cell's is fast
    tau_paper, y_paper = settled[fd.PAPER_PI_ZERO]
    tau_cell, y_cell = settled[CELL_PI_ZERO]
    assert tau_paper > 5.0 and y_paper < 0.9
    assert tau_cell < 0.5 and y_cell == pytest.approx(1.0, abs=0.02)


def test_root_locus_branches():
    gains, poles = fd.root_locus(np.array([0.0, 0.5, 1.0]))
    _, den = polys()
    assert gains.tolist() == [0.0, 0.5, 1.0]
    np.testing.assert_allclose(np.sort_complex(poles[0]), np.sort_complex(np.roots(den)), atol=1e-9)
    assert poles.shape == (3, len(den) - 1)


def test_design_rejects_bad_values():
    with pytest.raises(ValueError, match="delay of at least 1 sample"):
        fd.design_force_loop(1.0, delay_samples=0)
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


def table_row(text, label):
    """The numbers of the summary line that starts with label."""
    line = next(ln for ln in text.splitlines() if ln.strip().startswith(label))
    return [math.nan if x == "n/a" else float(x) for x in line.strip()[len(label) :].split()]


@pytest.mark.parametrize(
    "argv, pi_zero",
    [((), CELL_PI_ZERO), (("--pi-zero", "0.997"), 0.997), (("--pi-zero", "0.95", "--stiffness", "2"), 0.95)],
)
def test_cli_text_summary(argv, pi_zero):
    text = run_cli(*argv)
    stiffness = float(argv[argv.index("--stiffness") + 1]) if "--stiffness" in argv else 1.0
    d = fd.design_force_loop(stiffness, 0.5, pi_zero=pi_zero)
    assert f"model physical, stiffness {stiffness:g} N/mm, zeta 0.5, delay 2 samples" in text
    assert f"PI zero {pi_zero:g}," in text
    crit = table_row(text, "critical (unstable)")
    design = table_row(text, "design (zeta 0.5)")
    expected = [
        (d.critical_loop_gain, d.critical_gain_mm_per_n, d.critical_gain_rad_per_n),
        (d.design_loop_gain, d.design_gain_mm_per_n, d.design_gain_rad_per_n),
    ]
    for got, want in zip((crit, design), expected, strict=True):
        assert got == pytest.approx(want, abs=1e-4, rel=1e-5)


def test_cli_text_summary_paper():
    paper = run_cli("--model", "paper")
    dp = fd.design_force_loop(model="paper")
    assert dp.pi_zero == fd.PAPER_PI_ZERO and "PI zero 0.997," in paper
    assert table_row(paper, "critical (unstable)")[0] == pytest.approx(dp.critical_loop_gain, abs=1e-4)
    assert table_row(paper, "design (zeta 0.5)")[0] == pytest.approx(dp.design_loop_gain, abs=1e-4)


def test_cli_json():
    data = json.loads(run_cli("--json", "--stiffness", "4", "--zeta", "0.5", "--delay", "2"))
    for key in ("critical_gain", "design_gain", "zeta", "stiffness_n_per_mm", "units", "pi_zero"):
        assert key in data
    d = fd.design_force_loop(4.0, 0.5, delay_samples=2, pi_zero=CELL_PI_ZERO)
    assert data["stiffness_n_per_mm"] == 4.0
    assert data["pi_zero"] == CELL_PI_ZERO
    assert data["critical_gain"] == pytest.approx(d.critical_gain_mm_per_n, rel=1e-12)
    assert data["design_gain"] == pytest.approx(d.design_gain_mm_per_n, rel=1e-12)
    assert data["critical_loop_gain"] == pytest.approx(4.0 * data["critical_gain"], rel=1e-12)
    paper = json.loads(run_cli("--json", "--model", "paper", "--pi-zero", "0.99"))
    assert paper["pi_zero"] == 0.99
    assert paper["design_gain"] == pytest.approx(fd.design_force_loop(model="paper", pi_zero=0.99).design_gain_mm_per_n)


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
        (["--delay", "0"], "at least 1 sample"),
        (["--pi-zero", "1"], "--pi-zero must lie in"),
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
    with pytest.raises(UsageError, match="no such directory"):
        design_cli.run(args, out=io.StringIO())


def test_model_table_updates_block(tmp_path):
    doc = tmp_path / "model.md"
    doc.write_text(f"# Model\n\nbefore\n{model_table.BEGIN}\nold\n{model_table.END}\nafter\n", encoding="utf-8")
    model_table.main(["--write", str(doc)])
    text = doc.read_text(encoding="utf-8")
    assert "old" not in text and text.startswith("# Model\n\nbefore\n") and text.endswith("after\n")
    d = fd.design_force_loop()
    assert f"| this model (default) | {d.critical_loop_gain:.4f} | {d.design_loop_gain:.4f} |" in text
    dc = fd.design_force_loop(pi_zero=CELL_PI_ZERO)
    assert f"| PI zero of the built-in cell ({CELL_PI_ZERO:g}) | {dc.critical_loop_gain:.4f} | " in text
    assert "paper-like: K_u = 0, a = 70 rad/s, delay 1 sample" in text
    assert "see note" not in text  # every variant has a design
    # the paper's printed G(z) poles (eq. 7), and its root locus
    assert "0.9521, 0.4948, 0.0102, -0.0083" in text
    dp = fd.design_force_loop(model="paper")
    assert f"| {dp.critical_loop_gain:.2f} (printed-G units) | {dp.design_loop_gain:.2f} (printed-G units) |" in text


# --- start-up: scipy only on a cache miss (issue 11, item 7) -----------------------


def test_a_cached_design_needs_no_scipy_and_is_the_computed_one_to_the_bit(tmp_path):
    """In a fresh process with a warm cache the designer imports no scipy at all (scipy.signal
    with scipy.stats cost half a second); the cold process computed it with scipy."""
    import subprocess
    import sys

    code = (
        "import sys\n"
        "from rrl.control.design import design_force_loop\n"
        "d = design_force_loop(1.0, 0.5, pi_zero=0.9)\n"
        "heavy = sorted(m for m in sys.modules if m.split('.')[0] in ('scipy', 'matplotlib'))\n"
        "print(repr(d), '|', ' '.join(heavy))\n"
    )
    env = dict(os.environ, RRL_CACHE=str(tmp_path / "cache"))

    def design_in_a_new_process() -> tuple[str, list[str]]:
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env)
        shown, heavy = out.stdout.rsplit("|", 1)
        return shown.strip(), heavy.split()

    cold, cold_heavy = design_in_a_new_process()
    warm, warm_heavy = design_in_a_new_process()
    assert "scipy.signal" in cold_heavy and "scipy.optimize" in cold_heavy  # computed by scipy
    assert warm_heavy == []
    fd.clear_design_memory()
    assert warm == cold == repr(fd.design_force_loop(1.0, 0.5, pi_zero=0.9))


def test_open_loop_is_still_a_scipy_dlti():
    ol = fd.open_loop(pi_zero=0.9)
    num, den = polys(pi_zero=0.9)
    assert isinstance(ol, signal.dlti) and ol.dt == 0.01
    assert np.allclose(ol.num, num / den[0], rtol=1e-14) and np.allclose(ol.den, den / den[0], rtol=1e-14)


# --- the design cache ---------------------------------------------------------------


def _same_design(a: fd.ForceLoopDesign, b: fd.ForceLoopDesign) -> bool:
    """Field by field, to the bit (repr of floats is exact; nan equals nan here)."""
    return repr(a) == repr(b)


@pytest.fixture
def design_cache(tmp_path, monkeypatch):
    """A fresh cache directory, and no design left over in this process's memory."""
    directory = tmp_path / "cache"
    monkeypatch.setenv(cache.CACHE_ENV, str(directory))
    fd.clear_design_memory()
    yield directory
    fd.clear_design_memory()


@pytest.mark.parametrize("kw", [{"pi_zero": 0.9}, {"model": "paper"}, {"delay_samples": 3, "filter_pole_rad_s": 70.0}])
def test_design_cache_gives_the_computed_design_to_the_bit(design_cache, kw):
    computed = fd.design_force_loop(2.0, 0.45, **kw)
    files = list(design_cache.glob("design-*.json"))
    assert len(files) == 1 and stat.S_IMODE(design_cache.stat().st_mode) == 0o700
    fd.clear_design_memory()
    loaded = fd.design_force_loop(2.0, 0.45, **kw)
    assert loaded is not computed and _same_design(loaded, computed)
    assert json.loads(files[0].read_text(encoding="utf-8"))["inputs"].startswith("(2.0, 0.45, ")


def test_design_cache_file_names_hold_every_input(design_cache):
    fd.design_force_loop(1.0, 0.5, pi_zero=0.9)
    fd.design_force_loop(1.0, 0.5, pi_zero=0.9 + 1e-15)  # one ulp-ish away: another design
    fd.design_force_loop(1.0, 0.5, pi_zero=0.9, params=paper_joint3(coulomb_friction=0.1))
    assert len(list(design_cache.glob("design-*.json"))) == 3


@pytest.mark.parametrize("damage", ["{not json", '{"inputs": "x", "design": {}}', "", "\xff\xfe"])
def test_damaged_design_cache_is_computed_again_and_replaced(design_cache, damage):
    computed = fd.design_force_loop(pi_zero=0.9)
    (path,) = design_cache.glob("design-*.json")
    path.write_bytes(damage.encode("latin-1"))
    fd.clear_design_memory()
    assert _same_design(fd.design_force_loop(pi_zero=0.9), computed)
    replaced = json.loads(path.read_text(encoding="utf-8"))  # the file is whole again
    assert replaced["design"]["design_loop_gain"] == repr(computed.design_loop_gain)


def test_tampered_design_cache_values_are_refused(design_cache):
    computed = fd.design_force_loop(pi_zero=0.9)
    (path,) = design_cache.glob("design-*.json")
    record = json.loads(path.read_text(encoding="utf-8"))
    record["design"]["design_loop_gain"] = 12.5  # a number where a repr string belongs
    path.write_text(json.dumps(record), encoding="utf-8")
    fd.clear_design_memory()
    assert _same_design(fd.design_force_loop(pi_zero=0.9), computed)


def test_design_cache_of_another_user_is_neither_used_nor_replaced(design_cache, monkeypatch):
    computed = fd.design_force_loop(pi_zero=0.9)
    (path,) = design_cache.glob("design-*.json")
    record = json.loads(path.read_text(encoding="utf-8"))
    record["design"]["design_loop_gain"] = repr(99.0)  # well-formed, but not ours to trust
    planted = json.dumps(record)
    path.write_text(planted, encoding="utf-8")
    monkeypatch.setattr(os, "getuid", lambda: path.stat().st_uid + 1)  # the file is now another user's
    fd.clear_design_memory()
    assert _same_design(fd.design_force_loop(pi_zero=0.9), computed)
    assert path.read_text(encoding="utf-8") == planted


def test_design_cache_off_and_unwritable(tmp_path, monkeypatch):
    monkeypatch.setenv(cache.CACHE_ENV, "off")
    assert cache.cache_dir() is None
    fd.clear_design_memory()
    assert fd.design_force_loop(pi_zero=0.9).design_loop_gain > 0.0
    blocker = tmp_path / "file"
    blocker.write_text("", encoding="utf-8")
    monkeypatch.setenv(cache.CACHE_ENV, str(blocker / "cache"))  # cannot be made: a file is in the way
    fd.clear_design_memory()
    assert fd.design_force_loop(pi_zero=0.9).design_loop_gain > 0.0  # no cache, no error
    monkeypatch.delenv(cache.CACHE_ENV)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache.cache_dir() == tmp_path / "xdg" / "rrl"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", "relative/home")
    assert cache.cache_dir() is None  # never a cache in the working directory
    fd.clear_design_memory()


# --- the start-up cache of other numbers (the servo's step maps) --------------------


def test_cached_arrays_come_back_to_the_bit_and_damage_is_computed_again(design_cache, monkeypatch):
    calls = []

    def compute():
        calls.append(1)
        return (np.linspace(0.0, 1.0, 7) / 3.0, np.array([[math.pi, -0.0], [1e-300, 2.0**-1074]]))

    first = fd.cached_arrays("probe", ("x", 1.5), compute)
    again = fd.cached_arrays("probe", ("x", 1.5), compute)
    assert len(calls) == 1 and all(
        np.array_equal(a, b) and a.dtype == b.dtype for a, b in zip(first, again, strict=True)
    )
    assert np.signbit(again[1][0, 1])  # -0.0 stays -0.0
    other = fd.cached_arrays("probe", ("x", 1.5000000000000002), compute)  # other inputs, another file
    assert len(calls) == 2 and len(list(design_cache.glob("probe-*.npz"))) == 2 and np.array_equal(other[0], first[0])
    for path in design_cache.glob("probe-*.npz"):
        path.write_bytes(b"PK\x03\x04 not a zip")
    fd.cached_arrays("probe", ("x", 1.5), compute)
    assert len(calls) == 3  # damaged: computed again
    monkeypatch.setattr(os, "getuid", lambda: -5)  # every file is now another user's
    fd.cached_arrays("probe", ("x", 1.5), compute)
    assert len(calls) == 4


def test_cached_arrays_without_cache_just_compute(monkeypatch, tmp_path):
    monkeypatch.setenv(cache.CACHE_ENV, "off")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))  # where the cache would go
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    monkeypatch.chdir(tmp_path)
    calls = []

    def compute():
        calls.append(1)
        return (np.ones(2),)

    assert fd.cached_arrays("probe", (1,), compute)[0].tolist() == [1.0, 1.0]
    assert fd.cached_arrays("probe", (1,), compute)[0].tolist() == [1.0, 1.0]
    assert len(calls) == 2  # nothing kept between the calls
    assert sorted(p.name for p in tmp_path.rglob("*")) == []  # and nothing written anywhere


def test_plain_run_imports_only_pinocchio_and_gives_the_same_trace_cold_and_warm(tmp_path):
    """`rrl run` of a short program: with the start-up cache (design, servo maps) warm,
    no scipy and no matplotlib is imported, and the trace is the one of a cold start."""
    import subprocess
    import sys

    program = tmp_path / "p.rrl"
    program.write_text("HOME\nDELAY 0.1\nHOME\n", encoding="utf-8")
    code = (
        "import sys\nfrom rrl.cli import main\nstatus = main(sys.argv[1:])\n"
        "heavy = sorted(m for m in sys.modules if m.split('.')[0] in ('scipy', 'matplotlib'))\n"
        "print('HEAVY', ' '.join(heavy), file=sys.stderr)\nsys.exit(status)\n"
    )
    env = dict(os.environ, RRL_CACHE=str(tmp_path / "cache"))

    def run() -> tuple[str, list[str]]:
        done = subprocess.run([sys.executable, "-c", code, "run", str(program)], env=env, capture_output=True,
                              text=True, check=True)  # fmt: skip
        heavy = next(line for line in done.stderr.splitlines() if line.startswith("HEAVY")).split()[1:]
        return done.stdout, heavy

    cold, cold_heavy = run()
    warm, warm_heavy = run()
    assert "scipy.linalg" in cold_heavy  # the cold start computed the design and the servo maps
    assert warm_heavy == [] and warm == cold and "HOME" in warm
