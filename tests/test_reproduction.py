"""The paper's results as fast checks with explicit tolerances (docs/reproduction.md).

Scenarios and measures come from rrl.reproduce, the module the example scripts use.
"""

from __future__ import annotations

import typing
from pathlib import Path

import numpy as np
import pytest

import rrl
from rrl.cell import default_cell
from rrl.control import servo
from rrl.control.design import PAPER_PI_ZERO, design_force_loop
from rrl.reproduce import (
    deburr,
    designer_gain_mm_per_n,
    force_metrics,
    ftrack_rows,
    oscillation_after_contact,
    press,
    shape_tracking,
)

# --- Fig. 2 -------------------------------------------------------------------------


def test_fig2_gains_of_both_models() -> None:
    phys = design_force_loop(1.0, 0.5, pi_zero=default_cell().force.pi_zero)
    assert phys.critical_loop_gain == pytest.approx(2.491, abs=0.005)
    assert phys.design_loop_gain == pytest.approx(0.731, abs=0.005)
    paper = design_force_loop(1.0, 0.5, model="paper", pi_zero=PAPER_PI_ZERO)
    assert paper.critical_loop_gain == pytest.approx(78.6, abs=0.2)
    assert paper.design_loop_gain == pytest.approx(34.9, abs=0.2)
    # the ratio of the printed G(z) matches the paper's text (0.06 / 0.132) within 0.02
    assert paper.design_loop_gain / paper.critical_loop_gain == pytest.approx(0.06 / 0.132, abs=0.02)
    # ours, at the paper's PI zero, in rad/N at K_se = 350 N/rad: 18.6 x below the paper
    ours = design_force_loop(1.0, 0.5, pi_zero=PAPER_PI_ZERO)
    assert 0.132 / ours.critical_gain_rad_per_n == pytest.approx(18.6, abs=0.2)


# --- Fig. 5 -------------------------------------------------------------------------


def test_fig5_fixed_gain_bounces_adaptive_settles() -> None:
    _, _, fixed = press(4.0, False, duration_s=2.0)
    assert fixed.liftoffs >= 10 and fixed.settle_s is None
    _, _, m = press(4.0, True, duration_s=2.0)
    assert m.settle_s is not None and m.settle_s <= 1.0  # within 5 % within 1 s and staying
    assert m.liftoffs == 0
    assert m.overshoot < 0.25
    assert m.kf_final == pytest.approx(designer_gain_mm_per_n(4.0), rel=0.15)


def test_fixed_gain_boundary_matches_the_designer() -> None:
    """Designer: L_crit / L_design = 3.41 N/mm. The fixed-gain press is stable at 3 N/mm
    (and bounces at 4 N/mm, above)."""
    _, _, m = press(3.0, False, duration_s=2.5)
    assert m.liftoffs == 0 and m.settle_mean_s is not None


# --- Fig. 6 -------------------------------------------------------------------------


def test_fig6_stiff_with_friction_and_backlash_stays_stable_with_impact_ringing() -> None:
    over = {"joints.coulomb_friction": 10.0, "joints.backlash": 0.1}
    result, rows, m = press(32.0, True, duration_s=1.0, overrides=over)
    assert result.ok
    assert m.settle_s is not None and m.settle_s <= 1.0 and m.liftoffs == 0
    assert oscillation_after_contact(rows) > 5.0  # N peak to peak right after impact


def test_backlash_is_a_play_between_motor_and_link() -> None:
    """Motor side moves, the unloaded link waits until a flank takes it along; a load
    puts the link on the flank it pushes to."""
    b = np.radians(0.2)
    s = servo.JointServos(servo.paper_joint3(backlash=b), n_joints=1)
    assert not s.is_linear
    s.reset(np.zeros(1))
    target = np.array([np.radians(1.0)])
    for _ in range(400):
        s.command(target, np.zeros(1))
        s.advance(4, np.zeros(1))
    assert s.motor_q[0] == pytest.approx(target[0], abs=1e-6)
    # dragged by the trailing flank; the servo's small overshoot (1e-5 rad) stays in the play
    assert s.motor_q[0] - b / 2 - 1e-12 <= s.q[0] <= s.motor_q[0] - b / 2 + 2e-5
    s.advance(4, np.array([5.0]))  # a load in +q pushes it to the other flank
    assert s.q[0] == pytest.approx(s.motor_q[0] + b / 2, abs=1e-9)


def test_friction_substeps_converge() -> None:
    """Coulomb friction held per 0.1 ms sub-step against 16 x finer sub-steps: a servo
    move under friction agrees to 1 % of the move."""

    def run(substeps: int) -> np.ndarray:
        old = servo.FRICTION_SUBSTEPS
        servo.FRICTION_SUBSTEPS = substeps
        try:
            s = servo.JointServos(servo.paper_joint3(coulomb_friction=2000.0), n_joints=1)
        finally:
            servo.FRICTION_SUBSTEPS = old
        s.reset(np.zeros(1))
        out = []
        for k in range(100):
            qd = np.array([1e-3 * min(k, 50) / 50])
            s.command(qd, np.zeros(1))
            s.advance(4, np.zeros(1))
            out.append(s.q[0])
        return np.array(out)

    coarse, fine = run(4), run(64)
    assert np.max(np.abs(coarse - fine)) < 0.01 * 1e-3
    linear = servo.JointServos(servo.paper_joint3(), n_joints=1)
    assert linear.is_linear


# --- Fig. 9 -------------------------------------------------------------------------


def test_fig9_deburring_holds_70N_and_tracks_the_shape() -> None:
    result, _, m = deburr(1.0, True, overrides={"signals.input": [{"signal": 0, "workpiece_x": 95.0}]})
    assert result.ok
    settled = result.ftracks[0].settled_s
    assert m.mean_after_settle == pytest.approx(70.0, rel=0.05)
    assert m.liftoffs_after_settle == 0
    slope, corr, span = shape_tracking(result, settled)
    assert span > 1.5 and slope == pytest.approx(1.0, abs=0.15) and corr > 0.95


# --- robustness -----------------------------------------------------------------------


@pytest.mark.parametrize("stiffness", [0.5, 32.0])
def test_adaptive_press_stable_across_stiffness(stiffness: float) -> None:
    _, _, m = press(stiffness, True, duration_s=2.0)
    assert m.settle_s is not None and m.settle_s <= 1.0
    assert m.liftoffs_after_settle == 0


def test_adaptive_press_with_2N_noise() -> None:
    """2 N rms sensor noise at 4 N/mm: the 0.1 s mean of the force within 5 % within 1 s."""
    _, _, m = press(4.0, True, duration_s=2.0, overrides={"sensor.noise": 2.0})
    assert m.settle_mean_s is not None and m.settle_mean_s <= 1.0
    assert m.liftoffs_after_settle_mean == 0
    assert m.rms_after_1s < 2.0


def test_adaptive_deburr_stiff_and_noisy() -> None:
    result, _, m = deburr(
        16.0, True, overrides={"sensor.noise": 2.0, "signals.input": [{"signal": 0, "workpiece_x": 40.0}]}
    )
    assert result.ok
    assert m.settle_mean_s is not None and m.settle_mean_s <= 1.0 and m.liftoffs_after_settle_mean == 0


def test_stiffness_growing_in_contact_keeps_the_adaptive_loop_stable() -> None:
    """programs/stiff_contour.rrl with the stiffness rising from 1 to ~17 N/mm: the
    adaptive loop never loses contact; the fixed gain bounces."""
    over = {"workpiece.stiffness_gradient": 0.2}
    result = rrl.run_file("programs/stiff_contour.rrl", overrides=over)
    assert result.ok
    m = force_metrics(ftrack_rows(result, 9), 40.0)
    assert m.liftoffs == 0
    assert m.rms_after_1s < 3.0
    assert m.kf_final < 0.25 * designer_gain_mm_per_n(1.0)  # the gain came down as the work stiffened


# --- the example scripts' helpers ----------------------------------------------------


def test_output_dir_annotation_resolves(tmp_path: Path) -> None:
    """output_dir's return annotation names pathlib.Path (it once named an undefined Path,
    so typing.get_type_hints and the documentation tools failed on rrl.reproduce)."""
    import rrl.reproduce

    assert typing.get_type_hints(rrl.reproduce.output_dir)["return"] is Path
    assert rrl.reproduce.output_dir(["--out", str(tmp_path / "figs")]) == tmp_path / "figs"
    assert (tmp_path / "figs").is_dir()
