"""Live view in a real browser: frame rate, Plotly redraws and sample-to-screen delay with
the simulator's 7 sensors at 100 Hz while a trial records (the patient walking).

Starts ``gaitdash serve`` on a free port with a temporary data dir, sets up an account,
patient, session and calibration over the API, opens the session page in Debian's Chromium
(Playwright, headless), accepts the calibration, starts a trial and measures for
``--seconds``. Figures:

* animation frames per second (requestAnimationFrame callbacks: how smooth the page is);
* Plotly redraws per second (one ``extendTraces`` on one of the 9 plots each) and how often
  each plot is refreshed; median cost of one redraw;
* delay from a sample to the screen: the sample's time on the server's aligned timeline
  (host CLOCK_MONOTONIC at which that instant's data arrived on the fastest path) to the end
  of the redraw that drew it: for the newest and (about) the oldest sample of each redraw,
  and sample -> WebSocket message in the page. Clocks: CLOCK_MONOTONIC is shared by all
  processes on a machine; it is mapped to the page's epoch clock (performance.timeOrigin +
  now) by the smallest round trip of 15 probes (error < 1 ms). The redraw shows on the next
  paint (<= 1 frame more).
* server CPU (% of one core) during the measurement, and the load of the machine.

    .venv/bin/python bench/browser_live.py [--seconds 20] [--viewport 1280x800]

plotly.min.js: served from the installed ``plotly`` package by the browser context when the
server does not serve /vendor/plotly.min.js itself.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

from gaitdash.testing.browser import CHROMIUM, CHROMIUM_ARGS, PLOTLY_PATH, Server, plotly_js


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def pct(values, q):
    values = sorted(values)
    if not values:
        return float("nan")
    k = min(len(values) - 1, max(0, round(q / 100 * (len(values) - 1))))
    return values[k]


def clock_map(page) -> float:
    """Seconds to add to a CLOCK_MONOTONIC time to get the page's epoch clock (seconds)."""
    best = None
    for _ in range(15):
        m0 = time.monotonic()
        page_ms = page.evaluate("() => performance.timeOrigin + performance.now()")
        m1 = time.monotonic()
        rtt = m1 - m0
        offset = page_ms / 1000 - (m0 + m1) / 2
        if best is None or rtt < best[0]:
            best = (rtt, offset)
    return best[1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="measurement length (default 20)")
    ap.add_argument("--viewport", default="1280x800", help="browser window, WIDTHxHEIGHT")
    ap.add_argument("--warmup", type=float, default=4.0, help="seconds of walking before measuring")
    args = ap.parse_args()
    width, height = (int(x) for x in args.viewport.lower().split("x"))

    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        print(
            "error: Playwright for Python is not installed (pip install playwright)",
            file=sys.stderr,
        )
        return 2
    if not CHROMIUM.exists() or plotly_js() is None:
        print("error: needs /usr/bin/chromium and the plotly package", file=sys.stderr)
        return 2

    tmp = Path(tempfile.mkdtemp(prefix="gaitdash-bench-"))
    server = Server(tmp / "data").start()
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
            ctx = browser.new_context(viewport={"width": width, "height": height})
            if not server.serves_plotly():
                path = str(plotly_js())
                ctx.route(
                    f"**{PLOTLY_PATH}",
                    lambda r: r.fulfill(path=path, content_type="text/javascript"),
                )
            req = ctx.request  # shares the login cookie with the page
            base = server.url
            req.post(
                f"{base}/api/auth/setup", data={"username": "bench", "password": "bench-password"}
            )
            csrf = req.post(
                f"{base}/api/auth/login", data={"username": "bench", "password": "bench-password"}
            ).json()["csrf_token"]
            hdr = {"X-CSRF-Token": csrf}
            ctx.add_init_script(f"localStorage.setItem('gaitdash.csrf', {csrf!r});")
            patient = req.post(f"{base}/api/patients", data={"name": "Bench"}, headers=hdr).json()
            sess = req.post(
                f"{base}/api/patients/{patient['id']}/sessions",
                data={"device": {"driver": "simulator", "sampling_rate_hz": 100}},
                headers=hdr,
            ).json()
            sid = sess["id"]
            time.sleep(1.0)
            req.post(f"{base}/api/sessions/{sid}/calibration", headers=hdr)
            deadline = time.monotonic() + 20
            while req.get(f"{base}/api/sessions/{sid}").json()["state"] != "calibrated":
                if time.monotonic() > deadline:
                    raise RuntimeError("the calibration did not finish")
                time.sleep(0.3)

            page = ctx.new_page()
            errors = []
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.goto(f"{base}/#/sessions/{sid}")
            page.get_by_role("button", name="Accept calibration").click()
            page.wait_for_function(
                "() => window.gaitdashLive && window.gaitdashLive.pointCount() > 0", timeout=30_000
            )
            page.get_by_role("button", name="Start trial").click()
            page.wait_for_selector("#stop-trial:not([hidden])")
            page.wait_for_timeout(args.warmup * 1000)

            offset = clock_map(page)  # page epoch seconds = monotonic + offset
            snap = (
                "() => { const s = window.gaitdashLive.stats; return {frames: s.frames,"
                " redraws: s.redraws, messages: s.messages, now: performance.now()}; }"
            )
            a = page.evaluate(snap)
            cpu0, wall0 = cpu_seconds(server.proc.pid), time.monotonic()
            mark_ms = page.evaluate("() => performance.timeOrigin + performance.now()")
            page.wait_for_timeout(args.seconds * 1000)
            b = page.evaluate(snap)
            cpu1, wall1 = cpu_seconds(server.proc.pid), time.monotonic()
            data = page.evaluate(
                "() => { const s = window.gaitdashLive.stats;"
                " return {drawn: s.drawn, arrived: s.arrived, cost: s.costMs}; }"
            )
            status = req.get(f"{base}/api/sessions/{sid}").json()["live"]["sensors"]
            trial = req.get(f"{base}/api/sessions/{sid}").json()["live"]["trial_id"]
            req.post(f"{base}/api/trials/{trial}/stop", headers=hdr)
            req.post(f"{base}/api/sessions/{sid}/close", headers=hdr)
            browser.close()
    finally:
        server.stop()
        shutil.rmtree(tmp, ignore_errors=True)

    elapsed_s = (b["now"] - a["now"]) / 1000
    drawn = [(t, ms, t_old) for t, ms, t_old in data["drawn"] if ms >= mark_ms]
    arrived = [(t, ms) for t, ms in data["arrived"] if ms >= mark_ms]
    to_screen = [ms - 1000 * (t + offset) for t, ms, _ in drawn]
    oldest_to_screen = [ms - 1000 * (t_old + offset) for _, ms, t_old in drawn]
    to_page = [ms - 1000 * (t + offset) for t, ms in arrived]
    fps = (b["frames"] - a["frames"]) / elapsed_s
    redraws = (b["redraws"] - a["redraws"]) / elapsed_s
    messages = (b["messages"] - a["messages"]) / elapsed_s
    cost = data["cost"][-max(1, b["redraws"] - a["redraws"]) :]
    rates = ", ".join(f"{s['sensor']} {s['rate_hz']:.0f}" for s in status)
    load = os.getloadavg()

    print(
        f"browser live view: simulator, {len(status)} sensors at 100 Hz, walking; "
        f"{args.viewport}, headless Chromium, {args.seconds:g} s measured"
    )
    print(f"  sensor rates (Hz)            {rates}")
    print(f"  angle messages in the page   {messages:.1f} /s")
    print(f"  animation frames             {fps:.1f} /s (requestAnimationFrame)")
    print(
        f"  Plotly redraws               {redraws:.1f} /s in all = {redraws / 9:.1f} /s per plot"
        " (9 plots, 2 legs each)"
    )
    print(
        f"  one redraw (extendTraces)    median {statistics.median(cost):.1f} ms,"
        f" p95 {pct(cost, 95):.1f} ms"
    )
    print(
        f"  sample -> message in page    median {statistics.median(to_page):.0f} ms,"
        f" p95 {pct(to_page, 95):.0f} ms"
    )
    print(
        "  sample -> drawn on screen    newest sample of each redraw:"
        f" median {statistics.median(to_screen):.0f} ms, p95 {pct(to_screen, 95):.0f} ms,"
        f" max {max(to_screen):.0f} ms (n = {len(to_screen)} redraws)"
    )
    print(
        "                               oldest sample of each redraw:"
        f" median {statistics.median(oldest_to_screen):.0f} ms,"
        f" p95 {pct(oldest_to_screen, 95):.0f} ms, max {max(oldest_to_screen):.0f} ms"
    )
    print(
        f"  server CPU                   {100 * (cpu1 - cpu0) / (wall1 - wall0):.0f} % of one core"
    )
    print(
        f"  machine                      {os.cpu_count()} CPUs,"
        f" load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}"
    )
    if errors:
        print(f"  console errors               {len(errors)}: {errors[:3]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
