"""The same migrations and repositories on a real PostgreSQL server, when one is offered.

Runs only when ``GAITDASH_TEST_POSTGRES_URL`` names a database this test may empty
(e.g. ``postgresql+psycopg://gaitdash@127.0.0.1:5432/gaitdash_test``) and its driver is
installed; skipped otherwise (the project does not depend on a PostgreSQL driver).
"""

from __future__ import annotations

import os
from datetime import UTC, datetime, timedelta, timezone

import numpy as np
import pytest
from gaitdash.storage import (
    DuplicateIdentifier,
    make_engine,
    migrate,
    session_factory,
    unit_of_work,
)
from gaitdash.storage.repositories import (
    AuditRepo,
    PatientRepo,
    SessionRepo,
    TrialRepo,
    UserRepo,
)
from sqlalchemy import text
from sqlalchemy.exc import DBAPIError

from tests.helpers.storage_samples import SENSORS, make_chunk

URL = os.environ.get("GAITDASH_TEST_POSTGRES_URL")
pytestmark = pytest.mark.skipif(not URL, reason="GAITDASH_TEST_POSTGRES_URL is not set")


@pytest.fixture
def pg_url():
    if migrate.current(URL) is not None:
        migrate.downgrade(URL, "base")
    migrate.upgrade(URL)
    yield URL
    migrate.downgrade(URL, "base")


def test_postgresql_migrations_repositories_and_chunks(pg_url):
    migrate.check(pg_url)  # no drift on PostgreSQL either
    engine = make_engine(pg_url)
    factory = session_factory(engine)
    try:
        at = datetime(2026, 12, 13, 14, 0, tzinfo=timezone(timedelta(hours=2)))
        with unit_of_work(factory) as s:
            uid = UserRepo(s).create("Clin", "h").id
            pid = PatientRepo(s).create("Øystein Ødegaard", identifier="MRN-1").id
            with pytest.raises(DuplicateIdentifier):
                PatientRepo(s).create("Other", identifier="MRN-1")
            PatientRepo(s).archive(pid, at=at)
            sid = SessionRepo(s).create(pid, uid, "simulator").id
            tid = TrialRepo(s).create(sid, sensors=SENSORS, sampling_rate_hz=100).id
        for seq in range(3):
            with unit_of_work(factory) as s:
                TrialRepo(s).append_chunk(tid, seq, *make_chunk(seq))
        with unit_of_work(factory) as s:
            AuditRepo(s).append("patient.read", user_id=uid, entity="patient", entity_id=pid)
            assert TrialRepo(s).mark_interrupted_on_startup() == [tid]
        with factory() as s:
            p = PatientRepo(s).list("ødegaard", include_archived=True)[0]
            assert p.archived_at == at and p.archived_at.tzinfo is UTC
            assert PatientRepo(s).list("mrn-1", include_archived=True)[0].id == pid
            time_s, quats = TrialRepo(s).load_samples(tid)
            assert TrialRepo(s).require(tid).state == "interrupted"
        expected = [make_chunk(k) for k in range(3)]
        assert time_s.tobytes() == np.concatenate([t for t, _ in expected]).tobytes()
        assert (
            quats["pelvis"].tobytes()
            == np.concatenate([q["pelvis"] for _, q in expected]).tobytes()
        )
        for sql in (
            "UPDATE audit_log SET action = 'x'",
            "DELETE FROM audit_log",
            "TRUNCATE audit_log",
        ):
            with pytest.raises(DBAPIError, match="append-only"), engine.begin() as conn:
                conn.execute(text(sql))
    finally:
        engine.dispose()
