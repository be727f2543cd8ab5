"""Every step: the first toe off after standing and the last heel strike before it are found
(gait initiation and termination), on short simulated walks and on real recordings."""

import importlib.util
import itertools
import sys
from pathlib import Path

import numpy as np
import pytest
from gaitdash.core.analysis import AnalysisSettings, analyze
from gaitdash.core.cycles import CycleSettings
from gaitdash.core.events import GaitEventDetector
from gaitdash.lab.simulate import simulate_walk

ROOT = Path(__file__).resolve().parents[2]
TOL_S = 0.08


def _missed(detected: np.ndarray, truth: np.ndarray) -> np.ndarray:
    if detected.size == 0:
        return truth
    return truth[np.abs(detected[:, None] - truth[None, :]).min(axis=0) > TOL_S]


@pytest.mark.parametrize("preset", ["normal", "crouch", "stiff_knee"])
@pytest.mark.parametrize("ramp_s", [0.8, 1.5])
def test_a_short_walk_from_standing_to_standing_loses_no_event(preset, ramp_s):
    """A 10 m walk: 5 s standing, ~5 strides, standing again. The truth holds every step
    whose walking amplitude is at least 20 % (the simulator ramps up and down)."""
    for seed in range(3):
        walk = simulate_walk(
            duration_s=16,
            seed=seed,
            preset=preset,
            walking_bouts_s=((5.0, 10.6),),
            ramp_s=ramp_s,
            noise_deg=0.2,
            truth_min_amplitude=0.2,
        )
        result = analyze(walk.recording())
        for side in ("right", "left"):
            ev = result.sides[side].events
            for name, det in (("heel_strike", ev.heel_strike_s), ("toe_off", ev.toe_off_s)):
                truth = walk.events[side][name]
                assert truth.size >= 3
                assert _missed(det, truth).size == 0, (seed, side, name, det, truth)


def test_without_the_edge_rule_first_and_last_steps_are_lost():
    """What the edge rule adds: with it off (``edge_peak_fraction`` 1) slow edge swings go."""
    off = AnalysisSettings(detector=GaitEventDetector(edge_peak_fraction=1.0))
    lost = {"off": 0, "on": 0}
    for seed, preset in itertools.product(range(3), ("normal", "crouch", "stiff_knee")):
        walk = simulate_walk(
            duration_s=16,
            seed=seed,
            preset=preset,
            walking_bouts_s=((5.0, 10.6),),
            ramp_s=1.5,
            truth_min_amplitude=0.2,
        )
        for key, settings in (("off", off), ("on", None)):
            for side, r in analyze(walk.recording(), settings).sides.items():
                for name, det in (
                    ("heel_strike", r.events.heel_strike_s),
                    ("toe_off", r.events.toe_off_s),
                ):
                    lost[key] += _missed(det, walk.events[side][name]).size
    assert lost["on"] == 0 and lost["off"] >= 5, lost


def test_the_trim_rule_still_leaves_the_first_and_last_cycles_out_but_keeps_their_events():
    walk = simulate_walk(duration_s=16, seed=1, walking_bouts_s=((5.0, 10.6),), ramp_s=0.8)
    plain = analyze(walk.recording())
    trimmed = analyze(walk.recording(), AnalysisSettings(cycles=CycleSettings(trim_cycles=1)))
    for side in ("right", "left"):
        a, b = plain.sides[side], trimmed.sides[side]
        np.testing.assert_array_equal(a.events.heel_strike_s, b.events.heel_strike_s)
        np.testing.assert_array_equal(a.events.toe_off_s, b.events.toe_off_s)
        assert b.cycles.n_accepted == a.cycles.n_accepted - 2


def test_standing_still_still_gives_no_events():
    walk = simulate_walk(duration_s=12, seed=2, standing_s=12.0, noise_deg=0.3)
    result = analyze(walk.recording())
    assert all(r.events.heel_strike_s.size == 0 for r in result.sides.values())


def _bench():
    module = sys.modules.get("validate_events")
    if module is None:
        spec = importlib.util.spec_from_file_location(
            "validate_events", ROOT / "bench" / "validate_events.py"
        )
        module = sys.modules["validate_events"] = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    return module


def test_gaitmap_every_reference_event_and_no_false_one(shared_data):
    data = shared_data / "gaitmap_example"
    if not (data / "stride_events_sample.csv").is_file():
        pytest.skip("gaitmap_example is not in ../shared/data")
    for (_, _), r in _bench().validate(data).items():
        for s in (r.heel_strike, r.toe_off):
            assert s.n_matched == s.n_reference and s.n_false == 0


def test_opensense_first_step_after_standing_and_alternating_swings(shared_data, tmp_path):
    """OpenSense's walk has no reference events: its ~5.3 s standing ends with the right
    foot's first step (toe off ~5.4 s), and from then on the feet alternate: one swing of
    the other foot between two swings of one foot, each swing with its toe off before and
    its heel strike after (the recording ends in the right's last swing)."""
    from tests.helpers.opensense import opensense_walk

    opensense_walk(shared_data, tmp_path / "w.csv")
    from gaitdash.formats.recording_csv import read_recording

    rec = read_recording(tmp_path / "w.csv")
    result = analyze(rec, AnalysisSettings(calibration_window_s=(0.0, 4.5)))
    ev = {s: r.events for s, r in result.sides.items()}
    first_to = min(ev["right"].toe_off_s[0], ev["left"].toe_off_s[0])
    assert 5.2 <= first_to <= 5.8, first_to
    swings = sorted([(t, s) for s in ev for t in ev[s].mid_swing_s])
    assert all(a[1] != b[1] for a, b in itertools.pairwise(swings)), swings
    end = rec.time_s[-1]
    for e in ev.values():
        # a toe off before every swing, a heel strike after every swing that ends in the data
        assert e.toe_off_s.size == e.mid_swing_s.size
        assert np.all(e.toe_off_s < e.mid_swing_s)
        complete = e.mid_swing_s[e.mid_swing_s < end - 0.4]
        assert e.heel_strike_s.size == complete.size
