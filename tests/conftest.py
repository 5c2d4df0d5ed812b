"""Shared pytest options.

``pytest --regen-golden`` rewrites every golden file (expected output stored beside a
test input, such as ``tests/check/NAME.check.out``) from the current behaviour instead
of comparing with it. Regenerating is a deliberate act: review the diff
(``git diff``) before committing the new files.

Property tests (hypothesis) draw the same examples on every run and machine (profile
``ci``, the default), so CI runs what a developer ran. ``HYPOTHESIS_PROFILE=explore``
draws new random examples each run, to look for new failures.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import pytest
from hypothesis import settings

settings.register_profile("ci", derandomize=True, database=None, print_blob=True)
settings.register_profile("explore", derandomize=False, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption(
        "--regen-golden",
        action="store_true",
        default=False,
        help="rewrite golden files (expected outputs) from the current behaviour instead of comparing",
    )


@pytest.fixture
def regen_golden(request: pytest.FixtureRequest) -> bool:
    """True when the run was asked to rewrite golden files (``--regen-golden``)."""
    return bool(request.config.getoption("--regen-golden"))


@pytest.fixture
def golden(regen_golden: bool) -> Callable[[Path, str], None]:
    """``golden(expected_path, actual)``: compare ``actual`` with the golden file, or
    rewrite the file under ``--regen-golden``. The one place golden files are handled."""

    def compare(expected: Path, actual: str) -> None:
        if regen_golden:
            expected.write_text(actual, encoding="utf-8")
            return
        assert expected.is_file(), f"{expected} is missing: run pytest --regen-golden and review it"
        assert actual == expected.read_text(encoding="utf-8")

    return compare
