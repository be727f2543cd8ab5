"""A whole visit as a clinic runs it, in Chromium against a real server and the
built-in simulator: calibrate and accept, explain the walk for over a minute, walk 1; a 2 s
false start; walk 3 with a stiff knee in an orthosis; recalibrate; walk 4 with turns; walk 5
with the thigh sensors swapped; one imported recording.

Every walk is analysed; the default pool, per condition, leaves out the false start and the
swapped walk with the reason; the pooled numbers are the simulator's truth; each walk's C3D
has its events inside its frames, at the analysis's heel strikes; the visit PDF lists every
walk with its state. Screenshots of the visit go to ``docs/screenshots/`` when
``GAITDASH_DOC_SCREENSHOTS`` is set, else to the artifacts folder."""

from __future__ import annotations

import io
import os
import re
import time
from pathlib import Path

import numpy as np
import pytest

from tests.helpers.browser import ADMIN, api_admin, login

pytest.importorskip("playwright.sync_api")
from playwright.sync_api import expect

pytestmark = pytest.mark.e2e

BIRTH = "1968-03-15"  # 58 at the visit (the test's today), whatever the month
PAUSE_S = 65.0  # the clinician explains the walk after the calibration
WALK_S = 20.0
BAREFOOT = {"footwear": "barefoot", "speed": "self-selected"}
ORTHOSIS = {"footwear": "orthosis", "speed": "self-selected"}
DOCS = Path(__file__).resolve().parents[2] / "docs" / "screenshots"


def _shots(artifacts) -> Path:
    return DOCS if os.environ.get("GAITDASH_DOC_SCREENSHOTS") else artifacts


def _age(birth: str, today) -> int:
    y, m, d = (int(x) for x in birth.split("-"))
    return today.year - y - ((today.month, today.day) < (m, d))


def _condition(page, cond: dict) -> None:
    box = page.locator("#next-condition")
    box.get_by_label("Footwear").select_option(cond["footwear"])
    box.get_by_label("Speed").select_option(cond["speed"])


def _simulation(page, gait="normal", turns=False, swap="none") -> None:
    box = page.locator("#simulation")
    box.get_by_label("Gait").select_option(gait)
    turns_box = box.get_by_label("Turns")
    if turns_box.is_checked() != turns:
        turns_box.click()
    box.get_by_label("Sensor swap").select_option(swap)


def _walk(page, server, sid, seconds: float) -> None:
    """Start a walk on the record page, record ``seconds``, stop; back to the session."""
    page.locator("#start-trial").click()
    expect(page.locator("#stop-trial")).to_be_visible(timeout=15_000)
    page.wait_for_timeout(int(seconds * 1000))
    page.locator("#stop-trial").click()
    expect(page).to_have_url(re.compile(r"#/sessions/\d+/trials/\d+"), timeout=60_000)
    page.goto(f"{server.url}/#/sessions/{sid}")
    expect(page.locator("#start-trial")).to_be_enabled(timeout=30_000)


def _calibrate(page) -> None:
    """Calibrate and accept; a calibration the check refuses (the simulated walker was
    still coming to rest after the last walk: "moved 4.1° RMS") is repeated, as a
    clinician repeats it when the patient moved, up to three times."""
    page.locator("#start-calibration").click()  # "Start calibration" or "Calibrate again"
    accept = page.locator("#accept-calibration")
    again = page.get_by_role("button", name="Try again")
    for _ in range(3):
        expect(accept.or_(again)).to_be_visible(timeout=30_000)
        if accept.is_visible():
            break
        page.wait_for_timeout(2000)  # let the walker stand still
        again.click()
    expect(accept).to_be_visible(timeout=30_000)
    page.get_by_role("button", name="Accept calibration").click()
    expect(page.locator("#start-trial")).to_be_visible(timeout=30_000)


def _c3d_events_in_frames(content: bytes, analysis: dict) -> None:
    import tempfile

    import ezc3d

    with tempfile.NamedTemporaryFile(suffix=".c3d") as f:
        f.write(content)
        f.flush()
        c = ezc3d.c3d(f.name)
    rate = c["parameters"]["POINT"]["RATE"]["value"][0]
    first = c["header"]["points"]["first_frame"]
    last = c["header"]["points"]["last_frame"]
    ev = c["parameters"]["EVENT"]
    times = np.asarray(ev["TIMES"]["value"], float)
    seconds = times[0] * 60 + times[1]
    frames = seconds * rate + 1  # frame 1 at 0 s
    assert frames.size > 0
    assert frames.min() >= first + 1 - 1e-6 and frames.max() <= last + 1 + 1e-6, (
        frames.min(),
        frames.max(),
        first,
        last,
    )
    labels = list(ev["LABELS"]["value"])
    contexts = list(ev["CONTEXTS"]["value"])
    for side, ctx in (("right", "Right"), ("left", "Left")):
        hs = [
            s
            for s, lab, cx in zip(seconds, labels, contexts, strict=True)
            if lab == "Foot Strike" and cx == ctx
        ]
        want = analysis["sides"][side]["heel_strike_times_s"]
        assert len(hs) == len(want)
        np.testing.assert_allclose(sorted(hs), want, atol=1.0 / rate + 1e-6)


def test_a_clinic_visit(page, server, artifacts, tmp_path):
    c = api_admin(server)
    pid = c.post(
        "/api/patients", json={"name": "Clara Clinic", "birth_date": BIRTH, "height_cm": 170}
    ).json()["id"]
    shots = _shots(artifacts)
    sid = None
    try:
        # --- the session, in the browser: simulator, placement, calibration, accept ----------
        login(page, server, ADMIN)
        page.goto(f"{server.url}/#/patients/{pid}")
        page.get_by_role("link", name="New session").click()
        page.get_by_role("button", name="Connect and continue").click()
        expect(page.get_by_role("heading", name="Place the sensors")).to_be_visible()
        sid = int(re.search(r"#/sessions/(\d+)", page.url).group(1))
        page.get_by_role("button", name="Sensors are in place: go to calibration").click()
        _calibrate(page)
        # --- walk 1, barefoot, more than a minute after the calibration was accepted --------
        _condition(page, BAREFOOT)
        _simulation(page)
        t0 = time.monotonic()
        page.wait_for_timeout(int(PAUSE_S * 1000))
        assert time.monotonic() - t0 >= PAUSE_S
        expect(page.locator("body")).not_to_contain_text("No live data")
        _walk(page, server, sid, WALK_S)
        # --- walk 2: a 2 s false start -----------------------------------------------------
        _condition(page, BAREFOOT)
        _walk(page, server, sid, 2.0)
        # --- walk 3: stiff right knee, in an orthosis ------------------------------------------
        _condition(page, ORTHOSIS)
        _simulation(page, gait="stiff_knee")
        _walk(page, server, sid, WALK_S)
        # --- recalibrate; walk 4 with turns; walk 5 with the thighs swapped ---------------
        page.locator("#recalibrate").click()
        _calibrate(page)
        _condition(page, BAREFOOT)
        _simulation(page, turns=True)
        _walk(page, server, sid, 25.0)
        _condition(page, BAREFOOT)
        _simulation(page, swap="thighs")
        _walk(page, server, sid, WALK_S)
        _simulation(page)
        # --- one imported recording (its own calibration; barefoot, set after) -------------
        from gaitdash.formats.recording_csv import write_recording
        from gaitdash.lab.simulate import simulate_walk

        csv = tmp_path / "imported-walk.csv"
        write_recording(csv, simulate_walk(duration_s=25.0, seed=41).recording())
        page.locator("#import-zone input[type=file]").set_input_files(str(csv))
        expect(page.locator("#import-result .verdict.ok")).to_contain_text(
            "from the imported file, not reviewed", timeout=60_000
        )
        trials = sorted(c.get(f"/api/sessions/{sid}").json()["trials"], key=lambda t: t["id"])
        assert len(trials) == 6
        ids = [t["id"] for t in trials]
        w1, w2, w3, w4, w5, w6 = ids
        r = c.patch(f"/api/trials/{w6}", json={"condition": BAREFOOT})
        assert r.status_code == 200, r.text
        c.post(f"/api/sessions/{sid}/close")
        closed = True

        # --- every walk is analysed, on its own clock ---------------------------------------
        analyses = {}
        for t in trials:
            assert t["analysis_problem"] is None, t
            r = c.get(f"/api/trials/{t['id']}/analysis")
            assert r.status_code == 200, (t["number"], r.text[:300])
            analyses[t["id"]] = a = r.json()
            for side in ("right", "left"):
                hs = a["sides"][side]["heel_strike_times_s"]
                assert not hs or hs[0] >= 0.0, (t["number"], hs[:3])
        assert analyses[w1]["calibration"]["window"][1] <= -PAUSE_S + 2.0
        for t in (w1, w3, w4, w5, w6):
            for side in ("right", "left"):
                assert analyses[t]["sides"][side]["cycles"] >= 3, (t, side)
        assert analyses[w4]["turns"], "walk 4's turns were not found"
        found = [set(p) for f in analyses[w5]["sensor_swaps"]["findings"] for p in f["pairs"]]
        assert {"right_thigh", "left_thigh"} in found

        # --- the default pool, per condition ---------------------------------------------------
        pooled = c.get(f"/api/sessions/{sid}/analysis").json()
        assert pooled["selection_is_default"] is True
        by = {w["trial_id"]: w for w in pooled["trials"]}
        assert [p["condition"] for p in pooled["conditions"]] == [
            "barefoot · self-selected",
            "orthosis · self-selected",
        ]
        barefoot, orthosis = pooled["conditions"]
        assert sorted(barefoot["trial_ids"]) == sorted([w1, w4, w6])
        assert orthosis["trial_ids"] == [w3]
        assert not by[w2]["included"] and "accepted cycle" in by[w2]["default_reason"]
        assert not by[w5]["included"]
        assert by[w5]["default_reason"].startswith("sensors probably swapped")
        assert not any(by[t]["differs"] for t in (w1, w4, w6)), [
            by[t]["consistency"] for t in (w1, w4, w6)
        ]
        # the numbers that reach the clinician: the simulator's truth, and the ages
        truth_normal = simulate_walk(duration_s=25.0, seed=1, preset="normal")
        truth_stiff = simulate_walk(duration_s=25.0, seed=1, preset="stiff_knee")
        walking = truth_normal.time_s > 6.0
        peak_normal = float(np.max(np.asarray(truth_normal.angles["right_knee_flexion"])[walking]))
        peak_stiff = float(np.max(np.asarray(truth_stiff.angles["right_knee_flexion"])[walking]))
        kfe3_bare = barefoot["parameters"]["right"]["KFE3"]["mean"]
        kfe3_orth = orthosis["parameters"]["right"]["KFE3"]["mean"]
        assert abs(kfe3_bare - peak_normal) < 3.0, (kfe3_bare, peak_normal)
        assert abs(kfe3_orth - peak_stiff) < 4.0, (kfe3_orth, peak_stiff)
        assert barefoot["parameters"]["left"]["KFE3"]["mean"] == pytest.approx(peak_normal, abs=3.0)

        # --- the visit in the browser: marks, conditions side by side ------------------------
        page.goto(f"{server.url}/#/patients/{pid}")  # away first: the session page again
        page.goto(f"{server.url}/#/sessions/{sid}")
        expect(page.locator("#walks .walk-item")).to_have_count(6, timeout=60_000)
        expect(page.locator(".badge-failed")).to_have_count(0)
        row5 = page.locator(f"#walks .walk-item[data-trial='{w5}']")
        expect(row5).to_contain_text("sensors probably swapped — resolve or tick to include")
        row2 = page.locator(f"#walks .walk-item[data-trial='{w2}']")
        expect(row2).to_contain_text(re.compile(r"no accepted cycle|\(needs 3\)"))
        page.locator("#visit").screenshot(path=str(shots / "clinic-visit-panel.png"))
        page.goto(f"{server.url}/#/sessions/{sid}/results")
        table = page.locator("#conditions-table")
        expect(table).to_be_visible(timeout=60_000)
        expect(table.locator("tr", has_text="KFE3")).to_contain_text(f"{kfe3_bare:.1f}")
        expect(table.locator("tr", has_text="KFE3")).to_contain_text(f"{kfe3_orth:.1f}")
        page.screenshot(path=str(shots / "clinic-visit-results.png"), full_page=True)
        page.goto(f"{server.url}/#/sessions/{sid}/trials/{w1}")
        expect(page.locator("#param-table")).to_be_visible(timeout=60_000)
        page.screenshot(path=str(shots / "clinic-visit-walk1.png"), full_page=True)

        # --- each walk's C3D: events inside its frames, at the analysis's heel strikes -------
        for t in (w1, w3, w4, w6):
            r = c.get(f"/api/trials/{t}/export.c3d")
            assert r.status_code == 200, r.text[:300]
            _c3d_events_in_frames(r.content, analyses[t])

        # --- the visit PDF lists every walk with its state, the patient's age ------------------
        r = c.get(f"/api/sessions/{sid}/report.pdf")
        assert r.status_code == 200, r.text[:300]
        from pypdf import PdfReader

        text = " ".join(p.extract_text() for p in PdfReader(io.BytesIO(r.content)).pages)
        text = " ".join(text.split())
        assert "sensors probably swapped" in text
        assert re.search(r"no accepted cycle|\(needs 3\)", text)
        assert "orthosis" in text and "barefoot" in text
        import datetime as dt

        age = _age(BIRTH, dt.date.today())
        assert re.search(rf"\b{age}\b", text), f"age {age} not in the PDF"
        name = r.headers.get("content-disposition", "")
        assert "visit" in name, name
    finally:
        if sid is not None and not locals().get("closed"):
            c.post(f"/api/sessions/{sid}/close")
        c.close()
