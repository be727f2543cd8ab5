"""Swapped sensors in the browser: the session page warns during the trial,
the results page names the swap, and one click swaps and recomputes."""

from __future__ import annotations

import pytest

from tests.helpers.browser import ADMIN, api_admin, login, shot

pytest.importorskip("playwright.sync_api")
from gaitdash.testing.sessions import accept_calibration, wait_state
from playwright.sync_api import expect

pytestmark = pytest.mark.e2e


def test_swap_warning_and_swap_and_recompute(page, own_server, artifacts):
    server = own_server
    c = api_admin(server)
    pid = c.post("/api/patients", json={"name": "Ada Swap"}).json()["id"]
    # the thigh sensors put on the wrong legs, recorded live with the simulator
    sid = c.post(
        f"/api/patients/{pid}/sessions",
        json={"device": {"driver": "simulator", "seed": 3, "swap": "right_thigh:left_thigh"}},
    ).json()["id"]
    c.post(f"/api/sessions/{sid}/calibration")
    st = wait_state(c, sid, ("calibrated", "calibration_failed"), timeout=30)
    assert st["state"] == "calibrated", st["live"]["detail"]
    login(page, server, ADMIN)
    page.goto(f"{server.url}/#/sessions/{sid}")
    expect(page.locator("#status-bar")).to_be_visible()
    accept_calibration(c, sid)  # the clinician's decision comes before any trial
    tid = c.post(f"/api/sessions/{sid}/trials").json()["id"]
    banner = page.locator("#swap-banner")
    expect(banner).to_be_visible(timeout=45_000)
    expect(banner).to_contain_text("Sensors probably swapped")
    expect(banner).to_contain_text("right thigh and left thigh")
    shot(page, artifacts, "40-session-swap-warning")
    assert c.post(f"/api/trials/{tid}/stop").status_code == 200
    c.post(f"/api/sessions/{sid}/close")

    # --- the results: the warning, then one click ----------------------------------------
    page.goto(f"{server.url}/#/sessions/{sid}/trials/{tid}")
    card = page.locator("#swap-warning")
    expect(card).to_be_visible(timeout=60_000)
    expect(card).to_contain_text("Sensors probably swapped")
    expect(card).to_contain_text("right thigh and left thigh")
    expect(card).to_contain_text("hyperextended")
    shot(page, artifacts, "41-results-swap-warning", full_page=True)
    before = c.get(f"/api/trials/{tid}/analysis").json()
    assert before["sensor_swaps"]["findings"] and not before["sensor_swaps"]["applied"]
    page.get_by_role("button", name="Swap and recompute").click()
    expect(page.locator("#swap-applied")).to_be_visible(timeout=60_000)
    expect(page.locator("#swap-applied")).to_contain_text("right thigh uses the left thigh")
    expect(page.locator("#swap-recompute")).to_have_count(0)
    after = c.get(f"/api/trials/{tid}/analysis").json()
    assert after["sensor_swaps"]["applied"] == {
        "left_thigh": "right_thigh",
        "right_thigh": "left_thigh",
    }
    assert after["sensor_swaps"]["findings"] == [] and after["warnings"] == []
    # the knee no longer hyperextends: KFE2 (stance extension) back above -15°
    for side in ("right", "left"):
        assert after["sides"][side]["parameters"]["KFE2"]["mean"] > -15
    shot(page, artifacts, "42-results-swapped", full_page=True)
    # and back to the sensors as recorded: the warning again, nothing was lost
    page.get_by_role("button", name="Back to the sensors as recorded").click()
    expect(page.locator("#swap-recompute")).to_be_visible(timeout=60_000)
    assert page.watch.page_errors == [] and page.watch.dialogs == []
