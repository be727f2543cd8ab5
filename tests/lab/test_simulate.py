"""The gait simulator: rates, truth, mountings, sign flips, presets, reproducibility."""

import numpy as np
import pytest
from gaitdash.core.errors import AnalysisError
from gaitdash.core.segments import SENSORS
from gaitdash.lab.simulate import PRESETS, gait_pattern, paper_mountings, simulate_walk
from scipy.spatial.transform import Rotation


@pytest.mark.parametrize("rate", [50, 100, 400])
def test_rate_duration_and_sensors(rate):
    w = simulate_walk(duration_s=12, sampling_rate_hz=rate, seed=1)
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
    from gaitdash.lab.simulate import BODY_FROM_ANATOMICAL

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
    with pytest.raises(AnalysisError, match="sampling rate"):
        simulate_walk(sampling_rate_hz=5)
    with pytest.raises(AnalysisError, match="mountings"):
        simulate_walk(duration_s=6, mountings="glued")


def test_live_stream_is_continuous_and_true_to_its_angles():
    from gaitdash.core.angles import joint_angles
    from gaitdash.core.calibration import calibrate
    from gaitdash.lab.simulate import GaitStream

    g = GaitStream(sampling_rate_hz=100, noise_deg=0.0, seed=4)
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


# --- forward-kinematic walk: gyroscope, accelerometer, positions, stride truth ----------------
from gaitdash.lab.simulate import (  # noqa: E402
    REALISTIC_IMU_NOISE,
    GaitStream,
    body_dimensions,
    kinematic_stride_length_m,
    simulated_strides,
)

_EXACT = {"noise_deg": 0.0, "sign_flips": False}


@pytest.fixture(scope="module")
def exact_walk():
    return simulate_walk(duration_s=30, seed=3, turns=((18.0, 90.0, 2.5),), **_EXACT)


def _rot(q):
    return Rotation.from_quat(q, scalar_first=True)


def test_segment_lengths_follow_winter_ratios():
    d = body_dimensions(1.80)
    assert d.thigh_m == pytest.approx(0.245 * 1.80)
    assert d.shank_m == pytest.approx(0.246 * 1.80)
    assert d.leg_length_m == pytest.approx(0.530 * 1.80)  # Winter's hip (trochanter) height
    w = simulate_walk(duration_s=6, height_m=1.80, **_EXACT)
    p = w.positions
    still = w.time_s < 4
    np.testing.assert_allclose(
        np.linalg.norm(p["right_knee"][still] - p["right_hip"][still], axis=1), d.thigh_m
    )
    # standing: the sole touches the floor, the hip joints at leg length
    assert p["right_hip"][still, 2] == pytest.approx(d.leg_length_m, abs=1e-9)


def test_gyro_is_the_angular_velocity_of_the_orientations(exact_walk):
    w = exact_walk
    dt = 1 / w.settings.sampling_rate_hz
    for s, g in w.gyro.items():
        r = _rot(w.quaternions[s])
        # world frame, the rotation from sample k-1 to k+1: centred on sample k
        from_q = (r[2:] * r[:-2].inv()).as_rotvec() / (2 * dt)
        err = np.linalg.norm(from_q - r[1:-1].apply(g[1:-1]), axis=1)
        # the difference is the O(dt²) one of a 2-step against a 1-step mean
        assert np.median(err) < 0.01 and err.max() < 0.1, s  # rad/s; |gyro| up to ~7


def test_acc_at_rest_is_gravity_in_the_sensor_frame():
    w = simulate_walk(duration_s=6, standing_s=5, **_EXACT)
    still = w.time_s < 4.5
    for s, a in w.acc.items():
        up = _rot(w.quaternions[s][still]).inv().apply([0, 0, 9.81])
        np.testing.assert_allclose(a[still], up, atol=1e-9)
        assert np.abs(w.gyro[s][still]).max() < 1e-12


def test_acc_integrated_twice_gives_the_true_positions(exact_walk):
    w = exact_walk
    t, dt = w.time_s, 1 / w.settings.sampling_rate_hz
    i0, i1 = 500, 2500  # from standing through 15 s of walking
    for s in ("pelvis", "right_thigh", "left_shank", "right_foot"):
        a = _rot(w.quaternions[s]).apply(w.acc[s]) - [0, 0, 9.81]
        v = np.cumsum(a[i0:i1], axis=0) * dt  # the rate-integrating samples: rectangle sums
        x = w.positions[s][i0] + np.cumsum(v, axis=0) * dt
        err = np.linalg.norm(x[:-1] - w.positions[s][i0 + 1 : i1], axis=1)
        assert err.max() < 0.02, s  # m after 20 s, walked ~20 m
    assert t[i1] - t[i0] == pytest.approx(20.0)


def test_stance_foot_is_still_and_on_the_floor(exact_walk):
    w = exact_walk
    t = w.time_s
    for side in ("right", "left"):
        p = w.positions[f"{side}_foot"]
        v = np.linalg.norm(np.gradient(p, t, axis=0), axis=1)
        hs = w.events[side]["heel_strike"]
        stride = np.diff(hs)
        # mid-stance: 14-28 % of each stride (foot flat, the other foot swinging)
        mid = np.zeros(t.size, bool)
        for a, d in zip(hs[:-1], stride, strict=True):
            mid |= (t >= a + 0.14 * d) & (t <= a + 0.28 * d)
        assert np.percentile(v[mid], 95) < 0.005  # m/s
        assert v[~mid].max() > 3.0  # swing
        contact = w.positions[f"{side}_contact"][mid, 2]
        assert np.abs(contact).max() < 1e-3


def test_walking_speed_and_stride_length_truth():
    d = kinematic_stride_length_m("normal", 1.75)
    assert 1.2 < d < 1.6  # m: a 1.75 m adult at a comfortable speed
    w = simulate_walk(duration_s=40, walking_speed_m_s=1.1, stride_time_cv=0.0, **_EXACT)
    for side in ("right", "left"):
        st = w.strides[side]
        ok = np.isfinite(st["stride_length_m"])
        assert ok.sum() > 20
        assert np.median(st["speed_m_s"][ok]) == pytest.approx(1.1, rel=0.01)
        assert np.median(st["stride_length_m"][ok]) == pytest.approx(d, rel=0.01)
    # the hip centre moves on at the same speed
    p = w.positions["hip_centre"]
    k = (w.time_s > 15) & (w.time_s < 35)
    dist = np.linalg.norm(p[k][-1, :2] - p[k][0, :2])
    assert dist / 20.0 == pytest.approx(1.1, rel=0.02)


def test_turns_turn_the_path(exact_walk):
    p = exact_walk.positions["hip_centre"]
    t = exact_walk.time_s
    before = p[np.searchsorted(t, 17.0)] - p[np.searchsorted(t, 14.0)]
    after = p[np.searchsorted(t, 26.0)] - p[np.searchsorted(t, 23.0)]
    # heading 0 walks along +y (anterior); a 90 deg left turn then walks along -x
    assert np.degrees(np.arctan2(-before[0], before[1])) == pytest.approx(0, abs=5)
    assert np.degrees(np.arctan2(-after[0], after[1])) == pytest.approx(90, abs=5)


def _stride_errors(walk):
    errs = []
    for side in ("right", "left"):
        sp = simulated_strides(walk, side)[1]
        errs.append(sp.stride_length_m - walk.strides[side]["stride_length_m"])
    return np.concatenate(errs)


def test_stride_length_method_on_the_noiseless_walk_is_within_1_cm(exact_walk):
    e = _stride_errors(exact_walk)
    assert np.isfinite(e).sum() > 30
    assert np.nanmax(np.abs(e)) < 0.01


def test_stride_length_method_with_realistic_imu_noise_median_within_2_cm():
    w = simulate_walk(duration_s=60, seed=3, **REALISTIC_IMU_NOISE)
    e = _stride_errors(w)
    assert np.isfinite(e).sum() > 80
    assert np.nanmedian(np.abs(e)) < 0.02
    # the noise is there: not the noiseless figure
    assert np.nanmedian(np.abs(e)) > 0.002


def _stream(seed=4):
    return GaitStream(100.0, seed=seed, noise_deg=0.0, stride_time_cv=0.03)


def test_stream_chunks_give_the_one_shot_output_across_boundaries():
    one = _stream()
    one.walking = True
    whole = one.next_imu(900)
    cut = _stream()
    cut.walking = True
    parts = [cut.next_imu(n) for n in (1, 0, 137, 250, 61, 451)]
    np.testing.assert_allclose(np.concatenate([c.time_s for c in parts]), whole.time_s)
    for s in whole.acc:
        for kind in ("quaternions", "gyro", "acc"):
            joined = np.concatenate([getattr(c, kind)[s] for c in parts])
            np.testing.assert_allclose(joined, getattr(whole, kind)[s], atol=1e-6, err_msg=s)


def test_stream_walks_forward_and_next_matches_next_imu():
    a, b = _stream(5), _stream(5)
    a.walking = b.walking = True
    ca = a.next_imu(1500)
    t, q, ang = b.next(1500)
    np.testing.assert_array_equal(t, ca.time_s)
    np.testing.assert_allclose(q["left_foot"], ca.quaternions["left_foot"])
    np.testing.assert_allclose(ang["right_knee_flexion"], ca.angles["right_knee_flexion"])
    # the pelvis accelerometer integrated: the forward position keeps accumulating
    r = _rot(ca.quaternions["pelvis"])
    acc = r.apply(ca.acc["pelvis"]) - [0, 0, 9.81]
    v = np.cumsum(acc, axis=0) / a.sampling_rate_hz
    forward = np.linalg.norm(np.sum(v[-500:], axis=0)) / a.sampling_rate_hz  # last 5 s
    assert 4.0 < forward < 8.0  # m: ~1.2 m/s


def test_stream_starts_walking_within_one_block():
    g = _stream(6)
    g.next_imu(7)  # standing; part of a block is computed ahead
    g.walking = True
    c = g.next_imu(200)
    moving = np.flatnonzero(np.abs(c.angles["right_knee_flexion"]) > 0)
    assert moving.size and c.time_s[moving[0]] - c.time_s[0] <= g.block_s + 1e-9
    assert g.time_s == pytest.approx(207 / g.sampling_rate_hz)
