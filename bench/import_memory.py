"""Server memory while clinicians import recordings at once.

``python bench/import_memory.py [n_imports] [minutes]`` starts ``gaitdash serve``, writes a
simulated recording CSV of ``minutes`` (default 10, 7 sensors with gyroscope and
accelerometer at 100 Hz), posts it ``n_imports`` times at once (default 3) to as many
sessions, and prints the server's resident memory before, its peak (VmHWM) and what it
keeps 3 s after the last answer.
"""

from __future__ import annotations

import sys
import tempfile
import threading
import time
from pathlib import Path

import httpx
from gaitdash.formats.recording_csv import write_recording
from gaitdash.lab.simulate import simulate_walk
from gaitdash.testing.procs import Server

PASSWORD = "bench-password-1"


def _mem_mb(pid: int) -> dict[str, float]:
    out = {}
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        key, _, value = line.partition(":")
        if key in ("VmRSS", "VmHWM"):
            out[key] = int(value.split()[0]) / 1024
    return out


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    minutes = float(sys.argv[2]) if len(sys.argv) > 2 else 10.0
    with tempfile.TemporaryDirectory() as tmp:
        csv = Path(tmp) / "walk.csv"
        write_recording(csv, simulate_walk(duration_s=minutes * 60, seed=1).recording())
        data = csv.read_bytes()
        srv = Server(Path(tmp) / "data").start()
        try:
            c = httpx.Client(base_url=srv.url, timeout=600)
            c.post("/api/auth/setup", json={"username": "bench", "password": PASSWORD})
            tok = c.post("/api/auth/token", data={"username": "bench", "password": PASSWORD})
            c.headers["Authorization"] = "Bearer " + tok.json()["access_token"]
            pid = c.post("/api/patients", json={"name": "Bench Patient"}).json()["id"]
            sids = []
            for _ in range(n):
                r = c.post(
                    f"/api/patients/{pid}/sessions", json={"device": {"driver": "simulator"}}
                )
                sids.append(r.json()["id"])
                c.post(f"/api/sessions/{sids[-1]}/close")
            assert srv.proc is not None
            server_pid = srv.proc.pid
            before = _mem_mb(server_pid)["VmRSS"]
            codes: list[int] = []

            def post(sid: int) -> None:
                r = c.post(
                    f"/api/sessions/{sid}/trials/import",
                    files={"file": ("walk.csv", data)},
                )
                codes.append(r.status_code)

            t0 = time.perf_counter()
            threads = [threading.Thread(target=post, args=(sid,)) for sid in sids]
            for t in threads:
                t.start()
            for t in threads:
                t.join()
            took = time.perf_counter() - t0
            time.sleep(3.0)
            after = _mem_mb(server_pid)
            print(
                f"{n} imports at once of {len(data) / 1e6:.0f} MB ({minutes:g} min): "
                f"answers {sorted(codes)} in {took:.1f} s"
            )
            print(
                f"server RSS before {before:.0f} MB, peak {after['VmHWM']:.0f} MB, "
                f"kept 3 s after {after['VmRSS']:.0f} MB"
            )
        finally:
            srv.stop()


if __name__ == "__main__":
    main()
