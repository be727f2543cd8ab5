"""Turns through the API: an imported recording with a turn lists it, its cycles are
rejected with the reason "turn", and the clinician's choice takes them back in."""

from fastapi.testclient import TestClient
from gaitdash.api.app import create_app
from gaitdash.config import Settings


def test_turn_cycles_are_a_choice(tmp_path):
    from gaitdash.formats.recording_csv import write_recording
    from gaitdash.lab.simulate import simulate_walk

    with TestClient(create_app(Settings(data_dir=tmp_path / "d"))) as c:
        assert c.post("/api/auth/setup", json={"username": "a", "password": "correct horse"})
        tok = c.post("/api/auth/token", data={"username": "a", "password": "correct horse"})
        h = {"Authorization": f"Bearer {tok.json()['access_token']}"}
        pid = c.post("/api/patients", json={"name": "P"}, headers=h).json()["id"]
        sid = c.post(
            f"/api/patients/{pid}/sessions", json={"device": {"driver": "simulator"}}, headers=h
        ).json()["id"]
        walk = simulate_walk(duration_s=30, seed=6, turns=((16.0, -120.0, 2.0),))
        # orientations only: the stored trial keeps no gyro, and the re-analysis after the
        # cycle choice must find the same turn as the import
        write_recording(tmp_path / "w.csv", walk.recording(imu=False))
        with open(tmp_path / "w.csv", "rb") as f:
            tid = c.post(
                f"/api/sessions/{sid}/trials/import", files={"file": ("w.csv", f)}, headers=h
            ).json()["id"]
        before = c.get(f"/api/trials/{tid}/analysis", headers=h).json()
        (turn,) = before["turns"]
        # at 16 s on the file's clock, whose first 5 s are the calibration: 11 s on the
        # walk's (time 0 = the walk's first sample)
        assert turn["angle_deg"] < -100 and 10.0 < turn["start_s"] < 11.6
        right = before["sides"]["right"]
        assert len(right["heel_strike_times_s"]) == right["heel_strikes"]
        cycles = right["cycle_list"]
        turn_idx = [i for i, cl in enumerate(cycles) if cl["reason"] == "turn"]
        assert turn_idx and {r["reason"] for r in right["rejections"]} == {"turn"}
        # the form's way: every flag true except the accepted cycle 0 -> turns back in
        keep = [True] * len(cycles)
        keep[0] = False
        after = c.post(f"/api/trials/{tid}/cycles", json={"keep": {"right": keep}}, headers=h)
        assert after.status_code == 200, after.text
        r2 = after.json()["sides"]["right"]
        assert r2["cycles"] == len(cycles) - 1
        assert all(r2["cycle_list"][i]["accepted"] for i in turn_idx)
        assert r2["cycle_list"][0]["reason"] == "excluded by the clinician"
        assert after.json()["turns"] == before["turns"]
        # and out again: a false flag on a turn cycle keeps its reason
        keep = [cl["accepted"] for cl in cycles]
        after = c.post(f"/api/trials/{tid}/cycles", json={"keep": {"right": keep}}, headers=h)
        r3 = after.json()["sides"]["right"]
        assert r3["cycles"] == right["cycles"]
        assert {r["reason"] for r in r3["rejections"]} == {"turn"}
