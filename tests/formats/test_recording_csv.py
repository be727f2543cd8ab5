"""The recording CSV contract: literal files in, Recording or one-line error out; writers."""

from __future__ import annotations

import gzip
import math
import os

import numpy as np
import pandas as pd
import pytest
from gaitdash.core.errors import RecordingError
from gaitdash.core.recording import Recording
from gaitdash.core.segments import SENSORS
from gaitdash.formats.recording_csv import (
    quaternion_columns,
    read_recording,
    write_recording,
)
from gaitdash.formats.table import write_table
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

PELVIS_HEADER = "time,pelvis_qw,pelvis_qx,pelvis_qy,pelvis_qz"
GOOD_ROWS = "0.00,1,0,0,0\n0.01,1,0,0,0\n0.02,1,0,0,0\n"


def write(tmp_path, text: str | bytes, name: str = "rec.csv"):
    p = tmp_path / name
    if isinstance(text, str):
        text = text.encode("utf-8")
    p.write_bytes(text)
    return p


def read_error(tmp_path, text: str | bytes, name: str = "rec.csv") -> str:
    with pytest.raises(RecordingError) as info:
        read_recording(write(tmp_path, text, name))
    message = str(info.value)
    assert "\n" not in message and message.strip() == message and message
    return message


def random_recording(n=50, sensors=SENSORS, seed=0, extra=None, metadata=None) -> Recording:
    rng = np.random.default_rng(seed)
    t = 12.5 + np.arange(n) / 100.0
    qs = {}
    for s in sensors:
        q = rng.normal(size=(n, 4))
        qs[s] = q / np.linalg.norm(q, axis=1, keepdims=True)
    return Recording(t, qs, extra or {}, metadata or {})


# --------------------------------------------------------------------------- good files


def test_minimal_file_with_comments_as_metadata(tmp_path):
    text = (
        "# sampling_rate_hz: 100\n"
        "# subject: S01 : left-handed\n"
        "# a comment without a key\n"
        "#\n"
        f"{PELVIS_HEADER}\n{GOOD_ROWS}"
    )
    rec = read_recording(write(tmp_path, text))
    assert rec.metadata == {"sampling_rate_hz": "100", "subject": "S01 : left-handed"}
    assert rec.sensors == ["pelvis"]
    np.testing.assert_array_equal(rec.time_s, [0.0, 0.01, 0.02])
    np.testing.assert_array_equal(rec.quaternions["pelvis"], [[1, 0, 0, 0]] * 3)
    assert rec.quaternions["pelvis"].dtype == np.float64
    assert rec.extra == {}
    assert rec.sampling_rate_hz == pytest.approx(100.0)


def test_a_file_with_the_old_rate_comment_still_reads(tmp_path):
    # files written before 0.2.0 say '# sample_rate_hz:'; it reads as the new key
    rec = read_recording(write(tmp_path, f"# sample_rate_hz: 100\n{PELVIS_HEADER}\n{GOOD_ROWS}"))
    assert rec.metadata == {"sampling_rate_hz": "100"}
    assert rec.sampling_rate_hz == pytest.approx(100.0)
    both = "# sampling_rate_hz: 100\n# sample_rate_hz: 50\n"
    rec = read_recording(write(tmp_path, f"{both}{PELVIS_HEADER}\n{GOOD_ROWS}"))
    assert rec.metadata == {"sampling_rate_hz": "100"}  # the new key wins


def test_the_old_rate_key_in_metadata_is_written_under_its_new_name_once(tmp_path):
    rec = random_recording(n=3, sensors=("pelvis",), metadata={"sample_rate_hz": "50"})
    p = tmp_path / "out.csv"
    write_recording(p, rec)
    lines = p.read_text().splitlines()
    assert lines[0] == "# sampling_rate_hz: 100"  # from the times
    assert not any(line.startswith("# sample_rate_hz") for line in lines)


def test_column_order_is_free(tmp_path):
    text = (
        "pelvis_qz,left_foot_qy,time,pelvis_qx,left_foot_qw,pelvis_qw,left_foot_qz,"
        "pelvis_qy,left_foot_qx\n"
        "0.9,0.3,0.0,0.2,0.1,0.1,0.9,0.3,0.2\n"
        "0.5,0.5,0.5,0.5,0.5,0.5,0.5,0.5,0.5\n"
    )
    rec = read_recording(write(tmp_path, text))
    assert rec.sensors == ["pelvis", "left_foot"]
    np.testing.assert_array_equal(rec.time_s, [0.0, 0.5])
    expect = np.array([0.1, 0.2, 0.3, 0.9]) / math.sqrt(0.95)
    np.testing.assert_allclose(rec.quaternions["pelvis"][0], expect)
    np.testing.assert_allclose(rec.quaternions["left_foot"][0], expect)
    np.testing.assert_allclose(rec.quaternions["pelvis"][1], [0.5] * 4)


def test_extra_columns_kept_when_numeric_dropped_when_text(tmp_path):
    text = (
        f"{PELVIS_HEADER},battery,marker,label,mixed,\n"
        "0.00,1,0,0,0,97,1,walk,1,\n"
        "0.01,1,0,0,0,96,,walk,x,\n"
        "0.02,1,0,0,0,96.5,3,stop,2,\n"
    )
    rec = read_recording(write(tmp_path, text))
    assert set(rec.extra) == {"battery", "marker"}
    np.testing.assert_array_equal(rec.extra["battery"], [97, 96, 96.5])
    np.testing.assert_array_equal(rec.extra["marker"], [1, np.nan, 3])
    assert rec.extra["marker"].dtype == np.float64


def test_unknown_sensor_like_columns_are_extra(tmp_path):
    text = (
        "time,pelvis_qw,pelvis_qx,pelvis_qy,pelvis_qz,chest_qw,chest_qx\n"
        "0,1,0,0,0,1,0\n0.01,1,0,0,0,1,0\n"
    )
    rec = read_recording(write(tmp_path, text))
    assert rec.sensors == ["pelvis"]
    assert set(rec.extra) == {"chest_qw", "chest_qx"}


def test_small_norm_deviation_normalised(tmp_path):
    text = f"{PELVIS_HEADER}\n0,1.02,0,0,0\n0.01,0,0.6,0.8,0.05\n"
    rec = read_recording(write(tmp_path, text))
    np.testing.assert_allclose(np.linalg.norm(rec.quaternions["pelvis"], axis=1), 1.0)
    np.testing.assert_allclose(rec.quaternions["pelvis"][0], [1, 0, 0, 0])


def test_sign_flipped_quaternions_read_unchanged(tmp_path):
    # q and -q are the same rotation: reading must not canonicalise the sign (w >= 0)
    text = (
        f"{PELVIS_HEADER}\n0.00,0.6,0.8,0,0\n0.01,-0.6,-0.8,0,0\n0.02,-0.6,0,0.8,0\n0.03,0,0,0,-1\n"
    )
    rec = read_recording(write(tmp_path, text))
    np.testing.assert_allclose(
        rec.quaternions["pelvis"],
        [[0.6, 0.8, 0, 0], [-0.6, -0.8, 0, 0], [-0.6, 0, 0.8, 0], [0, 0, 0, -1]],
    )


def test_time_need_not_start_at_zero_and_gaps_allowed(tmp_path):
    text = f"{PELVIS_HEADER}\n100.0,1,0,0,0\n100.01,1,0,0,0\n103.0,1,0,0,0\n"
    rec = read_recording(write(tmp_path, text))
    np.testing.assert_array_equal(rec.time_s, [100.0, 100.01, 103.0])


def test_tolerated_layout_variants(tmp_path):
    # BOM, CRLF, blank lines before the header and at the end, spaces around values,
    # no final newline, quoted numbers, leading '+', exponent notation
    text = (
        "\ufeff# sampling_rate_hz: 100\r\n\r\n"
        f" {PELVIS_HEADER.replace(',', ' , ')} \r\n"
        " 0.0 , 1 , 0 , 0 , 0 \r\n"
        '1e-2,"1",+0,0.0,-0\r\n'
        "0.02,1,0,0,0\r\n\r\n  \r\n"
    )
    rec = read_recording(write(tmp_path, text))
    np.testing.assert_array_equal(rec.time_s, [0.0, 0.01, 0.02])
    assert rec.metadata == {"sampling_rate_hz": "100"}
    text_no_newline = f"{PELVIS_HEADER}\n0,1,0,0,0\n0.01,1,0,0,0"
    assert read_recording(write(tmp_path, text_no_newline)).n_samples == 2
    old_mac = f"{PELVIS_HEADER}\r0,1,0,0,0\r0.01,1,0,0,0\r"
    assert read_recording(write(tmp_path, old_mac)).n_samples == 2


def test_trailing_comma_and_quoted_header(tmp_path):
    header = ",".join(f'"{c}"' for c in PELVIS_HEADER.split(","))
    text = f"{header},\n0,1,0,0,0,\n0.01,1,0,0,0,\n"
    rec = read_recording(write(tmp_path, text))
    assert rec.n_samples == 2 and rec.extra == {}


def test_large_file_uses_the_fast_reader_and_still_names_lines(tmp_path):
    # > 5 MB: pandas 3 splits the file between threads; errors must still name the line
    rec = random_recording(n=25_000, seed=1)
    p = tmp_path / "big.csv"
    write_recording(p, rec, comments={"subject": "S09"})
    assert p.stat().st_size > 6_000_000
    back = read_recording(p)
    assert back.n_samples == 25_000 and back.metadata["subject"] == "S09"
    np.testing.assert_allclose(
        back.quaternions["left_foot"], rec.quaternions["left_foot"], atol=2e-7
    )
    lines = p.read_bytes().split(b"\n")  # 2 comment lines, header on line 3
    for index, change, expected in [
        (20_000, lambda ln: ln + b",1", "line 20001 has 30 values"),
        (24_990, lambda ln: ln.rsplit(b",", 1)[0], "line 24991 has 28 values"),
        (15_000, lambda ln: ln.replace(b",", b",x", 1), "line 15001: the pelvis_qw value 'x"),
        (12_345, lambda ln: b"", "line 12346 is empty"),
        (22_222, lambda ln: lines[22_222 - 2], "line 22223: time 234.670000 s does not increase"),
    ]:
        bad = list(lines)
        bad[index] = change(bad[index])
        p.write_bytes(b"\n".join(bad))
        with pytest.raises(RecordingError) as info:
            read_recording(p)
        assert str(info.value).startswith(expected), str(info.value)


def test_gz_file_read_transparently(tmp_path):
    text = f"# subject: S02\n{PELVIS_HEADER}\n{GOOD_ROWS}"
    p = tmp_path / "rec.csv.gz"
    p.write_bytes(gzip.compress(text.encode()))
    rec = read_recording(p)
    assert rec.n_samples == 3 and rec.metadata == {"subject": "S02"}
    # an error inside a gz file still names the line
    bad = f"# subject: S02\n{PELVIS_HEADER}\n0,1,0,0,0\n0.01,1,0,zero,0\n"
    p.write_bytes(gzip.compress(bad.encode()))
    with pytest.raises(RecordingError, match=r"^line 4: the pelvis_qy value 'zero' is not a num"):
        read_recording(p)


def test_accepts_str_path(tmp_path):
    p = write(tmp_path, f"{PELVIS_HEADER}\n{GOOD_ROWS}")
    assert read_recording(str(p)).n_samples == 3


# --------------------------------------------------------------------------- bad files


def test_file_not_found(tmp_path):
    with pytest.raises(RecordingError, match=r"^file not found: .*missing\.csv$"):
        read_recording(tmp_path / "missing.csv")


def test_folder_is_unreadable(tmp_path):
    with pytest.raises(RecordingError, match="is a folder"):
        read_recording(tmp_path)


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root reads anything")
def test_permission_denied(tmp_path):
    p = write(tmp_path, f"{PELVIS_HEADER}\n{GOOD_ROWS}")
    p.chmod(0)
    try:
        with pytest.raises(RecordingError, match="permission denied"):
            read_recording(p)
    finally:
        p.chmod(0o644)


@pytest.mark.parametrize(
    "content, expected",
    [
        (b"time,pelvis_qw\x00\x00\x01\x02", "not a text CSV file"),
        (b"PK\x03\x04\x14\x00\x06\x00binary", "spreadsheet or zip"),
        (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR", "not a text CSV file"),
        ("time,pelvis_qw\n".encode("utf-16"), "UTF-16"),
    ],
)
def test_binary_file(tmp_path, content, expected):
    assert expected in read_error(tmp_path, content)


def test_damaged_gz(tmp_path):
    data = gzip.compress(f"{PELVIS_HEADER}\n{GOOD_ROWS}".encode())
    message = read_error(tmp_path, data[: len(data) // 2], "rec.csv.gz")
    assert "damaged or incomplete compressed" in message


@pytest.mark.parametrize("content", ["", "\n\n  \n", "\ufeff"])
def test_empty_file(tmp_path, content):
    assert read_error(tmp_path, content) == "rec.csv is empty"


def test_only_comments_no_header(tmp_path):
    message = read_error(tmp_path, "# sampling_rate_hz: 100\n# subject: S01\n")
    assert message == "the file has no header row: it holds only comment lines"


def test_numbers_instead_of_header(tmp_path):
    message = read_error(tmp_path, "# recorded today\n0.0,1,0,0,0\n0.01,1,0,0,0\n")
    assert message.startswith("line 2 should be the header")
    assert "time, pelvis_qw" in message


def test_header_without_data_rows(tmp_path):
    message = read_error(tmp_path, f"# c\n{PELVIS_HEADER}\n\n")
    assert message == "the file has a header (line 2) but no data rows"


def test_no_time_column(tmp_path):
    message = read_error(tmp_path, "# c\nt,pelvis_qw,pelvis_qx,pelvis_qy,pelvis_qz\n0,1,0,0,0\n")
    assert "the header (line 2) has no 'time' column" in message
    assert "found: t, pelvis_qw" in message
    message = read_error(tmp_path, "Time,pelvis_qw,pelvis_qx,pelvis_qy,pelvis_qz\n0,1,0,0,0\n")
    assert "found 'Time'; column names are case-sensitive" in message


def test_semicolon_separated(tmp_path):
    message = read_error(tmp_path, "time;pelvis_qw;pelvis_qx;pelvis_qy;pelvis_qz\n0;1;0;0;0\n")
    assert "semicolons" in message and "comma-separated" in message


def test_missing_pelvis_names_expected_columns(tmp_path):
    text = "time," + ",".join(quaternion_columns("right_thigh")) + "\n0,1,0,0,0\n"
    message = read_error(tmp_path, text)
    assert message.startswith("the pelvis sensor is missing")
    assert "pelvis_qw, pelvis_qx, pelvis_qy, pelvis_qz" in message


def test_partial_sensor_names_missing_columns(tmp_path):
    text = f"{PELVIS_HEADER},left_shank_qw,left_shank_qy\n0,1,0,0,0,1,0\n"
    message = read_error(tmp_path, text)
    assert message == (
        "the left_shank sensor is incomplete in the header (line 1): "
        "columns left_shank_qx, left_shank_qz are missing"
    )
    text = "time,pelvis_qw,pelvis_qx,pelvis_qy\n0,1,0,0\n"
    assert "column pelvis_qz is missing" in read_error(tmp_path, text)


def test_duplicate_column(tmp_path):
    text = f"{PELVIS_HEADER},pelvis_qx\n0,1,0,0,0,0\n"
    assert read_error(tmp_path, text) == "column 'pelvis_qx' appears twice in the header (line 1)"


# Line numbers count every line of the file from 1: 2 comments, the header on line 3, so
# line 4 is the first data row.
PRE = f"# sampling_rate_hz: 100\n# subject: S01\n{PELVIS_HEADER}\n"


@pytest.mark.parametrize(
    "rows, expected",
    [
        # too many fields, in the first data row (pandas would take it as an index) and later
        ("0,1,0,0,0,9\n0.01,1,0,0,0\n", "line 4 has 6 values but the header (line 3) names 5"),
        ("0,1,0,0,0\n0.01,1,0,0,0\n0.02,1,0,0,0,9\n", "line 6 has 6 values"),
        # too few fields (pandas fills them with NaN silently)
        ("0,1,0,0,0\n0.01,1,0,0\n0.02,1,0,0,0\n", "line 5 has 4 values but the header"),
        ("0,1,0,0,0\n0.01,1,0,0,0\n0.02\n", "line 6 has 1 values"),
        # non-numeric values: the column is named
        ("0,1,0,0,0\n0.01,1,0,abc,0\n", "line 5: the pelvis_qy value 'abc' is not a number"),
        ("0,1,0,0,0\n0.0l,1,0,0,0\n", "line 5: the time value '0.0l' is not a number"),
        ("0,1,0,0,0\n0.01,1,0,0,0,\n", "line 5 has 6 values"),
        ("0,1,0,0,0\n0.01,1,0,0,1_0\n", "line 5: the pelvis_qz value '1_0' is not a number"),
        ("0,1,0,0,0\n0.01,1,NA,0,0\n", "line 5: the pelvis_qx value 'NA' is not a number"),
        ("0,1,0,0,0\n0.01,1,0,,0\n", "line 5: the pelvis_qy value is empty"),
        ("0,1,0,0,0\n0.01,1,0,0,0\n,1,0,0,0\n", "line 6: the time value is empty"),
        ("0,1,0,0,0\n0.01,1,0,0,0\n0.02,1,0,0,0.\u00e9\n", "line 6: the pelvis_qz value"),
        # blank and comment lines inside the data
        ("0,1,0,0,0\n\n0.01,1,0,0,0\n", "line 5 is empty"),
        ("0,1,0,0,0\n   \n0.01,1,0,0,0\n", "line 5 is empty"),
        ("0,1,0,0,0\n# pause\n0.01,1,0,0,0\n", "line 5: comment lines ('#') are only allowed"),
        ('0,1,0,0,0\n0.01,"1,0,0,0\n', "line 5 has an unmatched quote"),
        # time: not increasing, repeated, not a number
        ("0,1,0,0,0\n0.02,1,0,0,0\n0.01,1,0,0,0\n", "line 6: time 0.010000 s does not increase"),
        ("0,1,0,0,0\n0.01,1,0,0,0\n0.01,1,0,0,0\n", "line 6: time 0.010000 s does not increase"),
        ("0,1,0,0,0\nnan,1,0,0,0\n", "line 5: time is not a number"),
        # quaternions: non-finite, zero, far from unit (delegated to Recording.validate)
        ("0,1,0,0,0\n0.01,1,nan,0,0\n", "line 5: the pelvis quaternion is not a number"),
        ("0,1,0,0,0\n0.01,inf,0,0,0\n", "line 5: the pelvis quaternion is not a number"),
        ("0,1,0,0,0\n0.01,1,0,0,0\n0.02,0,0,0,0\n", "line 6: the pelvis quaternion is zero"),
        ("0,1,0,0,0\n0.01,0.5,0,0,0\n", "line 5: the pelvis quaternion has norm 0.500"),
    ],
)
def test_bad_rows_name_the_line(tmp_path, rows, expected):
    message = read_error(tmp_path, PRE + rows)
    assert message.startswith(expected), message


def test_bad_quaternion_names_the_sensor(tmp_path):
    header = "time," + ",".join(c for s in ("pelvis", "left_thigh") for c in quaternion_columns(s))
    text = f"{header}\n0,1,0,0,0,1,0,0,0\n0.01,1,0,0,0,0,0,0,0\n"
    assert read_error(tmp_path, text) == "line 3: the left_thigh quaternion is zero"
    text = f"{header}\n0,1,0,0,0,1,0,0,0\n0.01,1,0,0,0,1,0,x,0\n"
    assert read_error(tmp_path, text) == "line 3: the left_thigh_qy value 'x' is not a number"


def test_bad_value_in_ignored_extra_column_is_no_error(tmp_path):
    text = f'{PELVIS_HEADER},note\n0,1,0,0,0,ok\n0.01,1,0,0,0,"a, b"\n0.02,1,0,0,0,\n'
    rec = read_recording(write(tmp_path, text))
    assert rec.n_samples == 3 and rec.extra == {}


def test_first_problem_is_reported_in_a_long_file(tmp_path):
    # the fast reader fails somewhere; the scan must name the earliest bad line
    rows = [f"{i / 100:.2f},1,0,0,0" for i in range(5000)]
    rows[3000] = rows[3000] + ",7"  # too many fields: pandas raises
    rows[1234] = rows[1234].replace(",1,", ",one,")  # earlier: not a number
    message = read_error(tmp_path, PRE + "\n".join(rows) + "\n")
    assert message == "line 1238: the pelvis_qw value 'one' is not a number"


# --------------------------------------------------------------------------- writing recordings


def test_write_recording_layout(tmp_path):
    rec = random_recording(n=3, sensors=("left_foot", "pelvis"), metadata={"subject": "S01"})
    p = tmp_path / "out.csv"
    write_recording(p, rec, comments={"operator": "AB", "subject": "S02"})
    lines = p.read_text().splitlines()
    assert lines[0] == "# sampling_rate_hz: 100"
    assert lines[1:3] == ["# subject: S02", "# operator: AB"]
    columns = quaternion_columns("pelvis") + quaternion_columns("left_foot")
    assert lines[3] == "time," + ",".join(columns)
    first = lines[4].split(",")
    assert first[0] == "12.500000"
    assert first[1] == f"{rec.quaternions['pelvis'][0, 0]:.7f}"
    assert all(len(v.split(".")[1]) == 7 for v in first[1:])
    assert len(lines) == 7


def test_round_trip(tmp_path):
    rec = random_recording(
        n=400,
        seed=3,
        extra={"battery": np.linspace(100, 90, 400), "marker": np.arange(400) % 3},
        metadata={"subject": "S07", "side": "both"},
    )
    flipped = rec.quaternions["right_foot"].copy()
    flipped[::2] *= -1  # sign flips survive the round trip
    rec = Recording(rec.time_s, {**rec.quaternions, "right_foot": flipped}, rec.extra, rec.metadata)
    p = tmp_path / "rt.csv"
    write_recording(p, rec)
    back = read_recording(p)
    assert back.sensors == list(SENSORS)
    assert back.metadata == {"sampling_rate_hz": "100", "subject": "S07", "side": "both"}
    np.testing.assert_allclose(back.time_s, rec.time_s, rtol=0, atol=5e-7)
    for s in SENSORS:
        np.testing.assert_allclose(back.quaternions[s], rec.quaternions[s], rtol=0, atol=2e-7)
    np.testing.assert_array_equal(back.extra["battery"], rec.extra["battery"])  # exact repr
    np.testing.assert_array_equal(back.extra["marker"], rec.extra["marker"])
    # writing what was read changes nothing but the last quaternion digit (re-normalised)
    p2 = tmp_path / "rt2.csv"
    write_recording(p2, back)
    first, second = p.read_text().splitlines(), p2.read_text().splitlines()
    assert first[:4] == second[:4] and len(first) == len(second)
    again = read_recording(p2)
    np.testing.assert_array_equal(again.time_s, back.time_s)
    np.testing.assert_array_equal(again.extra["battery"], back.extra["battery"])
    for s in SENSORS:
        np.testing.assert_allclose(again.quaternions[s], back.quaternions[s], rtol=0, atol=1.5e-7)


def test_round_trip_gz(tmp_path):
    rec = random_recording(n=20, sensors=("pelvis",))
    p = tmp_path / "rt.csv.gz"
    write_recording(p, rec)
    assert p.read_bytes()[:2] == b"\x1f\x8b"
    np.testing.assert_allclose(
        read_recording(p).quaternions["pelvis"], rec.quaternions["pelvis"], atol=2e-7
    )


def test_write_recording_rejects_bad_comment_key(tmp_path):
    with pytest.raises(ValueError):
        write_recording(tmp_path / "x.csv", random_recording(n=3), comments={"a:b": 1})


@settings(max_examples=25, deadline=None)
@given(
    n=st.integers(1, 30),
    start=st.floats(-1000, 10000, allow_nan=False),
    sensors=st.lists(st.sampled_from(SENSORS[1:]), unique=True),
    seed=st.integers(0, 2**32 - 1),
)
def test_round_trip_property(tmp_path_factory, n, start, sensors, seed):
    rng = np.random.default_rng(seed)
    t = start + np.cumsum(rng.uniform(0.001, 1.0, n))
    qs = {}
    for s in ["pelvis", *sensors]:
        q = rng.normal(size=(n, 4))
        qs[s] = q / np.linalg.norm(q, axis=1, keepdims=True)
    rec = Recording(t, qs)
    p = tmp_path_factory.mktemp("rt") / "r.csv"
    write_recording(p, rec)
    back = read_recording(p)
    assert back.sensors == rec.sensors
    np.testing.assert_allclose(back.time_s, rec.time_s, rtol=0, atol=5.1e-7)
    for s in rec.sensors:
        np.testing.assert_allclose(back.quaternions[s], rec.quaternions[s], rtol=0, atol=3e-7)


# --------------------------------------------------------------------------- write_table


def table_text(tmp_path, columns, decimals=4) -> str:
    p = tmp_path / "t.csv"
    write_table(p, columns, decimals)
    return p.read_text()


def test_write_table_basic_formats(tmp_path):
    text = table_text(
        tmp_path,
        {
            "side": ["right", "left", "left, outer", 'say "hi"'],
            "cycle": np.array([1, 2, -30000, 0]),
            "x": np.array([1.23456, -0.00001, np.nan, -12345.6789]),
            "y": [0.5, np.inf, -np.inf, 2.0],
            "ok": np.array([True, False, True, False]),
            "note": ["a", None, float("nan"), ""],
        },
        {"x": 3, "y": 0},
    )
    assert text.splitlines() == [
        "side,cycle,x,y,ok,note",
        "right,1,1.235,0,True,a",  # 0.5 rounds half to even
        "left,2,0.000,inf,False,",  # no '-0.000'
        '"left, outer",-30000,,-inf,True,',
        '"say ""hi""",0,-12345.679,2,False,',
    ]
    back = pd.read_csv(tmp_path / "t.csv")
    assert back["side"].tolist() == ["right", "left", "left, outer", 'say "hi"']


def test_write_table_empty_and_header_quoting(tmp_path):
    assert table_text(tmp_path, {"a": np.array([], float), "b,c": []}) == 'a,"b,c"\n'
    with pytest.raises(ValueError):
        write_table(tmp_path / "t.csv", {"a": [1, 2], "b": [1]})
    with pytest.raises(ValueError):
        write_table(tmp_path / "t.csv", {})


def test_write_table_large_values_and_many_decimals(tmp_path):
    x = np.array([1e9, -2.5e12, 123456789.123, 99999999.99999, 1e-9, 12345.0])
    text = table_text(tmp_path, {"x": x, "i": np.array([10**12, -1, 5, 99999999, 10**8, 0])}, 4)
    lines = text.splitlines()[1:]
    assert [ln.split(",")[0] for ln in lines] == [f"{v:.4f}" for v in x]
    assert [ln.split(",")[1] for ln in lines] == [
        "1000000000000",
        "-1",
        "5",
        "99999999",
        "100000000",
        "0",
    ]
    many = np.array([0.123456789012, -3.000000000001, 7.5])
    lines = table_text(tmp_path, {"m": many}, 12).splitlines()[1:]
    assert lines == [f"{v:.12f}" for v in many]
    lines = table_text(tmp_path, {"m": many}, {"m": None}).splitlines()[1:]
    assert [float(v) for v in lines] == many.tolist()


@pytest.mark.parametrize("d", [0, 1, 4, 7])
def test_write_table_ties_and_carries_like_printf(tmp_path, d):
    x = np.array(
        [
            9999.99995,
            -9999.99995,
            9999.5,
            99999998.6,
            0.00005,
            1.00005,
            0.125,
            2.5,
            -2.5,
            3.5,
            0.05,
            1e-300,
        ]
    )
    lines = table_text(tmp_path, {"x": x}, d).splitlines()[1:]
    expected = [f"{v:.{d}f}" for v in x]
    assert lines == [e[1:] if e.startswith("-") and not e.strip("-0.") else e for e in expected]


@settings(max_examples=60, deadline=None)
@given(
    x=hnp.arrays(
        np.float64,
        st.integers(0, 40),
        elements=st.one_of(
            st.floats(-1e7, 1e7),
            st.sampled_from([math.nan, math.inf, -math.inf, -0.0, 0.5, 2.5, 1.0005]),
            st.floats(-2, 2),
            st.integers(-(10**6), 10**6).map(lambda i: i / 1000),
        ),
    ),
    d=st.integers(0, 9),
)
def test_write_table_matches_printf(tmp_path_factory, x, d):
    p = tmp_path_factory.mktemp("t") / "t.csv"
    write_table(p, {"x": x, "i": np.arange(x.size)}, {"x": d})
    lines = p.read_text().splitlines()
    assert lines[0] == "x,i" and len(lines) == x.size + 1
    for v, line in zip(x.tolist(), lines[1:], strict=True):
        cell, index = line.split(",")
        assert index.isdigit()
        if math.isnan(v):
            assert cell == ""
        elif math.isinf(v):
            assert cell == ("inf" if v > 0 else "-inf")
        else:
            ref = f"{v:.{d}f}"
            if ref.startswith("-") and not ref.strip("-0."):
                ref = ref[1:]
            if cell != ref:  # only a tie may round the other way, by one unit of the last digit
                assert abs(float(cell) - float(ref)) <= 1.000001 * 10.0**-d
                assert abs(float(cell) - v) <= 0.5000001 * 10.0**-d + 1e-9 * abs(v)
            assert cell.count(".") == (1 if d else 0)
            assert len(cell.partition(".")[2]) == d


def test_write_table_gz(tmp_path):
    p = tmp_path / "t.csv.gz"
    write_table(p, {"a": np.array([1.5, 2.25])}, 2)
    assert gzip.decompress(p.read_bytes()).decode() == "a\n1.50\n2.25\n"


# --------------------------------------------------------------------------- gyro and acc columns


RAW_HEADER = (
    f"{PELVIS_HEADER},pelvis_gx,pelvis_gy,pelvis_gz,"
    "left_foot_az,left_foot_ax,left_foot_ay,left_foot_gz,left_foot_gx,left_foot_gy"
)


def test_gyro_and_acc_columns_read_in_any_order(tmp_path):
    text = (
        f"{RAW_HEADER},battery\n"
        "0.00,1,0,0,0,0.1,0.2,0.3,9.8,0.5,0.6,3,1,2,97\n"
        "0.01,1,0,0,0,0.4,0.5,0.6,9.7,0.1,0.2,6,4,5,96\n"
    )
    rec = read_recording(write(tmp_path, text))
    assert rec.sensors == ["pelvis"] and rec.all_sensors == ["pelvis", "left_foot"]
    np.testing.assert_array_equal(rec.gyro["pelvis"], [[0.1, 0.2, 0.3], [0.4, 0.5, 0.6]])
    np.testing.assert_array_equal(rec.gyro["left_foot"], [[1, 2, 3], [4, 5, 6]])
    np.testing.assert_array_equal(rec.acc["left_foot"], [[0.5, 0.6, 9.8], [0.1, 0.2, 9.7]])
    assert "pelvis" not in rec.acc
    assert set(rec.extra) == {"battery"}
    assert rec.checked


def test_feet_only_gyro_file_needs_require_pelvis_false(tmp_path):
    text = "time,right_foot_gx,right_foot_gy,right_foot_gz\n0,0.1,0.2,0.3\n0.01,0.4,0.5,0.6\n"
    p = write(tmp_path, text)
    with pytest.raises(RecordingError, match="the pelvis sensor is missing"):
        read_recording(p)
    rec = read_recording(p, require_pelvis=False)
    assert rec.quaternions == {} and rec.sensors == [] and rec.all_sensors == ["right_foot"]
    np.testing.assert_array_equal(rec.gyro["right_foot"], [[0.1, 0.2, 0.3], [0.4, 0.5, 0.6]])
    # feet-only orientation files too
    text = "time,left_foot_qw,left_foot_qx,left_foot_qy,left_foot_qz\n0,1,0,0,0\n0.01,1,0,0,0\n"
    assert read_recording(write(tmp_path, text), require_pelvis=False).sensors == ["left_foot"]


def test_require_pelvis_false_still_needs_a_sensor(tmp_path):
    msg = read_error_kw(tmp_path, "time,battery\n0,1\n0.01,2\n", require_pelvis=False)
    assert msg == (
        "the header (line 1) names no sensor columns: expected e.g. pelvis_qw, "
        "pelvis_qx, pelvis_qy, pelvis_qz or right_foot_gx, right_foot_gy, right_foot_gz"
    )


def read_error_kw(tmp_path, text, **kwargs) -> str:
    with pytest.raises(RecordingError) as info:
        read_recording(write(tmp_path, text), **kwargs)
    return str(info.value)


@pytest.mark.parametrize(
    "text, expected",
    [
        (
            f"{PELVIS_HEADER},pelvis_gx,pelvis_gy\n0,1,0,0,0,1,2\n",
            (
                "the pelvis gyroscope columns are incomplete in the header (line 1): "
                "column pelvis_gz is missing"
            ),
        ),
        (
            f"{PELVIS_HEADER},right_shank_ax\n0,1,0,0,0,1\n",
            (
                "the right_shank accelerometer columns are incomplete in the header (line 1): "
                "columns right_shank_ay, right_shank_az are missing"
            ),
        ),
        (
            f"{PELVIS_HEADER},pelvis_gx,pelvis_gy,pelvis_gz\n0,1,0,0,0,1,2,3\n0.01,1,0,0,0,1,,3\n",
            "line 3: the pelvis_gy value is empty",
        ),
        (
            f"{PELVIS_HEADER},pelvis_gx,pelvis_gy,pelvis_gz\n0,1,0,0,0,1,2,3\n0.01,1,0,0,0,1,2,fast\n",
            "line 3: the pelvis_gz value 'fast' is not a number",
        ),
        (
            f"{PELVIS_HEADER},pelvis_ax,pelvis_ay,pelvis_az\n0,1,0,0,0,1,2,3\n0.01,1,0,0,0,1,inf,3\n",
            "line 3: the pelvis accelerometer value is not a number",
        ),
    ],
)
def test_bad_gyro_and_acc_columns(tmp_path, text, expected):
    assert read_error(tmp_path, text) == expected


def test_write_recording_with_gyro_and_acc_round_trip(tmp_path):
    n = 200
    rng = np.random.default_rng(11)
    rec = random_recording(n=n, sensors=("pelvis", "left_shank"), seed=4)
    gyro = {"pelvis": rng.normal(size=(n, 3)) * 5, "right_foot": rng.normal(size=(n, 3)) * 5}
    acc = {"left_shank": rng.normal(size=(n, 3)) * 20}
    rec = Recording(rec.time_s, rec.quaternions, gyro=gyro, acc=acc)
    p = tmp_path / "raw.csv"
    write_recording(p, rec)
    lines = p.read_text().splitlines()
    header = lines[1].split(",")  # per sensor in SENSORS order: quaternion, gyro, acc
    assert header == [
        "time",
        *quaternion_columns("pelvis"),
        "pelvis_gx",
        "pelvis_gy",
        "pelvis_gz",
        "right_foot_gx",
        "right_foot_gy",
        "right_foot_gz",
        *quaternion_columns("left_shank"),
        "left_shank_ax",
        "left_shank_ay",
        "left_shank_az",
    ]
    first = lines[2].split(",")
    assert len(first[5].split(".")[1]) == 6 and len(first[15].split(".")[1]) == 5
    back = read_recording(p)
    np.testing.assert_allclose(back.gyro["pelvis"], gyro["pelvis"], atol=5e-7)
    np.testing.assert_allclose(back.gyro["right_foot"], gyro["right_foot"], atol=5e-7)
    np.testing.assert_allclose(back.acc["left_shank"], acc["left_shank"], atol=5e-6)
    assert back.all_sensors == ["pelvis", "right_foot", "left_shank"]
    assert [q.name for q in tmp_path.iterdir()] == ["raw.csv"]  # no temporary file left


def test_write_recording_replaces_an_existing_file_whole(tmp_path):
    p = tmp_path / "r.csv"
    p.write_text("x" * 100_000)
    write_recording(p, random_recording(n=3, sensors=("pelvis",)))
    assert p.read_text().startswith("# sampling_rate_hz: 100\ntime,pelvis_qw")
    assert len(p.read_text().splitlines()) == 5
    assert sorted(q.name for q in tmp_path.iterdir()) == ["r.csv"]
