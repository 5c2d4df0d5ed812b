"""Shared pytest options.

``pytest --regen-golden`` rewrites every golden file (expected output stored beside a
test input, such as ``tests/check/NAME.check.out``) from the current behaviour instead
of comparing with it. Regenerating is a deliberate act: review the diff
(``git diff``) before committing the new files.
"""

from __future__ import annotations

import pytest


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
