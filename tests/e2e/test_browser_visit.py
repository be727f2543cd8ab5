"""The visit in the browser: the normal band chooser, the LOW / HIGH flags, and the visit pooled.

One adult patient (born 1958) seen twice: a visit of normal walks (simulator, normal preset)
and a visit with a stiff right knee. Checked against the server's own answers and the
simulator's presets, not against numbers written here:

* the band chooser changes the caption (population, n, ages, speed) and the band drawn (the
  band trace's points are the API's band for the chosen reference), and a reload keeps it;
* the stiff knee's right KFE3 (swing knee flexion) is flagged LOW on the results page, the
  flag saying what it was compared with; the normal walk shows no Table 6 flag under the
  default adult band (the server's ranges say the same);
* the visit: ticking a walk changes the pooled number of cycles and persists across a reload
  (it is on the server, a second page sees it); a walk left out of reports leaves the
  pooled view.
"""

from __future__ import annotations

import re

import httpx
import numpy as np
import pytest
from gaitdash.testing.sessions import own_admin

from tests.helpers.browser import login

pytest.importorskip("playwright.sync_api")
from playwright.sync_api import expect

pytestmark = pytest.mark.e2e

USER = ("visit-admin", "correct horse 4")
BIRTH = "1958-03-14"


def _client(server) -> httpx.Client:
    """An administrator of our own (the first-run set-up may belong to test_browser.py)."""
    from tests.helpers.browser import ADMIN

    return own_admin(server, USER, (ADMIN,))


def _import(c, sid: int, path, recording) -> int:
    from gaitdash.formats.recording_csv import write_recording

    write_recording(path, recording)
    with open(path, "rb") as fh:
        r = c.post(f"/api/sessions/{sid}/trials/import", files={"file": (path.name, fh)})
    assert r.status_code == 201, r.text
    return r.json()["id"]


@pytest.fixture(scope="module")
def visits(server, tmp_path_factory):
    """Patient, a normal visit of three walks (20 s, 30 s, 25 s) and a stiff-knee visit."""
    from gaitdash.lab.simulate import simulate_walk

    tmp = tmp_path_factory.mktemp("visit")
    c = _client(server)
    pid = c.post("/api/patients", json={"name": "Ruth Visit", "birth_date": BIRTH}).json()["id"]
    out = {"pid": pid, "normal": [], "stiff": []}
    for key, preset, lengths in (
        ("normal", "normal", (20, 30, 25)),
        ("stiff", "stiff_knee", (30,)),
    ):
        sid = c.post(f"/api/patients/{pid}/sessions", json={"device": {"driver": "simulator"}})
        sid = sid.json()["id"]
        for k, dur in enumerate(lengths):
            rec = simulate_walk(duration_s=dur, seed=40 + k, preset=preset).recording()
            out[key].append(_import(c, sid, tmp / f"{key}-{k}.csv", rec))
        c.post(f"/api/sessions/{sid}/close")
        out[f"{key}_sid"] = sid
    for t in out["normal"] + out["stiff"]:
        assert c.get(f"/api/trials/{t}/analysis").status_code == 200
    out["client"] = c
    yield out
    c.close()


def _login(page, server) -> None:
    login(page, server, USER)


def _band_trace(page, angle_index: int = 3):
    """The grey normal band of one chart (0 = hip flexion ... 3 = knee flexion): its points."""
    return page.evaluate(
        """(i) => {
            const el = document.querySelectorAll('#cycle-charts .js-plotly-plot')[i];
            const t = el.data.find((d) => d.name === 'normal range');
            return t ? t.y : null;
        }""",
        angle_index,
    )


def _flags(page) -> list[str]:
    return page.locator("#param-table .flag").all_inner_texts()


def test_band_chooser_and_flags(page, server, visits, artifacts):
    c = visits["client"]
    sid, tid = visits["stiff_sid"], visits["stiff"][0]
    _login(page, server)
    page.goto(f"{server.url}/#/sessions/{sid}/trials/{tid}")
    expect(page.locator("#cycle-charts .js-plotly-plot")).to_have_count(9, timeout=60_000)
    default = c.get(f"/api/trials/{tid}/normative").json()
    assert default["reference"]["id"] == "schreiber2019"  # an adult: standing-referenced default
    caption = page.locator("#band-caption")
    expect(caption).to_contain_text(default["reference"]["caption"])
    expect(caption).to_contain_text("referenced to standing")
    # the band drawn is the API's (knee flexion: lower then upper reversed, as bandTrace draws)
    band = default["bands"]["knee_flexion"]
    drawn = _band_trace(page)
    assert drawn[:101] == pytest.approx(band["upper"], abs=1e-6)

    # the stiff knee: right KFE3 LOW, saying what it was compared with
    summary = c.get(f"/api/trials/{tid}/analysis").json()
    kfe3 = summary["sides"]["right"]["parameters"]["KFE3"]["mean"]
    rng = default["table6"]["KFE3"]
    assert kfe3 < rng["low"]  # the server's range says LOW too
    cell = page.locator("#param-table tr[data-param=KFE3] td[data-side=right]")
    flag = cell.locator(".flag")
    expect(flag).to_have_text("LOW")
    title = flag.get_attribute("title")
    assert f"{rng['low']:.1f} to {rng['high']:.1f}" in title and "Schreiber 2019" in title, title
    expect(page.locator("#param-table tr[data-param=KFE3] td.range")).to_have_text(
        f"{rng['low']:.1f} to {rng['high']:.1f}°"
    )
    # every flag on the page is the server's range rule applied to the shown mean
    for side in ("right", "left"):
        for p, r in default["table6"].items():
            v = summary["sides"][side]["parameters"].get(p, {}).get("mean")
            want = "" if v is None else "LOW" if v < r["low"] else "HIGH" if v > r["high"] else ""
            got = page.locator(f"#param-table tr[data-param={p}] td[data-side={side}] .flag")
            assert (got.inner_text() if got.count() else "") == want, (side, p, v, r)
    page.locator("#param-table").screenshot(path=str(artifacts / "visit-flags.png"))
    # GPS and MAP
    expect(page.locator("#map-chart .js-plotly-plot")).to_have_count(1)
    expect(page.locator("#gps-overall")).to_contain_text(f"{default['gps']['overall']:.1f}")

    # --- choose another band: Fukuchi's older adults ----------------------------------------
    chooser = page.locator("#band-chooser")
    shot = artifacts / "visit-band-chooser.png"
    chooser.get_by_label("Normal band (reference population)").select_option("fukuchi2018:older")
    expect(page).to_have_url(
        re.compile(r"reference=fukuchi2018%3Aolder|reference=fukuchi2018:older")
    )
    older = c.get(f"/api/trials/{tid}/normative", params={"reference": "fukuchi2018:older"}).json()
    expect(caption).to_contain_text(older["reference"]["caption"], timeout=30_000)
    expect(caption).to_contain_text("n = 18")
    expect(page.locator("#cycle-charts .js-plotly-plot")).to_have_count(9, timeout=30_000)
    page.wait_for_function(
        "() => document.querySelectorAll('#cycle-charts .js-plotly-plot')[3].data !== undefined"
    )
    drawn = _band_trace(page)
    assert drawn[:101] == pytest.approx(older["bands"]["knee_flexion"]["upper"], abs=1e-6)
    assert drawn[:101] != pytest.approx(band["upper"], abs=0.5)
    chooser.screenshot(path=str(shot))
    # a reload keeps the choice
    page.reload()
    expect(page.locator("#cycle-charts .js-plotly-plot")).to_have_count(9, timeout=60_000)
    expect(page.locator("#band-caption")).to_contain_text(older["reference"]["caption"])
    expect(page.get_by_label("Normal band (reference population)")).to_have_value(
        "fukuchi2018:older"
    )
    # offset alignment: the caption says so
    page.get_by_label("Band position").select_option("offset")
    expect(page.locator("#band-caption")).to_contain_text("OFFSET-ALIGNED", timeout=30_000)

    # --- a normal walk: no Table 6 flag under the default adult band -------------------------
    nid = visits["normal"][1]
    page.goto(f"{server.url}/#/sessions/{visits['normal_sid']}/trials/{nid}")
    expect(page.locator("#param-table tbody tr")).to_have_count(9, timeout=60_000)
    expect(page.locator("#band-caption")).to_contain_text("referenced to standing")
    norm = c.get(f"/api/trials/{nid}/normative").json()["table6"]
    s = c.get(f"/api/trials/{nid}/analysis").json()["sides"]
    outside = [
        (sd, p)
        for sd in s
        for p, r in norm.items()
        if not r["low"] <= s[sd]["parameters"][p]["mean"] <= r["high"]
    ]
    assert outside == []  # the server agrees: nothing outside the band
    assert _flags(page) == []
    assert page.watch.page_errors == [] and page.watch.console_errors == [], (
        page.watch.page_errors,
        page.watch.console_errors,
    )


def _pooled(c, sid: int) -> dict:
    r = c.get(f"/api/sessions/{sid}/analysis")
    assert r.status_code == 200, r.text
    return r.json()


def _walk(page, tid: int):
    return page.locator(f"#walks .walk-item[data-trial='{tid}']")


def test_visit_walks_pooled(page, context, server, visits, artifacts):
    c = visits["client"]
    sid, (t1, t2, t3) = visits["normal_sid"], visits["normal"]
    _login(page, server)
    page.goto(f"{server.url}/#/sessions/{sid}")
    expect(page.locator("#walks .walk-item")).to_have_count(3, timeout=60_000)
    before = _pooled(c, sid)
    assert before["selection_is_default"] and before["report_trials"] == [t1, t2, t3]
    expect(page.locator("#pool-line")).to_contain_text(before["caption"])
    # every walk ticked by default, each with its cycles used and rejected
    for w in before["trials"]:
        expect(_walk(page, w["trial_id"]).locator("input.walk-count")).to_be_checked()
        used = w["cycles"]["right"]["used"]
        expect(_walk(page, w["trial_id"]).locator(".walk-cycles")).to_contain_text(
            f"Right {used} cycles used"
        )

    # --- untick walk 2: the pooled cycles are walks 1 and 3's ----------------------------------
    _walk(page, t2).get_by_label("Walk 2 counts in the report").uncheck()
    per_walk = {w["trial_id"]: w["cycles"] for w in before["trials"]}
    want_right = per_walk[t1]["right"]["used"] + per_walk[t3]["right"]["used"]
    expect(page.locator("#pool-line")).to_contain_text(f"{want_right} right", timeout=30_000)
    after = _pooled(c, sid)
    assert after["report_trials"] == [t1, t3] and not after["selection_is_default"]
    assert after["n_cycles"]["right"] == want_right < before["n_cycles"]["right"]
    expect(page.locator("#pool-line")).to_contain_text(after["caption"])
    # a label, walk notes and visit notes, saved on the server
    _walk(page, t1).get_by_label("Label of walk 1").fill("barefoot <b>")
    _walk(page, t1).get_by_label("Notes on walk 1").fill("steady pace")
    _walk(page, t1).get_by_role("button", name="Save the label and notes of walk 1").click()
    expect(_walk(page, t1).locator(".saved")).to_have_text("Saved")
    page.get_by_label("Visit notes").fill("Second visit after the orthosis fitting.")
    page.get_by_role("button", name="Save visit notes").click()
    expect(page.locator("#visit-notes-form .saved")).to_have_text("Saved")
    assert (
        c.get(f"/api/sessions/{sid}").json()["notes"] == "Second visit after the orthosis fitting."
    )

    # --- a reload, and a second tab, see the same --------------------------------------------
    page.reload()
    expect(page.locator("#walks .walk-item")).to_have_count(3, timeout=60_000)
    expect(_walk(page, t2).locator("input.walk-count")).not_to_be_checked()
    expect(_walk(page, t1).get_by_label("Label of walk 1")).to_have_value("barefoot <b>")
    expect(page.get_by_label("Visit notes")).to_have_value(
        "Second visit after the orthosis fitting."
    )
    tab2 = context.new_page()
    tab2.goto(f"{server.url}/#/sessions/{sid}")
    expect(tab2.locator("#pool-line")).to_contain_text(after["caption"], timeout=60_000)
    expect(
        tab2.locator(f"#walks .walk-item[data-trial='{t2}'] input.walk-count")
    ).not_to_be_checked()
    tab2.close()

    # --- leave walk 3 out of reports: asked for a reason, and gone from the pool ---------------
    w3 = _walk(page, t3)
    w3.get_by_role("button", name="Leave this walk out of reports…").click()
    w3.get_by_role("button", name="Leave walk 3 out").click()
    expect(w3.locator(".field-error")).to_contain_text("Give a reason")
    w3.get_by_label("Why is walk 3 left out of reports?").fill("patient stopped to talk")
    w3.get_by_role("button", name="Leave walk 3 out").click()
    expect(_walk(page, t3)).to_contain_text(
        "Left out of reports: patient stopped to talk", timeout=30_000
    )
    expect(_walk(page, t3).locator("input.walk-count")).to_be_disabled()
    only1 = _pooled(c, sid)
    assert only1["report_trials"] == [t1]
    assert only1["n_cycles"]["right"] == per_walk[t1]["right"]["used"]
    expect(page.locator("#pool-line")).to_contain_text(only1["caption"])
    page.locator("#visit").screenshot(path=str(artifacts / "visit-session-walks.png"))

    # --- the session view of the results ---------------------------------------------------------
    page.get_by_role("link", name="Session results (walks pooled)").click()
    expect(page.locator("#cycle-charts .js-plotly-plot")).to_have_count(9, timeout=60_000)
    expect(page.locator("#pool-summary")).to_contain_text(only1["caption"])
    rows = page.locator("#walk-breakdown tbody tr")
    expect(rows).to_have_count(3)
    expect(rows.nth(0)).to_contain_text("barefoot <b>")  # text, never markup
    expect(rows.nth(1)).to_contain_text("not ticked")
    expect(rows.nth(2)).to_contain_text("left out of reports: patient stopped to talk")
    expect(page.locator("p.legend")).to_contain_text(
        f"Right: mean ± SD of {only1['n_cycles']['right']} pooled cycles"
    )
    # the curve drawn is the pooled mean, over the band of the pooled normative answer
    drawn = page.evaluate(
        """() => {
            const el = document.querySelectorAll('#cycle-charts .js-plotly-plot')[3];
            return el.data.filter((d) => d.name === 'Right').map((d) => d.y)[0];
        }"""
    )
    assert drawn == pytest.approx(only1["curves"]["right"]["knee_flexion"]["mean"], abs=1e-6)
    assert _band_trace(page)[:101] == pytest.approx(
        only1["normative"]["bands"]["knee_flexion"]["upper"], abs=1e-6
    )
    # flags: the server's for the pooled means (a normal walk: none)
    server_flags = [
        (sd, p, f["flag"])
        for sd, d in only1["normative"]["flags"].items()
        for p, f in d.items()
        if f["flag"]
    ]
    page_flags = page.evaluate(
        """() => [...document.querySelectorAll('#param-table .flag')].map((f) => [
            f.closest('td').dataset.side, f.closest('tr').dataset.param, f.textContent])"""
    )
    assert sorted(map(tuple, page_flags)) == sorted(server_flags)
    expect(page.locator("#gps-overall")).to_contain_text(f"{only1['gps']['overall']:.1f}")
    expect(page.locator("#map-chart .js-plotly-plot")).to_have_count(1)
    # the PDF of these walks: asked by walk number, the server's pooled report
    href = page.locator("#export-session-pdf").get_attribute("href")
    assert href.endswith(f"/api/sessions/{sid}/report.pdf?trials=1"), href
    pdf = page.request.get(server.url + href)
    assert pdf.ok and pdf.body()[:5] == b"%PDF-", pdf.status
    # the mean cycle of these walks as C3D: the server's pooled curves
    href = page.locator("#export-session-c3d").get_attribute("href")
    assert href.endswith(f"/api/sessions/{sid}/export.c3d?trials=1"), href
    c3d_file = page.request.get(server.url + href)
    assert c3d_file.ok, c3d_file.status
    from gaitdash.formats.c3dfile import read_c3d_angles

    _, points, _ = read_c3d_angles(c3d_file.body())
    knee = np.array(only1["curves"]["right"]["knee_flexion"]["mean"], dtype=float)
    np.testing.assert_allclose(points["RKneeAngles"][:, 0], knee, atol=1e-3)
    page.wait_for_timeout(400)
    page.screenshot(path=str(artifacts / "visit-session-results.png"), full_page=True)
    page.locator("#gps-section").screenshot(path=str(artifacts / "visit-map.png"))

    # --- the comparison: the pools, and which walks each holds ---------------------------------
    stiff = _pooled(c, visits["stiff_sid"])
    page.goto(f"{server.url}/#/patients/{visits['pid']}/compare?a={sid}&b={visits['stiff_sid']}")
    expect(page.locator("#compare-charts .js-plotly-plot")).to_have_count(9, timeout=60_000)
    expect(page.locator("#compare-walks")).to_contain_text(f"Session {sid}: {only1['caption']}")
    expect(page.locator("#compare-walks")).to_contain_text(stiff["caption"])
    kfe3 = page.locator("#compare-table tr[data-param=KFE3] td[data-run=b][data-side=right]")
    assert stiff["normative"]["flags"]["right"]["KFE3"]["flag"] == "LOW"
    expect(kfe3.locator(".flag")).to_have_text("LOW")
    a_mean = only1["sides"]["right"]["parameters"]["KFE3"]["mean"]
    expect(
        page.locator("#compare-table tr[data-param=KFE3] td[data-run=a][data-side=right]")
    ).to_have_text(f"{a_mean:.1f} ")

    # the band chooser there too: both pools against Schreiber's fast walking
    page.get_by_label("Normal band (reference population)").select_option("schreiber2019:fast")
    expect(page).to_have_url(re.compile(r"&reference=schreiber2019(%3A|:)fast"))
    fast = c.get(
        f"/api/sessions/{visits['stiff_sid']}/analysis", params={"reference": "schreiber2019:fast"}
    ).json()["normative"]
    expect(page.locator("#band-caption")).to_contain_text(
        fast["reference"]["caption"], timeout=60_000
    )
    expect(page.locator("#compare-table tr[data-param=KFE3] td.range")).to_have_text(
        f"{fast['table6']['KFE3']['low']:.1f} to {fast['table6']['KFE3']['high']:.1f}°"
    )
    assert "reference=schreiber2019" in page.locator("#export-compare-pdf").get_attribute("href")

    # take walk 3 back: the default again for the other tests
    r = c.patch(f"/api/trials/{t3}", json={"excluded_from_reports": False})
    assert r.status_code == 200, r.text
    assert c.put(f"/api/sessions/{sid}/report-trials", json={"trials": None}).status_code == 200
    assert page.watch.page_errors == [] and page.watch.console_errors == [], (
        page.watch.page_errors,
        page.watch.console_errors,
    )


def test_trend_one_point_per_session(page, server, visits):
    """The trend: one point per session (its pooled walks), its walks as faint dots."""
    c = visits["client"]
    t2 = visits["normal"][1]
    assert c.patch(f"/api/trials/{t2}", json={"label": "with orthosis"}).status_code == 200
    trend = c.get(f"/api/patients/{visits['pid']}/trend").json()
    _login(page, server)
    page.goto(f"{server.url}/#/patients/{visits['pid']}")
    # the sessions list names the walks by their place in the session and their label
    card = page.locator(".session-card", has_text=f"Session {visits['normal_sid']}")
    expect(card.locator(".trial-item")).to_have_count(3)
    expect(card).to_contain_text(f"Walk 2 · with orthosis (trial id {t2})")
    n_charts = len(trend["parameters"]) + (1 if trend.get("gps_parameter") else 0)
    expect(page.locator("#trend-charts .js-plotly-plot")).to_have_count(n_charts, timeout=60_000)
    sessions = sorted(
        (x for x in trend["sessions"] if x["point"]), key=lambda x: (x["started_at"], x["id"])
    )
    assert [x["id"] for x in sessions] == [visits["normal_sid"], visits["stiff_sid"]]
    for x in sessions:
        expect(page.locator("#trend-sessions")).to_contain_text(x["point"]["caption"])
    key = trend["parameters"][0]["key"]
    traces = page.evaluate(
        """() => document.querySelector('#trend-charts .js-plotly-plot').data
            .map((t) => ({name: t.name, x: t.x, y: t.y}))"""
    )
    by_name = {t["name"]: t for t in traces}
    line = by_name["Right"]
    assert line["y"] == pytest.approx([x["point"]["sides"]["right"][key] for x in sessions])
    dots = by_name["Right walks"]
    walks = [w["sides"]["right"][key] for x in sessions for w in x["walks"]]
    assert len(dots["y"]) == 4 and dots["y"] == pytest.approx(walks)  # 3 + 1 walks
    assert page.watch.page_errors == [] and page.watch.console_errors == []
