"""Gait Variable Score and Gait Profile Score (Baker et al. 2009) against hand computations."""

import math

import numpy as np
import pytest
from gaitdash.core import gait_profile as gps


def test_gvs_is_the_rms_of_the_difference_over_the_points():
    # (1, 2, 3) - (0, 0, 0): sqrt((1 + 4 + 9) / 3)
    assert gps.gvs([1.0, 2.0, 3.0], [0.0, 0.0, 0.0]) == pytest.approx(math.sqrt(14 / 3))
    # a constant offset of 2 deg is a GVS of 2; the sign does not matter
    assert gps.gvs([5.0, 6.0], [7.0, 8.0]) == pytest.approx(2.0)
    # NaN points are left out
    assert gps.gvs([1.0, np.nan, 3.0], [0.0, 0.0, 0.0]) == pytest.approx(math.sqrt(5))
    assert math.isnan(gps.gvs([np.nan], [0.0]))


def test_gps_is_the_rms_of_the_gvs_not_their_mean():
    # GVS 1 and 7: RMS sqrt((1 + 49) / 2) = 5, arithmetic mean 4
    assert gps.gps([1.0, 7.0]) == pytest.approx(5.0)
    assert gps.gps([1.0, 7.0]) != pytest.approx(np.mean([1.0, 7.0]))
    assert gps.gps([3.0, np.nan, 4.0]) == pytest.approx(math.sqrt(12.5))


def test_profile_per_side_and_overall():
    z = np.zeros(4)
    ref = {"hip_flexion": z, "knee_flexion": z, "knee_abduction": z}
    patient = {
        "right": {"hip_flexion": z + 3, "knee_flexion": z + 4, "knee_abduction": z + 50},
        "left": {"hip_flexion": z - 1, "knee_flexion": z + 7},
    }
    res = gps.profile(patient, ref)
    # knee abduction is not one of Baker's variables; ankle/hip others absent in the reference
    assert res["variables"] == ["hip_flexion", "knee_flexion"]
    assert res["gvs"]["right"] == pytest.approx({"hip_flexion": 3.0, "knee_flexion": 4.0})
    assert res["gps"]["right"] == pytest.approx(math.sqrt(12.5))
    assert res["gps"]["left"] == pytest.approx(5.0)
    # overall: RMS over both sides' four GVS, sqrt((9 + 16 + 1 + 49) / 4)
    assert res["overall"] == pytest.approx(math.sqrt(75 / 4))


def test_leave_one_out_scores_each_subject_against_the_others():
    curves = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]])
    # subject 0 against mean(1, 2) = 1.5; subject 1 against 1; subject 2 against 0.5
    assert gps.loo_gvs(curves) == pytest.approx([1.5, 0.0, 1.5])
    with pytest.raises(ValueError):
        gps.loo_gvs(curves[:1])
    s = gps.summary_stats([1.0, 2.0, 3.0, np.nan])
    assert (s["mean"], s["sd"], s["median"], s["n"]) == pytest.approx((2.0, 1.0, 2.0, 3))
