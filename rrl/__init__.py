"""rrl: an interpreter for RRL, the robot language of the RIKO 106, and a virtual RIKO 106
controller with position-based hybrid force control and an adaptive force gain.

Public API (docs/api.md):

- ``rrl.run_file(path, cell=None, overrides=None) -> RunResult``: a program file;
- ``rrl.run_text(text, cell=None, overrides=None) -> RunResult``: program text;
- ``rrl.run(program, ...)``: ``run_file`` for a ``pathlib.Path``, ``run_text`` for a string.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"
__all__ = ["RunResult", "__version__", "run", "run_file", "run_text"]

if TYPE_CHECKING:
    from rrl.sim.run import RunResult, run, run_file, run_text

_LAZY = ("run", "run_file", "run_text", "RunResult")


def __getattr__(name: str) -> Any:
    # Imported on first use: `rrl check` must not pay for Pinocchio and SciPy.
    if name in _LAZY:
        from rrl.sim import run as _run

        return getattr(_run, name)
    raise AttributeError(f"module 'rrl' has no attribute {name!r}")
