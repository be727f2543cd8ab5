"""Turns: synthetic heading profiles, the sensor paths, and the mobgap lower-back reference."""

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest
from gaitdash.core.errors import AnalysisError
from gaitdash.core.rotations import axis_angle, to_wxyz
from gaitdash.core.turns import (
    Turn,
    TurnSettings,
    detect_turns,
    turns_overlap,
    vertical_rate_dps,
)
from scipy.spatial.transform import Rotation

ROOT = Path(__file__).resolve().parents[2]
RATE_HZ = 100.0


def _bench():
    """bench/validate_turns.py: the one implementation of the mobgap scoring."""
    module = sys.modules.get("validate_turns")
    if module is None:
        spec = importlib.util.spec_from_file_location(
            "validate_turns", ROOT / "bench" / "validate_turns.py"
        )
        module = sys.modules["validate_turns"] = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    return module


def _heading_deg(t, turns):
    """Smoothstep heading changes: ``turns`` = [(start_s, angle_deg, duration_s)]."""
    h = np.zeros_like(t)
    for start, angle, dur in turns:
        x = np.clip((t - start) / dur, 0, 1)
        h += angle * x * x * (3 - 2 * x)
    return h


def _walk_rate(t, turns, seed=0):
    """Heading rate of a walking pelvis: the turns plus the ±6 deg yaw of every stride."""
    rng = np.random.default_rng(seed)
    h = _heading_deg(t, turns) + 6 * np.sin(2 * np.pi * t / 1.1) + rng.normal(0, 0.3, t.size)
    return np.gradient(h, t)


def test_turns_of_a_synthetic_heading_profile():
    t = np.arange(0, 60, 1 / RATE_HZ)
    truth = [(10.0, 180.0, 2.0), (25.0, -90.0, 1.5), (40.0, 120.0, 2.5)]
    found = detect_turns(_walk_rate(t, truth), t)
    assert len(found) == 3
    for turn, (start, angle, dur) in zip(found, truth, strict=True):
        assert turn.angle_deg == pytest.approx(angle, abs=0.1 * abs(angle))
        assert abs(turn.start_s - start) < 0.5
        assert abs(turn.end_s - (start + dur)) < 0.5


def test_straight_walking_and_small_heading_changes_are_no_turns():
    t = np.arange(0, 60, 1 / RATE_HZ)
    assert detect_turns(_walk_rate(t, []), t) == []
    assert detect_turns(_walk_rate(t, [(20.0, 25.0, 2.0)]), t) == []  # below 45 deg
    big = detect_turns(_walk_rate(t, [(20.0, 25.0, 2.0)]), t, TurnSettings(min_angle_deg=15))
    assert len(big) == 1


def test_the_vertical_rate_of_each_sensor_path_agrees():
    t = np.arange(0, 30, 1 / RATE_HZ)
    heading = np.radians(_heading_deg(t, [(10.0, 90.0, 2.0)]))
    tilt = Rotation.from_euler("x", 15 * np.sin(2 * np.pi * t / 1.1)[:, None], degrees=True)
    mount = Rotation.from_euler("xyz", [30, -60, 100], degrees=True)
    orient = axis_angle([0, 0, 1], heading) * tilt * mount  # sensor to global
    # sensor-frame gyro: body angular velocity of the orientation, finely differentiated
    from gaitdash.core.rotations import body_angular_velocity

    gyro = body_angular_velocity(orient, t)
    from_gyro = vertical_rate_dps(t, gyro, orient)
    from_quat = vertical_rate_dps(t, None, to_wxyz(orient))
    acc = orient.inv().apply(np.tile([0.0, 0.0, 9.81], (t.size, 1)))  # still: gravity up
    from_acc = vertical_rate_dps(t, gyro, acc=acc)
    sl = slice(50, -50)
    np.testing.assert_allclose(from_quat[sl], from_gyro[sl], atol=1.0)
    for rate in (from_gyro, from_quat, from_acc):
        (turn,) = detect_turns(rate, t)
        assert turn.angle_deg == pytest.approx(90, abs=8)
    with pytest.raises(AnalysisError):
        vertical_rate_dps(t, gyro)


def test_turn_overlap_of_intervals():
    turns = [Turn(10.0, 12.0, 90.0)]
    hit = turns_overlap(turns, np.array([8.0, 9.5, 11.0, 12.5]), np.array([9.0, 10.5, 13.0, 13.0]))
    assert hit.tolist() == [False, True, True, False]


def test_no_turn_is_looked_for_across_a_pause():
    t = np.concatenate([np.arange(0, 10, 0.01), np.arange(20, 30, 0.01)])
    rate = np.where(t < 15, 0.0, 0.0)
    assert detect_turns(rate, t) == []


@pytest.fixture(scope="module")
def mobgap(shared_data):
    data = shared_data / "mobgap_example"
    if not (data / "lab").is_dir():
        pytest.skip("mobgap_example is not in ../shared/data")
    bench = _bench()
    return bench, bench.totals(bench.validate(data))


def test_mobgap_reference_turns_are_found(mobgap):
    """Figures of ``bench/validate_turns.py`` (see its docstring for the reference's limits)."""
    _, tot = mobgap
    assert tot["reference_turns"] >= 12
    assert tot["found_percent"] >= 90
    assert tot["median_abs_start_err_s"] <= 0.5
    assert tot["median_abs_end_err_s"] <= 0.5
    # strictly per turn the optical reference often holds only part of the turn
    assert tot["within_tolerance_percent"] >= 50


def test_mobgap_false_turns_are_rare(mobgap):
    _, tot = mobgap
    assert tot["walking_s"] > 100
    assert tot["false_per_2_min"] <= 1.1


@pytest.mark.parametrize("feet_only", [False, True], ids=["pelvis", "feet-only"])
def test_simulated_walk_turns_against_their_exact_truth(feet_only):
    """Whole chain: the forward-kinematic walk with six whole-body turns (60-180 deg over
    1.0-3.0 s), realistic IMU noise, the pelvis gyroscope rotated by its orientation, or the
    feet's heading without a pelvis sensor (``recording_turns``, as a server trial). Truth:
    each turn's smoothstep start and end."""
    bench = _bench()
    tot = bench.simulated_totals(bench.simulated(seeds=1, feet_only=feet_only))
    assert tot["found"] == tot["turns"] == len(bench.SIMULATED_TURNS)
    # the 0.5 Hz low-pass widens every turn a little: a third of a second each side
    assert tot["median_abs_start_err_s"] <= 0.45
    assert tot["median_abs_end_err_s"] <= 0.45
    assert tot["max_abs_start_err_s"] <= 0.6
    assert tot["max_abs_end_err_s"] <= 0.6
    assert tot["within_tolerance"] >= tot["turns"] - 1
    assert tot["median_abs_angle_err_deg"] <= 5.0
    assert tot["false_turns"] == 0
