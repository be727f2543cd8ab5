"""An optional step of the analysis that fails (swap check, turns, strides)
degrades that step with a warning in words; the joint angles, events and cycles stand.

The faults are injected by replacing the step's function with one that raises (the kind of
bug the swap check had: a NaN stride period converted to an integer)."""

from __future__ import annotations

import numpy as np
import pytest
from gaitdash.core import analysis as analysis_module
from gaitdash.core.analysis import AnalysisSettings, analyze
from gaitdash.lab.simulate import simulate_walk


@pytest.fixture(scope="module")
def walk():
    return simulate_walk(duration_s=25.0, seed=5)


@pytest.fixture(scope="module")
def reference(walk):
    return analyze(walk.recording())


def _boom(*args, **kwargs):
    raise ValueError("cannot convert float NaN to integer")


@pytest.mark.parametrize(
    ("step", "words"),
    [
        ("detect_swaps_calibrated", None),
        ("recording_turns", "Turns could not be detected (an internal error, ValueError)"),
        ("recording_strides", "Stride length and speed are missing"),
    ],
)
def test_a_failing_optional_step_leaves_the_rest(monkeypatch, walk, reference, step, words):
    monkeypatch.setattr(analysis_module, step, _boom)
    got = analyze(walk.recording())
    summary = got.summary()
    for side in ("right", "left"):
        ref, new = reference.sides[side], got.sides[side]
        assert new.cycles.n_accepted == ref.cycles.n_accepted >= 10
        np.testing.assert_allclose(new.table6["KFE3"], ref.table6["KFE3"], atol=1e-9)
    if step == "detect_swaps_calibrated":
        assert summary.sensor_swaps is not None and summary.sensor_swaps.checked is False
        assert "could not be run" in summary.sensor_swaps.note
    else:
        assert any(w.startswith(words) for w in summary.warnings), summary.warnings
    if step == "recording_strides":
        assert all(r.strides is None for r in got.sides.values())
        assert all("could not be computed" in r.strides_note for r in got.sides.values())


def test_the_walk_alone_is_analysed_after_a_separate_calibration(walk, reference):
    """The same recording with the walk moved 10 min later: walk_start_s says where it
    starts; the analysis is the reference's on the walk's samples."""
    rec = walk.recording()
    t = rec.time_s.copy()
    later = t > 5.0
    t[later] += 600.0
    from dataclasses import replace

    moved = replace(rec, time_s=t)
    got = analyze(moved, AnalysisSettings(walk_start_s=float(t[later][0])))
    assert got.time_s[0] == pytest.approx(t[later][0])
    for side in ("right", "left"):
        ref, new = reference.sides[side], got.sides[side]
        assert new.cycles.n_accepted == ref.cycles.n_accepted
        np.testing.assert_allclose(
            new.events.heel_strike_s - 600.0, ref.events.heel_strike_s, atol=1e-6
        )
        np.testing.assert_allclose(new.table6["KFE3"], ref.table6["KFE3"], atol=0.2)
    assert got.swaps is not None and got.swaps.checked
