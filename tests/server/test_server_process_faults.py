"""Faults against a real ``gaitdash serve``: the database locked by another program while a
trial records, the server killed during it, and a storm of wrong-password logins. Nothing
that arrived is lost, and the clinician is told about storage problems in words."""

import asyncio
import concurrent.futures
import json
import sqlite3
import threading
import time

import httpx
import numpy as np
import websockets
from gaitdash.testing.procs import Server
from gaitdash.testing.sessions import calibrate, login, open_session


class StatusListener(threading.Thread):
    """Collects the live ``status`` messages of a session (what the page shows)."""

    def __init__(self, url):
        super().__init__(daemon=True)
        self.url, self.messages, self.stop = url, [], threading.Event()

    def run(self):
        async def listen():
            async with websockets.connect(self.url) as ws:
                while not self.stop.is_set():
                    try:
                        msg = json.loads(await asyncio.wait_for(ws.recv(), timeout=0.5))
                    except TimeoutError:
                        continue
                    except websockets.ConnectionClosed:
                        return
                    if msg["type"] == "status":
                        self.messages.append(msg)

        asyncio.run(listen())


def _recording_session(c, h):
    sid = open_session(c, {"driver": "simulator"}, h, patient="Faults")["id"]
    calibrate(c, sid, h)
    tid = c.post(f"/api/sessions/{sid}/trials", headers=h).json()["id"]
    return sid, tid


def _samples(c, h, tid):
    """The stored trial as exported: times (s) and whether every sensor is present per row."""
    text = c.get(f"/api/trials/{tid}/recording.csv", headers=h).text
    rows = [line for line in text.splitlines() if line and not line.startswith("#")]
    data = np.genfromtxt(rows[1:], delimiter=",")
    return data[:, 0], np.isfinite(data[:, 1:]).all(axis=1)


def test_kill_9_while_the_database_is_locked_keeps_the_spilled_samples(tmp_path):
    """The database is locked by another program for 9 s; the server is killed at its end.
    The samples of the locked stretch were spilled beside the database and are merged at
    the next start: the trial loses at most the last second."""
    srv = Server(tmp_path / "data").start()
    try:
        c = httpx.Client(base_url=srv.url, timeout=30)
        h, tok = login(c)
        sid, tid = _recording_session(c, h)
        t_start = time.monotonic()
        listener = StatusListener(
            srv.url.replace("http", "ws") + f"/api/sessions/{sid}/live?token={tok}"
        )
        listener.start()
        time.sleep(2)
        locker = sqlite3.connect(srv.data_dir / "gaitdash.db", timeout=30, isolation_level=None)
        locker.execute("BEGIN EXCLUSIVE")
        try:
            time.sleep(9)
            # a read is still answered (its audit entry waits in memory); a change is
            # refused in words, not a 500
            read = c.get(f"/api/sessions/{sid}", headers=h, timeout=30)
            busy = c.post("/api/patients", json={"name": "Bob Example"}, headers=h, timeout=30)
            recorded_s = time.monotonic() - t_start
        finally:
            srv.kill9()
            locker.execute("ROLLBACK")
            locker.close()
            listener.stop.set()
    finally:
        if srv.proc.poll() is None:
            srv.kill9()
    assert read.status_code == 200, read.text
    assert read.json()["id"] == sid
    assert busy.status_code == 503, busy.text
    assert "busy" in busy.json()["detail"]
    storage = [m["storage"] for m in listener.messages if m["storage"] is not None]
    assert storage, "the page was never told about the storage problem"
    assert storage[-1]["kept"] == "on disk" and storage[-1]["buffered_s"] > 5, storage[-1]
    assert storage[-1]["message"].startswith("storage problem:")
    assert list((srv.data_dir / "spill").glob("trial-*.chunks"))

    srv2 = Server(srv.data_dir).start()
    try:
        c = httpx.Client(base_url=srv2.url, timeout=60)
        h, _ = login(c, first=False)
        trial = next(
            t for t in c.get(f"/api/sessions/{sid}", headers=h).json()["trials"] if t["id"] == tid
        )
        assert trial["state"] == "interrupted"
        assert not list((srv.data_dir / "spill").glob("trial-*.chunks"))  # merged
        t, ok = _samples(c, h, tid)
        trial_t = t[t > t[0] + 5.5]  # after the calibration window (and its gap)
        assert ok.all()
        assert np.diff(trial_t).max() < 0.015, "a gap in the stored trial"
        assert trial["n_samples"] >= (recorded_s - 1.5) * 100, (trial, recorded_s)
    finally:
        srv2.stop()


def test_a_login_storm_during_a_trial_costs_no_sample_and_no_storage_problem(tmp_path):
    """40 simultaneous wrong-password logins while a trial records: logins must not hold the
    database's write lock while hashing, so the trial's writes never stall."""
    srv = Server(tmp_path / "data").start()
    try:
        c = httpx.Client(base_url=srv.url, timeout=60)
        h, _ = login(c)
        sid, tid = _recording_session(c, h)
        time.sleep(1.5)
        problems = []

        def wrong_login(i):
            with httpx.Client(base_url=srv.url, timeout=60) as ci:
                return ci.post(
                    "/api/auth/token", data={"username": "admin", "password": f"guess {i}"}
                ).status_code

        t_start = time.monotonic()
        with concurrent.futures.ThreadPoolExecutor(40) as pool:
            futures = [pool.submit(wrong_login, i) for i in range(40)]
            while not all(f.done() for f in futures):
                live = c.get(f"/api/sessions/{sid}", headers=h).json()["live"]
                if live["storage"] is not None:
                    problems.append(live["storage"])
                time.sleep(0.2)
            codes = [f.result() for f in futures]
        storm_s = time.monotonic() - t_start
        time.sleep(1.0)
        r = c.post(f"/api/trials/{tid}/stop", headers=h, timeout=60)
        assert r.status_code == 200, r.text
        t, ok = _samples(c, h, tid)
    finally:
        srv.stop()
    assert set(codes) <= {401, 429}, codes
    assert not problems, f"storage stalled during the storm ({storm_s:.1f} s): {problems[:2]}"
    trial_t = t[t > t[0] + 5.5]
    assert ok.all() and np.diff(trial_t).max() < 0.015
