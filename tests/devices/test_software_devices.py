"""Simulator and replay specifics: standing vs walking, wall-clock pacing, loops, the end."""

import time

import numpy as np
import pytest
from gaitdash.devices import create_device
from gaitdash.formats.recording_csv import read_recording
from scipy.spatial.transform import Rotation

from tests.helpers.devtest import wait_for


def _spread_deg(q):
    r = Rotation.from_quat(q, scalar_first=True)
    return float(np.degrees((r.mean().inv() * r).magnitude()).max())


def test_simulator_stands_until_told_to_walk(sink):
    dev = create_device("simulator", seed=5, noise_deg=0)
    assert dev.supports_walking and not dev.walking
    dev.open(sink.on_samples, sink.on_status)
    try:
        time.sleep(0.4)
        standing = np.concatenate([b.quaternions for b in sink.of("right_shank")])
        dev.set_walking(True)
        assert dev.walking
        n = len(sink.of("right_shank"))
        time.sleep(0.9)
        walking = np.concatenate([b.quaternions for b in sink.of("right_shank")[n:]])
    finally:
        dev.close()
    assert _spread_deg(standing) < 0.01
    assert _spread_deg(walking) > 2.0


def test_simulator_follows_the_wall_clock_without_drift(sink):
    dev = create_device("simulator", seed=0, sampling_rate_hz=200)
    t_open = time.monotonic()
    dev.open(sink.on_samples)
    time.sleep(1.5)
    dev.close()
    bs = sink.of("pelvis")
    t = np.concatenate([b.time_s for b in bs])
    assert np.allclose(np.diff(t), 1 / 200)
    # each sample is delivered within ~one batch interval of its due time (10 ms here, more
    # on a busy machine), and the last one is the one due now: no accumulated lag
    late = np.concatenate([b.received_s - (t_open + b.time_s) for b in bs])
    assert np.median(late) < 0.05 and late.max() < 0.25
    assert bs[-1].received_s[-1] - (t_open + t[-1]) < 0.06
    assert 1.5 < np.mean([len(b) for b in bs]) < 6  # ~10 ms batches (longer on a busy machine)


def test_replay_delivers_the_recording(recording_csv, sink):
    rec = read_recording(recording_csv)
    dev = create_device("replay", path=str(recording_csv), speed=4.0)
    assert dev.sensors == rec.sensors
    assert dev.describe()["recording"]["samples"] == rec.n_samples
    dev.open(sink.on_samples, sink.on_status)
    try:
        # 3 s at 4x: ends after ~0.75 s; the status says so
        assert wait_for(lambda: "end of the recording" in dev.status()[0].message, 2.0)
    finally:
        dev.close()
    for s in rec.sensors:
        t = sink.times(s)
        q = np.concatenate([b.quaternions for b in sink.of(s)])
        assert np.allclose(t, rec.time_s - rec.time_s[0])
        assert np.allclose(q, rec.quaternions[s])
        # the recording's gyroscope and accelerometer columns come along
        assert rec.gyro[s].shape == rec.acc[s].shape == (rec.n_samples, 3)
        assert np.array_equal(np.concatenate([b.gyro_rad_s for b in sink.of(s)]), rec.gyro[s])
        assert np.array_equal(np.concatenate([b.acc_m_s2 for b in sink.of(s)]), rec.acc[s])
    assert any(not st.connected and "end of the recording" in st.message for _, st in sink.statuses)


def test_replay_loops_with_increasing_time(recording_csv, sink):
    dev = create_device("replay", path=str(recording_csv), speed=10.0, loop=True)
    dev.open(sink.on_samples)
    time.sleep(0.8)  # 8 s of a 3 s recording: more than two loops
    dev.close()
    t = sink.times("pelvis")
    assert t[-1] > 6.0
    assert np.all(np.diff(t) > 0)
    assert np.allclose(np.diff(t), 0.01, atol=1e-6)


def test_replay_bad_file(tmp_path):
    from gaitdash.devices import DeviceConfigError

    bad = tmp_path / "bad.csv"
    bad.write_text("time,pelvis_qw\n0,1\n")
    with pytest.raises(DeviceConfigError, match="cannot replay"):
        create_device("replay", path=str(bad))
    with pytest.raises(DeviceConfigError, match="not found"):
        create_device("replay", path=str(tmp_path / "missing.csv"))


def test_close_from_inside_a_callback(recording_csv, sink):
    dev = create_device("replay", path=str(recording_csv), speed=20.0)
    closed = []

    def on_status(st):
        if "end of the recording" in st.message and not closed:
            dev.close()  # e.g. the session stops when the replay ends
            closed.append(st)

    dev.open(sink.on_samples, on_status)
    assert wait_for(lambda: bool(closed), 2.0)
    assert not dev.is_open


def test_a_catch_up_after_a_stall_keeps_the_sensors_together():
    """After the device thread was held up 2 s (a busy machine), the 200 samples per sensor
    that are due go out in 0.1 s slices, every sensor in turn: at no moment is one sensor
    more than 0.1 s of data ahead of another, and every sample arrives once, in order
    (a consumer running between two deliveries must not take the others for late)."""
    dev = create_device("simulator", seed=1, sampling_rate_hz=100)
    order: list[tuple[str, np.ndarray]] = []
    dev._on_samples = lambda b: order.append((b.sensor, np.asarray(b.time_s)))
    dev._prepare()
    start = 1000.0
    assert dev._produce(start, start + 2.0)  # 2 s of samples due at once
    # a sensor not delivered yet is one sample before the first
    newest = dict.fromkeys(dev.sensors, float(order[0][1][0]) - 0.01)
    worst = 0.0
    for sensor, t in order:
        newest[sensor] = float(t[-1])
        worst = max(worst, max(newest.values()) - min(newest.values()))
    assert worst <= 0.1 + 1e-9, f"one sensor ran {worst:.2f} s of data ahead of another"
    for s in dev.sensors:
        t = np.concatenate([t for name, t in order if name == s])
        assert t.size == 201 and np.all(np.diff(t) > 0)
