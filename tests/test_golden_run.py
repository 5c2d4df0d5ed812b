"""`rrl run` on every program in programs/: the trace, the summary, faults, exit code.

Each ``NAME.rrl`` has its expected stdout and stderr, followed by an ``exit status: N``
line, in ``NAME.run.out`` beside it. The runs are deterministic (fixed steps, seeded
noise, fixed formats). ``pytest --regen-golden`` rewrites the files: read their diff
before committing them.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from rrl.cli import main

ROOT = Path(__file__).resolve().parents[1]
PROGRAMS = sorted(ROOT.glob("programs/**/*.rrl"))


def _expected_path(program: Path) -> Path:
    return program.with_name(program.name[: -len(".rrl")] + ".run.out")


@pytest.mark.parametrize("program", PROGRAMS, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_run_output(
    program: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    golden: Callable[[Path, str], None],
) -> None:
    monkeypatch.chdir(ROOT)
    code = main(["run", program.relative_to(ROOT).as_posix()])
    captured = capsys.readouterr()
    actual = captured.out + "--- stderr\n" + captured.err + f"exit status: {code}\n"
    expected = _expected_path(program)
    golden(expected, actual)


def test_fault_programs_fault_and_others_do_not() -> None:
    """Every program under programs/faults/ stops with the fault its name says."""
    for program in PROGRAMS:
        text = _expected_path(program).read_text(encoding="utf-8")
        if program.parent.name == "faults":
            code = "E_" + program.stem.upper()
            assert f"fault {code}:" in text and text.endswith("exit status: 2\n"), program
        else:
            assert "fault E_" not in text and text.endswith("exit status: 0\n"), program
