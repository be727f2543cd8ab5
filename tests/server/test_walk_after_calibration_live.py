"""A walk long after its calibration, in real time against a real uvicorn (``gaitdash serve``):
calibrate, accept, wait 65 s, record a 15 s walk, stop. The walk is analysed (it failed with a
500 when it started a minute or more after the calibration), its events are on the walk's own
clock, and the recording CSV export reproduces the stored analysis with ``gaitdash analyze``."""

from __future__ import annotations

import time

import httpx
from gaitdash.testing.sessions import calibrate, login, open_session

from tests.helpers.reanalysis import analyze_export

PAUSE_S = 65.0
WALK_S = 15.0


def test_a_walk_65_s_after_the_calibration_is_analysed(server, tmp_path):
    c = httpx.Client(base_url=server.url, timeout=60)
    h, _ = login(c)
    sid = open_session(c, {"driver": "simulator", "seed": 7}, h)["id"]
    try:
        calibrate(c, sid, h)
        time.sleep(PAUSE_S)  # the clinician explains the walk; the sensors keep streaming
        r = c.post(f"/api/sessions/{sid}/trials", headers=h)
        assert r.status_code == 201, r.text
        tid = r.json()["id"]
        time.sleep(WALK_S)
        assert c.post(f"/api/trials/{tid}/stop", headers=h).status_code == 200
        r = c.get(f"/api/trials/{tid}/analysis", headers=h)
        assert r.status_code == 200, r.text
        a = r.json()
        for side in ("right", "left"):
            assert a["sides"][side]["cycles"] >= 5, a["sides"][side]
            hs = a["sides"][side]["heel_strike_times_s"]
            assert 0.0 <= hs[0] and hs[-1] <= WALK_S + 2.0, hs
        # the calibration ended at least the pause before the walk's time 0
        assert a["calibration"]["window"][1] <= -PAUSE_S + 1.0, a["calibration"]
        trials = {t["id"]: t for t in c.get(f"/api/sessions/{sid}", headers=h).json()["trials"]}
        assert trials[tid]["analysis_problem"] is None

        csv_text = c.get(f"/api/trials/{tid}/recording.csv", headers=h).text
    finally:
        c.post(f"/api/sessions/{sid}/close", headers=h)
    assert "# walk_start_s: 0" in csv_text
    summary = analyze_export(csv_text, tmp_path)
    for side in ("right", "left"):
        assert summary["sides"][side]["cycles"] == a["sides"][side]["cycles"]
        assert (
            summary["sides"][side]["heel_strike_times_s"] == a["sides"][side]["heel_strike_times_s"]
        )
