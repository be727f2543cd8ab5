"""The Alembic migrations: empty -> head -> base, no drift from the models, PostgreSQL SQL."""

from __future__ import annotations

import io
import re
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest
from alembic import command
from gaitdash.storage import MigrationError, SchemaDrift, migrate, sqlite_url
from gaitdash.storage.models import Base

ROOT = Path(__file__).resolve().parents[2]


def _tables(path: Path) -> set[str]:
    with sqlite3.connect(path) as c:
        rows = c.execute(
            "SELECT name FROM sqlite_master WHERE type = 'table' AND name NOT LIKE 'sqlite_%'"
        ).fetchall()
    return {r[0] for r in rows}


def test_upgrade_from_empty_to_head_and_down_to_base(tmp_path):
    path = tmp_path / "fresh.db"
    url = sqlite_url(path)
    assert migrate.current(url) is None
    migrate.upgrade(url)
    assert migrate.current(url) == migrate.head()
    assert migrate.is_up_to_date(url)
    assert _tables(path) == set(Base.metadata.tables) | {"alembic_version"}
    migrate.check(url)  # no drift

    migrate.downgrade(url, "base")
    assert migrate.current(url) is None
    assert _tables(path) == {"alembic_version"}
    with sqlite3.connect(path) as c:
        assert (
            c.execute(
                "SELECT name FROM sqlite_master WHERE type IN ('index', 'trigger')"
                " AND name NOT LIKE 'sqlite_%'"
            ).fetchall()
            == []
        )

    migrate.upgrade(url)  # and up again
    assert migrate.current(url) == migrate.head()


def test_models_and_migrations_do_not_differ(db_url):
    migrate.check(db_url)  # the `alembic check` equivalent; raises SchemaDrift otherwise


def test_check_reports_drift(db_path, db_url):
    with sqlite3.connect(db_path) as c:
        c.execute("ALTER TABLE patients ADD COLUMN shoe_size REAL")
        c.execute("CREATE TABLE stray (id INTEGER PRIMARY KEY)")
    with pytest.raises(SchemaDrift) as info:
        migrate.check(db_url)
    text = " ".join(map(repr, info.value.diffs))
    assert "shoe_size" in text and "stray" in text


def test_check_needs_a_database_at_head(tmp_path):
    with pytest.raises(MigrationError, match="not up to date"):
        migrate.check(sqlite_url(tmp_path / "empty.db"))


def test_unique_constraint_and_index_names_follow_the_convention(db_path):
    with sqlite3.connect(db_path) as c:
        sql = "\n".join(
            r[0] for r in c.execute("SELECT sql FROM sqlite_master WHERE sql IS NOT NULL")
        )
    for name in (
        "pk_patients",
        "uq_patients_identifier",
        "uq_users_username",
        "ck_sample_chunks_one_owner",
        "uq_sample_chunks_trial_id_seq",
        "fk_sessions_patient_id_patients",
        "ix_analyses_trial_id_created_at",
    ):
        assert name in sql


def test_migration_files_are_named_by_date_and_form_one_line(tmp_path):
    versions = sorted((ROOT / "migrations" / "versions").glob("*.py"))
    assert versions
    for v in versions:
        assert re.fullmatch(r"\d{4}_\d{2}_\d{2}_\d{4}_[a-z0-9_]+\.py", v.name), v.name
    assert migrate.head()  # exactly one head, else MigrationError


def test_missing_migrations_folder_is_a_clear_error(monkeypatch, tmp_path):
    monkeypatch.setattr(migrate, "MIGRATIONS_DIR", tmp_path / "nowhere")
    with pytest.raises(MigrationError, match=r"migrations are not at .*nowhere"):
        migrate.upgrade(sqlite_url(tmp_path / "x.db"))


def test_alembic_command_line_takes_the_url_with_x(tmp_path):
    path = tmp_path / "cli.db"
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "alembic",
            "-c",
            str(ROOT / "migrations" / "alembic.ini"),
            "-x",
            f"url={sqlite_url(path)}",
            "upgrade",
            "head",
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=60,
        check=False,
    )
    assert out.returncode == 0, out.stderr
    assert migrate.current(sqlite_url(path)) == migrate.head()


def test_a_failed_migration_leaves_nothing_half_done(tmp_path, monkeypatch):
    """DDL is transactional on SQLite here: a migration failing half-way rolls back whole."""
    path = tmp_path / "half.db"
    with sqlite3.connect(path) as c:  # a table in the way of the 4th CREATE TABLE
        c.execute("CREATE TABLE sessions (id INTEGER PRIMARY KEY)")
    with pytest.raises(Exception, match="already exists"):
        migrate.upgrade(sqlite_url(path))
    assert _tables(path) == {"sessions"}  # patients, users, audit_log rolled back


def test_postgresql_sql_renders_portably():
    """Offline (--sql) rendering for PostgreSQL: no server needed, catches SQLite-only SQL."""
    cfg = migrate.alembic_config("postgresql://gaitdash@localhost/gaitdash")
    cfg.output_buffer = buf = io.StringIO()
    command.upgrade(cfg, "head", sql=True)
    sql = buf.getvalue()
    assert "TIMESTAMP WITH TIME ZONE" in sql and "BYTEA" in sql and "JSON" in sql
    assert "CREATE FUNCTION audit_log_append_only()" in sql
    assert "RAISE(ABORT" not in sql and "AUTOINCREMENT" not in sql.upper()


def test_current_of_a_missing_file_does_not_create_it(tmp_path):
    path = tmp_path / "absent.db"
    assert migrate.current(sqlite_url(path)) is None
    assert not path.exists()


def test_new_revisions_made_from_code_are_date_named_and_empty(tmp_path, db_url, monkeypatch):
    """A revision autogenerated against a database at head has no operations, and its file
    name follows the date template (on a copy of migrations/, so the tree is untouched)."""
    import shutil

    copy = tmp_path / "migrations"
    shutil.copytree(ROOT / "migrations", copy, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(migrate, "MIGRATIONS_DIR", copy)
    cfg = migrate.alembic_config(db_url)
    head = migrate.head()
    script = command.revision(cfg, message="nothing changed", autogenerate=True, rev_id="9999")
    path = Path(script.path)
    assert re.fullmatch(r"\d{4}_\d{2}_\d{2}_\d{4}_nothing_changed\.py", path.name)
    body = path.read_text()
    assert f"down_revision: str | None = '{head}'" in body
    assert "op." not in body.split("def upgrade")[1]  # no operations, up or down


def test_upgrade_to_raw_signals_keeps_old_chunks_loadable(tmp_path):
    """Chunks stored before revision 0005 (no gyro/acc columns) load after the upgrade with
    empty raw signals, and new chunks next to them keep theirs."""
    import numpy as np
    from gaitdash.storage import make_engine, session_factory, unit_of_work
    from gaitdash.storage.repositories import PatientRepo, SessionRepo, TrialRepo, UserRepo

    from tests.helpers.storage_samples import SENSORS, make_chunk

    path = tmp_path / "old.db"
    url = sqlite_url(path)
    migrate.upgrade(url)
    eng = make_engine(url)
    with unit_of_work(session_factory(eng)) as s:
        user = UserRepo(s).create("old", "argon2-hash", role="clinician")
        pat = PatientRepo(s).create("Old Example", identifier="P-old")
        sess = SessionRepo(s).create(pat.id, user.id, "simulator")
        trial = TrialRepo(s).create(sess.id, sensors=SENSORS, sampling_rate_hz=100)
        TrialRepo(s).append_chunk(trial.id, 0, *make_chunk(0))
        trial_id = trial.id
    eng.dispose()
    migrate.downgrade(url, "0004")  # the schema (and chunk) as an older server stored it
    with sqlite3.connect(path) as c:
        cols = {r[1] for r in c.execute("PRAGMA table_info(sample_chunks)")}
    assert "gyro" not in cols and "acc" not in cols
    migrate.upgrade(url)
    eng = make_engine(url)
    try:
        with unit_of_work(session_factory(eng)) as s:
            old = TrialRepo(s).load_samples(trial_id)
            assert old.time_s.shape == (100,) and old.gyro == {} and old.acc == {}
            t, q = make_chunk(1)
            g = {"left_foot": np.ones((100, 3))}
            TrialRepo(s).append_chunk(trial_id, 1, t, q, gyro=g)
        with unit_of_work(session_factory(eng)) as s:
            both = TrialRepo(s).load_samples(trial_id)
    finally:
        eng.dispose()
    assert both.time_s.shape == (200,) and list(both.gyro) == ["left_foot"]
    assert np.isnan(both.gyro["left_foot"][:100]).all()
    assert (both.gyro["left_foot"][100:] == 1.0).all()
