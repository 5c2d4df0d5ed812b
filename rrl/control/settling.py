"""When a controlled force has settled: the one definition, used everywhere.

A force has **settled** at the first sample from which it stays within the band
(5 % of the desired force) to the end of the record: the sample after the last one
outside it. A loop that bounces through the band has not settled, however often it
passes through; a record whose last sample is outside the band never settled.

With several directions a sample is inside when every direction with a nonzero desired
value is; directions aimed at 0 (the torques of a flat face) have no relative band and
do not take part.

Two forms of the same rule: :func:`settle_index` on a whole record (rrl.reproduce, the
example scripts) and :class:`SettlingStatistics`, which follows it sample by sample
with constant memory (the FTRACK summary of a run of any length). Both classify a
sample with :func:`outside_band`; tests/test_contact_lost.py checks that they agree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

BAND = 0.05  # "within 5 % of the desired force"


def outside_band(values: np.ndarray, desired: np.ndarray | float, band: float = BAND) -> np.ndarray:
    """Per sample (rows of ``values``, or one sample): outside the band in any direction
    whose desired value is nonzero."""
    values = np.asarray(values, dtype=float)
    desired = np.asarray(desired, dtype=float)
    if desired.ndim == 0:
        desired = desired[None]
        values = values[..., None]
    nonzero = np.abs(desired) > 1e-12
    if not nonzero.any():
        return np.zeros(values.shape[:-1], dtype=bool)
    return np.any(np.abs(values[..., nonzero] - desired[nonzero]) > band * np.abs(desired[nonzero]), axis=-1)


def settle_index(outside: np.ndarray, start: int = 0) -> int | None:
    """Index of the first sample at or after ``start`` from which no sample is outside
    the band to the end; None when the last sample is outside (or there is none)."""
    outside = np.asarray(outside, dtype=bool)
    n = len(outside)
    if start >= n:
        return None
    out = np.flatnonzero(outside[start:])
    first = start if out.size == 0 else start + int(out[-1]) + 1
    return first if first < n else None


@dataclass
class _Sums:
    n: int = 0
    total: list[float] = field(default_factory=list)
    squares: list[float] = field(default_factory=list)  # of the error

    def reset(self, width: int) -> None:
        self.n = 0
        self.total = [0.0] * width
        self.squares = [0.0] * width

    def add(self, values: list[float], desired: list[float]) -> None:
        self.n += 1
        # strict=False: every 10 ms; values and desired have the record's width (reset)
        for j, (v, d) in enumerate(zip(values, desired, strict=False)):
            self.total[j] += v
            self.squares[j] += (v - d) ** 2


class SettlingStatistics:
    """The settling rule followed sample by sample, with mean and rms error of every
    direction over the whole record and over its part since the last sample outside
    the band (the settled part, if nothing leaves the band again). Constant memory."""

    def __init__(self, desired: np.ndarray, band: float = BAND) -> None:
        self.desired = np.asarray(desired, dtype=float)
        self._desired = self.desired.tolist()
        self.band = band
        width = len(self._desired)
        self._all = _Sums()
        self._all.reset(width)
        self._since = _Sums()
        self._since.reset(width)
        self._candidate_s: float | None = None  # time of the first sample after the last outside one
        # (index, desired, band) of each direction with a nonzero desired value, as floats:
        # one comparison per direction per 10 ms.
        self._bands = [(j, d, band * abs(d)) for j, d in enumerate(self._desired) if abs(d) > 1e-12]

    def add(self, t_s: float, values: np.ndarray | list[float]) -> None:
        v = values.tolist() if isinstance(values, np.ndarray) else list(values)
        outside = any(abs(v[j] - d) > tol for j, d, tol in self._bands)
        self._all.add(v, self._desired)
        if outside:
            self._since.reset(len(v))
            self._candidate_s = None
            return
        if self._candidate_s is None:
            self._candidate_s = t_s
        self._since.add(v, self._desired)

    @property
    def samples(self) -> int:
        return self._all.n

    @property
    def settled_s(self) -> float | None:
        """Time of the settling sample, None while the last sample is outside the band."""
        return self._candidate_s

    def means(self, settled_part: bool) -> list[float]:
        s = self._since if settled_part else self._all
        return [x / s.n if s.n else math.nan for x in s.total]

    def rms_errors(self, settled_part: bool) -> list[float]:
        s = self._since if settled_part else self._all
        return [math.sqrt(x / s.n) if s.n else math.nan for x in s.squares]
