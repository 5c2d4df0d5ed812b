"""The replay page of a run (``rrl run P --html FILE``): one self-contained HTML file.

The page holds everything it shows, so it opens from a file with no network and no
server: three.js (package data ``rrl/view/three``, MIT licence, shipped beside it) as
base64 ``data:`` modules named in an import map, the run's data as one JSON block, the
Fig. 9 plot (:func:`rrl.sim.plot.forces_figure`, the figure of ``--plot``) as a PNG, and
the page's script (``replay.js``). docs/view.md says what the page shows and why.

What is kept of the run (docs/view.md, "Size"):

- every log row for the TCP path, its colour, the force arrow and the readout;
- robot frames (joint angles) every FRAME_INTERVAL_S of robot time, at most MAX_FRAMES
  (a longer run spaces them evenly), and always the last row: the page interpolates
  the joint angles linearly between frames.
"""

from __future__ import annotations

import base64
import json
import math
import re
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from rrl.files import atomic_write
from rrl.view.scene import (
    FORCE_ARROW_M_PER_N,
    FORCE_ARROW_MIN_N,
    FORCE_COLOUR_STOPS,
    NO_CONTACT_COLOUR,
    force_scale_top_n,
    robot_drawing,
    workpiece_mesh,
)

if TYPE_CHECKING:
    from rrl.sim.run import RunResult

#: Robot time between two animation frames (s): 25 frames per second of robot time,
#: smooth at the real-time speed; the log's 10 ms rows would be 4 times the data.
FRAME_INTERVAL_S = 0.04
#: Most frames a page holds; a run longer than MAX_FRAMES x FRAME_INTERVAL_S (240 s)
#: spaces them evenly over the run.
MAX_FRAMES = 6000
#: Decimals kept: joint angles 1e-6 rad (1 µm at 1 m), positions 0.001 mm, forces
#: 0.001 N and torques 1e-5 Nm (below the default sensor's resolution), time 1e-4 s (the
#: 0.4 ms tick).
_DECIMALS = {"q": 6, "mm": 3, "n": 3, "nm": 5, "t": 4}

_THREE = ("three.module.min.js", "OrbitControls.js")


def frame_rows(t: np.ndarray) -> np.ndarray:
    """Indices of the log rows that are animation frames: one every FRAME_INTERVAL_S
    (or the run's length / MAX_FRAMES when longer) counted in rows of the log's spacing,
    from the first row, and the last row."""
    n = len(t)
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    if n == 1:
        return np.zeros(1, dtype=np.int64)
    row_s = float(np.median(np.diff(t)))  # 10 ms, or 10 ms x 2^k in a long run
    interval = max(FRAME_INTERVAL_S, float(t[-1] - t[0]) / (MAX_FRAMES - 1))
    step = max(1, math.ceil(interval / row_s - 1e-9))
    rows = np.arange(0, n, step)
    if rows[-1] != n - 1:
        rows = np.r_[rows, n - 1]
    return rows


def _round(values: np.ndarray, decimals: int) -> list[Any]:
    out: list[Any] = np.round(np.asarray(values, dtype=float), decimals).tolist()
    return out


def _force_in_base(result: RunResult) -> np.ndarray:
    """Per row, the measured force (the tool on the work, tool frame) in the base frame (N)."""
    from rrl.robot.pose import rpy_to_matrix

    log = result.log
    if len(log["t"]) == 0:
        return np.zeros((0, 3))
    R = np.moveaxis(rpy_to_matrix(*np.radians([log["roll"], log["pitch"], log["yaw"]])), -1, 0)  # (n, 3, 3)
    f = np.stack([log["fx"], log["fy"], log["fz"]], axis=1)
    return np.einsum("nij,nj->ni", R, f)


def plot_image(result: RunResult) -> tuple[bytes, dict[str, float]] | None:
    """The Fig. 9 plot as PNG bytes and where its time axis lies on the image, as
    fractions of the image's width and height (``x0``, ``x1`` at ``t0``, ``t1``; ``top``,
    ``bottom`` of the panels, from the top): the page's cursor is drawn there. None
    for a run with no log rows."""
    if len(result.log["t"]) == 0:
        return None
    from rrl.sim.plot import forces_figure, png_bytes

    figure = forces_figure(result)
    axes = figure.get_axes()
    first, last = axes[0].get_position(), axes[-1].get_position()
    t0, t1 = axes[-1].get_xlim()
    where = {
        "t0": float(t0),
        "t1": float(t1),
        "x0": float(last.x0),
        "x1": float(last.x1),
        "top": 1.0 - float(first.y1),
        "bottom": 1.0 - float(last.y0),
    }
    return png_bytes(figure), where


def replay_data(result: RunResult) -> dict[str, Any]:
    """Everything the page shows of ``result``, as JSON-ready lists (SI units but mm for
    positions, which keep 0.001 mm)."""
    log = result.log
    t = log["t"]
    n = len(t)
    channels = list(dict.fromkeys(result.cell.sensor.channels))
    frames = frame_rows(t)
    q_rad = np.radians(np.stack([log[f"q{j}"] for j in range(1, 7)], axis=1)) if n else np.zeros((0, 6))
    if n == 0:  # nothing moved: the robot stands at the cell's home
        q_frames = [_round(np.radians(result.cell.home_deg), _DECIMALS["q"])]
        t_frames = [0.0]
    else:
        q_frames = [_round(q_rad[i], _DECIMALS["q"]) for i in frames]
        t_frames = _round(t[frames], _DECIMALS["t"])
    vertices, faces = workpiece_mesh(result.cell.workpiece)
    force = _force_in_base(result)
    drawing = robot_drawing()
    return {
        "program": result.source.name,
        "cell": result.cell.source,
        "robot_time_s": round(result.robot_time_s, 4),
        "faults": [f"{f.code}: {f.message}" for f in result.faults],
        "robot": {"joints": drawing.joints, "visuals": drawing.visuals, "flange": drawing.flange},
        "workpiece": {"vertices": _round(vertices, 6), "faces": faces.tolist()},
        "frames": {"t": t_frames, "q": q_frames},
        "rows": {
            "t": _round(t, _DECIMALS["t"]),
            "line": [int(v) for v in log["line"]],
            "tcp_mm": [_round(log[c], _DECIMALS["mm"]) for c in ("x", "y", "z")],
            "force_base_n": [_round(force[:, k], _DECIMALS["n"]) for k in range(3)],
            "f_contact": _round(log["f_contact"], _DECIMALS["n"]),
            "contact": [int(v > 0) for v in log["contact"]],
            "channels": {c: _round(log[c], _DECIMALS["n"] if c.startswith("f") else _DECIMALS["nm"]) for c in channels},
        },
        "scale": {
            "force_top_n": force_scale_top_n(log["f_contact"]),
            "stops": [list(s) for s in FORCE_COLOUR_STOPS],
            "no_contact": list(NO_CONTACT_COLOUR),
            "arrow_m_per_n": FORCE_ARROW_M_PER_N,
            "arrow_min_n": FORCE_ARROW_MIN_N,
        },
    }


def _package_text(name: str) -> str:
    return (resources.files("rrl.view") / name).read_text(encoding="utf-8")


def _data_module(name: str) -> str:
    source = (resources.files("rrl.view") / "three" / name).read_bytes()
    return "data:text/javascript;base64," + base64.b64encode(source).decode("ascii")


def _script_json(value: Any) -> str:
    """JSON that can stand inside a <script> element ("</script>" in a program's name
    must not end it)."""
    text = json.dumps(value, separators=(",", ":"), ensure_ascii=True, allow_nan=False)
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def replay_html(result: RunResult) -> str:
    """The replay page of ``result`` as one HTML text (deterministic: the same run gives
    the same page)."""
    import html

    data = replay_data(result)
    plot = plot_image(result)
    if plot is not None:
        png, where = plot
        data["plot"] = where
        plot_src = "data:image/png;base64," + base64.b64encode(png).decode("ascii")
    else:
        data["plot"] = None
        plot_src = ""
    imports = {
        "imports": {
            "three": _data_module(_THREE[0]),
            "three/addons/controls/OrbitControls.js": _data_module(_THREE[1]),
        }
    }
    page = _package_text("replay.html")
    replacements = {
        "@TITLE@": html.escape(f"{result.source.name}: rrl replay"),
        "@IMPORTMAP@": _script_json(imports),
        "@DATA@": _script_json(data),
        "@PLOT_SRC@": plot_src,
        "@SCRIPT@": _package_text("replay.js"),
        "@LICENSE@": (resources.files("rrl.view") / "three" / "LICENSE.three.txt").read_text(encoding="utf-8").strip(),
    }
    # one pass over the template: a program's name that spells "@DATA@" stays a name
    return re.sub(r"@[A-Z_]+@", lambda m: replacements[m.group(0)], page)


def write_replay_page(result: RunResult, path: str | Path) -> None:
    """The replay page of ``result`` to ``path``, atomically (UsageError if not writable)."""
    atomic_write(path, replay_html(result))
