"""The swap signatures on real signals without a full sensor set (so :func:`detect_swaps`
cannot run on them): the skinematics Xsens thigh + shank walk (gyro only, no pelvis) and
the gaitmap foot-worn gyroscopes. What can be checked is mount-free (gyro magnitudes and the
principal axis):

* ``amplitude``: the sagittal angular velocity has a larger range on the shank than on the
  thigh, by more than the detector's margin (it would call the files exchanged a swap);
* ``still``: a foot's 10th/95th-percentile angular-speed ratio is below the thigh's and the
  shank's (by more than the margin), though from another subject: the foot stops in stance.
"""

import numpy as np
import pytest
from gaitdash.core.swaps import SwapSettings, _lowpass_cols


def _sagittal_range(x: np.ndarray, sampling_rate_hz: float) -> float:
    w = np.degrees(x[:, 4:7])
    w = _lowpass_cols(w - w.mean(axis=0), sampling_rate_hz, SwapSettings().lowpass_hz)
    axis = np.linalg.svd(w, full_matrices=False)[2][0]  # the principal (sagittal) axis
    sag = w @ axis  # the whole file: ~20 strides after a short stand
    return float(np.percentile(sag, 98) - np.percentile(sag, 2))


def _still_ratio(gyro_dps: np.ndarray, sampling_rate_hz: float) -> float:
    """10th/95th percentile of the angular speed while the segment moves (as the detector)."""
    w = _lowpass_cols(gyro_dps, sampling_rate_hz, SwapSettings().lowpass_hz)
    speed = np.linalg.norm(w, axis=1)
    level = _lowpass_cols(speed[:, None], sampling_rate_hz, 0.5)[:, 0]
    walking = speed[level > SwapSettings().walking_dps]
    return float(np.percentile(walking, 10) / np.percentile(walking, 95))


def test_skinematics_shank_swings_wider_than_thigh(shared_data):
    folder = shared_data / "skinematics_xsens_walking_thigh_shank"
    if not folder.is_dir():
        pytest.skip("skinematics_xsens_walking_thigh_shank is not in ../shared/data")
    thigh = np.loadtxt(folder / "walking_xsens_upperLeg.txt", comments="//", skiprows=5)
    shank = np.loadtxt(folder / "walking_xsens_lowerLeg.txt", comments="//", skiprows=5)
    r = np.log(_sagittal_range(thigh, 120.0) / _sagittal_range(shank, 120.0))
    assert r + SwapSettings().amplitude_margin < 0, r


def test_real_feet_are_stiller_than_real_thigh_and_shank(shared_data):
    sk = shared_data / "skinematics_xsens_walking_thigh_shank"
    gm = shared_data / "gaitmap_example" / "imu_sample.csv"
    if not sk.is_dir() or not gm.is_file():
        pytest.skip("skinematics or gaitmap data not in ../shared/data")
    legs = [
        _still_ratio(np.degrees(np.loadtxt(sk / f, comments="//", skiprows=5)[:, 4:7]), 120.0)
        for f in ("walking_xsens_upperLeg.txt", "walking_xsens_lowerLeg.txt")
    ]
    x = np.loadtxt(gm, delimiter=",", skiprows=2)[:, 1:]
    feet = [_still_ratio(x[:, [6 + k, 8 + k, 10 + k]], 204.8) for k in (0, 1)]  # deg/s
    margin = SwapSettings().still_margin
    assert max(np.log(f / min(legs)) + margin for f in feet) < 0, (feet, legs)
