"""The replay page's data against the run it shows (no browser: tests/test_view_browser.py
opens the page), and the --html option's checks."""

from __future__ import annotations

import itertools
import json
import re
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from rrl.cli import main
from rrl.sim.run import RunResult, run_text
from rrl.view.page import FRAME_INTERVAL_S, MAX_FRAMES, frame_rows, replay_data, replay_html
from rrl.view.scene import (
    FORCE_COLOUR_STOPS,
    NO_CONTACT_COLOUR,
    WORKPIECE_MESH_SAMPLES,
    force_colour,
    force_scale_top_n,
    workpiece_mesh,
)

ROOT = Path(__file__).resolve().parents[1]

# A press that slides: contact forces from 0 to about 40 N, joints moving all the time.
SLIDE = (
    "MAXSP = 500 30\nSPEED = 40\nTCP 1 = 0 350 0 0 0 0\nAPPRO TO 1 FOR 0 -10 0\nCALIBRATE FS\n"
    "FSEL 0 1 0 0 0 0\nFTRACK 20 40 0 0 0 0 UNTIL TIME 1.5\nDEPART FOR 0 -20 0\n"
)


@pytest.fixture(scope="module")
def slide() -> RunResult:
    result = run_text(SLIDE, name="slide.rrl")
    assert result.ok
    return result


def test_frames_every_40_ms_and_the_last_row() -> None:
    t = np.round(np.arange(1, 1546) * 0.01, 10)  # a 15.45 s run at 10 ms
    rows = frame_rows(t)
    assert rows[0] == 0 and rows[-1] == len(t) - 1
    assert np.allclose(np.diff(t[rows[:-1]]), FRAME_INTERVAL_S)
    assert np.diff(t[rows])[-1] <= FRAME_INTERVAL_S + 1e-9


@pytest.mark.parametrize("duration_s, row_s", [(120.0, 0.01), (600.0, 0.01), (655.36, 0.02)])
def test_a_long_run_keeps_at_most_max_frames(duration_s: float, row_s: float) -> None:
    t = np.arange(1, round(duration_s / row_s) + 1) * row_s
    rows = frame_rows(t)
    assert len(rows) <= MAX_FRAMES
    gaps = np.diff(t[rows])
    assert gaps.max() <= max(FRAME_INTERVAL_S, duration_s / (MAX_FRAMES - 1)) + row_s + 1e-9
    assert rows[-1] == len(t) - 1


def test_page_data_follow_the_log(slide: RunResult) -> None:
    data = replay_data(slide)
    log = slide.log
    rows, frames = data["rows"], data["frames"]
    assert len(rows["t"]) == len(log["t"])  # every log row is kept for the path and the plot
    picked = frame_rows(log["t"])
    assert frames["t"] == pytest.approx(log["t"][picked], abs=5e-5)
    q_log = np.radians(np.stack([log[f"q{j}"] for j in range(1, 7)], axis=1))[picked]
    assert np.abs(np.array(frames["q"]) - q_log).max() <= 5e-7  # 6 decimals of a radian
    for k, c in enumerate("xyz"):
        assert np.abs(np.array(rows["tcp_mm"][k]) - log[c]).max() <= 5e-4
    assert rows["f_contact"] == pytest.approx(log["f_contact"], abs=5e-4)
    # The arrow is the measured force turned into the base frame: its length is kept, and
    # pressing down along the tool's +y it points down.
    f_base = np.array(rows["force_base_n"]).T
    f_tool = np.stack([log["fx"], log["fy"], log["fz"]], axis=1)
    assert np.linalg.norm(f_base, axis=1) == pytest.approx(np.linalg.norm(f_tool, axis=1), abs=2e-3)
    pressing = log["fy"] > 30
    assert pressing.sum() > 50
    assert np.all(f_base[pressing, 2] < -0.99 * log["fy"][pressing])


def test_the_joints_move_and_the_frames_show_it(slide: RunResult) -> None:
    q = np.array(replay_data(slide)["frames"]["q"])
    assert np.ptp(q, axis=0).max() > 0.05  # rad: the APPRO and the slide turn the joints


def test_colour_scale() -> None:
    top = force_scale_top_n(np.array([0.0, 41.3]))
    assert top == 50.0
    assert force_scale_top_n(np.array([0.0])) == 10.0
    assert force_colour(0.0, True, top) == FORCE_COLOUR_STOPS[0]
    assert force_colour(top, True, top) == FORCE_COLOUR_STOPS[-1]
    assert force_colour(2 * top, True, top) == FORCE_COLOUR_STOPS[-1]
    assert force_colour(30.0, False, top) == NO_CONTACT_COLOUR
    mid = force_colour(top / 8, True, top)  # halfway between the first two stops
    assert mid == pytest.approx(tuple(0.5 * (a + b) for a, b in zip(*FORCE_COLOUR_STOPS[:2], strict=True)))
    # viridis gets brighter with the force: more force, a lighter line
    brightness = [sum(force_colour(f, True, top)) for f in np.linspace(0, top, 21)]
    assert all(b2 > b1 for b1, b2 in itertools.pairwise(brightness))


def test_workpiece_mesh_is_the_cells_surface(slide: RunResult) -> None:
    params = slide.cell.workpiece
    vertices, faces = workpiece_mesh(params)
    W = params.frame
    local_mm = (vertices - W[:3, 3]) @ W[:3, :3] * 1e3
    top = np.isclose(local_mm[:, 2], params.profile.height_mm(local_mm[:, 0]), atol=1e-6)
    assert top.sum() == len(vertices) // 2  # the top two rows lie on h(x)
    assert np.abs(local_mm[:, 1]).max() == pytest.approx(params.width_mm / 2)
    # closed: every edge is shared by exactly two triangles
    edges = Counter(tuple(sorted((int(f[i]), int(f[(i + 1) % 3])))) for f in faces for i in range(3))
    assert set(edges.values()) == {2}


def test_a_mesh_workpiece_is_drawn_as_its_top_surface() -> None:
    """A cell's workpiece.mesh: the page draws the surface the contact reads (its height
    table), not the built-in profile the mesh replaced."""
    from rrl.cell import load_cell

    tilted = ROOT / "examples" / "parts" / "tilted_plate.stl"
    params = load_cell(overrides={"workpiece.mesh": str(tilted)}).workpiece
    assert params.mesh is not None
    vertices, faces = workpiece_mesh(params)
    W = params.frame
    local_mm = (vertices - W[:3, 3]) @ W[:3, :3] * 1e3
    used = np.unique(faces)
    heights = params.mesh.height_mm(local_mm[used, 0], local_mm[used, 1])
    inside = np.isfinite(heights)  # the interpolation needs a sample beyond: not on the far edges
    assert inside.mean() > 0.9
    np.testing.assert_allclose(local_mm[used, 2][inside], heights[inside], atol=1e-6)  # the contact's surface
    assert local_mm[used, 2].max() - local_mm[used, 2].min() > 1.0  # the tilt shows, not a flat profile
    assert local_mm[used, 0].min() == pytest.approx(params.mesh.x_min_mm, abs=params.mesh.step_mm)
    assert 0 < len(faces) <= 2 * WORKPIECE_MESH_SAMPLES**2


def _page_data(page: str) -> dict:
    match = re.search(r'<script id="rrl-data" type="application/json">(.*?)</script>', page, re.S)
    assert match is not None
    data: dict = json.loads(match.group(1))
    return data


def test_page_is_self_contained_and_deterministic(slide: RunResult) -> None:
    page = replay_html(slide)
    # the same run, the same data (the plot's PNG is deterministic: tests/test_plot.py)
    assert json.dumps(replay_data(slide)) == json.dumps(replay_data(slide))
    assert not re.search(r"""(src|href)=["']?(https?:|//)""", page)
    assert "https://" not in page.split("<script id=")[0].split("</style>")[1]  # no URL in the import map
    assert page.count("data:text/javascript;base64,") == 2
    assert "Permission is hereby granted" in page  # three.js' MIT licence travels with it
    assert _page_data(page)["rows"]["t"][-1] == pytest.approx(slide.log["t"][-1])
    assert len(page.encode()) < 2_000_000


def test_a_program_name_cannot_break_the_page() -> None:
    name = "</script><script>alert(1)</script>@DATA@.rrl"
    page = replay_html(run_text("MOVE TO 1\n", name=name))
    assert page.count("</script>") == 3  # the import map, the data, the script
    data = _page_data(page)
    assert data["program"] == name
    assert data["frames"]["q"]  # a MOVE: frames


def test_a_run_without_motion_shows_the_robot_at_home() -> None:
    result = run_text("SPEED = 20\n", name="still.rrl")
    data = replay_data(result)
    assert data["frames"]["t"] == [0.0]
    assert data["frames"]["q"] == [pytest.approx(np.radians(result.cell.home_deg).tolist())]
    assert "<html" in replay_html(result)


# ---------------------------------------------------------------- rrl run --html


def _program(tmp_path: Path) -> Path:
    path = tmp_path / "move.rrl"
    path.write_text("MOVE TO 1\n", encoding="utf-8")
    return path


def test_run_writes_the_page(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    page = tmp_path / "out.html"
    assert main(["run", str(_program(tmp_path)), "--html", str(page), "--quiet"]) == 0
    assert capsys.readouterr().out.startswith("robot time ")
    assert _page_data(page.read_text(encoding="utf-8"))["program"].endswith("move.rrl")
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no temporary left


@pytest.mark.parametrize(
    "name, message",
    [
        ("out.png", "cannot write a replay page as .png; give a name ending in .html"),
        ("out", "no extension to tell the replay page's format; give a name ending in .html"),
        ("", "--html needs a file name, e.g. --html out.html"),
        ("nodir/out.html", "no such directory 'nodir'"),
        ("move.rrl", "writing the replay page would destroy it"),
        (".", "is a directory; give a file name for the replay page"),
    ],
)
def test_bad_targets_are_refused_before_the_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], name: str, message: str
) -> None:
    monkeypatch.chdir(tmp_path)
    program = _program(tmp_path)
    assert main(["run", program.name, "--html", name]) == 2
    captured = capsys.readouterr()
    assert message in captured.err
    assert "Traceback" not in captured.err
    assert "robot time" not in captured.out  # refused before the run
    assert sorted(p.name for p in tmp_path.iterdir()) == ["move.rrl"]


def test_html_and_plot_cannot_name_one_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out.html"
    code = main(["run", str(_program(tmp_path)), "--html", str(out), "--log", str(out)])
    assert code == 2
    assert "name the same file" in capsys.readouterr().err


def test_html_to_dev_null_is_accepted(tmp_path: Path) -> None:
    assert main(["run", str(_program(tmp_path)), "--html", "/dev/null", "--quiet"]) == 0


def test_a_run_that_faults_still_gets_its_page(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The page is written after a fault, as the log and plot are: it shows what led to it."""
    page = tmp_path / "fault.html"
    program = ROOT / "programs" / "faults" / "force_limit.rrl"
    assert main(["run", str(program), "--html", str(page), "--quiet"]) == 2
    assert "E_FORCE_LIMIT" in capsys.readouterr().err
    data = _page_data(page.read_text(encoding="utf-8"))
    assert [f.split(":")[0] for f in data["faults"]] == ["E_FORCE_LIMIT"]
    # the force rising to the limit is in the page (the row of the fault itself is not logged)
    assert max(data["rows"]["f_contact"]) > 0.95 * 250
