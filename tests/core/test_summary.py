"""The typed summary (core/summary.py) and the parameter catalogue (core/catalogue.py)."""

import json

import numpy as np
import pytest
from gaitdash.core import catalogue
from gaitdash.core.analysis import AnalysisSettings, analyze
from gaitdash.core.cycles import CycleSettings
from gaitdash.core.errors import AnalysisError
from gaitdash.core.parameters import TABLE6
from gaitdash.core.recording import Recording
from gaitdash.core.summary import (
    SCHEMA_VERSION,
    AnalysisSummary,
    MeanSD,
    SideSummary,
    summary_schema_version,
)
from gaitdash.lab.simulate import simulate_walk

#: a summary as stored before the typed summary (cadence a bare number, no spatiotemporal map)
OLD_STORED = {
    "sides": {
        "right": {
            "cycles": 12,
            "rejected_cycles": 1,
            "cadence_steps_per_min": 104.2,
            "parameters": {"KFE3": {"mean": 58.1, "sd": 2.3}},
            "stride_time_s": {"mean": 1.152, "sd": 0.02},
            "stance_percent": {"mean": 61.0, "sd": 1.1},
            "swing_percent": {"mean": 39.0, "sd": 1.1},
            "heel_strikes": 14,
            "toe_offs": 13,
            "rejections": [{"start": 9.5, "end": 10.9, "reason": "too long"}],
            "cycle_list": [
                {"start": 8.4, "end": 9.5, "accepted": True, "reason": ""},
                {"start": 9.5, "end": 10.9, "accepted": False, "reason": "too long"},
            ],
        },
        "left": {"cycles": 0, "rejected_cycles": 0, "cadence_steps_per_min": None},
    },
    "symmetry_index_percent": {"stride_time_s": 0.4},
    "calibration": {"window": [0, 5], "spread_deg": {"pelvis": 0.2}},
}


@pytest.fixture(scope="module")
def two_legs():
    walk = simulate_walk(duration_s=40, seed=5, noise_deg=0.3, stride_time_cv=0.03)
    return analyze(walk.recording(imu=False))  # orientations only


@pytest.fixture(scope="module")
def summary(two_legs):
    return two_legs.summary()


def test_round_trip_through_json(summary):
    assert isinstance(summary, AnalysisSummary)
    d = summary.to_dict()
    again = AnalysisSummary.from_dict(json.loads(json.dumps(d, allow_nan=False)))
    assert again == summary
    assert again.to_dict() == d


def test_round_trip_of_a_one_leg_and_a_standing_recording():
    walk = simulate_walk(duration_s=20, standing_s=19.9, seed=1, noise_deg=0.3)
    s = analyze(walk.recording()).summary()
    assert s.sides["right"].cadence == MeanSD(None, None)
    assert AnalysisSummary.from_dict(json.loads(json.dumps(s.to_dict()))) == s
    rec = simulate_walk(duration_s=20, seed=1).recording()
    right_only = {k: q for k, q in rec.quaternions.items() if not k.startswith("left")}
    s1 = analyze(Recording(rec.time_s, right_only)).summary()
    assert set(s1.sides) == {"right"} and s1.symmetry_index_percent is None
    assert "step_time_s" not in s1.sides["right"].spatiotemporal  # no other leg
    assert "symmetry_index_percent" not in s1.to_dict()
    assert AnalysisSummary.from_dict(s1.to_dict()) == s1


def test_cadence_is_mean_and_sd_like_every_parameter(two_legs, summary):
    for side, r in two_legs.sides.items():
        stride = r.spatiotemporal["stride_time"]
        cad = summary.sides[side].cadence
        assert cad.mean == pytest.approx(120 / np.mean(stride), abs=1e-6)  # the overall value
        assert cad.sd == pytest.approx(np.std(120 / stride, ddof=1), abs=1e-6)  # per cycle
        d = summary.to_dict()["sides"][side]
        assert d["spatiotemporal"]["cadence_steps_per_min"] == {"mean": cad.mean, "sd": cad.sd}
        # the recording-format contract's bare number is still there, the same mean
        assert d["cadence_steps_per_min"] == cad.mean
        for key in ("stride_time_s", "stance_percent", "swing_percent", "step_time_s"):
            assert d[key] == d["spatiotemporal"][key]


def test_old_stored_summary_with_a_bare_cadence_loads():
    s = AnalysisSummary.from_dict(OLD_STORED)
    right = s.sides["right"]
    assert right.cadence == MeanSD(104.2, None)
    assert right.spatiotemporal["stride_time_s"] == MeanSD(1.152, 0.02)
    assert right.value("KFE3") == MeanSD(58.1, 2.3)
    assert right.value("step_time_s") is None
    assert right.cycle_list[1].accepted is False and right.rejections[0].reason == "too long"
    assert s.sides["left"].cadence == MeanSD(None, None)
    assert s.symmetry_index_percent == {"stride_time_s": 0.4}
    assert s.calibration is not None and s.calibration.window == (0.0, 5.0)
    # written again in today's shape: what was stored is all still there, the same
    d = s.to_dict()
    assert d["sides"]["right"]["spatiotemporal"]["cadence_steps_per_min"] == {
        "mean": 104.2,
        "sd": None,
    }
    for key, v in OLD_STORED["sides"]["right"].items():
        assert d["sides"]["right"][key] == v, key
    assert AnalysisSummary.from_dict(d) == s


def test_the_summary_says_its_schema_version_and_an_old_one_reads_as_version_1(summary):
    """Today's dict carries schema_version 2; a stored one without (version 1, the old shape)
    still reads, and is written again as version 2; a newer version is refused in words."""
    assert "schema_version" not in OLD_STORED
    assert summary_schema_version(OLD_STORED) == 1
    d = summary.to_dict()
    assert d["schema_version"] == SCHEMA_VERSION == 2
    assert summary_schema_version(d) == 2
    old = AnalysisSummary.from_dict(OLD_STORED)
    assert old.sides["right"].cadence == MeanSD(104.2, None)
    assert old.to_dict()["schema_version"] == 2
    assert AnalysisSummary.from_dict({**OLD_STORED, "schema_version": 1}) == old
    with pytest.raises(AnalysisError, match="schema version 3, written by a newer gaitdash"):
        AnalysisSummary.from_dict({**d, "schema_version": 3})
    for bad in ("2", 0, True, None):
        with pytest.raises(AnalysisError, match="schema_version must be 1 or more"):
            AnalysisSummary.from_dict({**d, "schema_version": bad})


def test_minimal_and_odd_values_load():
    s = SideSummary.from_dict({"cycles": 3, "cadence_steps_per_min": float("nan")})
    assert s.cadence == MeanSD(None, None) and s.rejected_cycles == 0
    assert MeanSD.from_dict({"mean": "x", "sd": True}) == MeanSD(None, None)
    assert MeanSD.from_dict(None) == MeanSD(None, None)
    assert AnalysisSummary.from_dict({}) == AnalysisSummary({})
    assert MeanSD(1.23456, 0.5).format(2) == "1.23 (0.50)"
    assert MeanSD(1.0).format(1) == "1.0" and MeanSD(None).format(1) == "–"


def _walk_keys(d: dict) -> set[tuple[str, str]]:
    """(group, key) of every parameter value in a summary dict, found by walking it."""
    out = set()
    for side in d["sides"].values():
        out |= {("table6", k) for k in side["parameters"]}
        out |= {("spatiotemporal", k) for k in side["spatiotemporal"]}
    out |= {("symmetry", k) for k in d.get("symmetry_index_percent", {})}
    return out


def test_catalogue_covers_the_summary_and_the_summary_the_catalogue(summary):
    """Orientations only: every parameter that needs nothing more is there, and only those."""
    found = _walk_keys(summary.to_dict())
    for group, key in found:
        assert catalogue.lookup(group, key) is not None, (group, key)
    assert found == {(p.group, p.key) for p in catalogue.CATALOGUE if p.requires is None}
    # and every value of the typed object has its entry
    assert all(p is not None for _side, p, _k, _v in summary.values())


def test_with_foot_imus_the_summary_has_the_whole_catalogue():
    """Foot gyroscope and accelerometer (the synthetic foot path on the simulator's true
    events, 1.3 m strides): the stride parameters join the summary, with the right values."""
    from dataclasses import replace

    from gaitdash.lab.footpath import synthetic_foot

    walk = simulate_walk(duration_s=40, seed=3)
    gyro, acc = {}, {}
    for side in ("right", "left"):
        ev = walk.events[side]
        foot = synthetic_foot(
            walk.time_s, ev["heel_strike"], ev["toe_off"], stride_length_m=1.3, clearance_m=0.12
        )
        gyro[f"{side}_foot"], acc[f"{side}_foot"] = foot.gyro_rad_s, foot.acc_m_s2
    result = analyze(
        replace(walk.recording(), gyro=gyro, acc=acc),
        AnalysisSettings(cycles=CycleSettings(trim_cycles=2)),
    )
    s = result.summary()
    found = _walk_keys(s.to_dict())
    assert found == {(p.group, p.key) for p in catalogue.CATALOGUE}
    for side in ("right", "left"):
        length = s.sides[side].value("stride_length_m")
        assert abs(length.mean - 1.3) < 0.02 and length.sd < 0.05, length
        speed = s.sides[side].value("speed_m_s").mean
        stride = s.sides[side].value("stride_time_s").mean
        assert abs(speed - 1.3 / stride) < 0.03
        assert abs(s.sides[side].value("clearance_m").mean - 0.12) < 0.01
    assert abs(s.symmetry_index_percent["stride_length_m"]) < 2.0


def test_catalogue_entries():
    ids = [p.id for p in catalogue.CATALOGUE]
    assert len(ids) == len(set(ids))
    assert [p.id for p in catalogue.in_group("table6")] == list(TABLE6)
    assert set(catalogue.GROUPS) == {p.group for p in catalogue.CATALOGUE}
    for p in catalogue.CATALOGUE:
        assert p.label and p.unit and p.description and 0 <= p.decimals <= p.csv_decimals
    knee = catalogue.parameter("KFE1")
    assert knee.unit == "deg" and "loading response" in knee.description
    assert knee.heading == "Maximum knee flexion in loading response (°)"
    assert catalogue.parameter("cadence_steps_per_min").heading == "Cadence (steps/min)"
    assert catalogue.parameter("symmetry_stance_percent").key == "stance_percent"
    with pytest.raises(KeyError, match="nope"):
        catalogue.parameter("nope")
