"""Gait simulator: pelvis and both legs walking, seen through IMUs with known mountings.

The embedded data source of gaitdash and the ground truth of its tests. Joint angles are
imposed (typical curves over the gait cycle), turned into segment orientations through the
same joint coordinate systems the analysis uses, then into sensor orientations through a
mounting rotation per sensor, with optional noise, slow heading drift and random quaternion
sign flips. The truth (angles, heel strikes, toe offs) comes back with the samples.

Typical curves: mean joint angles of typically developing children at free walking speed,
Schwartz, Rozumalski & Trost (2008) J Biomech 41:1639-50, as distributed by biomechZoo
(Apache-2.0), 0..98 % in 2 % steps; hip flexion is shifted by the mean pelvic tilt so that
the standing calibration pose (all angles 0) matches IMU-referenced angles. Frontal-plane
signs are turned to abduction-positive. Ankle eversion and ankle rotation are not in that
data set and are small hand-made curves.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from ..errors import AnalysisError
from ..recording import Recording
from ..rotations import axis_angle, from_wxyz, quat_multiply, to_wxyz
from ..segments import PELVIS, SIDES, angle_columns, leg_sensors

# --- typical curves (degrees at 0, 2, ..., 98 % of the gait cycle, heel strike at 0 %) ---
_SCHWARTZ_FREE = {
    "hip_flexion": [
        35.8,
        35.7,
        35.5,
        35.1,
        34.2,
        32.8,
        31.1,
        29.1,
        26.9,
        24.7,
        22.5,
        20.3,
        18.1,
        15.8,
        13.6,
        11.4,
        9.3,
        7.3,
        5.3,
        3.4,
        1.6,
        -0.1,
        -1.7,
        -3.2,
        -4.4,
        -5.3,
        -5.8,
        -5.7,
        -4.9,
        -3.4,
        -0.9,
        2.3,
        6.1,
        10.1,
        14.1,
        17.9,
        21.4,
        24.6,
        27.4,
        29.9,
        32.0,
        33.7,
        35.1,
        36.0,
        36.6,
        36.7,
        36.5,
        36.2,
        35.8,
        35.6,
    ],
    "hip_adduction": [
        -1.6,
        -0.9,
        0.1,
        1.3,
        2.6,
        3.7,
        4.5,
        5.0,
        5.2,
        5.2,
        5.0,
        4.7,
        4.4,
        4.0,
        3.6,
        3.2,
        2.9,
        2.7,
        2.6,
        2.5,
        2.4,
        2.4,
        2.2,
        1.9,
        1.4,
        0.8,
        0.0,
        -1.1,
        -2.3,
        -3.8,
        -5.2,
        -6.3,
        -7.0,
        -7.1,
        -6.8,
        -6.3,
        -5.6,
        -4.9,
        -4.2,
        -3.6,
        -3.1,
        -2.7,
        -2.4,
        -2.2,
        -2.2,
        -2.2,
        -2.3,
        -2.4,
        -2.4,
        -2.1,
    ],
    "hip_internal_rotation": [
        -2.7,
        -2.6,
        -2.2,
        -1.2,
        0.1,
        0.8,
        0.7,
        0.2,
        -0.1,
        -0.3,
        -0.5,
        -0.7,
        -1.0,
        -1.3,
        -1.4,
        -1.4,
        -1.4,
        -1.5,
        -1.5,
        -1.6,
        -1.7,
        -1.9,
        -2.1,
        -2.3,
        -2.6,
        -3.0,
        -3.5,
        -4.0,
        -4.5,
        -4.8,
        -5.1,
        -5.3,
        -5.3,
        -4.9,
        -4.2,
        -3.2,
        -2.2,
        -1.2,
        -0.2,
        0.5,
        1.1,
        1.2,
        0.9,
        0.1,
        -1.0,
        -2.2,
        -3.0,
        -3.3,
        -3.2,
        -3.0,
    ],
    "knee_flexion": [
        5.6,
        7.9,
        10.9,
        14.1,
        16.9,
        18.6,
        19.3,
        19.2,
        18.6,
        17.6,
        16.5,
        15.2,
        13.9,
        12.6,
        11.3,
        10.1,
        9.0,
        8.0,
        7.2,
        6.6,
        6.2,
        6.3,
        6.8,
        7.9,
        9.5,
        11.6,
        14.5,
        18.1,
        22.6,
        27.9,
        33.9,
        40.2,
        46.3,
        51.7,
        55.7,
        58.2,
        59.1,
        58.7,
        56.9,
        53.9,
        49.8,
        44.7,
        38.8,
        32.4,
        25.5,
        18.7,
        12.5,
        7.6,
        4.6,
        4.0,
    ],
    "knee_adduction": [
        0.1,
        0.1,
        0.1,
        0.2,
        0.5,
        0.7,
        0.8,
        0.8,
        0.8,
        0.8,
        0.6,
        0.4,
        0.2,
        0.1,
        0.0,
        -0.1,
        -0.1,
        0.0,
        0.1,
        0.2,
        0.2,
        0.2,
        0.2,
        0.1,
        -0.1,
        -0.4,
        -0.6,
        -0.9,
        -0.9,
        -1.0,
        -1.1,
        -1.5,
        -2.0,
        -2.3,
        -2.0,
        -1.1,
        0.0,
        1.4,
        2.7,
        3.8,
        4.6,
        4.7,
        4.3,
        3.3,
        2.2,
        1.3,
        0.6,
        0.3,
        0.2,
        0.1,
    ],
    "knee_internal_rotation": [
        -2.1,
        -1.2,
        0.5,
        2.1,
        3.0,
        3.3,
        3.3,
        3.2,
        3.0,
        3.1,
        3.5,
        3.9,
        4.3,
        4.7,
        4.9,
        5.1,
        5.3,
        5.4,
        5.5,
        5.6,
        5.8,
        6.2,
        6.7,
        7.3,
        8.0,
        8.4,
        8.4,
        7.9,
        6.8,
        5.4,
        4.4,
        4.4,
        5.2,
        5.9,
        5.9,
        5.3,
        4.2,
        3.0,
        1.8,
        0.6,
        -0.6,
        -1.6,
        -2.3,
        -2.6,
        -2.4,
        -1.8,
        -1.4,
        -1.5,
        -1.9,
        -2.2,
    ],
    "ankle_dorsiflexion": [
        -2.1,
        -3.9,
        -5.6,
        -5.6,
        -4.1,
        -2.1,
        -0.2,
        1.5,
        2.9,
        4.1,
        5.2,
        6.1,
        6.8,
        7.4,
        8.0,
        8.6,
        9.1,
        9.7,
        10.2,
        10.7,
        11.1,
        11.5,
        11.8,
        11.8,
        11.5,
        10.4,
        8.4,
        4.9,
        -0.2,
        -6.9,
        -13.8,
        -18.5,
        -19.8,
        -18.0,
        -14.7,
        -11.2,
        -7.9,
        -4.9,
        -2.4,
        -0.3,
        1.1,
        2.1,
        2.5,
        2.4,
        1.8,
        1.0,
        0.1,
        -0.6,
        -1.1,
        -1.4,
    ],
    "pelvis_tilt": [
        12.2,
        12.0,
        11.8,
        11.6,
        11.2,
        10.9,
        10.8,
        10.7,
        10.7,
        10.8,
        11.0,
        11.2,
        11.4,
        11.5,
        11.6,
        11.7,
        11.8,
        12.0,
        12.1,
        12.3,
        12.4,
        12.5,
        12.5,
        12.4,
        12.2,
        12.0,
        11.9,
        11.7,
        11.4,
        11.1,
        10.8,
        10.6,
        10.5,
        10.6,
        10.7,
        10.9,
        11.0,
        11.2,
        11.4,
        11.5,
        11.6,
        11.7,
        11.8,
        12.0,
        12.2,
        12.3,
        12.4,
        12.4,
        12.3,
        12.1,
    ],
    "pelvis_obliquity": [
        0.8,
        1.1,
        1.5,
        2.1,
        2.8,
        3.4,
        3.8,
        4.1,
        4.1,
        3.8,
        3.4,
        2.8,
        2.1,
        1.5,
        0.8,
        0.3,
        -0.1,
        -0.3,
        -0.5,
        -0.5,
        -0.5,
        -0.4,
        -0.3,
        -0.4,
        -0.5,
        -0.7,
        -1.0,
        -1.4,
        -2.0,
        -2.7,
        -3.3,
        -3.8,
        -4.1,
        -4.1,
        -3.9,
        -3.4,
        -2.8,
        -2.2,
        -1.5,
        -0.9,
        -0.4,
        0.0,
        0.2,
        0.4,
        0.4,
        0.4,
        0.3,
        0.2,
        0.3,
        0.4,
    ],
    "pelvis_rotation": [
        4.4,
        4.4,
        4.3,
        3.9,
        3.6,
        3.4,
        3.4,
        3.5,
        3.6,
        3.5,
        3.3,
        3.0,
        2.6,
        2.1,
        1.6,
        1.1,
        0.5,
        0.0,
        -0.6,
        -1.2,
        -1.9,
        -2.6,
        -3.2,
        -3.7,
        -4.1,
        -4.4,
        -4.4,
        -4.2,
        -3.9,
        -3.6,
        -3.5,
        -3.5,
        -3.6,
        -3.7,
        -3.6,
        -3.4,
        -3.1,
        -2.7,
        -2.2,
        -1.7,
        -1.2,
        -0.6,
        -0.1,
        0.5,
        1.1,
        1.8,
        2.4,
        3.1,
        3.6,
        4.0,
    ],
}
#: toe off of the ipsilateral foot in the same data set (free speed), fraction of the cycle.
NORMAL_TOE_OFF = 0.59
_N_HARMONICS = 8


def _fourier(values: np.ndarray, n_harmonics: int = _N_HARMONICS) -> np.ndarray:
    """(2, H+1) cosine and sine coefficients of a periodic curve sampled evenly over a cycle."""
    c = np.fft.rfft(values) / values.size
    a = 2.0 * c.real[: n_harmonics + 1]
    b = -2.0 * c.imag[: n_harmonics + 1]
    a[0] /= 2.0
    b[0] = 0.0
    return np.vstack([a, b])


def _eval_fourier(coef: np.ndarray, phase: np.ndarray) -> np.ndarray:
    """Evaluate :func:`_fourier` coefficients at phases (cycles, any real)."""
    k = np.arange(coef.shape[1])
    arg = 2.0 * np.pi * np.multiply.outer(phase, k)
    return np.cos(arg) @ coef[0] + np.sin(arg) @ coef[1]


def _smooth_keypoints(points: list[tuple[float, float]]) -> np.ndarray:
    """50 samples over a cycle through (fraction, degrees) key points, periodic and smooth.

    Linear through the points, then kept to the first 4 harmonics.
    """
    x = np.array([p for p, _ in points] + [points[0][0] + 1.0])
    y = np.array([v for _, v in points] + [points[0][1]])
    grid = np.arange(50) / 50.0
    return _eval_fourier(_fourier(np.interp(grid, x, y), 4), grid)


def _base_curves() -> dict[str, np.ndarray]:
    s = {k: np.asarray(v, dtype=float) for k, v in _SCHWARTZ_FREE.items()}
    tilt = s["pelvis_tilt"]
    curves = {
        "hip_flexion": s["hip_flexion"] - tilt.mean(),
        "hip_abduction": -s["hip_adduction"],
        "hip_internal_rotation": s["hip_internal_rotation"],
        "knee_flexion": s["knee_flexion"],
        "knee_abduction": -s["knee_adduction"],
        "knee_internal_rotation": s["knee_internal_rotation"] - s["knee_internal_rotation"].mean(),
        "ankle_dorsiflexion": s["ankle_dorsiflexion"],
        # Hand-made: slight inversion at contact, eversion in loading, inversion at push-off.
        "ankle_eversion": _smooth_keypoints(
            [(0.0, -2.0), (0.12, 4.0), (0.35, 3.0), (0.6, -5.0), (0.8, -2.0)]
        ),
        "ankle_internal_rotation": _smooth_keypoints(
            [(0.0, 1.0), (0.2, -2.0), (0.5, -1.0), (0.65, 3.0), (0.85, 1.5)]
        ),
        "pelvis_tilt": tilt - tilt.mean(),
        "pelvis_obliquity": s["pelvis_obliquity"] - s["pelvis_obliquity"].mean(),
        "pelvis_rotation": s["pelvis_rotation"] - s["pelvis_rotation"].mean(),
    }
    return curves


def _bump(centre: float, width: float) -> np.ndarray:
    """Raised-cosine window (0..1) over a cycle, 50 samples, periodic."""
    p = np.arange(50) / 50.0
    d = (p - centre + 0.5) % 1.0 - 0.5
    return np.where(np.abs(d) < width / 2, 0.5 * (1 + np.cos(2 * np.pi * d / width)), 0.0)


@dataclass(frozen=True)
class GaitPattern:
    """A walking pattern: per-side joint-angle curves (50 samples per cycle) and timing."""

    name: str
    curves: dict[str, dict[str, np.ndarray]]  #: side -> angle name (no side) -> 50 values, deg
    pelvis: dict[str, np.ndarray]  #: tilt, obliquity, rotation of the pelvis (right phase), deg
    toe_off_fraction: dict[str, float]
    stride_time_s: float
    description: str = ""

    def curve_phase(self, side: str, phase: np.ndarray) -> np.ndarray:
        """Phase at which to read the (normal-timed) curves so toe off falls where it should.

        A smooth periodic warp ``p + a sin(2 pi p)`` moves the curves' own toe off
        (:data:`NORMAL_TOE_OFF`) to ``toe_off_fraction[side]``.
        """
        f = self.toe_off_fraction[side]
        a = (NORMAL_TOE_OFF - f) / np.sin(2 * np.pi * f)
        return phase + a * np.sin(2 * np.pi * phase)

    def coefficients(self) -> dict[str, np.ndarray]:
        """Fourier coefficients of every curve, keyed ``{side}_{angle}`` and ``pelvis_*``."""
        out = {f"{side}_{k}": _fourier(v) for side, c in self.curves.items() for k, v in c.items()}
        out.update({k: _fourier(v) for k, v in self.pelvis.items()})
        return out


def _pattern(name: str) -> GaitPattern:
    base = _base_curves()
    pelvis = {k: base.pop(k) for k in ("pelvis_tilt", "pelvis_obliquity", "pelvis_rotation")}
    right = {k: v.copy() for k, v in base.items()}
    left = {k: v.copy() for k, v in base.items()}
    toe_off = {"right": NORMAL_TOE_OFF, "left": NORMAL_TOE_OFF}
    stride, desc = 1.1, "typical adult walking at a comfortable speed"
    if name == "stiff_knee":
        # Right stiff-knee gait (e.g. after stroke): swing knee flexion cut by ~60 %,
        # compensated by hip circumduction (abduction in swing) and less dorsiflexion.
        swing = _bump(0.76, 0.5)
        k = right["knee_flexion"]
        right["knee_flexion"] = k - 0.65 * swing * (k - k.min())
        right["hip_abduction"] = right["hip_abduction"] + 6.0 * swing
        right["ankle_dorsiflexion"] = right["ankle_dorsiflexion"] - 4.0 * swing
        pelvis["pelvis_obliquity"] = pelvis["pelvis_obliquity"] + 3.0 * swing
        toe_off["right"] = 0.62
        stride, desc = 1.3, "right-sided stiff-knee gait: reduced swing knee flexion, circumduction"
    elif name == "crouch":
        # Crouch gait (e.g. cerebral palsy): flexed hips and knees, dorsiflexed ankles.
        stance = _bump(0.3, 0.7)
        for side in (right, left):
            side["knee_flexion"] = 0.7 * side["knee_flexion"] + 25.0 + 5.0 * stance
            side["hip_flexion"] = 0.9 * side["hip_flexion"] + 15.0
            side["ankle_dorsiflexion"] = side["ankle_dorsiflexion"] + 8.0 * stance
        toe_off = {"right": 0.63, "left": 0.63}
        stride, desc = 1.2, "bilateral crouch gait: excess hip and knee flexion, dorsiflexion"
    elif name != "normal":
        raise AnalysisError(f"unknown gait preset '{name}'; choose one of {', '.join(PRESETS)}")
    return GaitPattern(name, {"right": right, "left": left}, pelvis, toe_off, stride, desc)


PRESETS = ("normal", "stiff_knee", "crouch")


def gait_pattern(preset: str = "normal") -> GaitPattern:
    """The walking pattern of a preset: ``normal``, ``stiff_knee`` (right) or ``crouch``."""
    return _pattern(preset)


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


# --- mountings ------------------------------------------------------------------------------
def paper_mountings() -> dict[str, Rotation]:
    """Sensor-in-body-frame rotations of the paper's placement (Section 4.1).

    Pelvis x cranial, z posterior; thigh and shank x cranial, z lateral; foot z cranial,
    x posterior.
    """
    m = {PELVIS: Rotation.identity()}
    for side in SIDES:
        lateral = Rotation.identity() if side == "right" else axis_angle([1, 0, 0], np.pi)
        m[f"{side}_thigh"] = lateral
        m[f"{side}_shank"] = lateral
        m[f"{side}_foot"] = axis_angle([0, 0, 1], -np.pi / 2)
    return m


def random_mountings(
    rng: np.random.Generator, max_pelvis_tilt_deg: float = 30.0
) -> dict[str, Rotation]:
    """Arbitrary leg-sensor mountings; the pelvis sensor only tilted (heading aligned)."""
    m = {}
    phi = rng.uniform(0, 2 * np.pi)
    tilt_axis = np.array([0.0, np.cos(phi), np.sin(phi)])  # in the pelvis BF's y-z plane
    m[PELVIS] = axis_angle(tilt_axis, np.radians(rng.uniform(0, max_pelvis_tilt_deg)))
    for side in SIDES:
        for s in leg_sensors(side):
            m[s] = Rotation.random(rng=rng)
    return m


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


# --- the walk -------------------------------------------------------------------------------
#: gyroscope and accelerometer noise of the "realistic" validation (per axis, per sensor):
#: white noise RMS per sample and a constant bias drawn once per sensor with this SD.
#: Uncalibrated consumer MEMS at 100 Hz: gyro 0.5 deg/s noise and bias, acc 0.02 m/s²
#: noise and 0.1 m/s² (10 mg) bias.
REALISTIC_IMU_NOISE = {
    "gyro_noise_rad_s": float(np.radians(0.5)),
    "gyro_bias_rad_s": float(np.radians(0.5)),
    "acc_noise_m_s2": 0.02,
    "acc_bias_m_s2": 0.1,
}
GRAVITY_M_S2 = 9.81


@dataclass(frozen=True)
class SimulationSettings:
    """What to simulate. Times in seconds, rates in Hz, angles in degrees."""

    duration_s: float = 60.0
    sample_rate_hz: float = 100.0
    standing_s: float = 5.0  #: still calibration posture at the start
    preset: str = "normal"
    stride_time_s: float | None = None  #: None: the preset's (or from walking_speed_m_s)
    stride_time_cv: float = 0.02  #: stride-to-stride coefficient of variation
    ramp_s: float = 1.5  #: gait initiation: amplitude grows from standing to full walking
    walking_bouts_s: tuple[tuple[float, float], ...] | None = None  #: None: standing_s..end
    sides: tuple[str, ...] = SIDES
    mountings: str = "random"  #: "random", "paper" or "identity"
    noise_deg: float = 0.2  #: RMS orientation noise per axis (low-pass, ~20 Hz)
    heading_drift_deg_per_min: float = 0.0  #: max |drift rate| per sensor, drawn at random
    sign_flips: bool = True  #: flip the quaternion sign of random samples
    heading_deg: float = 0.0  #: walking direction in the global frame
    #: turns of the whole body about the vertical: (start_s, angle_deg, duration_s) each,
    #: angle left (counter-clockwise seen from above) positive, smoothstep heading profile
    turns: tuple[tuple[float, float, float], ...] = ()
    #: the truth holds the events where the walking amplitude is at least this (1: where
    #: walking is fully established; lower to count the steps of initiation and termination)
    truth_min_amplitude: float = 1.0
    seed: int | None = 0
    height_m: float = 1.75  #: the walker's standing height: segment lengths
    #: None: the stride time sets the speed; else the stride time is the stride length the
    #: legs make (:func:`kinematic_stride_length_m`) over this speed
    walking_speed_m_s: float | None = None
    gyro_noise_rad_s: float = 0.0  #: white gyroscope noise, RMS per axis and sample
    gyro_bias_rad_s: float = 0.0  #: SD of a constant gyroscope bias per axis and sensor
    acc_noise_m_s2: float = 0.0  #: white accelerometer noise, RMS per axis and sample
    acc_bias_m_s2: float = 0.0  #: SD of a constant accelerometer bias per axis and sensor


@dataclass(frozen=True)
class SimulatedWalk:
    """Simulated samples and their ground truth.

    ``gyro`` / ``acc``: sensor -> (n, 3) angular velocity (rad/s) and specific force
    (m/s², ``R^T (a - g)``, g = (0, 0, -9.81)) in the sensor frame, from the true motion
    (plus the IMU noise asked for; the orientation noise of ``quaternions`` is not in
    them). ``positions``: true (n, 3) positions, m, global frame (z up, the floor at
    z = 0) of every sensor and of the landmarks of :func:`chain_points`, plus
    ``hip_centre``. ``strides``: side -> true per-stride values (:func:`stride_truth`).
    """

    time_s: np.ndarray
    quaternions: dict[str, np.ndarray]  #: sensor -> (n, 4) scalar-first, sensor to global
    angles: dict[str, np.ndarray]  #: true joint angles, deg, method.md column names
    events: dict[str, dict[str, np.ndarray]]  #: side -> heel_strike / toe_off -> times, s
    mountings: dict[str, Rotation]  #: sensor -> sensor frame in body frame
    walking: np.ndarray  #: (n,) 0..1 walking amplitude (0 standing)
    settings: SimulationSettings
    pattern: GaitPattern = field(repr=False)
    gyro: dict[str, np.ndarray] = field(default_factory=dict, repr=False)
    acc: dict[str, np.ndarray] = field(default_factory=dict, repr=False)
    positions: dict[str, np.ndarray] = field(default_factory=dict, repr=False)
    strides: dict[str, dict[str, np.ndarray]] = field(default_factory=dict, repr=False)
    dimensions: BodyDimensions | None = field(default=None, repr=False)

    def recording(self, imu: bool = True) -> Recording:
        """The samples as a :class:`Recording` (what the CSV contract holds): orientations,
        and with ``imu`` every sensor's gyroscope and accelerometer."""
        meta = {
            "sample_rate_hz": f"{self.settings.sample_rate_hz:g}",
            "source": (
                f"gaitdash simulator, preset {self.settings.preset}, seed {self.settings.seed}"
            ),
        }
        if not imu:
            return Recording(self.time_s, dict(self.quaternions), {}, meta)
        return Recording(
            self.time_s, dict(self.quaternions), {}, meta, dict(self.gyro), dict(self.acc)
        )


def _smoothstep(x: np.ndarray, order: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A 0..1 step of ``x`` clipped to [0, 1] and its first two derivatives in ``x``.

    ``order`` 3: ``3x² - 2x³``; 5: ``6x⁵ - 15x⁴ + 10x³`` (zero second derivative at the ends).
    """
    x = np.clip(x, 0.0, 1.0)
    if order == 3:
        return x * x * (3 - 2 * x), 6 * x * (1 - x), 6 - 12 * x
    return (
        x**3 * (10 - 15 * x + 6 * x * x),
        30 * x * x * (1 - x) ** 2,
        60 * x * (1 - x) * (1 - 2 * x),
    )


def _heading(t: np.ndarray, heading_deg: float, turns) -> np.ndarray:
    """(3, n) heading (rad) and its first two time derivatives (``turns`` of the settings)."""
    out = np.zeros((3, *np.shape(t)))
    out[0] = np.radians(heading_deg)
    for start_s, angle_deg, duration_s in turns:
        if duration_s <= 0:
            raise AnalysisError("a turn's duration must be positive")
        u = (t - start_s) / duration_s
        s, ds, dds = _smoothstep(u)
        inside = (u > 0) & (u < 1)
        a = np.radians(angle_deg)
        out[0] += a * s
        out[1] += np.where(inside, a * ds / duration_s, 0.0)
        out[2] += np.where(inside, a * dds / duration_s**2, 0.0)
    return out


def heading_profile_deg(t: np.ndarray, heading_deg: float, turns) -> np.ndarray:
    """Walking direction over time, deg: ``heading_deg`` plus each turn's smoothstep change
    of ``angle_deg`` from ``start_s`` over ``duration_s`` (``turns`` of the settings)."""
    return np.degrees(_heading(np.asarray(t, float), heading_deg, turns)[0])


def _envelope(t: np.ndarray, bouts, ramp_s: float) -> np.ndarray:
    """(3, n) walking amplitude 0..1 (smoothstep ramps at each bout's ends) and its first two
    time derivatives."""
    out = np.zeros((3, *t.shape))
    for start, end in bouts:
        up = (t - start) / ramp_s
        down = (end - t) / ramp_s
        x = np.clip(np.minimum(up, down), 0, 1)
        rate = np.where(up < down, 1.0, -1.0) / ramp_s
        rate = np.where((x > 0) & (x < 1), rate, 0.0)
        s, ds, dds = _smoothstep(x)
        better = s > out[0]
        out[:, better] = np.stack([s, ds * rate, dds * rate * rate])[:, better]
    return out


def _coloured_noise(
    rng, n: int, sigma: float, rate_hz: float, cutoff_hz: float = 20.0
) -> np.ndarray:
    """(n, 3) Gaussian noise, RMS ``sigma`` per axis, first-order low-passed at ``cutoff_hz``."""
    if sigma <= 0:
        return np.zeros((n, 3))
    white = rng.normal(size=(n, 3))
    f = np.fft.rfftfreq(n, d=1.0 / rate_hz)
    gain = 1.0 / np.sqrt(1.0 + (f / min(cutoff_hz, 0.45 * rate_hz)) ** 2)
    x = np.fft.irfft(np.fft.rfft(white, axis=0) * gain[:, None], n, axis=0)
    return sigma * x / x.std(axis=0, keepdims=True)


def _trig(phase: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    arg = 2.0 * np.pi * np.multiply.outer(phase, np.arange(_N_HARMONICS + 1))
    return np.cos(arg), np.sin(arg)


def _frames(
    pattern: GaitPattern, coef: dict, phase_r: np.ndarray, env: np.ndarray, heading_rad
) -> tuple[dict[str, np.ndarray], dict[str, Rotation]]:
    """True joint angles (deg) and world anatomical frames of both legs and the pelvis for
    right-leg phases, walking amplitudes and headings (rad)."""
    phases = {"right": phase_r, "left": phase_r + 0.5}
    angles: dict[str, np.ndarray] = {}
    for side in SIDES:
        c, s = _trig(pattern.curve_phase(side, phases[side]))
        for col in angle_columns(side):
            angles[col] = env * (c @ coef[col][0] + s @ coef[col][1])
    c, s = _trig(pattern.curve_phase("right", phase_r))
    tilt, obl, rot = (
        env * (c @ coef[k][0] + s @ coef[k][1])
        for k in ("pelvis_tilt", "pelvis_obliquity", "pelvis_rotation")
    )
    heading = axis_angle([0, 0, 1], np.broadcast_to(heading_rad, phase_r.shape))
    # Pelvis in the world: anterior tilt about -E, right side up about -N, right forward about U.
    pelvis_anat = heading * Rotation.from_euler(
        "XYZ", np.column_stack([-tilt, -obl, rot]), degrees=True
    )
    frames = anatomical_frames_from_angles(pelvis_anat, angles, SIDES)
    for side in SIDES:
        _flat_foot(side, phases[side], env, frames, angles)
    return angles, frames


#: foot flat (own phase): the stance foot is laid flat from FLAT[0]..FLAT[1] on and lifted
#: again over FLAT[2]..FLAT[3] (quintic smoothsteps)
FOOT_FLAT_PHASES = (0.03, 0.12, 0.3, 0.36)
#: ... and only where the walking amplitude is above FLAT_FOOT_AMPLITUDE[0], fully from [1]
FLAT_FOOT_AMPLITUDE = (0.85, 0.99)


def _flat_foot(side: str, phase: np.ndarray, env, frames: dict, angles: dict) -> None:
    """Lay the stance foot flat on the floor in mid-stance, in place.

    The typical curves, put together, tilt the stance foot by a few degrees (pitch and roll
    rates up to 0.2 rad/s) in mid-stance, where a real foot lies still on the floor. Its
    tilt (the rotation beyond its heading) is scaled by ``1 - s`` with ``s`` 1 from
    :data:`FOOT_FLAT_PHASES` [1] to [2]; the heading is kept (the foot turns about the
    vertical through its contact point); fully only where the walking amplitude is at least
    :data:`FLAT_FOOT_AMPLITUDE` [1], not at all below [0]. The ankle angles are recomputed
    from the shank and the new foot frame, so the truth stays that of the orientations.
    """
    a0, a1, b0, b1 = FOOT_FLAT_PHASES
    q = phase % 1.0
    s = _smoothstep((q - a0) / (a1 - a0), 5)[0] * (1.0 - _smoothstep((q - b0) / (b1 - b0), 5)[0])
    # only in established walking: the slow first and last steps keep the curves' own foot
    s = (
        s
        * _smoothstep((np.asarray(env) - FLAT_FOOT_AMPLITUDE[0]) / np.ptp(FLAT_FOOT_AMPLITUDE), 5)[
            0
        ]
    )
    k = np.flatnonzero(s > 0)
    if k.size == 0:
        return
    name = f"{side}_foot"
    foot = frames[name]
    fwd = foot[k].apply([0.0, 1.0, 0.0])
    yaw = axis_angle([0, 0, 1], np.arctan2(-fwd[:, 0], fwd[:, 1]))
    tilt = (yaw.inv() * foot[k]).as_rotvec()
    new = yaw * Rotation.from_rotvec((1.0 - s[k])[:, None] * tilt)
    q_all = foot.as_quat()
    q_all[k] = new.as_quat()
    frames[name] = Rotation.from_quat(q_all)
    rel = frames[f"{side}_shank"][k].inv() * new
    e = rel.as_euler("XYZ", degrees=True)  # joint_rotation("ankle", ...) inverted
    cols = angle_columns(side)[6:9]
    for col, v in zip(
        cols,
        (
            e[:, 0],
            -e[:, 1] if side == "right" else e[:, 1],
            e[:, 2] if side == "right" else -e[:, 2],
        ),
        strict=True,
    ):
        angles[col] = angles[col].copy()
        angles[col][k] = v


#: time step of the central differences that give velocities, s
_STENCIL_S = 5e-4


@dataclass(frozen=True)
class _Motion:
    """The pose of every sample and its time derivatives (world frame)."""

    angles: dict[str, np.ndarray]
    frames: dict[str, Rotation]  #: sensor -> anatomical frame
    omega: dict[str, np.ndarray]  #: sensor -> (n, 3) angular velocity, rad/s
    points: dict[str, np.ndarray]  #: chain_points
    velocity: dict[str, np.ndarray]  #: their time derivatives


def _motion(pattern: GaitPattern, coef: dict, dims: BodyDimensions, drive: np.ndarray) -> _Motion:
    """Pose and velocities from ``drive`` (3, 3, n): phase, amplitude and heading (rad), each
    with its first two time derivatives.

    Every quantity is a smooth function of the three; it is evaluated at ``t`` and
    ``t -/+`` :data:`_STENCIL_S` with the inputs continued by their Taylor polynomials, and
    differentiated by central differences (errors ~1e-7 relative). So velocities are those
    of the continuous motion at each sample: no dependence on the sampling or on where a
    chunk starts.
    """
    h = _STENCIL_S
    n = drive.shape[2]
    d = np.repeat([-h, 0.0, h], n)  # the three instants, one evaluation (fewer small calls)
    x = (
        np.tile(drive[:, 0], 3)
        + d * np.tile(drive[:, 1], 3)
        + 0.5 * d * d * np.tile(drive[:, 2], 3)
    )
    all_angles, all_frames = _frames(pattern, coef, x[0], x[1], x[2])
    all_points = chain_points(all_frames, dims)
    before, now, after = slice(0, n), slice(n, 2 * n), slice(2 * n, 3 * n)
    angles = {c: v[now] for c, v in all_angles.items()}
    frames = {s: r[now] for s, r in all_frames.items()}
    om = {s: (r[after] * r[before].inv()).as_rotvec() / (2 * h) for s, r in all_frames.items()}
    points = {p: v[now] for p, v in all_points.items()}
    vel = {p: (v[after] - v[before]) / (2 * h) for p, v in all_points.items()}
    return _Motion(angles, frames, om, points, vel)


def _support_weight(pattern: GaitPattern, drive_phase: np.ndarray) -> np.ndarray:
    """(3, n) share (0..1) of the body the right foot carries, and its time derivatives.

    1 in right single support, 0 in right swing, a quintic smoothstep across each double
    support (left heel strike .. right toe off and right heel strike .. left toe off), so
    that the pelvis acceleration stays continuous. ``drive_phase`` (3, n): the right phase
    and its derivatives.
    """
    p, dp, ddp = drive_phase
    q = p % 1.0
    a = pattern.toe_off_fraction["left"] - 0.5  # left toe off, in right phase
    b = pattern.toe_off_fraction["right"] - 0.5  # right toe off after left heel strike
    s_up, d_up, dd_up = _smoothstep(q / a, 5)
    s_dn, d_dn, dd_dn = _smoothstep((q - 0.5) / b, 5)
    up, down = q < a, (q >= 0.5) & (q < 0.5 + b)
    w = np.where(up, s_up, np.where(q < 0.5, 1.0, np.where(down, 1.0 - s_dn, 0.0)))
    dw = np.where(up, d_up / a, np.where(down, -d_dn / b, 0.0))  # per phase
    ddw = np.where(up, dd_up / a**2, np.where(down, -dd_dn / b**2, 0.0))
    return np.stack([w, dw * dp, ddw * dp * dp + dw * ddp])


@dataclass
class _Support:
    """The pelvis drive's state: where each foot's sole touches the floor."""

    anchor: dict[str, np.ndarray] = field(default_factory=dict)  #: side -> (3,) m, G - rolled
    rolled: dict[str, np.ndarray] = field(default_factory=dict)  #: side -> (3,) m so far
    roll_velocity: dict[str, np.ndarray] = field(default_factory=dict)  #: last sample's
    #: sensor -> (velocity (3,), scalar-first orientation (4,)) half a sample after the last
    half: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    phase: float | None = None  #: right phase of the last sample


def _drive_pelvis(
    state: _Support,
    pattern: GaitPattern,
    motion: _Motion,
    drive_phase: np.ndarray,
    dt: float,
) -> np.ndarray:
    """(2, n, 3) position and velocity of the hip-centre midpoint, m and m/s.

    Each foot rolls without slipping on its sole (:meth:`BodyDimensions.sole_contact_m`):
    the contact point ``G`` on the floor moves with ``u' - omega x u`` (``u`` the contact
    point from the ankle in the world, ``omega`` the foot's angular velocity), which is zero
    when the foot pivots about a fixed point of its sole. A foot is planted at its heel
    strike where the leg chain puts it (height set to the floor); the pelvis is then
    ``G - r_G`` (``r_G`` the chain from the pelvis to the contact point) of the foot in
    stance, blended across double support with :func:`_support_weight`. Updates ``state``,
    so the walk carries on across calls.
    """
    n = drive_phase.shape[1]
    phase = drive_phase[0]
    weight = _support_weight(pattern, drive_phase)
    w = {"right": weight, "left": np.stack([1.0 - weight[0], -weight[1], -weight[2]])}
    first = state.phase is None
    pos, vel, roll_v, rolled = {}, {}, {}, {}
    for s in SIDES:
        ankle, contact = f"{s}_ankle", f"{s}_contact"
        om = motion.omega[f"{s}_foot"]
        u = motion.points[contact] - motion.points[ankle]
        du = motion.velocity[contact] - motion.velocity[ankle]
        roll_v[s] = du - np.cross(om, u)
        pos[s] = motion.points[contact]
        vel[s] = -(motion.velocity[ankle] + np.cross(om, u))
        inc = np.empty((n, 3))
        inc[0] = 0.0 if first else 0.5 * (state.roll_velocity[s] + roll_v[s][0]) * dt
        inc[1:] = 0.5 * (roll_v[s][1:] + roll_v[s][:-1]) * dt
        rolled[s] = (np.zeros(3) if first else state.rolled[s]) + np.cumsum(inc, axis=0)
    if first:  # standing: both feet on the floor, the hip centres above the origin
        p0 = np.array([0.0, 0.0, -pos["right"][0, 2]])
        for s in SIDES:
            g = p0 + pos[s][0]
            g[2] = 0.0
            state.anchor[s] = g - rolled[s][0]
    anchor = {s: np.broadcast_to(state.anchor[s], (n, 3)).copy() for s in SIDES}
    before = np.concatenate([[phase[0] if first else state.phase], phase[:-1]])
    plants = []
    for s, off in (("right", 0.0), ("left", 0.5)):
        idx = np.flatnonzero(np.floor(phase + off) > np.floor(before + off))
        plants += [(int(i), s) for i in idx]
    for i, s in sorted(plants):
        o = "left" if s == "right" else "right"
        pelvis = anchor[o][i] + rolled[o][i] - pos[o][i]
        new = pelvis + pos[s][i]
        new[2] = 0.0
        anchor[s][i:] = new - rolled[s][i]
    out = np.zeros((2, n, 3))
    for s in SIDES:
        ws, dws = (x[:, None] for x in w[s][:2])
        from_foot = anchor[s] + rolled[s] - pos[s]
        out[0] += ws * from_foot
        out[1] += dws * from_foot + ws * vel[s]
        state.anchor[s] = anchor[s][-1].copy()
        state.rolled[s] = rolled[s][-1].copy()
        state.roll_velocity[s] = roll_v[s][-1].copy()
    state.phase = float(phase[-1])
    return out


@dataclass(frozen=True)
class _Imu:
    """True sensor signals and positions of a stretch of samples."""

    angles: dict[str, np.ndarray]
    orientation: dict[str, Rotation]  #: sensor -> sensor frame to global
    gyro: dict[str, np.ndarray]
    acc: dict[str, np.ndarray]
    positions: dict[str, np.ndarray]


def _imu(
    state: _Support,
    pattern: GaitPattern,
    coef: dict,
    dims: BodyDimensions,
    drive: np.ndarray,
    dt: float,
    mountings: dict[str, Rotation],
    sides,
) -> _Imu:
    """Orientation, gyroscope, accelerometer and positions of the sensors of ``sides``.

    ``drive`` (3, 3, 2n) on a grid of half sample steps ``dt / 2``: each sample followed by
    the instant half a step after it. Like the integrating output of a real IMU, the
    gyroscope of sample k is the sensor's rotation from ``t_k - dt/2`` to ``t_k + dt/2``
    over ``dt`` (sensor frame), the accelerometer the change of velocity over the same
    interval over ``dt``, gravity added and turned into the sensor frame at ``t_k``: so
    integrating the samples gives back the motion even where it changes within a sample
    (heel strike). The half-step before the first sample comes from the state.
    """
    m = _motion(pattern, coef, dims, drive)
    pelvis = _drive_pelvis(state, pattern, m, drive[0], 0.5 * dt)
    g = np.array([0.0, 0.0, GRAVITY_M_S2])
    sensors = [PELVIS] + [s for side in sides for s in leg_sensors(side)]
    orient, gyro, acc = {}, {}, {}
    for s in sensors:  # in quaternion arrays: scipy's per-call cost dominates small chunks
        mount = to_wxyz(BODY_FROM_ANATOMICAL[_segment(s)] * mountings[s], canonical=False)
        q = quat_multiply(to_wxyz(m.frames[s], canonical=False), mount)
        v = pelvis[1] + m.velocity[s]
        if s in state.half:
            v_prev, q_prev = state.half[s]
        else:  # the very first sample (standing still): continue its own motion backwards
            v_prev = v[0]
            back = to_wxyz(Rotation.from_rotvec(-0.5 * dt * m.omega[s][0]), canonical=False)
            q_prev = quat_multiply(back, q[0])
        q_half, q_now = q[1::2], q[::2]
        q_before = np.concatenate([q_prev[None, :], q_half[:-1]])
        v_half = v[1::2]
        v_before = np.concatenate([v_prev[None, :], v_half[:-1]])
        orient[s] = from_wxyz(q_now)
        gyro[s] = _quat_rotvec(quat_multiply(q_before * _CONJ, q_half)) / dt
        acc[s] = _quat_rotate(q_now * _CONJ, (v_half - v_before) / dt + g)
        state.half[s] = (v_half[-1].copy(), q_half[-1].copy())
    positions = {k: (pelvis[0] + v)[::2] for k, v in m.points.items()}
    positions["hip_centre"] = pelvis[0][::2]
    cols = [c for side in sides for c in angle_columns(side)]
    return _Imu({c: m.angles[c][::2] for c in cols}, orient, gyro, acc, positions)


_CONJ = np.array([1.0, -1.0, -1.0, -1.0])


def _quat_rotvec(q: np.ndarray) -> np.ndarray:
    """Rotation vectors (n, 3) of scalar-first quaternions (n, 4), the shorter way round."""
    q = np.where(q[:, :1] < 0, -q, q)
    sin_half = np.linalg.norm(q[:, 1:], axis=1)
    angle = 2.0 * np.arctan2(sin_half, q[:, 0])
    small = sin_half < 1e-12
    scale = np.where(small, 2.0, angle / np.where(small, 1.0, sin_half))
    return q[:, 1:] * scale[:, None]


def _quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Vectors (n, 3) turned by unit scalar-first quaternions (n, 4)."""
    u = q[:, 1:]
    t = 2.0 * np.cross(u, v)
    return v + q[:, :1] * t + np.cross(u, t)


def _half_steps(t: np.ndarray, dt: float) -> np.ndarray:
    """Every sample time followed by the one half a step later, (2n,)."""
    return np.column_stack([t, t + 0.5 * dt]).ravel()


def _add_imu_noise(rng, signals: dict[str, np.ndarray], noise: float, bias: dict | None):
    """White noise of RMS ``noise`` and a constant per-sensor bias (``bias`` sensor -> (3,))."""
    out = {}
    for s, x in signals.items():
        y = x + (bias[s] if bias else 0.0)
        if noise > 0:
            y = y + rng.normal(0.0, noise, x.shape)
        out[s] = y
    return out


def _draw_biases(rng, sensors, sd: float) -> dict[str, np.ndarray] | None:
    return {s: rng.normal(0.0, sd, 3) for s in sensors} if sd > 0 else None


def kinematic_stride_length_m(preset: str = "normal", height_m: float = 1.75) -> float:
    """Stride length (m) the legs of a walker ``height_m`` tall make with a preset's angles.

    The foot-driven pelvis (:func:`_drive_pelvis`) over steady cycles: it depends on the
    angles and segment lengths only, not on the stride time.
    """
    pattern = gait_pattern(preset)
    coef = pattern.coefficients()
    dims = body_dimensions(height_m)
    per_cycle = 200
    phase = np.arange(3 * per_cycle + 1) / per_cycle
    drive = np.zeros((3, 3, phase.size))
    drive[0, 0], drive[0, 1], drive[1, 0] = phase, 1.0, 1.0
    m = _motion(pattern, coef, dims, drive)
    p = _drive_pelvis(_Support(), pattern, m, drive[0], 1.0 / per_cycle)
    a, b = p[0, 2 * per_cycle, :2], p[0, 3 * per_cycle, :2]
    return float(np.hypot(*(b - a)))


def _mountings(kind: str, rng: np.random.Generator) -> dict[str, Rotation]:
    if kind == "random":
        return random_mountings(rng)
    if kind == "paper":
        return paper_mountings()
    if kind == "identity":
        return {
            s: Rotation.identity() for s in (PELVIS, *leg_sensors("right"), *leg_sensors("left"))
        }
    raise AnalysisError(f"unknown mountings '{kind}'; choose random, paper or identity")


def _hermite_phase(tau: np.ndarray, m0, m1) -> np.ndarray:
    """(3, n) phase within a stride (0 at its start, 1 at its end) for ``tau`` in [0, 1] of
    it, and its first two derivatives in ``tau``: a cubic with slopes ``m0``, ``m1``."""
    t2, t3 = tau * tau, tau**3
    p = (t3 - 2 * t2 + tau) * m0 + (-2 * t3 + 3 * t2) + (t3 - t2) * m1
    dp = (3 * t2 - 4 * tau + 1) * m0 + (-6 * t2 + 6 * tau) + (3 * t2 - 2 * tau) * m1
    ddp = (6 * tau - 4) * m0 + (-12 * tau + 6) + (6 * tau - 2) * m1
    return np.stack([p, dp, ddp])


def _stride_phase(t: np.ndarray, hs: np.ndarray, durations: np.ndarray, lead_s: float):
    """(3, n) right-leg phase over time and its derivatives: integer at each heel strike
    ``hs`` (strides ``durations``), its rate continuous (cubic Hermite between heel strikes,
    the slope at each the harmonic mean of the two strides' rates), linear before ``hs[0]``
    at the rate of a ``lead_s`` stride next to the first."""
    d = durations
    slope = np.empty(hs.size)
    slope[0] = 2.0 / (lead_s + d[0])
    slope[1:-1] = 2.0 / (d[:-1] + d[1:])
    slope[-1] = 1.0 / d[-1]
    k = np.clip(np.searchsorted(hs, t, side="right") - 1, 0, d.size - 1)
    tau = (t - hs[k]) / d[k]
    p = _hermite_phase(tau, slope[k] * d[k], slope[k + 1] * d[k])
    out = np.stack([k + p[0], p[1] / d[k], p[2] / d[k] ** 2])
    early = t < hs[0]
    out[0, early] = (t[early] - hs[0]) * slope[0]
    out[1, early], out[2, early] = slope[0], 0.0
    return out


def stride_truth(
    time_s: np.ndarray,
    positions: dict[str, np.ndarray],
    heel_strike_s: np.ndarray,
    phase: np.ndarray,
    side: str,
    reference_phase: float,
) -> dict[str, np.ndarray]:
    """True values of each stride (heel strike to the next heel strike of ``side``).

    The foot is planted at the sample nearest ``reference_phase`` of each stride (mid single
    support); ``stride_length_m`` is the horizontal displacement of the foot sensor between
    the planted samples after the two heel strikes (any point of the foot gives the same),
    ``speed_m_s`` that over the stride time, ``clearance_m`` the sensor's largest height
    above the line joining its two planted positions (the definition of
    :func:`~gaitdash.core.trajectory.stride_parameters`). ``start_idx`` / ``end_idx``: the
    first samples at or after the heel strikes.
    """
    t = time_s
    hs = np.asarray(heel_strike_s, float)
    pos = positions[f"{side}_foot"]
    a, b = hs[:-1], hs[1:]
    k_hs = np.round(np.interp(hs, t, phase)).astype(int)
    ref = np.searchsorted(phase, k_hs + reference_phase)
    ok = ref < t.size
    ref = np.minimum(ref, t.size - 1)
    ia, ib = ref[:-1], ref[1:]
    okk = ok[:-1] & ok[1:]
    d = pos[ib, :2] - pos[ia, :2]
    length = np.where(okk, np.hypot(d[:, 0], d[:, 1]), np.nan)
    clear = np.full(a.size, np.nan)
    for j in np.flatnonzero(okk):
        seg = pos[ia[j] : ib[j] + 1, 2]
        line = np.linspace(seg[0], seg[-1], seg.size)
        clear[j] = float(np.max(seg - line))
    return {
        "start_s": a,
        "end_s": b,
        "start_idx": np.searchsorted(t, a),
        "end_idx": np.searchsorted(t, b),
        "stride_length_m": length,
        "speed_m_s": length / (b - a),
        "clearance_m": clear,
    }


def _reference_phase(pattern: GaitPattern, side: str) -> float:
    """Mid single support of ``side``, in its own phase."""
    other = "left" if side == "right" else "right"
    return 0.5 * pattern.toe_off_fraction[other]


def simulate_walk(settings: SimulationSettings | None = None, **overrides) -> SimulatedWalk:
    """Simulate a standing calibration followed by walking; see :class:`SimulationSettings`.

    Forward kinematics: segment lengths from ``height_m`` (:func:`body_dimensions`), the
    joint angles and segment orientations through the leg chain, the pelvis carried by the
    foot in stance (:func:`_drive_pelvis`), so that the walking speed is stride length over
    stride time; gyroscope and accelerometer of every sensor from that motion.
    """
    cfg = settings or SimulationSettings()
    if overrides:
        cfg = SimulationSettings(**{**cfg.__dict__, **overrides})
    if not 10 <= cfg.sample_rate_hz <= 2000:
        raise AnalysisError("sample rate must be between 10 and 2000 Hz")
    if cfg.duration_s <= 0:
        raise AnalysisError("duration must be positive")
    if not 0 <= cfg.stride_time_cv < 0.25:
        raise AnalysisError("stride-time variability must be between 0 and 0.25")
    rng = np.random.default_rng(cfg.seed)
    pattern = gait_pattern(cfg.preset)
    coef = pattern.coefficients()
    dims = body_dimensions(cfg.height_m)
    stride = cfg.stride_time_s or pattern.stride_time_s
    if cfg.walking_speed_m_s is not None:
        if not 0.1 <= cfg.walking_speed_m_s <= 3.0:
            raise AnalysisError("walking speed must be between 0.1 and 3 m/s")
        stride = kinematic_stride_length_m(cfg.preset, cfg.height_m) / cfg.walking_speed_m_s
    n = round(cfg.duration_s * cfg.sample_rate_hz)
    t = np.arange(n) / cfg.sample_rate_hz
    bouts = cfg.walking_bouts_s or ((cfg.standing_s, cfg.duration_s + 10 * cfg.ramp_s),)
    env = _envelope(t, bouts, cfg.ramp_s)

    # 1. Stride timing: right heel strikes at integer phase, left half a stride later.
    t0 = bouts[0][0]
    n_strides = int(np.ceil((cfg.duration_s - t0) / (stride * (1 - 4 * cfg.stride_time_cv)))) + 3
    durations = stride * (1 + cfg.stride_time_cv * rng.standard_normal(n_strides))
    durations = np.clip(durations, 0.5 * stride, 1.5 * stride)
    hs = t0 + np.concatenate([[0.0], np.cumsum(durations)])
    dt = 1.0 / cfg.sample_rate_hz
    fine = _half_steps(t, dt)
    phase = _stride_phase(fine, hs, durations, stride)
    phases = {"right": phase[0, ::2], "left": phase[0, ::2] + 0.5}

    # 2.-3. Forward kinematics: angles, segment frames, the walk, sensor signals.
    drive = np.stack(
        [phase, _envelope(fine, bouts, cfg.ramp_s), _heading(fine, cfg.heading_deg, cfg.turns)]
    )
    mountings = _mountings(cfg.mountings, rng)
    imu = _imu(_Support(), pattern, coef, dims, drive, dt, mountings, cfg.sides)
    quats = {}
    for sensor, r in imu.orientation.items():
        noise = _coloured_noise(rng, n, np.radians(cfg.noise_deg), cfg.sample_rate_hz)
        if cfg.noise_deg > 0:
            r = r * Rotation.from_rotvec(noise)
        if cfg.heading_drift_deg_per_min:
            rate = rng.uniform(-1, 1) * np.radians(cfg.heading_drift_deg_per_min) / 60.0
            r = axis_angle([0, 0, 1], rate * t) * r
        q = to_wxyz(r)
        flip = rng.random(n) < 0.2  # drawn either way: the same seed gives the same walk
        if cfg.sign_flips:
            q = q * np.where(flip, -1.0, 1.0)[:, None]
        quats[sensor] = q
    gyro = _add_imu_noise(
        rng, imu.gyro, cfg.gyro_noise_rad_s, _draw_biases(rng, imu.gyro, cfg.gyro_bias_rad_s)
    )
    acc = _add_imu_noise(
        rng, imu.acc, cfg.acc_noise_m_s2, _draw_biases(rng, imu.acc, cfg.acc_bias_m_s2)
    )

    # 4. Truth events where walking is fully established (or as established as asked).
    events, strides = {}, {}
    for side in cfg.sides:
        ph = phases[side]
        full = env[0] >= min(cfg.truth_min_amplitude, 1.0) - 1e-12
        ev = {}
        for name, frac in (("heel_strike", 0.0), ("toe_off", pattern.toe_off_fraction[side])):
            x = ph - frac
            idx = np.flatnonzero(np.floor(x[1:]) > np.floor(x[:-1]))
            # interpolate the crossing time between samples
            target = np.floor(x[idx + 1])
            tc = t[idx] + (target - x[idx]) / (x[idx + 1] - x[idx]) * (t[idx + 1] - t[idx])
            ev[name] = tc[full[idx] & full[idx + 1]]
        events[side] = ev
        strides[side] = stride_truth(
            t, imu.positions, ev["heel_strike"], ph, side, _reference_phase(pattern, side)
        )
    return SimulatedWalk(
        t,
        quats,
        imu.angles,
        events,
        mountings,
        env[0],
        cfg,
        pattern,
        gyro,
        acc,
        imu.positions,
        strides,
        dims,
    )


def simulated_strides(walk: SimulatedWalk, side: str, settings=None):
    """The foot-trajectory method's stride parameters of one simulated foot, over the
    strides of the truth (``walk.strides[side]``, true heel strikes and toe offs):
    :func:`~gaitdash.core.trajectory.foot_trajectory` on the foot's gyro and acc, then
    :func:`~gaitdash.core.trajectory.stride_parameters`. Compare with ``walk.strides``."""
    from ..trajectory import foot_trajectory, stride_parameters

    s, t = f"{side}_foot", walk.time_s
    tr = foot_trajectory(t, walk.gyro[s], walk.acc[s], walk.quaternions[s], settings)
    truth = walk.strides[side]
    to = np.searchsorted(t, walk.events[side]["toe_off"])
    return tr, stride_parameters(tr, truth["start_idx"], truth["end_idx"], to)


def slice_chunk(c: ImuChunk, a: int, b: int) -> ImuChunk:
    """Samples ``a:b`` of an :class:`ImuChunk`."""
    return ImuChunk(
        c.time_s[a:b],
        *({k: v[a:b] for k, v in d.items()} for d in (c.quaternions, c.angles, c.gyro, c.acc)),
    )


def take_samples(buffer, n: int) -> ImuChunk:
    """Remove the first ``n`` (> 0) samples from ``buffer`` (a list or deque of consecutive
    :class:`ImuChunk`, holding at least ``n``) and return them as one chunk."""
    parts, taken = [], 0
    while taken < n:
        head = buffer[0]
        k = min(n - taken, head.time_s.size)
        parts.append(slice_chunk(head, 0, k))
        if k == head.time_s.size:
            del buffer[0]
        else:
            buffer[0] = slice_chunk(head, k, head.time_s.size)
        taken += k
    return join_chunks(parts)


def join_chunks(parts: list[ImuChunk]) -> ImuChunk:
    """Consecutive :class:`ImuChunk` parts as one."""
    if len(parts) == 1:
        return parts[0]
    first = parts[0]

    def join(name: str) -> dict[str, np.ndarray]:
        return {
            k: np.concatenate([getattr(p, name)[k] for p in parts]) for k in getattr(first, name)
        }

    return ImuChunk(
        np.concatenate([p.time_s for p in parts]),
        join("quaternions"),
        join("angles"),
        join("gyro"),
        join("acc"),
    )


@dataclass(frozen=True)
class ImuChunk:
    """One chunk of :meth:`GaitStream.next_imu`: every sensor's samples, dicts by sensor.

    ``time_s`` (n,) s from the stream's start; ``quaternions`` (n, 4) scalar-first sensor
    -> global; ``angles`` true joint angles, deg; ``gyro`` (n, 3) rad/s, angular velocity in
    the sensor frame; ``acc`` (n, 3) m/s², specific force in the sensor frame (+9.81 along
    the sensor's global-up direction at rest).
    """

    time_s: np.ndarray
    quaternions: dict[str, np.ndarray]
    angles: dict[str, np.ndarray]
    gyro: dict[str, np.ndarray]
    acc: dict[str, np.ndarray]


class GaitStream:
    """The simulator in real time: standing or walking, produced chunk by chunk.

    The engine of the live ``simulator`` device. Set :attr:`walking` to start or stop
    walking (the amplitude ramps over ``ramp_s``); :meth:`next_imu` returns the following
    ``n`` samples with gyroscope and accelerometer, :meth:`next` without. Times in seconds
    from the stream's start; angles in degrees. The same forward kinematics as
    :func:`simulate_walk`; its state (stride timing, where the feet are planted) carries
    over from chunk to chunk, so the output does not depend on how it is cut into chunks.
    """

    def __init__(
        self,
        sample_rate_hz: float = 100.0,
        preset: str = "normal",
        stride_time_s: float | None = None,
        stride_time_cv: float = 0.02,
        noise_deg: float = 0.2,
        heading_drift_deg_per_min: float = 0.0,
        mountings: str = "random",
        seed: int | None = None,
        sides=SIDES,
        ramp_s: float = 1.5,
        height_m: float = 1.75,
        walking_speed_m_s: float | None = None,
        gyro_noise_rad_s: float = 0.0,
        gyro_bias_rad_s: float = 0.0,
        acc_noise_m_s2: float = 0.0,
        acc_bias_m_s2: float = 0.0,
    ):
        if not 10 <= sample_rate_hz <= 2000:
            raise AnalysisError("sample rate must be between 10 and 2000 Hz")
        self.sample_rate_hz = float(sample_rate_hz)
        self.pattern = gait_pattern(preset)
        self._coef = self.pattern.coefficients()
        self.dimensions = body_dimensions(height_m)
        self.stride_time_s = stride_time_s or self.pattern.stride_time_s
        if walking_speed_m_s is not None:
            if not 0.1 <= walking_speed_m_s <= 3.0:
                raise AnalysisError("walking speed must be between 0.1 and 3 m/s")
            self.stride_time_s = kinematic_stride_length_m(preset, height_m) / walking_speed_m_s
        self.stride_time_cv = stride_time_cv
        self.noise_deg = noise_deg
        self.sides = tuple(sides)
        self.ramp_s = ramp_s
        self._rng = np.random.default_rng(seed)
        self.mountings = _mountings(mountings, self._rng)
        sensors = [PELVIS] + [s for side in self.sides for s in leg_sensors(side)]
        self._drift = {
            s: self._rng.uniform(-1, 1) * np.radians(heading_drift_deg_per_min) / 60.0
            for s in sensors
        }
        self._imu_noise = (gyro_noise_rad_s, acc_noise_m_s2)
        self._gyro_bias = _draw_biases(self._rng, sensors, gyro_bias_rad_s)
        self._acc_bias = _draw_biases(self._rng, sensors, acc_bias_m_s2)
        self.walking = False
        self._k = 0  # next sample index to compute
        self._delivered = 0  # samples handed out
        #: computed ahead in blocks of this length, s
        self.block_s = 0.05
        self._block_n = max(1, round(self.block_s * self.sample_rate_hz))
        self._buffer: list[ImuChunk] = []
        self._buffered = 0
        # stride timing: the current stride starts at _t0 (phase _index), lasts _d; _d_next
        # is drawn ahead so that the phase rate is continuous at the heel strike between
        self._t0, self._index = 0.0, 0
        self._d = self._draw_stride()
        self._d_next = self._draw_stride()
        self._slope0 = 1.0 / self._d
        self._amp_lin = 0.0  # linear ramp state, 0..1
        self._support = _Support()

    def _draw_stride(self) -> float:
        d = self.stride_time_s * (1 + self.stride_time_cv * self._rng.standard_normal())
        return float(np.clip(d, 0.5 * self.stride_time_s, 1.5 * self.stride_time_s))

    @property
    def time_s(self) -> float:
        """Time of the next sample."""
        return self._delivered / self.sample_rate_hz

    def _phase(self, t: np.ndarray) -> np.ndarray:
        """(3, n) right phase and its derivatives at times ``t``; strides drawn as they come."""
        out = np.empty((3, t.size))
        i = 0
        while i < t.size:  # a loop over strides within the chunk, not over samples
            end = self._t0 + self._d
            j = i + int(np.searchsorted(t[i:], end, side="left"))
            if j > i:
                slope1 = 2.0 / (self._d + self._d_next)
                tau = (t[i:j] - self._t0) / self._d
                p = _hermite_phase(tau, self._slope0 * self._d, slope1 * self._d)
                out[:, i:j] = np.stack([self._index + p[0], p[1] / self._d, p[2] / self._d**2])
            if j < t.size:  # the next heel strike is inside the chunk
                self._slope0 = 2.0 / (self._d + self._d_next)
                self._t0, self._index = end, self._index + 1
                self._d, self._d_next = self._d_next, self._draw_stride()
            i = j
        return out

    def _envelope(self, n: int, dt: float) -> np.ndarray:
        """(3, 2n) walking amplitude and its time derivatives at the samples and half a step
        after each: a linear ramp towards the target (smoothstep-shaped), continued from
        the last chunk."""
        target = 1.0 if self.walking else 0.0
        step = dt / self.ramp_s * (1 if target > self._amp_lin else -1)
        lin = np.clip(self._amp_lin + step * (1 + 0.5 * np.arange(2 * n)), 0, 1)
        lin = np.minimum(lin, target) if target > self._amp_lin else np.maximum(lin, target)
        self._amp_lin = float(lin[-2]) if n else self._amp_lin
        rate = np.where((lin > 0) & (lin < 1), step / dt, 0.0)
        s, ds, dds = _smoothstep(lin)
        return np.stack([s, ds * rate, dds * rate * rate])

    def _step(self, n: int) -> tuple[np.ndarray, _Imu]:
        dt = 1.0 / self.sample_rate_hz
        t = (self._k + np.arange(n)) * dt
        env = self._envelope(n, dt)
        drive = np.stack([self._phase(_half_steps(t, dt)), env, np.zeros((3, 2 * n))])
        imu = _imu(
            self._support,
            self.pattern,
            self._coef,
            self.dimensions,
            drive,
            dt,
            self.mountings,
            self.sides,
        )
        self._k += n
        return t, imu

    def _orientations(self, t: np.ndarray, imu: _Imu) -> dict[str, np.ndarray]:
        quats = {}
        for sensor, r in imu.orientation.items():
            if self.noise_deg > 0:
                r = r * Rotation.from_rotvec(
                    self._rng.normal(0, np.radians(self.noise_deg), (t.size, 3))
                )
            if self._drift[sensor]:
                r = axis_angle([0, 0, 1], self._drift[sensor] * t) * r
            quats[sensor] = to_wxyz(r)
        return quats

    def _block(self) -> ImuChunk:
        t, imu = self._step(self._block_n)
        quats = self._orientations(t, imu)
        gyro = _add_imu_noise(self._rng, imu.gyro, self._imu_noise[0], self._gyro_bias)
        acc = _add_imu_noise(self._rng, imu.acc, self._imu_noise[1], self._acc_bias)
        return ImuChunk(t, quats, imu.angles, gyro, acc)

    def next_imu(self, n: int) -> ImuChunk:
        """The next ``n`` samples with gyroscope and accelerometer (:class:`ImuChunk`).

        Computed in blocks of :attr:`block_s` and served from them (a call costs about
        the same for 1 sample as for 10), so a change of :attr:`walking` takes effect
        within one block; the samples do not depend on how they are asked for.
        """
        n = max(int(n), 0)
        while self._buffered < n:
            self._buffer.append(self._block())
            self._buffered += self._block_n
        self._buffered -= n
        self._delivered += n
        if n == 0:
            return slice_chunk(self._block_template(), 0, 0)
        return take_samples(self._buffer, n)

    def _block_template(self) -> ImuChunk:
        sensors = [PELVIS] + [s for side in self.sides for s in leg_sensors(side)]
        cols = [c for side in self.sides for c in angle_columns(side)]
        e3, e4 = ({s: np.empty((0, k)) for s in sensors} for k in (3, 4))
        return ImuChunk(np.empty(0), e4, {c: np.empty(0) for c in cols}, e3, dict(e3))

    def next(self, n: int) -> tuple[np.ndarray, dict[str, np.ndarray], dict[str, np.ndarray]]:
        """The next ``n`` samples: ``(time_s, quaternions, true_angles)``."""
        c = self.next_imu(n)
        return c.time_s, c.quaternions, c.angles
