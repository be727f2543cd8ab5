"""The simulated body: joint angles to segment frames, segment lengths, the leg chain.

Anatomical frames (E, N, U at the calibration pose) and the body frames of Table 1, the
joint rotations for given angles (method.md's Cardan sequence and signs), the walker's
segment lengths and landmark / sensor positions from standing height (Winter 2009), the
elliptic sole each foot rolls on, and the chain from the hip centres to every joint,
landmark and sensor. Lengths in metres, angles in degrees.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from ...core.errors import AnalysisError
from ...core.segments import PELVIS, SIDES, angle_columns, leg_sensors

# --- anatomical <-> body frames -------------------------------------------------------------
# Columns: the anatomical axes (E right, N anterior, U up, at the calibration pose) in each
# segment's body frame (Table 1).  M(BF) = M(A) C^T.
_C = {
    "pelvis": np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]], dtype=float),
    "thigh": np.array([[0, 0, 1], [0, -1, 0], [1, 0, 0]], dtype=float),
    "foot": np.eye(3),
}
_C["shank"] = _C["thigh"]
BODY_FROM_ANATOMICAL = {k: Rotation.from_matrix(v).inv() for k, v in _C.items()}


def _segment(sensor: str) -> str:
    return sensor.split("_", 1)[1] if "_" in sensor else sensor


def joint_rotation(joint: str, side: str, flexion, abduction, rotation) -> Rotation:
    """Distal anatomical frame relative to the proximal one for given angles (deg).

    Intrinsic Cardan sequence E (flexion axis) -> floating N -> distal long axis U, with
    the signs of method.md (knee flexion is about -E; frontal angles about -N on the right).
    """
    a, b, g = (np.asarray(v, dtype=float) for v in (flexion, abduction, rotation))
    if joint == "knee":
        a = -a
    if side == "right":
        b = -b
    else:
        g = -g
    return Rotation.from_euler("XYZ", np.column_stack(np.broadcast_arrays(a, b, g)), degrees=True)


def anatomical_frames_from_angles(
    pelvis_anatomical: Rotation, angles: dict[str, np.ndarray], sides=SIDES
) -> dict[str, Rotation]:
    """Anatomical frames (E, N, U at the calibration pose) of every segment, keyed by sensor."""
    out = {PELVIS: pelvis_anatomical}
    for side in sides:
        columns = angle_columns(side)
        col = {"hip": columns[0:3], "knee": columns[3:6], "ankle": columns[6:9]}
        prox = pelvis_anatomical
        for joint, sensor in zip(("hip", "knee", "ankle"), leg_sensors(side), strict=True):
            prox = prox * joint_rotation(joint, side, *(angles[c] for c in col[joint]))
            out[sensor] = prox
    return out


def body_orientations_from_angles(
    pelvis_anatomical: Rotation, angles: dict[str, np.ndarray], sides=SIDES
) -> dict[str, Rotation]:
    """Body-frame orientations (Table 1 frames) of every segment from pelvis pose and angles."""
    anat = anatomical_frames_from_angles(pelvis_anatomical, angles, sides)
    return {s: r * BODY_FROM_ANATOMICAL[_segment(s)] for s, r in anat.items()}


# --- body dimensions and the leg chain ------------------------------------------------------
#: segment lengths as fractions of standing height: Winter (2009), Biomechanics and Motor
#: Control of Human Movement, 4th ed., Fig. 4.1 (after Drillis & Contini 1966)
WINTER_LENGTH_FRACTIONS = {
    "thigh": 0.245,  # hip joint to knee joint
    "shank": 0.246,  # knee joint to ankle joint
    "ankle_height": 0.039,  # ankle joint to the floor
    "foot_length": 0.152,
}


@dataclass(frozen=True)
class BodyDimensions:
    """A walker's segment lengths and where landmarks and sensors sit, m.

    Lengths from :data:`WINTER_LENGTH_FRACTIONS` of ``height_m``. Our own assumptions, all
    proportional to height (values for 1.75 m): hip joint centres 0.1 H apart (17.5 cm,
    about half Winter's 0.191 H hip width). The foot rolls without slipping on a sole that
    is, seen from the side, half an ellipse from 0.25 foot length behind the ankle to 0.75
    in front (semi-axes ``sole_half_length_m`` = half the foot length and
    ``sole_half_height_m``), touching the floor under the midfoot (0.25 foot length in front
    of the ankle) when flat, with a radius of curvature there of 0.3 leg length (the
    roll-over shapes of the ankle-foot, Hansen, Childress & Knox 2004, J Biomech 37:1467-74)
    and much tighter ones at the heel and the toes. Sensors: pelvis on the sacrum (9.6 cm
    behind and 7.9 cm above the hip-centre midpoint), thigh lateral at mid-thigh (7.9 cm
    out), shank lateral at 40 % of the shank (5.3 cm out), foot on the dorsum right above
    the midfoot contact, 5.3 cm above the sole.
    """

    height_m: float
    thigh_m: float
    shank_m: float
    ankle_height_m: float
    foot_length_m: float
    hip_width_m: float
    sole_half_length_m: float
    sole_half_height_m: float
    pelvis_sensor_m: tuple[float, float, float]  #: pelvis anatomical frame, from hip centres
    thigh_sensor_m: tuple[float, float, float]  #: thigh frame from the hip, right side
    shank_sensor_m: tuple[float, float, float]  #: shank frame from the knee, right side
    foot_sensor_m: tuple[float, float, float]  #: foot frame from the ankle

    @property
    def leg_length_m(self) -> float:
        """Hip joint to the floor, standing."""
        return self.thigh_m + self.shank_m + self.ankle_height_m

    @property
    def sole_centre_m(self) -> np.ndarray:
        """Centre of the sole ellipse in the foot frame from the ankle."""
        return np.array(
            [0.0, 0.25 * self.foot_length_m, self.sole_half_height_m - self.ankle_height_m]
        )

    def foot_points_m(self) -> dict[str, np.ndarray]:
        """Heel and toe in the foot frame from the ankle: the points of the sole 0.8 of the
        half length behind and in front of its centre (0.4 half height above the floor
        with the foot flat)."""
        a, b = self.sole_half_length_m, self.sole_half_height_m
        return {
            "heel": self.sole_centre_m + np.array([0.0, -0.8 * a, -0.6 * b]),
            "toe": self.sole_centre_m + np.array([0.0, 0.8 * a, -0.6 * b]),
        }

    def sole_contact_m(self, foot: Rotation) -> np.ndarray:
        """(n, 3) the point of the sole (foot frame, from the ankle) lowest in the world, for
        foot anatomical frames ``foot``: where the ellipse's outward normal is the world's
        down direction projected on the foot's sagittal plane."""
        down = foot.inv().apply([0.0, 0.0, -1.0])
        a2, b2 = self.sole_half_length_m**2, self.sole_half_height_m**2
        ny, nz = down[:, 1], down[:, 2]
        den = np.sqrt(a2 * ny * ny + b2 * nz * nz)
        c = np.zeros_like(down)
        c[:, 1], c[:, 2] = a2 * ny / den, b2 * nz / den
        return self.sole_centre_m + c


def body_dimensions(height_m: float = 1.75) -> BodyDimensions:
    """:class:`BodyDimensions` of a walker ``height_m`` tall (1.0 to 2.3 m)."""
    if not 1.0 <= height_m <= 2.3:
        raise AnalysisError(f"height must be between 1.0 and 2.3 m, got {height_m:g} m")
    h = float(height_m)
    f = {k: v * h for k, v in WINTER_LENGTH_FRACTIONS.items()}
    leg = f["thigh"] + f["shank"] + f["ankle_height"]
    half_length = 0.5 * f["foot_length"]
    return BodyDimensions(
        h,
        f["thigh"],
        f["shank"],
        f["ankle_height"],
        f["foot_length"],
        0.1 * h,
        half_length,
        half_length**2 / (0.3 * leg),  # curvature radius a²/b under the midfoot
        (0.0, -0.055 * h, 0.045 * h),
        (0.045 * h, 0.0, -0.5 * f["thigh"]),
        (0.03 * h, 0.0, -0.4 * f["shank"]),
        (0.0, 0.25 * f["foot_length"], -f["ankle_height"] + 0.03 * h),
    )


def chain_points(anatomical: dict[str, Rotation], dims: BodyDimensions) -> dict[str, np.ndarray]:
    """World vectors (n, 3), m, from the hip-centre midpoint to every joint, landmark and
    sensor, for anatomical frames of both legs (:func:`anatomical_frames_from_angles`).

    Keys: the sensor names, ``{side}_hip`` / ``_knee`` / ``_ankle`` / ``_heel`` / ``_toe``
    and ``{side}_contact`` (the sole's lowest point, :meth:`BodyDimensions.sole_contact_m`)."""
    pv = anatomical[PELVIS]
    out = {PELVIS: pv.apply(dims.pelvis_sensor_m)}
    feet = dims.foot_points_m()
    for side in SIDES:
        mirror = np.array([1.0 if side == "right" else -1.0, 1.0, 1.0])
        th, sh, ft = (anatomical[s] for s in leg_sensors(side))
        hip = pv.apply(mirror * [0.5 * dims.hip_width_m, 0.0, 0.0])
        knee = hip + th.apply([0.0, 0.0, -dims.thigh_m])
        ankle = knee + sh.apply([0.0, 0.0, -dims.shank_m])
        out[f"{side}_hip"], out[f"{side}_knee"], out[f"{side}_ankle"] = hip, knee, ankle
        out[f"{side}_thigh"] = hip + th.apply(mirror * dims.thigh_sensor_m)
        out[f"{side}_shank"] = knee + sh.apply(mirror * dims.shank_sensor_m)
        out[f"{side}_foot"] = ankle + ft.apply(dims.foot_sensor_m)
        for name, v in feet.items():
            out[f"{side}_{name}"] = ankle + ft.apply(v)
        out[f"{side}_contact"] = ankle + ft.apply(dims.sole_contact_m(ft))
    return out
