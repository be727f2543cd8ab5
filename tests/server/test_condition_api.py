"""A walk's condition through the HTTP API: set when the walk starts (the
start-trial request) and after (PATCH /api/trials/{id}, audited), checked in words, shown in
the session and in the pooled analysis's per-condition pools. A live simulator session
(TestClient, real SQLite built by the migrations)."""

from __future__ import annotations

import time

from tests.helpers.api import admin_header, calibrated, refused, simulator_session


def _trial_audit(c, trial_id: int) -> list[dict]:
    from gaitdash.storage.db import make_engine, session_factory, unit_of_work
    from gaitdash.storage.repositories import AuditRepo

    engine = make_engine(c.settings.resolved_database_url)
    try:
        with unit_of_work(session_factory(engine, read_only=True)) as s:
            return [
                e.detail
                for e in AuditRepo(s).list(entity="trial", newest_first=False)
                if e.action == "trial.update" and e.entity_id == str(trial_id)
            ]
    finally:
        engine.dispose()


def test_condition_set_at_start_and_after_checked_and_audited(client):
    c = client
    h = admin_header(c)
    sid = simulator_session(c, h)
    st = calibrated(c, h, sid)
    cid = st["live"]["calibration"]["id"]
    r = c.post(f"/api/sessions/{sid}/calibrations/{cid}/decision", json={"accept": True}, headers=h)
    assert r.status_code == 200, r.text
    # a condition outside the vocabulary is refused before anything starts
    refused(
        c.post(
            f"/api/sessions/{sid}/trials", json={"condition": {"footwear": "slippers"}}, headers=h
        ),
        422,
    )
    assert c.get(f"/api/sessions/{sid}", headers=h).json()["trials"] == []
    cond = {"footwear": "orthosis", "speed": "fast", "note": "right AFO"}
    r = c.post(f"/api/sessions/{sid}/trials", json={"condition": cond}, headers=h)
    assert r.status_code == 201, r.text
    tid = r.json()["id"]
    assert r.json()["condition_label"] == "orthosis · fast"
    time.sleep(2)
    assert c.post(f"/api/trials/{tid}/stop", headers=h).status_code == 200
    (trial,) = c.get(f"/api/sessions/{sid}", headers=h).json()["trials"]
    assert trial["condition"] == cond | {"walking_aid": None}
    assert trial["condition_label"] == "orthosis · fast"
    # changed after: audited with the old and the new
    r = c.patch(
        f"/api/trials/{tid}",
        json={"condition": {"footwear": "shoes", "walking_aid": "crutches", "speed": "slow"}},
        headers=h,
    )
    assert r.status_code == 200, r.text
    assert r.json()["condition_label"] == "shoes · crutches · slow"
    entries = _trial_audit(c, tid)
    assert entries[0]["condition"] == {"old": None, "new": trial["condition"]}
    assert entries[1]["condition"]["old"] == trial["condition"]
    assert entries[1]["condition"]["new"]["walking_aid"] == "crutches"
    refused(
        c.patch(f"/api/trials/{tid}", json={"condition": {"speed": "very fast"}}, headers=h), 422
    )
    # the pooled analysis names the condition of every walk and pools per condition
    body = c.get(f"/api/sessions/{sid}/analysis", headers=h).json()
    (walk,) = body["trials"]
    assert walk["condition_label"] == "shoes · crutches · slow"
    # a 2 s walk: fewer than 3 accepted cycles a side, left out by default, and said so
    assert walk["included"] is False and walk["state"] == "stopped"
    assert walk["default_reason"].startswith(("only ", "no accepted cycle"))
    assert body["report_trials"] == []
    # cleared: "condition not given"
    r = c.patch(f"/api/trials/{tid}", json={"condition": None}, headers=h)
    assert r.status_code == 200 and r.json()["condition_label"] == "condition not given"
    assert c.post(f"/api/sessions/{sid}/close", headers=h).status_code == 200
