"""Engine and unit of work: pragmas on every connection, transactions, UTC timestamps."""

from __future__ import annotations

import threading
from datetime import UTC, datetime, timedelta, timezone

import pytest
from gaitdash.storage import (
    InvalidValue,
    ReadOnlySession,
    make_engine,
    session_factory,
    unit_of_work,
)
from gaitdash.storage.models import Patient
from gaitdash.storage.repositories import AuditRepo, PatientRepo
from sqlalchemy import text
from sqlalchemy.exc import IntegrityError


def _pragmas(conn) -> dict:
    return {
        p: conn.exec_driver_sql(f"PRAGMA {p}").scalar()
        for p in ("journal_mode", "foreign_keys", "busy_timeout", "synchronous")
    }


def test_every_connection_has_wal_foreign_keys_busy_timeout_and_synchronous_normal(engine):
    conns = [engine.connect() for _ in range(3)]  # three distinct pooled connections
    try:
        for conn in conns:
            assert _pragmas(conn) == {
                "journal_mode": "wal",
                "foreign_keys": 1,
                "busy_timeout": 5000,
                "synchronous": 1,
            }
    finally:
        for conn in conns:
            conn.close()


def test_the_database_file_is_in_wal_mode(db_path, engine):
    with engine.connect() as conn:
        conn.exec_driver_sql("SELECT 1")
    with open(db_path, "rb") as f:
        header = f.read(20)
    assert header[18:20] == b"\x02\x02"  # file format 2 = WAL, persistent in the file


def test_foreign_keys_are_enforced(engine):
    with pytest.raises(IntegrityError, match="FOREIGN KEY"), engine.begin() as conn:
        conn.execute(
            text(
                "INSERT INTO sessions (patient_id, clinician_id, started_at, device_driver,"
                " device_options, sensor_placement, state)"
                " VALUES (999, 999, '2026-01-01 00:00:00', 'sim', '{}', '{}', 'open')"
            )
        )


def test_in_memory_database_works(tmp_path):
    eng = make_engine("sqlite://")
    with eng.connect() as conn:
        assert conn.exec_driver_sql("PRAGMA foreign_keys").scalar() == 1
    eng.dispose()


def test_unit_of_work_commits(uow, factory):
    with uow() as s:
        pid = PatientRepo(s).create("Committed Person").id
    with factory() as s:
        assert PatientRepo(s).get(pid).name == "Committed Person"


def test_unit_of_work_rolls_back_on_error(uow, factory):
    with pytest.raises(RuntimeError), uow() as s:
        PatientRepo(s).create("Rolled Back")
        raise RuntimeError("boom")
    with factory() as s:
        assert PatientRepo(s).list(q="rolled") == []


def test_repositories_never_commit(factory):
    s = factory()
    PatientRepo(s).create("Never Committed")  # flushed (it has an id) but not committed
    s.close()
    with factory() as s2:
        assert PatientRepo(s2).count(q="never") == 0


def test_read_only_sessions_read_but_refuse_to_write(uow, engine):
    with uow() as s:
        pid = PatientRepo(s).create("Read Only").id
    ro = session_factory(engine, read_only=True)
    with ro() as s:
        p = PatientRepo(s).require(pid)
        assert p.name == "Read Only"
        p.notes = "changed"
        with pytest.raises(ReadOnlySession):
            s.flush()


def test_timestamps_are_timezone_aware_utc(uow, factory):
    local = timezone(timedelta(hours=2))
    at = datetime(2026, 12, 13, 14, 30, 0, 123456, tzinfo=local)
    with uow() as s:
        pid = PatientRepo(s).create("Clock Test").id
        PatientRepo(s).archive(pid, at=at)
    with factory() as s:
        p = s.get(Patient, pid)
        assert p.archived_at == at
        assert p.archived_at.tzinfo is UTC
        assert p.archived_at.hour == 12
        assert p.created_at.tzinfo is UTC and p.updated_at.tzinfo is UTC
        stored = s.execute(
            text("SELECT archived_at FROM patients WHERE id = :i"), {"i": pid}
        ).scalar()
        assert stored == "2026-12-13 12:30:00.123456"  # naive UTC text, fixed width


def test_naive_datetimes_are_refused(uow):
    with uow() as s:
        pid = PatientRepo(s).create("Naive").id
        with pytest.raises(InvalidValue, match="timezone-aware"):
            PatientRepo(s).archive(pid, at=datetime(2026, 1, 1))


def test_concurrent_read_then_write_units_of_work_do_not_fail_with_locked(engine, factory):
    """Every write session begins IMMEDIATE: writers queue on the lock instead of failing
    with 'database is locked' when another connection committed after their first read."""
    errors: list[BaseException] = []

    def worker(k: int) -> None:
        try:
            for i in range(25):
                with unit_of_work(factory) as s:
                    repo = AuditRepo(s)
                    n = len(repo.list(limit=None))  # read ...
                    repo.append("test.tick", detail={"worker": k, "i": i, "seen": n})  # ... write
        except BaseException as exc:  # reported below
            errors.append(exc)

    threads = [threading.Thread(target=worker, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    with factory() as s:
        assert len(AuditRepo(s).list(limit=None)) == 100
