"""The teach session's live view (``rrl repl --view``): Pinocchio's ViserVisualizer,
served by viser on localhost, follows the session's robot as JOG, MOVE and RUN move it.

The session calls :meth:`LiveView.follow` after every 10 ms step of a motion (its
``on_tick`` hook, passed on to ``Controller.watch``). ``follow`` copies the joint
angles, the TCP and the measured force (the simulation never waits for the browser),
and holds the motion to real time: the simulator runs a motion many times faster
than the robot would, which a viewer would show as a jump to its end. A thread of the
view sends the latest copy to the viewer at the screen's rate, SCREEN_RATE_HZ; the pose
a command ends in is always shown.

The scene: the arm (the URDF's visual geometry), the cell's workpiece (redrawn when the
session's cell changes), the measured force as an arrow at the TCP (the tool on the
work, rrl.view.scene's scale), a grid of 0.1 m squares on the floor.

viser is an optional dependency (``pip install -e '.[view]'``); without it
:func:`start_live_view` raises a UsageError that says how to install it.
"""

from __future__ import annotations

import contextlib
import io
import math
import threading
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from rrl.errors import UsageError
from rrl.view.scene import FORCE_ARROW_M_PER_N, FORCE_ARROW_MIN_N, workpiece_mesh

if TYPE_CHECKING:
    from rrl.cell import Cell
    from rrl.sim.controller import Controller

#: Pictures per second sent to the browser (a screen's rate is 30 to 60 Hz; the motion's
#: 10 ms steps would be 100).
SCREEN_RATE_HZ = 30.0
#: Where the view is served: this machine only (the view has no access control).
HOST = "127.0.0.1"
DEFAULT_PORT = 8080  # viser's own default
INSTALL_HINT = "pip install -e '.[view]'  (or: pip install viser)"

#: A pause this long between two ticks is the start of another command (s of wall time;
#: within a motion followed in real time the ticks come every 10 ms).
_NEW_COMMAND_GAP_S = 0.1

_WORKPIECE_RGB = (140, 154, 168)
_ARROW_RGB = (214, 39, 40)


@dataclass(frozen=True)
class Snapshot:
    """What the view shows of the robot at one moment."""

    q: np.ndarray  # joint angles (rad)
    tcp: np.ndarray  # TCP position, base frame (m)
    force_base_n: np.ndarray  # measured force (the tool on the work), base frame (N)
    cell: Cell


def snapshot(c: Controller) -> Snapshot:
    """The robot's state as the view draws it: the servos' joint angles, the TCP, and
    the sensor's force channels turned from the tool frame into the base frame."""
    wrench = c.sensor.wrench_from_channels(c.channels.tolist())
    R = c.T_act[:3, :3]
    return Snapshot(np.array(c.servos.q, dtype=float), c.T_act[:3, 3].copy(), R @ wrench[:3], c.cell)


class LiveView:
    """A viser server on ``HOST:port`` showing one robot; see the module docstring.
    ``shown`` counts the pictures sent and ``last_shown`` is the last snapshot drawn
    (for tests and the session's exit note)."""

    def __init__(self, port: int = DEFAULT_PORT, *, real_time: bool = True) -> None:
        import pinocchio as pin
        import viser
        from pinocchio.visualize import ViserVisualizer

        from rrl.robot.kinematics import _default_urdf

        urdf = str(_default_urdf())
        model, collision, visual = pin.buildModelsFromUrdf(urdf)
        with contextlib.redirect_stdout(io.StringIO()):  # viser's banner: the session prints the address
            self.server = viser.ViserServer(host=HOST, port=port, verbose=False)
        self.server.scene.set_up_direction("+z")
        self.server.scene.add_grid("floor", width=2.0, height=2.0, cell_size=0.1, section_size=0.5)
        self.visualizer: Any = ViserVisualizer(model, collision, visual)
        self.visualizer.initViewer(viewer=self.server, loadModel=True)
        self.real_time = real_time
        self._last_robot_s = 0.0
        self._last_wall_s = -math.inf
        self._wall_at_zero_s = 0.0
        self.shown = 0
        self.last_shown: Snapshot | None = None
        self.error: str | None = None
        self._cell: Cell | None = None
        self._latest: Snapshot | None = None
        self._lock = threading.Lock()
        self._changed = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._send_loop, name="rrl-live-view", daemon=True)
        self._thread.start()

    @property
    def address(self) -> str:
        return f"http://{HOST}:{self.server.get_port()}"

    def follow(self, c: Controller) -> None:
        """The controller's present state, to be shown at the next picture (cheap: the
        session calls it every 10 ms of a motion). With ``real_time``, waits until the
        wall clock has caught up with the command's robot time."""
        state = snapshot(c)
        with self._lock:
            self._latest = state
        self._changed.set()
        now = time.monotonic()
        robot_s = c.time_s
        # A new command: the robot clock went back to 0 (Controller.new_command), or the
        # ticks paused (the user typed); its robot time counts from now.
        if robot_s < self._last_robot_s or now - self._last_wall_s > _NEW_COMMAND_GAP_S:
            self._wall_at_zero_s = now - robot_s
        self._last_robot_s = robot_s
        if self.real_time:
            ahead = self._wall_at_zero_s + robot_s - now
            if ahead > 0.0:
                time.sleep(ahead)
        self._last_wall_s = time.monotonic()

    def wait_shown(self, timeout_s: float = 5.0) -> bool:
        """Wait until the latest state followed has been drawn; False on timeout."""
        deadline = threading.Event()
        for _ in range(int(timeout_s * SCREEN_RATE_HZ * 2) + 1):
            with self._lock:
                if self._latest is None or self._latest is self.last_shown:
                    return True
            deadline.wait(0.5 / SCREEN_RATE_HZ)
        return False

    def _send_loop(self) -> None:
        period = 1.0 / SCREEN_RATE_HZ
        while not self._stop.is_set():
            if not self._changed.wait(timeout=0.2):
                continue
            self._changed.clear()
            with self._lock:
                state = self._latest
            if state is None:
                continue
            try:
                self._draw(state)
            except Exception as exc:  # a viewer failure must not stop the session's robot
                self.error = f"the live view stopped: {exc}"
                return
            self._stop.wait(period)  # at most SCREEN_RATE_HZ pictures a second

    def _draw(self, state: Snapshot) -> None:
        scene = self.server.scene
        with self.server.atomic():
            if state.cell is not self._cell:
                vertices, faces = workpiece_mesh(state.cell.workpiece)
                scene.add_mesh_simple("workpiece", vertices, faces, color=_WORKPIECE_RGB, side="double")
                self._cell = state.cell
            self.visualizer.display(state.q)
            magnitude = float(np.linalg.norm(state.force_base_n))
            if magnitude >= FORCE_ARROW_MIN_N:
                tip = state.tcp + state.force_base_n * FORCE_ARROW_M_PER_N
                points = np.array([[state.tcp, tip]], dtype=np.float32)
                scene.add_arrows("force", points, _ARROW_RGB, shaft_radius=0.003, head_radius=0.008, head_length=0.02)
            else:
                scene.add_arrows("force", np.zeros((1, 2, 3), dtype=np.float32), _ARROW_RGB, visible=False)
        with self._lock:
            self.last_shown = state
            self.shown += 1

    def close(self) -> None:
        """Stop the drawing thread and the server; the port is free again."""
        self._stop.set()
        self._changed.set()
        self._thread.join(timeout=5.0)
        with contextlib.redirect_stdout(io.StringIO()):  # "(viser) Server stopped"
            self.server.stop()


def start_live_view(port: int = DEFAULT_PORT, *, real_time: bool = True) -> LiveView:
    """A live view on ``port`` (the next free port if that one is taken: the address
    says which); UsageError when viser is not installed or no port can be opened."""
    try:
        import viser  # noqa: F401
    except ImportError:
        raise UsageError(f"--view needs the optional package viser: {INSTALL_HINT}") from None
    try:
        return LiveView(port, real_time=real_time)
    except OSError as exc:
        raise UsageError(f"--view: cannot serve the live view on {HOST}:{port}: {exc.strerror or exc}") from None
