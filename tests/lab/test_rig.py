"""The paper's simulation (Section 5.1, Figure 5): the rigid two-segment joint, J1-J4."""

import numpy as np
import pytest
from gaitdash.lab.rig import (
    POSTURES_DEG,
    REPRESENTATIONS,
    random_setup,
    rig_angles,
    rig_orientations,
)


@pytest.mark.parametrize("seed", range(6))
def test_with_the_method_alpha_is_the_posture_and_beta_gamma_are_zero(seed):
    setup = random_setup(np.random.default_rng(seed))
    result = rig_angles(rig_orientations(setup, POSTURES_DEG), POSTURES_DEG)
    assert set(result.calibrated) == set(REPRESENTATIONS) == {"J1", "J2", "J3", "J4"}
    for j, abg in result.calibrated.items():
        np.testing.assert_allclose(abg[:, 0], POSTURES_DEG, atol=1e-6, err_msg=j)
        np.testing.assert_allclose(abg[:, 1:], 0.0, atol=1e-6, err_msg=j)


@pytest.mark.parametrize("seed", range(6))
def test_without_the_method_angles_are_off_by_tens_of_degrees(seed):
    setup = random_setup(np.random.default_rng(seed))
    result = rig_angles(rig_orientations(setup, POSTURES_DEG), POSTURES_DEG)
    truth = np.column_stack([POSTURES_DEG, np.zeros(9), np.zeros(9)])
    for j, abg in result.uncalibrated.items():
        err = np.abs((abg - truth + 180) % 360 - 180)
        assert err.max() > 10.0, j


def test_sensor_errors_show_up_as_secondary_plane_errors():
    from scipy.spatial.transform import Rotation

    setup = random_setup(np.random.default_rng(1))
    err = {"imu4": Rotation.from_euler("z", 5, degrees=True)}  # heading error of one device
    result = rig_angles(
        rig_orientations(setup, POSTURES_DEG, err),
        POSTURES_DEG,
        calibration=rig_orientations(setup, np.array([0.0])),
    )
    assert np.abs(result.calibrated["J1"][:, 1:]).max() < 1e-6  # IMU 3 is perfect
    assert np.abs(result.calibrated["J3"][:, 1:]).max() > 1.0  # IMU 4 is not


def test_holders_swap_from_trial_to_trial():
    from gaitdash.lab.rig import holder_arrangement, measured_representations

    assert holder_arrangement(0) == {"imu3": "pos1", "imu4": "pos2"}
    assert holder_arrangement(1) == {"imu3": "pos2", "imu4": "pos1"}
    assert holder_arrangement(6) == holder_arrangement(0)
    assert measured_representations(holder_arrangement(0)) == ("J1", "J4")
    assert measured_representations(holder_arrangement(1)) == ("J2", "J3")


def test_rig_angles_of_some_representations_need_only_their_sensors():
    setup = random_setup(np.random.default_rng(3))
    orient = rig_orientations(setup, POSTURES_DEG)
    full = rig_angles(orient, POSTURES_DEG)
    some = {k: orient[k] for k in ("imu1", "imu2", "imu3_pos2", "imu4_pos1")}
    part = rig_angles(some, POSTURES_DEG, representations=("J2", "J3"))
    assert set(part.calibrated) == {"J2", "J3"}
    for j in ("J2", "J3"):
        np.testing.assert_allclose(part.calibrated[j], full.calibrated[j], atol=1e-12)
        np.testing.assert_allclose(part.uncalibrated[j], full.uncalibrated[j], atol=1e-12)
    with pytest.raises(ValueError, match="J5"):
        rig_angles(orient, POSTURES_DEG, representations=("J1", "J5"))


def test_calibration_from_several_rest_samples_is_their_markley_mean():
    from scipy.spatial.transform import Rotation

    setup = random_setup(np.random.default_rng(4))
    orient = rig_orientations(setup, POSTURES_DEG)
    rest = rig_orientations(setup, np.zeros(3))
    jitter = Rotation.from_rotvec(np.radians([[0.5, 0, 0], [-0.5, 0, 0], [0, 0, 0]]))
    noisy = {k: jitter * v for k, v in rest.items()}  # mean of the jitter is the identity
    result = rig_angles(orient, POSTURES_DEG, calibration=noisy)
    for abg in result.calibrated.values():
        np.testing.assert_allclose(abg[:, 0], POSTURES_DEG, atol=1e-6)
