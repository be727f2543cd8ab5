"""The gait simulator: rates, truth, mountings, sign flips, presets, reproducibility."""

import numpy as np
import pytest
from gaitdash.core.errors import AnalysisError
from gaitdash.core.segments import SENSORS
from gaitdash.core.simulate import PRESETS, gait_pattern, paper_mountings, simulate_walk
from scipy.spatial.transform import Rotation


@pytest.mark.parametrize("rate", [50, 100, 400])
def test_rate_duration_and_sensors(rate):
    w = simulate_walk(duration_s=12, sample_rate_hz=rate, seed=1)
    assert w.time_s.size == 12 * rate
    assert np.allclose(np.diff(w.time_s), 1 / rate)
    assert set(w.quaternions) == set(SENSORS)
    for q in w.quaternions.values():
        assert q.shape == (w.time_s.size, 4)
        np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1, atol=1e-12)


def test_standing_phase_is_still_and_all_angles_zero():
    w = simulate_walk(duration_s=12, seed=1, standing_s=5, noise_deg=0)
    still = w.time_s < 5
    for col, v in w.angles.items():
        assert np.abs(v[still]).max() == 0.0, col
    assert w.walking[still].max() == 0 and w.walking[-1] == 1


def test_sign_flips_happen_but_do_not_change_orientation():
    a = simulate_walk(duration_s=10, seed=2, sign_flips=True)
    b = simulate_walk(duration_s=10, seed=2, sign_flips=False)
    qa, qb = a.quaternions["right_foot"], b.quaternions["right_foot"]
    flipped = np.all(np.isclose(qa, -qb), axis=1)
    assert 0.1 < flipped.mean() < 0.3
    np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", qa, qb)), 1, atol=1e-9)


def test_same_seed_same_walk_other_seed_other_walk():
    a = simulate_walk(duration_s=10, seed=5)
    b = simulate_walk(duration_s=10, seed=5)
    c = simulate_walk(duration_s=10, seed=6)
    np.testing.assert_array_equal(a.quaternions["pelvis"], b.quaternions["pelvis"])
    assert not np.allclose(a.quaternions["left_thigh"], c.quaternions["left_thigh"])


def test_pelvis_mounting_is_tilt_only_and_legs_arbitrary():
    w = simulate_walk(duration_s=6, seed=3)
    # tilt only: the rotation axis is perpendicular to the body's x (up) axis
    rv = w.mountings["pelvis"].as_rotvec()
    assert abs(rv[0]) < 1e-12 and np.linalg.norm(rv) > 0
    assert all(w.mountings[s].magnitude() > 0.05 for s in SENSORS if s != "pelvis")


def test_paper_mountings_match_section_4_1():
    m = paper_mountings()
    E, N, U = np.eye(3)
    # sensor axes in the world at the calibration pose = body frame (Table 1) x mounting
    from gaitdash.core.simulate import BODY_FROM_ANATOMICAL

    def sensor_axes(sensor, segment):
        return (BODY_FROM_ANATOMICAL[segment] * m[sensor]).as_matrix()

    p = sensor_axes("pelvis", "pelvis")
    np.testing.assert_allclose(p[:, 0], U, atol=1e-12)  # x cranial
    np.testing.assert_allclose(p[:, 2], -N, atol=1e-12)  # z posterior
    for side, lateral in (("right", E), ("left", -E)):
        for seg in ("thigh", "shank"):
            a = sensor_axes(f"{side}_{seg}", seg)
            np.testing.assert_allclose(a[:, 0], U, atol=1e-12)
            np.testing.assert_allclose(a[:, 2], lateral, atol=1e-12)
        f = sensor_axes(f"{side}_foot", "foot")
        np.testing.assert_allclose(f[:, 2], U, atol=1e-12)  # z cranial
        np.testing.assert_allclose(f[:, 0], -N, atol=1e-12)  # x posterior


def test_stride_time_and_variability_are_as_asked():
    w = simulate_walk(duration_s=200, seed=4, stride_time_s=1.2, stride_time_cv=0.04)
    strides = np.diff(w.events["right"]["heel_strike"])
    assert strides.mean() == pytest.approx(1.2, rel=0.02)
    assert strides.std() / strides.mean() == pytest.approx(0.04, rel=0.3)
    # left heel strikes halfway between right ones
    lh = w.events["left"]["heel_strike"]
    rh = w.events["right"]["heel_strike"]
    j = np.searchsorted(rh, lh) - 1
    ok = (j >= 0) & (j < rh.size - 1)
    frac = (lh[ok] - rh[j[ok]]) / (rh[j[ok] + 1] - rh[j[ok]])
    assert np.allclose(frac, 0.5, atol=0.05)


def test_typical_curves_are_in_normal_ranges():
    w = simulate_walk(duration_s=30, seed=1, preset="normal")
    walking = w.walking == 1
    knee = w.angles["right_knee_flexion"][walking]
    hip = w.angles["right_hip_flexion"][walking]
    ankle = w.angles["right_ankle_dorsiflexion"][walking]
    assert 55 < knee.max() < 65 and -2 < knee.min() < 8
    assert 35 < np.ptp(hip) < 50
    assert -25 < ankle.min() < -12 and 8 < ankle.max() < 16


def test_presets_exist_and_differ():
    assert {"normal", "stiff_knee", "crouch"} <= set(PRESETS)
    normal = gait_pattern("normal").curves["right"]["knee_flexion"].max()
    stiff = gait_pattern("stiff_knee")
    assert stiff.curves["right"]["knee_flexion"].max() < 0.6 * normal
    assert stiff.curves["left"]["knee_flexion"].max() == pytest.approx(normal)
    crouch = gait_pattern("crouch").curves["left"]["knee_flexion"]
    assert crouch.min() > 20
    with pytest.raises(AnalysisError, match="unknown gait preset"):
        gait_pattern("moonwalk")


def test_heading_drift_turns_sensors_about_vertical_only():
    a = simulate_walk(duration_s=60, seed=7, noise_deg=0, heading_drift_deg_per_min=3.0)
    b = simulate_walk(duration_s=60, seed=7, noise_deg=0, heading_drift_deg_per_min=0.0)
    ra = Rotation.from_quat(a.quaternions["right_shank"][-1], scalar_first=True)
    rb = Rotation.from_quat(b.quaternions["right_shank"][-1], scalar_first=True)
    d = (ra * rb.inv()).as_rotvec()
    assert 0 < np.degrees(np.linalg.norm(d)) <= 3.0 + 1e-9
    assert np.allclose(d[:2], 0, atol=1e-9)


def test_bad_settings_are_refused():
    with pytest.raises(AnalysisError, match="sample rate"):
        simulate_walk(sample_rate_hz=5)
    with pytest.raises(AnalysisError, match="mountings"):
        simulate_walk(duration_s=6, mountings="glued")


def test_live_stream_is_continuous_and_true_to_its_angles():
    from gaitdash.core.angles import joint_angles
    from gaitdash.core.calibration import calibrate
    from gaitdash.core.simulate import GaitStream

    g = GaitStream(sample_rate_hz=100, noise_deg=0.0, seed=4)
    chunks = []
    for i in range(120):
        g.walking = 40 <= i < 100  # stand 4 s, walk 6 s, stand 2 s
        chunks.append(g.next(10))
    t = np.concatenate([c[0] for c in chunks])
    q = {k: np.concatenate([c[1][k] for c in chunks]) for k in chunks[0][1]}
    truth = {k: np.concatenate([c[2][k] for c in chunks]) for k in chunks[0][2]}
    np.testing.assert_allclose(np.diff(t), 0.01)
    cal = calibrate(t, q, (0, 3.9))
    got = joint_angles(cal.body_orientations(q), ("right", "left"))
    for k in truth:
        np.testing.assert_allclose(got[k], truth[k], atol=1e-6, err_msg=k)
    knee = truth["right_knee_flexion"]
    assert np.abs(knee[t < 4]).max() == 0 and knee[(t > 6) & (t < 10)].max() > 50
    assert np.abs(knee[t > 11.6]).max() < 1e-9  # ramped back to standing
    # no jumps between chunks: the largest sample-to-sample change is a walking one
    assert np.abs(np.diff(knee)).max() < 5.0
