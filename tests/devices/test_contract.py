"""One contract, every driver: simulator, replay, and the three serial drivers over real ptys.

A driver passes when it opens, delivers batches of unit quaternions for its sensors at
about the configured rate with increasing timestamps, reports rates in its status, stops
its thread(s) promptly on close() (twice is fine), and rejects bad options with
DeviceConfigError. No mocks: real threads, real pseudo-terminals, real bytes.
"""

import threading
import time
from typing import ClassVar

import numpy as np
import pytest
from gaitdash.core.segments import SENSORS
from gaitdash.devices import (
    DeviceConfigError,
    DeviceOpenError,
    SensorStatus,
    create_device,
    driver_class,
)
from gaitdash.devices.emulators import DeviceEmulator, driver_options, make_ports

#: emulator, reader and engine share this process: no long pause of the collector
pytestmark = pytest.mark.usefixtures("steady_heap")

STREAM_S = 1.2


class StreamingContract:
    """What a device does once created with ``options``: streaming at its rate, describe,
    open twice, reopen. Run for every configuration worth streaming (e.g. each rate)."""

    driver: str
    sampling_rate_hz = 100.0
    sensors: ClassVar[list[str]] = list(SENSORS)
    has_latency = True

    @pytest.fixture
    def options(self, tmp_path):
        """Options to create the device with; serial drivers start an emulator here."""
        raise NotImplementedError

    def test_streams_unit_quaternions_at_rate_and_closes_promptly(self, options, sink):
        dev = create_device(self.driver, **options)
        assert dev.sensors == self.sensors
        assert not dev.is_open
        threads_before = threading.active_count()
        t_open = time.monotonic()
        dev.open(sink.on_samples, sink.on_status)
        assert dev.is_open
        time.sleep(STREAM_S)
        statuses = dev.status()
        elapsed = time.monotonic() - t_open
        t0 = time.monotonic()
        dev.close()
        close_s = time.monotonic() - t0
        assert close_s < 0.5, f"close() took {close_s:.3f} s"
        n_after_close = sink.count()
        time.sleep(0.15)
        assert sink.count() == n_after_close, "callbacks after close()"
        assert threading.active_count() <= threads_before
        dev.close()  # idempotent
        assert not dev.is_open

        # batches: one sensor each, for exactly the configured sensors
        assert {b.sensor for b in sink.batches} == set(self.sensors)
        for s in self.sensors:
            bs = sink.of(s)
            q = np.concatenate([b.quaternions for b in bs])
            assert q.shape[1] == 4
            assert np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-6)
            t = np.concatenate([b.time_s for b in bs])
            assert np.all(np.diff(t) > 0), f"{s}: time_s does not increase"
            rec = np.concatenate([b.received_s for b in bs])
            assert np.all(np.diff(rec) >= 0)
            assert rec[0] >= t_open - 0.01
            for b in bs:
                assert b.gyro_rad_s is None or b.gyro_rad_s.shape == (len(b), 3)
            # about the configured rate, by count and by device time
            assert t.size / elapsed == pytest.approx(self.sampling_rate_hz, rel=0.2), s
            assert 1.0 / np.median(np.diff(t)) == pytest.approx(self.sampling_rate_hz, rel=0.1), s

        # status: connected, rates measured, numbers that make sense
        assert [st.sensor for st in statuses] == self.sensors
        for st in statuses:
            assert isinstance(st, SensorStatus)
            assert st.connected, st
            assert st.measured_rate_hz == pytest.approx(self.sampling_rate_hz, rel=0.2), st
            assert st.samples > 0.7 * self.sampling_rate_hz * STREAM_S
            assert st.bad_frames == 0, st
            assert st.last_sample_age_s is not None and st.last_sample_age_s < 0.2
            assert "receiving" in st.message
            if self.has_latency:
                assert st.latency_ms is not None and 0 <= st.latency_ms < 100, st
        # on_status told us every sensor connected
        for s in self.sensors:
            assert any(st.sensor == s and st.connected for _, st in sink.statuses), s
        after = dev.status()
        assert all(not st.connected for st in after)

    def test_states_the_rate_it_streams_at(self, options):
        """The session aligns and stores on the device's own rate: it must state it."""
        assert create_device(self.driver, **options).sampling_rate_hz == pytest.approx(
            self.sampling_rate_hz
        )

    def test_describe_open_twice_and_close_unopened(self, options, sink):
        dev = create_device(self.driver, **options)
        dev.close()  # never opened: nothing to do
        d = dev.describe()
        assert d["driver"] == self.driver and d["sensors"] == self.sensors
        assert set(d["options"]) == set(type(dev).OPTIONS)
        assert all(not st.connected for st in dev.status())
        dev.open(sink.on_samples)
        try:
            with pytest.raises(DeviceOpenError):
                dev.open(sink.on_samples)
        finally:
            dev.close()
        # a closed device opens again
        n = sink.count()
        dev.open(sink.on_samples)
        try:
            deadline = time.monotonic() + 1.0
            while sink.count() < n + 10 and time.monotonic() < deadline:
                time.sleep(0.01)
            assert sink.count() >= n + 10
        finally:
            dev.close()


class DeviceContract(StreamingContract):
    """The whole contract of a driver: streaming plus the checks of its options (once per
    driver: they do not depend on the configuration streamed)."""

    #: options that are valid in name but not in value
    bad_values: ClassVar[list[dict]] = []

    def test_unknown_option_names_itself_and_the_valid_ones(self, options):
        with pytest.raises(DeviceConfigError) as err:
            create_device(self.driver, **options, sampel_rate=100)
        msg = str(err.value)
        assert "sampel_rate" in msg and self.driver in msg
        assert all(name in msg for name in driver_class(self.driver).OPTIONS)

    def test_bad_values_raise_config_errors(self, options):
        assert self.bad_values, "a driver must list some bad option values"
        for bad in self.bad_values:
            with pytest.raises(DeviceConfigError):
                create_device(self.driver, **{**options, **bad})


class TestSimulator(DeviceContract):
    driver = "simulator"
    bad_values: ClassVar[list[dict]] = [
        {"sampling_rate_hz": 5},
        {"preset": "hopping"},
        {"noise_deg": -1},
        {"sampling_rate_hz": "fast"},
        {"seed": 1.5},
    ]

    @pytest.fixture
    def options(self):
        return {"seed": 1}


class TestSimulator250Hz(StreamingContract):
    """The simulator streamed at 250 Hz; its options are checked once, by TestSimulator."""

    driver = "simulator"
    sampling_rate_hz = 250.0

    @pytest.fixture
    def options(self):
        return {"seed": 1, "sampling_rate_hz": 250}

    def test_describe_reports_the_rate(self, options):
        dev = create_device(self.driver, **options)
        assert dev.describe()["options"]["sampling_rate_hz"] == 250


class TestReplay(DeviceContract):
    driver = "replay"
    bad_values: ClassVar[list[dict]] = [
        {"speed": 0},
        {"speed": 1000},
        {"path": "/nonexistent/walk.csv"},
        {"loop": "maybe"},
    ]

    @pytest.fixture
    def options(self, recording_csv):
        return {"path": str(recording_csv)}


class _SerialContract(DeviceContract):
    protocol: str

    @pytest.fixture
    def options(self, tmp_path):
        ports = make_ports(self.protocol, self.sensors, link_dir=tmp_path)
        emu = DeviceEmulator(
            self.protocol,
            ports,
            sensors=self.sensors,
            seed=2,
            sampling_rate_hz=self.sampling_rate_hz,
        )
        emu.start()
        yield driver_options(self.protocol, ports)
        emu.close()


class TestSerialText(_SerialContract):
    driver = protocol = "serial-text"
    bad_values: ClassVar[list[dict]] = [
        {"baudrate": 0},
        {"map": {"0": "knee"}},
        {"sensors": ["pelvis", "elbow"]},
        {"map": "pelvis"},
        {"port": ""},
    ]


class TestXsensMti(_SerialContract):
    driver = protocol = "xsens-mti"
    bad_values: ClassVar[list[dict]] = [
        {"ports": {}},
        {"ports": {"knee": "/dev/ttyUSB0"}},
        {"ports": {"pelvis": "/dev/ttyUSB0", "right_thigh": "/dev/ttyUSB0"}},
        {"sampling_rate_hz": 0},
        {"ports": "/dev/ttyUSB0"},
    ]


class TestWitmotion(_SerialContract):
    driver = protocol = "witmotion"
    has_latency = False  # no device clock in WitMotion frames
    bad_values: ClassVar[list[dict]] = [
        {"ports": None},
        {"baudrate": -9600},
        {"ports": {"pelvis": 3}},
    ]
