"""The simulator's walk chosen on the record page: the controls are there for
a simulator session, start from the session's gait, and what is chosen reaches the server
with Start trial (the session's live ``simulation``); they are locked while the walk
records, and the walk's analysis follows them (a stiff right knee, the feet swapped)."""

from __future__ import annotations

import pytest

from tests.helpers.browser import ADMIN, api_admin, login, shot

pytest.importorskip("playwright.sync_api")
from gaitdash.testing.sessions import calibrate
from playwright.sync_api import expect

pytestmark = pytest.mark.e2e


def test_simulation_controls_reach_the_server(page, server, artifacts):
    c = api_admin(server)
    pid = c.post("/api/patients", json={"name": "Ada Demo"}).json()["id"]
    device = {"driver": "simulator", "seed": 6, "preset": "crouch"}
    sid = c.post(f"/api/patients/{pid}/sessions", json={"device": device}).json()["id"]
    try:
        calibrate(c, sid, timeout=30)
        login(page, server, ADMIN)
        page.goto(f"{server.url}/#/sessions/{sid}")
        box = page.locator("#simulation")
        expect(box).to_be_visible(timeout=20_000)
        expect(box).to_contain_text("Simulated walk")
        gait = box.get_by_label("Gait")
        expect(gait).to_have_value("crouch")  # the session's gait to start with
        gait.select_option("stiff_knee")
        box.get_by_label("Walking speed (m/s)").fill("0.9")
        box.get_by_label("Turns").check()
        box.get_by_label("Sensor swap").select_option("feet")
        shot(page, artifacts, "60-record-simulated-walk")
        page.locator("#start-trial").click()
        expect(page.locator("#stop-trial")).to_be_visible(timeout=15_000)
        live = c.get(f"/api/sessions/{sid}").json()["live"]
        assert live["state"] == "recording"
        assert live["simulation"] == {
            "preset": "stiff_knee",
            "walking_speed_m_s": 0.9,
            "turns": True,
            "swap": "feet",
        }
        expect(gait).to_be_disabled()  # a walk's settings do not change while it records
        page.wait_for_timeout(12_000)
        page.locator("#stop-trial").click()
        page.wait_for_url("**/trials/**", timeout=60_000)
        tid = live["trial_id"]
        a = c.get(f"/api/trials/{tid}/analysis").json()
        findings = a["sensor_swaps"]["findings"]
        assert [set(f["sensors"]) for f in findings] == [{"right_foot", "left_foot"}], findings
        # swapped back, the stiff right knee (~34° peak) against the other leg's normal
        # swing (~60°)
        r = c.post(f"/api/trials/{tid}/swap", json={"pairs": [["right_foot", "left_foot"]]})
        assert r.status_code == 200, r.text
        a = c.get(f"/api/trials/{tid}/analysis").json()
        kfe3 = {s: a["sides"][s]["parameters"]["KFE3"]["mean"] for s in ("right", "left")}
        assert kfe3["right"] < kfe3["left"] - 15, kfe3
    finally:
        c.post(f"/api/sessions/{sid}/close")
