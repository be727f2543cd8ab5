"""A real gaitdash server and Debian's Chromium for the browser tests and bench/browser_live.py.

``Server`` runs ``gaitdash serve`` in a subprocess (own port, own data dir) and waits for
/api/health. ``plotly_js`` finds plotly.min.js in the installed ``plotly`` package, so the
browser context can answer ``PLOTLY_PATH`` when the server does not serve it. The browser
itself (Playwright) is the caller's: nothing here imports it.
"""

from __future__ import annotations

import os
import urllib.error
import urllib.request
from pathlib import Path

from . import procs

#: Debian's Chromium (or ``$GAITDASH_CHROMIUM``), and the flags it runs headless with here
CHROMIUM = Path(os.environ.get("GAITDASH_CHROMIUM", "/usr/bin/chromium"))
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
#: where the pages load plotly.js from
PLOTLY_PATH = "/vendor/plotly.min.js"


def _get(url: str, timeout: float = 2.0) -> int:
    """The HTTP status of a GET (``timeout`` in seconds)."""
    try:
        with urllib.request.urlopen(url, timeout=timeout) as r:
            return r.status
    except urllib.error.HTTPError as exc:
        return exc.code


class Server(procs.Server):
    """The browser tests' ``gaitdash serve``: output in ``<data dir>/server.log``, and
    enough login attempts for a module of tests; ``env``: more settings (e.g. the clinic's
    time zone)."""

    def __init__(self, data_dir: Path, env: dict[str, str] | None = None):
        data_dir = Path(data_dir)
        data_dir.mkdir(parents=True, exist_ok=True)
        super().__init__(
            data_dir,
            env={"GAITDASH_LOGIN_ATTEMPTS_PER_MINUTE": "100", **(env or {})},
            log_path=data_dir / "server.log",
        )

    def start(self, timeout: float = 40.0) -> Server:
        """Spawn the server and wait up to ``timeout`` seconds for /api/health."""
        super().start(timeout)
        return self

    def serves_plotly(self) -> bool:
        """Whether the server answers ``PLOTLY_PATH`` itself."""
        return _get(f"{self.url}{PLOTLY_PATH}") == 200


def plotly_js() -> Path | None:
    """plotly.min.js of the installed ``plotly`` package (None without it)."""
    try:
        import plotly
    except ImportError:
        return None
    path = Path(plotly.__file__).parent / "package_data" / "plotly.min.js"
    return path if path.is_file() else None
