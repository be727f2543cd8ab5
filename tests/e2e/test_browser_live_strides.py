"""The record page shows the last strides' speed while a trial records, near the
simulator's true walking speed; the results page shows speed against its normal range."""

from __future__ import annotations

import re

import pytest

from tests.helpers.browser import ADMIN, api_admin, login, shot

pytest.importorskip("playwright.sync_api")
from gaitdash.testing.sessions import accept_calibration, wait_state
from playwright.sync_api import expect

pytestmark = pytest.mark.e2e

TRUE_SPEED_M_S = 1.15


def test_last_strides_speed_on_the_record_page(page, own_server, artifacts):
    server = own_server
    c = api_admin(server)
    pid = c.post("/api/patients", json={"name": "Ada Walker", "birth_date": "1995-03-01"}).json()[
        "id"
    ]
    device = {"driver": "simulator", "seed": 4, "walking_speed_m_s": TRUE_SPEED_M_S}
    sid = c.post(f"/api/patients/{pid}/sessions", json={"device": device}).json()["id"]
    c.post(f"/api/sessions/{sid}/calibration")
    st = wait_state(c, sid, ("calibrated", "calibration_failed"), timeout=30)
    assert st["state"] == "calibrated", st["live"]["detail"]
    login(page, server, ADMIN)
    page.goto(f"{server.url}/#/sessions/{sid}")
    expect(page.locator("#status-bar")).to_be_visible()
    accept_calibration(c, sid)
    page.reload()
    page.locator("#start-trial").click()
    line = page.locator("#live-strides")
    expect(line).to_contain_text("Last strides:", timeout=10_000)
    # three strides of each foot, then the speed per foot (m/s)
    expect(line).to_contain_text(
        re.compile(r"L \d\.\d\d m/s .*3 strides.*R \d\.\d\d m/s"), timeout=30_000
    )
    # the first strides come from the 1.5 s start of the walk (shorter, slower); once the
    # 8 s window holds only steady walking, the speed is the walk's
    page.wait_for_timeout(11_000)
    text = line.inner_text()
    speeds = [float(x) for x in re.findall(r"[LR] (\d\.\d\d) m/s", text)]
    assert len(speeds) == 2 and all(abs(v - TRUE_SPEED_M_S) < 0.1 for v in speeds), text
    shot(page, artifacts, "50-live-strides")
    page.locator("#stop-trial").click()
    # results: speed and stride length with their normal range and whom they compare with
    table = page.locator("#spatio-normals")
    expect(table).to_be_visible(timeout=60_000)
    row = table.locator("tbody tr", has_text="Walking speed")
    expect(row).to_contain_text("Fukuchi 2018")
    expect(row).to_contain_text("n = 24")
    cells = row.locator("td").all_inner_texts()
    assert cells[1:3] == ["within", "within"], cells  # a normal walk is not flagged
    expect(table.locator("tbody tr", has_text="Stride length")).to_contain_text("walkway normals")
    shot(page, artifacts, "51-results-speed-normals", full_page=True)
