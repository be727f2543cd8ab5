"""Raw signals' cost and the live strides' accuracy (gyroscope and accelerometer data).

    .venv/bin/python bench/raw_signals.py [--seeds 5] [--speeds 0.8,1.2,1.5]

1. The live "last strides" (``core/recent_strides.py``) on the forward-kinematic simulator
   (``GaitStream.next_imu`` with its true ``walking_speed_m_s``): per speed and seed, the last
   3 strides' speed in an 8 s window taken 12 s into the walk, error against the truth, and
   the time per window (both feet).
2. The aligner's pull with and without gyroscope and accelerometer (7 sensors, 100 Hz,
   batches of 1 sample per sensor as the live path sees them), µs per pull.
3. Storage per hour of a trial's ``gyro`` + ``acc`` BLOBs (7 sensors, 100 Hz), from a chunk.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from gaitdash.core.recent_strides import last_strides
from gaitdash.core.segments import SENSORS
from gaitdash.devices.base import SampleBatch
from gaitdash.devices.clock_align import Aligner
from gaitdash.lab.simulate import GaitStream
from gaitdash.storage.arrays import to_blob


def live_strides(speeds, seeds) -> None:
    print("live last strides (3 strides, 8 s window, 12 s into the walk):")
    for v in speeds:
        errs, spent = [], 0.0
        for seed in range(seeds):
            g = GaitStream(100.0, seed=seed, walking_speed_m_s=v, noise_deg=0.1)
            g.walking = True
            imu = g.next_imu(1200)
            w = imu.time_s >= imu.time_s[-1] - 8.0
            for foot in ("right_foot", "left_foot"):
                tic = time.perf_counter()
                got = last_strides(imu.time_s[w], imu.gyro[foot][w], imu.acc[foot][w])
                spent += time.perf_counter() - tic
                errs.append(got.speed_m_s - v)
        e = np.abs(errs)
        print(
            f"  truth {v:.2f} m/s: median |error| {100 * np.median(e):.1f} cm/s, "
            f"max {100 * e.max():.1f} cm/s, {1e3 * spent / (2 * seeds):.1f} ms per foot"
        )


def aligner_cost(raw: bool, n_pulls: int = 3000) -> float:
    al = Aligner(SENSORS, 100.0)
    q = np.array([[1.0, 0.0, 0.0, 0.0]])
    g = np.zeros((1, 3)) if raw else None
    spent = 0.0
    for k in range(n_pulls):
        t = np.array([k / 100.0])
        for s in SENSORS:
            al.add(SampleBatch(s, t, q, t + 0.001, g, g))
        tic = time.perf_counter()
        al.pull()
        spent += time.perf_counter() - tic
    return 1e6 * spent / n_pulls


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--speeds", default="0.8,1.2,1.5")
    args = ap.parse_args()
    live_strides([float(x) for x in args.speeds.split(",")], args.seeds)
    print(
        f"aligner pull, 7 sensors: {aligner_cost(False):.0f} µs quaternions only, "
        f"{aligner_cost(True):.0f} µs with gyro and acc"
    )
    chunk = np.zeros((100, len(SENSORS), 3), np.float32)
    per_hour = 2 * len(to_blob(chunk)) * 3600 / 1e6
    print(f"storage: gyro + acc {per_hour:.0f} MB per hour (7 sensors, 100 Hz, float32)")


if __name__ == "__main__":
    main()
