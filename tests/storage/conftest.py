"""Storage fixtures: real SQLite files in tmp_path, schema built by running the migrations.

The migrations run once per test session into a template file; each test gets a copy of it
(a plain file copy is safe: the template's engine is disposed, so its WAL is checkpointed
and gone).
"""

from __future__ import annotations

import shutil
from datetime import UTC, datetime
from pathlib import Path

import pytest
from gaitdash.storage import make_engine, migrate, session_factory, sqlite_url, unit_of_work
from gaitdash.storage.repositories import PatientRepo, SessionRepo, UserRepo


@pytest.fixture(scope="session")
def migrated_template(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("template") / "template.db"
    migrate.upgrade(sqlite_url(path))
    assert not Path(str(path) + "-wal").exists()
    return path


@pytest.fixture
def db_path(tmp_path, migrated_template) -> Path:
    path = tmp_path / "gaitdash.db"
    shutil.copyfile(migrated_template, path)
    return path


@pytest.fixture
def db_url(db_path) -> str:
    return sqlite_url(db_path)


@pytest.fixture
def engine(db_url):
    eng = make_engine(db_url)
    yield eng
    eng.dispose()


@pytest.fixture
def factory(engine):
    return session_factory(engine)


@pytest.fixture
def uow(factory):
    """``with uow() as s:`` one committed unit of work."""
    return lambda: unit_of_work(factory)


@pytest.fixture
def seeded(uow) -> dict[str, int]:
    """A clinician, a patient and an open session; their ids."""
    with uow() as s:
        user = UserRepo(s).create("dr.gait", "argon2-hash", role="clinician")
        patient = PatientRepo(s).create("Ada Example", identifier="MRN-1", affected_side="right")
        session = SessionRepo(s).create(
            patient.id,
            user.id,
            "simulator",
            device_options={"seed": 1},
            started_at=datetime(2026, 12, 13, 9, 0, tzinfo=UTC),
        )
        return {"user_id": user.id, "patient_id": patient.id, "session_id": session.id}
