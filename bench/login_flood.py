"""Login flood (memory must stay bounded): ``gaitdash serve`` on a free port gets N ``POST
/api/auth/token`` with unique user names of ~1 MB and no account. Prints the server's
resident memory (VmRSS) before, just after, and 5 s after the flood, and the answers' status
codes. Target: the memory comes back (no name is kept), every answer 422 or 401/429.

    .venv/bin/python bench/login_flood.py [--requests 400] [--name-bytes 1000000]
"""

from __future__ import annotations

import argparse
import collections
import tempfile
import time
from pathlib import Path

import httpx
from gaitdash.testing.procs import Server


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--requests", type=int, default=400)
    ap.add_argument("--name-bytes", type=int, default=1_000_000)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        srv = Server(Path(d) / "data").start(timeout=60)
        try:
            pid = srv.proc.pid
            c = httpx.Client(base_url=srv.url, timeout=30)
            c.get("/api/health")
            before = rss_mb(pid)
            codes: collections.Counter[int] = collections.Counter()
            tic = time.perf_counter()
            for k in range(args.requests):
                name = f"{k:06d}" + "x" * args.name_bytes
                r = c.post("/api/auth/token", data={"username": name, "password": "p"})
                codes[r.status_code] += 1
            took = time.perf_counter() - tic
            after = rss_mb(pid)
            time.sleep(5.0)
            later = rss_mb(pid)
        finally:
            srv.stop()
    print(f"{args.requests} logins with {args.name_bytes / 1e6:.1f} MB names in {took:.1f} s")
    print(f"answers: {dict(sorted(codes.items()))}")
    print(f"server RSS: {before:.0f} MB before, {after:.0f} MB after, {later:.0f} MB 5 s later")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
