"""The visit, pooled, through the HTTP API (TestClient, real SQLite built by the migrations,
walks simulated and stored through the real storage layer): the pooled mean against numpy
over the union of the ticked walks' cycles, the default selection, the checks, the audit."""

from __future__ import annotations

import numpy as np
import pytest
from fastapi.testclient import TestClient
from gaitdash.api.app import create_app
from gaitdash.config import Settings
from gaitdash.services.stored_analysis import analyze_stored
from gaitdash.storage.db import unit_of_work
from gaitdash.storage.models import ClinicSession
from gaitdash.storage.repositories import AuditRepo, TrialRepo
from gaitdash.testing.reportdata import session_with_trials, stored_recording

from tests.helpers.api import error_answer

PASSWORD = "correct horse battery"


@pytest.fixture(scope="module")
def app_visit(tmp_path_factory):
    """Walk 1 normal, walk 2 stiff right knee and slower, walk 3 a 1.5 s false start, walk 4
    normal (to be left out of reports)."""
    d = tmp_path_factory.mktemp("visit")
    b, ids = session_with_trials(
        d,
        [
            dict(preset="normal", seconds=24),
            dict(preset="stiff_knee", seconds=24, stride_time_s=1.35),
            dict(preset="normal", seconds=1.5),
            dict(preset="normal", seconds=12),
        ],
        password=PASSWORD,
    )
    with TestClient(create_app(Settings(data_dir=d))) as c:
        tok = c.post("/api/auth/token", data={"username": "dr_who", "password": PASSWORD})
        c.headers["Authorization"] = f"Bearer {tok.json()['access_token']}"
        yield c, b, ids


def truth(b, trial_id):
    """The walk analysed again, independently of the stored cycles."""
    return analyze_stored(*stored_recording(b.read_factory, trial_id))


def test_default_pool_is_numpy_over_the_union_and_ticking_changes_it(app_visit):
    c, b, (w1, w2, w3, w4) = app_visit
    sid = b.session_ids[0]
    r = c.patch(
        f"/api/trials/{w4}",
        json={"excluded_from_reports": True, "excluded_reason": "shoe came off"},
    )
    assert r.status_code == 200, r.text
    assert r.json()["excluded_from_reports"] is True
    body = c.get(f"/api/sessions/{sid}/analysis").json()
    walks = {w["trial_id"]: w for w in body["trials"]}
    assert [walks[t]["number"] for t in (w1, w2, w3, w4)] == [1, 2, 3, 4]
    # the false start has no accepted cycle, walk 4 is left out: neither is in the pool
    assert sum(v["used"] for v in walks[w3]["cycles"].values()) == 0
    assert [walks[t]["included"] for t in (w1, w2, w3, w4)] == [True, True, False, False]
    assert body["selection_is_default"] is True and body["report_trials"] == [w1, w2]
    a1, a2 = truth(b, w1), truth(b, w2)
    for side in ("right", "left"):
        knee = np.vstack([a.sides[side].curves[f"{side}_knee_flexion"] for a in (a1, a2)])
        got = body["curves"][side]["knee_flexion"]
        assert got["n"] == knee.shape[0] == body["n_cycles"][side]
        np.testing.assert_allclose(got["mean"], knee.mean(axis=0), atol=1e-3)
        np.testing.assert_allclose(got["sd"], knee.std(axis=0, ddof=1), atol=1e-3)
        kfe3 = np.concatenate([a.sides[side].table6["KFE3"] for a in (a1, a2)])
        assert body["parameters"][side]["KFE3"]["mean"] == pytest.approx(kfe3.mean(), abs=1e-5)
        assert body["parameters"][side]["KFE3"]["sd"] == pytest.approx(kfe3.std(ddof=1), abs=1e-5)
        assert body["parameters"][side]["KFE3"]["n"] == kfe3.size
        stride = np.concatenate([a.sides[side].spatiotemporal["stride_time"] for a in (a1, a2)])
        cad = body["sides"][side]["spatiotemporal"]["cadence_steps_per_min"]["mean"]
        assert cad == pytest.approx(120 / stride.mean(), abs=1e-4)
    n = body["n_cycles"]
    assert body["caption"] == f"walks 1, 2; {n['left']} left and {n['right']} right cycles"
    assert body["normative"]["reference"]["id"] == "schreiber2019"  # an adult, by age
    assert set(body["normative"]["flags"]["right"]) >= {"KFE3", "HFE1"}
    assert body["gps"]["overall"] is not None

    # tick walk 1 only: the pool is walk 1 alone, and the right knee flexes more in swing
    r = c.put(f"/api/sessions/{sid}/report-trials", json={"trials": [w1]})
    assert r.status_code == 200, r.text
    assert r.json()["trials"] == [w1] and r.json()["included"] == [w1]
    only = c.get(f"/api/sessions/{sid}/analysis").json()
    assert only["selection_is_default"] is False and only["report_trials"] == [w1]
    kfe3_1 = a1.sides["right"].table6["KFE3"]
    assert only["parameters"]["right"]["KFE3"]["mean"] == pytest.approx(kfe3_1.mean(), abs=1e-5)
    assert (
        only["parameters"]["right"]["KFE3"]["mean"]
        > body["parameters"]["right"]["KFE3"]["mean"] + 5
    )
    assert only["caption"].startswith("walk 1; ")
    # back to the default
    r = c.delete(f"/api/sessions/{sid}/report-trials")
    assert r.status_code == 200 and r.json()["selection_is_default"] is True
    assert r.json()["included"] == [w1, w2]


def test_selection_checks_in_words(app_visit):
    c, b, (w1, _, _, w4) = app_visit
    sid = b.session_ids[0]
    c.patch(f"/api/trials/{w4}", json={"excluded_from_reports": True})
    error_answer(
        c.put(f"/api/sessions/{sid}/report-trials", json={"trials": [w4]}), 422, "left out"
    )
    error_answer(
        c.put(f"/api/sessions/{sid}/report-trials", json={"trials": [w1, 99999]}),
        422,
        "trial 99999 is not a walk of this session",
    )
    with unit_of_work(b.factory) as s:  # a walk still recording
        rec = TrialRepo(s).create(sid, sensors=["pelvis"], sampling_rate_hz=100.0).id
    try:
        error_answer(
            c.put(f"/api/sessions/{sid}/report-trials", json={"trials": [rec]}),
            422,
            "still recording",
        )
        # not reported, not pooled, but listed
        walks = c.get(f"/api/sessions/{sid}/analysis").json()["trials"]
        assert [w["included"] for w in walks if w["trial_id"] == rec] == [False]
    finally:
        with unit_of_work(b.factory) as s:
            TrialRepo(s).stop(rec)
            c.patch(f"/api/trials/{rec}", json={"excluded_from_reports": True})
    error_answer(c.put(f"/api/sessions/{sid}/report-trials", json={"trials": ["1"]}), 422)
    error_answer(c.put(f"/api/sessions/{sid}/report-trials", json={}), 422)
    error_answer(c.put("/api/sessions/999/report-trials", json={"trials": None}), 404)
    error_answer(c.patch(f"/api/trials/{w1}", json={"label": "x" * 81}), 422)
    error_answer(c.patch(f"/api/trials/{w1}", json={"excluded_from_reports": "yes"}), 422)
    error_answer(c.patch(f"/api/sessions/{sid}", json={}), 400, "notes")


def test_excluding_a_ticked_walk_takes_it_out_of_the_stored_selection_and_is_audited(app_visit):
    c, b, (w1, _, _, w4) = app_visit
    sid = b.session_ids[0]
    c.patch(f"/api/trials/{w4}", json={"excluded_from_reports": False})
    assert c.put(f"/api/sessions/{sid}/report-trials", json={"trials": [w1, w4]}).json()[
        "included"
    ] == [w1, w4]
    r = c.patch(
        f"/api/trials/{w4}",
        json={"label": "with orthosis", "notes": "AFO right", "excluded_from_reports": True},
    )
    assert r.json()["label"] == "with orthosis"
    sess = c.get(f"/api/sessions/{sid}").json()
    assert sess["report_trials"] == [w1]
    t4 = next(t for t in sess["trials"] if t["id"] == w4)
    assert (t4["number"], t4["label"], t4["notes"], t4["excluded_from_reports"]) == (
        4,
        "with orthosis",
        "AFO right",
        True,
    )
    assert c.patch(f"/api/sessions/{sid}", json={"notes": "Tired after walk 3."}).json() == {
        "id": sid,
        "notes": "Tired after walk 3.",
    }
    with unit_of_work(b.read_factory) as s:
        audit = AuditRepo(s).list(limit=None, newest_first=False)
        assert TrialRepo(s).require(w4).n_samples > 0  # soft: the samples stay
    chosen = [e for e in audit if e.action == "session.report_trials"]
    assert chosen[-2].detail["new"] == [w1, w4]
    assert chosen[-1].detail == {"old": [w1, w4], "new": [w1], "because": f"trial {w4} left out"}
    assert chosen[-1].username == "dr_who" and chosen[-1].entity_id == str(sid)
    upd = [e for e in audit if e.action == "trial.update" and e.entity_id == str(w4)][-1]
    assert upd.detail["fields"] == ["excluded_from_reports", "label", "notes"]
    assert upd.detail["excluded_from_reports"] == {"old": False, "new": True}
    assert [e.action for e in audit if e.action == "session.update"] == ["session.update"]
    assert any(e.action == "session.analysis.read" for e in audit)


def test_the_endpoints_are_documented_with_their_models(app_visit):
    c, _, _ = app_visit
    spec = c.get("/openapi.json").json()
    op = spec["paths"]["/api/sessions/{session_id}/analysis"]["get"]
    assert op["summary"] and "pooled" in op["description"]
    ref = op["responses"]["200"]["content"]["application/json"]["schema"]["$ref"]
    assert ref.endswith("VisitAnalysisOut")
    put = spec["paths"]["/api/sessions/{session_id}/report-trials"]["put"]
    assert put["requestBody"]["content"]["application/json"]["schema"]["$ref"].endswith(
        "ReportTrialsIn"
    )
    assert "patch" in spec["paths"]["/api/trials/{trial_id}"]
    c2 = TestClient(c.app)
    assert c2.get("/api/sessions/1/analysis").status_code == 401


def test_session_pdf_takes_walk_numbers(app_visit):
    c, b, (w1, w2, _, _) = app_visit
    sid = b.session_ids[0]
    c.delete(f"/api/sessions/{sid}/report-trials")
    r = c.get(f"/api/sessions/{sid}/report.pdf?trials=1")
    assert r.status_code == 200 and r.content.startswith(b"%PDF")
    r = c.get(f"/api/sessions/{sid}/report.pdf")
    assert r.status_code == 200
    with unit_of_work(b.read_factory) as s:
        entries = AuditRepo(s).list(action="session.report", limit=2)
    assert entries[1].detail["walks"] == [1] and entries[1].detail["trials"] == [w1]
    assert entries[0].detail["walks"] == [1, 2] and entries[0].detail["trials"] == [w1, w2]
    error_answer(c.get(f"/api/sessions/{sid}/report.pdf?trials=9"), 422, "walks 1, 2, 3, 4")
    error_answer(c.get(f"/api/sessions/{sid}/report.pdf?trials=1,x"), 422, "not walks here: x")


def test_a_session_stored_with_the_old_rate_option_shows_the_new_name(app_visit):
    # sessions stored before 0.2.0 hold their device options as sent: {"sample_rate_hz": ...}
    c, b, _ = app_visit
    sid = b.session_ids[0]
    with unit_of_work(b.factory) as s:
        row = s.get(ClinicSession, sid)
        kept = row.device_options
        row.device_options = {"sample_rate_hz": 50, "seed": 1}
    try:
        body = c.get(f"/api/sessions/{sid}").json()
        device = body["device"]
        assert device["sampling_rate_hz"] == 50 and device["seed"] == 1
        assert "sample_rate_hz" not in device
        # each walk says the rate it was stored at (the page's duration from n_samples)
        assert {w["sampling_rate_hz"] for w in body["trials"]} == {100.0}
    finally:
        with unit_of_work(b.factory) as s:
            s.get(ClinicSession, sid).device_options = kept
