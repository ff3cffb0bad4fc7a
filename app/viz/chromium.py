"""Debian's Chromium, headless, as the screenshots script and the browser tests start it.

Never a browser that Playwright downloads: ``apt-get install chromium`` puts it at
``/usr/bin/chromium``. WebGL then runs on SwiftShader (``--enable-unsafe-swiftshader``; not
``--use-gl=swiftshader``, which gives "WebGL unavailable"), and the background-network flags keep
it from calling out of a closed network.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = (
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
)


def missing_reason() -> str | None:
    """Why the browser cannot start here, or None."""
    if not CHROMIUM.is_file():
        return f"no {CHROMIUM}: install Debian's chromium (apt-get install chromium)"
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "playwright is not installed (pip install -e '.[test]')"
    return None


def launch(playwright: Any) -> Any:
    return playwright.chromium.launch(executable_path=str(CHROMIUM), headless=True, args=list(CHROMIUM_ARGS))
