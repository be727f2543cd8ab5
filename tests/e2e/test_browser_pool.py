"""The default pool in the browser: the visit panel's marks and the confirm before a walk with a
probable sensor swap is ticked, the condition edited in the panel, the pooled page showing
the conditions side by side. Walks imported through the API (simulator recordings, one with
the thigh sensors exchanged, one a 2.5 s false start); checked against the server's answers."""

from __future__ import annotations

import re

import pytest
from gaitdash.testing.sessions import calibrate, own_admin

from tests.helpers.browser import login

pytest.importorskip("playwright.sync_api")
from playwright.sync_api import expect

from .test_browser_visit import _import

pytestmark = pytest.mark.e2e

USER = ("pool-admin", "correct horse 18")


@pytest.fixture(scope="module")
def pool_visit(server, tmp_path_factory):
    from gaitdash.core.swaps import apply_swaps
    from gaitdash.lab.simulate import simulate_walk

    from tests.helpers.browser import ADMIN

    tmp = tmp_path_factory.mktemp("pool")
    c = own_admin(server, USER, (ADMIN,))
    pid = c.post("/api/patients", json={"name": "Pia Pool", "birth_date": "1970-02-03"}).json()[
        "id"
    ]
    sid = c.post(f"/api/patients/{pid}/sessions", json={"device": {"driver": "simulator"}})
    sid = sid.json()["id"]
    recs = [
        simulate_walk(duration_s=25, seed=60).recording(),
        simulate_walk(duration_s=25, seed=61).recording(),
        simulate_walk(duration_s=7.5, seed=62).recording(),  # 5 s standing, a 2.5 s false start
        apply_swaps(
            simulate_walk(duration_s=25, seed=63).recording(), (("right_thigh", "left_thigh"),)
        ),
        simulate_walk(duration_s=25, seed=64, preset="stiff_knee").recording(),
    ]
    ids = [_import(c, sid, tmp / f"w{k}.csv", r) for k, r in enumerate(recs)]
    c.post(f"/api/sessions/{sid}/close")
    barefoot = {"footwear": "barefoot", "speed": "self-selected"}
    for t in ids[:4]:
        assert c.patch(f"/api/trials/{t}", json={"condition": barefoot}).status_code == 200
    yield c, sid, ids
    c.close()


def _walk(page, tid: int):
    return page.locator(f"#walks .walk-item[data-trial='{tid}']")


def test_panel_marks_confirm_and_conditions(page, server, pool_visit, artifacts):
    c, sid, (w1, w2, fs, sw, stiff) = pool_visit
    body = c.get(f"/api/sessions/{sid}/analysis").json()
    assert body["report_trials"] == [w1, w2, stiff] and body["selection_is_default"]
    walks = {w["trial_id"]: w for w in body["trials"]}
    login(page, server, USER)
    page.goto(f"{server.url}/#/sessions/{sid}")
    expect(page.locator("#walks .walk-item")).to_have_count(5, timeout=60_000)
    # the marks, in the server's words
    expect(_walk(page, sw)).to_contain_text(
        "Left out: sensors probably swapped — resolve or tick to include"
    )
    expect(_walk(page, fs)).to_contain_text(f"Left out: {walks[fs]['default_reason']}")
    expect(_walk(page, fs)).to_contain_text("Not checked for swapped sensors (needs 4 strides)")
    expect(_walk(page, w1)).to_contain_text("Condition: barefoot · self-selected")
    expect(_walk(page, stiff)).to_contain_text("Condition: condition not given")
    expect(page.locator("#pool-line")).to_contain_text("barefoot · self-selected: walks 1, 2")
    box = _walk(page, sw).locator("input.walk-count")
    expect(box).not_to_be_checked()
    # ticking the swapped walk asks once more; "Keep it out" leaves the selection alone
    box.click()
    dialog = page.locator("#guard-dialog")
    expect(dialog).to_contain_text("sensors were probably swapped")
    page.locator("#guard-cancel").click()
    expect(dialog).to_have_count(0)
    expect(box).not_to_be_checked()
    assert c.get(f"/api/sessions/{sid}/analysis").json()["selection_is_default"]
    # confirmed: it counts, by the clinician's choice, still marked
    box.click()
    page.locator("#guard-confirm").click()
    expect(_walk(page, sw)).to_contain_text("Counts by your choice, although: sensors probably")
    expect(_walk(page, sw).locator("input.walk-count")).to_be_checked()
    after = c.get(f"/api/sessions/{sid}/analysis").json()
    assert sorted(after["report_trials"]) == sorted([w1, w2, sw, stiff])
    page.locator("#visit").screenshot(path=str(artifacts / "pool-visit-panel.png"))
    # back to the default, then the stiff walk's condition set in the panel: orthosis
    page.locator("#walks-default").click()
    expect(page.locator("#walks-default")).to_have_count(0, timeout=30_000)
    row = _walk(page, stiff)
    row.locator("summary", has_text="Change the condition").click()
    row.get_by_label("Footwear").select_option("orthosis")
    row.get_by_label("Speed").select_option("self-selected")
    row.get_by_role("button", name="Save the condition of walk 5").click()
    expect(_walk(page, stiff)).to_contain_text(
        "Condition: orthosis · self-selected", timeout=30_000
    )
    (trial,) = [t for t in c.get(f"/api/sessions/{sid}").json()["trials"] if t["id"] == stiff]
    assert trial["condition_label"] == "orthosis · self-selected"
    # the pooled page: the conditions side by side, the server's pooled values
    pooled = c.get(f"/api/sessions/{sid}/analysis").json()
    assert [p["condition"] for p in pooled["conditions"]] == [
        "barefoot · self-selected",
        "orthosis · self-selected",
    ]
    page.goto(f"{server.url}/#/sessions/{sid}/results")
    table = page.locator("#conditions-table")
    expect(table).to_be_visible(timeout=60_000)
    row = table.locator("tr", has_text="KFE3")
    for p in pooled["conditions"]:
        v = p["parameters"]["right"]["KFE3"]
        expect(row).to_contain_text(f"{v['mean']:.1f} ({v['sd']:.1f})")
    expect(page.locator(".condition-pool")).to_have_count(2)
    expect(page.locator("#walk-breakdown")).to_contain_text(
        "left out: sensors probably swapped — resolve or tick to include"
    )
    page.screenshot(path=str(artifacts / "pool-session-results.png"), full_page=True)


def test_record_page_starts_a_walk_with_its_condition(page, server, pool_visit, artifacts):
    c = pool_visit[0]
    pid = c.post("/api/patients", json={"name": "Rita Record"}).json()["id"]
    sid = c.post(f"/api/patients/{pid}/sessions", json={"device": {"driver": "simulator"}})
    sid = sid.json()["id"]
    try:
        calibrate(c, sid, timeout=30)
        login(page, server, USER)
        page.goto(f"{server.url}/#/sessions/{sid}")
        box = page.locator("#next-condition")
        expect(box).to_be_visible(timeout=30_000)
        box.get_by_label("Footwear").select_option("orthosis")
        box.get_by_label("Walking aid").select_option("stick")
        box.get_by_label("Speed").select_option("fast")
        box.get_by_label("Note").fill("left AFO")
        page.locator(".record-controls").screenshot(
            path=str(artifacts / "pool-record-condition.png")
        )
        page.locator("#start-trial").click()
        expect(page.locator("#stop-trial")).to_be_visible()
        page.wait_for_timeout(2000)
        page.locator("#stop-trial").click()
        expect(page).to_have_url(re.compile(r"#/sessions/\d+/trials/\d+"), timeout=60_000)
        (trial,) = c.get(f"/api/sessions/{sid}").json()["trials"]
        assert trial["condition"] == {
            "footwear": "orthosis",
            "walking_aid": "stick",
            "speed": "fast",
            "note": "left AFO",
        }
        assert trial["condition_label"] == "orthosis · stick · fast"
    finally:
        c.post(f"/api/sessions/{sid}/close")
