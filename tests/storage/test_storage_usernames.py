"""User names are casefolded at creation as at login, so "Straße" can log in
(it was stored lower-cased, "straße", and looked up casefolded, "strasse"); migration 0009
casefolds the names already stored, leaving a name whose casefold another account holds."""

from __future__ import annotations

import sqlite3

from fastapi.testclient import TestClient
from gaitdash.api.app import create_app
from gaitdash.cli import main
from gaitdash.config import Settings
from gaitdash.storage import migrate, sqlite_url

NOW = "2026-03-01 10:00:00.000000"


def test_a_name_with_a_sharp_s_can_log_in(tmp_path, monkeypatch):
    import io
    import sys

    data = tmp_path / "data"
    monkeypatch.setattr(sys, "stdin", io.StringIO("correct horse battery\n"))
    assert main(["users", "add", "Straße", "--data-dir", str(data), "--password-stdin"]) == 0
    with TestClient(create_app(Settings(data_dir=data, session_processes=False))) as c:
        for typed in ("Straße", "straße", "STRASSE", " strasse "):
            r = c.post(
                "/api/auth/token", data={"username": typed, "password": "correct horse battery"}
            )
            assert r.status_code == 200, (typed, r.text)


def test_migration_0009_casefolds_stored_names(tmp_path):
    path = tmp_path / "g.db"
    url = sqlite_url(path)
    migrate.upgrade(url, "0008")
    with sqlite3.connect(path) as c:
        for uid, name in ((1, "straße"), (2, "maße"), (3, "masse"), (4, "ann")):
            c.execute(
                "INSERT INTO users (id, username, password_hash, role, active, created_at, "
                "token_version) VALUES (?, ?, 'x', 'clinician', 1, ?, 0)",
                (uid, name, NOW),
            )
    migrate.upgrade(url)
    with sqlite3.connect(path) as c:
        names = dict(c.execute("SELECT id, username FROM users").fetchall())
    # "maße" folds to "masse", which account 3 already holds: kept as it is
    assert names == {1: "strasse", 2: "maße", 3: "masse", 4: "ann"}
