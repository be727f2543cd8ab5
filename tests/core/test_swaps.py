"""Swapped sensors: every swap found and named, no false alarm, the fix."""

from __future__ import annotations

import os
from functools import cache

import numpy as np
import pytest
from gaitdash.core.analysis import AnalysisSettings, analyze
from gaitdash.core.summary import AnalysisSummary, SensorSwapsSummary
from gaitdash.core.swaps import (
    SwapFinding,
    apply_swaps,
    compose_map,
    detect_swaps,
    normalise_pairs,
    swap_mapping,
)
from gaitdash.lab.swaps import PRESETS, SWAPS, same_pairs, swapped, walk

#: seeds per preset of the false-alarm test; GAITDASH_SWAP_SEEDS=50 (or bench/swaps.py) for all
N_SEEDS = int(os.environ.get("GAITDASH_SWAP_SEEDS", "6"))
EXPECTED_KIND = {
    "right_thigh_shank": "thigh_shank",
    "left_thigh_shank": "thigh_shank",
    "right_shank_foot": "shank_foot",
    "left_shank_foot": "shank_foot",
    "left_right_thigh": "left_right",
    "left_right_shank": "left_right",
    "left_right_foot": "left_right",
    "both_legs": "legs",
}


@cache
def _walk(preset: str, seed: int):
    return walk(preset, seed)


@pytest.mark.parametrize("preset", PRESETS)
@pytest.mark.parametrize("name", sorted(SWAPS))
def test_every_swap_is_found_and_named(preset, name):
    check = detect_swaps(swapped(_walk(preset, 3), name))
    assert check.checked, check.note
    assert len(check.findings) == 1, check.scores
    f = check.findings[0]
    assert same_pairs(f.pairs, SWAPS[name]), (f, check.scores)
    assert f.kind == EXPECTED_KIND[name]
    assert 0.5 <= f.confidence <= 1.0 and f.evidence


@pytest.mark.parametrize("preset", PRESETS)
def test_no_false_alarm_on_simulated_walks(preset):
    alarms = []
    for seed in range(N_SEEDS):
        extra = {"heading_drift_deg_per_min": 3.0} if seed % 2 else {}
        c = detect_swaps(walk(preset, 100 + seed, **extra))
        assert c.checked, c.note
        if c.findings:
            alarms.append((seed, c.findings[0].to_dict()))
    assert not alarms


def test_thigh_swap_reads_hyperextension_and_says_so():
    """Thighs swapped: the knee reads hyperextension; the finding says so."""
    f = detect_swaps(swapped(_walk("normal", 3), "left_right_thigh")).findings[0]
    assert "hyperextended" in f.evidence


def test_too_little_walking_says_so():
    c = detect_swaps(walk("normal", 0, duration_s=8.0))  # 3 s of walking
    assert not c.checked and not c.findings and "strides" in c.note


def test_pairs_maps_and_compose():
    with pytest.raises(ValueError, match="two different"):
        normalise_pairs([["right_thigh", "right_thigh"]], ["right_thigh"])
    with pytest.raises(ValueError, match="not in this recording"):
        normalise_pairs([["right_thigh", "left_hand"]], ["right_thigh", "left_thigh"])
    assert swap_mapping([("a", "b")]) == {"a": "b", "b": "a"}
    m = compose_map({}, [("right_thigh", "left_thigh")])
    assert m == {"left_thigh": "right_thigh", "right_thigh": "left_thigh"}
    assert compose_map(m, [("right_thigh", "left_thigh")]) == {}  # swapping back: as recorded
    cyc = compose_map(m, [("left_thigh", "left_shank")])
    assert cyc == {
        "left_shank": "right_thigh",
        "left_thigh": "left_shank",
        "right_thigh": "left_thigh",
    }


def test_the_sensor_map_undoes_the_swap_in_the_analysis():
    rec = _walk("stiff_knee", 3)
    truth = analyze(rec).summary()
    bad = apply_swaps(rec, SWAPS["both_legs"])
    wrong = analyze(bad).summary()
    assert wrong.sensor_swaps is not None and wrong.sensor_swaps.findings
    assert wrong.warnings and "swapped" in wrong.warnings[0]
    # the stiff right knee shows on the left as recorded...
    kfe3 = {s: truth.sides[s].table6["KFE3"].mean for s in ("right", "left")}
    assert kfe3["right"] < kfe3["left"] - 15
    assert wrong.sides["left"].table6["KFE3"].mean == pytest.approx(kfe3["right"], abs=1)
    # ...and on the right again once the correction is applied on read
    mapping = compose_map({}, wrong.sensor_swaps.findings[0].pairs)
    fixed = analyze(bad, AnalysisSettings(sensor_map=mapping)).summary()
    assert fixed.sensor_swaps is not None and not fixed.sensor_swaps.findings
    assert fixed.sensor_swaps.applied == mapping and not fixed.warnings
    for s in ("right", "left"):
        assert fixed.sides[s].table6["KFE3"].mean == pytest.approx(kfe3[s], abs=0.5)


def test_summary_round_trip_and_old_summaries():
    d = analyze(swapped(_walk("normal", 3), "right_shank_foot")).summary().to_dict()
    assert d["sensor_swaps"]["findings"][0]["kind"] == "shank_foot"
    assert d["sensor_swaps"]["findings"][0]["sensors"] == ["right_shank", "right_foot"]
    assert AnalysisSummary.from_dict(d).to_dict() == d
    old = {k: v for k, v in d.items() if k not in ("sensor_swaps", "warnings")}
    s = AnalysisSummary.from_dict(old)
    assert s.sensor_swaps is None and s.warnings == ()
    f = SwapFinding.from_dict({"kind": "left_right", "sensors": ["right_foot", "left_foot"]})
    assert f.pairs == (("right_foot", "left_foot"),) and f.confidence == 0.0
    assert SensorSwapsSummary.from_dict({}).checked is False


def test_real_opensense_walk_no_false_alarm_and_swaps_found(shared_data, tmp_path):
    from gaitdash.formats.recording_csv import read_recording

    from tests.helpers.opensense import opensense_walk

    rec = read_recording(opensense_walk(shared_data, tmp_path / "walk.csv"))
    c = detect_swaps(rec, (0.0, 4.5))
    assert c.checked and not c.findings, c.scores
    for name, pairs in SWAPS.items():
        c = detect_swaps(apply_swaps(rec, pairs), (0.0, 4.5))
        assert c.findings and same_pairs(c.findings[0].pairs, pairs), (name, c.scores)
    assert np.isfinite(list(c.scores.values())).all()
