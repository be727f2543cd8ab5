"""Events, cycles and parameters on simulated walks with noise, against the simulator's truth."""

import numpy as np
import pytest
from gaitdash.core.analysis import AnalysisSettings, analyze, reanalyse_with_choice
from gaitdash.core.cycles import CycleSettings, mean_sd, normalise, segment_cycles
from gaitdash.core.events import GaitEventDetector
from gaitdash.core.parameters import symmetry_index_percent
from gaitdash.core.recording import Recording
from gaitdash.lab.simulate import simulate_walk

from tests.helpers.table6 import table6_reference


def _match(detected: np.ndarray, truth: np.ndarray, tol_s: float):
    """Signed errors (s) of the detection nearest each true event, and the unmatched counts."""
    if detected.size == 0:
        return np.empty(0), truth.size, 0
    j = np.clip(np.searchsorted(detected, truth), 1, detected.size - 1)
    near = np.where(
        np.abs(detected[j] - truth) < np.abs(detected[j - 1] - truth), detected[j], detected[j - 1]
    )
    err = near - truth
    found = np.abs(err) <= tol_s
    # false detections: inside the truth's time span but further than tol from any truth
    inside = detected[(detected > truth[0] - tol_s) & (detected < truth[-1] + tol_s)]
    k = np.clip(np.searchsorted(truth, inside), 1, truth.size - 1)
    d = np.minimum(np.abs(truth[k] - inside), np.abs(truth[k - 1] - inside))
    return err[found], int((~found).sum()), int((d > tol_s).sum())


@pytest.mark.parametrize("rate", [50, 100, 200, 400])
@pytest.mark.parametrize("preset", ["normal", "stiff_knee", "crouch"])
def test_events_match_truth_at_every_rate_and_preset(rate, preset):
    walk = simulate_walk(
        duration_s=45,
        sampling_rate_hz=rate,
        preset=preset,
        seed=rate,
        noise_deg=0.3,
        heading_drift_deg_per_min=1.0,
    )
    result = analyze(walk.recording())
    for side in ("right", "left"):
        ev = result.sides[side].events
        for name, det, bias_ms in (
            ("heel_strike", ev.heel_strike_s, (-35, -10)),
            ("toe_off", ev.toe_off_s, (0, 40)),
        ):
            truth = walk.events[side][name]
            truth = truth[truth < walk.time_s[-1] - 0.6]  # needs the swing peak after it
            err, missed, false = _match(det, truth, tol_s=0.08)
            assert missed == 0 and false == 0, (side, name, missed, false)
            # The edges sit just before the simulator's heel strike and just after its toe off
            # (its 8-harmonic curves start the foot's toes-down rotation before heel strike).
            med = 1000 * np.median(err)
            assert bias_ms[0] <= med <= bias_ms[1], (side, name, med)
            assert 1000 * np.abs(err - np.median(err)).max() < 25, (side, name)


def test_stride_times_and_stance_follow_the_truth():
    walk = simulate_walk(
        duration_s=90, seed=9, noise_deg=0.3, stride_time_s=1.05, stride_time_cv=0.03
    )
    result = analyze(walk.recording())
    for side in ("right", "left"):
        r = result.sides[side]
        hs = walk.events[side]["heel_strike"]
        true_stride = np.diff(hs)
        assert r.cycles.n_accepted >= len(true_stride) - 1
        stride = r.spatiotemporal["stride_time"]
        assert np.mean(stride) == pytest.approx(np.mean(true_stride), abs=0.005)
        assert np.std(stride) == pytest.approx(np.std(true_stride), rel=0.35)
        true_stance = 100 * walk.pattern.toe_off_fraction[side]
        # HS detected ~20 ms early, TO ~25 ms late on the simulator: stance reads ~4 % long
        assert np.mean(r.spatiotemporal["stance_percent"]) == pytest.approx(true_stance, abs=6)
        cadence = result.summary().sides[side].cadence
        assert cadence.mean == pytest.approx(120 / np.mean(true_stride), rel=0.01)
        steps = r.step_time_s[np.isfinite(r.step_time_s)]
        assert np.median(steps) == pytest.approx(np.mean(true_stride) / 2, abs=0.02)


@pytest.mark.parametrize("preset", ["normal", "stiff_knee"])
def test_table6_parameters_agree_with_truth(preset):
    walk = simulate_walk(duration_s=60, seed=3, noise_deg=0.2, preset=preset)
    result = analyze(walk.recording())
    summary = result.summary().to_dict()
    for side in ("right", "left"):
        ref = table6_reference(
            walk.time_s,
            walk.angles,
            side,
            walk.events[side]["heel_strike"],
            walk.events[side]["toe_off"],
        )
        got = summary["sides"][side]["parameters"]
        for k, v in ref.items():
            # the event bias moves phase boundaries by a few samples: a couple of degrees
            assert got[k]["mean"] == pytest.approx(v.mean(), abs=2.5), (side, k)
    # the preset a clinician should recognise: the right knee hardly flexes in swing
    kfe3 = {s: summary["sides"][s]["parameters"]["KFE3"]["mean"] for s in ("right", "left")}
    if preset == "stiff_knee":
        assert kfe3["right"] < 40 and kfe3["left"] > 55
    else:
        assert kfe3["right"] == pytest.approx(kfe3["left"], abs=2)


def test_mean_curves_follow_the_true_curves():
    walk = simulate_walk(duration_s=60, seed=4, noise_deg=0.2)
    result = analyze(walk.recording())
    r = result.sides["right"]
    hs = walk.events["right"]["heel_strike"]
    truth = normalise(walk.time_s, walk.angles["right_knee_flexion"], hs[:-1], hs[1:])
    m_true, _ = mean_sd(truth)
    m, sd = r.curve_mean_sd("right_knee_flexion")
    # a ~20 ms heel-strike offset shifts the curve by ~2 % of the cycle
    assert np.sqrt(np.mean((m - m_true) ** 2)) < 6.0
    shift = np.argmax(np.correlate(np.tile(m, 2), m_true, "valid")[:101])
    assert min(shift, 101 - shift) <= 5
    assert np.nanmax(sd) < 5  # stride-to-stride variability only


def test_cycles_are_rejected_with_reasons():
    t = np.arange(0, 20, 0.01)
    hs = np.searchsorted(t, [1.0, 2.1, 3.2, 3.5, 6.5, 7.6, 8.7])
    to = np.searchsorted(t, [1.7, 2.8, 2.9, 4.1, 7.2])
    c = segment_cycles("right", t, hs, to)
    assert list(c.reason) == [
        "",
        "more than one toe off between heel strikes",
        "stride time 0.30 s outside 0.6-2.5 s",
        "stride time 3.00 s outside 0.6-2.5 s",
        "",
        "toe off missing",
    ]
    assert c.n_accepted == 2 and c.n_rejected == 4


def test_no_cycle_spans_a_gap_in_the_recording():
    walk = simulate_walk(duration_s=40, seed=6, noise_deg=0.0)
    rec = walk.recording()
    keep = (rec.time_s < 20.0) | (rec.time_s > 21.0)
    cut = Recording(rec.time_s[keep], {k: v[keep] for k, v in rec.quaternions.items()})
    result = analyze(cut)
    for r in result.sides.values():
        acc = r.cycles.accepted
        assert not np.any((r.cycles.start_s[acc] < 20.0) & (r.cycles.end_s[acc] > 20.0))
        assert r.cycles.n_accepted > 20


def test_trim_keeps_only_the_middle_cycles_of_each_walk():
    bouts = ((5.0, 20.0), (25.0, 40.0))
    walk = simulate_walk(duration_s=45, seed=8, noise_deg=0.1, walking_bouts_s=bouts)
    plain = analyze(walk.recording())
    trimmed = analyze(walk.recording(), AnalysisSettings(cycles=CycleSettings(trim_cycles=2)))
    for side in ("right", "left"):
        n0 = plain.sides[side].cycles.n_accepted
        n1 = trimmed.sides[side].cycles.n_accepted
        assert n1 == n0 - 8, (side, n0, n1)  # 2 walks x 2 ends x 2 cycles
        reasons = set(trimmed.sides[side].cycles.reason) - {""}
        assert any("acceleration" in r for r in reasons)


def test_clinician_can_choose_the_cycles():
    walk = simulate_walk(duration_s=30, seed=8, noise_deg=0.1)
    result = analyze(walk.recording())
    n = result.sides["left"].cycles.reason.size
    keep = np.ones(n, bool)
    keep[:3] = False
    chosen = reanalyse_with_choice(result, "left", keep)
    assert chosen.sides["left"].cycles.n_accepted == result.sides["left"].cycles.n_accepted - 3
    assert (
        chosen.sides["left"].curves["left_hip_flexion"].shape[0]
        == chosen.sides["left"].cycles.n_accepted
    )
    assert "excluded by the clinician" in set(chosen.sides["left"].cycles.reason)


def test_standing_only_gives_no_events():
    walk = simulate_walk(duration_s=20, standing_s=19.9, seed=1, noise_deg=0.3)
    result = analyze(walk.recording())
    for r in result.sides.values():
        assert r.events.heel_strike_s.size == 0 and r.cycles.n_accepted == 0
    assert result.summary().sides["right"].cadence.mean is None


def test_detector_settings_are_in_init_and_input_is_not_mutated():
    walk = simulate_walk(duration_s=20, seed=1)
    from gaitdash.core.events import foot_sagittal_velocity_dps
    from gaitdash.core.rotations import from_wxyz

    omega = np.degrees(from_wxyz(walk.quaternions["right_foot"]).magnitude())  # any signal
    before = omega.copy()
    GaitEventDetector(cutoff_hz=5).detect(omega, walk.time_s)
    np.testing.assert_array_equal(omega, before)
    assert callable(foot_sagittal_velocity_dps)


def test_symmetry_index():
    assert symmetry_index_percent(1.1, 1.0) == pytest.approx(100 * 0.1 / 1.05)
    assert symmetry_index_percent(1.0, 1.0) == 0.0
    assert np.isnan(symmetry_index_percent(0.0, 0.0))
    walk = simulate_walk(duration_s=60, seed=2, preset="stiff_knee")
    sym = analyze(walk.recording()).summary().symmetry_index_percent
    assert abs(sym["stride_time_s"]) < 1.0  # one body, one stride time
    assert sym["stance_percent"] > 2.0  # the stiff right leg stays longer on the ground


@pytest.mark.parametrize("rate", [50.0, 100.0, 400.0])
def test_zero_phase_filter_agrees_with_scipy_filtfilt(rate):
    from scipy.signal import butter, sosfiltfilt

    rng = np.random.default_rng(1)
    t = np.arange(0, 20, 1 / rate)
    x = (
        300 * np.sin(2 * np.pi * 0.9 * t)
        + 80 * np.sin(2 * np.pi * 3.1 * t)
        + 40 * rng.normal(size=t.size)
    )
    ours = GaitEventDetector(cutoff_hz=8).filtered(x, rate)
    ref = sosfiltfilt(butter(2, 8 / (rate / 2), output="sos"), x)
    mid = slice(int(rate), -int(rate))  # edges are padded differently
    assert np.sqrt(np.mean((ours[mid] - ref[mid]) ** 2)) < 0.02 * np.std(ref)
