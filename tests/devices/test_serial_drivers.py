"""Serial drivers over real ptys: unplug/replug, silent sensors, damage, ids, open errors."""

import os
import time

import numpy as np
import pytest
from gaitdash.devices import DeviceOpenError, create_device
from gaitdash.devices.decoders import (
    MtiDecoder,
    TextDecoder,
    WitmotionDecoder,
    XbusDecoder,
    XbusMessage,
)
from gaitdash.devices.emulators import (
    DeviceEmulator,
    PtyPair,
    driver_options,
    encode_mti_sample,
    encode_text_gyro,
    encode_text_quaternion,
    encode_wit_gyro,
    encode_wit_quaternion,
    encode_xbus,
    make_ports,
)
from gaitdash.devices.serial_drivers import DeviceClock

from tests.helpers.devtest import wait_for

#: emulator, reader and engine share this process: no long pause of the collector
pytestmark = pytest.mark.usefixtures("steady_heap")

TWO = ["pelvis", "right_thigh"]


def _setup(protocol, tmp_path, sensors=TWO, **emu_kw):
    ports = make_ports(protocol, sensors, link_dir=tmp_path)
    emu = DeviceEmulator(
        protocol, ports, sampling_rate_hz=100, sensors=sensors, seed=4, **emu_kw
    ).start()
    opts = driver_options(protocol, ports)
    if protocol == "serial-text":
        opts["sensors"] = sensors
    return ports, emu, opts


@pytest.mark.parametrize("protocol", ["serial-text", "xsens-mti", "witmotion"])
def test_unplug_shows_disconnected_within_1s_and_replug_reconnects(protocol, tmp_path, sink):
    ports, emu, opts = _setup(protocol, tmp_path)
    key = "bridge" if protocol == "serial-text" else "pelvis"
    link = ports[key].link
    dev = create_device(protocol, **opts)
    dev.open(sink.on_samples, sink.on_status)
    try:
        assert wait_for(lambda: all(st.connected for st in dev.status()), 1.0)
        before = sink.count("pelvis")
        t_unplug = time.monotonic()
        emu.unplug(key)
        t_lost = sink.wait_status("pelvis", False, 1.0, since=t_unplug)
        assert t_lost is not None, "no disconnected status within 1 s"
        assert t_lost - t_unplug < 1.0
        st = sink.last_status("pelvis")
        assert "disconnected" in st.message or "not found" in st.message, st.message
        assert dev.last_error is not None and "was disconnected" in str(dev.last_error)
        if protocol != "serial-text":  # the other sensor's own port is fine
            assert dev.status()[1].connected
        kept = sink.count("pelvis")
        assert kept >= before  # what was delivered stays delivered
        # the link now dangles: reopen attempts fail with "not found" (the first one within
        # the reconnect loop's period; a busy machine may delay it, so wait rather than sleep)
        assert wait_for(lambda: "not found" in dev.status()[0].message, 3.0), dev.status()[0]
        t_plug = time.monotonic()
        emu.plug(key, PtyPair(link))  # a new pty behind the same path: replug
        t_back = sink.wait_status("pelvis", True, 2.0, since=t_plug)
        assert t_back is not None, "did not reconnect"
        assert wait_for(lambda: sink.count("pelvis") > kept + 20, 1.0)
        t = sink.times("pelvis")
        assert np.all(np.diff(t) > 0), "time_s must keep increasing across the replug"
        assert dev.status()[0].connected
    finally:
        dev.close()
        emu.close()


def test_a_silent_sensor_shows_disconnected_and_comes_back(tmp_path, sink):
    _, emu, opts = _setup("serial-text", tmp_path, sensors=["pelvis", "left_foot"])
    dev = create_device("serial-text", **opts)
    dev.open(sink.on_samples, sink.on_status)
    try:
        assert wait_for(lambda: all(st.connected for st in dev.status()), 1.0)
        t_mute = time.monotonic()
        emu.mute("left_foot")
        t_lost = sink.wait_status("left_foot", False, 1.0, since=t_mute)
        assert t_lost is not None and t_lost - t_mute < 1.0
        foot, pelvis = dev.status()[1], dev.status()[0]
        assert not foot.connected and pelvis.connected
        assert "no data from left_foot" in foot.message
        emu.mute("left_foot", False)
        assert sink.wait_status("left_foot", True, 1.0, since=t_lost) is not None
    finally:
        dev.close()
        emu.close()


@pytest.mark.parametrize(
    "protocol,junk",
    [
        ("serial-text", b"\x00\xffnoise$Q,0,1000,1,0,0,0*00\r\n$Q,pelvis,12"),
        ("xsens-mti", b"\x01\xfa\xff\x36\x05\x20\x10\x10\x00\x00\x00\x00"),
        ("witmotion", b"\x55\x59\x00\x40\x00\x40\x00\xc0\x00\x40\x00\x33"),
    ],
)
def test_damaged_bytes_are_counted_and_the_stream_goes_on(protocol, junk, tmp_path, sink):
    _, emu, opts = _setup(protocol, tmp_path, sensors=["pelvis"])
    key = "bridge" if protocol == "serial-text" else "pelvis"
    dev = create_device(protocol, **opts)
    dev.open(sink.on_samples, sink.on_status)
    try:
        assert wait_for(lambda: dev.status()[0].connected, 1.0)
        emu.inject(key, junk)
        assert wait_for(lambda: dev.status()[0].bad_frames >= 1, 1.0), dev.describe()
        n = sink.count("pelvis")
        assert wait_for(lambda: sink.count("pelvis") > n + 10, 1.0)
        st = dev.status()[0]
        assert st.connected and "damaged frames" in st.message
    finally:
        dev.close()
        emu.close()


def test_serial_text_integer_ids_and_map(tmp_path, sink):
    # ids 0..6 in SENSORS order are the default map; a custom map renames them
    ports = make_ports("serial-text", link_dir=tmp_path)
    emu = DeviceEmulator(
        "serial-text",
        ports,
        sampling_rate_hz=100,
        sensors=["pelvis", "left_foot"],
        ids={"pelvis": "7", "left_foot": "12"},
    ).start()
    dev = create_device(
        "serial-text", port=ports["bridge"].path, map={7: "pelvis", "12": "left_foot"}
    )
    assert dev.sensors == ["pelvis", "left_foot"]
    dev.open(sink.on_samples, sink.on_status)
    try:
        assert wait_for(lambda: sink.count("pelvis") > 20 and sink.count("left_foot") > 20, 1.5)
        g = np.concatenate([b.gyro_rad_s for b in sink.of("pelvis")])
        assert np.isfinite(g).all()  # the $G lines were paired with their $Q lines
    finally:
        dev.close()
        emu.close()


def test_serial_text_unknown_id_is_reported(tmp_path, sink):
    ports = make_ports("serial-text", link_dir=tmp_path)
    emu = DeviceEmulator(
        "serial-text",
        ports,
        sampling_rate_hz=100,
        sensors=["pelvis", "left_foot"],
        ids={"pelvis": "0", "left_foot": "9"},
    ).start()
    dev = create_device("serial-text", port=ports["bridge"].path, sensors=["pelvis"])
    dev.open(sink.on_samples, sink.on_status)
    try:
        assert wait_for(lambda: "unknown sensor id '9'" in dev.status()[0].message, 1.0)
        assert {b.sensor for b in sink.batches} == {"pelvis"}
    finally:
        dev.close()
        emu.close()


def test_missing_port_fails_open_in_plain_words(tmp_path, sink):
    path = str(tmp_path / "ttyUSB9")
    dev = create_device("xsens-mti", ports={"pelvis": path})
    with pytest.raises(DeviceOpenError, match="not found: is the receiver plugged in"):
        dev.open(sink.on_samples)
    assert not dev.is_open
    # one good and one missing port: nothing is left open
    with PtyPair() as good:
        dev = create_device("witmotion", ports={"pelvis": good.path, "left_foot": path})
        with pytest.raises(DeviceOpenError, match=path):
            dev.open(sink.on_samples)
        assert not dev.is_open


def test_a_port_in_use_is_busy(sink):
    with PtyPair() as p:
        first = create_device("serial-text", port=p.path)
        first.open(sink.on_samples)
        try:
            second = create_device("xsens-mti", ports={"pelvis": p.path})
            with pytest.raises(DeviceOpenError, match="busy: is another program using it"):
                second.open(sink.on_samples)
        finally:
            first.close()
        second.open(sink.on_samples)  # free again once the first one closed
        second.close()


def test_permission_denied_is_explained(tmp_path, sink):
    if os.geteuid() == 0:
        pytest.skip("root may open anything")
    with PtyPair() as p:
        os.chmod(p.slave_name, 0o000)
        try:
            dev = create_device("serial-text", port=p.slave_name)
            with pytest.raises(DeviceOpenError, match=r"permission.*dialout"):
                dev.open(sink.on_samples)
        finally:
            os.chmod(p.slave_name, 0o620)


def test_xsens_packet_counter_gaps_are_drops(tmp_path, sink):
    with PtyPair(tmp_path / "ttyMTi") as p:
        dev = create_device("xsens-mti", ports={"pelvis": p.path})
        dev.open(sink.on_samples, sink.on_status)
        try:
            q = (1.0, 0.0, 0.0, 0.0)
            frames = b"".join(encode_mti_sample(q, c, 1000 + 100 * c) for c in (1, 2, 3, 7, 8))
            p.write(frames)
            assert wait_for(lambda: sink.count("pelvis") == 5, 1.0)
            st = dev.status()[0]
            assert st.dropped == 3
            assert np.allclose(sink.times("pelvis") - 0.1, [0.01, 0.02, 0.03, 0.07, 0.08])
        finally:
            dev.close()


def test_quaternions_far_from_unit_are_bad_frames(tmp_path, sink):
    with PtyPair() as p:
        dev = create_device("serial-text", port=p.path, sensors=["pelvis"])
        dev.open(sink.on_samples)
        try:
            p.write(
                encode_text_quaternion("pelvis", 10, (2, 0, 0, 0))
                + encode_text_quaternion("pelvis", 20, (0.999, 0, 0, 0.01))
            )
            assert wait_for(lambda: sink.count("pelvis") == 1, 1.0)
            assert dev.status()[0].bad_frames == 1
            assert np.allclose(np.linalg.norm(sink.of("pelvis")[0].quaternions), 1.0)
        finally:
            dev.close()


# --- pure pieces of the serial drivers ------------------------------------------------------
def test_device_clock_unwraps_drops_duplicates_and_restarts():
    c = DeviceClock(0.001, 2**32, 0.01)
    assert c.seconds(2**32 - 10) == pytest.approx((2**32 - 10) / 1000)
    base = c.seconds(2**32 - 10)  # duplicate
    assert base is None
    t1 = c.seconds(5)  # wrapped: 15 ms later
    assert t1 == pytest.approx((2**32 - 10) / 1000 + 0.015)
    assert c.seconds(3) is None  # small step back: out of order
    assert c.seconds(2**32 - 5) is None  # 10 ms before 5, across the wrap: out of order
    c = DeviceClock(0.001, None, 0.01)
    c.seconds(50_000)
    t_restart = c.seconds(10)  # 50 s back: restarted, continue one interval later
    assert t_restart == pytest.approx(50.01) and c.restarts == 1
    c.resume(2.5)
    assert c.seconds(999_999) == pytest.approx(52.51)
    assert c.seconds(1_000_009) == pytest.approx(52.52)


def test_encoders_round_trip_through_decoders():
    q = (0.1825742, 0.3651484, 0.5477226, 0.7302967)
    (f,) = TextDecoder().feed(encode_text_quaternion("3", 1234, q))
    assert f.sensor == "3" and f.t_ms == 1234 and f.values == pytest.approx(q, abs=1e-6)
    (g,) = TextDecoder().feed(encode_text_gyro("pelvis", 1.5, (0.1, -0.2, 3.0)))
    assert g.kind == "G" and g.t_ms == 1.5
    (m,) = MtiDecoder().feed(encode_mti_sample(q, 65535, 2**32 - 1, (0.5, 0, -0.5)))
    assert m.packet_counter == 65535 and m.sample_time_fine == 2**32 - 1
    assert m.quaternion == pytest.approx(q, abs=1e-7)
    wf = WitmotionDecoder().feed(encode_wit_gyro((1.0, -2.0, 0.0)) + encode_wit_quaternion(q))
    assert wf[0].values == pytest.approx((1.0, -2.0, 0.0), abs=2e-3)
    assert wf[1].values == pytest.approx(q, abs=1 / 32768)
    long = encode_xbus(0x99, bytes(300))
    assert long[3] == 0xFF and long[4:6] == b"\x01\x2c"
    assert XbusDecoder().feed(long + encode_xbus(0x99)) == [
        XbusMessage(0x99, bytes(300)),
        XbusMessage(0x99, b""),
    ]


@pytest.mark.parametrize(
    "protocol, acc_tol",
    [("serial-text", 6e-5), ("xsens-mti", 1e-5), ("witmotion", 16 * 9.80665 / 32768)],
)
def test_every_protocol_delivers_the_accelerometer_it_was_sent(protocol, acc_tol, tmp_path, sink):
    """The specific force written by the emulator (from GaitStream.next_imu) arrives in the
    batches' ``acc_m_s2``, sample for sample, within the wire format's precision."""
    _, emu, opts = _setup(protocol, tmp_path, sensors=["left_foot"])
    sent_q, sent_a = [], []
    encode = emu._encode

    def spy(t, quats, gyros, accs=None):
        sent_q.append(np.asarray(quats["left_foot"]))
        sent_a.append(np.asarray(accs["left_foot"]))
        return encode(t, quats, gyros, accs)

    emu._encode = spy
    dev = create_device(protocol, **opts)
    dev.open(sink.on_samples, sink.on_status)
    try:
        assert wait_for(lambda: sink.count("left_foot") > 50, 2.0)
    finally:
        dev.close()
        emu.close()
    batches = sink.of("left_foot")
    got_a = np.concatenate([b.acc_m_s2 for b in batches])
    got_g = np.concatenate([b.gyro_rad_s for b in batches])
    got_q = np.concatenate([b.quaternions for b in batches])
    q_all, a_all = np.concatenate(sent_q), np.concatenate(sent_a)
    # the driver opened after the emulator started: find its first sample among those sent
    k = int(np.argmin(np.abs(np.einsum("ij,j->i", q_all, got_q[0]) - 1.0)))
    n = min(got_a.shape[0], a_all.shape[0] - k)
    assert n > 40
    assert np.isfinite(got_g[:n]).all()
    np.testing.assert_allclose(got_a[:n], a_all[k : k + n], atol=acc_tol)
