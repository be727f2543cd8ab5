"""The live simulator's walks one by one: :meth:`GaitStream.set_walk` changes
the gait, speed, turns and sensor placement of the next walk, once the walker stands still,
without a jump; each against the simulator's own truth."""

from __future__ import annotations

import numpy as np
import pytest
from gaitdash.core.calibration import calibrate
from gaitdash.core.errors import AnalysisError
from gaitdash.lab.simulate import GaitStream, gait_pattern, join_chunks, kinematic_stride_length_m
from scipy.spatial.transform import Rotation

RATE = 100.0


def _run(stream: GaitStream, plan) -> object:
    """``plan``: (seconds, walking, set_walk kwargs or None) steps; the joined chunk."""
    parts = []
    for seconds, walking, walk in plan:
        if walk is not None:
            stream.set_walk(**walk)
        stream.walking = walking
        for _ in range(int(seconds * RATE / 10)):
            parts.append(stream.next_imu(10))
    return join_chunks(parts)


def _peak(preset: str, side: str = "right") -> float:
    return float(gait_pattern(preset).curves[side]["knee_flexion"].max())


def test_the_next_walk_takes_the_new_gait_after_standing_still():
    s = GaitStream(RATE, noise_deg=0.0, seed=3)
    c = _run(
        s,
        [
            (2, False, None),
            (10, True, None),
            (0.5, False, None),  # stops, and the next walk is asked for at once
            (12, True, {"preset": "stiff_knee"}),
        ],
    )
    t, knee = c.time_s, c.angles["right_knee_flexion"]
    first, second = knee[(t > 6) & (t < 12)], knee[t > 18]
    assert first.max() == pytest.approx(_peak("normal"), abs=1.0)
    assert second.max() == pytest.approx(_peak("stiff_knee"), abs=1.0)
    assert _peak("normal") - _peak("stiff_knee") > 20
    # the walker came to rest between the walks (the new gait never starts in mid-stride)
    rest = np.abs(knee[(t > 12) & (t < 16)]) < 1e-9
    assert rest.any()
    # no jump anywhere: the largest sample-to-sample change is a walking one
    assert np.abs(np.diff(knee)).max() < 5.0
    for sensor, g in c.gyro.items():
        r = Rotation.from_quat(c.quaternions[sensor][:, [1, 2, 3, 0]])
        from_q = (r[2:] * r[:-2].inv()).as_rotvec() * RATE / 2
        err = np.linalg.norm(from_q - r[1:-1].apply(g[1:-1]), axis=1)
        assert np.median(err) < 0.01 and err.max() < 0.1, sensor


def test_walking_speed_sets_the_stride_time():
    s = GaitStream(RATE, noise_deg=0.0, seed=3)
    _run(s, [(1, False, {"preset": "crouch", "walking_speed_m_s": 0.8})])
    assert s.pattern.name == "crouch"
    assert s.stride_time_s == pytest.approx(kinematic_stride_length_m("crouch", 1.75) / 0.8)
    _run(s, [(1, False, {})])  # back to the preset's own timing
    assert s.stride_time_s == pytest.approx(gait_pattern("crouch").stride_time_s)
    with pytest.raises(AnalysisError, match="unknown gait preset"):
        s.set_walk(preset="limp")
    with pytest.raises(AnalysisError, match="walking speed"):
        s.set_walk(walking_speed_m_s=5.0)


def test_swapped_thighs_carry_each_others_motion_with_their_own_mounting():
    """A sensor on the other thigh keeps its mounting: calibrated standing, it gives the
    other thigh's body orientation, exactly as a twin walk without the swap."""
    plan_swap = [
        (4, False, {"placement": {"right_thigh": "left_thigh", "left_thigh": "right_thigh"}})
    ]
    plan_swap.append((8, True, None))
    swapped = _run(GaitStream(RATE, noise_deg=0.0, seed=5), plan_swap)
    twin = _run(GaitStream(RATE, noise_deg=0.0, seed=5), [(4, False, {}), (8, True, None)])
    t = swapped.time_s
    cal_s = calibrate(t, swapped.quaternions, (1, 3.5))
    cal_t = calibrate(t, twin.quaternions, (1, 3.5))
    body_s = cal_s.body_orientations(swapped.quaternions)
    body_t = cal_t.body_orientations(twin.quaternions)
    walking = t > 7
    for label, real in (("right_thigh", "left_thigh"), ("left_thigh", "right_thigh")):
        a = Rotation.from_quat(body_s[label][walking][:, [1, 2, 3, 0]])
        b = Rotation.from_quat(body_t[real][walking][:, [1, 2, 3, 0]])
        assert np.degrees((a.inv() * b).magnitude()).max() < 1e-4, label
    # the other sensors are untouched, and the truth is the body's (not the labels')
    np.testing.assert_allclose(swapped.quaternions["right_shank"], twin.quaternions["right_shank"])
    np.testing.assert_allclose(
        swapped.angles["right_knee_flexion"], twin.angles["right_knee_flexion"]
    )
    # the swapped thigh's gyroscope is its own orientation's rate
    r = Rotation.from_quat(swapped.quaternions["right_thigh"][:, [1, 2, 3, 0]])
    g = swapped.gyro["right_thigh"]
    err = np.linalg.norm(
        (r[2:] * r[:-2].inv()).as_rotvec() * RATE / 2 - r[1:-1].apply(g[1:-1]), axis=1
    )
    assert np.median(err) < 0.01 and err.max() < 0.1


def _heading_deg(c) -> np.ndarray:
    """The pelvis's walking direction (deg, unwrapped) from its true orientation."""
    r = Rotation.from_quat(c.quaternions["pelvis"][:, [1, 2, 3, 0]])
    fwd = r.apply([1.0, 0.0, 0.0])
    return np.degrees(np.unwrap(np.arctan2(fwd[:, 1], fwd[:, 0])))


def test_turns_every_five_seconds_of_walking_then_none():
    s = GaitStream(RATE, noise_deg=0.0, seed=2)
    c = _run(s, [(2, False, {"turns": True}), (15.5, True, None), (2, False, {}), (10, True, None)])
    assert [(round(a, 2), angle, d) for a, angle, d in s.turns] == [
        (7.0, 180.0, 2.0),  # 5 s after the walk started at 2 s
        (14.0, -180.0, 2.0),
    ]
    h = _heading_deg(c)
    t = c.time_s
    h0 = np.median(h[t < 2])
    before, after_one, after_two = (
        np.median(h[(t > a) & (t < b)]) for a, b in ((3, 7), (9.5, 13.5), (16.5, 19))
    )
    assert before == pytest.approx(h0, abs=5)
    assert abs(after_one - h0) == pytest.approx(180, abs=10)
    assert after_two == pytest.approx(h0, abs=10)
    # the next walk without turns keeps its heading
    late = h[t > 23]
    assert np.ptp(late) < 30
