"""End to end against a real uvicorn (``gaitdash serve``) on a free port: a full simulated
session through the API and the live WebSocket; kill -9 the server during a trial, restart,
find the samples."""

import collections
import time

import httpx
import pytest
from gaitdash.testing.procs import Server
from gaitdash.testing.sessions import (
    accept_calibration,
    calibrate,
    login,
    open_session,
    wait_state,
)

from tests.helpers.asynchelp import live_messages, run_async
from tests.helpers.reanalysis import analyze_export


def test_full_simulated_session(server):
    c = httpx.Client(base_url=server.url, timeout=30)
    h, tok = login(c)
    pid = c.post("/api/patients", json={"name": "Walker"}, headers=h).json()["id"]
    r = c.post(
        f"/api/patients/{pid}/sessions",
        json={"device": {"driver": "simulator", "seed": 3}},
        headers=h,
    )
    assert r.status_code == 201, r.text
    sid = r.json()["id"]
    assert r.json()["sensors"][0] == "pelvis" and len(r.json()["sensors"]) == 7
    # a trial before calibration is refused
    assert c.post(f"/api/sessions/{sid}/trials", headers=h).status_code == 409

    assert c.post(f"/api/sessions/{sid}/calibration", headers=h).status_code == 202
    st = wait_state(c, sid, ("calibrated", "calibration_failed"), h)
    assert st["state"] == "calibrated", st["live"]["detail"]
    spread = st["calibration"]["spread_deg"]
    assert set(spread) == set(r.json()["sensors"]) and max(spread.values()) < 2.0
    # checked, not yet accepted by the clinician: no trial
    assert c.post(f"/api/sessions/{sid}/trials", headers=h).status_code == 409
    accept_calibration(c, sid, h)

    r = c.post(f"/api/sessions/{sid}/trials", headers=h)
    assert r.status_code == 201
    tid = r.json()["id"]
    url = f"ws://127.0.0.1:{server.port}/api/sessions/{sid}/live?token={tok}"
    live: dict[str, list[dict]] = collections.defaultdict(list)
    for msg in run_async(live_messages(url, 14, send=({"type": "ping"}, {"type": "teleport"}))):
        live[msg["type"]].append(msg)
    assert live["pong"] and live["error"]  # ping answered, unknown type refused
    rows = sum(len(m["t"]) for m in live["angles"])
    assert rows > 0.8 * 100 * 14, rows  # ~100 Hz of angle rows
    assert 20 < len(live["angles"]) / 14 < 60  # batched at display rate (50/s)
    knee = [v for m in live["angles"] for v in m["angles"]["right_knee_flexion"] if v is not None]
    assert max(knee) > 40  # the simulator walks while recording
    assert live["status"] and all(s["connected"] for s in live["status"][-1]["sensors"])

    r = c.post(f"/api/trials/{tid}/stop", headers=h)
    assert r.status_code == 200 and r.json()["state"] == "stopped"
    a = c.get(f"/api/trials/{tid}/analysis", headers=h).json()
    for side in ("right", "left"):
        assert a["sides"][side]["cycles"] >= 6
        assert 90 < a["sides"][side]["cadence_steps_per_min"] < 130
        assert len(a["curves"][side]["knee_flexion"]["mean"]) == 101

    # the export reproduces the stored analysis with `gaitdash analyze`
    summary = analyze_export(
        c.get(f"/api/trials/{tid}/recording.csv", headers=h).text, server.data_dir.parent
    )
    for side in ("right", "left"):
        assert summary["sides"][side]["cycles"] == a["sides"][side]["cycles"]
        # the export rounds quaternions to 7 decimals: angles agree to ~1e-5 deg
        assert summary["sides"][side]["parameters"]["KFE3"]["mean"] == pytest.approx(
            a["sides"][side]["parameters"]["KFE3"]["mean"], abs=1e-3
        )

    sessions = c.get(f"/api/patients/{pid}/sessions", headers=h).json()
    assert sessions[0]["id"] == sid and sessions[0]["trials"][0]["id"] == tid


def test_kill_9_during_a_trial_keeps_the_samples(tmp_path):
    srv = Server(tmp_path / "data").start()
    try:
        c = httpx.Client(base_url=srv.url, timeout=30)
        h, _ = login(c)
        sid = open_session(c, {"driver": "simulator"}, h, patient="Crash")["id"]
        calibrate(c, sid, h)
        tid = c.post(f"/api/sessions/{sid}/trials", headers=h).json()["id"]
        time.sleep(12)
        recorded_s = 12
    finally:
        srv.kill9()
    srv2 = Server(srv.data_dir).start()
    try:
        c = httpx.Client(base_url=srv2.url, timeout=60)
        h, _ = login(c, first=False)
        st = c.get(f"/api/sessions/{sid}", headers=h).json()
        trial = next(t for t in st["trials"] if t["id"] == tid)
        assert trial["state"] == "interrupted"
        # at most the last second (plus the flush in flight) is lost
        assert trial["n_samples"] >= (recorded_s - 2) * 100, trial
        a = c.get(f"/api/trials/{tid}/analysis", headers=h)
        assert a.status_code == 200, a.text
        assert a.json()["sides"]["right"]["cycles"] >= 4
    finally:
        srv2.stop()
