"""The page tells the clinician about a storage problem during a recording, in words, and
stops saying so once the database can be written again (issue 12 §1)."""

from __future__ import annotations

import sqlite3

import httpx
import pytest

pytest.importorskip("playwright.sync_api")
from playwright.sync_api import expect

from tests.helpers.sessions import accept_calibration

pytestmark = pytest.mark.e2e

USER = ("storage-admin", "correct horse 2")


def _client(server) -> httpx.Client:
    c = httpx.Client(base_url=server.url, timeout=60)
    if c.get("/api/auth/setup").json()["needs_setup"]:
        c.post("/api/auth/setup", json={"username": USER[0], "password": USER[1]})
        user = USER
    else:  # another test made the administrator: add ours through it
        from tests.e2e.test_browser import ADMIN

        tok = c.post("/api/auth/token", data={"username": ADMIN[0], "password": ADMIN[1]})
        c.headers["Authorization"] = f"Bearer {tok.json()['access_token']}"
        c.post("/api/users", json={"username": USER[0], "password": USER[1], "role": "admin"})
        user = USER
    tok = c.post("/api/auth/token", data={"username": user[0], "password": user[1]}).json()
    c.headers["Authorization"] = f"Bearer {tok['access_token']}"
    return c


def test_a_locked_database_during_a_trial_shows_a_storage_banner(page, server):
    c = _client(server)
    pid = c.post("/api/patients", json={"name": "Storage Test"}).json()["id"]
    sid = c.post(f"/api/patients/{pid}/sessions", json={"device": {"driver": "simulator"}}).json()[
        "id"
    ]
    c.post(f"/api/sessions/{sid}/calibration")
    for _ in range(150):
        if c.get(f"/api/sessions/{sid}").json()["state"] in ("calibrated", "calibration_failed"):
            break
        page.wait_for_timeout(200)
    accept_calibration(c, sid)
    tid = c.post(f"/api/sessions/{sid}/trials").json()["id"]

    page.goto(server.url + "/#/login")
    page.get_by_label("User name").fill(USER[0])
    page.get_by_label("Password").fill(USER[1])
    page.get_by_label("Password").press("Enter")
    expect(page.locator("#whoami-text")).to_contain_text("Logged in as")
    page.goto(f"{server.url}/#/sessions/{sid}")
    expect(page.locator("#status-bar")).to_be_visible()
    banner = page.locator("#storage-banner")
    expect(banner).to_be_hidden()

    locker = sqlite3.connect(server.data_dir / "gaitdash.db", timeout=30, isolation_level=None)
    locker.execute("BEGIN EXCLUSIVE")
    try:
        expect(banner).to_be_visible(timeout=15_000)
        expect(banner).to_contain_text("Storage problem.")
        expect(banner).to_contain_text("The recording is kept")
        expect(banner).to_contain_text("s buffered")
    finally:
        locker.execute("ROLLBACK")
        locker.close()
    expect(banner).to_be_hidden(timeout=20_000)
    r = c.post(f"/api/trials/{tid}/stop")
    assert r.status_code == 200, r.text
    c.post(f"/api/sessions/{sid}/close")
