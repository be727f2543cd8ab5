"""OpenSim quaternion tables (.sto): literal tables, ground frames, errors, the writer's round
trip, ``gaitdash convert opensim-sto`` in a subprocess, and the OpenSense test tables."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from gaitdash.core.calibration import calibrate
from gaitdash.core.errors import CalibrationError, RecordingError
from gaitdash.core.recording import Recording
from gaitdash.core.segments import SENSORS
from gaitdash.formats.opensim import OPENSENSE_NAMES, read_opensim_sto, write_opensim_sto
from gaitdash.formats.recording_csv import read_recording
from scipy.spatial.transform import Rotation

HEAD = "\nDataRate=100.000000\nDataType=Quaternion\nversion=3\nOpenSimVersion=4.1\nendheader\n"
X90 = Rotation.from_euler("x", 90, degrees=True)


def run(*args):
    return subprocess.run(
        [sys.executable, "-m", "gaitdash.cli", *map(str, args)],
        check=False,
        capture_output=True,
        text=True,
        timeout=300,
    )


def table(path, columns: dict[str, Rotation], t=None, head=HEAD):
    n = len(next(iter(columns.values())))
    t = np.arange(n) / 100.0 + 417.0 if t is None else t
    lines = ["\t".join(["time", *columns])]
    quats = {c: r.as_quat(scalar_first=True) for c, r in columns.items()}
    for k in range(n):
        cells = [f"{t[k]:g}"] + [",".join(repr(float(v)) for v in quats[c][k]) for c in columns]
        lines.append("\t".join(cells))
    path.write_text(head + "\n".join(lines) + "\n")
    return path


def rots(n, seed):
    return Rotation.from_rotvec(np.random.default_rng(seed).normal(size=(n, 3)))


def same(q, r, atol=1e-9):
    dots = np.abs(np.einsum("ij,ij->i", q, r.as_quat(scalar_first=True)))
    np.testing.assert_allclose(dots, 1.0, atol=atol)


def error_of(fn, *args, **kwargs) -> str:
    with pytest.raises(RecordingError) as info:
        fn(*args, **kwargs)
    msg = str(info.value)
    assert msg and "\n" not in msg
    return msg


# --------------------------------------------------------------------------- reading


def test_opensense_names_mapped_others_ignored_and_y_up_rotated(tmp_path):
    cols = {
        "torso_imu": rots(4, 1),
        "pelvis_imu": rots(4, 2),
        "tibia_r_imu": rots(4, 3),
        "calcn_l_imu": rots(4, 4),
    }
    p = table(tmp_path / "t.sto", cols)
    conv = read_opensim_sto(p)
    rec = conv.recording
    assert rec.sensors == ["pelvis", "right_shank", "left_foot"]
    assert conv.ignored == ["torso_imu"]
    assert conv.columns == {
        "pelvis_imu": "pelvis",
        "tibia_r_imu": "right_shank",
        "calcn_l_imu": "left_foot",
    }
    assert conv.header["DataRate"] == "100.000000"
    np.testing.assert_allclose(rec.time_s, 417 + np.arange(4) / 100)
    # y-up ground -> z-up global: q_z = R_x(90°) ⊗ q_y
    same(rec.quaternions["pelvis"], X90 * cols["pelvis_imu"])
    same(rec.quaternions["left_foot"], X90 * cols["calcn_l_imu"])
    asis = read_opensim_sto(p, ground="z-up").recording
    same(asis.quaternions["right_shank"], cols["tibia_r_imu"])


def test_y_up_vertical_becomes_z_up_vertical(tmp_path):
    # a sensor whose x axis points up in OpenSim's y-up ground
    up_in_y = Rotation.from_euler("z", [[90.0]], degrees=True)  # x -> +y
    p = table(tmp_path / "t.sto", {"pelvis_imu": up_in_y})
    rec = read_opensim_sto(p).recording
    x = Rotation.from_quat(rec.quaternions["pelvis"], scalar_first=True).apply([1, 0, 0])
    np.testing.assert_allclose(x, [[0, 0, 1]], atol=1e-12)


def test_explicit_map_replaces_the_default(tmp_path):
    cols = {"pelvis_imu": rots(3, 1), "shin": rots(3, 2), "pelvis": rots(3, 3)}
    p = table(tmp_path / "t.sto", cols)
    conv = read_opensim_sto(p, {"shin": "left_shank", "pelvis": "pelvis"}, ground="z-up")
    assert conv.recording.sensors == ["pelvis", "left_shank"]
    same(conv.recording.quaternions["pelvis"], cols["pelvis"])
    assert conv.ignored == ["pelvis_imu"]
    # by default a column named like a gaitdash sensor is taken, and here clashes
    assert "columns pelvis_imu and pelvis both give pelvis" in error_of(read_opensim_sto, p)


def test_header_variants(tmp_path):
    # no name line, no DataRate, CRLF line endings, trailing tab
    text = (
        "DataType=Quaternion\r\nendheader\r\ntime\tpelvis_imu\t\r\n"
        "0\t1,0,0,0\t\r\n0.01\t0,1,0,0\t\r\n"
    )
    p = tmp_path / "t.sto"
    p.write_text(text, newline="")
    rec = read_opensim_sto(p, ground="z-up").recording
    np.testing.assert_allclose(rec.quaternions["pelvis"], [[1, 0, 0, 0], [0, 1, 0, 0]])


@pytest.mark.parametrize(
    "text, expected",
    [
        (
            "DataType=Quaternion\ntime\tpelvis_imu\n0\t1,0,0,0\n",
            "is not an OpenSim table: no 'endheader'",
        ),
        (
            "DataType=Vec3\nendheader\ntime\tpelvis_imu\n0\t1,0,0\n",
            "holds DataType=Vec3, not an orientation table",
        ),
        ("endheader\nframe\tpelvis_imu\n0\t1,0,0,0\n", "line 2: the first column must be 'time'"),
        ("endheader\n", "has no column names after 'endheader'"),
        ("endheader\ntime\tpelvis_imu\n", "has column names (line 2) but no data rows"),
        (
            "endheader\ntime\tpelvis_imu\tpelvis_imu\n0\t1,0,0,0\t1,0,0,0\n",
            "line 2: column 'pelvis_imu' appears twice",
        ),
        (
            "endheader\ntime\ttorso_imu\tchest\n0\t1,0,0,0\t1,0,0,0\n",
            "has no OpenSense IMU column (pelvis_imu, femur_r_imu",
        ),
        (
            "endheader\ntime\tpelvis_imu\n0\t1,0,0,0\n0.01\t1,0,0\n",
            "line 4: the pelvis_imu cell '1,0,0' is not a quaternion w,x,y,z",
        ),
        (
            "endheader\ntime\tpelvis_imu\n0\t1,0,0,0\n0.01\n",
            "line 4 has 1 cells but the column names name 2",
        ),
        ("endheader\ntime\tpelvis_imu\n0\t1,0,0,0\n\n0.02\t1,0,0,0\n", "line 4 is empty"),
        (
            "endheader\ntime\tpelvis_imu\n0\t1,0,0,0\n0.01\t1,x,0,0\n",
            "line 4: the pelvis_imu value '1,x,0,0' is not a number",
        ),
        (
            "endheader\ntime\tpelvis_imu\n0\t1,0,0,0\n0\t1,0,0,0\n",
            "t.sto line 4: time 0.000000 s does not increase",
        ),
        (
            "endheader\ntime\tpelvis_imu\n0\t1,0,0,0\n0.01\t0,0,0,0\n",
            "t.sto line 4: the pelvis_imu quaternion (pelvis) is zero",
        ),
        (
            "endheader\ntime\tpelvis_imu\n0\t1,0,0,0\n0.01\tnan,nan,nan,nan\n",
            "t.sto line 4: the pelvis_imu value is missing or not a number",
        ),
    ],
)
def test_bad_tables_give_one_clear_line(tmp_path, text, expected):
    p = tmp_path / "t.sto"
    p.write_text(text)
    msg = error_of(read_opensim_sto, p)
    assert expected in msg, msg


def test_map_naming_a_missing_column(tmp_path):
    p = table(tmp_path / "t.sto", {"pelvis_imu": rots(2, 1)})
    msg = error_of(read_opensim_sto, p, {"hip_imu": "pelvis"})
    assert msg == "--map names hip_imu but t.sto has no such column (its columns: pelvis_imu)"


def test_bad_ground_and_missing_file(tmp_path):
    assert "ground must be one of y-up, z-up" in error_of(
        read_opensim_sto, tmp_path / "x.sto", ground="x-up"
    )
    assert "file not found" in error_of(read_opensim_sto, tmp_path / "x.sto")


# --------------------------------------------------------------------------- writing


def test_writer_round_trip_z_up_to_y_up_and_back(tmp_path):
    n = 300
    rng = np.random.default_rng(7)
    qs = {s: rots(n, i).as_quat(scalar_first=True) for i, s in enumerate(SENSORS)}
    qs["right_foot"][::3] *= -1  # signs are kept
    rec = Recording(5.0 + np.arange(n) / 100.0, qs, gyro={"pelvis": rng.normal(size=(n, 3))})
    p = tmp_path / "out.sto"
    write_opensim_sto(p, rec)
    lines = p.read_text().splitlines()
    assert lines[:5] == [
        "DataRate=100.000000",
        "DataType=Quaternion",
        "version=3",
        "OpenSimVersion=4.1",
        "endheader",
    ]
    assert lines[5].split("\t") == ["time", *OPENSENSE_NAMES]
    assert lines[6].split("\t")[0] == "5.000000" and lines[6].count(",") == 3 * 7
    back = read_opensim_sto(p).recording
    assert back.sensors == list(SENSORS)
    np.testing.assert_allclose(back.time_s, rec.time_s, atol=5e-7)
    for s in SENSORS:
        np.testing.assert_allclose(back.quaternions[s], qs[s], atol=2e-10)
    # the file itself is y-up: the pelvis as written is R_x(90°)* of the z-up one
    asis = read_opensim_sto(p, ground="z-up").recording
    same(
        asis.quaternions["pelvis"],
        X90.inv() * Rotation.from_quat(qs["pelvis"], scalar_first=True),
        atol=1e-9,
    )
    assert [q.name for q in tmp_path.iterdir()] == ["out.sto"]  # no temporary file left


def test_writer_names_and_z_up(tmp_path):
    rec = Recording(np.array([0.0, 0.5]), {"left_thigh": np.array([[1.0, 0, 0, 0], [0, 0, 1, 0]])})
    p = tmp_path / "out.sto"
    write_opensim_sto(p, rec, names={"left_thigh": "femur_l"}, ground="z-up")
    text = p.read_text()
    assert "DataRate=2.000000\n" in text
    assert text.endswith(
        "time\tfemur_l\n0.000000\t1.0000000000,0.0000000000,0.0000000000,"
        "0.0000000000\n0.500000\t0.0000000000,0.0000000000,1.0000000000,"
        "0.0000000000\n"
    )
    back = read_opensim_sto(p, {"femur_l": "left_thigh"}, ground="z-up").recording
    np.testing.assert_allclose(back.quaternions["left_thigh"], rec.quaternions["left_thigh"])
    with pytest.raises(RecordingError, match="no orientations"):
        write_opensim_sto(p, Recording(np.array([0.0]), {}))


# --------------------------------------------------------------------------- command line


def test_cli_convert_opensim(tmp_path):
    p = table(
        tmp_path / "t.sto",
        {"torso_imu": rots(5, 1), "pelvis_imu": rots(5, 2), "femur_l_imu": rots(5, 3)},
    )
    out = tmp_path / "rec.csv"
    proc = run("convert", "opensim-sto", p, "--out", out, "--ground", "z-up")
    assert proc.returncode == 0, proc.stderr
    assert "ignored column torso_imu" in proc.stderr
    assert "wrote 5 samples of 2 sensors" in proc.stdout
    rec = read_recording(out)
    assert rec.sensors == ["pelvis", "left_thigh"]
    assert rec.metadata["opensim_ground"] == "z-up (as is)"
    assert rec.metadata["opensim_columns"] == "pelvis=pelvis_imu, left_thigh=femur_l_imu"
    proc = run("convert", "opensim-sto", p, "--out", out, "--map", "femur_l_imu=left_foot")
    assert proc.returncode == 0, proc.stderr
    rec = read_recording(out, require_pelvis=False)
    assert rec.sensors == ["left_foot"] and "no pelvis orientation" in proc.stderr


def test_cli_opensim_errors(tmp_path):
    p = tmp_path / "t.sto"
    p.write_text("endheader\ntime\tpelvis_imu\n0\t1,0,0,0\n0.01\t1,0,0\n")
    out = tmp_path / "rec.csv"
    for args in ([], ["--map", "pelvis_imu=spine"], ["--map", "hip=pelvis"]):
        proc = run("convert", "opensim-sto", p, "--out", out, *args)
        assert proc.returncode == 2
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    assert not out.exists()


# --------------------------------------------------------------------------- real data


def resources(shared_data):
    return shared_data / "opensense_example" / "tests_resources"


def test_real_opensense_tables_are_in_the_xsens_z_up_frame(shared_data, tmp_path):
    p = resources(shared_data) / "MT_012005D6_009-quaternions_calibration_trial_Facing_X.sto"
    conv = read_opensim_sto(p, ground="z-up")
    rec = conv.recording
    assert rec.sensors == list(SENSORS) and conv.ignored == ["torso_imu"]
    assert rec.n_samples == 2001 and rec.sampling_rate_hz == pytest.approx(100.0)
    assert rec.time_s[0] == pytest.approx(180.0)
    cal = calibrate(rec.time_s, rec.quaternions, (180.0, 184.0))
    assert cal.pelvis_tilt_deg < 45 and max(cal.spread_deg.values()) < 2.0
    # read as OpenSim's usual y-up, the pelvis would lie on its side; the command says so
    y_up = read_opensim_sto(p).recording
    with pytest.raises(CalibrationError, match="from vertical"):
        calibrate(y_up.time_s, y_up.quaternions, (180.0, 184.0))
    proc = run("convert", "opensim-sto", p, "--out", tmp_path / "rec.csv")
    assert proc.returncode == 0 and "use --ground z-up" in proc.stderr


@pytest.mark.parametrize(
    "name, rows",
    [
        ("MT_012005D6_009-quaternions_RHJCSwinger.sto", 1401),
        ("MT_012005D6_009-quaternions_calibration_trial_Facing_negX.sto", 401),
        ("imuOrientations.sto", 2),
        ("myComplexTasksTrial_orientations.sto", 6),
    ],
)
def test_real_opensense_tables_read(shared_data, name, rows):
    rec = read_opensim_sto(resources(shared_data) / name, ground="z-up").recording
    assert rec.n_samples == rows and rec.sensors == list(SENSORS)


def test_real_round_trip_through_the_writer(shared_data, tmp_path):
    p = resources(shared_data) / "MT_012005D6_009-quaternions_RHJCSwinger.sto"
    rec = read_opensim_sto(p, ground="z-up").recording
    write_opensim_sto(tmp_path / "w.sto", rec, ground="z-up")
    back = read_opensim_sto(tmp_path / "w.sto", ground="z-up").recording
    for s in rec.sensors:
        np.testing.assert_allclose(back.quaternions[s], rec.quaternions[s], atol=1e-10)
