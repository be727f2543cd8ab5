"""Imports at once do not pile up memory: one import parses and stores at a
time (the others wait their turn), each is stored whole, and the memory a finished import
freed is handed back to the operating system (three 40 MB imports at once kept ~640 MB of a
server's memory afterwards; ``bench/import_memory.py`` gives the figures)."""

from __future__ import annotations

import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from gaitdash.api.app import create_app
from gaitdash.config import Settings
from gaitdash.formats.recording_csv import write_recording
from gaitdash.lab.simulate import simulate_walk
from gaitdash.services import memory, stored_analysis

PASSWORD = "correct horse"


def _rss_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise AssertionError("no VmRSS")


def test_three_imports_at_once_parse_one_at_a_time(tmp_path, monkeypatch):
    csv = tmp_path / "walk.csv"
    write_recording(csv, simulate_walk(duration_s=20.0, seed=1).recording())
    data = csv.read_bytes()
    running, most = [0], [0]
    lock = threading.Lock()
    parse = stored_analysis.read_uploaded_recording

    def counted(*args, **kwargs):
        with lock:
            running[0] += 1
            most[0] = max(most[0], running[0])
        try:
            time.sleep(0.3)  # long enough for the others to arrive
            return parse(*args, **kwargs)
        finally:
            with lock:
                running[0] -= 1

    from gaitdash.services import sessions as sessions_service

    monkeypatch.setattr(sessions_service, "read_uploaded_recording", counted)
    released = []
    trim = memory.release_memory
    monkeypatch.setattr(memory, "release_memory", lambda: released.append(trim()) or True)
    settings = Settings(data_dir=tmp_path / "data", session_processes=False)
    with TestClient(create_app(settings)) as c:
        c.post("/api/auth/setup", json={"username": "admin", "password": PASSWORD})
        tok = c.post("/api/auth/token", data={"username": "admin", "password": PASSWORD})
        h = {"Authorization": "Bearer " + tok.json()["access_token"]}
        pid = c.post("/api/patients", json={"name": "P"}, headers=h).json()["id"]
        sids = []
        for _ in range(3):
            r = c.post(f"/api/patients/{pid}/sessions", json={}, headers=h)
            sids.append(r.json()["id"])
            c.post(f"/api/sessions/{sids[-1]}/close", headers=h)

        def post(sid):
            files = {"file": ("walk.csv", data)}
            return c.post(f"/api/sessions/{sid}/trials/import", files=files, headers=h)

        with ThreadPoolExecutor(3) as pool:
            answers = list(pool.map(post, sids))
        assert [r.status_code for r in answers] == [201] * 3, [r.text for r in answers]
        assert most[0] == 1, f"{most[0]} imports parsed at once"
        assert len(released) == 3
        stored = {
            t["n_samples"]
            for sid in sids
            for t in c.get(f"/api/sessions/{sid}", headers=h).json()["trials"]
        }
        assert len(stored) == 1 and stored.pop() > 0


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="needs /proc (Linux)")
def test_freed_memory_goes_back_to_the_system():
    blocks = [bytes(2048) + i.to_bytes(4, "little") for i in range(100_000)]  # ~200 MB
    keep = blocks[::1000]  # a few survivors scattered over the heap, as after a real parse
    peak = _rss_mb()
    del blocks
    if not memory.release_memory():
        pytest.skip("this C library has no malloc_trim")
    after = _rss_mb()
    assert keep and after < peak - 100, (peak, after)
