"""The first-run page from another computer, in Chromium: it asks for the one-time set-up
code the server printed in its log, refuses a wrong one in the server's words, and creates
the administrator with the right one. The browser reaches the server through a proxy that
says the client is 192.0.2.9 (``X-Forwarded-For`` from a trusted proxy), as another
computer of the clinic would."""

from __future__ import annotations

import re

import pytest
from gaitdash.testing.browser import Server

pytest.importorskip("playwright.sync_api")
from playwright.sync_api import expect

pytestmark = pytest.mark.e2e

USER, PASSWORD = "first-admin", "correct horse 9"


@pytest.fixture()
def fresh(tmp_path):
    srv = Server(tmp_path / "fresh", env={"GAITDASH_TRUSTED_PROXIES": '["127.0.0.1"]'}).start()
    yield srv
    srv.stop()


def test_setup_from_another_computer_asks_for_the_printed_code(page, fresh):
    found = re.search(r"set-up code ([A-Z0-9]{4}-[A-Z0-9]{4})", fresh.log())
    assert found, fresh.log()
    page.set_extra_http_headers({"X-Forwarded-For": "192.0.2.9"})
    page.goto(fresh.url + "/#/setup")
    code = page.get_by_label("Set-up code (required)")
    expect(code).to_be_visible()
    page.get_by_label("User name").fill(USER)
    page.get_by_label("Password (required)", exact=True).fill(PASSWORD)
    page.get_by_label("Password again").fill(PASSWORD)
    button = page.get_by_role("button", name="Create administrator and log in")
    button.click()
    expect(page.get_by_text("enter the set-up code from the server's log").first).to_be_visible()
    code.fill("AAAA-AAAA")
    button.click()
    expect(
        page.get_by_text("needs the set-up code printed on the server's console")
    ).to_be_visible()
    code.fill(found.group(1))
    button.click()
    expect(page).to_have_url(re.compile(r"#/patients"))


def test_setup_on_the_server_itself_asks_no_code(page, fresh):
    page.goto(fresh.url + "/#/setup")
    expect(page.get_by_label("User name")).to_be_visible()
    expect(page.get_by_label("Set-up code")).to_have_count(0)
