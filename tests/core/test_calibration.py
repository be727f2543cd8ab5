"""Calibration: the corrected Eq. 3, Table 1 frames, Eq. 7, and the quality verdict."""

import numpy as np
import pytest
from gaitdash.core.calibration import (
    CalibrationSettings,
    body_frames_at_rest,
    calibrate,
    pelvis_gravity_correction,
)
from gaitdash.core.errors import CalibrationError
from gaitdash.core.rotations import from_wxyz
from gaitdash.lab.simulate import simulate_walk
from scipy.spatial.transform import Rotation


def _imus(walk):
    return {s: from_wxyz(q) for s, q in walk.quaternions.items()}


def test_corrected_eq3_matches_the_geometry_and_the_printed_one_does_not():
    rng = np.random.default_rng(0)
    q = Rotation.random(200, rng=rng)
    w, x, y, z = q.as_quat(scalar_first=True).T
    x_axis_z = q.apply([1.0, 0.0, 0.0])[:, 2]
    np.testing.assert_allclose(2 * (x * z - w * y), x_axis_z, atol=1e-12)  # method.md
    assert np.abs(2 * (x * z + w * y) - x_axis_z).max() > 0.5  # the paper's typo


@pytest.mark.parametrize("seed", range(5))
def test_gravity_correction_makes_pelvis_x_vertical_without_turning_heading(seed):
    rng = np.random.default_rng(seed)
    heading = Rotation.from_euler("z", rng.uniform(-180, 180), degrees=True)
    upright = heading * Rotation.from_matrix(np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]]).T)
    axis = np.array([0, *rng.normal(size=2)])
    tilted = upright * Rotation.from_rotvec(np.radians(30) * axis / np.linalg.norm(axis))
    qc, theta = pelvis_gravity_correction(tilted)
    assert theta == pytest.approx(30, abs=1e-9)
    pv0 = qc * tilted
    np.testing.assert_allclose(pv0.apply([1, 0, 0]), [0, 0, 1], atol=1e-12)
    # a tilt-only mounting is fully absorbed: PV0 equals the upright pelvis frame
    assert (pv0.inv() * upright).magnitude() < 1e-9


def test_identity_correction_when_already_vertical():
    upright = Rotation.from_matrix(np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]]).T)
    qc, theta = pelvis_gravity_correction(upright)
    assert theta == pytest.approx(0, abs=1e-6)
    assert qc.magnitude() < 1e-6


def test_table1_frames_point_where_method_md_says():
    upright = Rotation.from_matrix(np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]]).T)
    f = body_frames_at_rest(upright, ["pelvis", "right_thigh", "left_shank", "right_foot"])
    E, N, U = np.eye(3)
    np.testing.assert_allclose(
        f["right_thigh"].as_matrix(), np.column_stack([U, -N, E]), atol=1e-12
    )
    np.testing.assert_allclose(f["left_shank"].as_matrix(), np.column_stack([U, -N, E]), atol=1e-12)
    np.testing.assert_allclose(f["right_foot"].as_matrix(), np.column_stack([E, N, U]), atol=1e-12)


def test_offsets_recover_the_simulated_mountings():
    walk = simulate_walk(duration_s=8, noise_deg=0.0, seed=4)
    cal = calibrate(walk.time_s, _imus(walk), (0, 5))
    for s, m in walk.mountings.items():
        assert (cal.offsets[s].inv() * m).magnitude() < 1e-9, s
        assert cal.spread_deg[s] < 1e-6


def test_spread_is_reported_per_sensor_in_degrees():
    walk = simulate_walk(duration_s=8, noise_deg=0.5, seed=4)
    cal = calibrate(walk.time_s, _imus(walk), (0, 5))
    assert set(cal.spread_deg) == set(walk.quaternions)
    # coloured noise of 0.5 deg RMS per axis gives about sqrt(3) * 0.5 deg RMS distance
    for v in cal.spread_deg.values():
        assert 0.4 < v < 1.3


def test_moving_subject_is_rejected_naming_the_sensor_and_amount():
    walk = simulate_walk(duration_s=10, noise_deg=0.0, seed=1, standing_s=2.0)
    with pytest.raises(CalibrationError) as err:
        calibrate(walk.time_s, _imus(walk), (0, 5))  # the window includes walking
    msg = str(err.value)
    assert "moved" in msg and "°" in msg
    worst = max(err.value.spread_deg, key=err.value.spread_deg.get)
    assert worst in msg
    assert err.value.spread_deg[worst] > 2.0


def test_threshold_is_a_setting():
    walk = simulate_walk(duration_s=8, noise_deg=1.0, seed=1)
    calibrate(walk.time_s, _imus(walk), (0, 5))
    with pytest.raises(CalibrationError, match="moved"):
        calibrate(walk.time_s, _imus(walk), (0, 5), CalibrationSettings(max_spread_deg=0.5))


def test_pelvis_more_than_45_degrees_from_vertical_is_rejected():
    walk = simulate_walk(duration_s=8, noise_deg=0.0, seed=1, mountings="paper")
    imus = _imus(walk)
    imus["pelvis"] = imus["pelvis"] * Rotation.from_euler("y", 60, degrees=True)
    with pytest.raises(CalibrationError, match=r"pelvis sensor's x axis is 60° from vertical"):
        calibrate(walk.time_s, imus, (0, 5))


@pytest.mark.parametrize("window,match", [((0, 0.5), "too short"), ((20, 30), "too short")])
def test_short_or_empty_window_is_rejected(window, match):
    walk = simulate_walk(duration_s=8, noise_deg=0.0, seed=1)
    with pytest.raises(CalibrationError, match=match):
        calibrate(walk.time_s, _imus(walk), window)


def test_gap_in_the_window_is_rejected():
    walk = simulate_walk(duration_s=8, noise_deg=0.0, seed=1)
    keep = (walk.time_s < 2.0) | (walk.time_s > 3.0)
    imus = {s: r[keep] for s, r in _imus(walk).items()}
    with pytest.raises(CalibrationError, match=r"gap of 1\.0"):
        calibrate(walk.time_s[keep], imus, (0, 5))


def test_missing_samples_of_one_sensor_are_rejected_by_name():
    walk = simulate_walk(duration_s=8, noise_deg=0.0, seed=1)
    q = walk.quaternions["left_shank"].copy()
    q[100:120] = np.nan
    imus = _imus(walk)
    imus["left_shank"] = q  # a dropped-out sensor after alignment: NaN samples
    with pytest.raises(CalibrationError, match="left_shank has missing samples"):
        calibrate(walk.time_s, imus, (0, 5))


def test_pelvis_is_required():
    walk = simulate_walk(duration_s=8, noise_deg=0.0, seed=1)
    imus = _imus(walk)
    del imus["pelvis"]
    with pytest.raises(CalibrationError, match="pelvis"):
        calibrate(walk.time_s, imus, (0, 5))
