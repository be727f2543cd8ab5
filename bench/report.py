"""Time and peak memory of a pooled visit report: a session of 6 walks of 60 s each.

    .venv/bin/python bench/report.py [--walks 6] [--walk-s 60] [--repeat 3]

The session is built first through the real storage layer (simulated walks, each after its
own 5 s calibration, stored in 1 s chunks, analysed by SessionStore with their cycles: not
timed). Then, as the API does it:

- the pooled analysis (``GET /api/sessions/{id}/analysis``: read the walks' stored cycles,
  pool them, normal bands, flags, GPS);
- the pooled report (read and pool, then build the PDF: ``/api/sessions/{id}/report.pdf``);
- the first use after the upgrade: the same report when every analysis was stored before
  cycles were kept, so their cycles are recomputed from the stored samples first;
- the trial export zip (recomputes one walk's analysis) and the comparison report.

Peak memory: tracemalloc's peak of Python allocations during the step. Target: pooled
report (analysis + PDF) < 2 s.
"""

from __future__ import annotations

import argparse
import tempfile
import time
import tracemalloc
from pathlib import Path

from gaitdash.services import session_pool
from gaitdash.services.reports.compare_report import compare_pdf
from gaitdash.services.reports.data import load_session_report
from gaitdash.services.reports.session_report import session_pdf
from gaitdash.services.reports.stored_exports import trial_export_zip
from gaitdash.storage.db import unit_of_work
from gaitdash.storage.models import AnalysisCycle
from gaitdash.testing.reportdata import session_with_trials
from sqlalchemy import delete

PRESETS = ("normal", "normal", "stiff_knee", "normal", "crouch", "normal")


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
    ap.add_argument("--walks", type=int, default=6)
    ap.add_argument("--walk-s", type=float, default=60.0)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    walks = [
        {"preset": PRESETS[k % len(PRESETS)], "seconds": args.walk_s} for k in range(args.walks)
    ]
    with tempfile.TemporaryDirectory() as d:
        tic = time.perf_counter()
        b, ids = session_with_trials(Path(d), walks)
        print(
            f"setup: {args.walks} walks of {args.walk_s:g} s stored and analysed in "
            f"{time.perf_counter() - tic:.1f} s"
        )
        sid = b.session_ids[0]

        def report():
            data = load_session_report(b.read_factory, sid, factory=b.factory)
            return data, session_pdf(data)

        report()  # warm (imports, fonts)
        (data, pdf), _, _ = measure(report)
        print(f"pooled: {data.caption}")
        for what, fn in (
            (
                "pooled analysis (JSON)",
                lambda: session_pool.session_analysis_payload(
                    b.read_factory, sid, factory=b.factory
                ),
            ),
            ("pooled report (analysis + PDF)", report),
        ):
            times, peaks = [], []
            for _ in range(args.repeat):
                _, dt, peak = measure(fn)
                times.append(dt)
                peaks.append(peak)
            verdict = (
                f" ({'OK' if max(times) < 2.0 else 'OVER'} target 2 s)" if "PDF" in what else ""
            )
            print(
                f"{what}: best {min(times):.3f} s, worst {max(times):.3f} s, "
                f"peak {max(peaks):.1f} MiB{verdict}"
            )
        print(f"PDF: {len(pdf) / 1024:.0f} KiB")

        def forget_cycles():
            with unit_of_work(b.factory) as s:
                s.execute(delete(AnalysisCycle))

        forget_cycles()
        tic = time.perf_counter()
        report()
        print(
            f"first report after the upgrade (cycles of {args.walks} analyses recomputed "
            f"from the stored samples): {time.perf_counter() - tic:.3f} s"
        )

        exp, dt, peak = measure(lambda: trial_export_zip(b.read_factory, ids[0]))
        print(
            f"trial export zip ({args.walk_s:g} s walk, recomputed): {dt:.3f} s, "
            f"peak {peak:.1f} MiB, {len(exp.data) / 2**20:.1f} MiB zip"
        )
        one = load_session_report(b.read_factory, sid, trial_numbers="1")
        _, dt, peak = measure(lambda: compare_pdf(load_session_report(b.read_factory, sid), one))
        print(f"comparison report (pooled visit against walk 1): {dt:.3f} s, peak {peak:.1f} MiB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
