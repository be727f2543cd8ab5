"""Walking patterns: per-side joint-angle curves over the gait cycle, timing and presets.

Typical curves: mean joint angles of typically developing children at free walking speed,
Schwartz, Rozumalski & Trost (2008) J Biomech 41:1639-50, as distributed by biomechZoo
(Apache-2.0), 0..98 % in 2 % steps; hip flexion is shifted by the mean pelvic tilt so that
the standing calibration pose (all angles 0) matches IMU-referenced angles. Frontal-plane
signs are turned to abduction-positive. Ankle eversion and ankle rotation are not in that
data set and are small hand-made curves. The presets (``normal``, ``stiff_knee``,
``crouch``) change them; the walk reads them through Fourier coefficients.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...core.errors import AnalysisError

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
