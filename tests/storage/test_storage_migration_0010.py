"""Migration 0010 (trials.sample_rate_hz -> sampling_rate_hz) on a database that holds a walk:
the rate is kept under its new name, still checked > 0, and downgrade gives the old name back."""

from __future__ import annotations

import sqlite3

import pytest
from gaitdash.storage import migrate, sqlite_url

NOW = "2026-03-01 10:00:00.000000"


def _walk_at_0009(path) -> str:
    """A database at revision 0009 with one 200 Hz walk, written with plain SQL."""
    url = sqlite_url(path)
    migrate.upgrade(url, "0009")
    with sqlite3.connect(path) as c:
        c.execute(
            "INSERT INTO users (id, username, password_hash, role, active, created_at, "
            "token_version) VALUES (1, 'ann', 'x', 'clinician', 1, ?, 0)",
            (NOW,),
        )
        c.execute(
            "INSERT INTO patients (id, name, name_folded, created_at, updated_at) "
            "VALUES (1, 'Old', 'old', ?, ?)",
            (NOW, NOW),
        )
        c.execute(
            "INSERT INTO sessions (id, patient_id, clinician_id, started_at, device_driver, "
            "device_options, sensor_placement, state) "
            "VALUES (1, 1, 1, ?, 'simulator', '{}', '{}', 'closed')",
            (NOW,),
        )
        c.execute(
            "INSERT INTO trials (id, session_id, started_at, state, sample_rate_hz, sensors, "
            "n_samples) VALUES (1, 1, ?, 'stopped', 200, '[\"pelvis\"]', 0)",
            (NOW,),
        )
    return url


def _columns(path) -> list[str]:
    with sqlite3.connect(path) as c:
        return [row[1] for row in c.execute("PRAGMA table_info(trials)")]


def test_upgrade_renames_the_rate_column_and_keeps_its_values(tmp_path):
    path = tmp_path / "old.db"
    url = _walk_at_0009(path)
    migrate.upgrade(url, "0010")
    assert "sampling_rate_hz" in _columns(path) and "sample_rate_hz" not in _columns(path)
    with sqlite3.connect(path) as c:
        assert c.execute("SELECT sampling_rate_hz FROM trials").fetchall() == [(200.0,)]
        sql = c.execute("SELECT sql FROM sqlite_master WHERE name = 'trials'").fetchone()[0]
        assert "ck_trials_sampling_rate_positive" in sql and "sample_rate" not in sql
        with pytest.raises(sqlite3.IntegrityError, match="sampling_rate_positive"):
            c.execute("UPDATE trials SET sampling_rate_hz = 0")


def test_downgrade_gives_the_old_name_back(tmp_path):
    path = tmp_path / "old.db"
    url = _walk_at_0009(path)
    migrate.upgrade(url, "0010")
    migrate.downgrade(url, "0009")
    assert "sample_rate_hz" in _columns(path) and "sampling_rate_hz" not in _columns(path)
    with sqlite3.connect(path) as c:
        assert c.execute("SELECT sample_rate_hz FROM trials").fetchall() == [(200.0,)]
        with pytest.raises(sqlite3.IntegrityError, match="sample_rate_positive"):
            c.execute("UPDATE trials SET sample_rate_hz = 0")
