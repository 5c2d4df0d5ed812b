"""`rrl check` on every error case in tests/check/ and every program in programs/.

Each ``NAME.rrl`` has its expected stderr, followed by an ``exit status: N`` line, in
``NAME.check.out`` beside it. Paths are given relative to the repository root, so the
output does not depend on the machine. ``pytest --regen-golden`` rewrites the files.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from rrl.cli import main

ROOT = Path(__file__).resolve().parents[1]
CASES = sorted(ROOT.glob("tests/check/*.rrl")) + sorted(ROOT.glob("programs/**/*.rrl"))


def _expected_path(program: Path) -> Path:
    return program.with_name(program.name[: -len(".rrl")] + ".check.out")


@pytest.mark.parametrize("program", CASES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_check_output(
    program: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    golden: Callable[[Path, str], None],
) -> None:
    monkeypatch.chdir(ROOT)
    code = main(["check", program.relative_to(ROOT).as_posix()])
    captured = capsys.readouterr()
    assert captured.out == ""
    actual = captured.err + f"exit status: {code}\n"
    expected = _expected_path(program)
    golden(expected, actual)


def test_every_program_checks() -> None:
    """The shipped programs are good programs."""
    for program in ROOT.glob("programs/**/*.rrl"):
        assert _expected_path(program).read_text(encoding="utf-8").endswith("exit status: 0\n"), program
