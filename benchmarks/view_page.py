"""Size of the replay page (rrl run --html) for the 15 s deburring run and a 120 s run,
and the screenshot of docs/view.md.

Prints, per run: robot time, log rows, animation frames, and the page's size in bytes
with its parts (the bundled three.js, the plot's PNG, the run's data); and how much
faster than real time the teach session runs a JOG without the live view. With
``--screenshot PNG`` it also opens the deburring page at t = 5 s in headless Chromium
(rrl.view.browser) and saves the window.

Run: python benchmarks/view_page.py [--screenshot docs/img/replay.png]   (about a minute)
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

from rrl.sim.run import RunResult, run_file, run_text
from rrl.view.page import plot_image, replay_data, replay_html

ROOT = Path(__file__).resolve().parents[1]
# A 120 s run: the deburring approach, then a press of 70 N held for 115 s.
LONG = (
    "MAXSP = 1000 40\nSPEED = 50.0\nTCP 1 = 0 350 0 0 0 0\nAPPRO TO 1 FOR 0 -10 0\nCALIBRATE FS\n"
    "FSEL 0 1 0 0 2 3\nFTRACK 0 70.0 0 0 0 0 UNTIL TIME 115\nDEPART FOR 0 -10 0\nHOME\n"
)


def report(name: str, result: RunResult) -> str:
    page = replay_html(result)
    data = replay_data(result)
    plot = plot_image(result)
    png = len(plot[0]) if plot is not None else 0
    size = len(page.encode("utf-8"))
    print(
        f"{name}: robot time {result.robot_time_s:.2f} s, {len(result.log['t'])} log rows, "
        f"{len(data['frames']['t'])} frames; page {size / 1e6:.2f} MB "
        f"(plot PNG {png / 1e6:.2f} MB, run data {len(json.dumps(data, separators=(',', ':'))) / 1e6:.2f} MB)"
    )
    return page


def jog_faster_than_real_time() -> None:
    """The teach session's JOG J1 -60 without a live view: robot time against wall time
    (docs/view.md, "Real time": why --view holds motions to real time)."""
    from rrl.repl.session import TeachSession

    session = TeachSession()
    session.execute("MOVE TO 1")
    start = time.perf_counter()
    session.execute("JOG J1 -60")
    wall_s = time.perf_counter() - start
    robot_s = session.controller.time_s
    print(f"JOG J1 -60: {robot_s:.2f} s of robot time in {wall_s:.3f} s ({robot_s / wall_s:.0f}x real time)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--screenshot", metavar="PNG", help="save the deburring page at t = 5 s as PNG")
    args = parser.parse_args()
    start = time.perf_counter()
    os.chdir(ROOT)  # the page names the program as given: programs/deburr.rrl
    deburr = report("programs/deburr.rrl", run_file("programs/deburr.rrl"))
    report("120 s press", run_text(LONG, name="press120.rrl"))
    jog_faster_than_real_time()
    print(f"({time.perf_counter() - start:.0f} s)")
    if args.screenshot:
        from playwright.sync_api import sync_playwright

        from rrl.view import browser

        with tempfile.TemporaryDirectory() as tmp, sync_playwright() as p:
            path = Path(tmp) / "deburr.html"
            path.write_text(deburr, encoding="utf-8")
            b = browser.launch(p)
            page = b.new_page(viewport={"width": 1400, "height": 800})
            page.goto(path.as_uri() + "#t=5")
            page.wait_for_function("window.rrlReplay && window.rrlReplay.ready", timeout=60_000)
            page.screenshot(path=args.screenshot)
            b.close()
        print(f"screenshot: {args.screenshot}")


if __name__ == "__main__":
    main()
