"""Gyroscope and accelerometer through a real server: the simulator's raw signals
are stored with the trial, analysed into strides (speed against the simulator's truth),
exported as ``_gx.._gz`` / ``_ax.._az`` columns and kept by an import of that file; the live
status message carries the last strides' speed."""

from __future__ import annotations

import httpx
import numpy as np
import pytest
from gaitdash.formats.recording_csv import read_recording
from gaitdash.storage import make_engine, session_factory, sqlite_url
from gaitdash.storage.repositories import CalibrationRepo, TrialRepo
from gaitdash.testing.sessions import calibrate, login

from tests.helpers.asynchelp import live_messages, run_async

#: the simulator's true walking speed (m/s): its forward-kinematic walk moves the pelvis at it
TRUE_SPEED_M_S = 1.2
SIM = {"driver": "simulator", "seed": 5, "noise_deg": 0.1, "walking_speed_m_s": TRUE_SPEED_M_S}


def test_recorded_trial_keeps_gyro_and_acc_and_has_strides(server, tmp_path):
    c = httpx.Client(base_url=server.url, timeout=60)
    h, tok = login(c)
    pid = c.post(
        "/api/patients", json={"name": "Walker", "birth_date": "1990-01-01"}, headers=h
    ).json()["id"]
    r = c.post(f"/api/patients/{pid}/sessions", json={"device": SIM}, headers=h)
    assert r.status_code == 201, r.text
    sid = r.json()["id"]
    calibrate(c, sid, h)
    tid = c.post(f"/api/sessions/{sid}/trials", headers=h).json()["id"]
    url = f"ws://127.0.0.1:{server.port}/api/sessions/{sid}/live?token={tok}"
    live = [  # every strides block of the status messages
        m["strides"]
        for m in run_async(live_messages(url, 20))
        if m["type"] == "status" and m.get("strides")
    ]
    r = c.post(f"/api/trials/{tid}/stop", headers=h)
    assert r.status_code == 200 and r.json()["state"] == "stopped"

    # stored: every sensor's gyroscope and accelerometer
    eng = make_engine(sqlite_url(server.data_dir / "gaitdash.db"))
    try:
        with session_factory(eng)() as s:
            samples = TrialRepo(s).load_samples(tid)
            cal = CalibrationRepo(s).load_samples(TrialRepo(s).require(tid).calibration_id)
    finally:
        eng.dispose()
    assert sorted(samples.gyro) == sorted(samples.quats) == sorted(samples.acc)
    for name, acc in samples.acc.items():
        assert np.isfinite(acc).all(axis=1).mean() > 0.99, name
        # the calibration stood still: specific force is gravity, no rotation
        assert np.linalg.norm(cal.acc[name], axis=1) == pytest.approx(9.81, abs=0.02), name
        assert np.abs(cal.gyro[name]).max() < 0.01, name

    # analysed into strides
    a = c.get(f"/api/trials/{tid}/analysis", headers=h).json()
    for side in ("right", "left"):
        p = a["sides"][side]["spatiotemporal"]
        assert p["speed_m_s"]["mean"] == pytest.approx(TRUE_SPEED_M_S, abs=0.05), p
        assert p["stride_length_m"]["mean"] > 1.0

    # exported with the raw columns, and an import of the export keeps them
    csv_text = c.get(f"/api/trials/{tid}/recording.csv", headers=h).text
    header = next(ln for ln in csv_text.splitlines() if not ln.startswith("#"))
    for col in ("right_foot_gx", "right_foot_gz", "left_foot_ax", "pelvis_az"):
        assert col in header.split(","), header
    path = tmp_path / "export.csv"
    path.write_text(csv_text)
    rec = read_recording(path)
    assert sorted(rec.gyro) == sorted(rec.acc) == sorted(rec.quaternions)
    window = next(ln.split(": ")[1] for ln in csv_text.splitlines() if "calibration_window_s" in ln)
    r = c.post(
        f"/api/sessions/{sid}/trials/import",
        params={"calibration": window},
        files={"file": ("export.csv", csv_text.encode(), "text/csv")},
        headers=h,
    )
    assert r.status_code == 201, r.text
    imported = r.json()["id"]
    eng = make_engine(sqlite_url(server.data_dir / "gaitdash.db"))
    try:
        with session_factory(eng)() as s:
            back = TrialRepo(s).load_samples(imported)
    finally:
        eng.dispose()
    assert sorted(back.acc) == sorted(samples.acc)
    # the export rounds to 5 decimals (m/s²), storage keeps float32
    np.testing.assert_allclose(
        back.acc["right_foot"], rec.acc["right_foot"][-back.time_s.size :], atol=2e-5
    )
    b = c.get(f"/api/trials/{imported}/analysis", headers=h).json()
    assert b["sides"]["right"]["spatiotemporal"]["speed_m_s"]["mean"] == pytest.approx(
        a["sides"]["right"]["spatiotemporal"]["speed_m_s"]["mean"], abs=0.01
    )
    # live: during the trial the status messages carried the last strides, near the truth
    last = live[-1]
    assert last["available"] and "live estimate" in last["message"], last
    for side in ("right", "left"):
        got = last["sides"][side]
        assert got["n"] == 3 and got["speed_m_s"] == pytest.approx(TRUE_SPEED_M_S, abs=0.1), got
    assert any(not blk["sides"]["right"] or not blk["sides"]["right"]["n"] for blk in live[:1])
