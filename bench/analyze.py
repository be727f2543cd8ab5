"""Speed of ``gaitdash analyze`` on a 30-minute recording of 7 sensors at 100 Hz.

Prints wall time and peak memory of the whole command (a fresh process, as a user runs
it), split into parse, calibration, angles, events, cycles and write. Targets:
whole command < 2 s and < 500 MB; everything but parsing and writing < 0.3 s.

    .venv/bin/python bench/analyze.py [--minutes 30] [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "backend"))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=30.0)
    ap.add_argument(
        "--sampling-rate-hz", "--rate-hz", dest="sampling_rate_hz", type=float, default=100.0
    )
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()

    from gaitdash.formats.recording_csv import write_recording
    from gaitdash.lab.simulate import simulate_walk

    with tempfile.TemporaryDirectory() as tmp:
        rec = Path(tmp) / "long.csv"
        tic = time.perf_counter()
        walk = simulate_walk(
            duration_s=60 * args.minutes,
            sampling_rate_hz=args.sampling_rate_hz,
            seed=1,
            heading_drift_deg_per_min=0.5,
        )
        write_recording(rec, walk.recording())
        size_mb = rec.stat().st_size / 1e6
        print(
            f"recording: {walk.time_s.size} samples x {len(walk.quaternions)} sensors, "
            f"{size_mb:.1f} MB (made in {time.perf_counter() - tic:.1f} s)"
        )
        exe = [sys.executable, "-m", "gaitdash.cli"]
        env = {**os.environ, "PYTHONPATH": str(ROOT / "backend")}
        runs = []
        for i in range(args.repeat):
            out = Path(tmp) / f"out{i}"
            tic = time.perf_counter()
            # /usr/bin/time is not everywhere; measure the child's peak RSS with wait4
            proc = subprocess.Popen(
                [*exe, "analyze", str(rec), "--out", str(out), "--timings"],
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                env=env,
            )
            _, status, usage = os.wait4(proc.pid, 0)
            wall = time.perf_counter() - tic
            stdout = proc.stdout.read().decode()
            if os.waitstatus_to_exitcode(status) != 0:
                print(proc.stderr.read().decode(), file=sys.stderr)
                return 1
            stages = json.loads(stdout.strip().splitlines()[-1])
            runs.append((wall, usage.ru_maxrss / 1024, stages))
        wall, rss, stages = min(runs, key=lambda r: r[0])
        core = sum(v for k, v in stages.items() if k not in ("parse", "write"))
        startup = wall - sum(stages.values())
        print(
            f"gaitdash analyze, best of {args.repeat}: wall {wall:.2f} s, peak memory {rss:.0f} MB"
        )
        print(
            "  "
            + ", ".join(f"{k} {v:.3f} s" for k, v in stages.items())
            + f", interpreter start-up and imports {startup:.2f} s"
        )
        print(f"  core (calibration + angles + events + cycles): {core:.3f} s")
        ok = wall < 2.0 and rss < 500 and core < 0.3
        print(f"targets (< 2 s, < 500 MB, core < 0.3 s): {'met' if ok else 'NOT met'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
