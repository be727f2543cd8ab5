"""The sentence a walk's analysis carries about its missing samples: how much, which
sensors, and whether the computer or a sensor is the likely cause (a busy machine is not a
broken sensor)."""

import numpy as np
import pytest
from gaitdash.core.errors import CalibrationError
from gaitdash.services.acquisition import Frames, _complete_rows
from gaitdash.services.stored_analysis import recording_completeness

RATE = 100.0
SENSORS = ("pelvis", "right_shank", "left_shank")


def _walk(n=1000, missing: dict[str, slice] | None = None):
    t = np.arange(n) / RATE
    q = {s: np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)) for s in SENSORS}
    for s, sl in (missing or {}).items():
        q[s][sl] = np.nan
    return t, q


def test_a_complete_walk_says_nothing():
    assert recording_completeness(_walk(), RATE, 0, 0.05) is None
    assert recording_completeness(_walk(), RATE) is None  # an imported trial: not measured


def test_one_sensor_missing_points_at_that_sensor():
    words = recording_completeness(_walk(missing={"left_shank": slice(100, 130)}), RATE, 0, 0.02)
    assert words.startswith("0.3 s of the walk (30 of 1000 samples) had a sensor missing")
    assert "left_shank 0.3 s" in words and "pelvis" not in words
    assert "battery" in words and "computer" not in words


def test_every_sensor_missing_at_once_points_at_the_computer():
    gap = slice(400, 450)
    words = recording_completeness(_walk(missing=dict.fromkeys(SENSORS, gap)), RATE, 0, 0.3)
    assert "0.5 s of the walk (50 of 1000 samples)" in words
    assert "every sensor at once" in words and "computer was the likely cause" in words
    assert "battery" not in words
    assert words.endswith("close other programs and record the walk again if it matters.")


def test_a_lagging_computer_is_named_though_one_sensor_missed():
    words = recording_completeness(_walk(missing={"pelvis": slice(0, 20)}), RATE, 0, 2.04)
    assert "fell up to 2.0 s behind" in words and "battery" not in words


def test_samples_the_host_dropped_are_counted_in_seconds():
    dropped = int(0.9 * RATE * len(SENSORS))  # 0.9 s of every sensor
    words = recording_completeness(_walk(), RATE, dropped, 0.1)
    assert "too busy" in words and "dropped 0.9 s of samples" in words


def _calibration(missing: dict[str, slice]):
    t, q = _walk(500, missing)
    return Frames(t, q)


def test_a_calibration_missing_every_sensor_at_once_blames_the_computer():
    with pytest.raises(CalibrationError) as err:
        _complete_rows(_calibration(dict.fromkeys(SENSORS, slice(100, 200))), SENSORS)
    words = str(err.value)
    assert "every sensor missed the same 20%" in words and "too busy" in words
    assert "switched on" not in words
    with pytest.raises(CalibrationError) as err:  # one sensor: that sensor is named
        _complete_rows(_calibration({"left_shank": slice(100, 200)}), SENSORS)
    assert "sensor left_shank missed 20%" in str(err.value) and "busy" not in str(err.value)
    ok = _complete_rows(_calibration(dict.fromkeys(SENSORS, slice(100, 110))), SENSORS)
    assert ok.n == 490  # 2 % at once: below the limit, those rows left out
