"""Swap and recompute: the warning in the analysis, ``POST /trials/{id}/swap``
re-analyses with the sensors exchanged, keeps the samples as recorded, audits it."""

import io

import numpy as np
from fastapi.testclient import TestClient
from gaitdash.api.app import create_app
from gaitdash.config import Settings
from gaitdash.formats.recording_csv import read_recording, write_recording
from gaitdash.lab.swaps import swapped, walk
from gaitdash.storage.db import make_engine, session_factory, unit_of_work
from gaitdash.storage.repositories import AnalysisRepo, AuditRepo

from tests.helpers.api import error_answer, first_admin


def test_swap_and_recompute(tmp_path):
    settings = Settings(data_dir=tmp_path / "d")
    with TestClient(create_app(settings)) as c:
        h = first_admin(c)
        pid = c.post("/api/patients", json={"name": "P"}, headers=h).json()["id"]
        sid = c.post(
            f"/api/patients/{pid}/sessions", json={"device": {"driver": "simulator"}}, headers=h
        ).json()["id"]
        rec = walk("stiff_knee", 3, duration_s=25)
        truth = rec.quaternions["right_thigh"]
        write_recording(tmp_path / "w.csv", swapped(rec, "both_legs"))
        with open(tmp_path / "w.csv", "rb") as f:
            tid = c.post(
                f"/api/sessions/{sid}/trials/import", files={"file": ("w.csv", f)}, headers=h
            ).json()["id"]
        before = c.get(f"/api/trials/{tid}/analysis", headers=h).json()
        (finding,) = before["sensor_swaps"]["findings"]
        assert finding["kind"] == "legs" and before["warnings"]
        assert "right_thigh" in finding["sensors"] and "left_foot" in finding["sensors"]
        # the stiff right knee shows on the left as recorded
        kfe3 = {s: before["sides"][s]["parameters"]["KFE3"]["mean"] for s in ("right", "left")}
        assert kfe3["left"] < kfe3["right"] - 15

        r = c.post(f"/api/trials/{tid}/swap", json={"pairs": finding["pairs"]}, headers=h)
        assert r.status_code == 200, r.text
        after = r.json()
        assert after["sensor_swaps"]["findings"] == [] and after["warnings"] == []
        assert after["sensor_swaps"]["applied"]["left_thigh"] == ("right_thigh")
        fixed = {s: after["sides"][s]["parameters"]["KFE3"]["mean"] for s in ("right", "left")}
        assert fixed["right"] < fixed["left"] - 15
        assert abs(fixed["right"] - kfe3["left"]) < 0.5
        # GET returns the corrected analysis; a choice of cycles keeps the correction
        assert c.get(f"/api/trials/{tid}/analysis", headers=h).json()["sensor_swaps"]["applied"]
        n = len(after["sides"]["right"]["cycle_list"])
        chosen = c.post(
            f"/api/trials/{tid}/cycles", json={"keep": {"right": [True] * n}}, headers=h
        ).json()
        assert chosen["sensor_swaps"]["applied"] == after["sensor_swaps"]["applied"]
        # the export is the corrected recording, saying so
        csv = c.get(f"/api/trials/{tid}/recording.csv", headers=h)
        assert b"sensor_swap_applied" in csv.content
        exported = read_recording(io.BytesIO(csv.content))
        # its right thigh is the simulated right thigh again (the upload had the left's there)
        n = exported.n_samples
        dots = np.abs(np.einsum("ij,ij->i", exported.quaternions["right_thigh"], truth[:n]))
        assert dots.min() > 0.9999

        # nothing was lost: reset returns to the samples as recorded, and the warning
        back = c.post(f"/api/trials/{tid}/swap", json={"reset": True}, headers=h).json()
        assert back["sensor_swaps"]["applied"] == {} and back["sensor_swaps"]["findings"]
        assert back["sides"]["left"]["parameters"]["KFE3"]["mean"] == kfe3["left"]

        error_answer(c.post(f"/api/trials/{tid}/swap", json={"pairs": []}, headers=h), 400, "pair")
        error_answer(
            c.post(f"/api/trials/{tid}/swap", json={"pairs": [["right_thigh", "x"]]}, headers=h),
            400,
            "not in this recording",
        )
        error_answer(
            c.post(
                f"/api/trials/{tid}/swap",
                json={"pairs": [["right_thigh", "left_thigh"], ["left_thigh", "left_shank"]]},
                headers=h,
            ),
            400,
            "two swaps",
        )

    engine = make_engine(settings.resolved_database_url)
    with unit_of_work(session_factory(engine, read_only=True)) as s:
        events = [e for e in AuditRepo(s).list(entity="trial") if e.action == "trial.sensors.swap"]
        analyses = AnalysisRepo(s).list_for_trial(tid)
    engine.dispose()
    assert len(events) == 2
    details = sorted((e.detail or {}).get("reset", False) for e in events)
    assert details == [False, True]
    assert len(analyses) >= 4  # import, swap, cycles, reset: every one kept
