"""Pure byte decoders: bytes in, frames out; no I/O, no blocking, no clocks.

Each decoder keeps the bytes of an unfinished frame between calls: ``feed(data)`` returns
the frames completed so far (possibly none: "need more bytes") and keeps the rest.
Damage is counted, never raised:

``frames``
    good frames decoded.
``bad_checksums``
    frames whose checksum did not match (dropped).
``malformed``
    frames with a correct start but an impossible shape: wrong field count, a number that
    is not a number, a length out of range, a frame cut short by the next start byte.
``garbage_bytes``
    bytes skipped while looking for a start byte (noise, a frame cut at the start of the
    stream, the remains of a damaged frame).
``ignored``
    good frames of a kind this decoder does not use (other message ids or frame types).

After a damaged frame the decoder resynchronises on the next start byte, rescanning the
damaged frame's own bytes, so a good frame that starts inside it is not lost.

The three wire formats are specified in ``docs/devices.md``:

* :class:`TextDecoder` -- ``$Q,<sensor>,<t_ms>,<w>,<x>,<y>,<z>*HH\\r\\n`` (serial-text), with
  optional ``$G`` (rate of turn, rad/s) and ``$A`` (specific force, m/s²) lines
* :class:`MtiDecoder` -- Xsens Xbus (``0xFA 0xFF MID LEN DATA CS``) with MTData2 payloads
* :class:`WitmotionDecoder` -- WitMotion WT901 family (``0x55 TYPE D0..D7 SUM``)
"""

from __future__ import annotations

import math
import re
import struct
from dataclasses import dataclass
from functools import reduce
from operator import xor


class Decoder:
    """Buffer and counters shared by the decoders; subclasses implement :meth:`_scan`."""

    def __init__(self):
        self._buf = bytearray()
        self.frames = 0
        self.bad_checksums = 0
        self.malformed = 0
        self.garbage_bytes = 0
        self.ignored = 0

    @property
    def bad_frames(self) -> int:
        """Damaged frames: bad checksums plus malformed frames."""
        return self.bad_checksums + self.malformed

    @property
    def pending(self) -> int:
        """Bytes held for a frame that is not complete yet."""
        return len(self._buf)

    def counters(self) -> dict[str, int]:
        return {
            "frames": self.frames,
            "bad_checksums": self.bad_checksums,
            "malformed": self.malformed,
            "garbage_bytes": self.garbage_bytes,
            "ignored": self.ignored,
        }

    def reset(self) -> None:
        """Forget a partial frame (after a reconnect); the counters are kept."""
        self._buf.clear()

    def feed(self, data: bytes) -> list:
        """Frames completed by ``data`` (in order); the unfinished rest is kept for next time."""
        self._buf += data
        out: list = []
        used = self._scan(self._buf, out)
        del self._buf[:used]
        return out

    def _scan(self, buf: bytearray, out: list) -> int:
        """Append complete frames of ``buf`` to ``out``; return how many bytes were used."""
        raise NotImplementedError


# --- serial-text ----------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class TextFrame:
    """One line of the serial-text protocol: ``kind`` 'Q' (w, x, y, z), 'G' (gx, gy, gz in
    rad/s) or 'A' (ax, ay, az in m/s², specific force), all in the sensor frame."""

    kind: str
    sensor: str  #: as sent: a segment name or an integer id (text)
    t_ms: float
    values: tuple[float, ...]


_NUMBER = re.compile(rb"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
_SENSOR = re.compile(rb"[A-Za-z0-9_]{1,32}")
#: values per line kind
_TEXT_KINDS = {b"Q": 4, b"G": 3, b"A": 3}


def nmea_checksum(body: bytes) -> int:
    """XOR of all bytes (the part between ``$`` and ``*``)."""
    return reduce(xor, body, 0)


class TextDecoder(Decoder):
    """The serial-text line protocol (``docs/devices.md``, "serial-text")."""

    #: a line longer than this (from ``$`` to the newline) is malformed
    MAX_LINE = 160

    def _scan(self, buf: bytearray, out: list) -> int:
        i, n = 0, len(buf)
        while True:
            s = buf.find(b"$", i)
            if s < 0:
                self.garbage_bytes += self._skipped(buf, i, n)
                return n
            self.garbage_bytes += self._skipped(buf, i, s)
            e = buf.find(b"\n", s)
            stop = e if e >= 0 else n
            nxt = buf.find(b"$", s + 1, stop)
            if nxt >= 0:  # a new line starts before this one ended: it was cut short
                self.malformed += 1
                i = nxt
                continue
            if e < 0:
                if n - s > self.MAX_LINE:
                    self.malformed += 1
                    return n
                return s  # need more bytes
            self._line(bytes(buf[s + 1 : e]), out)
            i = e + 1

    @staticmethod
    def _skipped(buf: bytearray, a: int, b: int) -> int:
        """Skipped bytes, not counting line-end characters between frames."""
        return (b - a) - buf.count(b"\r", a, b) - buf.count(b"\n", a, b) if b > a else 0

    def _line(self, line: bytes, out: list) -> None:
        if line.endswith(b"\r"):
            line = line[:-1]
        if len(line) + 2 > self.MAX_LINE:
            self.malformed += 1
            return
        star = line.rfind(b"*")
        if star < 0 or len(line) - star != 3:
            self.malformed += 1
            return
        body, hexsum = line[:star], line[star + 1 :]
        if not all(c in b"0123456789abcdefABCDEF" for c in hexsum):
            self.malformed += 1
            return
        if nmea_checksum(body) != int(hexsum, 16):
            self.bad_checksums += 1
            return
        fields = body.split(b",")
        count = _TEXT_KINDS.get(fields[0])
        if count is None:
            self.ignored += 1  # another line type (future use): valid but not ours
            return
        if len(fields) != 3 + count or not _SENSOR.fullmatch(fields[1]):
            self.malformed += 1
            return
        numbers = fields[2:]
        if not all(_NUMBER.fullmatch(f) for f in numbers):
            self.malformed += 1
            return
        t_ms, *values = (float(f) for f in numbers)
        if not all(math.isfinite(v) for v in values) or not math.isfinite(t_ms):
            self.malformed += 1
            return
        self.frames += 1
        out.append(TextFrame(fields[0].decode(), fields[1].decode(), t_ms, tuple(values)))


# --- Xsens Xbus / MTData2 -------------------------------------------------------------------
XBUS_PREAMBLE = 0xFA
XBUS_MASTER = 0xFF
MID_MTDATA2 = 0x36
MID_ERROR = 0x42
#: Xbus allows up to 2048 payload bytes with the extended length
XBUS_MAX_PAYLOAD = 2048

XDI_PACKET_COUNTER = 0x1020
XDI_SAMPLE_TIME_FINE = 0x1060
XDI_QUATERNION = 0x2010
XDI_RATE_OF_TURN = 0x8020
#: Acceleration (specific force, gravity included, sensor frame, m/s²); 0x4030 FreeAcceleration
#: (gravity removed, global frame) is not what the trajectory needs and is skipped
XDI_ACCELERATION = 0x4020
#: low bits of a data id: precision (float32, fp12.20, fp16.32, float64) and coordinate system
XDI_PRECISION_MASK = 0x0003
XDI_COORDINATES_MASK = 0x000C
XDI_TYPE_MASK = 0xFFF0


@dataclass(frozen=True, slots=True)
class XbusMessage:
    """One Xbus message: message id and payload."""

    mid: int
    data: bytes


def xbus_checksum(body: bytes) -> int:
    """The checksum byte for ``BID MID LEN [EXTLEN] DATA`` (makes the sum 0 mod 256)."""
    return (-sum(body)) & 0xFF


class XbusDecoder(Decoder):
    """Xbus framing: ``0xFA 0xFF MID LEN [LEN_H LEN_L if LEN == 0xFF] DATA CHECKSUM``."""

    def _scan(self, buf: bytearray, out: list) -> int:
        i, n = 0, len(buf)
        while True:
            s = buf.find(XBUS_PREAMBLE, i)
            if s < 0:
                self.garbage_bytes += n - i
                return n
            self.garbage_bytes += s - i
            if n - s < 2:
                return s
            if buf[s + 1] != XBUS_MASTER:  # not a frame start: keep looking
                self.garbage_bytes += 1
                i = s + 1
                continue
            if n - s < 4:
                return s
            mid, length, head = buf[s + 2], buf[s + 3], 4
            if length == 0xFF:
                if n - s < 6:
                    return s
                length, head = (buf[s + 4] << 8) | buf[s + 5], 6
                if length > XBUS_MAX_PAYLOAD:
                    self.malformed += 1
                    self.garbage_bytes += 1
                    i = s + 1
                    continue
            total = head + length + 1
            if n - s < total:
                return s
            if sum(buf[s + 1 : s + total]) & 0xFF:
                self.bad_checksums += 1
                self.garbage_bytes += 1  # the preamble; the rest is rescanned
                i = s + 1
                continue
            self.frames += 1
            out.append(XbusMessage(mid, bytes(buf[s + head : s + head + length])))
            i = s + total


@dataclass(frozen=True, slots=True)
class MtiSample:
    """What one MTData2 message carried (None where a field was absent)."""

    packet_counter: int | None
    sample_time_fine: int | None  #: 10 kHz ticks
    quaternion: tuple[float, float, float, float] | None  #: q0 (scalar) .. q3, ENU
    rate_of_turn: tuple[float, float, float] | None  #: rad/s, sensor frame
    #: data ids present but not used (or in a format not supported), e.g. 0x2014 (NED)
    skipped_ids: tuple[int, ...] = ()
    acceleration: tuple[float, float, float] | None = None  #: m/s², specific force, sensor frame


_FLOAT_FORMATS = {0: (">{}f", 4), 3: (">{}d", 8)}  # precision bits -> struct format, size


def parse_mtdata2(payload: bytes) -> MtiSample:
    """The fields of an MTData2 payload: ``(data id uint16 BE, size uint8, data)*``.

    Quaternion (0x201y), rate of turn (0x802y) and acceleration (0x402y) are read in float32
    or float64 precision;
    a quaternion in another coordinate system than ENU (0x2014 NED, 0x2018 NWU) or a
    fixed-point precision is skipped and listed in ``skipped_ids``. Raises ValueError when
    a field runs past the end of the payload.
    """
    counter = stf = quat = gyro = acc = None
    skipped = []
    pos, n = 0, len(payload)
    while pos < n:
        if n - pos < 3:
            raise ValueError(f"MTData2 field header cut short at byte {pos}")
        did = (payload[pos] << 8) | payload[pos + 1]
        size = payload[pos + 2]
        pos += 3
        if pos + size > n:
            raise ValueError(f"MTData2 field 0x{did:04X} of {size} bytes runs past the end")
        data = payload[pos : pos + size]
        pos += size
        kind = did & XDI_TYPE_MASK
        fmt = _FLOAT_FORMATS.get(did & XDI_PRECISION_MASK)
        if did == XDI_PACKET_COUNTER and size == 2:
            counter = int.from_bytes(data, "big")
        elif did == XDI_SAMPLE_TIME_FINE and size == 4:
            stf = int.from_bytes(data, "big")
        elif (
            kind == XDI_QUATERNION
            and fmt
            and size == 4 * fmt[1]
            and did & XDI_COORDINATES_MASK == 0
        ):
            quat = struct.unpack(fmt[0].format(4), data)
        elif kind == XDI_RATE_OF_TURN and fmt and size == 3 * fmt[1]:
            gyro = struct.unpack(fmt[0].format(3), data)
        elif kind == XDI_ACCELERATION and fmt and size == 3 * fmt[1]:
            acc = struct.unpack(fmt[0].format(3), data)
        else:
            skipped.append(did)
    return MtiSample(counter, stf, quat, gyro, tuple(skipped), acc)


class MtiDecoder(XbusDecoder):
    """Xbus framing plus MTData2 parsing: returns :class:`MtiSample` per MTData2 message.

    Other messages are counted in ``ignored`` (``messages`` counts them by message id);
    the code of the last Error message (MID 0x42) is kept in ``last_error_code``.
    """

    def __init__(self):
        super().__init__()
        self.messages: dict[int, int] = {}
        self.last_error_code: int | None = None

    def feed(self, data: bytes) -> list[MtiSample]:
        out = []
        for msg in super().feed(data):
            self.messages[msg.mid] = self.messages.get(msg.mid, 0) + 1
            if msg.mid == MID_MTDATA2:
                try:
                    out.append(parse_mtdata2(msg.data))
                except ValueError:
                    self.frames -= 1
                    self.malformed += 1
            else:
                if msg.mid == MID_ERROR and msg.data:
                    self.last_error_code = msg.data[0]
                self.ignored += 1
        return out


# --- WitMotion ------------------------------------------------------------------------------
WIT_HEADER = 0x55
WIT_ACC = 0x51
WIT_GYRO = 0x52
WIT_QUATERNION = 0x59
#: full scale of the WitMotion gyro output, deg/s
WIT_GYRO_FULL_SCALE_DEG_S = 2000.0
#: full scale of the WitMotion accelerometer output, g (standard gravity 9.80665 m/s²)
WIT_ACC_FULL_SCALE_G = 16.0
STANDARD_GRAVITY_M_S2 = 9.80665


@dataclass(frozen=True, slots=True)
class WitFrame:
    """A decoded WitMotion frame: ``kind`` 'quaternion' (q0..q3), 'gyro' (rad/s) or 'acc'
    (m/s², specific force)."""

    kind: str
    values: tuple[float, ...]


class WitmotionDecoder(Decoder):
    """WT901-family frames: ``0x55 TYPE D0..D7 SUM`` (SUM = first 10 bytes & 0xFF).

    0x59 quaternion: 4 x int16 LE / 32768 (q0 scalar first); 0x52 angular velocity:
    3 x int16 LE / 32768 * 2000 deg/s, returned in rad/s; 0x51 acceleration: 3 x int16 LE /
    32768 * 16 g, returned in m/s². Other types (0x50..0x5F) with a good checksum count as
    ``ignored``.
    """

    def _scan(self, buf: bytearray, out: list) -> int:
        i, n = 0, len(buf)
        while True:
            s = buf.find(WIT_HEADER, i)
            if s < 0:
                self.garbage_bytes += n - i
                return n
            self.garbage_bytes += s - i
            if n - s < 2:
                return s
            kind = buf[s + 1]
            if not 0x50 <= kind <= 0x5F:
                self.garbage_bytes += 1
                i = s + 1
                continue
            if n - s < 11:
                return s
            if sum(buf[s : s + 10]) & 0xFF != buf[s + 10]:
                self.bad_checksums += 1
                self.garbage_bytes += 1
                i = s + 1
                continue
            data = bytes(buf[s + 2 : s + 10])
            i = s + 11
            if kind == WIT_QUATERNION:
                self.frames += 1
                out.append(
                    WitFrame("quaternion", tuple(v / 32768.0 for v in struct.unpack("<4h", data)))
                )
            elif kind == WIT_GYRO:
                self.frames += 1
                scale = math.radians(WIT_GYRO_FULL_SCALE_DEG_S) / 32768.0
                out.append(
                    WitFrame("gyro", tuple(v * scale for v in struct.unpack("<3h", data[:6])))
                )
            elif kind == WIT_ACC:
                self.frames += 1
                scale = WIT_ACC_FULL_SCALE_G * STANDARD_GRAVITY_M_S2 / 32768.0
                out.append(
                    WitFrame("acc", tuple(v * scale for v in struct.unpack("<3h", data[:6])))
                )
            else:
                self.ignored += 1


def witmotion_checksum(frame10: bytes) -> int:
    """The last byte of a WitMotion frame: the sum of the first 10 bytes, low 8 bits."""
    return sum(frame10) & 0xFF
