"""Time and peak memory to produce the PDF report of a session with 3 trials of 60 s.

    .venv/bin/python bench/report.py [--trials 3] [--trial-s 60] [--repeat 3]

The session is built first (simulated walk, stored in 1 s chunks, analysed by SessionStore:
not timed); then the report is produced as the API does it (read the stored analyses, build
the PDF), and the trial export zip (which recomputes the analysis from the samples) is
timed too. Peak memory: tracemalloc's peak of Python allocations during the step.
Target: report < 2 s.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

from gaitdash.services import reports

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the repo root, for tests.helpers
from tests.helpers.reportdata import build


def measure(fn):
    """Wall time of one run, then the peak of another run under tracemalloc (which slows
    Python code down several times, so it is not timed)."""
    tic = time.perf_counter()
    out = fn()
    dt = time.perf_counter() - tic
    tracemalloc.start()
    fn()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return out, dt, peak / 2**20


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=3)
    ap.add_argument("--trial-s", type=float, default=60.0)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        tic = time.perf_counter()
        b = build(Path(d), n_trials=args.trials, trial_s=args.trial_s)
        print(
            f"setup: {args.trials} trials of {args.trial_s:g} s stored and analysed in "
            f"{time.perf_counter() - tic:.1f} s"
        )
        sid = b.session_ids[0]
        reports.session_pdf(
            reports.load_session_report(b.read_factory, sid)
        )  # warm (imports, fonts)
        times, peaks, size = [], [], 0
        for _ in range(args.repeat):
            pdf, dt, peak = measure(
                lambda: reports.session_pdf(reports.load_session_report(b.read_factory, sid))
            )
            times.append(dt)
            peaks.append(peak)
            size = len(pdf)
        print(
            f"session report: best {min(times):.3f} s, worst {max(times):.3f} s, "
            f"peak {max(peaks):.1f} MiB, {size / 1024:.0f} KiB PDF "
            f"({'OK' if max(times) < 2.0 else 'OVER'} target 2 s)"
        )
        exp, dt, peak = measure(lambda: reports.trial_export_zip(b.read_factory, b.trial_ids[0][0]))
        print(
            f"trial export zip ({args.trial_s:g} s trial, recomputed): {dt:.3f} s, "
            f"peak {peak:.1f} MiB, {len(exp.data) / 2**20:.1f} MiB zip"
        )
        b2 = reports.load_session_report(b.read_factory, sid, trial_id=b.trial_ids[0][1])
        _, dt, peak = measure(
            lambda: reports.compare_pdf(reports.load_session_report(b.read_factory, sid), b2)
        )
        print(f"comparison report: {dt:.3f} s, peak {peak:.1f} MiB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
