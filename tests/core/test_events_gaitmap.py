"""Foot events without a calibration: the estimated sagittal axis, against motion capture.

Real data (skipped when ``../shared/data`` is absent): the gaitmap example's foot-worn
gyroscopes with optical-motion-capture heel strikes and toe offs, in the pre-rotated and in
the original sensor frames (``bench/validate_events.py`` does the scoring and prints the
figures), and the scikit-kinematics Xsens shank recording as a smoke test. Simulated data:
the orientation-derived path in arbitrary sensor frames against the simulator's truth.
"""

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest
from gaitdash.core.analysis import analyze
from gaitdash.core.cycles import segment_cycles
from gaitdash.core.errors import AnalysisError
from gaitdash.core.events import GaitEventDetector
from gaitdash.core.foot import (
    detect_foot_events,
    estimate_sagittal_axis,
    recording_foot_events,
    sagittal_angular_velocity_dps,
)
from gaitdash.core.recording import Recording
from gaitdash.core.rotations import body_angular_velocity, from_wxyz
from gaitdash.lab.simulate import simulate_walk
from scipy.spatial.transform import Rotation

ROOT = Path(__file__).resolve().parents[2]


def _bench():
    """bench/validate_events.py: the one implementation of the gaitmap scoring."""
    module = sys.modules.get("validate_events")
    if module is None:
        spec = importlib.util.spec_from_file_location(
            "validate_events", ROOT / "bench" / "validate_events.py"
        )
        module = sys.modules["validate_events"] = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def gaitmap(shared_data):
    data = shared_data / "gaitmap_example"
    if not (data / "stride_events_sample.csv").is_file():
        pytest.skip("gaitmap_example is not in ../shared/data")
    bench = _bench()
    return bench, data, bench.validate(data)


@pytest.mark.parametrize("name", ["imu_sample.csv", "imu_sample_not_rotated.csv"])
@pytest.mark.parametrize("side", ["left", "right"])
def test_gaitmap_events_match_motion_capture(gaitmap, name, side):
    _, _, results = gaitmap
    r = results[(name, side)]
    assert r.n_strides_found >= 0.95 * r.n_strides, (r.n_strides_found, r.n_strides)
    for kind, s, limit_ms in (("HS", r.heel_strike, 20), ("TO", r.toe_off, 30)):
        assert s.n_false == 0, (kind, s.unmatched)
        assert s.n_matched >= 0.95 * s.n_reference, (kind, s.n_matched, s.n_reference)
        assert s.median_abs_ms <= limit_ms, (kind, s.median_abs_ms)
        assert s.p95_abs_ms <= 2 * limit_ms, (kind, s.p95_abs_ms)
        # detections the reference lacks: only in its one irregular (turning) stride
        assert s.n_irregular <= (1 if side == "left" else 0), (kind, s.unmatched)
    assert r.dominance > 0.7 and r.skewness < -0.3  # a clear axis and a clear sign


def test_gaitmap_sensor_frame_does_not_matter(gaitmap):
    """The same data in two sensor frames gives the same sagittal signal and events."""
    bench, data, _ = gaitmap
    t, rotated = bench.load_imu(data / "imu_sample.csv")
    _, original = bench.load_imu(data / "imu_sample_not_rotated.csv")
    for side in ("left", "right"):
        a = detect_foot_events(t, gyro_rad_s=rotated[side])
        b = detect_foot_events(t, gyro_rad_s=original[side])
        np.testing.assert_allclose(a.omega_dps, b.omega_dps, atol=1e-6)
        np.testing.assert_array_equal(a.events.heel_strike_idx, b.events.heel_strike_idx)
        np.testing.assert_array_equal(a.events.toe_off_idx, b.events.toe_off_idx)
        # in the pre-rotated frame (both feet aligned) toes-up rotation is about the sensor's
        # -y axis; the estimate is the foot's functional axis, within 30 degrees of it
        assert -a.axis[1] > np.cos(np.radians(30))


def test_gaitmap_sign_of_a_flipped_sensor(gaitmap):
    """Mounting the sensor upside down flips every axis: the estimate follows."""
    bench, data, _ = gaitmap
    t, gyro = bench.load_imu(data / "imu_sample.csv")
    upside_down = Rotation.from_euler("x", 180, degrees=True).apply(gyro["left"])
    a = detect_foot_events(t, gyro_rad_s=gyro["left"])
    b = detect_foot_events(t, gyro_rad_s=upside_down)
    np.testing.assert_allclose(a.omega_dps, b.omega_dps, atol=1e-6)


def test_shank_gyro_smoke(shared_data):
    """Xsens shank gyroscope, ~20 strides, no reference: regular strides come out.

    The detector is the foot's, used as is (the axis estimated, no shank special case).
    """
    path = shared_data / "skinematics_xsens_walking_thigh_shank" / "walking_xsens_lowerLeg.txt"
    if not path.is_file():
        pytest.skip("skinematics_xsens_walking_thigh_shank is not in ../shared/data")
    x = np.loadtxt(path, comments="//", skiprows=5)  # 4 comment lines and the header
    t = (x[:, 0] - x[0, 0]) / 120.0
    fe = detect_foot_events(t, gyro_rad_s=x[:, 4:7])  # Gyr_X..Z, rad/s
    assert abs(fe.axis[2]) > np.cos(np.radians(30))  # the README: Gyr_Z is sagittal
    cycles = segment_cycles("right", t, fe.events.heel_strike_idx, fe.events.toe_off_idx)
    assert 15 <= cycles.n_accepted <= 25
    stride = cycles.end_s[cycles.accepted] - cycles.start_s[cycles.accepted]
    assert 1.1 < np.median(stride) < 1.4  # swing peaks every ~1.25 s
    assert np.mean(np.abs(stride / np.median(stride) - 1) < 0.15) >= 0.9


# --- the axis estimate and the orientation path, on simulated walks ---------------------------


def _foot_gyro(walk, side):
    return body_angular_velocity(from_wxyz(walk.quaternions[f"{side}_foot"]), walk.time_s)


@pytest.mark.parametrize("preset", ["normal", "stiff_knee", "crouch"])
def test_uncalibrated_foot_events_equal_the_calibrated_ones(preset):
    """Random mountings, no calibration: the estimated axis finds the calibrated events."""
    walk = simulate_walk(duration_s=40, sampling_rate_hz=100, preset=preset, seed=5, noise_deg=0.3)
    calibrated = analyze(walk.recording(imu=False))
    feet = recording_foot_events(walk.recording(imu=False))
    assert set(feet) == {"right", "left"}
    for side, fe in feet.items():
        assert fe.source == "orientation" and fe.estimated
        ref = calibrated.sides[side].events
        for ours, theirs in (
            (fe.events.heel_strike_s, ref.heel_strike_s),
            (fe.events.toe_off_s, ref.toe_off_s),
        ):
            assert ours.size == theirs.size
            assert np.max(np.abs(ours - theirs)) <= 0.021  # a couple of samples at most


def test_axis_estimate_is_invariant_to_the_mounting():
    walk = simulate_walk(duration_s=30, sampling_rate_hz=100, seed=2, noise_deg=0.2)
    t = walk.time_s
    g = _foot_gyro(walk, "right")
    omega, axis = sagittal_angular_velocity_dps(g, t)
    for seed in range(5):
        r = Rotation.random(random_state=seed)
        omega_r, axis_r = sagittal_angular_velocity_dps(r.apply(g), t)
        np.testing.assert_allclose(omega_r, omega, atol=1e-6)
        np.testing.assert_allclose(axis_r, r.apply(axis), atol=1e-9)
    est = estimate_sagittal_axis(g, t)
    assert est.dominance > 0.8 and est.skewness < -0.3
    # the given axis is used as is (normalised)
    omega2, axis2 = sagittal_angular_velocity_dps(g, t, axis=3 * axis)
    np.testing.assert_allclose(axis2, axis)
    np.testing.assert_allclose(omega2, omega)


def test_gyro_and_orientation_paths_agree():
    walk = simulate_walk(duration_s=30, sampling_rate_hz=200, seed=4, noise_deg=0.0)
    t = walk.time_s
    q = walk.quaternions["left_foot"]
    from_q = detect_foot_events(t, orientation=q)
    from_g = detect_foot_events(t, gyro_rad_s=_foot_gyro(walk, "left"))
    assert from_g.source == "gyro" and from_q.source == "orientation"
    np.testing.assert_array_equal(from_q.events.heel_strike_idx, from_g.events.heel_strike_idx)
    # the gyroscope wins when both are given
    both = detect_foot_events(t, gyro_rad_s=_foot_gyro(walk, "left"), orientation=q)
    assert both.source == "gyro"


def test_feet_only_recording_and_bad_input():
    walk = simulate_walk(duration_s=20, sampling_rate_hz=100, seed=1, noise_deg=0.1)
    t = walk.time_s
    rec = Recording(
        t,
        {"left_foot": walk.quaternions["left_foot"]},
        gyro={"right_foot": _foot_gyro(walk, "right")},
    )
    feet = recording_foot_events(rec)
    assert feet["right"].source == "gyro" and feet["left"].source == "orientation"
    assert feet["right"].events.heel_strike_s.size >= 10
    with pytest.raises(AnalysisError, match="no gyroscope"):
        recording_foot_events(rec, source="gyro")
    with pytest.raises(AnalysisError, match="no foot sensor"):
        recording_foot_events(Recording(t, {"pelvis": walk.quaternions["pelvis"]}))
    with pytest.raises(AnalysisError, match="gyroscope or an orientation"):
        detect_foot_events(t)
    with pytest.raises(AnalysisError, match="non-zero"):
        sagittal_angular_velocity_dps(np.zeros((t.size, 3)), t, axis=[0, 0, 0])
    with pytest.raises(AnalysisError):
        estimate_sagittal_axis(np.zeros((t.size, 2)), t)


def test_standing_gives_no_events_whatever_the_axis():
    rng = np.random.default_rng(0)
    t = np.arange(0, 20, 0.01)
    fe = detect_foot_events(t, gyro_rad_s=np.radians(rng.normal(0, 2, (t.size, 3))))
    assert fe.events.heel_strike_s.size == 0 and fe.events.toe_off_s.size == 0


def test_detector_edge_settings_are_checked():
    with pytest.raises(ValueError):
        GaitEventDetector(to_rise=1.0)
    with pytest.raises(ValueError):
        GaitEventDetector(hs_fall=-0.1)
