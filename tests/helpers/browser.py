"""The browser tests' helpers: their first administrator and its API client, errors a
Playwright page reports, logging in through the form, screenshots. The server, Chromium's
path and flags are :mod:`gaitdash.testing.browser`; an administrator of a test file's own
is :func:`gaitdash.testing.sessions.own_admin`."""

from __future__ import annotations

from pathlib import Path

from gaitdash.testing.browser import Server
from gaitdash.testing.sessions import own_admin

#: the browser tests' first administrator (user name, password): the flow test in
#: ``tests/e2e/test_browser.py`` sets it up through the first-run page
ADMIN = ("admin", "correct horse 1")


def api_admin(server: Server):
    """An ``httpx.Client`` logged in as :data:`ADMIN` (set up through the API when no
    account exists yet, or created by an administrator another test file made)."""
    return own_admin(server, ADMIN)


def shot(page, artifacts: Path, name: str, full_page: bool = False) -> Path:
    """A screenshot of ``page`` as ``artifacts/<name>.png``; its path."""
    path = artifacts / f"{name}.png"
    page.screenshot(path=str(path), full_page=full_page)
    return path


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


def login(page, server: Server, user: tuple[str, str]) -> None:
    """Log ``user`` in through the page's form and wait for the top bar to say so."""
    from playwright.sync_api import expect

    page.goto(server.url + "/#/login")
    page.get_by_label("User name").fill(user[0])
    page.get_by_label("Password").fill(user[1])
    page.get_by_label("Password").press("Enter")
    expect(page.locator("#whoami-text")).to_contain_text("Logged in as")
