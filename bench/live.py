"""Live latency through the whole server: serial-text IMUs on a pty -> gaitdash serve ->
WebSocket viewers. Prints p50/p99 latency, server CPU % and dropped samples for 7 sensors at
100 and 400 Hz, with 1 and 10 viewers (targets: p99 < 25 ms and < 15 % of one core
at 7 x 100 Hz; no drops at 7 x 400 Hz).

Three processes, as in a clinic: the device emulator (writes real bytes to a pty at each
sample's due time), the server, and this script's viewers. Latency of a row = the time the
viewer received it minus the row's time on the server's aligned timeline, which is the host
(CLOCK_MONOTONIC, shared by all processes) time at which that instant's bytes arrived on the
fastest path: i.e. bytes written -> angles at the viewer, to within the pty's minimum
transfer delay (well under 1 ms).

    .venv/bin/python bench/live.py [--seconds 10] [--rates 100,400] [--viewers 1,10]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx
import numpy as np
import websockets
from gaitdash.testing.procs import Server
from gaitdash.testing.sessions import calibrate, login

CLK_TCK = os.sysconf("SC_CLK_TCK")
#: the benches' administrator (user name, password)
BENCH_USER = ("bench", "bench password")


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def start_emulator(rate: float, link_dir: Path) -> tuple[subprocess.Popen, dict]:
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "gaitdash.devices.emulators",
            "serial-text",
            "--rate",
            str(rate),
            "--link-dir",
            str(link_dir),
            "--standing",
            "--no-gyro",
            "--no-acc",  # quaternion lines only, as the figures in docs/server.md
            "--tick-s",
            str(1.0 / rate),
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    options = None
    while options is None:
        line = proc.stdout.readline()
        if not line:
            raise RuntimeError("emulator did not start")
        if line.startswith("options: "):
            options = json.loads(line[len("options: ") :])
    return proc, options


def start_server(data_dir: Path) -> Server:
    """``gaitdash serve`` on a free port (the harness's), its output in a file beside
    ``data_dir``: a pipe nobody reads would stall a server that logs for long."""
    return Server(data_dir, log_path=Path(data_dir).parent / "server.log").start(timeout=30)


async def viewer(url: str, seconds: float, out: list) -> None:
    lat, rows = [], 0
    async with websockets.connect(url, max_queue=None) as ws:
        t_end = time.monotonic() + seconds
        while time.monotonic() < t_end:
            try:
                raw = await asyncio.wait_for(ws.recv(), timeout=1)
            except TimeoutError:
                continue
            now = time.monotonic()
            msg = json.loads(raw)
            if msg["type"] == "angles":
                t = np.asarray(msg["t"])
                lat.append(now - t)
                rows += t.size
    out.append((np.concatenate(lat) if lat else np.empty(0), rows))


def run_case(rate: float, n_viewers: int, seconds: float) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        emu, options = start_emulator(rate, tmp / "links")
        server = start_server(tmp / "data")
        port = server.port
        try:
            c = httpx.Client(base_url=server.url, timeout=30)
            h, tok = login(c, user=BENCH_USER)
            pid = c.post("/api/patients", json={"name": "Bench"}, headers=h).json()["id"]
            r = c.post(
                f"/api/patients/{pid}/sessions",
                json={"device": {"driver": "serial-text", "sampling_rate_hz": rate, **options}},
                headers=h,
            )
            r.raise_for_status()
            sid = r.json()["id"]
            calibrate(c, sid, h, timeout=20)
            tid = c.post(f"/api/sessions/{sid}/trials", headers=h).json()["id"]
            url = f"ws://127.0.0.1:{port}/api/sessions/{sid}/live?token={tok}"
            cpu0, wall0 = cpu_seconds(server.proc.pid), time.monotonic()
            results: list = []

            async def all_viewers():
                await asyncio.gather(*(viewer(url, seconds, results) for _ in range(n_viewers)))

            asyncio.run(all_viewers())
            cpu = 100 * (cpu_seconds(server.proc.pid) - cpu0) / (time.monotonic() - wall0)
            status = c.get(f"/api/sessions/{sid}", headers=h).json()["live"]["sensors"]
            c.post(f"/api/trials/{tid}/stop", headers=h)
            trial = next(
                t
                for t in c.get(f"/api/sessions/{sid}", headers=h).json()["trials"]
                if t["id"] == tid
            )
        finally:
            server.stop()
            emu.terminate()
            emu.wait(10)
    lat = np.concatenate([r[0] for r in results]) * 1000
    rows = [r[1] for r in results]
    expected = rate * seconds
    return {
        "sampling_rate_hz": rate,
        "viewers": n_viewers,
        "p50_ms": float(np.percentile(lat, 50)),
        "p99_ms": float(np.percentile(lat, 99)),
        "cpu_percent": cpu,
        "rows_per_viewer_min": min(rows),
        "rows_expected": expected,
        "device_dropped": sum(s["dropped"] for s in status),
        "bad_frames": sum(s["bad_frames"] for s in status),
        "stored_samples": trial["n_samples"],
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--rates", default="100,400")
    ap.add_argument("--viewers", default="1,10")
    args = ap.parse_args()
    print(
        "rate  viewers   p50 ms   p99 ms   server CPU %   rows/viewer (expected)   "
        "device drops  bad frames  stored samples"
    )
    for rate in (float(x) for x in args.rates.split(",")):
        for n in (int(x) for x in args.viewers.split(",")):
            r = run_case(rate, n, args.seconds)
            print(
                f"{r['sampling_rate_hz']:4.0f}  {r['viewers']:7d}"
                f"  {r['p50_ms']:7.1f}  {r['p99_ms']:7.1f}"
                f"  {r['cpu_percent']:13.1f}"
                f"  {r['rows_per_viewer_min']:10d} ({r['rows_expected']:.0f})"
                f"  {r['device_dropped']:12d}  {r['bad_frames']:10d}  {r['stored_samples']:14d}",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
