"""Swapped-sensor detection: detection rates and false alarms.

    .venv/bin/python bench/swaps.py [--seeds 50] [--duration 20] [--presets normal,crouch]

For every simulator preset and seed: the walk as recorded (a finding is a false alarm) and
every swap of ``gaitdash.lab.swaps`` (detected = the finding names exactly that swap).
Half of the seeds add a slow heading drift (3°/min per sensor) and a different stride time.
Prints counts per preset and swap, the worst false-alarm margin, and the time per check.
"""

from __future__ import annotations

import argparse
import time

from gaitdash.core.swaps import detect_swaps
from gaitdash.lab.swaps import PRESETS, SWAPS, same_pairs, swapped, walk


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=50)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--presets", default=",".join(PRESETS), help="comma separated")
    args = ap.parse_args()
    checks, spent = 0, 0.0
    for preset in args.presets.split(","):
        false_alarms, detected = 0, dict.fromkeys(SWAPS, 0)
        worst_gain = -1e9
        for seed in range(args.seeds):
            extra = {}
            if seed % 2:
                extra = {"heading_drift_deg_per_min": 3.0, "stride_time_s": 0.95 + 0.01 * seed}
            rec = walk(preset, seed, args.duration, **extra)
            tic = time.perf_counter()
            c = detect_swaps(rec)
            spent += time.perf_counter() - tic
            checks += 1
            gain = c.scores["as labelled"] - min(c.scores.values())
            worst_gain = max(worst_gain, gain)
            if c.findings:
                false_alarms += 1
                print(f"  false alarm: {preset} seed {seed}: {c.findings[0].to_dict()}")
            for name, pairs in SWAPS.items():
                tic = time.perf_counter()
                c = detect_swaps(swapped(rec, name))
                spent += time.perf_counter() - tic
                checks += 1
                if c.findings and same_pairs(c.findings[0].pairs, pairs):
                    detected[name] += 1
                else:
                    found = [f.to_dict() for f in c.findings]
                    print(f"  missed: {preset} seed {seed} {name}: {found}")
        print(
            f"{preset}: false alarms {false_alarms}/{args.seeds} "
            f"(largest gain of a swap hypothesis on a correct walk {worst_gain:.2f}); detected "
            + ", ".join(f"{k} {v}/{args.seeds}" for k, v in detected.items())
        )
    print(f"{checks} checks, {1000 * spent / checks:.0f} ms per check")


if __name__ == "__main__":
    main()
