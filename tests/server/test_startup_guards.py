"""Start-up guards with real ``gaitdash`` processes on real SQLite files: one server per data
directory, and no start on an empty, foreign or damaged database file."""

import hashlib
import os
import shutil

import httpx
import pytest
from gaitdash.storage import make_engine, session_factory, sqlite_url, unit_of_work
from gaitdash.storage.repositories import PatientRepo, SessionRepo, TrialRepo, UserRepo
from gaitdash.testing.procs import Server, gaitdash


def _one_error_line(err: str, *words: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("error: "), err
    assert "Traceback" not in err
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]


def _recording_trial(db) -> int:
    """A trial in state 'recording', as a live server has it."""
    engine = make_engine(sqlite_url(db))
    try:
        with unit_of_work(session_factory(engine)) as s:
            user = UserRepo(s).create("clin", "not-a-real-hash", role="clinician")
            patient = PatientRepo(s).create("Ada Example")
            visit = SessionRepo(s).create(patient.id, user.id, "simulator")
            return TrialRepo(s).create(visit.id, sensors=["pelvis"], sampling_rate_hz=100).id
    finally:
        engine.dispose()


def _trial_state(db, trial_id) -> str:
    engine = make_engine(sqlite_url(db))
    try:
        with unit_of_work(session_factory(engine, read_only=True)) as s:
            return TrialRepo(s).require(trial_id).state
    finally:
        engine.dispose()


def _digest(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_a_second_server_on_the_same_data_dir_leaves_the_live_trial_alone(tmp_path):
    data = tmp_path / "data"
    first = Server(data).start()
    try:
        db = data / "gaitdash.db"
        trial = _recording_trial(db)

        second = Server(data)
        second.spawn()
        status, out, err = second.finish()
        assert status == 2, (out, err)
        line = _one_error_line(err, f"PID {first.proc.pid}", str(data.resolve()))
        assert "stop it first" in line
        assert (data / "gaitdash.lock").read_text().strip() == str(first.proc.pid)

        r = gaitdash("db", "upgrade", "--data-dir", data)
        assert r.returncode == 2, r
        _one_error_line(r.stderr, f"PID {first.proc.pid}")

        # adding an account while the server runs is fine, and touches no trial
        r = gaitdash(
            "users", "add", "nurse", "--data-dir", data, "--password-stdin", stdin="long password\n"
        )
        assert r.returncode == 0, r
        assert _trial_state(db, trial) == "recording"
        # an offline report beside the server: whatever it says, the live trial stays live
        r = gaitdash("report", "1", "--out", tmp_path / "r.pdf", "--data-dir", data)
        assert "Traceback" not in r.stderr, r
        assert _trial_state(db, trial) == "recording"
        tok = httpx.post(
            first.url + "/api/auth/token", data={"username": "nurse", "password": "long password"}
        )
        assert tok.status_code == 200, tok.text
    finally:
        first.kill9()  # a crash: the kernel drops the lock, the PID file stays behind

    restarted = Server(data).start()
    try:
        assert _trial_state(db, trial) == "interrupted"
        assert (data / "gaitdash.lock").read_text().strip() == str(restarted.proc.pid)
    finally:
        restarted.stop()


def test_two_data_dirs_cannot_share_one_database_file(tmp_path):
    url = sqlite_url(tmp_path / "shared" / "clinic.db")
    (tmp_path / "shared").mkdir()
    first = Server(tmp_path / "a", "--database-url", url).start()
    try:
        second = Server(tmp_path / "b", "--database-url", url)
        second.spawn()
        status, out, err = second.finish()
        assert status == 2, (out, err)
        _one_error_line(err, f"PID {first.proc.pid}", str(tmp_path / "shared" / "clinic.db"))
    finally:
        first.stop()


def test_an_empty_database_file_is_refused_unless_init(tmp_path):
    data = tmp_path / "data"
    data.mkdir()
    db = data / "gaitdash.db"
    db.touch()
    s = Server(data)
    s.spawn()
    status, out, err = s.finish()
    assert status == 2, (out, err)
    _one_error_line(err, str(db), "empty", "--init", "gaitdash backup")
    assert db.stat().st_size == 0  # untouched: nobody could create a first administrator

    for args in (("db", "upgrade"), ("users", "add", "eve", "--password-stdin")):
        r = gaitdash(*args, "--data-dir", data, stdin="long password\n")
        assert r.returncode == 2, r
        _one_error_line(r.stderr, "empty", "--init")
    assert db.stat().st_size == 0

    s = Server(data, "--init").start()
    try:
        answer = httpx.get(s.url + "/api/auth/setup").json()
        assert answer == {"needs_setup": True, "code_needed": False}
    finally:
        s.stop()
    s = Server(data).start()  # a built database needs no --init afterwards
    s.stop()


def test_a_database_file_of_another_program_is_refused(tmp_path):
    import sqlite3

    data = tmp_path / "data"
    data.mkdir()
    db = data / "gaitdash.db"
    with sqlite3.connect(db) as conn:
        conn.execute("CREATE TABLE invoices (id INTEGER PRIMARY KEY)")
    conn.close()
    r = gaitdash("db", "upgrade", "--data-dir", data)
    assert r.returncode == 2, r
    _one_error_line(r.stderr, "not a gaitdash database", "invoices", "--init")


def _built_database(tmp_path):
    """A real gaitdash database with a few MB of samples, closed (no -wal file)."""
    import numpy as np

    data = tmp_path / "built"
    r = gaitdash("db", "upgrade", "--data-dir", data)
    assert r.returncode == 0, r
    db = data / "gaitdash.db"
    trial = _recording_trial(db)
    engine = make_engine(sqlite_url(db))
    rng = np.random.default_rng(0)
    try:
        for seq in range(40):
            with unit_of_work(session_factory(engine)) as s:
                t = seq + np.arange(100) / 100
                q = rng.normal(size=(100, 4))
                TrialRepo(s).append_chunk(
                    trial, seq, t, {"pelvis": q / np.linalg.norm(q, axis=1)[:, None]}
                )
    finally:
        engine.dispose()
    assert not (data / "gaitdash.db-wal").exists()
    return db


@pytest.mark.parametrize("damage", ["random bytes", "truncated"])
def test_a_damaged_database_stops_every_command_with_one_line(tmp_path, damage):
    data = tmp_path / "data"
    data.mkdir()
    db = data / "gaitdash.db"
    if damage == "random bytes":
        db.write_bytes(os.urandom(64 * 1024))
    else:
        whole = _built_database(tmp_path).read_bytes()
        db.write_bytes(whole[: len(whole) // 2])
    before = _digest(db)

    s = Server(data)
    s.spawn()
    status, out, err = s.finish()
    assert status == 2, (out, err)
    line = _one_error_line(err, f"the database file {db} is damaged", "gaitdash backup")
    assert "move it away to start afresh" in line

    s = Server(data, "--init")  # --init never builds over a damaged file
    s.spawn()
    assert s.finish()[0] == 2

    commands = [
        ("db", "upgrade"),
        ("users", "add", "eve", "--password-stdin"),
        ("backup", "--out", tmp_path / "copy.db"),
    ]
    for args in commands:
        r = gaitdash(*args, "--data-dir", data, stdin="long password\n")
        assert r.returncode == 2, (args, r)
        _one_error_line(r.stderr, "damaged")
    assert _digest(db) == before
    assert not (tmp_path / "copy.db").exists()


def test_a_moved_database_starts_afresh(tmp_path):
    """The advice of the damaged-file message works: move it away, start again."""
    data = tmp_path / "data"
    data.mkdir()
    (data / "gaitdash.db").write_bytes(os.urandom(4096))
    shutil.move(data / "gaitdash.db", tmp_path / "damaged.db")
    s = Server(data).start()
    s.stop()
