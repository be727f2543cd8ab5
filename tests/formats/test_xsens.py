"""Xsens MT Manager exports -> recording: literal files for each layout and error, the
``gaitdash convert xsens`` command in a subprocess, and the real OpenSense and
scikit-kinematics exports (skipped when ../shared/data is absent)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from gaitdash.core.calibration import calibrate
from gaitdash.core.errors import RecordingError
from gaitdash.formats.recording_csv import read_recording
from gaitdash.formats.xsens import convert_xsens, device_id, parse_sensor_map, read_xsens_file
from scipy.spatial.transform import Rotation

HEADER = "// Start Time: Unknown\n// Update Rate: 100.0Hz\n// Filter Profile: human (46.1)\n"
MAT_COLS = [f"Mat[{i}][{j}]" for j in (1, 2, 3) for i in (1, 2, 3)]  # column-major, as MT Manager

OPENSENSE = {
    "00B42279": "pelvis",
    "00B4227C": "right_thigh",
    "00B4227D": "right_shank",
    "00B421EF": "right_foot",
    "00B421EE": "left_thigh",
    "00B421ED": "left_shank",
    "00B421E6": "left_foot",
}
OPENSENSE_MAP = ",".join(f"{k}={v}" for k, v in OPENSENSE.items())


def run(*args):
    return subprocess.run(
        [sys.executable, "-m", "gaitdash.cli", *map(str, args)],
        check=False,
        capture_output=True,
        text=True,
        timeout=300,
    )


def rotations(n, seed=0):
    rng = np.random.default_rng(seed)
    return Rotation.from_rotvec(rng.normal(size=(n, 3)))


def mat_file(path, counters, rots, acc=None, sep="\t", header=HEADER, utc=True):
    """An MT Manager export with the rotation matrix (column-major listing)."""
    cols = ["PacketCounter", "SampleTimeFine"] + (["Year", "UTC_Valid"] if utc else [])
    cols += ["Acc_X", "Acc_Y", "Acc_Z"] if acc is not None else []
    cols += MAT_COLS
    lines = [sep.join(cols)]
    m = rots.as_matrix()
    for k, c in enumerate(counters):
        cells = [f"{c:05d}", ""] + (["", ""] if utc else [])
        if acc is not None:
            cells += [f"{v:.6f}" for v in acc[k]]
        cells += [f"{m[k, i, j]:.6f}" for j in range(3) for i in range(3)]
        lines.append(sep.join(cells))
    path.write_text(header + "\n".join(lines) + "\n")
    return path


def quat_file(
    path,
    counters,
    rots,
    gyro=None,
    acc=None,
    sep=",",
    names=("Quat_q0", "Quat_q1", "Quat_q2", "Quat_q3"),
    header=HEADER,
    counter="PacketCounter",
):
    cols = [counter, *names]
    if gyro is not None:
        cols += ["Gyr_X", "Gyr_Y", "Gyr_Z"]
    if acc is not None:
        cols += ["Acc_X", "Acc_Y", "Acc_Z"]
    q = rots.as_quat(scalar_first=True)
    lines = [sep.join(cols)]
    for k, c in enumerate(counters):
        cells = [str(c)] + [f"{v:.8f}" for v in q[k]]
        if gyro is not None:
            cells += [f"{v:.6f}" for v in gyro[k]]
        if acc is not None:
            cells += [f"{v:.6f}" for v in acc[k]]
        lines.append(sep.join(cells))
    path.write_text(header + "\n".join(lines) + "\n")
    return path


def error_of(fn, *args, **kwargs) -> str:
    with pytest.raises(RecordingError) as info:
        fn(*args, **kwargs)
    msg = str(info.value)
    assert msg and "\n" not in msg
    return msg


def same_rotation(q, r, atol=1e-5):
    dots = np.abs(np.einsum("ij,ij->i", q, r.as_quat(scalar_first=True)))
    np.testing.assert_allclose(dots, 1.0, atol=atol)


# --------------------------------------------------------------------------- names and maps


def test_device_id_is_the_hex_suffix_else_the_stem():
    assert device_id("MT_012005D6_009-001_00B42279.txt") == "00B42279"
    assert device_id("/x/y/rec_00b40b91.txt") == "00B40B91"
    assert device_id("walking_xsens_lowerLeg.txt") == "walking_xsens_lowerLeg"


def test_parse_sensor_map():
    assert parse_sensor_map(["00B42279=pelvis, _00B4227C=right_thigh", "x=left_foot"]) == {
        "00B42279": "pelvis",
        "_00B4227C": "right_thigh",
        "x": "left_foot",
    }
    assert "must look like" in error_of(parse_sensor_map, "00B42279:pelvis")
    msg = error_of(parse_sensor_map, "00B42279=hip")
    assert "'hip' is not a sensor name" in msg and "right_thigh" in msg
    assert "twice" in error_of(parse_sensor_map, "00B42279=pelvis,_00b42279=left_foot")
    assert "gives pelvis to both" in error_of(parse_sensor_map, "A=pelvis,B=pelvis")
    assert "empty" in error_of(parse_sensor_map, " , ")


# --------------------------------------------------------------------------- layouts


def test_matrix_layout_tab_separated_aligned_on_counters(tmp_path):
    r1, r2 = rotations(8, 1), rotations(8, 2)
    acc = np.random.default_rng(3).normal(size=(8, 3))
    a = mat_file(tmp_path / "MT_x_00B40B91.txt", range(10, 18), r1, acc=acc)  # 10..17
    b = mat_file(tmp_path / "MT_x_00B40B92.txt", range(12, 20), r2)  # 12..19
    conv = convert_xsens([a, b], "00B40B91=pelvis,00b40b92=left_foot")
    rec = conv.recording
    assert rec.sensors == ["pelvis", "left_foot"]
    np.testing.assert_allclose(rec.time_s, np.arange(6) / 100.0)  # counters 12..17
    same_rotation(rec.quaternions["pelvis"], r1[2:])
    same_rotation(rec.quaternions["left_foot"], r2[:6])
    np.testing.assert_allclose(rec.acc["pelvis"], acc[2:], atol=1e-6)
    assert "left_foot" not in rec.acc and rec.gyro == {}
    assert conv.comments["xsens_dropped_samples"] == (
        "pelvis 2 at start, 0 inside, 0 at end; left_foot 0 at start, 0 inside, 2 at end"
    )
    assert conv.comments["xsens_first_packet_counter"] == "12"
    assert conv.comments["xsens_update_rate_hz"] == "100"
    assert conv.files["pelvis"].orientation == "matrix"


def test_matrix_is_sensor_to_global_listed_column_major(tmp_path):
    # a sensor turned +90° about global z: its x axis points along global y
    r = Rotation.from_euler("z", [[90.0]], degrees=True)
    f = read_xsens_file(mat_file(tmp_path / "a_00000001.txt", [5], r))
    np.testing.assert_allclose(
        Rotation.from_quat(f.quaternions, scalar_first=True).apply([1, 0, 0]),
        [[0, 1, 0]],
        atol=1e-6,
    )
    text = (tmp_path / "a_00000001.txt").read_text().splitlines()[-1].split("\t")
    # Mat[1][1] Mat[2][1] Mat[3][1] (first column = x axis in global) = 0 1 0
    assert [float(v) for v in text[4:7]] == [0.0, 1.0, 0.0]


def test_quaternion_layout_comma_separated_with_gyro_and_acc(tmp_path):
    r = rotations(5, 4)
    rng = np.random.default_rng(5)
    gyro, acc = rng.normal(size=(5, 3)), rng.normal(size=(5, 3))
    p = quat_file(tmp_path / "s_0000ABCD.txt", range(100, 105), r, gyro=gyro, acc=acc)
    rec = convert_xsens([p], {"0000abcd": "right_shank"}).recording
    assert rec.sensors == ["right_shank"]
    same_rotation(rec.quaternions["right_shank"], r, atol=1e-7)
    np.testing.assert_allclose(rec.gyro["right_shank"], gyro, atol=1e-6)
    np.testing.assert_allclose(rec.acc["right_shank"], acc, atol=1e-6)


def test_older_layout_counter_quat_wxyz_trailing_tabs_and_sample_rate(tmp_path):
    text = (
        "// Start Time: 0\n// Sample rate: 50.0Hz\n// Scenario: 4.9\n"
        "Counter\tAcc_X\tAcc_Y\tAcc_Z\tQuat_w\tQuat_x\tQuat_y\tQuat_z\n"
        " 2552\t0.1\t0.2\t9.8\t1.0\t0.0\t0.0\t0.0\t\n"
        " 2553\t0.1\t0.2\t9.8\t0.0\t1.0\t0.0\t0.0\t\n"
    )
    p = tmp_path / "data_xsens.txt"
    p.write_text(text)
    f = read_xsens_file(p)
    assert f.sampling_rate_hz == 50.0 and f.orientation == "quaternion"
    np.testing.assert_array_equal(f.counter, [2552, 2553])
    np.testing.assert_allclose(f.quaternions, [[1, 0, 0, 0], [0, 1, 0, 0]])
    rec = convert_xsens([p], "data_xsens=pelvis").recording
    np.testing.assert_allclose(rec.time_s, [0.0, 0.02])


def test_counter_wraps_at_65535_and_files_starting_after_the_wrap_align(tmp_path):
    r = rotations(6, 6)
    a = quat_file(tmp_path / "a_00000001.txt", [65533, 65534, 65535, 0, 1, 2], r)
    b = quat_file(tmp_path / "b_00000002.txt", [65535, 0, 1, 2, 3, 4], r)
    f = read_xsens_file(a)
    np.testing.assert_array_equal(f.counter, [65533, 65534, 65535, 65536, 65537, 65538])
    conv = convert_xsens([a, b], "00000001=pelvis,00000002=right_foot")
    rec = conv.recording
    np.testing.assert_allclose(rec.time_s, [0, 0.01, 0.02, 0.03])
    same_rotation(rec.quaternions["pelvis"], r[2:])
    same_rotation(rec.quaternions["right_foot"], r[:4])
    assert conv.comments["xsens_first_packet_counter"] == "65535"


def test_missing_packets_leave_gaps_in_time(tmp_path):
    r = rotations(5, 7)
    a = quat_file(tmp_path / "a_00000001.txt", [1, 2, 3, 4, 5], r)
    b = quat_file(tmp_path / "b_00000002.txt", [1, 2, 4, 5, 6], r)
    conv = convert_xsens([a, b], "00000001=pelvis,00000002=left_thigh")
    np.testing.assert_allclose(conv.recording.time_s, [0, 0.01, 0.03, 0.04])
    assert (
        "pelvis 0 at start, 1 inside, 0 at end; left_thigh 0 at start, 0 inside, 1 at end"
        == conv.comments["xsens_dropped_samples"]
    )
    assert "1 gap" in conv.notes[0]


def test_raw_signal_file_without_orientation(tmp_path):
    text = (
        "// Sample rate: 120.0Hz\nCounter\tAcc_X\tAcc_Y\tAcc_Z\tGyr_X\tGyr_Y\tGyr_Z\tMag_X\t\n"
        "37328\t-9.4\t-1.3\t-1.9\t-0.01\t0.008\t-0.01\t0.8\t\n"
        "37329\t-9.5\t-1.0\t-1.7\t-0.02\t-0.000\t0.013\t0.8\t\n"
    )
    p = tmp_path / "walking_xsens_lowerLeg.txt"
    p.write_text(text)
    conv = convert_xsens([p], "walking_xsens_lowerLeg=right_shank")
    rec = conv.recording
    assert rec.quaternions == {} and rec.all_sensors == ["right_shank"]
    np.testing.assert_allclose(rec.gyro["right_shank"], [[-0.01, 0.008, -0.01], [-0.02, 0, 0.013]])
    assert any("no orientation" in n for n in conv.notes)


def test_sampling_rate_hz_fills_a_missing_header_rate_and_must_agree(tmp_path):
    r = rotations(3)
    p = quat_file(tmp_path / "a_00000001.txt", [1, 2, 3], r, header="// Start Time: 0\n")
    assert "give it with --sampling-rate-hz" in error_of(convert_xsens, [p], "00000001=pelvis")
    rec = convert_xsens([p], "00000001=pelvis", sampling_rate_hz=60.0).recording
    np.testing.assert_allclose(rec.time_s, [0, 1 / 60, 2 / 60])
    q = quat_file(tmp_path / "b_00000002.txt", [1, 2, 3], r)
    assert "says Update Rate 100 Hz but --sampling-rate-hz is 60" in error_of(
        convert_xsens, [q], "00000002=pelvis", sampling_rate_hz=60.0
    )


# --------------------------------------------------------------------------- errors


def test_every_file_must_be_mapped_and_every_mapped_id_needs_a_file(tmp_path):
    r = rotations(3)
    a = quat_file(tmp_path / "MT_00B42279.txt", [1, 2, 3], r)
    b = quat_file(tmp_path / "MT_00B42268.txt", [1, 2, 3], r)
    msg = error_of(convert_xsens, [a, b], "00B42279=pelvis")
    assert "MT_00B42268.txt (device 00B42268) is not in --map" in msg
    msg = error_of(convert_xsens, [a], "00B42279=pelvis,00B4227C=right_thigh")
    assert "00B4227C" in msg and "no file" in msg
    c = quat_file(tmp_path / "other_00B42279.txt", [1, 2, 3], r)
    assert "both device 00B42279" in error_of(convert_xsens, [a, c], "00B42279=pelvis")


def test_mismatched_rates(tmp_path):
    r = rotations(3)
    a = quat_file(tmp_path / "a_00000001.txt", [1, 2, 3], r)
    b = quat_file(tmp_path / "b_00000002.txt", [1, 2, 3], r, header="// Update Rate: 60.0Hz\n")
    msg = error_of(convert_xsens, [a, b], "00000001=pelvis,00000002=right_foot")
    assert msg == (
        "the files have different update rates: a_00000001.txt 100 Hz, b_00000002.txt 60 Hz"
    )


def test_bad_matrix_names_file_and_line(tmp_path):
    r = rotations(4, 8)
    p = mat_file(tmp_path / "a_00000001.txt", [1, 2, 3, 4], r)
    lines = p.read_text().splitlines()
    cells = lines[6].split("\t")  # the 3rd data row: line 7 (3 header lines, column row 4)
    cells[6] = f"{float(cells[6]) + 0.2:.6f}"  # Mat[3][1]
    lines[6] = "\t".join(cells)
    p.write_text("\n".join(lines) + "\n")
    msg = error_of(read_xsens_file, p)
    assert msg.startswith(
        "a_00000001.txt line 7: the matrix Mat[1][1]..Mat[3][3] is not a "
        "rotation: its columns are not orthonormal"
    ), msg


def test_reflection_matrix_is_rejected(tmp_path):
    p = mat_file(tmp_path / "a_00000001.txt", [1], Rotation.identity(1))
    text = p.read_text().replace(
        "1.000000\t0.000000\t0.000000\t0.000000\t1.000000\t0.000000\t0.000000\t0.000000\t1.000000",
        "-1.000000\t0.000000\t0.000000\t0.000000\t1.000000\t0.000000\t0.000000\t0.000000\t1.000000",
    )
    p.write_text(text)
    assert "determinant is -1.000 (a reflection)" in error_of(read_xsens_file, p)


@pytest.mark.parametrize(
    "text, expected",
    [
        (
            "PacketCounter\tSampleTimeFine\n1\t2\n",
            "a_00000001.txt has no orientation, gyroscope or accelerometer columns",
        ),
        (
            "PacketCounter\tRoll\tPitch\tYaw\n1\t0\t0\t0\n",
            "Euler angles Roll/Pitch/Yaw are not supported",
        ),
        (
            "SampleTimeFine\tQuat_q0\tQuat_q1\tQuat_q2\tQuat_q3\n1\t1\t0\t0\t0\n",
            "the column header (line 2) has no PacketCounter column "
            "(found: SampleTimeFine, Quat_q0, ",
        ),
        (
            "PacketCounter\tMat[1][1]\tMat[2][1]\n1\t1\t0\n",
            "a_00000001.txt line 2: incomplete rotation matrix columns: Mat[3][1], ",
        ),
        (
            "PacketCounter\tGyr_X\tGyr_Y\n1\t1\t0\n",
            "a_00000001.txt line 2: incomplete gyroscope columns: Gyr_Z missing",
        ),
        ("// only a header\n", "a_00000001.txt has no column header row"),
        (
            "PacketCounter\tQuat_q0\tQuat_q1\tQuat_q2\tQuat_q3\n",
            "a_00000001.txt has a column header (line 2) but no data rows",
        ),
        (
            "PacketCounter\tQuat_q0\tQuat_q1\tQuat_q2\tQuat_q3\n1\t1\t0\t0\t0\n2\t1\tx\t0\t0\n",
            "a_00000001.txt line 4: the Quat_q1 value 'x' is not a number",
        ),
        (
            "PacketCounter\tQuat_q0\tQuat_q1\tQuat_q2\tQuat_q3\n1\t1\t0\t0\t0\n2\t1\t\t0\t0\n",
            "a_00000001.txt line 4: the Quat_q1 value is missing",
        ),
        (
            "PacketCounter\tQuat_q0\tQuat_q1\tQuat_q2\tQuat_q3\n1\t1\t0\t0\t0\n2\t1\t0\t0\n",
            "a_00000001.txt line 4 has 4 values but the column header (line 2) names 5 columns",
        ),
        (
            "PacketCounter\tQuat_q0\tQuat_q1\tQuat_q2\tQuat_q3\n1\t1\t0\t0\t0\n\n2\t1\t0\t0\t0\n",
            "a_00000001.txt line 4 is empty",
        ),
        (
            "PacketCounter\tQuat_q0\tQuat_q1\tQuat_q2\tQuat_q3\n1\t1\t0\t0\t0\n1\t1\t0\t0\t0\n",
            "a_00000001.txt line 4: PacketCounter 1 repeats the line before",
        ),
        (
            "PacketCounter\tQuat_q0\tQuat_q1\tQuat_q2\tQuat_q3\n9\t1\t0\t0\t0\n5\t1\t0\t0\t0\n",
            "a_00000001.txt line 4: PacketCounter goes back from 9 to 5",
        ),
        (
            "PacketCounter\tQuat_q0\tQuat_q1\tQuat_q2\tQuat_q3\n1.5\t1\t0\t0\t0\n",
            "a_00000001.txt line 3: PacketCounter 1.5 is not a whole number from 0 to 65535",
        ),
        (
            "PacketCounter\tQuat_q0\tQuat_q1\tQuat_q2\tQuat_q3\n1\t1\t0\t0\t0\n2\t0\t0\t0\t0\n",
            "a_00000001.txt line 4: "
            "the quaternion (Quat_q0, Quat_q1, Quat_q2, Quat_q3) has norm 0.000",
        ),
    ],
)
def test_bad_files_give_one_clear_line(tmp_path, text, expected):
    p = tmp_path / "a_00000001.txt"
    p.write_text("// Update Rate: 100.0Hz\n" + text)
    msg = error_of(convert_xsens, [p], "00000001=pelvis")
    assert expected in msg, msg


def test_files_without_common_counters(tmp_path):
    r = rotations(3)
    a = quat_file(tmp_path / "a_00000001.txt", [1, 2, 3], r)
    b = quat_file(tmp_path / "b_00000002.txt", [7, 8, 9], r)
    msg = error_of(convert_xsens, [a, b], "00000001=pelvis,00000002=left_foot")
    assert "share no packet counter value" in msg and "a_00000001.txt 1-3" in msg


def test_not_found_and_binary(tmp_path):
    assert "file not found" in error_of(read_xsens_file, tmp_path / "nope_00000001.txt")
    p = tmp_path / "x_00000001.mtb"
    p.write_bytes(b"\x00\x01\x02binary")
    assert "not a text export" in error_of(read_xsens_file, p)


# --------------------------------------------------------------------------- command line


def test_cli_converts_and_the_recording_reads_back(tmp_path):
    r = rotations(20, 9)
    acc = np.tile([0.0, 0.0, 9.81], (20, 1))
    a = mat_file(tmp_path / "MT_00B42279.txt", range(20), r, acc=acc)
    b = mat_file(tmp_path / "MT_00B421E6.txt", range(3, 23), r, acc=acc)
    out = tmp_path / "rec.csv"
    proc = run(
        "convert",
        "xsens",
        a,
        b,
        "--map",
        "00B42279=pelvis",
        "--map",
        "00B421E6=left_foot",
        "--out",
        out,
    )
    assert proc.returncode == 0, proc.stderr
    assert "wrote 17 samples of 2 sensors, with accelerometer" in proc.stdout
    assert (
        "pelvis 3 at start, 0 inside, 0 at end; left_foot 0 at start, 0 inside, 3 at end"
        in proc.stderr
    )
    rec = read_recording(out)
    assert rec.sensors == ["pelvis", "left_foot"] and set(rec.acc) == {"pelvis", "left_foot"}
    assert rec.metadata["xsens_devices"] == "pelvis=00B42279, left_foot=00B421E6"
    assert rec.metadata["xsens_dropped_samples"].startswith("pelvis 3 at start")
    same_rotation(rec.quaternions["pelvis"], r[3:])
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_cli_error_is_one_line_and_nothing_is_written(tmp_path):
    r = rotations(3)
    a = quat_file(tmp_path / "MT_00B42279.txt", [1, 2, 3], r)
    b = quat_file(tmp_path / "MT_00B42268.txt", [1, 2, 3], r)
    out = tmp_path / "rec.csv"
    out.write_text("old content\n")
    for args in (
        ["--map", "00B42279=pelvis"],
        ["--map", "00B42279=pelvis,00B42268=torso"],
        ["--map", "00B42279=pelvis,00B42268=left_foot", "--sampling-rate-hz", "50"],
        ["--map", "00B42279=pelvis,00B42268=left_foot", "--rate-hz", "50"],  # its old name
    ):
        proc = run("convert", "xsens", a, b, *args, "--out", out)
        assert proc.returncode == 2, proc.stderr
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
        assert "Traceback" not in proc.stderr
    assert out.read_text() == "old content\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "MT_00B42268.txt",
        "MT_00B42279.txt",
        "rec.csv",
    ]
    proc = run(
        "convert", "xsens", a, "--map", "00B42279=pelvis", "--out", tmp_path / "no" / "r.csv"
    )
    assert proc.returncode == 2 and "does not exist" in proc.stderr


def test_cli_pelvis_forward_turns_the_pelvis_frame(tmp_path):
    r = rotations(4, 10)
    gyro = np.random.default_rng(1).normal(size=(4, 3))
    a = quat_file(tmp_path / "MT_00B42279.txt", [1, 2, 3, 4], r, gyro=gyro)
    out = tmp_path / "rec.csv"
    proc = run(
        "convert", "xsens", a, "--map", "00B42279=pelvis", "--out", out, "--pelvis-forward", "z"
    )
    assert proc.returncode == 0, proc.stderr
    rec = read_recording(out)
    turned = r * Rotation.from_euler("x", [180.0], degrees=True)
    same_rotation(rec.quaternions["pelvis"], turned, atol=1e-6)
    np.testing.assert_allclose(rec.gyro["pelvis"], gyro * [1, -1, -1], atol=2e-6)
    assert "180 deg about its x axis" in rec.metadata["pelvis_frame_turned"]


# --------------------------------------------------------------------------- real data


def opensense_files(shared_data) -> list[Path]:
    folder = shared_data / "opensense_example" / "IMUData"
    return [next(folder.glob(f"*_{i}.txt")) for i in OPENSENSE]


@pytest.fixture(scope="module")
def opensense(shared_data, tmp_path_factory):
    d = tmp_path_factory.mktemp("opensense")
    out = d / "rec.csv"
    proc = run(
        "convert",
        "xsens",
        *opensense_files(shared_data),
        "--map",
        OPENSENSE_MAP,
        "--out",
        out,
        "--pelvis-forward",
        "z",
    )
    assert proc.returncode == 0, proc.stderr
    return d, out, proc


def test_real_opensense_recording(opensense, shared_data):
    _, out, _ = opensense
    rec = read_recording(out)
    assert rec.sensors == list(OPENSENSE.values())
    assert rec.sampling_rate_hz == pytest.approx(100.0)
    assert rec.n_samples == 2432 and rec.duration_s == pytest.approx(24.31)
    assert set(rec.acc) == set(OPENSENSE.values()) and rec.gyro == {}
    # standing 0-4 s: every sensor still, pelvis sensor x axis near vertical
    cal = calibrate(rec.time_s, rec.quaternions, (0.0, 4.0))
    assert cal.pelvis_tilt_deg < 45.0
    assert cal.pelvis_tilt_deg == pytest.approx(16.7, abs=0.5)
    assert max(cal.spread_deg.values()) < 2.0
    # z up: the accelerometer (specific force, sensor frame) turned to global reads +g on z
    for s in rec.sensors:
        g = Rotation.from_quat(rec.quaternions[s][:400], scalar_first=True).apply(rec.acc[s][:400])
        np.testing.assert_allclose(g.mean(axis=0), [0, 0, 9.81], atol=0.15)


def test_real_opensense_matches_opensims_own_quaternion_table(shared_data):
    """OpenSim's XsensDataReader wrote ..._Facing_negX.sto from this trial: same orientations."""
    from gaitdash.formats.opensim import read_opensim_sto

    rec = convert_xsens(opensense_files(shared_data), OPENSENSE_MAP).recording
    sto = read_opensim_sto(
        shared_data
        / "opensense_example"
        / "tests_resources"
        / "MT_012005D6_009-quaternions_calibration_trial_Facing_negX.sto",
        ground="z-up",
    ).recording
    assert sto.n_samples == 401
    for s in OPENSENSE.values():
        dots = np.abs(np.einsum("ij,ij->i", sto.quaternions[s], rec.quaternions[s][6:407]))
        assert np.degrees(2 * np.arccos(np.minimum(dots, 1.0))).max() < 1e-3


def test_real_opensense_analyze_finds_cycles_on_both_sides(opensense):
    d, out, _ = opensense
    # the subject turns round every few steps: the turn cycles are kept here (by default they
    # are rejected with the reason "turn"; tests/test_opensense_pipeline.py checks that)
    proc = run("analyze", out, "--out", d / "results", "--keep-turns")
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((d / "results" / "summary.json").read_text())
    for side in ("right", "left"):
        s = summary["sides"][side]
        assert s["cycles"] >= 8, s
        assert 45 < s["stance_percent"]["mean"] < 70
        assert 50 < s["parameters"]["KFE3"]["mean"] < 75  # peak swing knee flexion


def test_real_opensense_pelvis_facing_forward_is_noticed(shared_data, tmp_path):
    """This subject's pelvis sensor has z forward (OpenSense's own setup: base_heading_axis z)."""
    proc = run(
        "convert",
        "xsens",
        *opensense_files(shared_data),
        "--map",
        OPENSENSE_MAP,
        "--out",
        tmp_path / "rec.csv",
    )
    assert proc.returncode == 0, proc.stderr
    assert "--pelvis-forward z" in proc.stderr


def test_real_torso_file_must_be_left_out(shared_data, tmp_path):
    torso = next((shared_data / "opensense_example" / "IMUData").glob("*_00B42268.txt"))
    proc = run(
        "convert",
        "xsens",
        *opensense_files(shared_data),
        torso,
        "--map",
        OPENSENSE_MAP,
        "--out",
        tmp_path / "rec.csv",
    )
    assert proc.returncode == 2
    assert "(device 00B42268) is not in --map" in proc.stderr
    assert not (tmp_path / "rec.csv").exists()


def test_real_skinematics_gyro_only_thigh_and_shank(shared_data, tmp_path):
    folder = shared_data / "skinematics_xsens_walking_thigh_shank"
    out = tmp_path / "rec.csv"
    proc = run(
        "convert",
        "xsens",
        folder / "walking_xsens_upperLeg.txt",
        folder / "walking_xsens_lowerLeg.txt",
        "--map",
        "walking_xsens_upperLeg=right_thigh,walking_xsens_lowerLeg=right_shank",
        "--out",
        out,
    )
    assert proc.returncode == 0, proc.stderr
    with pytest.raises(RecordingError, match="pelvis sensor is missing"):
        read_recording(out)
    rec = read_recording(out, require_pelvis=False)
    assert rec.quaternions == {} and set(rec.gyro) == {"right_thigh", "right_shank"}
    assert rec.n_samples == 3511 and rec.sampling_rate_hz == pytest.approx(120.0, rel=1e-4)
    # README: shank Gyr_Z is sagittal, swing peaks every ~1.25 s
    gz = rec.gyro["right_shank"][:, 2]
    assert np.abs(gz).max() > 3.0


def test_real_skinematics_quaternions_map_to_z_up(shared_data):
    f = read_xsens_file(shared_data / "skinematics_xsens_walking_thigh_shank" / "data_xsens.txt")
    assert f.sampling_rate_hz == 50.0 and f.orientation == "quaternion" and f.n_samples == 953
    g = Rotation.from_quat(f.quaternions[:50], scalar_first=True).apply(f.acc[:50]).mean(axis=0)
    assert g[2] > 9.5 and np.hypot(g[0], g[1]) < 0.6
