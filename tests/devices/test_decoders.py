"""Byte decoders against literal byte strings: split frames, garbage, bad checksums, resync.

The frames are written out byte by byte (checksums worked by hand in docs/devices.md), not
produced by the emulators' encoders, so that an encoder and a decoder cannot share a bug.
"""

import math

import pytest
from gaitdash.devices.decoders import (
    MtiDecoder,
    MtiSample,
    TextDecoder,
    TextFrame,
    WitmotionDecoder,
    XbusDecoder,
    XbusMessage,
    nmea_checksum,
    parse_mtdata2,
)

# --- serial-text ----------------------------------------------------------------------------
Q_PELVIS = b"$Q,pelvis,1000,0.7071068,0.0000000,0.0000000,0.7071068*45\r\n"
Q_ID0 = b"$Q,0,1000,1,0,0,0*61\r\n"
G_ID0 = b"$G,0,1000,0.01,-0.02,1.5*5E\r\n"
Q_THIGH = b"$Q,right_thigh,20,0.5,0.5,-0.5,0.5*3B\n"  # LF alone is accepted


def test_text_checksum_is_the_xor_between_dollar_and_star():
    assert nmea_checksum(b"Q,0,1000,1,0,0,0") == 0x61
    assert nmea_checksum(b"") == 0


def test_text_decodes_whole_lines():
    d = TextDecoder()
    frames = d.feed(Q_PELVIS + Q_ID0 + G_ID0 + Q_THIGH)
    assert frames == [
        TextFrame("Q", "pelvis", 1000.0, (0.7071068, 0.0, 0.0, 0.7071068)),
        TextFrame("Q", "0", 1000.0, (1.0, 0.0, 0.0, 0.0)),
        TextFrame("G", "0", 1000.0, (0.01, -0.02, 1.5)),
        TextFrame("Q", "right_thigh", 20.0, (0.5, 0.5, -0.5, 0.5)),
    ]
    assert d.counters() == {
        "frames": 4,
        "bad_checksums": 0,
        "malformed": 0,
        "garbage_bytes": 0,
        "ignored": 0,
    }
    assert d.pending == 0


@pytest.mark.parametrize("cut", [1, 2, 10, 30, len(Q_PELVIS) - 3, len(Q_PELVIS) - 1])
def test_text_frame_split_across_feeds(cut):
    d = TextDecoder()
    assert d.feed(Q_PELVIS[:cut]) == []
    assert d.pending == cut
    frames = d.feed(Q_PELVIS[cut:] + Q_ID0[:5])
    assert [f.sensor for f in frames] == ["pelvis"]
    assert [f.sensor for f in d.feed(Q_ID0[5:])] == ["0"]
    assert d.bad_frames == 0 and d.garbage_bytes == 0


def test_text_one_byte_at_a_time():
    d = TextDecoder()
    stream = Q_PELVIS + Q_ID0
    frames = [f for i in range(len(stream)) for f in d.feed(stream[i : i + 1])]
    assert [f.sensor for f in frames] == ["pelvis", "0"]


def test_text_garbage_before_and_between_frames():
    d = TextDecoder()
    frames = d.feed(b"\x00\xffnoise" + Q_PELVIS + b"xx" + Q_ID0)
    assert [f.sensor for f in frames] == ["pelvis", "0"]
    assert d.garbage_bytes == 7 + 2
    assert d.bad_frames == 0


def test_text_bad_checksum_is_counted_and_skipped():
    d = TextDecoder()
    bad = b"$Q,0,1000,1,0,0,0*62\r\n"  # correct is 61
    frames = d.feed(bad + Q_ID0)
    assert len(frames) == 1
    assert d.bad_checksums == 1 and d.frames == 1


def test_text_damaged_digit_fails_the_checksum():
    d = TextDecoder()
    assert d.feed(b"$Q,0,1000,1,0,0,1*61\r\n") == []
    assert d.bad_checksums == 1


def test_text_truncated_frame_then_resync_on_next_dollar():
    d = TextDecoder()
    frames = d.feed(b"$Q,pelvis,1000,0.70" + Q_ID0)
    assert [f.sensor for f in frames] == ["0"]
    assert d.malformed == 1


def test_text_truncated_at_stream_start_is_garbage():
    d = TextDecoder()
    frames = d.feed(b"0.0000000,0.7071068*45\r\n" + Q_ID0)
    assert [f.sensor for f in frames] == ["0"]
    assert d.garbage_bytes == len(b"0.0000000,0.7071068*45")
    assert d.bad_frames == 0


@pytest.mark.parametrize(
    "line",
    [
        b"$Q,0,1000,1,0,0*7D\r\n",  # three values for Q: wrong field count (checksum right)
        b"$Q,0,10x0,1,0,0,0*29\r\n",  # 'x' in the time
        b"$Q,0,1000,1,0,0,0*6\r\n",  # one hex digit
        b"$Q,0,1000,1,0,0,0*G1\r\n",  # not hex
        b"$Q,0,1000,1,0,0,0\r\n",  # no checksum
        b"$Q,0,1000,nan,0,0,0*31\r\n",  # not a number
    ],
)
def test_text_malformed_lines(line):
    d = TextDecoder()
    frames = d.feed(line + Q_ID0)
    assert [f.sensor for f in frames] == ["0"]
    assert d.malformed + d.bad_checksums == 1, d.counters()


def test_text_unknown_line_type_is_ignored_not_bad():
    d = TextDecoder()
    frames = d.feed(b"$M,0,1000,0,0,9.81*4E\r\n" + Q_ID0)
    assert len(frames) == 1
    assert d.ignored == 1 and d.bad_frames == 0


# specific force (0.5, -0.25, 9.81) m/s²: XOR of "A,0,1000,0.5,-0.25,9.81" is 0x5D
A_ID0 = b"$A,0,1000,0.5,-0.25,9.81*5D\r\n"


def test_text_acceleration_line():
    d = TextDecoder()
    a, g, q = d.feed(A_ID0 + G_ID0 + Q_ID0)
    assert (a.kind, a.sensor, a.t_ms, a.values) == ("A", "0", 1000.0, (0.5, -0.25, 9.81))
    assert (g.kind, g.values) == ("G", (0.01, -0.02, 1.5))
    assert q.kind == "Q" and d.ignored == 0 and d.bad_frames == 0
    # a damaged acceleration line costs that line only
    d = TextDecoder()
    assert [f.kind for f in d.feed(A_ID0.replace(b"9.81", b"9.82") + Q_ID0)] == ["Q"]
    assert d.bad_checksums == 1


def test_text_overlong_line_without_newline_is_dropped():
    d = TextDecoder()
    assert d.feed(b"$Q," + b"1" * 300) == []
    assert d.malformed == 1 and d.pending == 0
    assert [f.sensor for f in d.feed(b"\r\n" + Q_ID0)] == ["0"]


def test_text_reset_forgets_partial_line():
    d = TextDecoder()
    d.feed(Q_PELVIS[:20])
    d.reset()
    assert d.pending == 0
    assert [f.sensor for f in d.feed(Q_ID0)] == ["0"]


# --- Xsens Xbus / MTData2 -------------------------------------------------------------------
GOTO_CONFIG = b"\xfa\xff\x30\x00\xd1"  # the well-known GoToConfig message
GOTO_MEASUREMENT = b"\xfa\xff\x10\x00\xf1"
# MTData2, quaternion (1, 0, 0, 0) only: FF+36+13+20+10+10+3F+80 = 0x247, checksum 0xB9
MT_IDENTITY = bytes.fromhex(
    "fa ff 36 13 20 10 10 3f 80 00 00 00 00 00 00 00 00 00 00 00 00 00 00 b9"
)
# MTData2: packet counter 7, sample time fine 10000 (1 s), quaternion (.5, .5, -.5, .5),
# rate of turn (0.25, -1, 0) rad/s
MT_FULL = bytes.fromhex(
    "fa ff 36 2e"
    " 10 20 02 00 07"
    " 10 60 04 00 00 27 10"
    " 20 10 10 3f 00 00 00 3f 00 00 00 bf 00 00 00 3f 00 00 00"
    " 80 20 0c 3e 80 00 00 bf 80 00 00 00 00 00 00"
    " 54"
)


def test_xbus_framer_reads_short_messages():
    d = XbusDecoder()
    assert d.feed(GOTO_CONFIG + GOTO_MEASUREMENT) == [
        XbusMessage(0x30, b""),
        XbusMessage(0x10, b""),
    ]
    assert d.bad_frames == 0 and d.garbage_bytes == 0


def test_xbus_checksum_sums_to_zero():
    assert sum(MT_FULL[1:]) % 256 == 0
    assert sum(MT_IDENTITY[1:]) % 256 == 0


def test_mtdata2_fields():
    d = MtiDecoder()
    (s,) = d.feed(MT_FULL)
    assert s == MtiSample(7, 10000, (0.5, 0.5, -0.5, 0.5), (0.25, -1.0, 0.0), ())
    (s,) = d.feed(MT_IDENTITY)
    assert s.quaternion == (1.0, 0.0, 0.0, 0.0)
    assert s.packet_counter is None and s.sample_time_fine is None and s.rate_of_turn is None


# MTData2: quaternion (.5, .5, -.5, .5), acceleration 0x4020 (0.5, -2, 9.75) m/s², rate of
# turn (0.25, -1, 0) rad/s, float32 big-endian
MT_ACC = bytes.fromhex(
    "fa ff 36 31"
    " 20 10 10 3f 00 00 00 3f 00 00 00 bf 00 00 00 3f 00 00 00"
    " 40 20 0c 3f 00 00 00 c0 00 00 00 41 1c 00 00"
    " 80 20 0c 3e 80 00 00 bf 80 00 00 00 00 00 00"
    " 6d"
)


def test_mtdata2_acceleration():
    d = MtiDecoder()
    (s,) = d.feed(MT_ACC)
    assert s.acceleration == (0.5, -2.0, 9.75)
    assert s.rate_of_turn == (0.25, -1.0, 0.0) and s.skipped_ids == ()
    assert d.bad_frames == 0
    (s,) = d.feed(MT_FULL)
    assert s.acceleration is None


@pytest.mark.parametrize("cut", [1, 2, 3, 4, 5, 20, len(MT_FULL) - 1])
def test_xbus_frame_split_across_feeds(cut):
    d = MtiDecoder()
    assert d.feed(MT_FULL[:cut]) == []
    (s,) = d.feed(MT_FULL[cut:])
    assert s.packet_counter == 7
    assert d.bad_frames == 0 and d.garbage_bytes == 0


def test_xbus_garbage_before_and_between_frames():
    d = MtiDecoder()
    # 0xFA not followed by 0xFF is not a start; a lone 0xFF neither
    out = d.feed(b"\x00\xfa\x01\xff" + MT_IDENTITY + b"\xfa\x00" + MT_FULL)
    assert [s.quaternion[0] for s in out] == [1.0, 0.5]
    assert d.garbage_bytes == 4 + 2
    assert d.bad_frames == 0


def test_xbus_bad_checksum_then_resync():
    bad = MT_FULL[:-1] + b"\x55"
    d = MtiDecoder()
    out = d.feed(bad + MT_IDENTITY)
    assert [s.quaternion for s in out] == [(1.0, 0.0, 0.0, 0.0)]
    assert d.bad_checksums == 1


def test_xbus_truncated_frame_followed_by_a_good_one():
    # the cut frame's length field swallows the start of the next frame; the checksum
    # fails and the rescan finds the good frame inside the swallowed bytes
    d = MtiDecoder()
    out = d.feed(MT_FULL[:20] + MT_IDENTITY + GOTO_MEASUREMENT * 6)
    assert [s.quaternion for s in out] == [(1.0, 0.0, 0.0, 0.0)]
    assert d.bad_checksums == 1
    assert d.messages[0x10] >= 1


def test_xbus_extended_length():
    # 277 payload bytes (> 254): LEN 0xFF, then 0x0115; an unknown id of 255 bytes first
    payload = b"\x77\x77\xff" + bytes(255) + b"\x20\x10\x10" + bytes.fromhex("3f800000") + bytes(12)
    assert len(payload) == 277
    frame = b"\xfa\xff\x36\xff\x01\x15" + payload
    frame += bytes([(-sum(frame[1:])) & 0xFF])
    d = MtiDecoder()
    (s,) = d.feed(frame)
    assert s.quaternion == (1.0, 0.0, 0.0, 0.0)
    assert s.skipped_ids == (0x7777,)


def test_xbus_impossible_extended_length_is_malformed():
    d = MtiDecoder()
    out = d.feed(b"\xfa\xff\x36\xff\x7f\xff" + MT_IDENTITY)
    assert len(out) == 1 and d.malformed == 1


def test_mtdata2_unknown_ids_skipped_by_size():
    # temperature 0x0810 (4 bytes) and status word 0xE020 (4 bytes) around the quaternion
    payload = (
        b"\x08\x10\x04\x41\xc8\x00\x00"
        + b"\x20\x10\x10\x3f\x80"
        + bytes(14)
        + b"\xe0\x20\x04\x00\x00\x00\x03"
    )
    s = parse_mtdata2(payload)
    assert s.quaternion == (1.0, 0.0, 0.0, 0.0)
    assert s.skipped_ids == (0x0810, 0xE020)


def test_mtdata2_ned_quaternion_and_float64():
    ned = b"\x20\x14\x10\x3f\x80" + bytes(14)
    assert parse_mtdata2(ned).quaternion is None
    assert parse_mtdata2(ned).skipped_ids == (0x2014,)
    f64 = b"\x20\x13\x20\x3f\xf0" + bytes(30)
    assert parse_mtdata2(f64).quaternion == (1.0, 0.0, 0.0, 0.0)


def test_mtdata2_field_past_the_end_is_malformed():
    with pytest.raises(ValueError):
        parse_mtdata2(b"\x20\x10\x10\x3f\x80\x00")
    # the same inside a frame with a good checksum: counted as malformed, not raised
    body = b"\xff\x36\x06\x20\x10\x10\x3f\x80\x00"
    frame = b"\xfa" + body + bytes([(-sum(body)) & 0xFF])
    d = MtiDecoder()
    assert d.feed(frame + MT_IDENTITY)[0].quaternion == (1.0, 0.0, 0.0, 0.0)
    assert d.malformed == 1 and d.frames == 1


def test_xbus_error_message_is_kept():
    d = MtiDecoder()
    assert d.feed(b"\xfa\xff\x42\x01\x04\xba") == []  # Error 0x04 (invalid message)
    assert d.last_error_code == 0x04 and d.ignored == 1


# --- WitMotion ------------------------------------------------------------------------------
# quaternion (32767, 0, 0, 0)/32768: 55+59+FF+7F = 0x22C -> checksum 0x2C
WIT_Q_IDENTITY = bytes.fromhex("55 59 ff 7f 00 00 00 00 00 00 2c")
WIT_Q_HALF = bytes.fromhex("55 59 00 40 00 40 00 c0 00 40 2e")  # (.5, .5, -.5, .5)
# angular velocity 1000, -2000, 16384 raw (61.04, -122.07, 1000 deg/s), voltage 0x0C1C
WIT_GYRO = bytes.fromhex("55 52 e8 03 30 f8 00 40 1c 0c 22")
WIT_ANGLE = bytes.fromhex("55 53 00 00 00 00 00 00 00 00 a8")  # Euler angles: ignored
# acceleration 2048, -1024, 2048 raw (1, -0.5, 1 g at 16 g full scale), temperature 0x09C4
WIT_ACC = bytes.fromhex("55 51 00 08 00 fc 00 08 c4 09 7f")


def test_wit_acceleration():
    d = WitmotionDecoder()
    (a, q) = d.feed(WIT_ACC + WIT_Q_HALF)
    assert a.kind == "acc" and q.kind == "quaternion"
    assert a.values == pytest.approx([9.80665, -0.5 * 9.80665, 9.80665])
    assert d.ignored == 0 and d.bad_frames == 0


def test_wit_quaternion_and_gyro():
    d = WitmotionDecoder()
    q1, g, q2 = d.feed(WIT_Q_IDENTITY + WIT_GYRO + WIT_Q_HALF)
    assert q1.kind == "quaternion" and q1.values == (32767 / 32768, 0.0, 0.0, 0.0)
    assert q2.values == (0.5, 0.5, -0.5, 0.5)
    assert g.kind == "gyro"
    assert g.values == pytest.approx(
        [math.radians(1000 / 32768 * 2000), math.radians(-2000 / 32768 * 2000), math.radians(1000)]
    )
    assert d.bad_frames == 0 and d.garbage_bytes == 0


def test_wit_other_types_ignored():
    d = WitmotionDecoder()
    assert d.feed(WIT_ANGLE + WIT_Q_HALF)[0].values[0] == 0.5
    assert d.ignored == 1


@pytest.mark.parametrize("cut", range(1, 11))
def test_wit_frame_split_across_feeds(cut):
    d = WitmotionDecoder()
    assert d.feed(WIT_Q_HALF[:cut]) == []
    assert len(d.feed(WIT_Q_HALF[cut:])) == 1
    assert d.bad_frames == 0


def test_wit_garbage_and_false_headers():
    d = WitmotionDecoder()
    # 0x55 followed by a non-type byte is not a frame start
    out = d.feed(b"\x01\x55\x00\x7f" + WIT_Q_HALF + b"\x55\x99" + WIT_Q_IDENTITY)
    assert len(out) == 2
    assert d.garbage_bytes == 4 + 2 and d.bad_frames == 0
    # a stray 0x55 just before a frame looks like a start (type 0x55): one bad checksum,
    # then the rescan finds the real frame
    d = WitmotionDecoder()
    assert len(d.feed(b"\x55" + WIT_Q_HALF)) == 1
    assert d.bad_checksums == 1


def test_wit_bad_checksum_then_resync():
    d = WitmotionDecoder()
    out = d.feed(WIT_Q_HALF[:-1] + b"\x00" + WIT_Q_IDENTITY)
    assert len(out) == 1 and out[0].values[0] == 32767 / 32768
    assert d.bad_checksums == 1


def test_wit_truncated_frame_followed_by_good_ones():
    d = WitmotionDecoder()
    out = d.feed(WIT_Q_HALF[:6] + WIT_Q_IDENTITY + WIT_Q_HALF)
    assert [f.values[0] for f in out] == [32767 / 32768, 0.5]
    assert d.bad_checksums == 1
