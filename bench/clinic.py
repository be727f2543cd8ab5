"""A clinic with several rooms on one server (none may starve the API): N simulator
sessions at 7 x R Hz, V viewers each, all recording at once, while a client polls
``/api/health``. Prints:

- ``/api/health`` latency p50/p99 (target p99 < 200 ms);
- live latency p50/p99 over every viewer (target p99 < 50 ms at 5 x 7 x 100 Hz, 3 viewers);
- how long each Stop took to answer (target < 2 s) and whether samples were stored after it;
- stored samples against the recorded time (target: none missing: no gap, no NaN row);
- server CPU %, and the load average while it ran.

    .venv/bin/python bench/clinic.py [--sessions 5] [--viewers 3] [--rate 100] [--seconds 20]
                                     [--busy N]

``--busy N`` runs N CPU-bound processes beside the server (2 x cores gives a load average
of about 2 x cores from other processes, the issue's busy machine). The bench's own viewers
ask for the server's raised priority (nice -10, when allowed), so that the figure is the
server's delay and not that of a measuring client starved by the busy processes; the line
"viewers at nice" says which it was.

Latency of a live row = the viewer's receipt time minus the row's time on the server's
aligned timeline (host CLOCK_MONOTONIC, shared by the processes), as in ``bench/live.py``.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import os
import sys
import tempfile
import threading
import time
from pathlib import Path

import httpx
import numpy as np
import websockets

sys.path.insert(0, str(Path(__file__).resolve().parent))
from gaitdash.services.capacity import raise_priority
from gaitdash.testing.cpuload import busy_cpu
from gaitdash.testing.sessions import accept_calibration, login, wait_state
from live import BENCH_USER, cpu_seconds, start_server


async def viewer(url: str, stop: asyncio.Event, out: list) -> None:
    lat = []
    async with websockets.connect(url, max_queue=None) as ws:
        while not stop.is_set():
            try:
                raw = await asyncio.wait_for(ws.recv(), timeout=0.5)
            except TimeoutError:
                continue
            now = time.monotonic()
            msg = json.loads(raw)
            if msg["type"] == "angles" and msg["t"]:
                lat.append(now - np.asarray(msg["t"], float))
    out.append(np.concatenate(lat) if lat else np.empty(0))


def poll_health(base: str, stop: threading.Event, out: list) -> None:
    with httpx.Client(base_url=base, timeout=30) as c:
        while not stop.is_set():
            t0 = time.monotonic()
            c.get("/api/health")
            out.append(time.monotonic() - t0)
            time.sleep(0.05)


def stored(c: httpx.Client, h: dict, tid: int) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """A stored trial's times (s), which rows are complete, and which sensors miss samples
    (named, with how many rows)."""
    text = c.get(f"/api/trials/{tid}/recording.csv", headers=h, timeout=120).text
    rows = [line for line in text.splitlines() if line and not line.startswith("#")]
    header = rows[0].split(",")
    data = np.genfromtxt(rows[1:], delimiter=",")
    bad = ~np.isfinite(data[:, 1:])
    by_sensor: dict[str, int] = {}
    for j in np.flatnonzero(bad.any(axis=0)):
        name = header[j + 1].rsplit("_", 1)[0]
        by_sensor[name] = max(by_sensor.get(name, 0), int(bad[:, j].sum()))
    return data[:, 0], ~bad.any(axis=1), [f"{k} {v}" for k, v in by_sensor.items()]


def run(n_sessions: int, n_viewers: int, rate: float, seconds: float, busy: int = 0) -> dict:
    raise_priority("the bench's viewers")
    load = busy_cpu(total=busy) if busy else contextlib.nullcontext()
    with tempfile.TemporaryDirectory() as tmp, load:
        server = start_server(Path(tmp) / "data")
        base = server.url
        try:
            c = httpx.Client(base_url=base, timeout=60)
            h, tok = login(c, user=BENCH_USER)
            ws_base = base.replace("http", "ws")
            sids = []
            for i in range(n_sessions):
                pid = c.post("/api/patients", json={"name": f"Room {i}"}, headers=h).json()["id"]
                r = c.post(
                    f"/api/patients/{pid}/sessions",
                    json={"device": {"driver": "simulator", "sampling_rate_hz": rate, "seed": i}},
                    headers=h,
                )
                r.raise_for_status()
                sids.append(r.json()["id"])
            for sid in sids:
                c.post(f"/api/sessions/{sid}/calibration", headers=h)
            for sid in sids:  # the sessions calibrate together, as in a clinic
                st = wait_state(c, sid, ("calibrated", "calibration_failed"), h, timeout=60)
                if st["state"] != "calibrated":
                    raise RuntimeError(f"session {sid}: {st['live']['detail']}")
            for sid in sids:
                accept_calibration(c, sid, h)
            tids = [c.post(f"/api/sessions/{sid}/trials", headers=h).json()["id"] for sid in sids]
            t_start = time.monotonic()
            health: list = []
            stop_health = threading.Event()
            poller = threading.Thread(target=poll_health, args=(base, stop_health, health))
            poller.start()
            cpu0, wall0 = cpu_seconds(server.proc.pid), time.monotonic()
            lat: list = []

            async def viewers():
                stop = asyncio.Event()
                tasks = [
                    asyncio.create_task(
                        viewer(f"{ws_base}/api/sessions/{sid}/live?token={tok}", stop, lat)
                    )
                    for sid in sids
                    for _ in range(n_viewers)
                ]
                await asyncio.sleep(seconds)
                stop.set()
                await asyncio.gather(*tasks)

            asyncio.run(viewers())
            load_avg = os.getloadavg()[0]
            cpu = 100 * (cpu_seconds(server.proc.pid) - cpu0) / (time.monotonic() - wall0)
            stop_s, walls = [], []
            for tid in tids:
                t0 = time.monotonic()
                r = c.post(f"/api/trials/{tid}/stop", headers=h, timeout=120)
                stop_s.append(time.monotonic() - t0)
                walls.append(t0 - t_start)
                r.raise_for_status()
            stop_health.set()
            poller.join()
            gaps, bad, short, per_trial = [], 0, [], []
            for tid, wall in zip(tids, walls, strict=True):
                t, ok, sensors = stored(c, h, tid)
                trial_t = t[t > t[0] + 5.5]  # after the calibration window
                gaps.append(float(np.diff(trial_t).max()))
                bad += int((~ok).sum())
                short.append(wall - float(trial_t[-1] - trial_t[0]))
                per_trial.append(
                    f"trial {tid}: {t.size} rows, {int((~ok).sum())} NaN"
                    + (f" ({', '.join(sensors)})" if sensors else "")
                    + f", {short[-1]:.2f} s short"
                )
        finally:
            server.stop(timeout=60)
    live = np.concatenate(lat) * 1000
    hl = np.asarray(health) * 1000
    return {
        "health_p50_ms": float(np.percentile(hl, 50)),
        "health_p99_ms": float(np.percentile(hl, 99)),
        "live_p50_ms": float(np.percentile(live, 50)),
        "live_p99_ms": float(np.percentile(live, 99)),
        "stop_max_s": max(stop_s),
        "cpu_percent": cpu,
        "largest_gap_ms": 1000 * max(gaps),
        "nan_rows": bad,
        "stored_short_of_wall_s": max(short),
        "load_average": load_avg,
        "per_trial": per_trial,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sessions", type=int, default=5)
    ap.add_argument("--viewers", type=int, default=3)
    ap.add_argument("--rate", type=float, default=100.0)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--busy", type=int, default=0, help="CPU-bound processes beside it")
    args = ap.parse_args()
    r = run(args.sessions, args.viewers, args.rate, args.seconds, args.busy)
    print(
        f"{args.sessions} sessions x 7 x {args.rate:g} Hz, {args.viewers} viewers each, "
        f"{args.seconds:g} s, {args.busy} busy processes (load average "
        f"{r['load_average']:.1f} on {os.cpu_count()} cores)"
    )
    print(f"  /api/health   p50 {r['health_p50_ms']:7.1f} ms   p99 {r['health_p99_ms']:7.1f} ms")
    print(f"  live          p50 {r['live_p50_ms']:7.1f} ms   p99 {r['live_p99_ms']:7.1f} ms")
    print(f"  stop answered within {r['stop_max_s']:.2f} s (slowest)")
    print(
        f"  stored: largest gap {r['largest_gap_ms']:.0f} ms, {r['nan_rows']} NaN rows, "
        f"at most {r['stored_short_of_wall_s']:.2f} s shorter than start->stop"
    )
    print(f"  server CPU {r['cpu_percent']:.0f} % of one core")
    print(f"  viewers at nice {os.getpriority(os.PRIO_PROCESS, 0)}")
    for line in r["per_trial"]:
        print(f"    {line}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
