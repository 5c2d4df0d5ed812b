"""The teach session's live view (rrl repl --view): a viser server on a free localhost
port follows JOG, MOVE and RUN, and stops cleanly at EXIT. The browser part is skipped
with the reason where no Chromium or Playwright is installed."""

from __future__ import annotations

import io
import socket
import sys
import threading
import time
from collections.abc import Iterator

import numpy as np
import pytest

from rrl.cli import main
from rrl.repl.session import TeachSession
from rrl.robot.kinematics import Arm
from rrl.view import browser

viser = pytest.importorskip("viser", reason="the live view's optional dependency: pip install -e '.[view]'")

from rrl.view.live import SCREEN_RATE_HZ, LiveView, start_live_view  # noqa: E402  (after the skip)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def _new_threads(before: set[threading.Thread]) -> list[threading.Thread]:
    """Threads started since ``before`` that still run (not pytest-timeout's timer)."""
    return [
        t for t in threading.enumerate() if t not in before and t.is_alive() and not t.name.startswith("pytest_timeout")
    ]


def _port_is_free(port: int) -> bool:
    with socket.socket() as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
        return True


@pytest.fixture(scope="module")
def live() -> Iterator[tuple[TeachSession, LiveView]]:
    before = set(threading.enumerate())
    session = TeachSession()
    view = start_live_view(_free_port())
    session.on_tick = view.follow
    view.follow(session.controller)
    yield session, view
    view.close()
    assert _new_threads(before) == []


def _flange_shown(view: LiveView) -> np.ndarray:
    """Where the viewer has the sensor (a visual of link_6 at 0.10 m along its x, on the
    flange's y axis): read back from the viser scene."""
    return np.array(view.visualizer.frames["pinocchio/visual/link_6_1"].position, dtype=float)


def test_the_view_follows_jog_move_and_run(live: tuple[TeachSession, LiveView]) -> None:
    session, view = live
    assert view.address.startswith("http://127.0.0.1:")
    arm = Arm()
    for command in ("JOG J1 20", "MOVE TO 1", "JOG Z -30", "10 APPRO TO 1 FOR 0 -50 0", "RUN"):
        pictures = view.shown
        session.execute(command)
        if command.startswith("10 "):
            continue  # a program line: nothing moves
        assert view.wait_shown()
        assert view.shown > pictures, command
        q = np.array(session.controller.servos.q)
        assert view.last_shown is not None
        assert view.last_shown.q == pytest.approx(q, abs=1e-12)  # the pose the command ended in
        # the viewer placed the arm's shapes by Pinocchio's kinematics at that pose
        sensor = arm.flange(q)[:3, :3] @ np.array([0.0, 0.02, 0.0]) + arm.flange(q)[:3, 3]
        assert _flange_shown(view) == pytest.approx(sensor, abs=1e-5)
    assert view.error is None


def test_a_motion_is_shown_as_it_happens_in_real_time(live: tuple[TeachSession, LiveView]) -> None:
    """A motion is held to real time and drawn many times on its way, at most at the
    screen's rate."""
    session, view = live
    session.execute("MOVE TO 1")
    pictures = view.shown
    start = time.monotonic()
    session.execute("JOG J1 -40")  # 40 deg of J1: about half a second of robot time
    wall_s = time.monotonic() - start
    view.wait_shown()
    robot_s = session.controller.time_s
    assert robot_s > 0.3
    assert robot_s - 0.02 <= wall_s <= robot_s + 2.0
    drawn = view.shown - pictures
    assert 5 <= drawn <= wall_s * SCREEN_RATE_HZ + 2


@pytest.mark.skipif(browser.missing() is not None, reason=str(browser.missing()))
def test_the_printed_address_opens_in_a_browser(live: tuple[TeachSession, LiveView]) -> None:
    from playwright.sync_api import sync_playwright

    _session, view = live
    errors: list[str] = []
    with sync_playwright() as p:
        b = browser.launch(p)
        try:
            page = b.new_page()
            page.on("pageerror", lambda e: errors.append(str(e)))
            response = page.goto(view.address)
            assert response is not None and response.ok
            page.wait_for_selector("canvas", timeout=30_000)  # viser's client drew its scene
        finally:
            b.close()
    assert errors == []


def test_repl_view_prints_the_address_and_stops_at_exit(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    port = _free_port()
    before = set(threading.enumerate())
    monkeypatch.setattr(sys, "stdin", io.StringIO("JOG J1 5\nEXIT\n"))
    assert main(["repl", "--view", "--view-port", str(port)]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0].startswith(f"live view: http://127.0.0.1:{port} ")
    assert "rrl> EXIT" in out
    assert "viser" not in out  # the viewer's own banner is not in the session's transcript
    assert _new_threads(before) == []
    assert _port_is_free(port)


def test_without_viser_the_message_says_what_to_install(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setitem(sys.modules, "viser", None)  # import viser raises ImportError
    monkeypatch.setattr(sys, "stdin", io.StringIO("EXIT\n"))
    assert main(["repl", "--view"]) == 2
    err = capsys.readouterr().err
    assert "--view needs the optional package viser: pip install -e '.[view]'" in err
    assert "Traceback" not in err


def test_a_bad_port_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["repl", "--view", "--view-port", "70000"]) == 2
    assert "--view-port 70000: a port is 1 to 65535" in capsys.readouterr().err
