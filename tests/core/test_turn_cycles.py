"""Turns in the analysis: simulated turning walks, cycle rejection and the clinician's choice,
the summary, ``turns.csv``, and the measured foot gyro in ``analyze``."""

import csv

import numpy as np
import pytest
from gaitdash.core.analysis import analyze, reanalyse_with_choice
from gaitdash.core.cycles import CLINICIAN_REASON, TURN_REASON
from gaitdash.core.recording import Recording
from gaitdash.core.rotations import body_angular_velocity
from gaitdash.core.summary import AnalysisSummary
from gaitdash.formats.results import write_analysis
from gaitdash.lab.simulate import heading_profile_deg, simulate_walk

TURN = (20.0, 180.0, 2.5)


@pytest.fixture(scope="module")
def turning():
    walk = simulate_walk(duration_s=40, seed=3, noise_deg=0.2, turns=(TURN,))
    return walk, analyze(walk.recording())


def test_the_simulator_turns_only_when_asked():
    t = np.arange(0, 30, 0.01)
    assert np.all(heading_profile_deg(t, 10.0, ()) == 10.0)
    h = heading_profile_deg(t, 0.0, (TURN, (25.0, -90.0, 1.0)))
    assert h[t < 20].max() == 0 and h[(t > 22.5) & (t < 25)].min() == pytest.approx(180)
    assert h[-1] == pytest.approx(90)
    straight = simulate_walk(duration_s=20, seed=3)
    again = simulate_walk(duration_s=20, seed=3, turns=())
    for s in straight.quaternions:
        np.testing.assert_array_equal(straight.quaternions[s], again.quaternions[s])


def test_a_simulated_turn_is_found_and_its_cycles_rejected(turning):
    _, result = turning
    (turn,) = result.turns
    assert turn.angle_deg == pytest.approx(180, abs=15)
    assert abs(turn.start_s - TURN[0]) < 0.5 and abs(turn.end_s - (TURN[0] + TURN[2])) < 0.5
    for r in result.sides.values():
        c = r.cycles
        in_turn = (c.start_s < turn.end_s) & (c.end_s > turn.start_s)
        assert in_turn.sum() >= 2
        assert set(c.reason[in_turn]) == {TURN_REASON}
        assert set(c.reason[~in_turn]) == {""}
    # a straight walk has no turn
    straight = analyze(simulate_walk(duration_s=40, seed=3, noise_deg=0.2).recording())
    assert straight.turns == ()
    assert all(r.cycles.n_rejected == 0 for r in straight.sides.values())


def test_the_clinician_can_take_turn_cycles_back_in_but_not_physiological_ones(turning):
    _, result = turning
    c = result.sides["right"].cycles
    turn_idx = np.flatnonzero(c.reason == TURN_REASON)
    assert c.choosable[turn_idx].all()
    keep = np.ones(c.reason.size, bool)
    chosen = reanalyse_with_choice(result, "right", keep)
    assert chosen.sides["right"].cycles.n_accepted == c.reason.size
    assert chosen.sides["right"].curves["right_knee_flexion"].shape[0] == c.reason.size
    assert chosen.sides["left"].cycles.n_accepted == result.sides["left"].cycles.n_accepted
    assert chosen.turns == result.turns
    # a false flag keeps a turn cycle out as a turn, and leaves an accepted one out
    keep[turn_idx[0]] = False
    keep[0] = False
    chosen = reanalyse_with_choice(result, "right", keep)
    assert chosen.sides["right"].cycles.reason[turn_idx[0]] == TURN_REASON
    assert chosen.sides["right"].cycles.reason[0] == CLINICIAN_REASON
    # physiological rejections stay whatever the flag
    from dataclasses import replace

    bad = c.reason.astype(object)
    bad[1] = "stride time 3.00 s outside 0.6-2.5 s"
    forced = replace(c, reason=bad).with_choice(np.ones(bad.size, bool))
    assert forced.reason[1] == bad[1]
    assert not replace(c, reason=bad).choosable[1]


def test_turns_in_the_summary_and_old_summaries_load(turning):
    _, result = turning
    d = result.summary().to_dict()
    (turn,) = d["turns"]
    assert set(turn) == {"start_s", "end_s", "angle_deg"}
    back = AnalysisSummary.from_dict(d)
    assert back.turns == result.summary().turns and back.to_dict() == d
    old = dict(d)
    del old["turns"]
    assert AnalysisSummary.from_dict(old).turns == ()


def test_analyze_writes_turns_csv(turning, tmp_path):
    _, result = turning
    files = write_analysis(result, tmp_path)
    rows = list(csv.DictReader(open(files["turns"], newline="")))
    assert len(rows) == 1 and list(rows[0]) == ["start_s", "end_s", "angle_deg"]
    assert float(rows[0]["angle_deg"]) == pytest.approx(result.turns[0].angle_deg, abs=0.01)


def test_turns_from_the_feet_without_a_pelvis_gyro_and_with_one(turning):
    walk, result = turning
    rec = walk.recording()
    t = rec.time_s
    gyro = {"pelvis": body_angular_velocity(rec.quaternions["pelvis"], t)}
    with_gyro = analyze(Recording(t, rec.quaternions, gyro=gyro))
    assert len(with_gyro.turns) == 1
    assert with_gyro.turns[0].angle_deg == pytest.approx(result.turns[0].angle_deg, abs=3)
    from gaitdash.core.turns import recording_turns

    feet = {k: v for k, v in rec.quaternions.items() if k.endswith("_foot")}
    (turn,) = recording_turns(Recording(t, feet))
    assert turn.angle_deg == pytest.approx(180, abs=20)
    assert abs(turn.start_s - result.turns[0].start_s) < 0.5


def test_analyze_uses_the_measured_foot_gyro():
    walk = simulate_walk(duration_s=30, seed=5, noise_deg=0.2)
    rec = Recording(walk.time_s, walk.quaternions)  # orientation only (no gyro columns)
    t = rec.time_s
    base = analyze(rec)
    feet = ("right_foot", "left_foot")
    gyro = {s: body_angular_velocity(rec.quaternions[s], t) for s in feet}
    same = analyze(Recording(t, rec.quaternions, gyro=gyro))
    for side in ("right", "left"):
        a, b = base.sides[side].events, same.sides[side].events
        assert a.heel_strike_s.size == b.heel_strike_s.size
        np.testing.assert_allclose(a.heel_strike_s, b.heel_strike_s, atol=0.015)
    # a gyro 40 ms late: the events come from it, not from the orientation
    lag = 4  # samples at 100 Hz
    late = {s: np.concatenate([np.repeat(g[:1], lag, axis=0), g[:-lag]]) for s, g in gyro.items()}
    shifted = analyze(Recording(t, rec.quaternions, gyro=late))
    for side in ("right", "left"):
        a, b = base.sides[side].events, shifted.sides[side].events
        assert a.heel_strike_s.size == b.heel_strike_s.size
        assert np.median(b.heel_strike_s - a.heel_strike_s) == pytest.approx(0.04, abs=0.006)
    # a gyro of some other frame or sensor (here: constant) is not used
    still = analyze(Recording(t, rec.quaternions, gyro={s: np.zeros((t.size, 3)) for s in feet}))
    for side in ("right", "left"):
        np.testing.assert_array_equal(
            still.sides[side].events.heel_strike_s, base.sides[side].events.heel_strike_s
        )
    noise = np.random.default_rng(0).normal(size=(t.size, 3))
    other = analyze(Recording(t, rec.quaternions, gyro={s: noise for s in feet}))
    for side in ("right", "left"):
        np.testing.assert_array_equal(
            other.sides[side].events.heel_strike_s, base.sides[side].events.heel_strike_s
        )
