"""The ``gaitdash`` command end to end, in a real subprocess: simulate -> analyze, the output
contract of recording-format.md, and every bad-input case (one ``error:`` line, no traceback)."""

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from gaitdash.core.segments import angle_columns

TABLE6 = ["HFE1", "HFE2", "HFE3", "KFE1", "KFE2", "KFE3", "AFE1", "AFE2", "AFE3"]


def run(*args, check=True):
    proc = subprocess.run(
        [sys.executable, "-m", "gaitdash.cli", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    if check and proc.returncode != 0:
        raise AssertionError(f"exit {proc.returncode}: {proc.stderr}")
    return proc


def rows(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    d = tmp_path_factory.mktemp("walk")
    run("simulate", "--out", d / "rec.csv", "--duration-s", 40, "--seed", 3, "--truth", d / "truth")
    run("analyze", d / "rec.csv", "--out", d / "out")
    return d


def test_analyze_writes_the_contract_files(walk):
    out = walk / "out"
    angles = rows(out / "angles.csv")
    rec_lines = [ln for ln in (walk / "rec.csv").read_text().splitlines() if not ln.startswith("#")]
    assert len(angles) == len(rec_lines) - 1  # one row per input sample
    expected = ["time", *angle_columns("right"), *angle_columns("left")]
    assert list(angles[0]) == expected

    events = rows(out / "events.csv")
    assert list(events[0]) == ["side", "event", "time"]
    assert {e["event"] for e in events} == {"heel_strike", "toe_off"}
    times = [float(e["time"]) for e in events]
    assert times == sorted(times)

    cycles = rows(out / "cycles.csv")
    assert list(cycles[0]) == ["side", "angle", "percent", "mean", "sd"]
    per = [c for c in cycles if c["side"] == "right" and c["angle"] == "knee_flexion"]
    assert [int(c["percent"]) for c in per] == list(range(101))

    params = rows(out / "parameters.csv")
    head = ["side", "cycle", "start", "end", "stride_time", "stance_percent", *TABLE6]
    assert list(params[0])[: len(head)] == head

    summary = json.loads((out / "summary.json").read_text())
    for side in ("right", "left"):
        s = summary["sides"][side]
        assert s["cycles"] == sum(p["side"] == side for p in params)
        # a clean simulated walk (no pause, no trimming asked): every cycle between two heel
        # strikes is a candidate, and every candidate is accepted
        assert s["cycles"] + s["rejected_cycles"] == len(s["cycle_list"]) == s["heel_strikes"] - 1
        assert s["rejected_cycles"] == 0, s["rejections"]
        assert 95 < s["cadence_steps_per_min"] < 125
        assert set(s["parameters"]) == set(TABLE6)
        # summary means agree with the per-cycle table
        kfe3 = [float(p["KFE3"]) for p in params if p["side"] == side]
        assert s["parameters"]["KFE3"]["mean"] == pytest.approx(np.mean(kfe3), abs=1e-3)
    assert summary["calibration"]["window"] == [0, 5]
    assert set(summary["calibration"]["spread_deg"]) >= {"pelvis", "right_foot", "left_thigh"}


def test_angles_match_the_simulator_truth(walk):
    got = rows(walk / "out" / "angles.csv")
    truth = rows(walk / "truth" / "angles.csv")
    for col in ("right_knee_flexion", "left_hip_abduction", "right_ankle_dorsiflexion"):
        a = np.array([float(r[col]) for r in got])
        b = np.array([float(r[col]) for r in truth])
        # noise 0.2 deg and heading drift 0.5 deg/min by default
        assert np.sqrt(np.mean((a - b) ** 2)) < 1.0, col


def test_calibration_option_and_trim(tmp_path, walk):
    out = tmp_path / "o"
    run("analyze", walk / "rec.csv", "--out", out, "--calibration", "0.5:4.5", "--trim-cycles", "2")
    s = json.loads((out / "summary.json").read_text())
    assert s["calibration"]["window"] == [0.5, 4.5]
    base = json.loads((walk / "out" / "summary.json").read_text())
    assert s["sides"]["right"]["cycles"] == base["sides"]["right"]["cycles"] - 4


def test_simulate_presets_and_one_leg(tmp_path):
    run(
        "simulate",
        "--out",
        tmp_path / "a.csv",
        "--duration-s",
        30,
        "--preset",
        "stiff_knee",
        "--sides",
        "left",
        "--sampling-rate-hz",
        200,
    )
    text = (tmp_path / "a.csv").read_text()
    header = next(ln for ln in text.splitlines() if not ln.startswith("#"))
    assert "left_foot_qw" in header and "right_foot_qw" not in header
    run("analyze", tmp_path / "a.csv", "--out", tmp_path / "o")
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert list(s["sides"]) == ["left"]


@pytest.mark.parametrize("flag", ["--sampling-rate-hz", "--sample-rate-hz"])
def test_the_rate_flag_and_its_old_name(flag):
    from gaitdash.cli import build_parser

    for command in ("simulate", "demo"):
        args = build_parser().parse_args([command, "--out", "x", flag, "50"])
        assert args.sampling_rate_hz == 50.0
    assert build_parser().parse_args(["simulate", "--out", "x"]).sampling_rate_hz == 100.0


def test_demo_says_where_the_results_are(tmp_path):
    proc = run("demo", "--out", tmp_path / "demo", "--duration-s", 20)
    assert str(tmp_path / "demo") in proc.stdout
    assert (tmp_path / "demo" / "analysis" / "summary.json").is_file()


# --- bad input: one line, the right words, non-zero exit, nothing half-written -----------------
def _recording_text(walk) -> list[str]:
    return (walk / "rec.csv").read_text().splitlines()


def _expect_error(proc, *words):
    assert proc.returncode != 0
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("error: ")
    assert "Traceback" not in proc.stderr
    for w in words:
        assert w in lines[0], (w, lines[0])


def _header_index(lines):
    return next(i for i, ln in enumerate(lines) if not ln.startswith("#"))


def test_missing_file(tmp_path):
    _expect_error(
        run("analyze", tmp_path / "nope.csv", "--out", tmp_path / "o", check=False), "nope.csv"
    )


def test_empty_file(tmp_path):
    (tmp_path / "e.csv").write_text("")
    _expect_error(run("analyze", tmp_path / "e.csv", "--out", tmp_path / "o", check=False), "empty")


def test_missing_pelvis(tmp_path, walk):
    lines = _recording_text(walk)
    h = _header_index(lines)
    cols = lines[h].split(",")
    keep = [i for i, c in enumerate(cols) if not c.startswith("pelvis_")]
    new = lines[:h] + [",".join(ln.split(",")[i] for i in keep) for ln in lines[h:]]
    (tmp_path / "r.csv").write_text("\n".join(new) + "\n")
    _expect_error(
        run("analyze", tmp_path / "r.csv", "--out", tmp_path / "o", check=False), "pelvis"
    )


def test_non_increasing_time_names_the_row(tmp_path, walk):
    lines = _recording_text(walk)
    h = _header_index(lines)
    k = h + 200
    parts = lines[k].split(",")
    parts[0] = lines[k - 2].split(",")[0]
    lines[k] = ",".join(parts)
    (tmp_path / "r.csv").write_text("\n".join(lines) + "\n")
    proc = run("analyze", tmp_path / "r.csv", "--out", tmp_path / "o", check=False)
    _expect_error(proc, str(k + 1), "time")
    assert not (tmp_path / "o" / "angles.csv").exists()


@pytest.mark.parametrize("value,word", [("nan", "not a number"), ("0,0,0,0", "zero")])
def test_bad_quaternion_names_the_row_and_sensor(tmp_path, walk, value, word):
    lines = _recording_text(walk)
    h = _header_index(lines)
    cols = lines[h].split(",")
    j = cols.index("right_shank_qw")
    k = h + 321
    parts = lines[k].split(",")
    if value == "nan":
        parts[j] = "nan"
    else:
        parts[j : j + 4] = ["0", "0", "0", "0"]
    lines[k] = ",".join(parts)
    (tmp_path / "r.csv").write_text("\n".join(lines) + "\n")
    _expect_error(
        run("analyze", tmp_path / "r.csv", "--out", tmp_path / "o", check=False),
        str(k + 1),
        "right_shank",
        word,
    )


def test_short_calibration_window(tmp_path, walk):
    _expect_error(
        run(
            "analyze",
            walk / "rec.csv",
            "--out",
            tmp_path / "o",
            "--calibration",
            "0:0.5",
            check=False,
        ),
        "too short",
    )


def test_calibration_while_walking_names_the_sensor_and_amount(tmp_path, walk):
    proc = run(
        "analyze", walk / "rec.csv", "--out", tmp_path / "o", "--calibration", "10:15", check=False
    )
    _expect_error(proc, "moved", "°")


def test_calibration_window_with_gap(tmp_path, walk):
    lines = _recording_text(walk)
    h = _header_index(lines)
    kept = lines[: h + 1] + [ln for ln in lines[h + 1 :] if not 2.0 < float(ln.split(",")[0]) < 3.0]
    (tmp_path / "r.csv").write_text("\n".join(kept) + "\n")
    _expect_error(run("analyze", tmp_path / "r.csv", "--out", tmp_path / "o", check=False), "gap")


def test_bad_calibration_option(tmp_path, walk):
    _expect_error(
        run(
            "analyze",
            walk / "rec.csv",
            "--out",
            tmp_path / "o",
            "--calibration",
            "five",
            check=False,
        ),
        "START:END",
    )


def test_binary_garbage(tmp_path):
    (tmp_path / "g.csv").write_bytes(bytes(range(256)) * 10)
    _expect_error(run("analyze", tmp_path / "g.csv", "--out", tmp_path / "o", check=False))
