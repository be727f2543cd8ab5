"""The live estimate of the last strides against the synthetic foot's truth."""

from __future__ import annotations

import numpy as np
import pytest
from gaitdash.core.footpath import synthetic_foot, synthetic_walk_events
from gaitdash.core.recent_strides import last_strides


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
