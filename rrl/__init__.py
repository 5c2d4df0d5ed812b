"""rrl: an interpreter for RRL, the robot language of the RIKO 106, and a virtual RIKO 106
controller with position-based hybrid force control and an adaptive force gain.

Public API: ``rrl.run(source_or_path, cell=None, overrides=None) -> RunResult``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"
__all__ = ["run", "RunResult", "__version__"]

if TYPE_CHECKING:
    from rrl.sim.run import RunResult, run


def __getattr__(name: str) -> Any:
    # Imported on first use: `rrl check` must not pay for Pinocchio and SciPy.
    if name in ("run", "RunResult"):
        from rrl.sim import run as _run

        return getattr(_run, name)
    raise AttributeError(f"module 'rrl' has no attribute {name!r}")
