"""The results page's time line: an imported recording with a turn shows the
turn as a shaded span, and clicking a cycle rejected for the turn takes it back in."""

from __future__ import annotations

import os
import re

import httpx
import pytest

pytest.importorskip("playwright.sync_api")
from gaitdash.testing.sessions import own_admin
from playwright.sync_api import expect

from tests.helpers.browser import login

pytestmark = pytest.mark.e2e

USER = ("timeline-admin", "correct horse 3")


def _client(server) -> httpx.Client:
    """An administrator of our own (the first-run set-up may belong to another test file)."""
    from tests.helpers.browser import ADMIN

    return own_admin(server, USER, (ADMIN,))


def test_the_time_line_shows_a_turn_and_a_click_takes_a_turn_cycle_back_in(
    page, server, tmp_path, artifacts
):
    from gaitdash.formats.recording_csv import write_recording
    from gaitdash.lab.simulate import simulate_walk

    c = _client(server)
    pid = c.post("/api/patients", json={"name": "Timeline Test"}).json()["id"]
    sid = c.post(f"/api/patients/{pid}/sessions", json={"device": {"driver": "simulator"}}).json()[
        "id"
    ]
    walk = simulate_walk(duration_s=30, seed=6, turns=((16.0, 180.0, 2.5),))
    write_recording(tmp_path / "turn.csv", walk.recording())
    with open(tmp_path / "turn.csv", "rb") as f:
        r = c.post(f"/api/sessions/{sid}/trials/import", files={"file": ("turn.csv", f)})
    assert r.status_code in (200, 201), r.text
    tid = r.json()["id"]
    before = c.get(f"/api/trials/{tid}/analysis").json()
    assert len(before["turns"]) == 1
    right = before["sides"]["right"]["cycle_list"]
    turn_idx = [i for i, cl in enumerate(right) if cl["reason"] == "turn"]
    assert turn_idx, right

    login(page, server, USER)
    page.goto(f"{server.url}/#/sessions/{sid}/trials/{tid}")
    line = page.locator("#timeline")
    expect(line.locator("rect.turn-span")).to_have_count(1)
    expect(line).to_contain_text("1 turn.")
    expect(line.locator(".turn-label")).to_contain_text(re.compile(r"↶ 1[789]\d°"))  # left
    n_hs = len(before["sides"]["right"]["heel_strike_times_s"])
    expect(line.locator("path.ev-hs")).to_have_count(
        n_hs + len(before["sides"]["left"]["heel_strike_times_s"])
    )
    turn_cycles = line.locator("rect.cycle-turn[data-side=right]")
    expect(turn_cycles).to_have_count(len(turn_idx))
    # the curves above draw asynchronously and move the page: screenshot once they are there
    expect(page.locator("#cycle-charts .chart-plot .main-svg").first).to_be_visible(timeout=30_000)
    line.scroll_into_view_if_needed()
    page.wait_for_timeout(500)
    shots = os.environ.get("GAITDASH_TIMELINE_SHOT")
    if shots:
        line.screenshot(path=shots)
    line.screenshot(path=str(artifacts / "30-timeline-turn.png"))

    n_ok = before["sides"]["right"]["cycles"]
    first = turn_cycles.first
    index = int(first.get_attribute("data-index"))
    first.click()
    expect(page.locator(".legend").first).to_contain_text(
        f"Right: mean ± SD of {n_ok + 1} cycles", timeout=30_000
    )
    after = c.get(f"/api/trials/{tid}/analysis").json()["sides"]["right"]
    assert after["cycles"] == n_ok + 1
    assert after["cycle_list"][index]["accepted"] is True
    expect(
        page.locator(f"#timeline rect.cycle[data-side=right][data-index='{index}']")
    ).to_have_attribute("data-kind", "accepted")
    # the form agrees, and a physiological rejection stays out (none here: all others count)
    expect(page.locator("#cycle-choice input[data-side=right]").nth(index)).to_be_checked()
    assert page.watch.page_errors == [] and page.watch.console_errors == []
    assert c.post(f"/api/sessions/{sid}/close").status_code == 200
