"""The validation statistics on real hardware: two IMUs across a mechanical joint with optical
reference orientations (dfjimu data, Weygers & Kok 2020), fused with ``ahrs``' Madgwick filter.

Bounds come from the physics, not from the figures measured (given in the comments): a 6-axis
filter without magnetometer keeps each sensor within a few degrees of the optical orientation
over a minute (tilt held by gravity, heading by the gyroscope alone, fast motion adds
acceleration errors), so a joint angle, the difference of two sensors, is good to ~2x that;
the main-axis CCC then follows from the angle's range (tens of degrees of SD).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.io
from gaitdash.cli.validate import load_dfjimu_mat
from gaitdash.core.errors import CoreError
from gaitdash.lab.validation import (
    DataFileError,
    dfjimu_validation,
    reference_glitches,
    two_imu_recording,
)
from scipy.spatial.transform import Rotation

FILES = ("1D", "2D", "3D")


def _path(shared_data, name):
    p = shared_data / "dfjimu_weygers_kok_2020" / f"data_{name}_01.mat"
    if not p.is_file():
        pytest.skip(f"{p} is not present")
    return p


@pytest.fixture(scope="module")
def results(shared_data):
    """``results(name) -> (recording, DfjimuValidation)``, each file fused once."""
    pytest.importorskip("ahrs")
    cache = {}

    def get(name):
        if name not in cache:
            rec = load_dfjimu_mat(_path(shared_data, name))
            cache[name] = rec, dfjimu_validation(rec)
        return cache[name]

    return get


each_file = pytest.mark.parametrize("name", FILES)


@each_file
def test_files_load_as_two_imus_at_50_hz(results, name):
    rec, _ = results(name)
    assert rec.sampling_rate_hz == 50.0
    assert rec.acc.shape == rec.gyr.shape == (2, rec.n_samples, 3)
    assert 50 * 55 < rec.n_samples < 50 * 70  # ~60 s
    # still at the start: gravity only, the reference and the accelerometer agree on "up"
    for i in range(2):
        acc = rec.acc[i, :40].mean(axis=0)
        assert np.linalg.norm(acc) == pytest.approx(9.81, abs=0.3)
        up = rec.reference[i][:40].mean().inv().apply([0, 0, 1])
        assert np.degrees(np.arccos(np.dot(acc / np.linalg.norm(acc), up))) < 3.0


@each_file
def test_fused_sensors_stay_near_the_optical_orientations(results, name):
    _, v = results(name)
    assert np.all(v.sensor_error_deg < 8.0), v.sensor_error_deg  # measured 1.8-5.3 deg
    assert v.still_samples >= 25  # ~0.8 s still at the start of every file
    assert np.all(np.abs(np.degrees(v.gyro_bias)) < 2.0)  # deg/s: MEMS-sized biases


@each_file
def test_main_axis_angle_agrees_with_optics(results, name):
    _, v = results(name)
    a = v.agreement
    # alpha: rotation about the hinge (sensor-1 y), the first degree of freedom of every joint
    assert a.reference_sd[0] > 20.0
    assert a.rmse[0] < 6.0, a.rmse  # measured 2.4 (1D), 1.7 (2D), 3.7 (3D)
    assert a.ccc[0] > 0.98 and a.icc[0] > 0.98  # measured 0.999, 0.999, 0.987
    assert a.ccc_ci_low[0] > 0.95


def test_1d_joint(results):
    _, v = results("1D")
    a = v.agreement
    assert a.rmse[0] < 5.0 and a.ccc[0] > 0.99  # measured 2.44 deg, 0.999
    # no motion off the hinge: beta, gamma stay within a few degrees of the optical ones
    assert np.all(a.reference_sd[1:] < 2.0)
    assert np.all(a.rmse[1:] < 3.0)  # measured 0.9, 1.1
    # a CCC of angles that do not move is meaningless: it is low, and reported as it is
    assert np.all(a.ccc[1:] < 0.9)
    # the optical reference of sensor 1 flips by 178 deg for a few samples near t = 15 s
    assert 1 <= v.n_glitches <= 10
    bad = np.flatnonzero(~v.used)
    assert np.all((bad > 14 * 50) & (bad < 16 * 50))


def test_2d_joint(results):
    _, v = results("2D")
    a = v.agreement
    assert a.reference_sd[0] > 20 and a.reference_sd[2] > 20 and a.reference_sd[1] < 2
    assert a.rmse[0] < 6.0 and a.rmse[2] < 6.0  # measured 1.7, 2.1
    assert a.ccc[2] > 0.98  # measured 0.998
    assert a.rmse[1] < 4.0  # measured 1.6
    assert v.n_glitches == 0


def test_3d_joint(results):
    _, v = results("3D")
    a = v.agreement
    assert np.all(a.reference_sd > 5)
    assert np.all(a.rmse < 8.0), a.rmse  # measured 3.7, 3.4, 4.4
    assert np.all(a.ccc > 0.9) and np.all(a.icc > 0.9)  # measured 0.99, 0.93, 0.97
    assert v.n_glitches == 0


# --- synthetic data: the pipeline itself, without the shared data ---------------------------
def _synthetic(n=1500, rate=50.0, glitch=None):
    """Two sensors on a hinge about sensor-1 y (a knee-like swing), exact gyro and acc."""
    t = np.arange(n) / rate
    angle = np.where(t < 1.0, 0.0, 60.0 * np.sin(2 * np.pi * 0.4 * (t - 1.0)))
    base = Rotation.from_euler("xyz", [10, -20, 30], degrees=True)
    mount = Rotation.from_euler("zyx", [15, 5, -8], degrees=True)
    q1 = Rotation.concatenate([base] * n)
    q2 = base * Rotation.from_euler("y", angle[:, None], degrees=True) * mount
    bias = np.array([[0.004, -0.006, 0.005], [-0.005, 0.003, 0.006]])
    sensors, ref = [], []
    for i, q in enumerate((q1, q2)):
        gyr = np.vstack([np.zeros(3), (q[:-1].inv() * q[1:]).as_rotvec() * rate]) + bias[i]
        acc = q.inv().apply([0.0, 0.0, 9.81])
        sensors += [acc, gyr]
        ref.append(q.as_quat(scalar_first=True))
    ref = np.hstack([*ref, np.zeros((n, 9))])
    if glitch is not None:
        ref[glitch, 0:4] = Rotation.from_euler("x", 178, degrees=True).as_quat(scalar_first=True)
    data = {"rate": np.array([[rate]]), "sensorData": np.hstack(sensors), "ref": ref}
    return data


def _save(path, data):
    scipy.io.savemat(path, {"data": data})
    return path


def test_synthetic_recording_round_trip_and_exact_pipeline(tmp_path):
    pytest.importorskip("ahrs")
    rec = load_dfjimu_mat(_save(tmp_path / "s.mat", _synthetic()))
    assert rec.n_samples == 1500 and rec.sampling_rate_hz == 50.0
    # exact sensors and a filter that (almost) only integrates the gyroscope: exact angles,
    # which checks every convention (quaternion order, frames, gyro timing, bias removal)
    v = dfjimu_validation(rec, gain=1e-4)
    a = v.agreement
    assert a.reference_sd[0] > 30
    assert np.all(a.rmse < 0.05) and a.ccc[0] > 0.99999
    assert v.n_glitches == 0
    np.testing.assert_allclose(
        v.gyro_bias, [[0.004, -0.006, 0.005], [-0.005, 0.003, 0.006]], atol=1e-9
    )
    # with Madgwick's gain the accelerometer step (a fixed 2β = 3.8°/s, taken at the a-priori
    # orientation) makes the estimate lead fast motion by up to a degree or two
    a = dfjimu_validation(rec).agreement
    assert a.rmse[0] < 2.5 and np.all(a.rmse[1:] < 2.5) and a.ccc[0] > 0.998


def test_glitches_are_found_and_left_out(tmp_path):
    pytest.importorskip("ahrs")
    rec = two_imu_recording({"data": _synthetic(glitch=slice(700, 704))})
    mask = reference_glitches(rec)
    np.testing.assert_array_equal(np.flatnonzero(mask), [700, 701, 702, 703])
    v = dfjimu_validation(rec, gain=1e-4)
    assert v.n_glitches == 4 and v.agreement.rmse[0] < 0.05


# --- malformed files: one clear error ---------------------------------------------------------
def _bad(tmp_path, **change):
    data = _synthetic(n=200)
    data.update(change)
    for k in [k for k, v in change.items() if v is None]:
        del data[k]
    return _save(tmp_path / "bad.mat", data)


@pytest.mark.parametrize(
    "change, words",
    [
        ({"ref": None}, ("no field 'ref'",)),
        ({"sensorData": np.zeros((200, 6))}, ("sensorData", "n x 12")),
        ({"ref": np.ones((200, 8))}, ("q_GS1", "unit quaternions", "row 1")),
        ({"ref": np.tile([1.0, 0, 0, 0, 1, 0, 0, 0], (150, 1))}, ("200 rows", "150")),
        ({"rate": np.array([[0.0]])}, ("rate", "positive")),
        ({"rate": np.array(["fast"])}, ("rate",)),
        ({"sensorData": np.full((200, 12), np.nan)}, ("sensorData", "missing", "row 1")),
    ],
)
def test_malformed_struct(tmp_path, change, words):
    with pytest.raises(DataFileError) as exc:
        load_dfjimu_mat(_bad(tmp_path, **change))
    msg = str(exc.value)
    assert "bad.mat" in msg
    for w in words:
        assert w in msg, (w, msg)
    assert isinstance(exc.value, CoreError)  # the command line turns it into one error: line


def test_no_data_variable(tmp_path):
    scipy.io.savemat(tmp_path / "x.mat", {"other": np.zeros(3)})
    with pytest.raises(DataFileError, match=r"no variable 'data'.*other"):
        load_dfjimu_mat(tmp_path / "x.mat")


def test_data_not_a_struct(tmp_path):
    scipy.io.savemat(tmp_path / "x.mat", {"data": np.zeros((3, 3))})
    with pytest.raises(DataFileError, match="struct"):
        load_dfjimu_mat(tmp_path / "x.mat")


def test_not_a_mat_file(tmp_path):
    (tmp_path / "g.mat").write_bytes(bytes(range(256)) * 4)
    with pytest.raises(DataFileError, match="not a readable MATLAB"):
        load_dfjimu_mat(tmp_path / "g.mat")
    (tmp_path / "h.mat").write_bytes(b"\x89HDF\r\n\x1a\n" + bytes(100))
    with pytest.raises(DataFileError, match=r"v7\.3"):
        load_dfjimu_mat(tmp_path / "h.mat")


def test_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError):
        load_dfjimu_mat(tmp_path / "nope.mat")
