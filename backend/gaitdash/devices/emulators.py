"""Device emulators: the simulator's walk as real bytes on pseudo-terminals.

* Encoders (pure): :func:`encode_text_quaternion`, :func:`encode_text_gyro`,
  :func:`encode_text_acc`, :func:`encode_xbus`, :func:`encode_mtdata2`,
  :func:`encode_mti_sample`, :func:`encode_wit_frame`, :func:`encode_wit_quaternion`,
  :func:`encode_wit_gyro`, :func:`encode_wit_acc`.
* :class:`PtyPair`: a pseudo-terminal in raw mode. The driver opens :attr:`PtyPair.path`
  (the slave, or a stable symlink to it), the emulator writes to the master. Closing it is
  an unplug: the driver's next read fails as with a real USB receiver, and the link goes.
  A new PtyPair with the same ``link`` is a replug.
* :class:`DeviceEmulator`: a thread that runs a :class:`~gaitdash.lab.simulate.GaitStream`
  in real time and writes each sample's frames, per protocol (``serial-text``,
  ``xsens-mti``, ``witmotion``), with per-port device clocks (random offset, optional
  drift), and faults on demand: mute a sensor, unplug/replug a port, inject garbage.

Run ``python -m gaitdash.devices.emulators xsens-mti --link-dir /tmp`` to get ports a
dashboard (or a benchmark) can open; it prints the driver options to use and, as JSON, the
stream's start (``time.monotonic()``) and each port's device-clock offset.
"""

from __future__ import annotations

import argparse
import fcntl
import json
import math
import os
import struct
import threading
import time
import tty
from collections import deque
from pathlib import Path

import numpy as np

from ..core.segments import SENSORS
from ..lab.simulate import GaitStream, take_samples
from .decoders import (
    MID_MTDATA2,
    STANDARD_GRAVITY_M_S2,
    WIT_ACC,
    WIT_ACC_FULL_SCALE_G,
    WIT_GYRO,
    WIT_GYRO_FULL_SCALE_DEG_S,
    WIT_QUATERNION,
    XDI_ACCELERATION,
    XDI_PACKET_COUNTER,
    XDI_QUATERNION,
    XDI_RATE_OF_TURN,
    XDI_SAMPLE_TIME_FINE,
    nmea_checksum,
    witmotion_checksum,
    xbus_checksum,
)

PROTOCOLS = ("serial-text", "xsens-mti", "witmotion")


# --- encoders -------------------------------------------------------------------------------
def encode_text_quaternion(sensor: str, t_ms: float, q, decimals: int = 6) -> bytes:
    """``$Q,<sensor>,<t_ms>,<w>,<x>,<y>,<z>*HH\\r\\n``."""
    t = f"{t_ms:.0f}" if float(t_ms).is_integer() else f"{t_ms:.3f}"
    body = f"Q,{sensor},{t}," + ",".join(f"{v:.{decimals}f}" for v in q)
    return _nmea(body)


def encode_text_gyro(sensor: str, t_ms: float, g, decimals: int = 5) -> bytes:
    """``$G,<sensor>,<t_ms>,<gx>,<gy>,<gz>*HH\\r\\n`` (rad/s)."""
    t = f"{t_ms:.0f}" if float(t_ms).is_integer() else f"{t_ms:.3f}"
    body = f"G,{sensor},{t}," + ",".join(f"{v:.{decimals}f}" for v in g)
    return _nmea(body)


def encode_text_acc(sensor: str, t_ms: float, a, decimals: int = 4) -> bytes:
    """``$A,<sensor>,<t_ms>,<ax>,<ay>,<az>*HH\\r\\n`` (specific force, m/s², sensor frame)."""
    t = f"{t_ms:.0f}" if float(t_ms).is_integer() else f"{t_ms:.3f}"
    body = f"A,{sensor},{t}," + ",".join(f"{v:.{decimals}f}" for v in a)
    return _nmea(body)


def _nmea(body: str) -> bytes:
    b = body.encode("ascii")
    return b"$" + b + b"*%02X\r\n" % nmea_checksum(b)


def encode_xbus(mid: int, data: bytes = b"") -> bytes:
    """One Xbus message ``FA FF MID LEN [EXT] DATA CS`` (extended length above 254 bytes)."""
    if len(data) < 255:
        body = bytes([0xFF, mid, len(data)]) + data
    else:
        body = bytes([0xFF, mid, 0xFF, len(data) >> 8, len(data) & 0xFF]) + data
    return b"\xfa" + body + bytes([xbus_checksum(body)])


def encode_mtdata2(
    quaternion=None,
    packet_counter: int | None = None,
    sample_time_fine: int | None = None,
    rate_of_turn=None,
    acceleration=None,
) -> bytes:
    """An MTData2 payload with the fields given (float32, ENU), in the MTi's usual order;
    ``acceleration`` is the specific force in m/s² (data id 0x4020)."""
    out = b""
    if packet_counter is not None:
        out += struct.pack(">HBH", XDI_PACKET_COUNTER, 2, packet_counter & 0xFFFF)
    if sample_time_fine is not None:
        out += struct.pack(">HBI", XDI_SAMPLE_TIME_FINE, 4, sample_time_fine & 0xFFFFFFFF)
    if quaternion is not None:
        out += struct.pack(">HB4f", XDI_QUATERNION, 16, *quaternion)
    if acceleration is not None:
        out += struct.pack(">HB3f", XDI_ACCELERATION, 12, *acceleration)
    if rate_of_turn is not None:
        out += struct.pack(">HB3f", XDI_RATE_OF_TURN, 12, *rate_of_turn)
    return out


def encode_mti_sample(
    quaternion, packet_counter=None, sample_time_fine=None, rate_of_turn=None, acceleration=None
) -> bytes:
    """A complete MTData2 Xbus message."""
    return encode_xbus(
        MID_MTDATA2,
        encode_mtdata2(quaternion, packet_counter, sample_time_fine, rate_of_turn, acceleration),
    )


def encode_wit_frame(kind: int, data: bytes) -> bytes:
    """``0x55 kind D0..D7 SUM``."""
    if len(data) != 8:
        raise ValueError("a WitMotion frame carries 8 data bytes")
    head = bytes([0x55, kind]) + data
    return head + bytes([witmotion_checksum(head)])


def _int16(values, scale: float) -> list[int]:
    return [max(-32768, min(32767, round(v * scale))) for v in values]


def encode_wit_quaternion(q) -> bytes:
    """Quaternion frame 0x59: q0..q3 as int16 LE of q * 32768 (clipped to 32767)."""
    return encode_wit_frame(WIT_QUATERNION, struct.pack("<4h", *_int16(q, 32768.0)))


def encode_wit_gyro(g_rad_s, voltage_cv: int = 370) -> bytes:
    """Angular velocity frame 0x52 (rad/s in, +-2000 deg/s full scale) plus voltage."""
    scale = 32768.0 / math.radians(WIT_GYRO_FULL_SCALE_DEG_S)
    return encode_wit_frame(WIT_GYRO, struct.pack("<3hH", *_int16(g_rad_s, scale), voltage_cv))


def encode_wit_acc(a_m_s2=(0.0, 0.0, STANDARD_GRAVITY_M_S2)) -> bytes:
    """Acceleration frame 0x51 (m/s² in, +-16 g full scale) plus temperature (ignored)."""
    scale = 32768.0 / (WIT_ACC_FULL_SCALE_G * STANDARD_GRAVITY_M_S2)
    return encode_wit_frame(WIT_ACC, struct.pack("<3hh", *_int16(a_m_s2, scale), 2500))


# --- pseudo-terminals -----------------------------------------------------------------------
class PtyPair:
    """A raw-mode pseudo-terminal: the driver opens :attr:`path`, we write to the master.

    ``link``: a stable symlink (e.g. ``tmp/ttyGAIT0``) pointed at this pty's slave, replaced
    atomically, so a new PtyPair with the same link is a replug at the same path. Writes
    never block: bytes that do not fit the pty buffer (nobody reading) are dropped, as a
    real sensor's bytes are when no one listens.
    """

    def __init__(self, link: str | os.PathLike | None = None):
        self.master_fd, self._slave_fd = os.openpty()
        tty.setraw(self.master_fd)
        tty.setraw(self._slave_fd)
        flags = fcntl.fcntl(self.master_fd, fcntl.F_GETFL)
        fcntl.fcntl(self.master_fd, fcntl.F_SETFL, flags | os.O_NONBLOCK)
        self.slave_name = os.ttyname(self._slave_fd)
        self.link = None if link is None else Path(link)
        if self.link is not None:
            tmp = self.link.with_name(self.link.name + f".tmp{os.getpid()}")
            if tmp.is_symlink() or tmp.exists():
                tmp.unlink()
            os.symlink(self.slave_name, tmp)
            os.replace(tmp, self.link)
        self.closed = False
        self.bytes_dropped = 0

    @property
    def path(self) -> str:
        """What a driver opens: the link if there is one, else the slave device."""
        return str(self.link) if self.link is not None else self.slave_name

    def write(self, data: bytes) -> int:
        """Write without blocking; returns the bytes accepted (the rest is dropped)."""
        if self.closed or not data:
            return 0
        try:
            n = os.write(self.master_fd, data)
        except BlockingIOError:
            n = 0
        except OSError:
            n = 0
        self.bytes_dropped += len(data) - n
        return n

    def read(self, size: int = 4096) -> bytes:
        """Bytes the driver wrote to the port (non-blocking; b'' if none)."""
        if self.closed:
            return b""
        try:
            return os.read(self.master_fd, size)
        except (BlockingIOError, OSError):
            return b""

    def close(self) -> None:
        """Unplug: close both ends (the driver's reads fail) and remove the link if it is
        still ours, as udev removes ``/dev/serial/by-id`` links (the pty number may be
        reused by another pty at once, which must not look like our device coming back)."""
        if self.closed:
            return
        self.closed = True
        if self.link is not None:
            try:
                if os.readlink(self.link) == self.slave_name:
                    self.link.unlink()
            except OSError:
                pass
        for fd in (self.master_fd, self._slave_fd):
            try:
                os.close(fd)
            except OSError:
                pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __repr__(self) -> str:
        return f"<PtyPair {self.path} -> {self.slave_name}{' closed' if self.closed else ''}>"


# --- the emulator ---------------------------------------------------------------------------
#: the emulator computes its samples this far ahead (s), on a thread of its own
AHEAD_S = 0.1


class _Ahead:
    """The simulated samples, computed ahead on a thread of their own.

    ``GaitStream`` computes in blocks of a few milliseconds each; done on the writing thread
    at the moment a sample is due, that delayed the sample (and, when a tick was missed, sent
    two at once), which is not what a real IMU does and showed as live delay in
    ``bench/live.py``. The writer only takes what is ready; a change of ``walking`` reaches
    the bytes about :data:`AHEAD_S` later.
    """

    def __init__(self, stream: GaitStream, stop: threading.Event, ahead_n: int):
        self._stream = stream
        self._stop = stop
        self._ahead_n = ahead_n
        self._chunks: deque = deque()
        self._ready = 0
        self._wanted = 0  # what a waiting take() needs (may exceed ahead_n after a stall)
        self._cv = threading.Condition()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        if self._thread is None or not self._thread.is_alive():
            self._thread = threading.Thread(
                target=self._run, daemon=True, name="gaitdash-emulator-ahead"
            )
            self._thread.start()

    def join(self) -> None:
        with self._cv:
            self._cv.notify_all()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None

    def _run(self) -> None:
        block = max(1, self._ahead_n // 2)
        while not self._stop.is_set():
            with self._cv:
                while self._ready >= max(self._ahead_n, self._wanted) and not self._stop.is_set():
                    self._cv.wait(0.05)
            if self._stop.is_set():
                return
            chunk = self._stream.next_imu(block)  # the slow part: outside the lock
            with self._cv:
                self._chunks.append(chunk)
                self._ready += block
                self._cv.notify_all()

    def take(self, n: int):
        """The next ``n`` samples (an ``ImuChunk``), waiting while they are computed; None
        when the emulator stops first."""
        with self._cv:
            self._wanted = n
            self._cv.notify_all()
            while self._ready < n:
                if self._stop.is_set():
                    return None
                self._cv.wait(0.05)
            self._wanted = 0
            chunk = take_samples(self._chunks, n)
            self._ready -= n
            self._cv.notify_all()
        return chunk


class DeviceEmulator:
    """A GaitStream written as protocol bytes to ptys in real time, on a thread.

    ``ports``: for ``serial-text`` one entry (any key) carrying every sensor's lines; for
    ``xsens-mti`` and ``witmotion`` one entry per sensor, keyed by the sensor name.
    ``sensors`` defaults to the ports' keys (per-sensor protocols) or all seven.
    ``sampling_rate_hz`` (samples per second per sensor) is the emulated sensors' output rate:
    the driver reading them must be configured with the same.
    Sample ``k`` (stream time ``t_k = k / sampling_rate_hz``) is written at host time
    ``start_monotonic + t_k``; its device time on port ``p`` is
    ``clock_offset_s[p] + t_k * (1 + drift_ppm[p] * 1e-6)``.
    """

    def __init__(
        self,
        protocol: str,
        ports: dict[str, PtyPair],
        *,
        sampling_rate_hz: float,
        sensors=None,
        seed: int | None = 0,
        noise_deg: float = 0.05,
        walking: bool = True,
        gyro: bool = True,
        acc: bool = True,
        ids: dict[str, str] | None = None,
        drift_ppm: float | dict[str, float] = 0.0,
        tick_s: float = 0.01,
    ):
        if protocol not in PROTOCOLS:
            raise ValueError(f"unknown protocol {protocol!r}; one of {', '.join(PROTOCOLS)}")
        self.protocol = protocol
        self._ports: dict[str, PtyPair | None] = dict(ports)  # None: unplugged
        if protocol == "serial-text":
            if len(self._ports) != 1:
                raise ValueError("serial-text writes every sensor to one port")
            self.sensors = list(sensors or SENSORS)
        else:
            self.sensors = list(sensors or [s for s in SENSORS if s in self._ports])
            missing = [s for s in self.sensors if s not in self._ports]
            if missing:
                raise ValueError(f"no port for {', '.join(missing)}")
        self.sampling_rate_hz = float(sampling_rate_hz)
        self.gyro = gyro
        self.acc = acc
        self.ids = {s: (ids or {}).get(s, s) for s in self.sensors}
        self.tick_s = tick_s
        self._rng = np.random.default_rng(seed)
        self._stream = GaitStream(self.sampling_rate_hz, seed=seed, noise_deg=noise_deg)
        self._stream.walking = walking
        self._drift = {
            k: (drift_ppm.get(k, 0.0) if isinstance(drift_ppm, dict) else drift_ppm)
            for k in self._ports
        }
        self.clock_offset_s = {k: self._new_offset() for k in self._ports}
        self._counter = {k: int(self._rng.integers(0, 65536)) for k in self._ports}
        self._muted: set[str] = set()
        self._garbage: dict[str, bytes] = {}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._ahead = _Ahead(self._stream, self._stop, max(1, round(AHEAD_S * sampling_rate_hz)))
        self.start_monotonic: float | None = None
        #: (stream time of the first and last sample written, host time after the writes)
        self.write_log: deque[tuple[float, float, float]] = deque(maxlen=1_000_000)

    def _new_offset(self) -> float:
        return float(self._rng.uniform(1.0, 1000.0))

    # -- control --
    def start(self) -> DeviceEmulator:
        self._stop.clear()
        self.start_monotonic = start = time.monotonic()
        self._ahead.start()
        self._thread = threading.Thread(
            target=self._run, args=(start,), daemon=True, name="gaitdash-emulator"
        )
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        self._ahead.join()

    def close(self) -> None:
        """Stop and close every pty."""
        self.stop()
        with self._lock:
            for p in self._ports.values():
                if p is not None:
                    p.close()

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.close()

    def set_walking(self, walking: bool) -> None:
        with self._lock:
            self._stream.walking = bool(walking)

    def mute(self, sensor: str, muted: bool = True) -> None:
        """Stop (or resume) sending one sensor's frames: a sensor out of range."""
        with self._lock:
            (self._muted.add if muted else self._muted.discard)(sensor)

    def inject(self, key: str, data: bytes) -> None:
        """Write ``data`` on port ``key`` before the next sample (garbage, a cut frame)."""
        with self._lock:
            self._garbage[key] = self._garbage.get(key, b"") + data

    def unplug(self, key: str) -> None:
        """Close port ``key`` (its pty vanishes); other ports keep streaming."""
        with self._lock:
            p = self._ports.get(key)
            self._ports[key] = None
        if p is not None:
            p.close()

    def plug(self, key: str, pty: PtyPair, restart_clock: bool = True) -> None:
        """Attach a new pty to ``key`` (a replug); the device clock restarts by default."""
        with self._lock:
            self._ports[key] = pty
            if restart_clock:
                self.clock_offset_s[key] = self._new_offset()
                self._counter[key] = 0

    def port(self, key: str) -> PtyPair | None:
        return self._ports.get(key)

    def device_time_s(self, key: str, stream_t):
        return self.clock_offset_s[key] + np.asarray(stream_t) * (1 + self._drift[key] * 1e-6)

    # -- the thread --
    def _run(self, start: float) -> None:
        k, tick = 0, 0
        while True:
            tick += 1
            if self._stop.wait(max(0.0, start + tick * self.tick_s - time.monotonic())):
                return
            now = time.monotonic()
            tick = max(tick, int((now - start) / self.tick_s))
            due = int((now - start) * self.sampling_rate_hz) + 1 - k
            if due <= 0:
                continue
            imu = self._ahead.take(due)
            if imu is None:  # stopping
                return
            with self._lock:
                t, quats = imu.time_s, imu.quaternions
                k += due
                gyros = {s: imu.gyro[s] for s in self.sensors} if self.gyro else {}
                accs = {s: imu.acc[s] for s in self.sensors} if self.acc else {}
                chunks = self._encode(t, quats, gyros, accs)
                ports = dict(self._ports)
                garbage, self._garbage = self._garbage, {}
            for key in set(chunks) | set(garbage):
                p = ports.get(key)
                if p is not None:
                    p.write(garbage.get(key, b"") + chunks.get(key, b""))
            self.write_log.append((float(t[0]), float(t[-1]), time.monotonic()))

    def _encode(self, t, quats, gyros, accs=None) -> dict[str, bytes]:
        """The bytes each port receives for the samples at stream times ``t`` (s)."""
        accs = accs or {}
        chunks: dict[str, bytearray] = {k: bytearray() for k in self._ports}
        if self.protocol == "serial-text":
            self._encode_text(chunks, t, quats, gyros, accs)
        elif self.protocol == "xsens-mti":
            self._encode_mti(chunks, t, quats, gyros, accs)
        else:
            self._encode_wit(chunks, t, quats, gyros, accs)
        return {k: bytes(v) for k, v in chunks.items() if v}

    def _encode_text(self, chunks, t, quats, gyros, accs) -> None:
        """Serial-text lines of every sensor on the one port, device time in ms."""
        (key,) = self._ports
        dev_ms = self.device_time_s(key, t) * 1000.0
        for j in range(t.shape[0]):
            ms = float(np.floor(dev_ms[j]))
            for s in self.sensors:
                if s in self._muted:
                    continue
                if s in gyros:
                    chunks[key] += encode_text_gyro(self.ids[s], ms, gyros[s][j])
                if s in accs:
                    chunks[key] += encode_text_acc(self.ids[s], ms, accs[s][j])
                chunks[key] += encode_text_quaternion(self.ids[s], ms, quats[s][j])

    def _encode_mti(self, chunks, t, quats, gyros, accs) -> None:
        """Xsens MTi messages, one port per sensor: packet counter and 0.1 ms device ticks."""
        for s in self.sensors:
            if s in self._muted:
                continue
            ticks = np.floor(self.device_time_s(s, t) * 10000.0).astype(np.int64)
            for j in range(t.shape[0]):
                self._counter[s] = (self._counter[s] + 1) & 0xFFFF
                chunks[s] += encode_mti_sample(
                    quats[s][j],
                    self._counter[s],
                    int(ticks[j]),
                    gyros[s][j] if s in gyros else None,
                    accs[s][j] if s in accs else None,
                )

    def _encode_wit(self, chunks, t, quats, gyros, accs) -> None:
        """WitMotion frames, one port per sensor: acceleration, gyroscope, quaternion."""
        for s in self.sensors:
            if s in self._muted:
                continue
            for j in range(t.shape[0]):
                if s in accs:
                    chunks[s] += encode_wit_acc(accs[s][j])
                if s in gyros:
                    chunks[s] += encode_wit_gyro(gyros[s][j])
                chunks[s] += encode_wit_quaternion(quats[s][j])


def driver_options(protocol: str, ports: dict[str, PtyPair]) -> dict:
    """The ``create_device`` options that read an emulator's ports."""
    if protocol == "serial-text":
        (p,) = ports.values()
        return {"port": p.path}
    return {"ports": {s: p.path for s, p in ports.items()}}


def make_ports(
    protocol: str,
    sensors=SENSORS,
    link_dir: str | os.PathLike | None = None,
    link_prefix: str = "ttyGAIT",
) -> dict[str, PtyPair]:
    """PtyPairs for a protocol: one for serial-text, else one per sensor (optional links)."""

    def link(i):
        return None if link_dir is None else Path(link_dir) / f"{link_prefix}{i}"

    if protocol == "serial-text":
        return {"bridge": PtyPair(link(0))}
    return {s: PtyPair(link(i)) for i, s in enumerate(sensors)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m gaitdash.devices.emulators", description="Emulate IMUs on pseudo-terminals."
    )
    ap.add_argument("protocol", choices=PROTOCOLS)
    ap.add_argument(
        "--sampling-rate-hz",
        "--rate",
        dest="sampling_rate_hz",
        type=float,
        default=100.0,
        help="samples per second per sensor (default 100, the serial drivers' default option)",
    )
    ap.add_argument("--link-dir", default=None, help="make stable symlinks ttyGAIT<N> here")
    ap.add_argument("--standing", action="store_true", help="stand still instead of walking")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-gyro", action="store_true", help="no gyroscope frames")
    ap.add_argument("--no-acc", action="store_true", help="no accelerometer frames")
    ap.add_argument(
        "--tick-s",
        type=float,
        default=0.01,
        help="how often the emulator writes what is due (a real IMU writes each sample)",
    )
    args = ap.parse_args(argv)
    if args.link_dir:
        os.makedirs(args.link_dir, exist_ok=True)
    ports = make_ports(args.protocol, link_dir=args.link_dir)
    emu = DeviceEmulator(
        args.protocol,
        ports,
        sampling_rate_hz=args.sampling_rate_hz,
        seed=args.seed,
        walking=not args.standing,
        gyro=not args.no_gyro,
        acc=not args.no_acc,
        tick_s=args.tick_s,
    )
    print(
        f"driver: {args.protocol}\noptions: {json.dumps(driver_options(args.protocol, ports))}",
        flush=True,
    )
    emu.start()
    # CLOCK_MONOTONIC is shared by all processes: a benchmark can compute latencies from this
    clocks = {"start_monotonic": emu.start_monotonic, "clock_offset_s": emu.clock_offset_s}
    print(f"clocks: {json.dumps(clocks)}", flush=True)
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        pass
    finally:
        emu.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
