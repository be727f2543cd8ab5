"""Backups with SQLite's online backup API while another thread keeps writing."""

from __future__ import annotations

import sqlite3
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from gaitdash.storage import (
    MigrationError,
    make_engine,
    migrate,
    session_factory,
    sqlite_url,
    unit_of_work,
)
from gaitdash.storage.repositories import TrialRepo

from tests.helpers.storage_samples import SENSORS, make_chunk


def _check_backup(path: Path, trial_id: int) -> int:
    """Open a backup, check it is whole and self-consistent; return its number of chunks."""
    assert not Path(str(path) + "-wal").exists()
    with sqlite3.connect(path) as c:
        assert c.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        assert c.execute("PRAGMA journal_mode").fetchone()[0] == "delete"
    url = sqlite_url(path)
    migrate.check(url)  # same schema, at head
    engine = make_engine(url)
    try:
        with session_factory(engine, read_only=True)() as s:
            repo = TrialRepo(s)
            trial = repo.require(trial_id)
            time_s, quats = repo.load_samples(trial_id)
            n_chunks = repo.chunk_count(trial_id)
    finally:
        engine.dispose()
    # n_samples is updated in the same transaction as each chunk: a torn copy would disagree
    assert trial.n_samples == time_s.size == 100 * n_chunks
    expected = [make_chunk(k) for k in range(n_chunks)]
    if n_chunks:
        assert time_s.tobytes() == np.concatenate([t for t, _ in expected]).tobytes()
        assert (
            quats["pelvis"].tobytes()
            == np.concatenate([q["pelvis"] for _, q in expected]).tobytes()
        )
    return n_chunks


def test_backup_while_another_thread_writes(tmp_path, db_path, db_url, uow, seeded):
    with uow() as s:
        trial_id = (
            TrialRepo(s).create(seeded["session_id"], sensors=SENSORS, sampling_rate_hz=100).id
        )
    total = 150
    errors: list[BaseException] = []
    progress = {"seq": -1}

    def writer() -> None:
        engine = make_engine(db_url)
        factory = session_factory(engine)
        try:
            for seq in range(total):
                with unit_of_work(factory) as s:
                    TrialRepo(s).append_chunk(trial_id, seq, *make_chunk(seq))
                progress["seq"] = seq
        except BaseException as exc:  # reported below
            errors.append(exc)
        finally:
            engine.dispose()

    thread = threading.Thread(target=writer)
    thread.start()
    counts = []
    try:
        while progress["seq"] < 5 and thread.is_alive():
            time.sleep(0.005)
        k = 0
        while thread.is_alive():
            out = migrate.backup(db_path, tmp_path / "backups" / f"b{k}.db")
            counts.append(_check_backup(out, trial_id))
            k += 1
    finally:
        thread.join()
    assert errors == []  # the writer was never blocked into failing
    assert any(0 < c < total for c in counts), counts  # at least one copy taken mid-recording
    assert counts == sorted(counts)
    final = migrate.backup(db_path, tmp_path / "final.db")
    assert _check_backup(final, trial_id) == total
    assert not list(tmp_path.rglob("*.partial"))


def test_backup_of_a_database_nobody_has_open(tmp_path, db_path, seeded):
    out = migrate.backup(db_path, tmp_path / "copy.db")
    with sqlite3.connect(out) as c:
        assert c.execute("SELECT count(*) FROM patients").fetchone()[0] == 1


def test_backup_refuses_to_overwrite_its_source_or_copy_nothing(tmp_path, db_path):
    with pytest.raises(MigrationError, match="cannot overwrite"):
        migrate.backup(db_path, db_path)
    with pytest.raises(MigrationError, match="no database file"):
        migrate.backup(tmp_path / "missing.db", tmp_path / "out.db")
