"""The live estimate of the last strides against the synthetic foot's truth."""

from __future__ import annotations

import numpy as np
import pytest
from gaitdash.core.recent_strides import last_strides
from gaitdash.lab.footpath import synthetic_foot, synthetic_walk_events


@pytest.mark.parametrize("length_m, stride_s", [(1.3, 1.1), (0.9, 1.3)])
def test_last_strides_match_the_synthetic_walk(length_m, stride_s):
    t, hs, to = synthetic_walk_events(12.0, 100.0, stride_time_s=stride_s)
    foot = synthetic_foot(
        t, hs, to, stride_length_m=length_m, gyro_noise_rad_s=0.005, acc_noise_m_s2=0.02
    )
    window = t >= t[-1] - 8.0  # the live window: the last 8 s only
    got = last_strides(t[window], foot.gyro_rad_s[window], foot.acc_m_s2[window], n_last=3)
    assert got.n == 3
    assert got.stride_length_m == pytest.approx(length_m, abs=0.03)
    assert got.speed_m_s == pytest.approx(length_m / stride_s, abs=0.04)
    assert got.stride_time_s == pytest.approx(stride_s, abs=0.03)


def test_standing_and_missing_samples_give_no_strides():
    t = np.arange(0, 6, 0.01)
    still_g = np.zeros((t.size, 3))
    still_a = np.tile([0.0, 0.0, 9.81], (t.size, 1))
    assert last_strides(t, still_g, still_a).n == 0
    assert last_strides(t, np.full((t.size, 3), np.nan), still_a).n == 0
    assert last_strides(t, still_g, still_a).to_dict()["speed_m_s"] is None


@pytest.mark.parametrize("speed_m_s", [0.8, 1.2])
def test_the_first_live_values_after_standing_are_the_strides_walked(speed_m_s):
    """From standing to walking (forward-kinematic simulator, every step in its truth): each
    live value every 2 s from the start of walking agrees with the true speed of the strides
    it covers; the stride leaving the stance stood in is not one (its time holds the time
    stood), nor is a twitch of the standing foot."""
    from gaitdash.lab.simulate import SimulationSettings, simulate_walk

    cfg = SimulationSettings(
        duration_s=20.0,
        standing_s=5.0,
        walking_speed_m_s=speed_m_s,
        truth_min_amplitude=0.2,
        noise_deg=0.0,
        seed=1,
    )
    walk = simulate_walk(cfg)
    t = walk.time_s
    truth = walk.strides["right"]
    hs = walk.events["right"]["heel_strike"]
    given = 0
    for k in range(1, 7):
        end_s = cfg.standing_s + 2.0 * k
        w = (t >= end_s - 8.0) & (t <= end_s)
        got = last_strides(t[w], walk.gyro["right_foot"][w], walk.acc["right_foot"][w], 3)
        if got.n == 0:
            continue
        given += 1
        # the true strides that ended (next heel strike) before the live one's last stance
        done = np.flatnonzero(hs[1:] <= got.end_s + 0.3)[-got.n :]
        want = np.sum(truth["stride_length_m"][done]) / np.sum(np.diff(hs)[done])
        assert got.speed_m_s == pytest.approx(want, rel=0.1), (end_s, got, want)
    assert given >= 5
