"""Headless Chromium for the viewer's browser tests, its screenshot and its update-rate
measurement, driven by Playwright against the system's browser (Debian's `chromium`).

No browser is downloaded: `CHROMIUM` (or `$MRCAP_CHROMIUM`) must exist.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

CHROMIUM_ARGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                 "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync")  # fmt: skip
HOW_TO_GET = ("needs Playwright for Python and a system Chromium: pip install -e '.[viewer]' "
              "and apt-get install -y chromium (or set MRCAP_CHROMIUM to the browser)")  # fmt: skip


def chromium_path() -> str | None:
    """The system Chromium, or None when there is none."""
    given = os.environ.get("MRCAP_CHROMIUM")
    for candidate in (given, "/usr/bin/chromium", shutil.which("chromium"),
                      shutil.which("chromium-browser")):  # fmt: skip
        if candidate and Path(candidate).is_file():
            return candidate
    return None


def missing() -> str | None:
    """Why no browser can run here (with how to get one), or None when one can."""
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return f"Playwright is not installed; the viewer's browser tests {HOW_TO_GET}"
    if chromium_path() is None:
        return f"no Chromium found; the viewer's browser tests {HOW_TO_GET}"
    return None


@contextmanager
def browser_page(width: int = 1500, height: int = 1000) -> Iterator[Any]:
    """A new page of a headless system Chromium (closed on exit)."""
    from playwright.sync_api import sync_playwright

    reason = missing()
    if reason:
        raise OSError(reason)
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium_path(), args=list(CHROMIUM_ARGS))
        try:
            page = browser.new_page(viewport={"width": width, "height": height})
            yield page
        finally:
            browser.close()


__all__ = ["CHROMIUM_ARGS", "browser_page", "chromium_path", "missing"]
