"""The paper's simplified joint (Section 3, Figure 2, Table 5; simulation of Section 5.1).

Two semi-spheres S1 (upper) and S2 (lower) joined by a goniometer hinge J. IMU 1 sits on
the goniometer and plays the pelvis sensor's part (reference and gravity correction);
IMU 2 is on S1; IMUs 3 and 4 fit S2 in either of two printed holders, POS-1 and POS-2.
S1 and S2 get the thigh and shank frames of Table 1, so the knee equations give the joint
angle: S2 turns about the hinge (S1's z axis, the knee's flexion axis) by the posture,
which appears as α; β and γ stay 0. Postures: 0, ±20, ..., ±80°, positive in the flexion
sense. Representations (Table 5): J1 = IMU 3 in POS-1, J2 = IMU 3 in POS-2, J3 = IMU 4 in
POS-1, J4 = IMU 4 in POS-2, each against IMU 2.

In the experiment (Section 3.3) IMUs 3 and 4 swap holders from trial to trial, so a trial
measures two of the four representations: :func:`holder_arrangement` gives which, and
:func:`rig_angles` can be limited to them. The simulated experiment with sensor errors and
its statistics (Tables 7-9) are in :mod:`gaitdash.lab.validation`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from ..core.angles import knee_angles
from ..core.calibration import ROT_THIGH, pelvis_gravity_correction
from ..core.rotations import axis_angle

POSTURES_DEG = np.array([80, 60, 40, 20, 0, -20, -40, -60, -80], dtype=float)
REPRESENTATIONS = {
    "J1": ("imu3", "pos1"),
    "J2": ("imu3", "pos2"),
    "J3": ("imu4", "pos1"),
    "J4": ("imu4", "pos2"),
}
#: the four physical sensors: IMU 1 on the goniometer, IMU 2 on S1, IMUs 3 and 4 on S2.
DEVICES = ("imu1", "imu2", "imu3", "imu4")


def holder_arrangement(trial: int) -> dict[str, str]:
    """Holder of IMUs 3 and 4 in a trial (0-based): even trials IMU 3 in POS-1 and IMU 4 in
    POS-2 (J1, J4), odd trials swapped (J2, J3), as the sensors "were exchanged" trial to trial."""
    return {"imu3": "pos1", "imu4": "pos2"} if trial % 2 == 0 else {"imu3": "pos2", "imu4": "pos1"}


def measured_representations(arrangement: dict[str, str]) -> tuple[str, ...]:
    """The representations (J1-J4) a holder arrangement measures, in Table 5 order."""
    pairs = set(arrangement.items())
    return tuple(j for j, pair in REPRESENTATIONS.items() if pair in pairs)


@dataclass(frozen=True)
class RigSetup:
    """Sensor mountings of the rig (sensor frame in its body frame) and the rig's heading."""

    imu1: Rotation  #: on the goniometer: tilted only, like the pelvis sensor
    imu2: Rotation  #: on S1
    holders: dict[str, Rotation]  #: POS-1 and POS-2 holders on S2
    heading_deg: float


def random_setup(rng: np.random.Generator) -> RigSetup:
    """Arbitrary mountings, like the sensors glued on the semi-spheres."""
    phi = rng.uniform(0, 2 * np.pi)
    tilt = axis_angle([0.0, np.cos(phi), np.sin(phi)], np.radians(rng.uniform(5, 35)))
    return RigSetup(
        tilt,
        Rotation.random(rng=rng),
        {"pos1": Rotation.random(rng=rng), "pos2": Rotation.random(rng=rng)},
        float(rng.uniform(0, 360)),
    )


def rig_orientations(
    setup: RigSetup, postures_deg: np.ndarray, sensor_error: dict[str, Rotation] | None = None
) -> dict[str, Rotation]:
    """Sensor-to-global orientations at each posture: keys imu1, imu2, and '{imu}_{pos}'.

    ``sensor_error`` optionally maps a sensor name (imu1..imu4) to a Rotation (one, or one per
    posture) pre-multiplied in the global frame: orientation error of a real device.
    """
    p = np.asarray(postures_deg, dtype=float)
    n = p.size
    heading = axis_angle([0, 0, 1], np.full(n, np.radians(setup.heading_deg)))
    # The rig's body frames at rest: the goniometer = pelvis frame upright (x up, z back).
    pv = heading * Rotation.from_matrix(np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]]).T)
    s1 = pv * ROT_THIGH
    # S2 turns about S1's z (mediolateral) axis; flexion is negative about +z (method.md).
    s2 = s1 * axis_angle([0, 0, 1], -np.radians(p))
    err = sensor_error or {}

    def meas(name: str, r: Rotation) -> Rotation:
        return err[name] * r if name in err else r

    out = {"imu1": meas("imu1", pv * setup.imu1), "imu2": meas("imu2", s1 * setup.imu2)}
    for imu in ("imu3", "imu4"):
        for pos, holder in setup.holders.items():
            out[f"{imu}_{pos}"] = meas(imu, s2 * holder)
    return out


@dataclass(frozen=True)
class RigAngles:
    """α, β, γ (deg) per representation at each posture, with and without the method."""

    postures_deg: np.ndarray
    calibrated: dict[str, np.ndarray]  #: J -> (n_postures, 3)
    uncalibrated: dict[str, np.ndarray]


def rig_angles(
    orient: dict[str, Rotation],
    postures_deg: np.ndarray,
    calibration: dict[str, Rotation] | None = None,
    representations=None,
) -> RigAngles:
    """Knee-equation angles of J1-J4, calibrated at posture 0 (or with given rest samples).

    ``calibration`` maps the same keys as ``orient`` to the orientations at the 0° rest
    posture (one Rotation, or several that are Markley-averaged); by default they are taken
    from the 0° entry of ``orient``. ``representations`` limits the result to some of
    J1-J4 (default all four); ``orient`` then needs only the keys those use.
    """
    p = np.asarray(postures_deg, dtype=float)
    if calibration is None:
        calibration = {k: v[int(np.flatnonzero(p == 0)[0])] for k, v in orient.items()}
    names = tuple(REPRESENTATIONS) if representations is None else tuple(representations)
    unknown = sorted(set(names) - set(REPRESENTATIONS))
    if unknown:
        raise ValueError(f"unknown representation(s) {unknown}; expected some of J1-J4")
    rest = {k: (v if v.single else v.mean()) for k, v in calibration.items()}
    qc, _ = pelvis_gravity_correction(rest["imu1"])
    pv0 = qc * rest["imu1"]
    bf0 = pv0 * ROT_THIGH  # S1 and S2 rest frames (TH0 = SH0)
    cal, raw = {}, {}
    for j in names:
        imu, pos = REPRESENTATIONS[j]
        s2_key = f"{imu}_{pos}"
        off1 = bf0.inv() * rest["imu2"]  # Eq. 7
        off2 = bf0.inv() * rest[s2_key]
        s1 = orient["imu2"] * off1.inv()
        s2 = orient[s2_key] * off2.inv()
        cal[j] = np.column_stack(knee_angles(s1, s2))
        raw[j] = np.column_stack(knee_angles(orient["imu2"], orient[s2_key]))
    return RigAngles(p, cal, raw)
