"""One main-CPU period of the axis computer and the servos as one exact linear map.

Within a 10 ms period the axis computer samples at fixed phases (which ones depends on
where the period starts in the 80 ms pattern of the two rates: 4 cases), interpolating
q_{m-2} -> q_{m-1} and closing the position loop; between samples the servos evolve
exactly for held inputs. With the contact's joint torque held over the period, all of
it is linear in the servo state row and the two set points, so each of the 4 cases is a
single (9, 9) matrix on the row [θ, θ', ∫e, u, τ_ext, q_d, q̇_d, q_a, q_b], composed once
from the servo's own step matrices. Stepping a period then costs one small product
instead of a dozen Python-level steps; the result is the same to rounding
(tests/test_frame.py compares it with step-by-step stepping).
"""

from __future__ import annotations

import functools

import numpy as np

from rrl.control.servo import JointServos, ServoParams
from rrl.sim.clock import AXIS_TICKS, MAIN_PERIOD_S, MAIN_TICKS

_ROW = 9  # servo row (7) + q_a + q_b
_QA, _QB = 7, 8


def _command(phase: float, law: np.ndarray) -> np.ndarray:
    """Row map of one axis-computer sample at ``phase`` of the period."""
    interpolate = np.eye(_ROW)
    interpolate[:, 5] = 0.0
    interpolate[_QA, 5] = 1.0 - phase
    interpolate[_QB, 5] = phase
    interpolate[:, 6] = 0.0
    interpolate[_QA, 6] = -1.0 / MAIN_PERIOD_S
    interpolate[_QB, 6] = 1.0 / MAIN_PERIOD_S
    close_loop = np.eye(_ROW)
    close_loop[:, 3] = 0.0
    close_loop[:7, 3] = law
    return interpolate @ close_loop


def _step(step7: np.ndarray) -> np.ndarray:
    m = np.eye(_ROW)
    m[:7, :7] = step7
    return m


@functools.lru_cache(maxsize=16)
def _period_maps(
    params: ServoParams, tick_s: float, max_ticks: int
) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
    """The (9, 9) map of a period for each start phase (tick % AXIS_TICKS), and their
    servo-row columns alone (what :meth:`FrameStepper.advance` multiplies by), for the
    servos of these parameters: their law and step matrices are functions of them
    (JointServos). Made once per process and parameters, read-only: every controller of
    a run, a sweep or a session would build the same maps again (a millisecond each)."""
    servos = JointServos(params, 1, tick_s, max_ticks)
    law = servos.position_law
    steps = servos.step_matrices
    maps = []
    for start in range(AXIS_TICKS):  # tick % AXIS_TICKS at the start of the period
        m = np.eye(_ROW)
        t = 0
        while t < MAIN_TICKS:
            if (start + t) % AXIS_TICKS == 0:
                m = m @ _command(t / MAIN_TICKS, law)
            nxt = min(t + AXIS_TICKS - (start + t) % AXIS_TICKS, MAIN_TICKS)
            m = m @ _step(steps[nxt - t])
            t = nxt
        maps.append(m)
    # only the servo row's 7 columns of the result are kept: multiply by those alone,
    # straight into the servo state
    maps7 = [np.ascontiguousarray(m[:, :7]) for m in maps]
    for m in maps + maps7:
        m.flags.writeable = False
    return tuple(maps), tuple(maps7)


class FrameStepper:
    """Advances JointServos over whole main-CPU periods."""

    def __init__(self, servos: JointServos) -> None:
        self.servos = servos
        self._maps, self._maps7 = _period_maps(servos.params, servos.tick_s, servos.max_ticks)
        self._row = np.zeros((servos.n_joints, _ROW))

    def advance(self, start_tick: int, q_a: np.ndarray, q_b: np.ndarray, tau_ext: np.ndarray) -> np.ndarray:
        """One period from ``start_tick`` (a main tick); returns the last interpolated
        set point the axis computer commanded (for the lag check)."""
        rows = self.servos.state_rows
        row = self._row
        row[:, :7] = rows
        row[:, 4] = tau_ext
        row[:, _QA] = q_a
        row[:, _QB] = q_b
        # np.dot: for these small shapes about half the call overhead of np.matmul
        np.dot(row, self._maps7[start_tick % AXIS_TICKS], out=rows)
        return rows[:, 5].copy()
