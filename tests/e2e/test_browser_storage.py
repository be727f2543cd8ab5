"""The page tells the clinician about a storage problem during a recording, in words, and
stops saying so once the database can be written again."""

from __future__ import annotations

import sqlite3

import httpx
import pytest

pytest.importorskip("playwright.sync_api")
from gaitdash.testing.sessions import calibrate, own_admin
from playwright.sync_api import expect

from tests.helpers.browser import login

pytestmark = pytest.mark.e2e

USER = ("storage-admin", "correct horse 2")


def _client(server) -> httpx.Client:
    """An administrator of our own (the first-run set-up may belong to another test file)."""
    from tests.helpers.browser import ADMIN

    return own_admin(server, USER, (ADMIN,))


def test_a_locked_database_during_a_trial_shows_a_storage_banner(page, server):
    c = _client(server)
    pid = c.post("/api/patients", json={"name": "Storage Test"}).json()["id"]
    sid = c.post(f"/api/patients/{pid}/sessions", json={"device": {"driver": "simulator"}}).json()[
        "id"
    ]
    calibrate(c, sid, timeout=30)
    tid = c.post(f"/api/sessions/{sid}/trials").json()["id"]

    login(page, server, USER)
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
