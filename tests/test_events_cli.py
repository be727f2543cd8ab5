"""``gaitdash events`` end to end, in a real subprocess: simulated orientation recordings
(random mountings, no calibration used), feet-only gyroscope recordings, the gaitmap
motion-capture reference, and bad input (one ``error:`` line, exit status 2)."""

import csv
import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from gaitdash.core.recording import Recording
from gaitdash.core.rotations import body_angular_velocity, from_wxyz
from gaitdash.formats.recording_csv import write_recording
from gaitdash.lab.simulate import simulate_walk

ROOT = Path(__file__).resolve().parents[1]


def run(*args, check=True):
    proc = subprocess.run(
        [sys.executable, "-m", "gaitdash.cli", *map(str, args)],
        check=False,
        capture_output=True,
        text=True,
        timeout=300,
    )
    if check and proc.returncode != 0:
        raise AssertionError(f"exit {proc.returncode}: {proc.stderr}")
    return proc


def events(path: Path) -> dict[tuple[str, str], np.ndarray]:
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    assert rows and list(rows[0]) == ["side", "event", "time"]
    times = [float(r["time"]) for r in rows]
    assert times == sorted(times)
    out: dict[tuple[str, str], list] = {}
    for r in rows:
        out.setdefault((r["side"], r["event"]), []).append(float(r["time"]))
    return {k: np.array(v) for k, v in out.items()}


def nearest_error(detected: np.ndarray, truth: np.ndarray) -> np.ndarray:
    return np.array([detected[np.argmin(np.abs(detected - x))] - x for x in truth])


def foot_gyro(walk, side):
    return body_angular_velocity(from_wxyz(walk.quaternions[f"{side}_foot"]), walk.time_s)


@pytest.fixture(scope="module")
def walk_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("events")
    run("simulate", "--out", d / "rec.csv", "--duration-s", 40, "--seed", 3, "--truth", d / "truth")
    return d


def test_events_of_a_simulated_recording_match_the_truth(walk_dir):
    proc = run("events", walk_dir / "rec.csv", "--out", walk_dir / "out")
    assert "orientation, axis estimated" in proc.stdout
    got = events(walk_dir / "out" / "events.csv")
    truth = events(walk_dir / "truth" / "events.csv")
    assert set(got) == {(s, e) for s in ("right", "left") for e in ("heel_strike", "toe_off")}
    for key, t in truth.items():
        t = t[t < 40 - 0.6]  # the last ones need the swing peak after them
        err = nearest_error(got[key], t)
        assert np.all(np.abs(err) < 0.06), (key, err)  # every event found, ~20-30 ms off
        # and nothing else inside the truth's span (the simulator lists no events while it
        # starts walking, nor after the last swing)
        inside = got[key][(got[key] > t[0] - 0.08) & (got[key] < t[-1] + 0.08)]
        assert inside.size == t.size, (key, inside.size, t.size)


def test_feet_only_gyro_recording(walk_dir, tmp_path):
    """Feet-only file with gyroscope columns and no orientation: the same events."""
    walk = simulate_walk(duration_s=30, sampling_rate_hz=100, seed=7, noise_deg=0.1)
    rec = Recording(
        walk.time_s, {}, gyro={f"{s}_foot": foot_gyro(walk, s) for s in ("right", "left")}
    )
    write_recording(tmp_path / "feet.csv", rec)
    quat = Recording(
        walk.time_s, {f"{s}_foot": walk.quaternions[f"{s}_foot"] for s in ("right", "left")}
    )
    write_recording(tmp_path / "feet_q.csv", quat)
    proc = run("events", tmp_path / "feet.csv", "--out", tmp_path / "g")
    assert "gyro, axis estimated" in proc.stdout and "orientation" not in proc.stdout
    run("events", tmp_path / "feet_q.csv", "--out", tmp_path / "q")
    g, q = events(tmp_path / "g" / "events.csv"), events(tmp_path / "q" / "events.csv")
    assert set(g) == set(q)
    for key in g:
        assert g[key].size == q[key].size and np.max(np.abs(g[key] - q[key])) <= 0.021


def test_gaitmap_through_the_command(tmp_path):
    """The motion-capture validation, but from a recording CSV through ``gaitdash events``."""
    data = ROOT.parent / "shared" / "data" / "gaitmap_example"
    if not (data / "stride_events_sample.csv").is_file():
        pytest.skip("../shared/data/gaitmap_example is not present on this machine")
    bench = sys.modules.get("validate_events")
    if bench is None:  # bench/validate_events.py: the one implementation of the scoring
        spec = importlib.util.spec_from_file_location(
            "validate_events", ROOT / "bench" / "validate_events.py"
        )
        bench = sys.modules["validate_events"] = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(bench)
    t, gyro = bench.load_imu(data / "imu_sample_not_rotated.csv")
    write_recording(
        tmp_path / "gaitmap.csv",
        Recording(t, {}, gyro={f"{s}_foot": gyro[s] for s in ("left", "right")}),
    )
    run("events", tmp_path / "gaitmap.csv", "--out", tmp_path / "out")
    got = events(tmp_path / "out" / "events.csv")
    refs = bench.load_reference(data)

    class Ev:  # what score_foot reads
        def __init__(self, side):
            self.heel_strike_s = got[(side, "heel_strike")]
            self.toe_off_s = got[(side, "toe_off")]

    for side in ("left", "right"):
        hs, to, found = bench.score_foot(Ev(side), refs[side])
        assert found >= 0.95 * len(refs[side].strides)
        assert hs.n_false == 0 and to.n_false == 0
        assert hs.median_abs_ms <= 20 and to.median_abs_ms <= 30


def test_bad_input_gives_one_error_line(walk_dir, tmp_path):
    only_pelvis = tmp_path / "pelvis.csv"
    walk = simulate_walk(duration_s=10, seed=1)
    write_recording(only_pelvis, Recording(walk.time_s, {"pelvis": walk.quaternions["pelvis"]}))
    cases = [
        (("events", only_pelvis, "--out", tmp_path / "a"), "no foot sensor"),
        (
            ("events", walk_dir / "rec.csv", "--out", tmp_path / "b", "--source", "gyro"),
            "no gyroscope",
        ),
        (("events", tmp_path / "missing.csv", "--out", tmp_path / "c"), "not found"),
    ]
    for args, message in cases:
        proc = run(*args, check=False)
        assert proc.returncode == 2, proc.stderr
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: ") and message in lines[0], lines
        assert "Traceback" not in proc.stderr
    proc = run("events", walk_dir / "rec.csv", check=False)  # --out is required
    assert proc.returncode == 2 and "--out" in proc.stderr
