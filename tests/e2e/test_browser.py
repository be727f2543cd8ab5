"""The clinician's browser, end to end: a real server, Debian's Chromium, the simulator.

One walk through the whole flow (first-run setup -> patient -> session wizard -> calibration
-> live view -> ~20 s trial -> results -> reopen from the patient page -> log out and in),
plus the checks that cut across it: a patient named like an HTML tag stays text, no dialog
ever opens, the console stays free of errors, a sensor drop-out shows a banner, and a
WebSocket blip reconnects by itself.
"""

from __future__ import annotations

import json
import re
import time

import pytest
from gaitdash.storage import limits
from gaitdash.testing.browser import Server

pytest.importorskip("playwright.sync_api")
from playwright.sync_api import expect

from tests.helpers.browser import ADMIN, api_admin, shot

pytestmark = pytest.mark.e2e

XSS_NAME = "<img src=x onerror=alert(1)>"
SENSORS = (
    "pelvis",
    "right_thigh",
    "right_shank",
    "right_foot",
    "left_thigh",
    "left_shank",
    "left_foot",
)
TRIAL_S = 20


def points(page) -> int:
    return page.evaluate("() => window.gaitdashLive ? window.gaitdashLive.pointCount() : -1")


class LiveTap:
    """Routes the session's WebSocket through Playwright. Server messages pass to the page;
    while ``silent`` names a sensor, status messages are rewritten to say it sends nothing
    (a drop-out as the device reports it); ``cut()`` breaks the connection (a blip)."""

    def __init__(self, page):
        self.routes = []
        self.connections = 0
        self.silent: str | None = None
        page.route_web_socket(re.compile(r".*/api/sessions/\d+/live$"), self._handle)

    def _handle(self, ws):
        self.connections += 1
        server = ws.connect_to_server()
        server.on_message(lambda message: ws.send(self._rewrite(message)))
        self.routes.append(ws)

    def _rewrite(self, message):
        if self.silent is None or not isinstance(message, str) or '"status"' not in message[:20]:
            return message
        msg = json.loads(message)
        for s in msg["sensors"]:
            if s["sensor"] == self.silent:
                s.update(connected=False, rate_hz=0.0, last_sample_age_s=2.5, message="port lost")
        return json.dumps(msg)

    def inject(self, message: dict) -> None:
        self.routes[-1].send(json.dumps(message))

    def cut(self) -> None:
        self.routes[-1].close(code=1011, reason="test: network blip")


def test_clinician_flow(page, server, artifacts):
    watch = page.watch
    t_start = time.monotonic()
    tap = LiveTap(page)

    # --- first run: create the administrator, land logged in on the patient list --------
    page.goto(server.url + "/")
    expect(page.get_by_role("heading", name="Welcome to gaitdash")).to_be_visible()
    shot(page, artifacts, "01-setup")
    # the field limits and the shortest password are the server's (GET /api/parameters)
    expect(page.get_by_label("User name")).to_have_attribute("maxlength", str(limits.USERNAME))
    pw = page.get_by_label("Password (required)", exact=True)
    expect(pw).to_have_attribute("maxlength", str(limits.PASSWORD))
    expect(page.get_by_text(f"At least {limits.PASSWORD_MIN} characters.")).to_be_visible()
    page.get_by_label("User name").fill(ADMIN[0])
    page.get_by_label("Password (required)", exact=True).fill(ADMIN[1])
    page.get_by_label("Password again").fill("something else")
    page.get_by_role("button", name="Create administrator and log in").click()
    expect(page.locator(".field-error", has_text="the two passwords differ")).to_be_visible()
    page.get_by_label("Password again").fill(ADMIN[1])
    page.get_by_role("button", name="Create administrator and log in").click()
    expect(page.get_by_role("heading", name="Patients", exact=True)).to_be_visible()
    expect(page.locator("#whoami-text")).to_have_text("Logged in as admin (admin)")

    # --- a patient named like an HTML tag stays literal text -----------------------------
    page.get_by_role("link", name="New patient").click()
    page.get_by_label("Name (required)").fill(XSS_NAME)
    page.get_by_role("button", name="Create patient").click()
    expect(page.get_by_role("heading", name=XSS_NAME)).to_be_visible()
    assert page.locator("main img").count() == 0

    # --- create a patient, with validation messages first --------------------------------
    page.get_by_role("link", name="Patients", exact=True).first.click()
    page.get_by_role("link", name="New patient").click()
    page.get_by_role("button", name="Create patient").click()
    expect(page.locator(".field-error", has_text="enter the patient's name")).to_be_visible()
    page.get_by_label("Name (required)").fill("Ada Lovelace")
    page.get_by_label("Birth date").fill("2099-01-01")
    page.get_by_label("Height (cm)").fill("500")
    page.get_by_role("button", name="Create patient").click()
    expect(page.locator(".form-errors")).to_contain_text("the birth date is in the future")
    expect(page.locator(".form-errors")).to_contain_text("between 30 and 260 cm")
    expect(page.get_by_label("Height (cm)")).to_have_attribute("aria-invalid", "true")
    shot(page, artifacts, "02-patient-validation")
    page.get_by_label("Birth date").fill("1985-12-10")
    page.get_by_label("Height (cm)").fill("168")
    page.get_by_label("Affected side").select_option("right")
    page.get_by_label("Diagnosis").fill("ACL reconstruction")
    expect(page.get_by_label("Diagnosis")).to_have_attribute("maxlength", str(limits.DIAGNOSIS))
    page.get_by_role("button", name="Create patient").click()
    expect(page.get_by_role("heading", name="Ada Lovelace")).to_be_visible()

    # the list: search, and the tag-like name shown as text
    page.get_by_role("link", name="Patients", exact=True).first.click()
    expect(page.locator("table.patients .patient-link")).to_have_count(2)
    expect(page.locator("table.patients .patient-link", has_text=XSS_NAME)).to_have_text(XSS_NAME)
    page.get_by_label("Search patients").fill("lovel")
    expect(page.locator("table.patients .patient-link")).to_have_count(1)
    shot(page, artifacts, "03-patients-search")
    page.get_by_role("link", name="Ada Lovelace").click()

    # edit: one field
    page.get_by_role("link", name="Edit details").click()
    page.get_by_label("Mass (kg)").fill("61.5")
    page.get_by_role("button", name="Save changes").click()
    expect(page.locator(".details")).to_contain_text("61.5 kg")

    # --- new session wizard: simulator by default, serial ports listed --------------------
    page.get_by_role("link", name="New session").click()
    expect(page.locator("input[name=driver][value=simulator]")).to_be_checked()
    expect(page.locator("details.ports summary")).to_contain_text("Serial ports on this computer")
    page.get_by_role("button", name="Connect and continue").click()
    expect(page.get_by_role("heading", name="Place the sensors")).to_be_visible()
    expect(page.locator(".placement")).to_contain_text("sacrum")
    expect(page.locator(".placement")).to_contain_text("any orientation")
    expect(page.locator(".sensor-pill")).to_have_count(7, timeout=10_000)
    expect(page.locator("#dropout-banner")).to_be_hidden()
    shot(page, artifacts, "04-placement")

    # --- guided calibration: countdown, per-sensor stillness, reject + try again, accept -----
    page.get_by_role("button", name="Sensors are in place: go to calibration").click()
    page.get_by_role("button", name=re.compile("Start calibration")).click()
    expect(page.locator("#countdown")).to_be_visible()
    expect(page.locator(".countdown")).to_have_text(re.compile(r"^[1-5]$"))
    shot(page, artifacts, "05-calibration-countdown")
    expect(page.locator("#spread-table tbody tr")).to_have_count(7, timeout=20_000)
    expect(page.locator("#spread-table")).to_contain_text("Still")
    shot(page, artifacts, "06-calibration-result", full_page=True)
    # a refused calibration as the server reports it (the simulator stands too still to
    # fail): the reason, the sensor that moved, and "try again"
    spread = {s: 0.3 for s in SENSORS}
    spread["right_foot"] = 3.4
    reason = (
        "sensor right_foot moved 3.4° RMS during calibration (limit 2°): "
        "ask the patient to stand still and repeat"
    )
    tap.inject(
        {
            "type": "state",
            "state": "calibration_failed",
            "detail": reason,
            "trial_id": None,
            "calibration": {"accepted": False, "reason": reason, "spread_deg": spread},
        }
    )
    expect(page.locator(".verdict.bad")).to_contain_text("right_foot moved 3.4°")
    expect(page.locator("#spread-table tr.bad")).to_contain_text("Right foot")
    expect(page.locator("#spread-table tr.bad")).to_contain_text("Moved too much")
    shot(page, artifacts, "06b-calibration-refused")
    page.get_by_role("button", name="Try again").click()
    expect(page.locator("#countdown")).to_be_visible()
    expect(page.locator("#accept-calibration")).to_be_visible(timeout=20_000)
    page.locator("details.reject-box summary").click()
    page.get_by_label("A sensor was loose or slipped").check()
    page.get_by_role("button", name="Reject and calibrate again").click()
    expect(page.locator("#countdown")).to_be_visible()
    expect(page.locator("#accept-calibration")).to_be_visible(timeout=20_000)
    expect(page.locator(".rejections")).to_contain_text("A sensor was loose or slipped")
    page.get_by_role("button", name="Accept calibration").click()

    # --- live view: curves grow before and during the trial --------------------------------
    expect(page.locator("#live-charts .chart-plot .main-svg").first).to_be_attached(timeout=20_000)
    page.wait_for_function("() => window.gaitdashLive && window.gaitdashLive.pointCount() > 50")
    p0 = points(page)
    page.get_by_role("button", name="Start trial").click()
    expect(page.get_by_role("button", name="Stop trial")).to_be_visible()
    page.wait_for_timeout(2500)
    p1 = points(page)
    assert p1 > p0, f"live curves did not grow ({p0} -> {p1} points)"
    expect(page.locator("#trial-timer")).not_to_have_text("00:00.0")

    # a sensor drop-out (the device reports left_shank silent) shows a banner at the top, on
    # the sticky status bar, and it goes away when the sensor is back
    tap.silent = "left_shank"
    banner = page.locator("#dropout-banner")
    expect(banner).to_be_visible(timeout=5_000)
    expect(banner).to_contain_text("Left shank")
    expect(page.locator(".sensor-pill.bad")).to_have_count(1)
    assert banner.bounding_box()["y"] < 200, "the banner is not in view"
    shot(page, artifacts, "07-dropout-banner")
    tap.silent = None
    expect(banner).to_be_hidden(timeout=5_000)

    # a network blip: the socket is cut, the page reconnects by itself and keeps drawing
    before = tap.connections
    tap.cut()
    expect(page.locator(".link-state")).to_have_text(re.compile("Live data lost"), timeout=5_000)
    expect(page.locator(".link-state")).to_have_text("Live data: connected", timeout=15_000)
    assert tap.connections == before + 1
    p2 = points(page)
    page.wait_for_timeout(1500)
    full = page.evaluate("() => window.gaitdashLive.maxPoints")
    assert points(page) > p2 or points(page) >= full, "curves stopped after the reconnect"

    # record the rest of the ~20 s trial
    elapsed = page.evaluate("() => document.getElementById('trial-timer').textContent")
    minutes, seconds = elapsed.split(":")
    page.wait_for_timeout(max(0, (TRIAL_S - (int(minutes) * 60 + float(seconds)))) * 1000)
    shot(page, artifacts, "08-live-recording")
    stats = page.evaluate(
        "() => ({redraws: window.gaitdashLive.stats.redraws,"
        " messages: window.gaitdashLive.stats.messages})"
    )
    assert stats["redraws"] > 50 and stats["messages"] > 100, stats
    page.get_by_role("button", name="Stop trial").click()

    # --- results: curves with stance/swing boundary, Table 6, spatio-temporal, rejections ---
    expect(page.locator("#param-table")).to_be_visible(timeout=60_000)
    expect(page.locator("#param-table tbody tr")).to_have_count(9)
    for code in ("HFE1", "KFE3", "AFE2"):
        row = page.locator("#param-table tbody tr", has_text=code)
        # the normal range of the band shown, then each side's mean (SD) and LOW / HIGH flag
        expect(row.locator("td.range")).to_have_count(1)
        expect(row.locator("td[data-side]")).to_have_count(2)
        for cell in row.locator("td[data-side]").all_text_contents():
            # a flag: the badge, then its words for screen readers ("LOW: below the normal …")
            assert re.fullmatch(r"-?\d+\.\d \(\d+\.\d\)( (LOW|HIGH)\2: .*)?", cell.strip()), cell
    expect(page.locator("#spatio-table")).to_contain_text("Cadence")
    expect(page.locator("#spatio-table")).to_contain_text("Stance")
    expect(page.get_by_role("heading", name="Rejected cycles")).to_be_visible()
    expect(page.locator("#cycle-charts .js-plotly-plot")).to_have_count(9, timeout=30_000)
    # each chart: the grey normal band, 2 SD bands + 2 means, and a dashed toe-off line per side
    assert (
        page.locator("#cycle-charts .chart-plot").first.locator(".scatterlayer .trace").count() == 5
    )
    expect(page.locator("#band-caption")).to_contain_text("Grey band: mean ± 1 SD of")
    assert page.locator("#cycle-charts .chart-plot").first.locator(".shapelayer path").count() == 2
    csv = page.locator("#export-csv")
    href = csv.get_attribute("href")
    response = page.request.get(server.url + href)
    assert response.ok and response.text().splitlines()[0].startswith("#"), response.status
    pdf = page.request.get(server.url + page.locator("#export-pdf").get_attribute("href"))
    assert (
        pdf.ok and pdf.headers["content-type"] == "application/pdf" and pdf.body()[:5] == b"%PDF-"
    ), pdf.status
    zipped = page.request.get(server.url + page.locator("#export-zip").get_attribute("href"))
    assert zipped.ok and zipped.body()[:2] == b"PK", zipped.status
    shot(page, artifacts, "09-results", full_page=True)
    page.set_viewport_size({"width": 1920, "height": 1080})
    page.wait_for_timeout(600)
    shot(page, artifacts, "10-results-1920")
    page.set_viewport_size({"width": 1280, "height": 800})

    # --- reopen the session from the patient page --------------------------------------------
    page.locator(".breadcrumbs").get_by_role("link", name="Ada Lovelace").click()
    sessions = page.locator(".session-card")
    expect(sessions).to_have_count(1)
    expect(sessions.first.locator(".trial-item")).to_have_count(1)
    shot(page, artifacts, "11-patient-sessions")
    sessions.first.get_by_role("link", name=re.compile("Open session")).click()
    expect(page.get_by_role("button", name="Start trial")).to_be_visible()

    # rejected cycles are listed with their reasons (added to the real analysis here: the
    # simulator's walks have none)
    def with_rejection(route):
        response = route.fetch()
        body = response.json()
        body["sides"]["left"]["rejections"] = [
            {"start": 12.34, "end": 13.1, "reason": "no toe off detected"}
        ]
        body["sides"]["left"]["rejected_cycles"] = 1
        route.fulfill(response=response, json=body)

    page.route(re.compile(r".*/api/trials/\d+/analysis$"), with_rejection)
    page.locator(".session-trials").get_by_role("link", name=re.compile("Results of trial")).click()
    expect(page.locator("#param-table tbody tr")).to_have_count(9)
    expect(page.locator("#rejections-table")).to_contain_text("no toe off detected")
    expect(page.locator("#rejections-table")).to_contain_text("12.34")
    page.unroute(re.compile(r".*/api/trials/\d+/analysis$"))
    page.get_by_role("link", name="Back to the live session").click()
    # the live page folds the visit away; opened, it names what the report pools
    page.locator("#visit-details > summary").click()
    live_sid = re.search(r"#/sessions/(\d+)$", page.url).group(1)
    pooled = page.request.get(f"{server.url}/api/sessions/{live_sid}/analysis").json()
    expect(page.locator("#pool-line")).to_contain_text(pooled["caption"], timeout=30_000)
    expect(page.locator("#walks input.walk-count")).to_be_checked()

    # end the session: the device is released, the page says so
    page.get_by_role("button", name="End session").click()
    page.get_by_role("button", name="Yes, end session").click()
    expect(page.get_by_role("heading", name="Ada Lovelace")).to_be_visible()
    page.get_by_role("link", name=re.compile("Open session")).click()
    expect(page.locator(".lead")).to_contain_text("not live any more")
    page.get_by_role("link", name=re.compile("Results of walk 1")).click()
    expect(page.locator("#param-table")).to_be_visible()

    # --- log out, log in again -------------------------------------------------------------
    page.get_by_role("button", name="Log out").click()
    expect(page.get_by_role("heading", name="Log in")).to_be_visible()
    expect(page.locator("#whoami")).to_be_hidden()
    page.get_by_label("User name").fill(ADMIN[0])
    page.get_by_label("Password").fill(ADMIN[1])
    page.get_by_label("Password").press("Enter")
    expect(page.locator("#whoami-text")).to_have_text("Logged in as admin (admin)")

    # --- nothing fired, nothing failed ---------------------------------------------------------
    assert watch.dialogs == [], watch.dialogs
    assert watch.page_errors == [], watch.page_errors
    assert watch.console_errors == [], watch.console_errors
    print(f"\nflow took {time.monotonic() - t_start:.0f} s; screenshots in {artifacts}")


@pytest.fixture
def server_with_admin(tmp_path):
    """A server of the test's own whose administrator exists (set up through the API), so
    the test sees the login page whatever ran before it, and leaves the shared server's
    first run to the flow test."""
    srv = Server(tmp_path / "data").start()
    try:
        api_admin(srv).close()
        yield srv
    finally:
        srv.stop()


def test_keyboard_only_login_and_navigation(page, server_with_admin):
    """Tab order reaches the fields and buttons; Enter submits; focus lands on the heading."""
    watch = page.watch
    page.goto(server_with_admin.url + "/")
    expect(page.get_by_role("heading", name="Log in")).to_be_visible()
    expect(page.get_by_label("User name")).to_be_focused()
    page.keyboard.type(ADMIN[0])
    page.keyboard.press("Tab")
    expect(page.get_by_label("Password")).to_be_focused()
    page.keyboard.type(ADMIN[1])
    page.keyboard.press("Enter")
    expect(page.get_by_role("heading", name="Patients", exact=True)).to_be_focused()
    # the skip link is the first stop of the tab order
    page.keyboard.press("Shift+Tab")
    for _ in range(12):
        if page.evaluate("() => document.activeElement.classList.contains('skip-link')"):
            break
        page.keyboard.press("Shift+Tab")
    assert page.evaluate("() => document.activeElement.textContent") == "Skip to content"
    # wrong password: a message in words, no console error other than the 401 itself
    page.get_by_role("button", name="Log out").click()
    page.get_by_label("User name").fill(ADMIN[0])
    page.get_by_label("Password").fill("wrong password")
    page.get_by_role("button", name="Log in").click()
    expect(page.locator(".form-errors")).to_contain_text("wrong username or password")
    assert watch.dialogs == [] and watch.page_errors == []
    assert all("401" in e for e in watch.console_errors), watch.console_errors


def test_trend_compare_and_cycle_choice(page, server, artifacts, tmp_path):
    """A patient seen twice (a normal walk, then a stiff right knee): the patient page shows
    the trend; two sessions overlaid show the knee's loss of swing flexion as a negative
    change; on a trial's results the clinician leaves out two cycles and the curves and
    counts are recomputed from the rest."""
    from gaitdash.formats.recording_csv import write_recording
    from gaitdash.lab.simulate import simulate_walk

    c = api_admin(server)
    pid = c.post("/api/patients", json={"name": "Grace Hopper"}).json()["id"]
    sessions, trials = [], []
    for i, preset in enumerate(("normal", "stiff_knee")):
        sid = c.post(
            f"/api/patients/{pid}/sessions", json={"device": {"driver": "simulator"}}
        ).json()["id"]
        f = tmp_path / f"walk-{i}.csv"
        write_recording(f, simulate_walk(duration_s=30, seed=10 + i, preset=preset).recording())
        with open(f, "rb") as fh:
            r = c.post(f"/api/sessions/{sid}/trials/import", files={"file": (f.name, fh)})
        assert r.status_code == 201, r.text
        trials.append(r.json()["id"])
        c.post(f"/api/sessions/{sid}/close")
        sessions.append(sid)
    truth = [c.get(f"/api/trials/{t}/analysis").json() for t in trials]

    watch = page.watch
    page.goto(server.url + "/#/login")
    page.get_by_label("User name").fill(ADMIN[0])
    page.get_by_label("Password").fill(ADMIN[1])
    page.get_by_label("Password").press("Enter")
    expect(page.locator("#whoami-text")).to_contain_text("Logged in as")
    page.goto(f"{server.url}/#/patients/{pid}")
    # --- the trend: six parameters and the GPS, one line per side, a point per trial --------
    expect(page.locator("#trend-charts .js-plotly-plot")).to_have_count(7, timeout=30_000)
    # per side: the session points joined by a line, and the sessions' walks as faint dots
    first = page.locator("#trend-charts .js-plotly-plot").first
    assert first.locator(".scatterlayer .trace").count() == 4
    for k in range(4):  # one walk per session here: two dots, two points
        assert first.locator(".scatterlayer .trace").nth(k).locator(".point").count() == 2
    shot(page, artifacts, "20-patient-trend", full_page=True)

    # --- compare the two sessions ---------------------------------------------------------------
    form = page.locator("#compare-form")
    expect(form.get_by_label("First session (solid)")).to_have_value(str(sessions[0]))
    expect(form.get_by_label("Second session (dashed)")).to_have_value(str(sessions[1]))
    form.get_by_label("Second session (dashed)").select_option(str(sessions[0]))
    form.get_by_role("button", name="Compare").click()
    expect(form.locator(".field-error")).to_have_text("Choose two different sessions.")
    form.get_by_label("Second session (dashed)").select_option(str(sessions[1]))
    form.get_by_role("button", name="Compare").click()
    expect(page.locator("#compare-charts .js-plotly-plot")).to_have_count(9, timeout=30_000)
    # per chart: normal band, then per side A's band and mean, B's two SD bounds and mean
    assert (
        page.locator("#compare-charts .chart-plot").first.locator(".scatterlayer .trace").count()
        == 11
    )
    # the Gait Profile Score of the right side rises with the stiff knee
    gps = page.locator("#compare-gps tbody tr", has_text="Right").locator("td")
    assert float(gps.all_inner_texts()[2].replace("−", "-")) > 1, gps.all_inner_texts()
    row = page.locator("#compare-table tbody tr", has_text="KFE3")
    # normal range, then per side: first, second (each with its LOW / HIGH flag), change
    cells = row.locator("td").all_inner_texts()
    kfe3 = [truth[k]["sides"]["right"]["parameters"]["KFE3"]["mean"] for k in (0, 1)]
    assert cells[1].split()[0] == f"{kfe3[0]:.1f}" and cells[2].split()[0] == f"{kfe3[1]:.1f}", (
        cells,
        kfe3,
    )
    change = float(cells[3].replace("−", "-"))
    assert change == pytest.approx(kfe3[1] - kfe3[0], abs=0.051) and change < -15
    # every Table 6 and spatio-temporal parameter, named and rounded as the catalogue says
    cat = c.get("/api/parameters").json()["parameters"]
    table6 = [p for p in cat if p["group"] == "table6"]
    spatio = [p for p in cat if p["group"] == "spatiotemporal"]
    heads = page.locator("#compare-table tbody th").all_inner_texts()
    assert heads == [f"{p['id']} {p['heading']}" for p in table6] + [p["heading"] for p in spatio]
    stride = page.locator("#compare-table tbody tr", has_text="Stride time").locator("td").nth(1)
    assert re.fullmatch(r"\d+\.\d{3}", stride.inner_text()), stride.inner_text()  # decimals: 3
    pdf = page.request.get(server.url + page.locator("#export-compare-pdf").get_attribute("href"))
    assert pdf.ok and pdf.body()[:5] == b"%PDF-"
    shot(page, artifacts, "21-compare", full_page=True)

    # --- choose the cycles that count -------------------------------------------------------------
    page.goto(f"{server.url}/#/sessions/{sessions[0]}/trials/{trials[0]}")
    # the results name every parameter as /api/parameters does; cadence is mean (SD) too
    expect(page.locator("#param-table tbody tr")).to_have_count(len(table6))
    for p, row in zip(table6, page.locator("#param-table tbody th").all_inner_texts(), strict=True):
        assert row.strip() == f"{p['id']} {p['label']}", row
    rows = page.locator("#spatio-table tbody th").all_inner_texts()
    assert rows == ["Accepted cycles"] + [p["heading"] for p in spatio], rows
    for p in spatio:
        if p["id"] not in truth[0]["sides"]["right"]["spatiotemporal"]:
            continue
        nd = p["decimals"]
        cells = page.locator("#spatio-table tbody tr", has_text=p["heading"]).locator("td")
        cell = cells.first.inner_text()
        assert re.fullmatch(rf"-?\d+\.\d{{{nd}}} \(\d+\.\d{{{nd}}}\)", cell), (p, cell)
    boxes = page.locator("#cycle-choice input[data-side=right]")
    n = len(truth[0]["sides"]["right"]["cycle_list"])
    expect(boxes).to_have_count(n)
    n_ok = truth[0]["sides"]["right"]["cycles"]
    assert n_ok >= 10
    expect(page.locator(".legend")).to_contain_text(f"Right: mean ± SD of {n_ok} cycles")
    for i in (0, 1):
        page.get_by_label(re.compile(rf"^Cycle {i + 1}:")).first.uncheck()
    page.get_by_role("button", name="Recompute with the ticked cycles").click()
    expect(page.locator(".legend")).to_contain_text(
        f"Right: mean ± SD of {n_ok - 2} cycles", timeout=30_000
    )
    expect(page.locator("#rejections-table")).to_contain_text("excluded by the clinician")
    expect(page.locator("#cycle-choice input[data-side=right]").nth(0)).not_to_be_checked()
    expect(page.locator("#cycle-choice input[data-side=right]").nth(2)).to_be_checked()
    after = c.get(f"/api/trials/{trials[0]}/analysis").json()["sides"]["right"]
    assert (
        after["cycles"] == n_ok - 2
        and after["cycle_list"][0]["reason"] == "excluded by the clinician"
    )
    shot(page, artifacts, "22-cycle-choice", full_page=True)
    assert watch.dialogs == [] and watch.page_errors == [], (watch.dialogs, watch.page_errors)
    assert watch.console_errors == [], watch.console_errors
