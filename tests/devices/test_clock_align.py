"""The Aligner on synthetic batches: different clocks, drift, delays, drops, late sensors."""

import numpy as np
import pytest
from gaitdash.devices.base import SampleBatch
from gaitdash.devices.clock_align import Aligner, slerp
from scipy.spatial.transform import Rotation

RATE = 100.0


def truth_angle(tau):
    """Heading of every sensor at true time tau (rad): a smooth gait-like swing."""
    return 0.6 * np.sin(2 * np.pi * 1.1 * tau) + 0.2 * np.sin(2 * np.pi * 3.3 * tau)


def quat(angle):
    return Rotation.from_rotvec(np.outer(angle, [0, 0, 1])).as_quat(scalar_first=True)


def make_stream(
    seed,
    duration_s=3.0,
    offset_s=0.0,
    drift_ppm=0.0,
    phase_s=0.0,
    latency_s=0.003,
    jitter_s=0.002,
    batch_every=(1, 4),
    drop=(),
):
    """Batches of one sensor: true sample times, device times, receipt times."""
    rng = np.random.default_rng(seed)
    tau = phase_s + np.arange(int(duration_s * RATE)) / RATE
    keep = np.ones(tau.size, bool)
    keep[list(drop)] = False
    tau = tau[keep]
    t_dev = offset_s + tau * (1 + drift_ppm * 1e-6)
    arrive = tau + latency_s + rng.exponential(jitter_s, tau.size)
    arrive = np.maximum.accumulate(arrive)
    q = quat(truth_angle(tau))
    batches, i = [], 0
    while i < tau.size:
        n = int(rng.integers(batch_every[0], batch_every[1] + 1))
        sl = slice(i, min(i + n, tau.size))
        rec = np.full(sl.stop - sl.start, arrive[sl.stop - 1])  # the batch comes with its last byte
        batches.append((float(rec[0]), t_dev[sl], q[sl], rec))
        i = sl.stop
    return batches


def run(aligner, streams, hold=None):
    """Feed batches of all sensors in receipt order, pulling after each.

    hold: sensor -> (from, to)."""
    events = []
    for sensor, batches in streams.items():
        for when, t, q, rec in batches:
            if hold and sensor in hold and hold[sensor][0] <= when < hold[sensor][1]:
                rec = np.full_like(rec, hold[sensor][1])
                when = hold[sensor][1]
            events.append((when, sensor, SampleBatch(sensor, t, q, rec)))
    events.sort(key=lambda e: e[0])
    out = []
    for when, _, batch in events:
        aligner.add(batch)
        f = aligner.pull(now_s=when)
        if f is not None:
            out.append(f)
    times = np.concatenate([f.time_s for f in out])
    quats = {s: np.concatenate([f.quaternions[s] for f in out]) for s in aligner.sensors}
    present = {s: np.concatenate([f.present[s] for f in out]) for s in aligner.sensors}
    return times, quats, present


def heading_error_deg(q, expected_angle):
    ok = ~np.isnan(q[:, 0])
    got = Rotation.from_quat(q[ok], scalar_first=True)
    want = Rotation.from_rotvec(np.outer(expected_angle[ok], [0, 0, 1]))
    return np.degrees((got.inv() * want).magnitude())


CLOCKS = {
    "pelvis": {"offset_s": 5.0, "drift_ppm": 0.0, "phase_s": 0.0},
    "right_thigh": {"offset_s": 1234.5, "drift_ppm": 50.0, "phase_s": 0.003},
    "right_shank": {"offset_s": -77.0, "drift_ppm": -30.0, "phase_s": 0.0071},
}


def test_three_clocks_align_onto_one_grid():
    streams = {s: make_stream(i, **c) for i, (s, c) in enumerate(CLOCKS.items())}
    al = Aligner(list(CLOCKS), sampling_rate_hz=RATE, delay_s=0.05)
    times, quats, present = run(al, streams)
    # grid: 10 ms steps on the host clock, in phase with the reference sensor (pelvis, the
    # first listed): its samples' fastest-path times, true time + 3 ms
    steps = np.diff(times)
    assert np.allclose(steps, 1 / RATE) or al.rephased > 0
    assert np.all(np.abs(steps - 1 / RATE) < 0.5 / RATE)
    phase = (times - 0.003) * RATE
    assert np.abs(phase[50:] - np.round(phase[50:])).max() < 0.1
    # after the first 0.1 s every sensor is present everywhere but at the very end
    steady = (times > times[0] + 0.1) & (times < times[-1] - 0.1)
    for s in CLOCKS:
        assert present[s][steady].all(), s
    # mapped time = true time + the fastest path (latency 3 ms + min jitter) for every sensor
    for s in CLOCKS:
        err = heading_error_deg(quats[s][steady], truth_angle(times[steady] - 0.003))
        assert err.max() < 0.5, (s, err.max())
    rep = al.report()
    for s in CLOCKS:
        assert rep[s].measured_rate_hz == pytest.approx(RATE, rel=1e-3)
        assert rep[s].dropped == 0
        assert 5 < rep[s].latency_ms < 20  # batching of up to 4 samples + jitter
    # the offset is host minus device time
    assert rep["right_thigh"].offset_s == pytest.approx(-1234.5 + 0.003, abs=0.01)


def test_drops_are_counted_and_short_gaps_interpolated():
    streams = {
        "pelvis": make_stream(1, drop=(100, 101, 102)),
        "right_thigh": make_stream(2, phase_s=0.004),
    }
    al = Aligner(["pelvis", "right_thigh"], sampling_rate_hz=RATE, max_gap_s=0.1)
    times, quats, present = run(al, streams)
    assert al.report()["pelvis"].dropped == 3
    assert al.report()["right_thigh"].dropped == 0
    gap = (times > 1.0) & (times < 1.03)
    assert present["pelvis"][gap].all()  # 40 ms gap < max_gap_s: SLERP across it
    err = heading_error_deg(quats["pelvis"][gap], truth_angle(times[gap] - 0.003))
    assert err.max() < 1.5


def test_long_gap_is_missing():
    streams = {"pelvis": make_stream(1, drop=range(100, 130)), "right_thigh": make_stream(2)}
    al = Aligner(["pelvis", "right_thigh"], sampling_rate_hz=RATE, max_gap_s=0.1)
    times, quats, present = run(al, streams)
    hole = (times > 1.02) & (times < 1.27)
    assert not present["pelvis"][hole].any()
    assert np.isnan(quats["pelvis"][hole]).all()
    assert present["right_thigh"][hole].all()
    assert al.report()["pelvis"].missing >= hole.sum()


def test_late_sensor_is_waited_for_up_to_the_delay():
    streams = {"pelvis": make_stream(1), "right_thigh": make_stream(2)}
    # right_thigh's batches between 1.0 and 1.3 s arrive only at 1.3 s
    al = Aligner(["pelvis", "right_thigh"], sampling_rate_hz=RATE, delay_s=0.05)
    times, _quats, present = run(al, streams, hold={"right_thigh": (1.0, 1.3)})
    late = (times > 1.02) & (times < 1.22)
    assert not present["right_thigh"][late].any()  # gave up waiting after 50 ms
    assert present["pelvis"][late].all()
    after = times > 1.4
    assert present["right_thigh"][after][:-10].all()  # and picks up again


def test_output_waits_no_longer_than_needed():
    al = Aligner(["pelvis", "right_thigh"], sampling_rate_hz=RATE, delay_s=0.5)
    q = quat(np.zeros(3))
    t = np.array([0.0, 0.01, 0.02])
    al.add(SampleBatch("pelvis", t, q, t + 0.001))
    assert al.pull(now_s=0.021) is None  # right_thigh not there yet, delay not over
    al.add(SampleBatch("right_thigh", t + 100.0, q, t + 0.0012))
    f = al.pull(now_s=0.022)  # both have data up to 0.02: emitted at once
    assert f is not None and f.time_s[-1] == pytest.approx(0.021)  # pelvis: 1 ms transport
    assert all(f.present[s].all() for s in ("pelvis", "right_thigh"))


def test_dead_sensor_does_not_block_the_others():
    al = Aligner(["pelvis", "left_foot"], sampling_rate_hz=RATE, delay_s=0.05)
    times, _quats, present = run(al, {"pelvis": make_stream(1, duration_s=1.0)})
    assert times.size > 80
    assert present["pelvis"][5:-5].all()
    assert not present["left_foot"].any()
    assert al.report()["left_foot"].samples == 0


def test_device_clock_restart_resets_the_offset():
    a = make_stream(1, duration_s=1.0, offset_s=500.0)
    b = [
        (w + 1.0, t - 500.0 + 3.0, q, r + 1.0)  # replugged: clock starts again near 3 s
        for w, t, q, r in make_stream(1, duration_s=1.0, offset_s=500.0)
    ]
    al = Aligner(["pelvis"], sampling_rate_hz=RATE)
    times, _quats, present = run(al, {"pelvis": a + b})
    assert al._tracks["pelvis"].resets == 1
    assert present["pelvis"][(times > 1.1) & (times < 1.9)].all()
    assert al.report()["pelvis"].offset_s == pytest.approx(1.0 - 3.0 + 0.003, abs=0.005)


def test_nearest_method_and_unknown_sensor():
    al = Aligner(["pelvis"], sampling_rate_hz=RATE, method="nearest")
    q = quat(np.array([0.0, 0.1]))
    al.add(SampleBatch("pelvis", np.array([0.0, 0.01]), q, np.array([0.0, 0.01])))
    al.add(SampleBatch("left_foot", np.array([0.0]), q[:1], np.array([0.0])))
    f = al.pull(now_s=0.06)
    assert np.allclose(f.quaternions["pelvis"], q)
    assert al.ignored == 1
    with pytest.raises(ValueError):
        Aligner(["pelvis"], RATE, method="cubic")


def test_slerp_midpoint_and_sign():
    q0 = np.array([[1.0, 0, 0, 0]])
    q90 = quat(np.array([np.pi / 2]))
    mid = slerp(q0, q90, np.array([0.5]))
    assert np.allclose(mid, quat(np.array([np.pi / 4])))
    # the same rotation with the other sign: still the short way
    assert np.allclose(np.abs(slerp(q0, -q90, np.array([0.5]))), np.abs(mid))
    assert np.allclose(slerp(q0, q0, np.array([0.3])), q0)


def test_sensors_on_one_clock_are_taken_as_they_are_and_not_waited_for():
    """One bridge, one port: every sensor stamped by the same clock and read together. Each
    grid time is emitted the moment its samples arrive, and the samples are not resampled."""
    names = ["pelvis", "right_thigh", "left_foot"]
    al = Aligner(names, sampling_rate_hz=RATE, delay_s=0.05)
    rng = np.random.default_rng(3)
    t_dev = 40.0 + np.arange(300) / RATE
    arrive = t_dev - 40.0 + 0.002 + rng.exponential(0.001, t_dev.size)
    qs = {s: quat(truth_angle(t_dev + i)) for i, s in enumerate(names)}
    emitted, waited = [], []
    for k in range(t_dev.size):
        for s in names:
            al.add(SampleBatch(s, t_dev[k : k + 1], qs[s][k : k + 1], arrive[k : k + 1]))
        f = al.pull(now_s=arrive[k])
        waited.append(f is None)
        if f is not None:
            emitted.append(f)
    assert not any(waited[20:])  # from the first fast sample on, every sample goes out at once
    q_out = {s: np.concatenate([f.quaternions[s] for f in emitted]) for s in names}
    n = q_out["pelvis"].shape[0]
    for s in names:
        assert np.array_equal(q_out[s][-250:], qs[s][t_dev.size - 250 :]), s  # bit for bit
    assert n >= t_dev.size - 5


def test_grid_follows_a_drifting_reference_clock():
    """A reference clock 300 ppm fast: the grid is moved onto it in small steps, so it stays
    within the snap tolerance and its samples are never interpolated."""
    al = Aligner(["pelvis"], sampling_rate_hz=RATE, delay_s=0.05)
    t_dev = np.arange(6000) / RATE  # 60 s
    host = t_dev * (1 + 300e-6) + 0.002
    q = quat(truth_angle(t_dev) + 1e-3 * t_dev)  # never the same orientation twice
    out = []
    for k in range(0, t_dev.size, 2):
        al.add(SampleBatch("pelvis", t_dev[k : k + 2], q[k : k + 2], host[k : k + 2]))
        f = al.pull(now_s=host[k + 1])
        if f is not None:
            out.append(f)
    times = np.concatenate([f.time_s for f in out])
    steps = np.diff(times)
    assert al.rephased >= 10  # 18 ms of drift in 60 s, moved in steps of about 0.25 ms
    assert np.abs(steps - 1 / RATE).max() <= al.snap_s
    # every output row is one of the samples, bit for bit, in order: none was interpolated
    index = {row.tobytes(): i for i, row in enumerate(q)}
    q_out = np.concatenate([f.quaternions["pelvis"] for f in out])
    picked = np.array([index.get(row.tobytes(), -1) for row in q_out])
    assert (picked >= 0).all()
    assert np.all(np.diff(picked) >= 1) and np.mean(np.diff(picked) == 1) > 0.99


def test_gyro_and_acc_follow_the_grid_linearly_and_nan_where_missing():
    """Raw signals linear in time come out exactly on the grid, for a sensor on the grid's
    clock (snapped) and one on another clock (interpolated); a sensor without raw signals
    gets NaN rows, and the quaternions are unchanged by carrying them."""

    def raw(t):  # gyro rad/s then acc m/s², linear in (device = true) time
        return np.column_stack([0.5 * t, -t, 2.0 + t]), np.column_stack([t, 9.81 + 0 * t, 3 * t])

    al = Aligner(["pelvis", "right_foot", "left_foot"], sampling_rate_hz=100.0, delay_s=0.0)
    t_ref = np.arange(0, 2, 0.01)
    t_off = t_ref[:-1] + 0.004  # another clock, 4 ms later
    for name, t in (("pelvis", t_ref), ("right_foot", t_off), ("left_foot", t_ref)):
        g, a = raw(t)
        q = np.tile([1.0, 0.0, 0.0, 0.0], (t.size, 1))
        if name == "left_foot":
            g = a = None
        al.add(SampleBatch(name, t, q, t + 0.001, g, a))
    out = al.pull(now_s=10.0)
    assert out is not None and out.gyro is not None and out.acc is not None
    inside = (out.time_s > 0.1) & (out.time_s < 1.9)
    g_true, a_true = raw(out.time_s - 0.001)  # the grid is on the host clock (+1 ms)
    for name in ("pelvis", "right_foot"):
        np.testing.assert_allclose(out.gyro[name][inside], g_true[inside], atol=1e-9)
        np.testing.assert_allclose(out.acc[name][inside], a_true[inside], atol=1e-9)
    assert np.isnan(out.gyro["left_foot"]).all() and np.isnan(out.acc["left_foot"]).all()
    assert np.isfinite(out.quaternions["left_foot"][inside]).all()


def test_a_late_catch_up_keeps_the_offset_and_every_sample():
    """A busy machine holds the reader up 2.5 s, then delivers the samples it missed in
    slices, all received at once: the device time went on, so this is lateness, not a clock
    restart (no reset), and every grid time has its sample."""
    period = 1.0 / RATE
    t = np.arange(0, 6.0, period)
    q = np.tile([1.0, 0.0, 0.0, 0.0], (t.size, 1))
    al = Aligner(["pelvis"], sampling_rate_hz=RATE)
    stall_from, stall_s, offset = 2.0, 2.5, 100.0
    k = 0
    frames = []
    while k < t.size:
        if t[k] < stall_from:  # on time, one sample per batch
            al.add(SampleBatch("pelvis", t[k : k + 1], q[k : k + 1], t[k : k + 1] + offset))
            k += 1
        else:  # the catch-up: everything due by the end of the stall, in 0.1 s slices
            now = offset + stall_from + stall_s
            end = int(np.searchsorted(t, stall_from + stall_s, side="right"))
            while k < end:
                sl = slice(k, min(end, k + int(0.1 * RATE)))
                n = t[sl].size
                al.add(SampleBatch("pelvis", t[sl], q[sl], np.full(n, now)))
                k += n
            for j in range(k, t.size):
                al.add(SampleBatch("pelvis", t[j : j + 1], q[j : j + 1], t[j : j + 1] + offset))
            k = t.size
        out = al.pull()
        if out is not None:
            frames.append(out)
    assert al._tracks["pelvis"].resets == 0
    present = np.concatenate([f.present["pelvis"] for f in frames])
    times = np.concatenate([f.time_s for f in frames])
    assert present.all(), f"{(~present).sum()} grid times missing"
    assert np.allclose(np.diff(times), period)
    assert al.max_latency_s == pytest.approx(stall_s, abs=0.02)
