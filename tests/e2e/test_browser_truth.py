"""The page must not lie: a stalled link is shown as such with grey pills and
gaps in the curves; the calibration decision is the clinician's, stored on the server;
leaving a recording asks first, in a dialog of the page's own; a second tab follows; a
recording CSV can be imported in the browser and a calibration-only file is refused."""

from __future__ import annotations

import re
import time

import httpx
import pytest

pytest.importorskip("playwright.sync_api")
from gaitdash.testing.sessions import calibrate, own_admin
from playwright.sync_api import expect

from tests.helpers.browser import login

pytestmark = pytest.mark.e2e

USER = ("truth-admin", "correct horse 3")
LIVE = re.compile(r".*/api/sessions/\d+/live$")


def _client(server) -> httpx.Client:
    """An administrator of our own (the first-run set-up may belong to test_browser.py)."""
    from tests.helpers.browser import ADMIN

    return own_admin(server, USER, (ADMIN,))


def _login(page, server) -> None:
    login(page, server, USER)


def _session(c, name: str) -> tuple[int, int]:
    pid = c.post("/api/patients", json={"name": name}).json()["id"]
    r = c.post(f"/api/patients/{pid}/sessions", json={"device": {"driver": "simulator"}})
    assert r.status_code == 201, r.text
    return pid, r.json()["id"]


# The hip flexion curve as plotted (right leg): the longest line segment drawn between two
# points ("joined", s) and the longest distance between two points with a break between
# them ("spanned", s).
LINES = """() => {
  const d = window.gaitdashLive.plots.hip_flexion.data[0];
  let joined = 0, spanned = 0, lastX = null, broken = false;
  for (let i = 0; i < d.x.length; i += 1) {
    if (d.y[i] === null || d.y[i] === undefined) { broken = true; continue; }
    if (lastX !== null) {
      if (broken) spanned = Math.max(spanned, d.x[i] - lastX);
      else joined = Math.max(joined, d.x[i] - lastX);
    }
    lastX = d.x[i];
    broken = false;
  }
  return { joined, spanned };
}"""


def _seconds(clock: str) -> float:
    minutes, seconds = clock.split(":")
    return int(minutes) * 60 + float(seconds)


class StallTap:
    """The session's WebSocket through Playwright. While ``stalled``, the server's messages
    are not passed on and the connection stays open (a hung server, a lost network); the
    page's close is never answered, as on a hung socket."""

    def __init__(self, page):
        self.stalled = False
        self.connections = 0
        page.route_web_socket(LIVE, self._handle)

    def _handle(self, ws):
        self.connections += 1
        server = ws.connect_to_server()
        server.on_message(lambda message: None if self.stalled else ws.send(message))
        ws.on_close(lambda code, reason: None)  # the close handshake never completes


def test_a_stalled_link_is_shown_and_the_curves_keep_the_gap(page, server):
    """No data for 2 s during a trial: 'no live data for N s' counting up and grey pills; the
    hung socket is abandoned for a new one; when data flows again the curves have a break
    where nothing came, and the trial started meanwhile (the first one stopped) is shown, its
    timer counting from the server's start."""
    c = _client(server)
    _, sid = _session(c, "Stall Test")
    calibrate(c, sid, timeout=60)
    first = c.post(f"/api/sessions/{sid}/trials").json()["id"]
    tap = StallTap(page)
    _login(page, server)
    page.goto(f"{server.url}/#/sessions/{sid}")
    expect(page.get_by_role("button", name="Stop trial")).to_be_visible()
    page.wait_for_function("() => window.gaitdashLive && window.gaitdashLive.pointCount() > 50")
    link = page.locator(".link-state")
    expect(link).to_have_text("Live data: connected")
    expect(page.locator(".sensor-pill.ok")).to_have_count(7)

    tap.stalled = True
    stalled_at = time.monotonic()
    expect(link).to_have_text(
        re.compile(r"^No live data for \d+ s, the recording may be affected"), timeout=2_800
    )
    expect(page.locator(".sensor-pill.stale")).to_have_count(7, timeout=500)
    expect(page.locator(".sensor-pill.ok")).to_have_count(0)
    assert time.monotonic() - stalled_at < 3.0
    # the trial is stopped and another started meanwhile (another tab): this page cannot know
    assert c.post(f"/api/trials/{first}/stop").status_code == 200
    r = c.post(f"/api/sessions/{sid}/trials")
    assert r.status_code == 201, r.text
    tid, started = r.json()["id"], time.monotonic()
    # the count goes up, and the hung socket is dropped for a new one without its close
    expect(link).to_have_text(re.compile(r"No live data for [3-9] s"), timeout=6_000)
    deadline = time.monotonic() + 8
    while tap.connections < 2 and time.monotonic() < deadline:
        page.wait_for_timeout(200)
    assert tap.connections >= 2, "the hung socket was never abandoned"
    page.wait_for_timeout(max(0, 1000 * (4 - (time.monotonic() - started))))

    tap.stalled = False
    expect(link).to_have_text("Live data: connected", timeout=15_000)
    expect(page.locator(".sensor-pill.stale")).to_have_count(0)
    walk = next(
        t["number"] for t in c.get(f"/api/sessions/{sid}").json()["trials"] if t["id"] == tid
    )
    # the walk's one name, its trial id in small print
    expect(page.locator(".trial-label")).to_contain_text(
        f"Walk {walk} recording (trial id {tid})", timeout=10_000
    )
    expect(page.locator("#trial-timer")).not_to_have_text("00:00.0")
    # the timer follows the server's start of the new trial once the page has asked the
    # server what changed during the stall (an asynchronous fetch after the reconnect: allowed
    # 6 s, since on a loaded machine the fetch and the next repaint can each take a second)
    readings = []
    deadline = time.monotonic() + 6.0
    while True:
        shown = _seconds(page.locator("#trial-timer").text_content())
        elapsed = time.monotonic() - started
        readings.append((shown, round(elapsed, 2)))
        if elapsed - 1.5 <= shown <= elapsed + 1.5 or time.monotonic() > deadline:
            break
        page.wait_for_timeout(200)
    assert elapsed - 1.5 <= shown <= elapsed + 1.5, readings
    page.wait_for_function("() => window.gaitdashLive.gapCount() >= 1", timeout=10_000)
    page.wait_for_timeout(1500)  # drawing goes on after the break
    lines = page.evaluate(LINES)
    # the stall (4 s and more) is a hole in the plotted curve, no line drawn across it
    assert lines["spanned"] >= 2.5, lines
    assert lines["joined"] < 0.5, lines
    assert c.post(f"/api/trials/{tid}/stop").status_code == 200
    c.post(f"/api/sessions/{sid}/close")
    assert page.watch.dialogs == [] and page.watch.page_errors == [], page.watch.page_errors


def test_decision_guards_and_a_second_tab(page, context, server):
    """The clinician decides on the calibration (stored: a reload keeps it); a second tab's
    trial list follows; log out, Back and End session during a trial ask first, naming it."""
    c = _client(server)
    pid, sid = _session(c, "Guard Test")
    _login(page, server)
    page.goto(f"{server.url}/#/sessions/{sid}")
    page.get_by_role("button", name="Sensors are in place: go to calibration").click()
    page.get_by_role("button", name=re.compile("Start calibration")).click()
    state = page.locator(".engine-state")
    expect(state).to_contain_text("calibrated, awaiting your decision", timeout=30_000)
    expect(page.locator("#calibration-status")).to_contain_text("awaiting your decision")
    # not decided: the server refuses a trial too
    assert c.post(f"/api/sessions/{sid}/trials").status_code == 409
    page.get_by_role("button", name="Accept calibration").click()
    expect(state).to_contain_text("calibration 1 accepted")
    expect(page.get_by_role("button", name="Start trial")).to_be_enabled()
    page.reload()
    expect(state).to_contain_text("calibration 1 accepted")
    expect(page.get_by_role("button", name="Start trial")).to_be_enabled()
    cal = c.get(f"/api/sessions/{sid}").json()["calibrations"][0]
    assert cal["decision"] == "accepted" and cal["decided_by"] == USER[0]

    tab2 = context.new_page()
    tab2.set_default_timeout(20_000)
    from tests.helpers.browser import PageWatch

    tab2.watch = PageWatch(tab2)
    tab2.goto(f"{server.url}/#/sessions/{sid}")
    expect(tab2.get_by_role("button", name="Start trial")).to_be_visible()
    expect(tab2.locator(".session-trials")).to_contain_text("No trials recorded")

    page.get_by_role("button", name="Start trial").click()
    expect(page.get_by_role("button", name="Stop trial")).to_be_visible()
    tid = c.get(f"/api/sessions/{sid}").json()["live"]["trial_id"]
    trials = c.get(f"/api/sessions/{sid}").json()["trials"]
    walk = f"Walk {next(t['number'] for t in trials if t['id'] == tid)}"
    # the second tab: the trial in its list, and recording there too
    expect(tab2.locator(".session-trials .trial-item")).to_have_count(1, timeout=10_000)
    expect(tab2.locator(".session-trials")).to_contain_text(f"Walk 1 (trial id {tid})")
    expect(tab2.locator(".session-trials")).to_contain_text("Recording")
    expect(tab2.get_by_role("button", name="Stop trial")).to_be_visible()

    dialog = page.locator("#guard-dialog")
    # log out: asked, and kept
    page.get_by_role("button", name="Log out").click()
    expect(dialog).to_be_visible()
    expect(dialog).to_contain_text(f"{walk} is recording (trial id {tid}). Stop it and log out?")
    dialog.get_by_role("button", name="Keep recording").click()
    expect(dialog).to_have_count(0)
    expect(page.locator("#whoami-text")).to_contain_text("Logged in as")
    expect(page.get_by_role("button", name="Stop trial")).to_be_visible()
    # Back: asked, and kept
    page.go_back()
    expect(dialog).to_be_visible()
    expect(dialog).to_contain_text(
        f"{walk} is recording (trial id {tid}). Stop it and leave this page?"
    )
    dialog.get_by_role("button", name="Keep recording").click()
    expect(dialog).to_have_count(0)
    assert page.url.endswith(f"#/sessions/{sid}"), page.url
    expect(page.get_by_role("button", name="Stop trial")).to_be_visible()
    assert c.get(f"/api/sessions/{sid}").json()["state"] == "recording"
    # closing the tab (or reloading): the browser's own question, dismissed here: kept
    with page.expect_event("dialog") as asked:
        page.close(run_before_unload=True)
    assert asked.value.type == "beforeunload"
    expect(page.get_by_role("button", name="Stop trial")).to_be_visible()
    assert [d.split(":")[0] for d in page.watch.dialogs] == ["beforeunload"], page.watch.dialogs
    page.watch.dialogs.clear()
    # End session: asked, then the trial is stopped and the session ended
    page.get_by_role("button", name="End session").click()
    expect(dialog).to_contain_text(
        f"{walk} is recording (trial id {tid}). Stop it and end the session?"
    )
    dialog.get_by_role("button", name=f"Stop {walk.lower()} and end the session").click()
    expect(page.get_by_role("heading", name="Guard Test", exact=True)).to_be_visible(timeout=60_000)
    trial = next(t for t in c.get(f"/api/sessions/{sid}").json()["trials"] if t["id"] == tid)
    assert trial["state"] == "stopped" and trial["n_samples"] > 0, trial
    expect(tab2.get_by_role("heading", name="This session has ended")).to_be_visible(timeout=10_000)
    for p in (page, tab2):
        assert p.watch.dialogs == [] and p.watch.page_errors == [], (
            p.watch.dialogs,
            p.watch.page_errors,
        )
    tab2.close()
    assert pid


def test_import_a_recording_in_the_browser(page, server, tmp_path):
    """A recording CSV chosen or dropped on the session is stored as a trial; a file with only
    the calibration window is refused in words and nothing is stored."""
    from gaitdash.formats.recording_csv import write_recording
    from gaitdash.lab.simulate import simulate_walk

    c = _client(server)
    _, sid = _session(c, "Import Test")
    c.post(f"/api/sessions/{sid}/close")
    walk = tmp_path / "walk.csv"
    write_recording(walk, simulate_walk(duration_s=20, seed=5, sampling_rate_hz=50).recording())
    lines = walk.read_text().splitlines()
    rows = [ln for ln in lines if not ln.startswith("#")]
    standing = "\n".join(
        [ln for ln in lines if ln.startswith("#")]
        + [rows[0]]
        + [r for r in rows[1:] if float(r.split(",")[0]) <= 5.0]
    )

    _login(page, server)
    page.goto(f"{server.url}/#/sessions/{sid}")
    zone = page.locator("#import-zone")
    expect(zone).to_be_visible()
    expect(page.locator("#walks")).to_contain_text("No trials recorded")
    # the calibration window only, dropped on the zone: refused, in words
    page.evaluate(
        """([name, text]) => {
          const dt = new DataTransfer();
          dt.items.add(new File([text], name, { type: "text/csv" }));
          const zone = document.getElementById("import-zone");
          for (const type of ["dragover", "drop"]) {
            const init = { dataTransfer: dt, bubbles: true, cancelable: true };
            zone.dispatchEvent(new DragEvent(type, init));
          }
        }""",
        ["standing.csv", standing],
    )
    result = page.locator("#import-result")
    expect(result).to_contain_text("standing.csv was not imported", timeout=30_000)
    expect(result).to_contain_text("only the calibration window")
    assert c.get(f"/api/sessions/{sid}").json()["trials"] == []
    # the whole recording, chosen with the file input: stored as a trial, listed
    zone.locator("input[type=file]").set_input_files(str(walk))
    expect(result).to_contain_text("walk.csv was stored as walk 1", timeout=60_000)
    expect(result).to_contain_text("recorded: unknown")  # the file does not say
    expect(result).to_contain_text("its calibration is from the imported file, not reviewed")
    expect(page.locator("#walks .walk-item")).to_have_count(1)
    trials = c.get(f"/api/sessions/{sid}").json()["trials"]
    assert len(trials) == 1 and trials[0]["n_samples"] > 0
    result.get_by_role("link", name=re.compile("Results of walk 1")).click()
    expect(page.locator("#param-table tbody tr")).to_have_count(9, timeout=30_000)
    # imported: nobody reviewed its calibration (it used to say "accepted by <user>")
    expect(page.locator("#calibration-record")).to_contain_text(
        "Calibration 1 of this session, from the imported file, not reviewed"
    )
    assert page.watch.dialogs == [] and page.watch.page_errors == [], page.watch.page_errors
