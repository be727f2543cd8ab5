"""A walk's analysis never depends on how long after its calibration it started.

The same simulated calibration and walk are stored with the walk 0 s, 75 s, 5 min and 30 min
after the calibration (stored samples with later timestamps): every analysis must succeed and
be the same, with time 0 at the walk's first sample, and match the simulator's truth. The
swapped-thigh walk is found swapped whatever the pause. A real-time test with a 65 s pause
between an accepted calibration and the walk is in ``test_walk_after_calibration_live.py``.
"""

from __future__ import annotations

import numpy as np
import pytest
from gaitdash.lab.simulate import simulate_walk
from gaitdash.services.session_pool import pooled_session
from gaitdash.services.store import SessionStore
from gaitdash.storage.db import unit_of_work
from gaitdash.storage.repositories import AnalysisRepo
from gaitdash.testing.reportdata import add_trial, session_with_trials

GAPS_S = (0.0, 75.0, 300.0, 1800.0)


def _stored(b, trial_id):
    with unit_of_work(b.read_factory) as s:
        row = AnalysisRepo(s).latest_for_trial(trial_id)
        return dict(row.summary), dict(row.settings)


@pytest.fixture(scope="module")
def gapped(tmp_path_factory):
    """One visit: the same 20 s walk (seed 3) stored after each pause of GAPS_S."""
    b, _ = session_with_trials(tmp_path_factory.mktemp("gaps"), [])
    sid = b.session_ids[0]
    ids = [add_trial(b.factory, sid, seconds=20.0, seed=3, gap_s=g) for g in GAPS_S]
    return b, ids


def test_every_pause_gives_the_same_analysis(gapped):
    b, ids = gapped
    summaries = [_stored(b, t)[0] for t in ids]
    ref = summaries[0]
    for g, s in zip(GAPS_S, summaries, strict=True):
        for side in ("right", "left"):
            assert s["sides"][side]["cycles"] == ref["sides"][side]["cycles"] >= 10, g
            for key, v in ref["sides"][side]["parameters"].items():
                assert s["sides"][side]["parameters"][key]["mean"] == pytest.approx(
                    v["mean"], abs=1e-6
                ), (g, side, key)
            # events on the walk's clock: the same times whatever the pause
            assert s["sides"][side]["heel_strike_times_s"] == pytest.approx(
                ref["sides"][side]["heel_strike_times_s"], abs=1e-6
            )
        assert s["sensor_swaps"]["checked"] is True, (g, s["sensor_swaps"])
        assert not s["sensor_swaps"]["findings"]


def test_time_zero_is_the_walks_start_and_the_session_time_is_kept(gapped):
    b, ids = gapped
    for g, trial_id in zip(GAPS_S, ids, strict=True):
        summary, settings = _stored(b, trial_id)
        assert settings["time_origin"] == "walk start"
        # the walk's first stored sample is just after 5 s of standing, then the pause
        first = settings["walk_start_session_s"]
        assert first == pytest.approx(5.0 + g, abs=0.011)
        hs = summary["sides"]["right"]["heel_strike_times_s"]
        assert 0.0 <= hs[0] < 20.0 and hs[-1] <= 20.0
        # the calibration window lies before the walk, by the pause
        lo, hi = summary["calibration"]["window"]
        assert hi == pytest.approx(-g, abs=0.02) and lo == pytest.approx(-5.0 - g, abs=0.02)


def test_the_analysis_matches_the_simulators_truth(gapped):
    """Peak knee flexion in swing (KFE3) against the simulator's exact angles."""
    b, ids = gapped
    truth = simulate_walk(duration_s=25.0, seed=3, preset="normal")
    knee = np.asarray(truth.angles["right_knee_flexion"])
    walking = truth.time_s > 6.0
    expected = float(np.max(knee[walking]))
    for trial_id in ids:
        s, _ = _stored(b, trial_id)
        kfe3 = s["sides"]["right"]["parameters"]["KFE3"]["mean"]
        assert abs(kfe3 - expected) < 3.0, (kfe3, expected)


def test_a_swapped_walk_long_after_its_calibration_is_found_swapped(tmp_path):
    b, _ = session_with_trials(tmp_path, [])
    sid = b.session_ids[0]
    pair = ("right_thigh", "left_thigh")
    tid = add_trial(b.factory, sid, seconds=30.0, seed=1, gap_s=300.0, swap=(pair,))
    s, _ = _stored(b, tid)
    found = [set(p) for f in s["sensor_swaps"]["findings"] for p in f["pairs"]]
    assert set(pair) in found, s["sensor_swaps"]


def test_a_walk_too_short_to_check_is_analysed_with_a_note(tmp_path):
    """A 3 s false start 2 min after its calibration: analysed, not checked for swaps."""
    b, _ = session_with_trials(tmp_path, [])
    sid = b.session_ids[0]
    tid = add_trial(b.factory, sid, seconds=3.0, seed=2, gap_s=120.0)
    s, _ = _stored(b, tid)
    assert s["sensor_swaps"]["checked"] is False
    assert "strides" in s["sensor_swaps"]["note"] or "walking" in s["sensor_swaps"]["note"]
    v = pooled_session(b.read_factory, sid, factory=b.factory)
    (walk,) = v.trials
    assert walk.problem is None


def test_analyse_again_gives_the_stored_analysis(gapped):
    b, ids = gapped
    before, _ = _stored(b, ids[2])
    again = SessionStore(b.factory).analyse_trial(ids[2])
    assert again["sides"]["left"]["parameters"] == before["sides"]["left"]["parameters"]
