"""The condition vocabulary and its label, and the "differs from the other
walks" figure on curves whose answer is known."""

from __future__ import annotations

import numpy as np
import pytest
from gaitdash.core.conditions import ConditionError, condition_label, normalise_condition
from gaitdash.core.pooling import DIFFERS_MIN_SD_DEG, trial_differences


def test_labels_group_by_the_fixed_parts_only():
    assert condition_label(None) == "condition not given"
    assert condition_label({"footwear": "barefoot", "speed": "self-selected"}) == (
        "barefoot · self-selected"
    )
    full = {"footwear": "orthosis", "walking_aid": "other", "speed": "fast", "note": "AFO"}
    assert condition_label(full) == "orthosis · other aid · fast"
    # "no aid" is the same group as an aid not given; a note never splits a group
    assert condition_label({"footwear": "shoes", "walking_aid": "none"}) == "shoes"
    assert condition_label({"note": "tired"}) == "condition not given"
    assert normalise_condition({"footwear": "shoes", "note": "  "}) == {
        "footwear": "shoes",
        "walking_aid": None,
        "speed": None,
        "note": None,
    }
    assert normalise_condition({"note": " "}) is None


@pytest.mark.parametrize(
    ("value", "words"),
    [
        ({"footwear": "slippers"}, "footwear must be one of barefoot, shoes, orthosis"),
        ({"speed": "very fast"}, "speed must be one of self-selected, slow, fast"),
        ({"walking_aid": "wheelchair"}, "walking aid must be one of none, stick"),
        ({"shoe": "barefoot"}, "unknown part of the walk's condition: shoe"),
        ({"note": "x" * 501}, "longer than 500 characters"),
        ("barefoot", "must be an object"),
    ],
)
def test_conditions_outside_the_vocabulary_are_refused_in_words(value, words):
    with pytest.raises(ConditionError, match=words):
        normalise_condition(value)


def _walk(offset: float, n: int, sd: float, rng) -> list[dict]:
    base = 30 * np.sin(np.linspace(0, 2 * np.pi, 101))
    return [
        {
            "side": "right",
            "angles": ["knee_flexion"],
            "curves": (base + offset + rng.normal(0, sd, 101))[None, :],
        }
        for _ in range(n)
    ]


def test_walk_differences_is_rms_distance_over_the_others_spread():
    rng = np.random.default_rng(1)
    walks = {k: _walk(0.0, 40, 3.0, rng) for k in "abc"}
    walks["d"] = _walk(12.0, 40, 3.0, rng)  # 12° off: 4 cycle-to-cycle SDs
    got = trial_differences(walks)
    assert got["d"]["differs"] and got["d"]["rms_deg"] == pytest.approx(12.0, abs=0.6)
    # the others' SD includes walk d's offset for a, b, c; for d it is the spread of a, b, c
    assert got["d"]["sd_deg"] == pytest.approx(3.0, abs=0.2)
    assert got["d"]["ratio"] == pytest.approx(4.0, abs=0.3)
    for k in "abc":
        assert not got[k]["differs"] and got[k]["ratio"] < 1.0
    # a spread below 1° counts as 1°: a 1.5° offset of very regular walks is not flagged
    tight = {k: _walk(0.0, 20, 0.1, rng) for k in "xy"} | {"z": _walk(1.5, 20, 0.1, rng)}
    z = trial_differences(tight)["z"]
    assert z["sd_deg"] < DIFFERS_MIN_SD_DEG and z["ratio"] == pytest.approx(1.5, abs=0.1)
    assert not z["differs"]
    assert trial_differences({"only": walks["a"]}) == {}
