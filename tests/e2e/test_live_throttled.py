"""The live page must not cry wolf (a slow computer is not a silent link).

A slow computer is not a lost link: with Chromium's CPU throttled 5x (as a busy clinic PC
drawing nine charts) the record page streams a minute of healthy simulated data from a real
server without ever saying "No live data" and without reconnecting, and its charts keep
moving. A frozen server (SIGSTOP) is still reported within 2 s, and the page recovers when it
runs again (SIGCONT). All sensors silent at once is one line about the receiver, not one
drop-out per sensor; stopping a trial shows no drop-out and breaks no curve.

The server of this module is its own (it is frozen on purpose), with its own account.
With ``-s`` the streaming test prints its figures (page stalls, redraw costs, how long the
frozen server took to be shown); ``LIVE_THROTTLE``, ``LIVE_STREAM_S`` and ``LIVE_VIEWPORT``
(e.g. ``1920x1080``) change its throttling rate, length and window for a measurement.
"""

from __future__ import annotations

import json
import os
import re
import signal
import time

import httpx
import pytest

pytest.importorskip("playwright.sync_api")
from gaitdash.testing.browser import PLOTLY_PATH, Server, plotly_js
from gaitdash.testing.sessions import calibrate, own_admin
from playwright.sync_api import expect

from tests.helpers.browser import PageWatch, login

pytestmark = pytest.mark.e2e

USER = ("live-admin", "correct horse 18")
LIVE = re.compile(r".*/api/sessions/\d+/live$")
THROTTLE = float(os.environ.get("LIVE_THROTTLE", "5"))
STREAM_S = float(os.environ.get("LIVE_STREAM_S", "60"))
VIEWPORT = tuple(int(v) for v in os.environ.get("LIVE_VIEWPORT", "1280x800").split("x"))

# Every text the page ever shows that speaks of lost data, with the time it appeared
# (performance.now(), ms), gathered by a MutationObserver from the first script on: a
# message shown for a moment between two polls of the test is caught too. The page is a
# single-page app (hash routes), so the record survives the move to the results.
WATCH = r"""
(() => {
  const PATTERN = new RegExp("No live data|Live data lost|dropped out|has sent no data"
    + "|is not connected|No data from any sensor");
  window.__alarms = [];
  window.__maxGaps = 0;
  const seen = new Set();
  const look = () => {
    for (const el of document.querySelectorAll(".link-state, #dropout-banner")) {
      const t = el.hidden ? "" : el.textContent;
      if (t && PATTERN.test(t) && !seen.has(t)) {
        seen.add(t);
        window.__alarms.push([performance.now(), t]);
      }
    }
    const live = window.gaitdashLive;
    if (live && live.stats) window.__maxGaps = Math.max(window.__maxGaps, live.stats.gaps);
  };
  // message arrival, as the page's own handler sees it: the longest gaps between two
  // messages of the live socket, and how late a 100 ms timer fires (the main thread's stalls)
  window.__msgGaps = [];
  window.__timerLate = [];
  const Native = window.WebSocket;
  function Watched(...args) {
    const ws = new Native(...args);
    let last = null;
    ws.addEventListener("message", () => {
      const now = performance.now();
      if (last !== null && now - last > 300) window.__msgGaps.push([now, now - last]);
      last = now;
    });
    return ws;
  }
  Watched.prototype = Native.prototype;
  for (const k of ["CONNECTING", "OPEN", "CLOSING", "CLOSED"]) Watched[k] = Native[k];
  window.WebSocket = Watched;
  let due = performance.now() + 100;
  setInterval(() => {
    const now = performance.now();
    if (now - due > 300) window.__timerLate.push([now, now - due]);
    due = now + 100;
  }, 100);
  new MutationObserver(look).observe(document,
    { subtree: true, childList: true, characterData: true, attributes: true });
  setInterval(look, 20);
})();
"""


@pytest.fixture(scope="module")
def live_server(tmp_path_factory):
    srv = Server(tmp_path_factory.mktemp("gaitdash-live")).start()
    yield srv
    if srv.proc is not None and srv.proc.poll() is None:
        os.kill(srv.proc.pid, signal.SIGCONT)  # never leave it frozen
    srv.stop()


@pytest.fixture
def live_page(browser, live_server):
    ctx = browser.new_context(
        viewport={"width": VIEWPORT[0], "height": VIEWPORT[1]}, locale="en-GB"
    )
    if not live_server.serves_plotly():
        path = str(plotly_js())
        ctx.route(
            f"**{PLOTLY_PATH}",
            lambda route: route.fulfill(path=path, content_type="text/javascript; charset=utf-8"),
        )
    ctx.add_init_script(WATCH)
    pg = ctx.new_page()
    pg.set_default_timeout(30_000)
    pg.watch = PageWatch(pg)
    pg.live_opens = []
    pg.row_gaps = []  # holes in the rows the browser received (s), as the network saw them

    def opened(ws):
        if not LIVE.match(ws.url):
            return
        pg.live_opens.append(ws.url)
        last = [None]

        def frame(payload):
            if not isinstance(payload, str) or not payload.startswith('{"type":"angles"'):
                return
            t = json.loads(payload)["t"]
            if t and last[0] is not None and t[0] - last[0] > 0.03:
                pg.row_gaps.append(round(t[0] - last[0], 3))
            last[0] = t[-1] if t else last[0]

        ws.on("framereceived", frame)

    pg.on("websocket", opened)
    yield pg
    ctx.close()


def _client(srv) -> httpx.Client:
    return own_admin(srv, USER)


def _recording_session(c: httpx.Client, name: str) -> tuple[int, int]:
    """A simulator session, calibrated and accepted, with a trial recording (the patient
    walks): (session id, trial id)."""
    pid = c.post("/api/patients", json={"name": name}).json()["id"]
    r = c.post(f"/api/patients/{pid}/sessions", json={"device": {"driver": "simulator"}})
    assert r.status_code == 201, r.text
    sid = r.json()["id"]
    calibrate(c, sid, timeout=60)
    r = c.post(f"/api/sessions/{sid}/trials")
    assert r.status_code == 201, r.text
    return sid, r.json()["id"]


def _close(c: httpx.Client, sid: int, tid: int) -> None:
    c.post(f"/api/trials/{tid}/stop")  # 409 when stopped already
    c.post(f"/api/sessions/{sid}/close")


def _open_record_page(page, srv, sid: int) -> None:
    login(page, srv, USER)
    page.goto(f"{srv.url}/#/sessions/{sid}")
    expect(page.get_by_role("button", name="Stop trial")).to_be_visible()
    page.wait_for_function("() => window.gaitdashLive && window.gaitdashLive.pointCount() > 50")
    expect(page.locator(".link-state")).to_have_text("Live data: connected")


# the live curves as drawn: the newest x (s) of the nine plots and how many redraws so far
DRAWN = """() => {
  const live = window.gaitdashLive;
  let newest = null;
  for (const plot of Object.values(live.plots)) {
    const x = plot.data[0].x;
    if (x.length && (newest === null || x[x.length - 1] > newest)) newest = x[x.length - 1];
  }
  return { newest, redraws: live.stats.redraws,
           frames: live.stats.frames, costs: live.stats.costMs.slice(-200) };
}"""


def _alarms(page) -> list:
    return page.evaluate("() => window.__alarms")


def test_throttled_page_streams_a_minute_without_alarm_and_reports_a_frozen_server(
    live_page, live_server, artifacts
):
    page, srv = live_page, live_server
    c = _client(srv)
    sid, tid = _recording_session(c, "Throttle Test")
    try:
        _open_record_page(page, srv, sid)
        cdp = page.context.new_cdp_session(page)
        cdp.send("Emulation.setCPUThrottlingRate", {"rate": THROTTLE})
        link = page.locator(".link-state")

        samples = []
        start = time.monotonic()
        while time.monotonic() - start < STREAM_S:
            page.wait_for_timeout(5_000)
            samples.append((round(time.monotonic() - start, 1), page.evaluate(DRAWN)))
        alarms = _alarms(page)
        gaps = page.evaluate("() => window.__msgGaps")
        late = page.evaluate("() => window.__timerLate")
        longest_gap = max((g for _, g in gaps), default=0)
        latest_tick = max((g for _, g in late), default=0)
        print(
            f"\nmessage gaps > 0.3 s: {len(gaps)}, longest {longest_gap:.0f} ms; "
            f"100 ms timer late > 0.3 s: {len(late)}, latest {latest_tick:.0f} ms"
        )
        drawn_gaps = page.evaluate("() => window.gaitdashLive.stats.gaps")
        print(f"holes in the rows received: {page.row_gaps}; breaks drawn: {drawn_gaps}")
        assert alarms == [], f"the page cried wolf while data flowed: {alarms}"
        assert len(page.live_opens) == 1, f"the page reconnected: {page.live_opens}"
        # the charts kept moving: over every 10 s the newest point drawn moved on by at least
        # 6 s (the simulator's clock runs with the wall clock)
        for (t0, a), (t1, b) in zip(samples, samples[2:], strict=False):
            assert b["newest"] - a["newest"] >= 6.0, (t0, t1, a["newest"], b["newest"])
            assert b["redraws"] > a["redraws"], (t0, t1)
        costs = sorted(samples[-1][1]["costs"])
        print(
            f"\nthrottled {THROTTLE}x: redraws {samples[-1][1]['redraws']} in "
            f"{samples[-1][0]:.0f} s, frames {samples[-1][1]['frames']}, "
            f"median redraw {costs[len(costs) // 2]:.1f} ms, slowest {costs[-1]:.1f} ms"
        )

        # (a screenshot stalls a throttled page for seconds: taken after the measurement)
        page.screenshot(path=str(artifacts / "live-throttled.png"))
        page.wait_for_timeout(3_000)

        # a frozen server: said within 2 s, still under throttling (timed on the page's clock:
        # from just before the SIGSTOP to the moment the words appeared, MutationObserver)
        stopped_at = page.evaluate("() => performance.now()")
        os.kill(srv.proc.pid, signal.SIGSTOP)
        try:
            expect(link).to_have_text(re.compile(r"^No live data for \d+ s"), timeout=6_000)
            expect(page.locator(".sensor-pill.stale")).to_have_count(7, timeout=1_000)
            shown = [t for t, words in _alarms(page) if words.startswith("No live data")]
            said = (shown[0] - stopped_at) / 1000
            page.wait_for_timeout(2_000)
        finally:
            os.kill(srv.proc.pid, signal.SIGCONT)
        stalls = [
            (round((t - stopped_at) / 1000, 2), round(late))
            for t, late in page.evaluate("() => window.__timerLate")
            if t > stopped_at
        ]
        assert said <= 2.0, (
            f"the frozen server was reported after {said:.2f} s; page stalls {stalls}"
        )
        print(f"frozen server reported after {said:.2f} s")
        expect(link).to_have_text("Live data: connected", timeout=20_000)
        expect(page.locator(".sensor-pill.ok")).to_have_count(7, timeout=10_000)
        before = page.evaluate(DRAWN)
        page.wait_for_timeout(4_000)
        after = page.evaluate(DRAWN)
        assert after["newest"] - before["newest"] >= 2.0, (before, after)
        assert page.watch.page_errors == [], page.watch.page_errors
    finally:
        _close(c, sid, tid)


class StatusTap:
    """The session's WebSocket through Playwright, with every status message rewritten
    while ``silent`` as the server writes it when nothing comes from any sensor (the
    receiver unplugged): each sensor connected but with its last sample ``age`` s old."""

    def __init__(self, page):
        self.silent = False
        self.age = 2.4
        page.route_web_socket(LIVE, self._handle)

    def _rewrite(self, message):
        if not self.silent or not isinstance(message, str) or '"status"' not in message:
            return message
        m = json.loads(message)
        if m.get("type") != "status":
            return message
        for s in m["sensors"]:
            s.update(rate_hz=0.0, last_sample_age_s=self.age, message="no data")
        return json.dumps(m)

    def _handle(self, ws):
        server = ws.connect_to_server()
        server.on_message(lambda message: ws.send(self._rewrite(message)))


def test_all_sensors_silent_is_one_line_and_stop_cries_no_dropout(live_page, live_server):
    page, srv = live_page, live_server
    c = _client(srv)
    tap = StatusTap(page)
    sid, tid = _recording_session(c, "Silent Test")
    try:
        _open_record_page(page, srv, sid)
        banner = page.locator("#dropout-banner")
        expect(banner).to_be_hidden()

        tap.silent = True
        expect(banner).to_be_visible(timeout=3_000)
        expect(banner).to_contain_text(
            "No data from any sensor: check the receiver and its USB cable"
        )
        words = banner.text_content()
        assert "dropped out" not in words, words
        for name in ("Pelvis", "Right thigh", "Left foot"):
            assert name not in words, words  # one line, not one per sensor
        expect(page.locator(".sensor-pill.bad")).to_have_count(7)
        tap.silent = False
        expect(banner).to_be_hidden(timeout=3_000)
        expect(page.locator(".sensor-pill.ok")).to_have_count(7, timeout=3_000)

        # Stop: the trial is analysed and its results open; no drop-out on the way, and no
        # break put into the curves because of the stop
        page.wait_for_timeout(1_500)
        page.evaluate(
            "() => { window.__alarms = []; window.__maxGaps = window.gaitdashLive.stats.gaps; }"
        )
        gaps_before = page.evaluate("() => window.__maxGaps")
        page.get_by_role("button", name="Stop trial").click()
        expect(page).to_have_url(re.compile(rf"#/sessions/{sid}/trials/{tid}"), timeout=60_000)
        assert _alarms(page) == [], _alarms(page)
        assert page.evaluate("() => window.__maxGaps") == gaps_before
        assert page.watch.page_errors == [], page.watch.page_errors
    finally:
        _close(c, sid, tid)


# The page's own rules, run in Chromium from the served module (no server state needed).
CLOCK = """async () => {
  const { SilenceClock, dropoutWords } = await import("/static/js/live.js");
  const out = {};
  // a silent server, the page free: the silence counts as it goes
  let c = new SilenceClock({ now: 0 });
  for (let t = 100; t <= 1600; t += 100) c.tick(t);
  out.free = c.silentMs(1600);
  // the page stalled 2.8 s (its timer late), messages queued behind the late tick
  c = new SilenceClock({ now: 0 });
  c.tick(100);
  c.tick(3000);
  out.stalled = c.silentMs(3000);
  c.heard(3001);
  out.afterQueued = c.silentMs(3001);
  // the timer itself overdue: no verdict from a timer that has not run
  c = new SilenceClock({ now: 0 });
  c.tick(100);
  out.overdue = c.silentMs(2500);
  // a stall, then a tick on time and still no message: the stall hid nothing
  c = new SilenceClock({ now: 0 });
  c.tick(100);
  c.tick(1200);
  out.beforeOnTime = c.silentMs(1200);
  c.tick(1300);
  out.givenBack = c.silentMs(1300);
  const sensor = (name, age) => ({ sensor: name, connected: true, rate_hz: age > 0.5 ? 0 : 100,
    last_sample_age_s: age, message: "" });
  const seven = ["pelvis", "right_thigh", "right_shank", "right_foot",
    "left_thigh", "left_shank", "left_foot"];
  out.allSilent = dropoutWords(seven.map((s) => sensor(s, 2.0)), { recording: true });
  out.twoSilent = dropoutWords(seven.map((s, i) => sensor(s, i < 2 ? 2.0 : 0.01)));
  out.none = dropoutWords(seven.map((s) => sensor(s, 0.01)));
  out.oneOfOne = dropoutWords([sensor("pelvis", 2.0)]);
  return out;
}"""


def test_silence_clock_and_dropout_words(live_page, live_server):
    page = live_page
    page.goto(live_server.url + "/")
    r = page.evaluate(CLOCK)
    assert r["free"] == 1600
    assert r["stalled"] < 1500, r  # a late timer is not silence
    assert r["afterQueued"] == 0
    assert r["overdue"] < 1500, r
    assert r["beforeOnTime"] < 1500 and r["givenBack"] == 1300, r
    words = r["allSilent"]["title"] + r["allSilent"]["detail"]
    assert words.startswith("No data from any sensor: check the receiver and its USB cable.")
    assert "All 7 sensors" in words and "keeps recording" in words
    assert "Pelvis" not in words and "dropped out" not in words
    two = r["twoSilent"]["title"] + r["twoSilent"]["detail"]
    assert two.startswith("2 sensors dropped out.") and "Pelvis" in two and "Right thigh" in two
    assert "Left foot" not in two
    assert r["none"] is None
    assert r["oneOfOne"]["title"] == "A sensor dropped out. "
