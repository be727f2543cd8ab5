"""A session's own process killed, frozen, or one too many (the API and the samples outlive it),
against a real ``gaitdash serve`` whose sessions run in real child processes, with real signals.

- killed: ``kill -9`` of a recording session's process: within 2 s the session says closed with
  the reason, the trial is *interrupted* with its samples up to the kill, its analysis works,
  and the patient's next session records.
- frozen: ``SIGSTOP`` of a recording session's process: Stop answers within its bound (10 s) in
  words, and after 20 s without a message the process is killed and the trial interrupted.
- one too many: ``GAITDASH_MAX_LIVE_SESSIONS=2``: the third session is 503 in words; closing one (or
  one dying) lets a new one start; every session process is the OOM killer's first choice.

Timing-sensitive: the bounds checked are the server's (2 s, 10 s, 20 s) plus margins for a
loaded 2-core machine (the detection within 2 s is polled every 0.1 s; the Stop answer may
take up to 13 s; the kill after the grace up to 20 + 1 + 6 s after the freeze).
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import sqlite3
import time

import httpx
from gaitdash.services.capacity import REALTIME_NICE
from gaitdash.testing.procs import (
    Server,
    new_session_process,
    oom_score_adj,
    session_processes,
    thread_niceness,
    wait_no_session_processes,
)
from gaitdash.testing.sessions import calibrate, login, wait_state

RATE_HZ = 100  # the simulator's rate


def _open(c, h, patient_id: int, server_pid: int) -> tuple[int, int]:
    """A new simulator session: (session id, its process's pid)."""
    before = session_processes(server_pid)
    r = c.post(
        f"/api/patients/{patient_id}/sessions",
        json={"device": {"driver": "simulator"}},
        headers=h,
    )
    assert r.status_code == 201, r.text
    return r.json()["id"], new_session_process(server_pid, before)


def _record(c, h, sid: int) -> int:
    """Calibrate, accept and start a trial; its id."""
    calibrate(c, sid, h, timeout=30)
    r = c.post(f"/api/sessions/{sid}/trials", headers=h)
    assert r.status_code == 201, r.text
    return r.json()["id"]


def _trial(c, h, sid: int, tid: int) -> dict:
    st = c.get(f"/api/sessions/{sid}", headers=h).json()
    return st, next(t for t in st["trials"] if t["id"] == tid)


def _wait_interrupted(c, h, sid, tid, deadline: float) -> tuple[dict, dict, float]:
    """Poll until the live session is closed and the trial interrupted; (session, trial,
    time.monotonic() when seen)."""
    while True:
        st, trial = _trial(c, h, sid, tid)
        if st.get("live", {}).get("state") == "closed" and trial["state"] == "interrupted":
            return st, trial, time.monotonic()
        if time.monotonic() > deadline:
            raise AssertionError(f"not interrupted in time: {st.get('live')}, {trial}")
        time.sleep(0.1)


def _audit(data_dir, action: str) -> list[dict]:
    db = sqlite3.connect(f"file:{data_dir / 'gaitdash.db'}?mode=ro", uri=True)
    try:
        rows = db.execute(
            "SELECT entity_id, detail FROM audit_log WHERE action = ?", (action,)
        ).fetchall()
    finally:
        db.close()
    return [{"entity_id": e, **json.loads(d)} for e, d in rows]


def _gone(pid: int) -> bool:
    """The process has ended (gone, or a zombie not reaped yet)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] in ("Z", "X")
    except FileNotFoundError:
        return True


def _close_all(c, h, sids) -> None:
    for sid in sids:
        r = c.post(f"/api/sessions/{sid}/close", headers=h)
        assert r.status_code in (200, 409), r.text


def test_kill_9_of_a_recording_session_process(server):
    """Killed: the API notices the dead child within 2 s, keeps its walk as interrupted, and the
    patient's next session records."""
    c = httpx.Client(base_url=server.url, timeout=60)
    h, _ = login(c)
    pid = c.post("/api/patients", json={"name": "Killed"}, headers=h).json()["id"]
    sids = []
    try:
        sid, child = _open(c, h, pid, server.proc.pid)
        sids.append(sid)
        tid = _record(c, h, sid)
        t_start = time.monotonic()
        time.sleep(8)
        os.kill(child, signal.SIGKILL)
        t_kill = time.monotonic()
        recorded_s = t_kill - t_start

        st, trial, seen = _wait_interrupted(c, h, sid, tid, t_kill + 2.0)
        print(f"killed: kill -9 noticed and the walk kept in {seen - t_kill:.2f} s (bound 2 s)")
        assert seen - t_kill <= 2.0
        detail = st["live"]["detail"]
        assert "the acquisition process stopped unexpectedly" in detail, detail
        assert "the walk is kept up to" in detail, detail
        # stored up to the kill: at most the last second's chunk (and one in flight) lost
        assert (recorded_s - 2.5) * RATE_HZ <= trial["n_samples"] <= (recorded_s + 0.5) * RATE_HZ
        [entry] = [e for e in _audit(server.data_dir, "trial.interrupted")]
        assert entry["entity_id"] == str(tid)
        assert "stopped unexpectedly" in entry["reason"] and "killed" in entry["reason"]
        assert entry["n_samples"] == trial["n_samples"]
        assert recorded_s - 2.5 <= entry["kept_s"] <= recorded_s + 0.5

        r = c.post(f"/api/trials/{tid}/stop", headers=h)  # said in words, not "not recording"
        assert r.status_code == 409 and "stopped unexpectedly" in r.json()["detail"], r.text
        r = c.post(f"/api/sessions/{sid}/calibration", headers=h)
        assert r.status_code == 409 and "start a new session" in r.json()["detail"], r.text
        a = c.get(f"/api/trials/{tid}/analysis", headers=h)
        assert a.status_code == 200, a.text
        assert a.json()["sides"]["right"]["cycles"] >= 2

        # the dead session blocks nothing: the patient's next session records
        sid2, _child2 = _open(c, h, pid, server.proc.pid)
        sids.append(sid2)
        tid2 = _record(c, h, sid2)
        time.sleep(3)
        r = c.post(f"/api/trials/{tid2}/stop", headers=h)
        assert r.status_code == 200, r.text
        _, trial2 = _trial(c, h, sid2, tid2)
        assert trial2["state"] == "stopped" and trial2["n_samples"] >= 2 * RATE_HZ
    finally:
        _close_all(c, h, sids)
        wait_no_session_processes(server.proc.pid)


def test_kill_9_while_the_database_is_locked_merges_the_spill_file(server):
    """Killed with a storage problem: the database is locked by another program, the session's
    process spills its chunks beside it and is killed; once the lock goes, the API merges
    that trial's spill file and keeps the whole walk as interrupted, without a restart."""
    c = httpx.Client(base_url=server.url, timeout=60)
    h, _ = login(c)
    pid = c.post("/api/patients", json={"name": "Spilled"}, headers=h).json()["id"]
    sid, child = _open(c, h, pid, server.proc.pid)
    try:
        tid = _record(c, h, sid)
        t_start = time.monotonic()
        time.sleep(2)
        locker = sqlite3.connect(server.data_dir / "gaitdash.db", timeout=30, isolation_level=None)
        locker.execute("BEGIN EXCLUSIVE")
        try:
            time.sleep(9)  # past the 5 s busy timeout: the chunks go to the spill file
            spill = server.data_dir / "spill" / f"trial-{tid}.chunks"
            assert spill.exists()
            os.kill(child, signal.SIGKILL)
            recorded_s = time.monotonic() - t_start
            time.sleep(1)
        finally:
            locker.execute("ROLLBACK")
            locker.close()
        t_free = time.monotonic()
        st, trial, seen = _wait_interrupted(c, h, sid, tid, t_free + 8.0)
        print(f"killed, spilled: the walk kept {seen - t_free:.2f} s after the lock went")
        assert not spill.exists()  # merged, then removed
        assert (recorded_s - 2.5) * RATE_HZ <= trial["n_samples"] <= (recorded_s + 0.5) * RATE_HZ
        [entry] = _audit(server.data_dir, "trial.interrupted")
        assert entry["spilled_chunks_merged"] >= 5, entry
        assert "the walk is kept up to" in st["live"]["detail"]
        assert st["live"]["storage"] is None  # no "do not close the server" left behind
    finally:
        _close_all(c, h, [sid])
        wait_no_session_processes(server.proc.pid)


def test_frozen_session_process(server):
    """Frozen: Stop answers within its bound whatever the child does; a child silent for 20 s is
    killed and its walk kept as interrupted."""
    c = httpx.Client(base_url=server.url, timeout=60)
    h, _ = login(c)
    pid = c.post("/api/patients", json={"name": "Frozen"}, headers=h).json()["id"]
    sid, child = _open(c, h, pid, server.proc.pid)
    try:
        tid = _record(c, h, sid)
        t_start = time.monotonic()
        time.sleep(6)
        os.kill(child, signal.SIGSTOP)
        t_freeze = time.monotonic()
        recorded_s = t_freeze - t_start

        t0 = time.monotonic()
        r = c.post(f"/api/trials/{tid}/stop", headers=h)
        waited = time.monotonic() - t0
        assert r.status_code == 503, r.text
        assert r.json()["error"] == "session_not_answering"
        assert "the session's acquisition process does not answer" in r.json()["detail"]
        print(f"frozen: Stop answered {r.status_code} in {waited:.1f} s (bound 10 s)")
        assert 9.0 <= waited <= 13.0, waited  # the stated bound, 10 s
        t0 = time.monotonic()
        assert c.get("/api/health").status_code == 200  # the API itself answers at once
        assert time.monotonic() - t0 < 2.0

        # 20 s without a message from the child: killed, the walk kept as interrupted
        st, trial, seen = _wait_interrupted(c, h, sid, tid, t_freeze + 20 + 1 + 6)
        print(f"frozen: the frozen process killed, its walk kept, {seen - t_freeze:.1f} s after")
        assert seen - t_freeze >= 19.0  # not before the grace
        assert _gone(child)
        detail = st["live"]["detail"]
        assert "did not answer" in detail and "the walk is kept up to" in detail, detail
        assert (recorded_s - 2.5) * RATE_HZ <= trial["n_samples"] <= (recorded_s + 0.5) * RATE_HZ
        a = c.get(f"/api/trials/{tid}/analysis", headers=h)
        assert a.status_code == 200, a.text
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.kill(child, signal.SIGCONT)
        _close_all(c, h, [sid])
        wait_no_session_processes(server.proc.pid)


def test_every_command_to_a_frozen_process_answers_in_time(server):
    """Frozen: calibrate answers 503 within its 10 s bound, close within 15 s (then the frozen
    process is killed, and a walk it had not stored is kept as interrupted)."""
    c = httpx.Client(base_url=server.url, timeout=60)
    h, _ = login(c)
    pid = c.post("/api/patients", json={"name": "Frozen twice"}, headers=h).json()["id"]
    sid1, child1 = _open(c, h, pid, server.proc.pid)
    sid2, child2 = _open(c, h, pid, server.proc.pid)
    try:
        tid = _record(c, h, sid1)
        time.sleep(4)
        os.kill(child1, signal.SIGSTOP)
        os.kill(child2, signal.SIGSTOP)

        t0 = time.monotonic()
        r = c.post(f"/api/sessions/{sid2}/calibration", headers=h)
        waited = time.monotonic() - t0
        print(f"frozen: calibrate answered {r.status_code} in {waited:.1f} s (bound 10 s)")
        assert r.status_code == 503 and r.json()["error"] == "session_not_answering", r.text
        assert "the calibration got no reply within 10 s" in r.json()["detail"]
        assert 9.0 <= waited <= 13.0

        t0 = time.monotonic()
        r = c.post(f"/api/sessions/{sid1}/close", headers=h)
        waited = time.monotonic() - t0
        print(f"frozen: close of a recording session answered in {waited:.1f} s (bound 15 s)")
        assert r.status_code == 200, r.text
        assert 14.0 <= waited <= 19.0
        assert _gone(child1)
        _, trial = _trial(c, h, sid1, tid)
        assert trial["state"] == "interrupted" and trial["n_samples"] >= 2 * RATE_HZ
        [entry] = _audit(server.data_dir, "trial.interrupted")
        assert "closed before" in entry["reason"], entry
    finally:
        for child in (child1, child2):
            with contextlib.suppress(ProcessLookupError):
                os.kill(child, signal.SIGCONT)
        _close_all(c, h, [sid1, sid2])
        wait_no_session_processes(server.proc.pid)


def test_live_session_cap_and_oom_score(tmp_path):
    """One too many: at most GAITDASH_MAX_LIVE_SESSIONS live sessions, the next one 503 in words;
    every session process volunteers to the OOM killer first."""
    srv = Server(tmp_path / "data", env={"GAITDASH_MAX_LIVE_SESSIONS": "2"}).start()
    c = httpx.Client(base_url=srv.url, timeout=60)
    sids: list[int] = []
    h, _ = login(c)
    try:
        pid = c.post("/api/patients", json={"name": "Many"}, headers=h).json()["id"]
        sid1, child1 = _open(c, h, pid, srv.proc.pid)
        sid2, child2 = _open(c, h, pid, srv.proc.pid)
        sids += [sid1, sid2]
        for child in (child1, child2):
            assert oom_score_adj(child) == 500
        assert oom_score_adj(srv.proc.pid) < 500  # the API is never the first choice
        if os.geteuid() == 0:  # allowed to raise its priority: every thread runs raised
            for proc in (child1, child2, srv.proc.pid):
                assert thread_niceness(proc) == {REALTIME_NICE}, (proc, thread_niceness(proc))
        n_sessions = len(c.get(f"/api/patients/{pid}/sessions", headers=h).json())

        r = c.post(
            f"/api/patients/{pid}/sessions", json={"device": {"driver": "simulator"}}, headers=h
        )
        assert r.status_code == 503, r.text
        assert r.json() == {
            "error": "too_many_sessions",
            "detail": "2 live sessions are open, the most this server takes: close one first",
        }
        # refused before anything was made: no session row, no process
        assert len(c.get(f"/api/patients/{pid}/sessions", headers=h).json()) == n_sessions
        assert len(session_processes(srv.proc.pid)) == 2

        assert c.post(f"/api/sessions/{sid1}/close", headers=h).status_code == 200
        sids.remove(sid1)
        sid3, _ = _open(c, h, pid, srv.proc.pid)
        sids.append(sid3)

        # a session whose process died does not count either
        os.kill(child2, signal.SIGKILL)
        wait_state(c, sid2, ("closed",), h, timeout=5)
        sid4, _ = _open(c, h, pid, srv.proc.pid)
        sids.append(sid4)
    finally:
        _close_all(c, h, sids)
        wait_no_session_processes(srv.proc.pid)
        srv.stop()
