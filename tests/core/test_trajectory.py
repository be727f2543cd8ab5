"""Foot trajectory and stride parameters (``core/trajectory.py``).

Synthetic foot (``lab/footpath.py``, analytic signals of a known path): noiseless stride
length within 1 cm, with gyro/acc noise and biases median |error| within 2 cm, any mounting
and heading. Real data (skipped without ``../shared/data``): the gaitmap example against
the motion-capture heel marker (median |error| <= 3 cm, |bias| <= 2 cm) and the OpenShoe
closed loop; ``bench/validate_strides.py`` does the scoring and prints the figures.
"""

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest
from gaitdash.core.errors import AnalysisError
from gaitdash.core.rotations import quat_multiply
from gaitdash.core.trajectory import (
    GRAVITY_M_S2,
    TrajectorySettings,
    detect_stance,
    foot_trajectory,
    integrate_gyro,
    prefix_product,
    stride_parameters,
)
from gaitdash.lab.footpath import synthetic_foot, synthetic_walk_events
from scipy.spatial.transform import Rotation

ROOT = Path(__file__).resolve().parents[2]


def _bench():
    module = sys.modules.get("validate_strides")
    if module is None:
        spec = importlib.util.spec_from_file_location(
            "validate_strides", ROOT / "bench" / "validate_strides.py"
        )
        module = sys.modules["validate_strides"] = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    return module


def _walk(noisy=False, mounting=None, heading_deg=0.0, seed=1, duration_s=40.0, rate=100.0):
    t, hs, to = synthetic_walk_events(duration_s, rate)
    rng = np.random.default_rng(seed)
    length = 1.3 + 0.1 * rng.standard_normal(to.size)
    k = 1.0 if noisy else 0.0
    return synthetic_foot(
        t,
        hs,
        to,
        stride_length_m=length,
        clearance_m=0.1 + 0.02 * rng.random(to.size),
        heading_deg=heading_deg,
        mounting=mounting,
        gyro_noise_rad_s=k * np.radians(0.5),
        acc_noise_m_s2=k * 0.02,
        gyro_bias_rad_s=k * np.radians([0.4, -0.3, 0.5]),
        acc_bias_m_s2=k * np.array([0.04, -0.03, 0.05]),
        seed=seed,
    )


def _strides(foot, settings=None, **kw):
    tr = foot_trajectory(foot.time_s, foot.gyro_rad_s, foot.acc_m_s2, settings=settings, **kw)
    truth = foot.stride_truth()
    sp = stride_parameters(tr, truth["start_idx"], truth["end_idx"], foot.toe_off_idx)
    return tr, sp, truth


# --- pieces ---------------------------------------------------------------------------------
def test_prefix_product_is_the_sequential_product():
    rng = np.random.default_rng(0)
    for n in (1, 2, 63, 64, 65, 1000):
        q = Rotation.random(n, random_state=rng).as_quat(scalar_first=True)
        expect = q.copy()
        for k in range(1, n):
            expect[k] = quat_multiply(expect[k - 1], q[k])
        np.testing.assert_allclose(prefix_product(q), expect, atol=1e-12)


def test_integrate_gyro_constant_rate():
    t = np.arange(151) / 100.0
    w = np.tile([0.0, 0.0, np.pi / 2], (t.size, 1))  # 90 deg/s about z for 1.5 s
    q = integrate_gyro(w, t)
    np.testing.assert_allclose(
        Rotation.from_quat(q[-1], scalar_first=True).as_rotvec(), [0, 0, 0.75 * np.pi], atol=1e-9
    )


def test_stance_detected_where_the_foot_rests():
    foot = _walk(noisy=True)
    st = detect_stance(foot.gyro_rad_s, foot.acc_m_s2, 100.0)
    speed = np.linalg.norm(np.gradient(foot.position_m, foot.time_s, axis=0), axis=1)
    assert np.all(speed[st] < 0.05)  # no stance sample while the foot moves
    assert st[speed == 0].mean() > 0.85  # most resting samples found


# --- synthetic foot -------------------------------------------------------------------------
def test_noiseless_stride_length_within_1_cm():
    tr, sp, truth = _strides(_walk())
    err = sp.stride_length_m - truth["stride_length_m"]
    assert np.isfinite(err).all() and err.size >= 30
    assert np.max(np.abs(err)) <= 0.01
    assert np.max(np.abs(sp.clearance_m - truth["clearance_m"])) <= 0.005
    stride_time = (truth["end_idx"] - truth["start_idx"]) / 100.0
    np.testing.assert_allclose(sp.speed_m_s, sp.stride_length_m / stride_time)
    assert tr.valid[tr.stance].all()


def test_noisy_stride_length_median_error_within_2_cm():
    _, sp, truth = _strides(_walk(noisy=True))
    err = sp.stride_length_m - truth["stride_length_m"]
    assert np.isfinite(err).all()
    assert np.median(np.abs(err)) <= 0.02
    assert np.median(np.abs(sp.clearance_m - truth["clearance_m"])) <= 0.01


@pytest.mark.parametrize("seed", [2, 5])
def test_mounting_and_heading_do_not_matter(seed):
    mounting = Rotation.random(random_state=seed)
    _, sp, truth = _strides(_walk(mounting=mounting, heading_deg=77.0 * seed, seed=seed))
    assert np.max(np.abs(sp.stride_length_m - truth["stride_length_m"])) <= 0.01


def test_foot_angles_at_heel_strike_and_toe_off():
    foot = _walk(mounting=Rotation.from_euler("xyz", [90, 10, -40], degrees=True))
    _, sp, truth = _strides(foot)
    to_in = foot.toe_off_idx[np.searchsorted(foot.toe_off_idx, truth["start_idx"])]
    # the first heel strike comes from standing: its pitch is 0
    np.testing.assert_allclose(
        sp.foot_angle_hs_deg[1:], foot.pitch_deg[truth["start_idx"]][1:], atol=0.5
    )
    np.testing.assert_allclose(sp.foot_angle_to_deg, foot.pitch_deg[to_in], atol=0.5)
    assert np.median(sp.foot_angle_to_deg) < -40 and np.median(sp.foot_angle_hs_deg) > 15


def test_orientation_from_the_quaternions():
    foot = _walk(noisy=True)
    cfg = TrajectorySettings(orientation_source="quaternion")
    _, sp, truth = _strides(foot, cfg, orientation=foot.quaternions)
    assert np.median(np.abs(sp.stride_length_m - truth["stride_length_m"])) <= 0.02
    with pytest.raises(AnalysisError):
        foot_trajectory(foot.time_s, foot.gyro_rad_s, foot.acc_m_s2, settings=cfg)


def test_missing_stance_gives_nan_not_a_number():
    foot = _walk()
    tr = foot_trajectory(foot.time_s, foot.gyro_rad_s, foot.acc_m_s2)
    truth = foot.stride_truth()
    a, b = truth["start_idx"][:3], truth["end_idx"][:3]
    # a stride whose end lies past the last stance: no second stance
    b = b.copy()
    b[2] = foot.time_s.size - 1
    tr2 = type(tr)(**{**tr.__dict__, "stance": tr.stance & (np.arange(tr.stance.size) < b[1] + 50)})
    sp = stride_parameters(tr2, a, b, foot.toe_off_idx)
    assert np.isfinite(sp.stride_length_m[:2]).all() and np.isnan(sp.stride_length_m[2])
    assert np.isnan(sp.speed_m_s[2]) and np.isnan(sp.clearance_m[2])


def test_pause_splits_the_integration():
    foot = _walk()
    t = foot.time_s.copy()
    cut = foot.time_s.size // 2
    # a 3 s pause in the middle of a stance: the two runs are integrated apart
    rest = np.flatnonzero(detect_stance(foot.gyro_rad_s, foot.acc_m_s2, 100.0))
    cut = rest[np.searchsorted(rest, cut)]
    t[cut:] += 3.0
    tr = foot_trajectory(t, foot.gyro_rad_s, foot.acc_m_s2)
    truth = foot.stride_truth()
    sp = stride_parameters(tr, truth["start_idx"], truth["end_idx"], foot.toe_off_idx)
    ok = np.isfinite(sp.stride_length_m)
    assert ok.sum() >= truth["start_idx"].size - 1
    assert np.max(np.abs(sp.stride_length_m[ok] - truth["stride_length_m"][ok])) <= 0.01


def test_bad_input():
    foot = _walk(duration_s=10)
    with pytest.raises(AnalysisError):
        foot_trajectory(foot.time_s, foot.gyro_rad_s[:-1], foot.acc_m_s2)
    acc = foot.acc_m_s2.copy()
    acc[5] = np.nan
    with pytest.raises(AnalysisError):
        foot_trajectory(foot.time_s, foot.gyro_rad_s, acc)
    moving = np.tile([0.0, 3.0, 0.0], (foot.time_s.size, 1))
    with pytest.raises(AnalysisError, match="stance"):
        foot_trajectory(foot.time_s, moving, foot.acc_m_s2)


def test_speed_30_minutes_two_feet():
    """30 min of two feet at 100 Hz under 1.5 s of CPU (the wall clock is shared)."""
    bench = _bench()
    wall, cpu = bench.speed()
    assert cpu < 1.5, (wall, cpu)


# --- real data ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def gaitmap(shared_data):
    data = shared_data / "gaitmap_example"
    if not (data / "position_sample.csv").is_file():
        pytest.skip("gaitmap_example is not in ../shared/data")
    return _bench().validate_gaitmap(data)


def test_gaitmap_stride_length_against_motion_capture(gaitmap):
    with_ref, detected, strides = gaitmap
    assert with_ref.n == 57
    assert with_ref.median_abs <= 0.03 and abs(with_ref.bias) <= 0.02, with_ref.line()
    # end to end, with our own events and cycles
    assert detected.n >= 50
    assert detected.median_abs <= 0.03 and abs(detected.bias) <= 0.02, detected.line()
    for sp in strides.values():
        assert 1.0 < np.nanmedian(sp.speed_m_s) < 1.6
        assert 0.08 < np.nanmedian(sp.clearance_m) < 0.25
        assert 10 < np.nanmedian(sp.foot_angle_hs_deg) < 40
        assert -80 < np.nanmedian(sp.foot_angle_to_deg) < -40


def test_gaitmap_sensor_frame_does_not_matter(shared_data, gaitmap):
    data = shared_data / "gaitmap_example"
    other, _, _ = _bench().validate_gaitmap(data, name="imu_sample_not_rotated.csv")
    np.testing.assert_allclose(other.err, gaitmap[0].err, atol=2e-3)


def test_openshoe_loop_closes(shared_data):
    data = shared_data / "openshoe_loop"
    if not (data / "square2.mat").is_file():
        pytest.skip("openshoe_loop is not in ../shared/data")
    end, distance = _bench().validate_openshoe(data)
    assert distance > 2.0
    assert end / distance <= 0.01, (end, distance)


def test_long_stride_clearance_and_length():
    """A 'stride' over several strides (a long cycle) takes the one-by-one path."""
    foot = _walk()
    tr = foot_trajectory(foot.time_s, foot.gyro_rad_s, foot.acc_m_s2)
    truth = foot.stride_truth()
    a = truth["start_idx"][[0, 2]]
    b = truth["end_idx"][[1, 9]]  # the second spans 8 strides (~9 s)
    sp = stride_parameters(tr, a, b, foot.toe_off_idx)
    np.testing.assert_allclose(sp.clearance_m[1], truth["clearance_m"][2:10].max(), atol=0.005)
    np.testing.assert_allclose(
        sp.stride_length_m[1], truth["stride_length_m"][2:10].sum(), atol=0.02
    )


def test_stance_is_found_on_a_foot_flat_for_little_of_the_time():
    """The simulated stiff-knee walk's left foot is flat for little of each stride and
    accelerates hard, so the median |acc| of all samples is ~1.2 m/s² above g; the first
    gravity guess comes from the slowest-turning samples and the stances are still found
    (the all-sample median found none). Truth: the simulator's positions."""
    from gaitdash.lab.simulate import simulate_walk, simulated_strides

    w = simulate_walk(duration_s=60, seed=0, preset="stiff_knee", noise_deg=0.0)
    assert np.median(np.linalg.norm(w.acc["left_foot"], axis=1)) > GRAVITY_M_S2 + 0.6
    sp = simulated_strides(w, "left")[1]
    st = w.strides["left"]
    ok = np.isfinite(st["stride_length_m"])
    assert np.isfinite(sp.stride_length_m[ok]).all() and ok.sum() > 30
    assert np.max(np.abs(sp.stride_length_m - st["stride_length_m"])[ok]) < 0.01
