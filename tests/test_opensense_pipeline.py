"""The whole pipeline on a real walk: OpenSense's Xsens MTw example (7 sensors, ~5 s standing,
then walking), converted with ``gaitdash convert xsens`` and analysed with ``gaitdash analyze``.
There is no reference for this walk: the checks are physiological ranges and left/right
consistency."""

import csv
import json

import numpy as np
import pytest

from tests.helpers.opensense import opensense_walk, run


@pytest.fixture(scope="module")
def analysed(shared_data, tmp_path_factory):
    d = tmp_path_factory.mktemp("opensense")
    opensense_walk(shared_data, d / "walk.csv")
    # the subject turns round every few steps (turns.csv; every segment's heading agrees):
    # with the turn cycles rejected none would be left, so they are kept here
    run("analyze", d / "walk.csv", "--out", d / "out", "--calibration", "0:4.5", "--keep-turns")
    summary = json.loads((d / "out" / "summary.json").read_text())
    with open(d / "out" / "cycles.csv", newline="") as f:
        cycles = list(csv.DictReader(f))
    return summary, cycles


def curve(cycles, side, angle):
    rows = [r for r in cycles if r["side"] == side and r["angle"] == angle]
    return np.array([float(r["mean"]) for r in rows])


def test_both_legs_have_gait_cycles(analysed):
    summary, _ = analysed
    for side in ("right", "left"):
        s = summary["sides"][side]
        assert s["cycles"] >= 6, (side, s)
        assert s["rejected_cycles"] <= s["cycles"]
        assert 75 <= s["cadence_steps_per_min"] <= 130  # a slow but normal walk
        assert 50 <= s["stance_percent"]["mean"] <= 70
    spread = summary["calibration"]["spread_deg"]
    assert max(spread.values()) < 2.0


def test_sagittal_angles_are_physiological(analysed):
    _, cycles = analysed
    for side in ("right", "left"):
        knee = curve(cycles, side, "knee_flexion")
        hip = curve(cycles, side, "hip_flexion")
        ankle = curve(cycles, side, "ankle_dorsiflexion")
        assert knee.size == hip.size == ankle.size == 101
        assert 45 <= knee[50:].max() <= 75, (side, knee.max())  # swing peak
        # a slow walk (~80 steps/min): hip range is at the low end of normal (28-35° here)
        assert 25 <= np.ptp(hip) <= 60, (side, np.ptp(hip))
        assert 15 <= np.ptp(ankle) <= 45, (side, np.ptp(ankle))
        # hip flexed at heel strike, extended late in stance
        assert hip[0] > hip[40:60].min() + 20


def test_left_and_right_are_mirror_consistent(analysed):
    _, cycles = analysed
    for angle in ("hip_flexion", "knee_flexion", "ankle_dorsiflexion"):
        right, left = curve(cycles, "right", angle), curve(cycles, "left", angle)
        assert np.corrcoef(right, left)[0, 1] > 0.85, angle
        assert abs(np.ptp(right) - np.ptp(left)) < 12, angle
    # frontal plane: same sign convention on both sides (abduction positive on each)
    right, left = curve(cycles, "right", "hip_abduction"), curve(cycles, "left", "hip_abduction")
    assert np.corrcoef(right, left)[0, 1] > 0.3


def test_the_turns_are_listed_and_their_cycles_rejected_by_default(shared_data, tmp_path):
    opensense_walk(shared_data, tmp_path / "w.csv")
    run("analyze", tmp_path / "w.csv", "--out", tmp_path / "out", "--calibration", "0:4.5")
    with open(tmp_path / "out" / "turns.csv", newline="") as f:
        turns = list(csv.DictReader(f))
    assert len(turns) >= 4
    assert sum(abs(float(x["angle_deg"])) >= 150 for x in turns) >= 3
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert len(summary["turns"]) == len(turns)
    for side in ("right", "left"):
        reasons = {r["reason"] for r in summary["sides"][side]["rejections"]}
        assert "turn" in reasons
