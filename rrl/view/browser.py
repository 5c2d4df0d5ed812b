"""A headless Chromium for the tests and the docs' screenshot (the replay page and the
live view in a real browser): Debian's ``chromium`` driven by Playwright's Python
package, no browser download (``playwright install`` is never needed).

The flags: headless with no sandbox (CI runs as root in a container) and no GPU (WebGL
falls back to software rendering); no background networking, component updates, sync
or QUIC, so the browser opens no connection of its own (a closed network refuses them,
and a test checks that the page asks for nothing).
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from playwright.sync_api import Browser, Playwright

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
)


def missing() -> str | None:
    """Why no browser can be started here (for a test's skip), or None."""
    if not CHROMIUM.exists() and shutil.which("chromium") is None:
        return f"no Chromium at {CHROMIUM} (Debian: apt-get install -y chromium)"
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "Playwright's Python package is not installed (pip install -e '.[test]')"
    return None


def launch(playwright: Playwright) -> Browser:
    """Debian's Chromium, headless, with CHROMIUM_ARGS."""
    executable = CHROMIUM if CHROMIUM.exists() else Path(shutil.which("chromium") or CHROMIUM)
    return playwright.chromium.launch(executable_path=str(executable), args=list(CHROMIUM_ARGS))
