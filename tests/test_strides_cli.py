"""``strides.csv`` from ``gaitdash analyze`` and ``gaitdash events``, in a real subprocess.

A simulated walk (orientations of all seven sensors) with foot gyroscope and accelerometer
columns from the synthetic foot path (``lab/footpath.py``) driven by the simulator's true
events; the same walk without them (no file, one line saying why); and the gaitmap example's
real foot IMUs written as a feet-only recording CSV, against motion capture.
"""

import csv
import importlib.util
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from gaitdash.core.recording import Recording
from gaitdash.formats.recording_csv import write_recording
from gaitdash.formats.strides import STRIDE_COLUMNS
from gaitdash.lab.footpath import synthetic_foot
from gaitdash.lab.simulate import simulate_walk

ROOT = Path(__file__).resolve().parents[1]
LENGTH_M = 1.3


def run(*args):
    proc = subprocess.run(
        [sys.executable, "-m", "gaitdash.cli", *map(str, args)],
        check=False,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    return proc


def read_strides(path: Path) -> dict[str, dict[str, np.ndarray]]:
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    assert rows and tuple(rows[0]) == STRIDE_COLUMNS
    starts = [float(r["start"]) for r in rows]
    assert starts == sorted(starts)
    out: dict[str, dict[str, list]] = {}
    for r in rows:
        d = out.setdefault(r["side"], {k: [] for k in STRIDE_COLUMNS[1:]})
        for k in STRIDE_COLUMNS[1:]:
            d[k].append(float(r[k]) if r[k] else np.nan)
    return {s: {k: np.array(v) for k, v in d.items()} for s, d in out.items()}


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    d = tmp_path_factory.mktemp("strides")
    walk = simulate_walk(duration_s=40.0, seed=3)
    rec = walk.recording(imu=False)  # orientations only; the feet's signals added below
    write_recording(d / "plain.csv", rec)
    gyro, acc = {}, {}
    for side in ("right", "left"):
        ev = walk.events[side]
        foot = synthetic_foot(
            walk.time_s,
            ev["heel_strike"],
            ev["toe_off"],
            stride_length_m=LENGTH_M,
            clearance_m=0.12,
            gyro_noise_rad_s=np.radians(0.5),
            acc_noise_m_s2=0.02,
            seed={"right": 1, "left": 2}[side],
        )
        gyro[f"{side}_foot"], acc[f"{side}_foot"] = foot.gyro_rad_s, foot.acc_m_s2
    write_recording(d / "imu.csv", replace(rec, gyro=gyro, acc=acc))
    return d


def test_analyze_writes_strides(sim):
    proc = run("analyze", sim / "imu.csv", "--out", sim / "out")
    assert "strides in" in proc.stdout
    strides = read_strides(sim / "out" / "strides.csv")
    assert set(strides) == {"right", "left"}
    for d in strides.values():
        # the cycles of analyze (events from the simulator's orientations); the synthetic
        # foot rests before the simulator's first true event, so skip the ramp-up cycles
        full = d["start"] > 7.0
        assert full.sum() >= 25
        assert np.median(np.abs(d["stride_length_m"][full] - LENGTH_M)) <= 0.01
        assert np.median(np.abs(d["clearance_m"][full] - 0.12)) <= 0.01
        speed = d["stride_length_m"] / (d["end"] - d["start"])
        np.testing.assert_allclose(d["speed_m_s"], speed, atol=2e-3)


def test_analyze_timings_stays_json_on_the_last_line(sim):
    import json

    proc = run("analyze", sim / "imu.csv", "--out", sim / "out_t", "--timings")
    stages = json.loads(proc.stdout.strip().splitlines()[-1])
    assert "strides" in stages


def test_analyze_without_foot_acc_says_why(sim):
    proc = run("analyze", sim / "plain.csv", "--out", sim / "plain_out")
    assert not (sim / "plain_out" / "strides.csv").exists()
    lines = [x for x in proc.stdout.splitlines() if "strides.csv" in x]
    assert len(lines) == 1 and lines[0].startswith("no strides.csv")
    assert "right_foot" in lines[0] and "accelerometer" in lines[0]


def test_events_writes_strides_for_feet_only(sim, tmp_path):
    from gaitdash.formats.recording_csv import read_recording

    rec = read_recording(sim / "imu.csv")
    feet = Recording(
        rec.time_s,
        {},
        gyro={k: v for k, v in rec.gyro.items() if k.endswith("_foot")},
        acc={k: v for k, v in rec.acc.items() if k.endswith("_foot")},
    )
    write_recording(tmp_path / "feet.csv", feet)
    run("events", tmp_path / "feet.csv", "--out", tmp_path / "out")
    strides = read_strides(tmp_path / "out" / "strides.csv")
    for d in strides.values():
        assert np.median(np.abs(d["stride_length_m"] - LENGTH_M)) <= 0.01


def test_events_on_gaitmap_feet_against_motion_capture(shared_data, tmp_path):
    data = shared_data / "gaitmap_example"
    if not (data / "position_sample.csv").is_file():
        pytest.skip("gaitmap_example is not in ../shared/data")
    spec = importlib.util.spec_from_file_location(
        "validate_strides_cli", ROOT / "bench" / "validate_strides.py"
    )
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    t, signals, ref = bench.load_gaitmap(data, "imu_sample_not_rotated.csv")
    rec = Recording(
        t,
        {},
        gyro={f"{s}_foot": g for s, (g, _) in signals.items()},
        acc={f"{s}_foot": a for s, (_, a) in signals.items()},
    )
    write_recording(tmp_path / "gaitmap.csv", rec)
    run("events", tmp_path / "gaitmap.csv", "--out", tmp_path / "out")
    strides = read_strides(tmp_path / "out" / "strides.csv")
    errors = []
    for side, d in strides.items():
        r = ref[side]
        start = r["pre_ic"] / bench.RATE_HZ
        k = np.argmin(np.abs(d["start"][:, None] - start[None, :]), axis=1)
        near = np.abs(d["start"] - start[k]) <= 0.08
        errors.append(d["stride_length_m"][near] - r["length_m"][k[near]])
    err = np.concatenate(errors)
    assert err.size >= 50
    assert np.nanmedian(np.abs(err)) <= 0.03 and abs(np.nanmean(err)) <= 0.02
