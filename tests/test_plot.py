"""The ``--plot`` figure (rrl.sim.plot): what it shows, checked on the figure's artists
(matplotlib, no pixels) against the run it draws."""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np
import pytest

import rrl
from rrl.errors import UsageError
from rrl.reproduce import BAND
from rrl.sim.plot import forces_figure, heights_in_workpiece, plot_forces, png_bytes, statement_spans

# A press as in rrl.reproduce, short: calibrate 10 mm above the work, push 50 N.
PRESS = """\
APPRO TO 1 FOR 0 -10 0
CALIBRATE FS
FSEL 0 1 0 0 2 3
FTRACK 0 50 0 0 0 0 UNTIL TIME 1.5
DEPART FOR 0 -10 0
"""
NO_FTRACK = """\
APPRO TO 1 FOR 0 -10 0
CALIBRATE FS
DEPART FOR 0 -20 0
"""
STIFFNESS = 4.0  # N/mm


@pytest.fixture(scope="module")
def press() -> rrl.RunResult:
    result = rrl.run(PRESS, overrides={"workpiece.stiffness": STIFFNESS})
    assert result.ok
    return result


@pytest.fixture(scope="module")
def press_figure(press):
    return forces_figure(press)


def _trace_time(result: rrl.RunResult, line: int) -> float:
    """Start time of source line ``line`` as the trace prints it (an independent record)."""
    for row in result.trace:
        m = re.match(r"\s*([0-9.]+) s\s+line\s+(\d+)\s", row)
        if m and int(m.group(2)) == line:
            return float(m.group(1))
    raise AssertionError(f"line {line} not in the trace")


def _by_gid(fig, gid: str):
    found = [a for a in fig.findobj() if a.get_gid() == gid]
    assert found, f"no artist {gid!r}"
    return found


def _panel(fig, ylabel: str):
    (ax,) = [a for a in fig.axes if a.get_ylabel() == ylabel]
    return ax


def test_statement_spans_match_the_trace(press) -> None:
    spans = statement_spans(press)
    assert [(s.keyword, s.line) for s in spans] == [("CALIBRATE", 2), ("FTRACK", 4)]
    calibrate, ftrack = spans
    assert calibrate.start_s == pytest.approx(_trace_time(press, 2), abs=1e-9)
    assert calibrate.end_s == pytest.approx(_trace_time(press, 3), abs=1e-9)  # FSEL takes no time
    assert ftrack.start_s == pytest.approx(_trace_time(press, 4), abs=1e-9)
    assert ftrack.end_s == pytest.approx(_trace_time(press, 5), abs=1e-9)
    assert ftrack.end_s - ftrack.start_s == pytest.approx(1.5, abs=0.011)


def test_markers_at_the_statement_times(press, press_figure) -> None:
    for keyword, line, next_line in (("calibrate", 2, 3), ("ftrack", 4, 5)):
        for edge, when in (("start", _trace_time(press, line)), ("end", _trace_time(press, next_line))):
            lines = _by_gid(press_figure, f"{keyword}-{edge}-line{line}")
            assert len(lines) == len(press_figure.axes)  # on every panel
            for artist in lines:
                assert np.allclose(artist.get_xdata(), when, atol=1e-9)


def test_desired_force_and_its_band(press, press_figure) -> None:
    (summary,) = press.ftracks
    (band,) = _by_gid(press_figure, "band-line4")
    assert band.get_y() == pytest.approx((1 - BAND) * 50.0)
    assert band.get_height() == pytest.approx(2 * BAND * 50.0)
    assert band.get_x() == pytest.approx(summary.start_s, abs=1e-9)
    assert band.get_x() + band.get_width() == pytest.approx(summary.end_s, abs=1e-9)
    assert band.axes is _panel(press_figure, "fy (N)")
    desired = _by_gid(press_figure, "desired-line4")
    # the force at 50 N, the two torques of FSEL 0 1 0 0 2 3 at 0 Nm: no band for them
    assert sorted(float(d.get_ydata()[0]) for d in desired) == [0.0, 0.0, 50.0]
    assert sorted(d.axes.get_ylabel() for d in desired) == ["fy (N)", "mx (Nm)", "mz (Nm)"]


def test_torque_axes_are_scaled_on_calibrated_samples(press, press_figure) -> None:
    log = press.log
    (calibrate, _) = statement_spans(press)
    before = log["t"] <= calibrate.end_s + 1e-9
    for name in ("mx", "mz"):
        ax = _panel(press_figure, f"{name} (Nm)")
        lo, hi = ax.get_ylim()
        calibrated = log[name][~before]
        assert lo <= calibrated.min() and hi >= calibrated.max()
        # not squeezed: the limits are those of the calibrated samples with a margin
        span = max(np.ptp(calibrated), 0.01)
        assert hi - lo <= 1.2 * span
        # the sensor's offset before CALIBRATE (cell: 0.05 / -0.08 Nm) is off that scale
        assert np.any((log[name][before] < lo) | (log[name][before] > hi))
    assert _by_gid(press_figure, "uncalibrated")


def test_height_axis_only_with_an_ftrack(press_figure) -> None:
    assert [ax.get_gid() for ax in press_figure.axes].count("height-over-surface") == 1
    result = rrl.run(NO_FTRACK)
    assert result.ok
    fig = forces_figure(result)
    assert "height-over-surface" not in [ax.get_gid() for ax in fig.axes]
    assert len(fig.axes) == len(result.cell.sensor.channels)


def test_height_over_surface_is_the_compression_of_the_contact(press) -> None:
    """Pressing 50 N on a flat 4 N/mm surface: the TCP is F / k = 12.5 mm below the
    surface under the face (the contact springs act along the workpiece normal)."""
    tcp, surface = heights_in_workpiece(press)
    log = press.log
    (summary,) = press.ftracks
    held = (log["line"] == 4) & (log["t"] > summary.end_s - 0.5)
    depth = surface[held] - tcp[held]
    expected = log["f_contact"][held] / STIFFNESS
    assert np.max(np.abs(depth - expected)) < 0.05  # mm
    assert np.mean(depth) == pytest.approx(50.0 / STIFFNESS, abs=0.3)
    clear = (log["contact"] == 0) & np.isfinite(surface)  # NaN: the face not over the part
    assert clear.sum() > 50
    assert np.all(tcp[clear] > surface[clear] - 1e-6)  # no contact: above the surface


def test_height_panel_shows_the_surface_and_the_tcp_on_it(press, press_figure) -> None:
    ax = next(a for a in press_figure.axes if a.get_gid() == "height-over-surface")
    (surface,) = _by_gid(press_figure, "surface-line4")
    (tcp,) = _by_gid(press_figure, "tcp-line4")
    assert surface.axes is ax and tcp.axes is ax
    # a flat work at h = 0: at the held force of 50 N the TCP stays 50 N / k below the
    # surface (the legend gives that shift), and the shifted curve lies on the surface
    assert np.allclose(surface.get_ydata(), 0.0, atol=1e-9)
    shift_mm = float(tcp.get_label().split()[1])
    assert shift_mm == pytest.approx(50.0 / STIFFNESS, abs=0.3)  # as the log's depth above
    # shown from settling on: the force stays within 5 % of 50 N, so the depth within 5 % of 50 N / k
    assert np.max(np.abs(tcp.get_ydata() - surface.get_ydata())) <= 0.05 * 50.0 / STIFFNESS
    lo, hi = ax.get_ylim()
    assert hi - lo < 3.0  # mm, not the approach's tens of mm


def test_png_is_deterministic_and_written_atomically(press, tmp_path: Path) -> None:
    first = png_bytes(forces_figure(press))
    assert png_bytes(forces_figure(press)) == first
    assert b"Software" not in first[:4096] and b"matplotlib" not in first[:4096]
    out = tmp_path / "run.png"
    plot_forces(press, out)
    assert out.read_bytes() == first
    assert [p.name for p in tmp_path.iterdir()] == ["run.png"]  # no temporary left


def test_unwritable_plot_is_a_usage_error(press, tmp_path: Path) -> None:
    target = tmp_path / "missing" / "run.png"
    with pytest.raises(UsageError, match="cannot write"):
        plot_forces(press, target)


def test_runs_without_calibrate_contact_or_rows_plot_without_warnings() -> None:
    """No CALIBRATE: every sample scales the axes, nothing is shaded. An FTRACK at home,
    the face off the workpiece: the height panel says so. An empty log: empty panels.
    None of them makes matplotlib warn (a warning would reach the user's terminal)."""
    programs = [
        "APPRO TO 1 FOR 0 -10 0\nFSEL 0 1 0 0 0 0\nFTRACK 0 30 0 0 0 0 UNTIL TIME 0.5\n",
        "FSEL 0 1 0 0 0 0\nFTRACK 0 30 0 0 0 0 UNTIL TIME 0.3\n",
        "SPEED = 50\n",
    ]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        figs = [forces_figure(rrl.run(p)) for p in programs]
        for fig in figs:
            png_bytes(fig)
    no_calibrate, off_work, empty = figs
    assert not [a for a in no_calibrate.findobj() if a.get_gid() == "uncalibrated"]
    log = rrl.run(programs[0]).log
    lo, hi = _panel(no_calibrate, "mx (Nm)").get_ylim()
    assert lo <= log["mx"].min() and hi >= log["mx"].max()
    height = next(a for a in off_work.axes if a.get_gid() == "height-over-surface")
    assert "not over the workpiece" in " ".join(t.get_text() for t in height.texts)
    assert "height-over-surface" not in [a.get_gid() for a in empty.axes]


def test_height_panel_of_an_ftrack_ended_by_a_fault_starts_at_the_first_contact() -> None:
    """The fixed gain on 16 N/mm bounces until E_FORCE_LIMIT: the settling rule may call
    the FTRACK settled a sample before the fault; the panel then shows it from contact."""
    result = rrl.run_file(
        "programs/press_adaptive.rrl", overrides={"force.adaptive": False, "workpiece.stiffness": 16.0}
    )
    assert [f.code for f in result.faults] == ["E_FORCE_LIMIT"]
    fig = forces_figure(result)
    (tcp,) = _by_gid(fig, "tcp-line10")
    log = result.log
    in_ftrack = log["line"] == 10
    first_contact = float(log["t"][np.argmax(in_ftrack & (log["contact"] > 0))])
    assert tcp.get_xdata()[0] == pytest.approx(first_contact, abs=1e-9)
    assert len(tcp.get_xdata()) > 10
    assert np.count_nonzero(in_ftrack & (log["contact"] > 0)) > 10


def test_the_height_panel_takes_each_rows_face_from_its_tool() -> None:
    """Tool 1 (the paper's disc, normal to tool y), then tool 2 of the cell: a 40 mm disc
    along tool z, turned 90 degrees about it, so that tool 1's face would lie across the
    part (every point at the TCP's workpiece x) where tool 2's spans x ± 40 mm, over the
    profile's bump (workpiece x 60 to 140 mm). Each row's surface is the mean of the
    profile under its own tool's face, worked out here point by point."""
    from rrl.robot.pose import rpy_to_matrix
    from rrl.sim.world import tool_face

    program = "APPRO TO 1 FOR 0 -20 0\nTCP 2 = 0 0 300 0 0 0\nAPPRO TO 2 FOR 0 0 -20\nDELAY 0.1\n"
    keys = {
        "tools.2.pose": [0, 0, 300, 0, 0, 0], "tools.2.approach": "z", "tools.2.face_radius": 40.0,
        "locations.2": [550, 0, 305, 180, 0, 90],  # workpiece x 100 mm
    }  # fmt: skip
    result = rrl.run(program, overrides=keys)
    assert result.ok, result.faults
    tools = result.log["tool"]
    assert set(tools) == {1.0, 2.0} and np.all(np.diff(tools) >= 0)  # tool 1, then tool 2
    _, surface = heights_in_workpiece(result)
    W = result.cell.workpiece.frame
    profile = result.cell.workpiece.profile
    for number in (1, 2):
        face = tool_face(result.cell.tools[number]).points_mm()
        for i in np.flatnonzero(tools == number)[::7]:
            angles = np.radians([result.log[a][i] for a in ("roll", "pitch", "yaw")])
            tcp = np.array([result.log[a][i] for a in ("x", "y", "z")])
            x_w = [float((tcp + rpy_to_matrix(*angles) @ p - W[:3, 3] * 1e3) @ W[:3, 0]) for p in face]
            over = [x for x in x_w if profile.x_min_mm <= x <= profile.x_max_mm]
            expected = np.mean([float(profile.height_mm(x)) for x in over]) if over else np.nan
            assert surface[i] == pytest.approx(expected, abs=1e-9, nan_ok=True)  # NaN: no point over the part
    # tool 2 over the bump: its face's mean is not the height at its TCP (1.0 mm there),
    # which tool 1's face across the part would give
    last = np.flatnonzero(tools == 2)[-1]
    assert abs(surface[last] - float(profile.height_mm(100.0))) > 0.2
