"""The controller's 10 ms log: raw rows in bounded memory, columns in the user's units.

The main CPU appends one row of raw state per sample (:meth:`LogStore.append`, cheap in
the 10 ms loop); :func:`log_arrays` converts all rows at once into the LOG_COLUMNS of
``rrl run --log`` (docs/controller.md, "Output").
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from rrl.robot.pose import MM, matrix_to_rpy_many
from rrl.sim.clock import TICK_S

LOG_COLUMNS: tuple[str, ...] = (
    "t", "line", "tool",
    "x", "y", "z", "roll", "pitch", "yaw",
    "q1", "q2", "q3", "q4", "q5", "q6",
    "fx", "fy", "fz", "mx", "my", "mz",
    "f_contact", "contact",
    "kf_x", "kf_y", "kf_z", "kf_roll", "kf_pitch", "kf_yaw",
)  # fmt: skip


# Gains are logged in the user's units: mm/N for translations, deg/Nm for rotations.
_GAIN_TO_USER = np.array([1e3, 1e3, 1e3, math.degrees(1.0), math.degrees(1.0), math.degrees(1.0)])


class LogStore:
    """The 10 ms log in bounded memory (docs/controller.md, "Output").

    Every main-CPU sample is kept, as a tuple of references (cheap in the 10 ms loop),
    until ``CHUNK_ROWS`` of them are packed into one float array of ``width`` columns.
    The store holds at most ``max_rows`` rows: when packing would pass that, it keeps
    every second row it has and from then on logs every second sample, so a run of any
    length is logged from its start to its end at 10 ms x 2^k, with at most ``max_rows``
    rows (``interval`` says the present k)."""

    MAX_ROWS = 65_536  # 655.36 s at 10 ms: the default limits.run_time (600 s) whole
    CHUNK_ROWS = 1_024

    def __init__(self, n_channels: int, max_rows: int | None = None, chunk_rows: int | None = None) -> None:
        self.n_channels = n_channels
        self.width = 3 + 12 + 6 + n_channels + 2 + 6  # tick line tool | R p | q | channels | f contact | gains
        self.max_rows = self.MAX_ROWS if max_rows is None else max_rows
        self.chunk_rows = min(self.CHUNK_ROWS if chunk_rows is None else chunk_rows, self.max_rows // 2)
        self.clear()

    def clear(self) -> None:
        self._packed: list[np.ndarray] = []
        self._packed_rows = 0
        self._pending: list[tuple] = []
        self.interval = 1  # main-CPU periods (10 ms samples) between two logged rows
        self._sample = 0  # samples offered since the start

    def __len__(self) -> int:
        return self._packed_rows + len(self._pending)

    def append(self, row: tuple) -> None:
        sample = self._sample
        self._sample = sample + 1
        if sample % self.interval:
            return
        pending = self._pending
        pending.append(row)
        if len(pending) >= self.chunk_rows:
            self._pack()

    def _pack(self) -> None:
        if not self._pending:
            return
        self._packed.append(self._rows_to_array(self._pending))
        self._packed_rows += len(self._pending)
        self._pending = []
        while self._packed_rows > self.max_rows:
            # keep every second row: samples 0, 2s, 4s, ... of the present interval s
            everything = np.concatenate(self._packed)[::2]
            self._packed = [everything]
            self._packed_rows = len(everything)
            self.interval *= 2

    def _rows_to_array(self, rows: list[tuple]) -> np.ndarray:
        ticks, lines, tools, poses, qs, channels, f_contact, contact, gains = zip(*rows, strict=True)
        out = np.empty((len(rows), self.width))
        T = np.array(poses)
        out[:, 0] = ticks
        out[:, 1] = lines
        out[:, 2] = tools
        out[:, 3:12] = T[:, :3, :3].reshape(len(rows), 9)
        out[:, 12:15] = T[:, :3, 3]
        out[:, 15:21] = np.array(qs)
        c = 21 + self.n_channels
        out[:, 21:c] = np.array(channels)
        out[:, c] = f_contact
        out[:, c + 1] = contact
        out[:, c + 2 :] = np.array(gains)
        return out

    def array(self) -> np.ndarray:
        """Every kept row, packed (n_rows, width)."""
        blocks = list(self._packed)
        if self._pending:
            blocks.append(self._rows_to_array(self._pending))
        return np.concatenate(blocks) if blocks else np.zeros((0, self.width))


def log_arrays(store: LogStore, channel_component: Sequence[int]) -> dict[str, np.ndarray]:
    """The log: one array per LOG_COLUMNS name, one row per logged main-CPU sample
    (every 10 ms, or every 10 ms x ``store.interval`` in a long run)."""
    rows = store.array()
    n = len(rows)
    if n == 0:
        return {name: np.zeros(0) for name in LOG_COLUMNS}
    out: dict[str, np.ndarray] = {}
    out["t"] = rows[:, 0] * TICK_S
    out["line"] = rows[:, 1].copy()
    out["tool"] = rows[:, 2].copy()
    rpy = np.degrees(matrix_to_rpy_many(rows[:, 3:12].reshape(n, 3, 3)))
    for i, name in enumerate(("x", "y", "z")):
        out[name] = rows[:, 12 + i] / MM
    for i, name in enumerate(("roll", "pitch", "yaw")):
        out[name] = rpy[:, i]
    q = np.degrees(rows[:, 15:21])
    for j in range(6):
        out[f"q{j + 1}"] = q[:, j]
    c = 21 + store.n_channels
    wrench = np.zeros((n, 6))
    wrench[:, list(channel_component)] = rows[:, 21:c]
    for i, name in enumerate(("fx", "fy", "fz", "mx", "my", "mz")):
        out[name] = wrench[:, i]
    out["f_contact"] = rows[:, c].copy()
    out["contact"] = rows[:, c + 1].copy()
    g = rows[:, c + 2 :] * _GAIN_TO_USER
    for i, name in enumerate(("kf_x", "kf_y", "kf_z", "kf_roll", "kf_pitch", "kf_yaw")):
        out[name] = g[:, i]
    return {name: out[name] for name in LOG_COLUMNS}
