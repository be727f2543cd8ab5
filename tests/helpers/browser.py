"""A real gaitdash server and Debian's Chromium for the browser tests and bench/browser_live.py.

``Server`` runs ``gaitdash serve`` in a subprocess (own port, own data dir) and waits for
/api/health. ``plotly_js`` finds plotly.min.js in the installed ``plotly`` package, so the
browser context can answer ``PLOTLY_PATH`` when the server does not serve it.
"""

from __future__ import annotations

import os
import urllib.error
import urllib.request
from pathlib import Path

from tests.helpers import procs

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
PLOTLY_PATH = "/vendor/plotly.min.js"


def _get(url: str, timeout: float = 2.0) -> int:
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
        super().start(timeout)
        return self

    def serves_plotly(self) -> bool:
        return _get(f"{self.url}{PLOTLY_PATH}") == 200


def plotly_js() -> Path | None:
    try:
        import plotly
    except ImportError:
        return None
    path = Path(plotly.__file__).parent / "package_data" / "plotly.min.js"
    return path if path.is_file() else None


class PageWatch:
    """Console errors, uncaught exceptions and dialogs of a page, collected as they happen."""

    def __init__(self, page):
        self.console_errors: list[str] = []
        self.page_errors: list[str] = []
        self.dialogs: list[str] = []
        page.on("console", self._console)
        page.on("pageerror", lambda exc: self.page_errors.append(str(exc)))
        page.on("dialog", self._dialog)

    def _console(self, msg):
        if msg.type == "error":
            self.console_errors.append(f"{msg.text} @ {msg.location.get('url', '')}")

    def _dialog(self, dialog):
        self.dialogs.append(f"{dialog.type}: {dialog.message}")
        dialog.dismiss()


#: administrators own_admin made in this test run (any of them can make the next one)
_ADMINS: list[tuple[str, str]] = []


def own_admin(server: Server, user: tuple[str, str], first_admins=()):
    """An ``httpx.Client`` logged in (bearer token) as an administrator ``user`` of a test
    file's own: the first-run set-up makes it when no account exists yet, else one of
    ``first_admins`` (accounts other test files set up first) or of the administrators made
    here before creates it, so the test files may run in any order."""
    import httpx

    c = httpx.Client(base_url=server.url, timeout=120)
    if c.get("/api/auth/setup").json()["needs_setup"]:
        c.post("/api/auth/setup", json={"username": user[0], "password": user[1]})
    for name, password in [*first_admins, *_ADMINS]:
        tok = c.post("/api/auth/token", data={"username": name, "password": password})
        if tok.status_code == 200:
            c.headers["Authorization"] = f"Bearer {tok.json()['access_token']}"
            c.post("/api/users", json={"username": user[0], "password": user[1], "role": "admin"})
            break
    tok = c.post("/api/auth/token", data={"username": user[0], "password": user[1]})
    tok.raise_for_status()
    c.headers["Authorization"] = f"Bearer {tok.json()['access_token']}"
    if user not in _ADMINS:
        _ADMINS.append(user)
    return c


def login(page, server: Server, user: tuple[str, str]) -> None:
    """Log ``user`` in through the page's form and wait for the top bar to say so."""
    from playwright.sync_api import expect

    page.goto(server.url + "/#/login")
    page.get_by_label("User name").fill(user[0])
    page.get_by_label("Password").fill(user[1])
    page.get_by_label("Password").press("Enter")
    expect(page.locator("#whoami-text")).to_contain_text("Logged in as")
