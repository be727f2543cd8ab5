"""A failing analysis step through the HTTP API (TestClient, real SQLite built by the
migrations, walks simulated and stored through the real storage layer): a walk started long
after its calibration is analysed on request; a walk that cannot be analysed answers in words
(never 500), says so in the trial list, the visit and the PDF, and "Analyse again" is
audited."""

from __future__ import annotations

import numpy as np
import pytest
from fastapi.testclient import TestClient
from gaitdash.api.app import create_app
from gaitdash.config import Settings
from gaitdash.storage.db import unit_of_work
from gaitdash.storage.repositories import AuditRepo, TrialRepo
from gaitdash.testing.reportdata import add_trial, session_with_trials

PASSWORD = "correct horse battery"


@pytest.fixture(scope="module")
def app_walks(tmp_path_factory):
    """Walk 1 normal; walk 2 started 75 s after its calibration and not analysed yet; walk
    3 a pelvis-only trial with no calibration (cannot be analysed)."""
    d = tmp_path_factory.mktemp("failures")
    b, (w1,) = session_with_trials(d, [dict(preset="normal", seconds=15)], password=PASSWORD)
    sid = b.session_ids[0]
    w2 = add_trial(b.factory, sid, seconds=15.0, seed=4, gap_s=75.0, analyse=False)
    with unit_of_work(b.factory) as s:
        tr = TrialRepo(s).create(sid, sensors=["pelvis"], sampling_rate_hz=100.0)
        t = 20 + np.arange(0, 10, 0.01)
        TrialRepo(s).append_chunk(tr.id, 0, t, {"pelvis": np.tile([1.0, 0, 0, 0], (t.size, 1))})
        TrialRepo(s).stop(tr.id)
        w3 = tr.id
    with TestClient(create_app(Settings(data_dir=d)), raise_server_exceptions=False) as c:
        tok = c.post("/api/auth/token", data={"username": "dr_who", "password": PASSWORD})
        c.headers["Authorization"] = f"Bearer {tok.json()['access_token']}"
        yield c, b, (w1, w2, w3)


def _audits(b, action):
    with unit_of_work(b.read_factory) as s:
        return AuditRepo(s).list(action=action, limit=None, newest_first=False)


def test_a_walk_75_s_after_its_calibration_is_analysed_on_request(app_walks):
    c, _, (_, w2, _) = app_walks
    r = c.get(f"/api/trials/{w2}/analysis")
    assert r.status_code == 200, r.text
    body = r.json()
    for side in ("right", "left"):
        assert body["sides"][side]["cycles"] >= 8
        assert 0.0 <= body["sides"][side]["heel_strike_times_s"][0] < 15.0
    assert body["sensor_swaps"]["checked"] is True


def test_a_walk_that_cannot_be_analysed_says_why_everywhere(app_walks):
    c, b, (_, _, w3) = app_walks
    sid = b.session_ids[0]
    r = c.get(f"/api/trials/{w3}/analysis")
    assert r.status_code == 422, r.text
    err = r.json()
    assert "could not be analysed" in r.text and "calibration" in r.text, err
    # the trial list: not the green "Recorded" alone, the reason is there
    trials = {t["id"]: t for t in c.get(f"/api/sessions/{sid}").json()["trials"]}
    assert trials[w3]["analysis_problem"] == (
        "the trial has no calibration samples to analyse it with"
    )
    assert trials[w3]["state"] == "stopped"
    # a second read does not analyse again (the stored reason answers)
    r2 = c.get(f"/api/trials/{w3}/analysis")
    assert r2.status_code == 422 and r2.json() == err
    # the visit: left out, with the reason
    pooled = c.get(f"/api/sessions/{sid}/analysis").json()
    walk = next(w for w in pooled["trials"] if w["trial_id"] == w3)
    assert not walk["included"]
    assert walk["problem"] == (
        "could not be analysed: the trial has no calibration samples to analyse it with"
    )
    # the visit PDF lists it with its state
    pdf = c.get(f"/api/sessions/{sid}/report.pdf")
    assert pdf.status_code == 200
    import io

    from pypdf import PdfReader

    words = " ".join(p.extract_text() for p in PdfReader(io.BytesIO(pdf.content)).pages)
    assert "calibration samples" in " ".join(words.split()), words[:2000]


def test_analyse_again_is_audited_and_clears_the_problem(app_walks):
    c, b, (w1, _, w3) = app_walks
    sid = b.session_ids[0]
    # a failure that happened before (e.g. a fault since fixed) is stored on the walk
    with unit_of_work(b.factory) as s:
        TrialRepo(s).set_analysis_problem(w1, "an internal error of the analysis (ValueError)")
    before = len(_audits(b, "trial.analysis.run"))
    r = c.post(f"/api/trials/{w1}/analysis")
    assert r.status_code == 200, r.text
    assert r.json()["sides"]["right"]["cycles"] >= 8
    trials = {t["id"]: t for t in c.get(f"/api/sessions/{sid}").json()["trials"]}
    assert trials[w1]["analysis_problem"] is None
    # it fails again for the walk without calibration: 422 in words, audited as failed
    r = c.post(f"/api/trials/{w3}/analysis")
    assert r.status_code == 422 and "could not be analysed" in r.text
    runs = _audits(b, "trial.analysis.run")[before:]
    outcomes = sorted((int(e.entity_id), e.detail["outcome"]) for e in runs)
    assert outcomes == sorted([(w1, "analysed"), (w3, "failed")])
