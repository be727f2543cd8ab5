"""Serial-port drivers: serial-text (one port, many sensors), Xsens MTi and WitMotion
(one sensor per port). pyserial, one reader thread per port, decoders from
:mod:`gaitdash.devices.decoders`.

Each reader thread

1. reads what the port has (``serial.Serial(port, baudrate, timeout=0.05)``: it wakes at
   least every 50 ms, so ``close()`` and staleness checks are prompt);
2. feeds the bytes to the port's decoder and turns the frames into one
   :class:`~gaitdash.devices.base.SampleBatch` per sensor (device time to seconds,
   quaternions checked and normalised), then calls ``on_samples``;
3. calls ``on_status`` when a sensor connects or goes quiet (no sample for 0.5 s), and
   every second while streaming;
4. when the port fails (unplugged: pyserial raises ``SerialException``/``OSError``), marks
   its sensors disconnected at once (``on_status``), records a :class:`DeviceLost` in
   ``last_error`` and tries to reopen the same path every 0.25 s; when it opens again the
   decoder's partial frame is dropped and the device clock is re-based so ``time_s`` keeps
   increasing.

``open()`` opens every port before it returns and raises :class:`DeviceOpenError` if one
cannot be opened (not found, busy, no permission); reconnecting is for ports that go away
later.
"""

from __future__ import annotations

import errno
import math
import threading
import time
from typing import ClassVar

import numpy as np
import serial

from ..core.segments import SENSORS
from .base import (
    Device,
    DeviceConfigError,
    DeviceLost,
    DeviceOpenError,
    Option,
    SampleBatch,
    SensorStatus,
    check_sensor_names,
    join,
    log,
)
from .decoders import Decoder, MtiDecoder, TextDecoder, WitmotionDecoder
from .tracking import SensorTracker

READ_TIMEOUT_S = 0.05
RECONNECT_INTERVAL_S = 0.25
STATUS_INTERVAL_S = 1.0
#: quaternions whose norm is further than this from 1 are counted as bad frames
NORM_TOLERANCE = 0.1
#: a device clock that goes back by more than this restarted (power cycle, reset)
CLOCK_RESTART_S = 1.0
_NAN3 = (math.nan, math.nan, math.nan)


def open_serial(port: str, baudrate: int) -> serial.Serial:
    """``serial.Serial(port, baudrate, timeout=0.05, exclusive=True)``; failures as
    DeviceOpenError in words. ``exclusive`` (an advisory lock) makes a second reader of the
    same port, which would steal half of its bytes, fail with "busy" instead."""
    try:
        return serial.Serial(port, baudrate, timeout=READ_TIMEOUT_S, exclusive=True)
    except (serial.SerialException, OSError) as exc:
        code = getattr(exc, "errno", None)
        if code in (errno.ENOENT, errno.ENODEV, errno.ENXIO):
            msg = f"port {port} not found: is the receiver plugged in?"
        elif code in (errno.EACCES, errno.EPERM):
            msg = (
                f"no permission to open port {port}: add this user to the 'dialout' group "
                "and log in again"
            )
        elif code in (errno.EBUSY, errno.EAGAIN, errno.EWOULDBLOCK):
            msg = f"port {port} is busy: is another program using it?"
        else:
            msg = f"cannot open port {port}: {exc}"
        raise DeviceOpenError(msg) from None
    except ValueError as exc:
        raise DeviceOpenError(f"cannot open port {port}: {exc}") from None


def _close_quietly(ser) -> None:
    """Close a port that may already be gone (closing a vanished port can fail)."""
    try:
        ser.close()
    except (serial.SerialException, OSError) as exc:
        log.debug("closing %s: %s", ser.port, exc)


class DeviceClock:
    """Device ticks -> seconds that always increase.

    Unwraps a counter of ``modulus`` ticks, drops duplicates and small steps back (returns
    None), and survives a restart (a step back of more than :data:`CLOCK_RESTART_S`, or
    :meth:`resume` after a reconnect) by continuing from the last time.
    """

    def __init__(self, tick_s: float, modulus: int | None = None, nominal_dt_s: float = 0.01):
        self.tick_s = tick_s
        self.modulus = modulus
        self.nominal_dt_s = nominal_dt_s
        self._raw: float | None = None
        self._s: float | None = None
        self._resume_gap: float | None = None
        self.restarts = 0

    def resume(self, gap_s: float) -> None:
        """The next tick follows a reconnect ``gap_s`` seconds (host time) after the last one."""
        if self._s is not None:
            self._resume_gap = gap_s

    def seconds(self, raw: float) -> float | None:
        if self._raw is None:
            self._raw, self._s = raw, raw * self.tick_s
            return self._s
        s = self._s
        assert s is not None  # set together with _raw
        if self._resume_gap is not None:
            self._s = s + max(self._resume_gap, self.nominal_dt_s)
            self._raw, self._resume_gap = raw, None
            return self._s
        d = raw - self._raw
        if self.modulus:
            if d < -self.modulus / 2:
                d += self.modulus
            elif d > self.modulus / 2:
                d -= self.modulus
        step = d * self.tick_s
        if step <= 0:
            if step > -CLOCK_RESTART_S:
                return None  # duplicate or out of order
            self.restarts += 1
            step = self.nominal_dt_s
        self._raw = raw
        self._s = s + step
        return self._s


class _Port:
    """One serial port: path, its sensors, decoder, handle, thread and per-port state."""

    def __init__(self, path: str, sensors: list[str], decoder: Decoder):
        self.path = path
        self.sensors = sensors
        self.decoder = decoder
        self.serial: serial.Serial | None = None
        self.thread: threading.Thread | None = None
        self.bad_seen = 0
        self.state: dict = {}
        self.last_data: float | None = None


class _SerialDevice(Device):
    """Ports, reader threads, reconnects and trackers; subclasses decode and group frames."""

    #: whether samples carry a device clock (latency can then be estimated)
    DEVICE_CLOCK = True

    def __init__(self, **options):
        super().__init__(**options)
        baud = self.options.get("baudrate")
        if baud is not None and not 50 <= baud <= 4_000_000:
            raise DeviceConfigError(f"baudrate must be between 50 and 4000000, got {baud}")
        sampling_rate_hz = self.options.get("sampling_rate_hz")
        if sampling_rate_hz is not None and not 1 <= sampling_rate_hz <= 2000:
            raise DeviceConfigError(
                f"sampling_rate_hz must be between 1 and 2000, got {sampling_rate_hz:g}"
            )
        self._stop_event = threading.Event()
        self._ports: dict[str, _Port] = {}
        self._port_of: dict[str, str] = {}
        self._configure()
        self._trackers = {
            s: SensorTracker(
                s,
                port=self._port_of[s],
                sampling_rate_hz=sampling_rate_hz,
                device_clock=self.DEVICE_CLOCK,
            )
            for s in self.sensors
        }
        for tr in self._trackers.values():
            tr.port_lost("not open")

    # -- Device API --
    @property
    def sensors(self) -> list[str]:
        return [s for s in SENSORS if s in self._port_of]

    def ports(self) -> dict[str, str]:
        return {s: self._port_of[s] for s in self.sensors}

    def status(self) -> list[SensorStatus]:
        now = time.monotonic()
        return [self._trackers[s].snapshot(now) for s in self.sensors]

    def describe(self) -> dict:
        d = super().describe()
        d["decoders"] = {p.path: p.decoder.counters() for p in self._ports.values()}
        return d

    def _start(self) -> None:
        self._stop_event.clear()
        opened = []
        try:
            for path in self._port_paths():
                opened.append((path, open_serial(path, self.options["baudrate"])))
        except DeviceOpenError:
            for _, ser in opened:
                ser.close()
            raise
        now = time.monotonic()
        self._ports = {}
        for path, ser in opened:
            p = _Port(
                path, [s for s in self.sensors if self._port_of[s] == path], self._new_decoder()
            )
            p.serial = ser
            self._ports[path] = p
            self._connected(p, now, first=True)
        for p in self._ports.values():
            p.thread = threading.Thread(
                target=self._read_loop,
                args=(p,),
                daemon=True,
                name=f"gaitdash-{self.NAME}-{p.path}",
            )
            p.thread.start()

    def _stop(self) -> None:
        self._stop_event.set()
        for p in self._ports.values():
            join(p.thread)
            p.thread = None
        for s in self.sensors:
            self._trackers[s].port_lost("closed")

    # -- the reader thread --
    def _read_loop(self, p: _Port) -> None:
        last_status = time.monotonic()
        try:
            while not self._stop_event.is_set():
                now = time.monotonic()
                if p.serial is None:
                    self._reconnect(p)
                else:
                    data = self._read(p, p.serial)
                    now = time.monotonic()
                    if data:
                        p.last_data = now
                        try:
                            self._handle(p, p.decoder.feed(data), now)
                        except Exception:  # a driver bug must not end the thread
                            log.exception("decoding data from %s failed", p.path)
                        bad = p.decoder.bad_frames
                        if bad > p.bad_seen:
                            for s in p.sensors:
                                self._trackers[s].record_bad(bad - p.bad_seen, now)
                            p.bad_seen = bad
                for s in p.sensors:
                    st = self._trackers[s].changed(now)
                    if st is not None:
                        self._emit_status(st)
                if now - last_status >= STATUS_INTERVAL_S:
                    last_status = now
                    for s in p.sensors:
                        self._emit_status(self._trackers[s].snapshot(now))
        finally:
            if p.serial is not None:
                _close_quietly(p.serial)
                p.serial = None

    def _read(self, p: _Port, ser: serial.Serial) -> bytes:
        """What port ``p`` (open as ``ser``) has; on a lost port: b"" and ``p.serial`` None."""
        try:
            waiting = ser.in_waiting
            data = ser.read(waiting if waiting > 0 else 1)
            if data:
                more = ser.in_waiting
                if more:
                    data += ser.read(more)
            return data
        except (serial.SerialException, OSError) as exc:
            names = ", ".join(p.sensors)
            lost = DeviceLost(
                f"port {p.path} ({names}) was disconnected: waiting for it to come "
                "back (check the cable or plug the receiver back in)"
            )
            log.warning("%s (%s)", lost, exc)
            self.last_error = lost
            _close_quietly(ser)
            p.serial = None
            for s in p.sensors:
                self._trackers[s].port_lost(str(lost))
            return b""

    def _reconnect(self, p: _Port) -> None:
        if self._stop_event.wait(RECONNECT_INTERVAL_S):
            return
        try:
            p.serial = open_serial(p.path, self.options["baudrate"])
        except DeviceOpenError as exc:
            msg = str(exc) + " (reconnecting)"
            for s in p.sensors:
                self._trackers[s].port_lost(msg)
            return
        log.info("port %s is back", p.path)
        self._connected(p, time.monotonic(), first=False)

    def _connected(self, p: _Port, now: float, first: bool) -> None:
        p.decoder.reset()
        gap = None if first or p.last_data is None else now - p.last_data
        self._port_opened(p, gap)
        for s in p.sensors:
            self._trackers[s].port_opened(now)
            if not first:
                self._trackers[s].restart_clock()

    # -- helpers for subclasses --
    def _deliver(
        self,
        sensor: str,
        times: list[float],
        quats: list,
        now: float,
        gyro: list | None = None,
        dropped: int | None = None,
        acc: list | None = None,
    ) -> None:
        """Check and normalise quaternions, then one batch to the tracker and on_samples.

        ``gyro`` (rad/s) and ``acc`` (m/s²): one 3-tuple or None per sample (None: that
        sample had none, a NaN row); a batch without any becomes ``None``.
        Plain Python on purpose: a batch is a handful of samples, and numpy calls on tiny
        arrays cost more than this loop (it runs for every read of every port).
        """
        if not times:
            return
        rates = gyro if gyro is not None and any(g is not None for g in gyro) else None
        forces = acc if acc is not None and any(a is not None for a in acc) else None
        ts, qs, gs, accs = [], [], [], []
        bad = 0
        for i, (w, x, y, z) in enumerate(quats):
            norm = math.sqrt(w * w + x * x + y * y + z * z)
            if not abs(norm - 1.0) <= NORM_TOLERANCE:  # also catches NaN
                bad += 1
                continue
            ts.append(times[i])
            qs.append((w / norm, x / norm, y / norm, z / norm))
            if rates is not None:
                gs.append(rates[i] if rates[i] is not None else _NAN3)
            if forces is not None:
                accs.append(forces[i] if forces[i] is not None else _NAN3)
        if bad:
            self._trackers[sensor].record_bad(bad, now)
        if not ts:
            return
        batch = SampleBatch(
            sensor,
            np.array(ts, dtype=float),
            np.array(qs, dtype=float),
            np.full(len(ts), now),
            np.array(gs, dtype=float) if rates is not None else None,
            np.array(accs, dtype=float) if forces is not None else None,
        )
        self._trackers[sensor].record(batch, dropped=dropped)
        self._emit_samples(batch)

    # -- for subclasses --
    def _configure(self) -> None:
        """Validate the port options; fill ``self._port_of`` (sensor -> port path)."""
        raise NotImplementedError

    def _port_paths(self) -> list[str]:
        return list(dict.fromkeys(self._port_of[s] for s in self.sensors))

    def _new_decoder(self) -> Decoder:
        raise NotImplementedError

    def _port_opened(self, p: _Port, gap_s: float | None) -> None:
        """Reset per-port state after (re)opening; ``gap_s`` since the last data, if any."""

    def _handle(self, p: _Port, frames: list, now: float) -> None:
        raise NotImplementedError


def _ports_option(driver: str, ports: dict | None) -> dict[str, str]:
    if not ports:
        raise DeviceConfigError(
            f"the {driver} driver needs the option 'ports': one serial port per sensor, "
            "e.g. ports={'pelvis': '/dev/ttyUSB0', 'right_thigh': '/dev/ttyUSB1'}"
        )
    check_sensor_names(list(ports), "ports")
    out = {}
    for sensor, path in ports.items():
        if not isinstance(path, str) or not path.strip():
            raise DeviceConfigError(
                f"the port of {sensor} must be a device path such as /dev/ttyUSB0, got {path!r}"
            )
        out[sensor] = path.strip()
    paths = list(out.values())
    dup = next((x for x in paths if paths.count(x) > 1), None)
    if dup:
        raise DeviceConfigError(
            f"port {dup} is given for more than one sensor; the {driver} "
            "driver reads one sensor per port"
        )
    return out


# --- serial-text ----------------------------------------------------------------------------
class SerialTextDevice(_SerialDevice):
    """A microcontroller bridge sending ``$Q,<sensor>,<t_ms>,w,x,y,z*HH`` lines (one port),
    each optionally preceded by a ``$G`` (rad/s) and a ``$A`` (m/s²) line of the same time."""

    NAME = "serial-text"
    OPTIONS: ClassVar[dict[str, Option]] = {
        "port": Option(
            str, None, "serial port of the bridge, e.g. /dev/ttyUSB0 or /dev/ttyACM0", required=True
        ),
        "baudrate": Option(int, 115200, "baud rate (ignored by USB CDC bridges)"),
        "map": Option(
            dict,
            None,
            "sensor id -> segment name, e.g. {'0': 'pelvis'}; default 0..6 = " + ", ".join(SENSORS),
        ),
        "sensors": Option(list, None, "segments to expect (default: the map's, else all seven)"),
        "sampling_rate_hz": Option(float, 100.0, "nominal rate per sensor (drop counting)"),
    }

    def _configure(self) -> None:
        o = self.options
        raw_map = o["map"] if o["map"] is not None else {str(i): s for i, s in enumerate(SENSORS)}
        self._id_map: dict[str, str] = {}
        for key, name in raw_map.items():
            key = str(key).strip()
            if not key or not key.replace("_", "").isalnum():
                raise DeviceConfigError(f"sensor id {key!r} in map must be a number or a word")
            check_sensor_names([name], f"map (id {key})")
            self._id_map[key] = name
        if o["sensors"] is not None:
            wanted = check_sensor_names(o["sensors"], "sensors")
            if not wanted:
                raise DeviceConfigError("the sensors option lists no sensor")
        elif o["map"] is not None:
            wanted = check_sensor_names(list(self._id_map.values()), "map")
        else:
            wanted = list(SENSORS)
        port = o["port"].strip()
        if not port:
            raise DeviceConfigError("the port option is empty; give the bridge's serial port")
        self._port_of = {s: port for s in wanted}

    def _new_decoder(self) -> Decoder:
        return TextDecoder()

    def _port_opened(self, p: _Port, gap_s: float | None) -> None:
        clocks = p.state.setdefault("clocks", {})
        for s in p.sensors:
            if s not in clocks:
                clocks[s] = DeviceClock(0.001, 2**32, 1.0 / self.options["sampling_rate_hz"])
            elif gap_s is not None:
                clocks[s].resume(gap_s)
        p.state["gyro"] = {}
        p.state["acc"] = {}
        p.state.setdefault("unknown", set())

    def _resolve(self, sensor_id: str) -> str | None:
        if sensor_id in SENSORS:
            return sensor_id
        return self._id_map.get(sensor_id.lstrip("0") or "0", self._id_map.get(sensor_id))

    def _handle(self, p: _Port, frames: list, now: float) -> None:
        clocks, pending, pending_acc = p.state["clocks"], p.state["gyro"], p.state["acc"]
        out: dict[str, tuple[list, list, list, list]] = {}
        for f in frames:
            sensor = self._resolve(f.sensor)
            if sensor is None or sensor not in clocks:
                self._unknown(p, f.sensor, sensor)
                continue
            if f.kind == "G":
                pending[sensor] = (f.t_ms, f.values)
                continue
            if f.kind == "A":
                pending_acc[sensor] = (f.t_ms, f.values)
                continue
            t = clocks[sensor].seconds(f.t_ms)
            if t is None:
                self._trackers[sensor].record_bad(1, now)  # duplicate or out-of-order time
                continue
            g = pending.pop(sensor, None)
            a = pending_acc.pop(sensor, None)
            ts, qs, gs, accs = out.setdefault(sensor, ([], [], [], []))
            ts.append(t)
            qs.append(f.values)
            gs.append(g[1] if g is not None and g[0] == f.t_ms else None)
            accs.append(a[1] if a is not None and a[0] == f.t_ms else None)
        for sensor, (ts, qs, gs, accs) in out.items():
            self._deliver(sensor, ts, qs, now, gs, acc=accs)

    def _unknown(self, p: _Port, raw: str, sensor: str | None) -> None:
        seen = p.state["unknown"]
        if raw in seen:
            return
        seen.add(raw)
        if sensor is None:
            note = f"lines for unknown sensor id '{raw}' are ignored (add it to the map option)"
        else:
            note = f"lines for {sensor} are ignored (not in the sensors option)"
        log.info("%s: %s", p.path, note)
        for s in p.sensors:
            self._trackers[s].note = note


# --- Xsens MTi ------------------------------------------------------------------------------
class XsensMtiDevice(_SerialDevice):
    """Xsens MTi sensors in measurement mode sending MTData2, one sensor per port.

    The driver only listens: configure the MTi (MT Manager) to output the quaternion
    (0x2010, float32, ENU), and preferably the packet counter, sample time fine, rate of
    turn (0x8020) and acceleration (0x4020: specific force, for stride length and speed).
    Time comes from SampleTimeFine (10 kHz), else the packet counter at ``sampling_rate_hz``,
    else host receipt time.
    """

    NAME = "xsens-mti"
    OPTIONS: ClassVar[dict[str, Option]] = {
        "ports": Option(
            dict, None, "sensor -> serial port, e.g. {'pelvis': '/dev/ttyUSB0'}", required=True
        ),
        "baudrate": Option(int, 115200, "baud rate set in the MTi (115200 by default)"),
        "sampling_rate_hz": Option(
            float, 100.0, "output rate set in the MTi (time base when SampleTimeFine is not sent)"
        ),
    }

    def _configure(self) -> None:
        self._port_of = _ports_option(self.NAME, self.options["ports"])

    def _new_decoder(self) -> Decoder:
        return MtiDecoder()

    def _port_opened(self, p: _Port, gap_s: float | None) -> None:
        dt = 1.0 / self.options["sampling_rate_hz"]
        st = p.state
        if "stf" not in st:
            st["stf"] = DeviceClock(1e-4, 2**32, dt)
            st["counter_clock"] = DeviceClock(dt, 2**16, dt)
            st["host_clock"] = DeviceClock(1.0, None, dt)
        elif gap_s is not None:
            for k in ("stf", "counter_clock", "host_clock"):
                st[k].resume(gap_s)
        st["counter"] = None  # the MTi restarts its packet counter when powered again

    def _handle(self, p: _Port, frames: list, now: float) -> None:
        sensor = p.sensors[0]
        st = p.state
        tr = self._trackers[sensor]
        ts, qs, gs, accs = [], [], [], []
        dropped = 0
        for m in frames:
            if m.quaternion is None:
                tr.note = (
                    "the MTi sends no quaternion: set its output to orientation as a "
                    "quaternion (float32, ENU) in MT Manager"
                )
                continue
            if m.packet_counter is not None:
                if st["counter"] is not None:
                    gap = (m.packet_counter - st["counter"] - 1) % 65536
                    dropped += gap if gap < 32768 else 0
                st["counter"] = m.packet_counter
            if m.sample_time_fine is not None:
                t = st["stf"].seconds(m.sample_time_fine)
            elif m.packet_counter is not None:
                t = st["counter_clock"].seconds(m.packet_counter)
            else:
                t = st["host_clock"].seconds(now)
            if t is None:
                tr.record_bad(1, now)
                continue
            tr.note = None
            ts.append(t)
            qs.append(m.quaternion)
            gs.append(m.rate_of_turn)
            accs.append(m.acceleration)
        self._deliver(
            sensor,
            ts,
            qs,
            now,
            gs,
            dropped=dropped if st["counter"] is not None else None,
            acc=accs,
        )


# --- WitMotion ------------------------------------------------------------------------------
class WitmotionDecoderState:
    """The gyro and acceleration frames waiting for the next quaternion frame."""

    __slots__ = ("acc", "gyro")

    def __init__(self):
        self.gyro = None
        self.acc = None


class WitmotionDevice(_SerialDevice):
    """WitMotion WT901-family sensors (0x55 frames), one sensor per port.

    These frames carry no device time: samples are stamped with the host receipt time,
    spread back by the nominal interval when several arrive in one read (so a burst after
    a USB delay keeps its spacing). Latency cannot be estimated (status shows None) and
    drops are estimated from arrival gaps only. Set the sensor (WitMotion's tool) to output
    quaternion (and angular velocity and acceleration) at ``sampling_rate_hz``; 100 Hz needs
    115200 baud.
    """

    NAME = "witmotion"
    DEVICE_CLOCK = False
    OPTIONS: ClassVar[dict[str, Option]] = {
        "ports": Option(
            dict, None, "sensor -> serial port, e.g. {'pelvis': '/dev/ttyUSB0'}", required=True
        ),
        "baudrate": Option(int, 115200, "baud rate set in the sensor (factory default 9600)"),
        "sampling_rate_hz": Option(float, 100.0, "output rate set in the sensor"),
    }

    def _configure(self) -> None:
        self._port_of = _ports_option(self.NAME, self.options["ports"])
        self._t0 = time.monotonic()

    def _new_decoder(self) -> Decoder:
        return WitmotionDecoder()

    def _port_opened(self, p: _Port, gap_s: float | None) -> None:
        p.state["wit"] = WitmotionDecoderState()
        p.state.setdefault("last_t", None)

    def _handle(self, p: _Port, frames: list, now: float) -> None:
        sensor = p.sensors[0]
        st: WitmotionDecoderState = p.state["wit"]
        qs, gs, accs = [], [], []
        for f in frames:
            if f.kind == "gyro":
                st.gyro = f.values
            elif f.kind == "acc":
                st.acc = f.values
            else:
                qs.append(f.values)
                gs.append(st.gyro)
                accs.append(st.acc)
                st.gyro = st.acc = None
        if not qs:
            return
        dt = 1.0 / self.options["sampling_rate_hz"]
        host = now - self._t0
        k = len(qs)
        ts = [host - (k - 1 - i) * dt for i in range(k)]
        last = p.state["last_t"]
        if last is not None:  # keep increasing (a burst right after the previous read)
            for i in range(k):
                ts[i] = max(last + 0.25 * dt, ts[i])
                last = ts[i]
        p.state["last_t"] = ts[-1]
        self._deliver(sensor, ts, qs, now, gs, acc=accs)
