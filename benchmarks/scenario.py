"""The scenario the speed benchmarks share: programs/deburr.rrl on the built-in cell.

A controller runs it with ``Interpreter(Controller(cell)).run_program(program)``; the
benchmarks build controllers themselves to time, profile or watch the run alone.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from rrl.cell import Cell, load_cell
from rrl.lang import ast, read_source
from rrl.sim.run import load_program

ROOT = Path(__file__).resolve().parents[1]
PROGRAM = ROOT / "programs" / "deburr.rrl"


def deburring(overrides: Iterable[str] = ()) -> tuple[Cell, ast.Program]:
    """The built-in cell (with dotted-key ``overrides``) and the checked deburring program."""
    cell = load_cell(None, list(overrides))
    return cell, load_program(read_source(PROGRAM), cell)
