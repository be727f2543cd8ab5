"""The browser tests' page helpers (Playwright pages): errors a page reports, logging in
through the form. The server, Chromium's path and flags are :mod:`gaitdash.testing.browser`;
an administrator's API client is :func:`gaitdash.testing.sessions.own_admin`."""

from __future__ import annotations

from gaitdash.testing.browser import Server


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
