"""The clinician's decision on a calibration lives on the server, not in a browser tab:
stored with who and when, audited, shown after a reload, and a trial starts
only on an accepted one. The core's rejection stays a rejection. A recording that holds
only the calibration window is refused in words."""

from __future__ import annotations

import shutil
import subprocess
import time

import pytest
from gaitdash.storage.db import make_engine, session_factory, unit_of_work
from gaitdash.storage.repositories import AuditRepo, CalibrationRepo

from tests.helpers.api import admin_header, calibrated, refused, simulator_session


def _audit(c, action: str) -> list:
    engine = make_engine(c.settings.resolved_database_url)
    try:
        with unit_of_work(session_factory(engine, read_only=True)) as s:
            return [
                (e.username, e.entity, e.entity_id, e.detail)
                for e in AuditRepo(s).list(entity="calibration", newest_first=False)
                if e.action == action
            ]
    finally:
        engine.dispose()


def test_decision_is_stored_audited_and_gates_trials(client):
    c = client
    h = admin_header(c)
    sid = simulator_session(c, h)
    st = calibrated(c, h, sid)
    cal = st["live"]["calibration"]
    cid = cal["id"]
    assert cal["accepted"] is True  # the core's check passed ...
    assert cal["decision"] is None and cal["number"] == 1  # ... nobody decided yet
    assert st["calibrations"][0]["decision"] is None

    # checked but not decided: no trial
    refused(c.post(f"/api/sessions/{sid}/trials", headers=h), 409, "awaiting your decision")
    # a rejection needs its reason
    refused(
        c.post(
            f"/api/sessions/{sid}/calibrations/{cid}/decision", json={"accept": False}, headers=h
        ),
        400,
        "why",
    )
    # another session's calibration is not this one's
    other = simulator_session(c, h)
    refused(
        c.post(
            f"/api/sessions/{other}/calibrations/{cid}/decision", json={"accept": True}, headers=h
        ),
        404,
    )
    r = c.post(
        f"/api/sessions/{sid}/calibrations/{cid}/decision",
        json={"accept": False, "reason": "A sensor was loose or slipped"},
        headers=h,
    )
    assert r.status_code == 200, r.text
    out = r.json()
    assert out["decision"] == "rejected" and out["decided_by"] == "ann" and out["decided_at"]
    assert out["decision_reason"] == "A sensor was loose or slipped" and out["number"] == 1

    # a reload (another tab, the next day) shows the stored decision
    again = c.get(f"/api/sessions/{sid}", headers=h).json()
    stored = again["calibrations"][0]
    assert (stored["decision"], stored["decided_by"], stored["decision_reason"]) == (
        "rejected",
        "ann",
        "A sensor was loose or slipped",
    )
    assert again["live"]["calibration"]["decision"] == "rejected"
    # rejected: no trial; decided once: no second decision
    refused(c.post(f"/api/sessions/{sid}/trials", headers=h), 409, "rejected by ann")
    refused(
        c.post(
            f"/api/sessions/{sid}/calibrations/{cid}/decision", json={"accept": True}, headers=h
        ),
        409,
        "already rejected",
    )
    assert _audit(c, "calibration.decision.rejected") == [
        (
            "ann",
            "calibration",
            str(cid),
            {"session_id": sid, "reason": "A sensor was loose or slipped"},
        )
    ]

    # calibration 2, accepted: the trial records it, the results and the PDF name it
    st = calibrated(c, h, sid)
    cid2 = st["live"]["calibration"]["id"]
    assert cid2 != cid and st["live"]["calibration"]["number"] == 2
    r = c.post(
        f"/api/sessions/{sid}/calibrations/{cid2}/decision", json={"accept": True}, headers=h
    )
    assert r.status_code == 200 and r.json()["decision"] == "accepted", r.text
    assert [a[2] for a in _audit(c, "calibration.decision.accepted")] == [str(cid2)]
    r = c.post(f"/api/sessions/{sid}/trials", headers=h)
    assert r.status_code == 201, r.text
    tid = r.json()["id"]
    assert r.json()["started_at"]  # the server's start, for every tab's timer
    time.sleep(3)
    assert c.post(f"/api/trials/{tid}/stop", headers=h).status_code == 200
    trial = c.get(f"/api/sessions/{sid}", headers=h).json()["trials"][0]
    assert (trial["calibration_id"], trial["calibration_number"]) == (cid2, 2)
    record = c.get(f"/api/trials/{tid}/analysis", headers=h).json()["calibration_record"]
    assert (record["id"], record["number"], record["decision"], record["decided_by"]) == (
        cid2,
        2,
        "accepted",
        "ann",
    )
    from gaitdash.services.reports.session_report import calibration_line

    line = calibration_line(record | {"decided_at": None})
    assert line == "Calibration 2 of this session, accepted by ann."
    pdf = c.get(f"/api/sessions/{sid}/report.pdf?trial={tid}", headers=h)
    assert pdf.status_code == 200, pdf.text
    if shutil.which("pdftotext"):
        words = subprocess.run(
            ["pdftotext", "-", "-"], input=pdf.content, capture_output=True, check=True
        ).stdout.decode()
        assert "Calibration 2 of this session, accepted by ann at" in " ".join(words.split())


def test_the_cores_rejection_cannot_be_accepted(client):
    c = client
    h = admin_header(c)
    sid = simulator_session(c, h)
    with unit_of_work(c.app.state.gaitdash.factory) as s:
        cid = (
            CalibrationRepo(s)
            .create(
                sid,
                window_start_s=0.0,
                window_end_s=5.0,
                offsets={},
                spread_deg={"pelvis": 3.1},
                verdict="rejected",
                reason="sensor pelvis moved 3.1° RMS during calibration",
            )
            .id
        )
    refused(
        c.post(
            f"/api/sessions/{sid}/calibrations/{cid}/decision", json={"accept": True}, headers=h
        ),
        409,
        "refused this calibration",
        "cannot be accepted",
    )
    stored = c.get(f"/api/sessions/{sid}", headers=h).json()["calibrations"][0]
    assert stored["verdict"] == "rejected" and stored["decision"] is None


def test_a_file_with_only_the_calibration_window_is_refused(client, tmp_path):
    from gaitdash.formats.recording_csv import write_recording
    from gaitdash.lab.simulate import simulate_walk

    c = client
    h = admin_header(c)
    sid = simulator_session(c, h)
    path = tmp_path / "walk.csv"
    write_recording(path, simulate_walk(duration_s=12, seed=4, sampling_rate_hz=50).recording())
    lines = path.read_text().splitlines()
    head = [ln for ln in lines if ln.startswith("#")]
    rows = [ln for ln in lines if not ln.startswith("#")]
    window = [rows[0]] + [r for r in rows[1:] if float(r.split(",")[0]) <= 5.0]
    content = "\n".join(head + window) + "\n"
    r = c.post(
        f"/api/sessions/{sid}/trials/import",
        files={"file": ("standing.csv", content.encode())},
        headers=h,
    )
    refused(r, 400, "only the calibration window", "no trial samples")
    assert c.get(f"/api/sessions/{sid}", headers=h).json()["trials"] == []
    # the whole file is a trial, its calibration accepted by the one who imported it
    with open(path, "rb") as f:
        r = c.post(f"/api/sessions/{sid}/trials/import", files={"file": ("w.csv", f)}, headers=h)
    assert r.status_code == 201, r.text
    cal = c.get(f"/api/sessions/{sid}", headers=h).json()["calibrations"][0]
    assert cal["decision"] == "accepted" and cal["decided_by"] == "ann"


def test_the_engine_starts_only_on_the_calibration_the_api_checked(tmp_path):
    """The API passes the calibration whose accepted decision it read; the engine (in the
    session process too) refuses when its calibration is another one by then, and every
    state message of the trial carries its start on the server's clock."""
    import asyncio
    import json

    from gaitdash.services.errors import Conflict

    from tests.helpers.asynchelp import run_async
    from tests.helpers.engine import calibrated_engine, engine_db

    factory, uid, sid = engine_db(tmp_path / "db.sqlite", "Faults")
    messages: list[dict] = []

    async def scenario():
        eng = await calibrated_engine(factory, uid, sid, tmp_path / "spill", 100.0)
        eng.hub.publish = lambda m: messages.append(json.loads(json.dumps(m)))
        try:
            assert eng.calibration_summary["id"] == eng.calibration_id
            with pytest.raises(Conflict, match="calibration changed"):
                await eng.start_trial(calibration_id=eng.calibration_id + 1)
            assert eng.state == "calibrated"
            trial = await eng.start_trial(calibration_id=eng.calibration_id)
            started = eng.snapshot()["trial_started_at"]
            assert started is not None
            await asyncio.sleep(0.5)
            await eng.stop_trial()
            return trial, started
        finally:
            await eng.close()

    trial, started = run_async(scenario())
    states = [m for m in messages if m["type"] == "state"]
    recording = [m for m in states if m["state"] == "recording"]
    assert recording and all(m["trial_started_at"] == started for m in recording)
    assert all(m["server_time"] for m in states)
    assert all(m["trial_started_at"] is None for m in states if m["state"] != "recording")
    assert trial
