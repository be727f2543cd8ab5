"""Reads still work while the database cannot be written: with another process
holding SQLite's write lock (a long write, a backup), the patient list, a patient, their
sessions and a session are answered at once, not 503 after the lock wait; their audit
entries wait in memory, with their own times, and are written, in order and once each, by
the next read that can write. A change is still refused in words (503)."""

from __future__ import annotations

import sqlite3
import time

import pytest
from fastapi.testclient import TestClient
from gaitdash.api.app import create_app
from gaitdash.config import Settings
from gaitdash.services import audit

PASSWORD = "correct horse"


@pytest.fixture()
def c(tmp_path):
    settings = Settings(data_dir=tmp_path, session_processes=False)
    with TestClient(create_app(settings)) as client:
        client.post("/api/auth/setup", json={"username": "admin", "password": PASSWORD})
        tok = client.post("/api/auth/token", data={"username": "admin", "password": PASSWORD})
        client.headers["Authorization"] = "Bearer " + tok.json()["access_token"]
        client.pid = client.post("/api/patients", json={"name": "Ann Example"}).json()["id"]
        sid = client.post(f"/api/patients/{client.pid}/sessions", json={}).json()["id"]
        assert client.post(f"/api/sessions/{sid}/close").status_code == 200
        client.sid = sid
        client.db = tmp_path / "gaitdash.db"
        yield client


def _audit(db) -> list[tuple[str, str]]:
    with sqlite3.connect(db) as con:
        return con.execute("SELECT action, at FROM audit_log ORDER BY id").fetchall()


def test_reads_answer_while_another_process_holds_the_write_lock(c):
    reads = [
        ("/api/patients", "patient.list"),
        (f"/api/patients/{c.pid}", "patient.read"),
        (f"/api/patients/{c.pid}/sessions", "patient.sessions.read"),
        (f"/api/sessions/{c.sid}", "session.read"),
    ]
    before = len(_audit(c.db))
    locker = sqlite3.connect(c.db, isolation_level=None, timeout=0)
    locker.execute("BEGIN IMMEDIATE")  # the write lock, as a long write holds it
    try:
        for url, _ in reads:
            t0 = time.monotonic()
            r = c.get(url)
            took = time.monotonic() - t0
            assert r.status_code == 200, (url, r.text)
            assert took < 2.0, f"{url} took {took:.1f} s"  # not the 5 s lock wait
        assert audit.pending_count(c.app.state.gaitdash.factory) == len(reads)
        r = c.post("/api/patients", json={"name": "Bob Example"})
        assert r.status_code == 503, r.text
        assert "database" in r.json()["detail"]
    finally:
        locker.execute("ROLLBACK")
        locker.close()
    assert c.get(f"/api/patients/{c.pid}").status_code == 200
    assert audit.pending_count(c.app.state.gaitdash.factory) == 0
    rows = _audit(c.db)[before:]
    actions = [a for a, _ in rows]
    assert actions == [a for _, a in reads] + ["patient.read"]
    times = [t for _, t in rows]
    assert times == sorted(times)  # their own times, in order
