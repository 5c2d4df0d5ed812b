"""The replay page in a real browser (headless Chromium through Playwright): it loads
from a file with no error and no request, draws, opens at FILE#t=SECONDS, moves with the
slider and the clock, and shows the run's joint angles, path colours and plot cursor.
Skipped with the reason where no Chromium or no Playwright is installed."""

from __future__ import annotations

import itertools
import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rrl.robot.kinematics import Arm
from rrl.sim.run import RunResult, run_text
from rrl.view import browser
from rrl.view.page import frame_rows, write_replay_page
from rrl.view.scene import force_colour, force_scale_top_n

pytestmark = pytest.mark.skipif(browser.missing() is not None, reason=str(browser.missing()))

SLIDE = (
    "MAXSP = 500 30\nSPEED = 40\nTCP 1 = 0 350 0 0 0 0\nAPPRO TO 1 FOR 0 -10 0\nCALIBRATE FS\n"
    "FSEL 0 1 0 0 0 0\nFTRACK 20 40 0 0 0 0 UNTIL TIME 1.5\nDEPART FOR 0 -20 0\n"
)
VIEWPORT = {"width": 1200, "height": 700}


def _page_data(path: Path) -> dict[str, Any]:
    text = path.read_text(encoding="utf-8")
    start = text.index('<script id="rrl-data" type="application/json">') + len(
        '<script id="rrl-data" type="application/json">'
    )
    data: dict[str, Any] = json.loads(text[start : text.index("</script>", start)])
    return data


@pytest.fixture(scope="module")
def run_and_page(tmp_path_factory: pytest.TempPathFactory) -> tuple[RunResult, Path]:
    result = run_text(SLIDE, name="slide.rrl")
    path = tmp_path_factory.mktemp("page") / "slide.html"
    write_replay_page(result, path)
    return result, path


@pytest.fixture(scope="module")
def chromium() -> Iterator[Any]:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = browser.launch(p)
        yield b
        b.close()


class Opened:
    """A page opened in the browser, with every console message, page error and request."""

    def __init__(self, chromium: Any, url: str) -> None:
        self.page = chromium.new_page(viewport=VIEWPORT)
        self.messages: list[tuple[str, str]] = []
        self.requests: list[str] = []
        self.page.on("console", lambda m: self.messages.append((m.type, m.text)))
        self.page.on("pageerror", lambda e: self.messages.append(("pageerror", str(e))))
        self.page.on("request", lambda r: self.requests.append(r.url))
        self.page.goto(url)
        self.page.wait_for_function("window.rrlReplay && window.rrlReplay.ready", timeout=30_000)
        # what it showed when it opened, before a test moved it
        self.opened_at_s: float = self.js("rrlReplay.time()")
        self.opened_q = np.array(self.js("rrlReplay.jointAngles()"))
        self.opened_png = self.canvas_png()

    def js(self, expression: str, arg: Any = None) -> Any:
        return self.page.evaluate(expression, arg)

    def canvas_png(self) -> bytes:
        png: bytes = self.page.locator("#scene").screenshot()
        return png


@pytest.fixture(scope="module")
def opened(chromium: Any, run_and_page: tuple[RunResult, Path]) -> Iterator[Opened]:
    page = Opened(chromium, run_and_page[1].as_uri() + "#t=0")
    yield page
    page.page.close()


def test_loads_from_a_file_without_errors_or_requests(opened: Opened, run_and_page: tuple[RunResult, Path]) -> None:
    errors = [m for m in opened.messages if m[0] in ("error", "pageerror")]
    assert errors == []
    leaving = [u for u in opened.requests if not u.startswith(("data:", "blob:")) and u != run_and_page[1].as_uri()]
    assert leaving == []
    assert opened.js("rrlReplay.webgl") is True


def test_the_canvas_is_drawn(opened: Opened) -> None:
    colours = opened.js(
        """() => {
        const gl = document.querySelector('#scene');
        const c = document.createElement('canvas');
        c.width = gl.width; c.height = gl.height;
        const g = c.getContext('2d');
        g.drawImage(gl, 0, 0);
        const px = g.getImageData(0, 0, c.width, c.height).data;
        const seen = new Set();
        for (let i = 0; i < px.length; i += 4 * 97) seen.add((px[i] << 16) | (px[i + 1] << 8) | px[i + 2]);
        return seen.size;
    }"""
    )
    assert colours > 50  # the background, the arm's shading, the grid, the workpiece


def test_start_and_end_show_different_poses(
    chromium: Any, opened: Opened, run_and_page: tuple[RunResult, Path]
) -> None:
    result, path = run_and_page
    end = result.robot_time_s
    end_page = Opened(chromium, path.as_uri() + f"#t={end:.3f}")
    try:
        assert opened.opened_at_s == 0  # opened with #t=0
        assert end_page.opened_at_s == pytest.approx(end, abs=1e-6)
        log = result.log
        q_log = np.radians(np.stack([log[f"q{j}"] for j in range(1, 7)], axis=1))
        assert opened.opened_q == pytest.approx(q_log[0], abs=1e-6)  # before the first row: its pose
        assert end_page.opened_q == pytest.approx(q_log[-1], abs=1e-6)
        assert np.abs(end_page.opened_q - opened.opened_q).max() > 0.05
        assert opened.opened_png != end_page.opened_png
    finally:
        end_page.page.close()


def test_the_slider_moves_the_robot_and_the_address(opened: Opened) -> None:
    opened.js("rrlReplay.setTime(0)")
    q_before = np.array(opened.js("rrlReplay.jointAngles()"))
    box = opened.page.locator("#slider").bounding_box()
    assert box is not None
    opened.page.mouse.click(box["x"] + 0.6 * box["width"], box["y"] + box["height"] / 2)
    t = opened.js("rrlReplay.time()")
    duration = opened.js("rrlReplay.duration")
    assert 0.45 * duration < t < 0.75 * duration
    assert np.abs(np.array(opened.js("rrlReplay.jointAngles()")) - q_before).max() > 0.01
    assert opened.js("location.hash") == f"#t={t:.2f}"  # paused: the address names the moment


def test_play_advances_the_time(opened: Opened) -> None:
    opened.js("rrlReplay.setTime(0.5)")
    opened.page.click("#play")
    opened.page.wait_for_function("rrlReplay.time() > 0.7", timeout=10_000)
    # pause with the button, unless a slow machine let it play to the end (it stops there)
    opened.js("() => { if (rrlReplay.playing()) document.getElementById('play').click(); }")
    assert opened.js("rrlReplay.playing()") is False
    t = opened.js("rrlReplay.time()")
    assert opened.js("location.hash") == f"#t={t:.2f}"


def test_joint_angles_follow_the_log_within_the_decimation_rule(
    opened: Opened, run_and_page: tuple[RunResult, Path]
) -> None:
    """At a frame's row the page shows the log's joint angles; between two frames it
    interpolates, so it stays within the joints' change over that frame interval."""
    result = run_and_page[0]
    log = result.log
    t = log["t"]
    q_log = np.radians(np.stack([log[f"q{j}"] for j in range(1, 7)], axis=1))
    frames = frame_rows(t)
    shown = np.array(opened.js("(ts) => ts.map((t) => rrlReplay.jointAnglesAt(t))", t.tolist()))
    assert np.abs(shown[frames] - q_log[frames]).max() <= 1e-6
    for a, b in itertools.pairwise(frames):
        span = q_log[a : b + 1]
        bound = span.max(axis=0) - span.min(axis=0) + 1e-6
        assert np.all(np.abs(shown[a : b + 1] - q_log[a : b + 1]) <= bound)


def test_the_drawn_arm_is_the_controllers(opened: Opened) -> None:
    """The page's kinematic tree puts the flange where Pinocchio does (rrl.robot)."""
    arm = Arm()
    for t in (0.0, 1.3, 2.9):
        opened.js(f"rrlReplay.setTime({t})")
        q = np.array(opened.js("rrlReplay.jointAngles()"))
        assert opened.js("rrlReplay.flangePosition()") == pytest.approx(arm.flange(q)[:3, 3], abs=1e-6)


def test_path_colours_follow_the_force(opened: Opened, run_and_page: tuple[RunResult, Path]) -> None:
    log = run_and_page[0].log
    top = force_scale_top_n(log["f_contact"])
    rows = np.linspace(0, len(log["t"]) - 1, 40).astype(int)
    colours = opened.js("(rows) => rows.map((i) => rrlReplay.pathColour(i))", rows.tolist())
    for i, colour in zip(rows, colours, strict=True):
        f = float(np.round(log["f_contact"][i], 3))
        assert colour == pytest.approx(force_colour(f, bool(log["contact"][i] > 0), top), abs=1e-9)
    assert len({tuple(c) for c in colours}) > 5


def test_the_plot_cursor_follows_the_time(opened: Opened, run_and_page: tuple[RunResult, Path]) -> None:
    """The cursor stands where the plot's time axis has the page's time (the axis as
    rrl.view.page.plot_image measured it on the figure)."""
    where = _page_data(run_and_page[1])["plot"]
    assert 0 < where["x0"] < where["x1"] < 1 and where["t0"] < 0 < where["t1"]
    image = opened.page.locator("#plot").bounding_box()
    assert image is not None
    for t in (0.0, 1.0, 2.5):
        opened.js(f"rrlReplay.setTime({t})")
        expected = where["x0"] + (t - where["t0"]) / (where["t1"] - where["t0"]) * (where["x1"] - where["x0"])
        assert opened.js("rrlReplay.cursorFraction()") == pytest.approx(expected, abs=1e-9)
        cursor = opened.page.locator("#cursor").bounding_box()
        assert cursor is not None
        assert cursor["x"] - image["x"] == pytest.approx(expected * image["width"], abs=1.5)
