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

from .errors import AnalysisError
from .recording import Recording
from .rotations import axis_angle, to_wxyz
from .segments import PELVIS, SIDES, angle_columns, leg_sensors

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


def body_orientations_from_angles(
    pelvis_anatomical: Rotation, angles: dict[str, np.ndarray], sides=SIDES
) -> dict[str, Rotation]:
    """Body-frame orientations (Table 1 frames) of every segment from pelvis pose and angles."""
    out = {PELVIS: pelvis_anatomical * BODY_FROM_ANATOMICAL["pelvis"]}
    for side in sides:
        columns = angle_columns(side)
        col = {"hip": columns[0:3], "knee": columns[3:6], "ankle": columns[6:9]}
        prox = pelvis_anatomical
        for joint, sensor in zip(("hip", "knee", "ankle"), leg_sensors(side), strict=True):
            prox = prox * joint_rotation(joint, side, *(angles[c] for c in col[joint]))
            out[sensor] = prox * BODY_FROM_ANATOMICAL[_segment(sensor)]
    return out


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


# --- the walk -------------------------------------------------------------------------------
@dataclass(frozen=True)
class SimulationSettings:
    """What to simulate. Times in seconds, rates in Hz, angles in degrees."""

    duration_s: float = 60.0
    sample_rate_hz: float = 100.0
    standing_s: float = 5.0  #: still calibration posture at the start
    preset: str = "normal"
    stride_time_s: float | None = None  #: None: the preset's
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


@dataclass(frozen=True)
class SimulatedWalk:
    """Simulated samples and their ground truth."""

    time_s: np.ndarray
    quaternions: dict[str, np.ndarray]  #: sensor -> (n, 4) scalar-first, sensor to global
    angles: dict[str, np.ndarray]  #: true joint angles, deg, method.md column names
    events: dict[str, dict[str, np.ndarray]]  #: side -> heel_strike / toe_off -> times, s
    mountings: dict[str, Rotation]  #: sensor -> sensor frame in body frame
    walking: np.ndarray  #: (n,) 0..1 walking amplitude (0 standing)
    settings: SimulationSettings
    pattern: GaitPattern = field(repr=False)

    def recording(self) -> Recording:
        """The samples as a :class:`Recording` (what the CSV contract holds)."""
        meta = {
            "sample_rate_hz": f"{self.settings.sample_rate_hz:g}",
            "source": (
                f"gaitdash simulator, preset {self.settings.preset}, seed {self.settings.seed}"
            ),
        }
        return Recording(self.time_s, dict(self.quaternions), {}, meta)


def heading_profile_deg(t: np.ndarray, heading_deg: float, turns) -> np.ndarray:
    """Walking direction over time, deg: ``heading_deg`` plus each turn's smoothstep change
    of ``angle_deg`` from ``start_s`` over ``duration_s`` (``turns`` of the settings)."""
    h = np.full(np.shape(t), float(heading_deg))
    for start_s, angle_deg, duration_s in turns:
        if duration_s <= 0:
            raise AnalysisError("a turn's duration must be positive")
        x = np.clip((t - start_s) / duration_s, 0, 1)
        h += angle_deg * x * x * (3 - 2 * x)
    return h


def _envelope(t: np.ndarray, bouts, ramp_s: float) -> np.ndarray:
    env = np.zeros_like(t)
    for start, end in bouts:
        up = np.clip((t - start) / ramp_s, 0, 1)
        down = np.clip((end - t) / ramp_s, 0, 1)
        x = np.minimum(up, down)
        env = np.maximum(env, x * x * (3 - 2 * x))  # smoothstep
    return env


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


def _pose(
    pattern: GaitPattern,
    coef: dict,
    phase_r: np.ndarray,
    env: np.ndarray,
    heading_rad: float | np.ndarray,
    sides,
) -> tuple[dict[str, np.ndarray], dict[str, Rotation]]:
    """True joint angles (deg) and segment body frames for right-leg phases and amplitudes."""
    phases = {"right": phase_r, "left": phase_r + 0.5}
    angles: dict[str, np.ndarray] = {}
    for side in sides:
        for col in angle_columns(side):
            angles[col] = env * _eval_fourier(coef[col], pattern.curve_phase(side, phases[side]))
    tilt, obl, rot = (
        env * _eval_fourier(coef[k], pattern.curve_phase("right", phase_r))
        for k in ("pelvis_tilt", "pelvis_obliquity", "pelvis_rotation")
    )
    heading = axis_angle([0, 0, 1], np.broadcast_to(heading_rad, phase_r.shape))
    # Pelvis in the world: anterior tilt about -E, right side up about -N, right forward about U.
    pelvis_anat = heading * Rotation.from_euler(
        "XYZ", np.column_stack([-tilt, -obl, rot]), degrees=True
    )
    return angles, body_orientations_from_angles(pelvis_anat, angles, sides)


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


def simulate_walk(settings: SimulationSettings | None = None, **overrides) -> SimulatedWalk:
    """Simulate a standing calibration followed by walking; see :class:`SimulationSettings`."""
    cfg = settings or SimulationSettings()
    if overrides:
        cfg = SimulationSettings(**{**cfg.__dict__, **overrides})
    if not 10 <= cfg.sample_rate_hz <= 2000:
        raise AnalysisError("sample rate must be between 10 and 2000 Hz")
    if cfg.duration_s <= 0:
        raise AnalysisError("duration must be positive")
    rng = np.random.default_rng(cfg.seed)
    pattern = gait_pattern(cfg.preset)
    coef = pattern.coefficients()
    stride = cfg.stride_time_s or pattern.stride_time_s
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
    k = np.clip(np.searchsorted(hs, t, side="right") - 1, 0, n_strides - 1)
    phase_r = np.where(t >= t0, k + (t - hs[k]) / durations[k], (t - t0) / stride)
    phases = {"right": phase_r, "left": phase_r + 0.5}
    if not 0 <= cfg.stride_time_cv < 0.25:
        raise AnalysisError("stride-time variability must be between 0 and 0.25")

    # 2.-3. Joint angles (walking amplitude x typical curves), segment body frames, mountings.
    heading = np.radians(heading_profile_deg(t, cfg.heading_deg, cfg.turns))
    angles, body = _pose(pattern, coef, phase_r, env, heading, cfg.sides)
    mountings = _mountings(cfg.mountings, rng)
    quats = {}
    for sensor, r in body.items():
        imu = r * mountings[sensor]
        noise = _coloured_noise(rng, n, np.radians(cfg.noise_deg), cfg.sample_rate_hz)
        if cfg.noise_deg > 0:
            imu = imu * Rotation.from_rotvec(noise)
        if cfg.heading_drift_deg_per_min:
            rate = rng.uniform(-1, 1) * np.radians(cfg.heading_drift_deg_per_min) / 60.0
            imu = axis_angle([0, 0, 1], rate * t) * imu
        q = to_wxyz(imu)
        flip = rng.random(n) < 0.2  # drawn either way: the same seed gives the same walk
        if cfg.sign_flips:
            q = q * np.where(flip, -1.0, 1.0)[:, None]
        quats[sensor] = q

    # 4. Truth events where walking is fully established (or as established as asked).
    events = {}
    for side in cfg.sides:
        ph = phases[side]
        full = env >= min(cfg.truth_min_amplitude, 1.0) - 1e-12
        ev = {}
        for name, frac in (("heel_strike", 0.0), ("toe_off", pattern.toe_off_fraction[side])):
            x = ph - frac
            idx = np.flatnonzero(np.floor(x[1:]) > np.floor(x[:-1]))
            # interpolate the crossing time between samples
            target = np.floor(x[idx + 1])
            tc = t[idx] + (target - x[idx]) / (x[idx + 1] - x[idx]) * (t[idx + 1] - t[idx])
            ev[name] = tc[full[idx] & full[idx + 1]]
        events[side] = ev
    return SimulatedWalk(t, quats, angles, events, mountings, env, cfg, pattern)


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
    walking (the amplitude ramps over ``ramp_s``); :meth:`next` returns the following
    ``n`` samples. Times in seconds from the stream's start; angles in degrees.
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
    ):
        if not 10 <= sample_rate_hz <= 2000:
            raise AnalysisError("sample rate must be between 10 and 2000 Hz")
        self.sample_rate_hz = float(sample_rate_hz)
        self.pattern = gait_pattern(preset)
        self._coef = self.pattern.coefficients()
        self.stride_time_s = stride_time_s or self.pattern.stride_time_s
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
        self.walking = False
        self._k = 0  # next sample index
        self._phase = 0.0  # right-leg phase (cycles)
        self._stride = self._draw_stride()
        self._amp_lin = 0.0  # linear ramp state, 0..1

    def _draw_stride(self) -> float:
        d = self.stride_time_s * (1 + self.stride_time_cv * self._rng.standard_normal())
        return float(np.clip(d, 0.5 * self.stride_time_s, 1.5 * self.stride_time_s))

    @property
    def time_s(self) -> float:
        """Time of the next sample."""
        return self._k / self.sample_rate_hz

    def next_imu(self, n: int) -> ImuChunk:
        """The next ``n`` samples with gyroscope and accelerometer (:class:`ImuChunk`)."""
        t, quats, angles = self._next_orientation(n)
        gyro, acc = {}, {}
        for sensor, q in quats.items():
            r = Rotation.from_quat(q, scalar_first=True)
            acc[sensor] = r.inv().apply([0.0, 0.0, 9.81])
            w = np.zeros((n, 3))
            if n > 1:
                w[1:] = (r[:-1].inv() * r[1:]).as_rotvec() * self.sample_rate_hz
                w[0] = w[1]
            gyro[sensor] = w
        return ImuChunk(t, quats, angles, gyro, acc)

    def next(self, n: int) -> tuple[np.ndarray, dict[str, np.ndarray], dict[str, np.ndarray]]:
        """The next ``n`` samples: ``(time_s, quaternions, true_angles)``."""
        return self._next_orientation(n)

    def _next_orientation(self, n: int):
        dt = 1.0 / self.sample_rate_hz
        t = (self._k + np.arange(n)) * dt
        # amplitude: linear ramp towards the target, smoothstep-shaped
        target = 1.0 if self.walking else 0.0
        step = dt / self.ramp_s * (1 if target > self._amp_lin else -1)
        lin = np.clip(self._amp_lin + step * np.arange(1, n + 1), 0, 1)
        lin = np.minimum(lin, target) if target > self._amp_lin else np.maximum(lin, target)
        self._amp_lin = float(lin[-1]) if n else self._amp_lin
        env = lin * lin * (3 - 2 * lin)
        # phase advances while walking at the current stride's rate; new stride at each HS
        phase = np.empty(n)
        i = 0
        while i < n:  # a loop over strides within the chunk, not over samples
            rate = dt / self._stride
            rest = n - i
            ph = self._phase + rate * np.arange(1, rest + 1)
            cross = np.flatnonzero(np.floor(ph) > np.floor(self._phase))
            j = rest if cross.size == 0 else int(cross[0]) + 1
            phase[i : i + j] = ph[:j]
            self._phase = float(ph[j - 1])
            i += j
            if cross.size:
                self._stride = self._draw_stride()
        angles, body = _pose(self.pattern, self._coef, phase, env, 0.0, self.sides)
        quats = {}
        for sensor, r in body.items():
            imu = r * self.mountings[sensor]
            if self.noise_deg > 0:
                imu = imu * Rotation.from_rotvec(
                    self._rng.normal(0, np.radians(self.noise_deg), (n, 3))
                )
            if self._drift[sensor]:
                imu = axis_angle([0, 0, 1], self._drift[sensor] * t) * imu
            quats[sensor] = to_wxyz(imu)
        self._k += n
        return t, quats, angles
