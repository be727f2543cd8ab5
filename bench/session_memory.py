"""Memory of live sessions (what the live-session cap is sized from): a real ``gaitdash
serve``, N idle simulator sessions, then one of them calibrated and recording. Prints the
VmRSS of each session's process (``/proc/<pid>/status``) idle, calibrated and after S
seconds of recording, and the API process's, with the default ``max_live_sessions`` this
machine gets.

    .venv/bin/python bench/session_memory.py [--sessions 3] [--seconds 60]

The figure behind ``services.capacity.SESSION_RSS_BYTES``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parent))
from gaitdash.services.capacity import cores, default_max_live_sessions, memory_bytes
from gaitdash.testing.procs import new_session_process, session_processes
from gaitdash.testing.sessions import calibrate, login
from live import start_server

MB = 1024 * 1024


def rss(pid: int) -> int:
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    raise RuntimeError(f"no VmRSS for {pid}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--sessions", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=60.0)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        server = start_server(Path(tmp) / "data")
        proc = server.proc
        c = httpx.Client(base_url=server.url, timeout=60)
        try:
            h, _ = login(c)
            pid = c.post("/api/patients", json={"name": "Memory"}, headers=h).json()["id"]
            api_before = rss(proc.pid)
            sessions = []
            for _ in range(args.sessions):
                before = session_processes(proc.pid)
                r = c.post(
                    f"/api/patients/{pid}/sessions",
                    json={"device": {"driver": "simulator"}},
                    headers=h,
                )
                r.raise_for_status()
                sessions.append((r.json()["id"], new_session_process(proc.pid, before)))
            time.sleep(5)
            idle = [rss(child) for _, child in sessions]
            print(f"idle session processes: {[round(x / MB) for x in idle]} MB")
            print(f"API process: {api_before / MB:.0f} MB before, {rss(proc.pid) / MB:.0f} MB now")
            sid, child = sessions[0]
            calibrate(c, sid, h, timeout=60)
            print(f"calibrated: {rss(child) / MB:.0f} MB")
            tid = c.post(f"/api/sessions/{sid}/trials", headers=h).json()["id"]
            time.sleep(args.seconds)
            print(f"after {args.seconds:.0f} s of recording: {rss(child) / MB:.0f} MB")
            c.post(f"/api/trials/{tid}/stop", headers=h).raise_for_status()
            print(f"after Stop (analysed): {rss(child) / MB:.0f} MB")
            for sid, _ in sessions:
                c.post(f"/api/sessions/{sid}/close", headers=h)
        finally:
            server.stop(timeout=30)
    print(
        f"this machine: {cores()} cores, {memory_bytes() / 2**30:.1f} GiB: default "
        f"max_live_sessions = {default_max_live_sessions()}"
    )


if __name__ == "__main__":
    main()
