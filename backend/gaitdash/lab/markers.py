"""Segment frames from skin markers on bony landmarks (ISB), in gaitdash's body-frame axes.

Pure functions: marker positions in, :class:`scipy.spatial.transform.Rotation` out. Every
position is an ``(n, 3)`` (or ``(3,)``) array in millimetres in any right-handed laboratory
frame; nothing depends on which lab axis is up or which way the subject walks. Used to derive
normal bands from optical data with the project's own joint-coordinate code
(:mod:`gaitdash.core.angles`), so that marker-based and IMU angles share one definition.

The anatomical frames follow the ISB recommendations (Wu et al. 2002, J Biomech 35:543-548;
Wu & Cavanagh 1995) and are returned with the axes of method.md's body frames (Table 1)::

    pelvis       x up, y left, z posterior       (ISB: X anterior, Y up, Z right)
    thigh, shank x up, y posterior, z right      (both legs: z to the subject's right)
    foot         x right, y anterior, z up

- **pelvis**: origin mid-ASIS; the right axis from left to right ASIS; anterior in the plane
  of both ASIS and the mid-PSIS, perpendicular to it; up = their cross product.
- **hip joint centre**: Harrington et al. (2007) regression on pelvic width PW (ASIS to
  ASIS) and depth PD (mid-ASIS to mid-PSIS), in the ISB pelvis frame from mid-ASIS, mm:
  ``x = -0.24 PD - 9.9``, ``y = -0.30 PW - 10.9``, ``z = ±(0.33 PW + 7.3)`` (+ right).
- **femur (thigh)**: long axis from the knee centre (mid-epicondyles) to the hip joint
  centre; the right axis from the epicondyle line, made perpendicular to it.
- **tibia (shank)**: long axis from the ankle centre (mid-malleoli) to the knee centre; the
  right axis from the malleoli (ISB tibia XYZ, with the femoral epicondyles' midpoint for
  the intercondylar point). The bimalleolar axis is externally rotated against the knee's
  (tibial torsion): absolute knee rotation carries it, the standing-referenced one does not.
- **foot**: long axis from the calcaneus to the 2nd metatarsal head; up perpendicular to it
  and to the line from the 1st to the 5th metatarsal head; right = long x up.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from ..core.errors import AnalysisError

#: Harrington et al. 2007 (J Biomech 40:595-602), PW/PD form: coefficients and intercepts, mm
HARRINGTON_2007 = {"x": (-0.24, -9.9), "y": (-0.30, -10.9), "z": (0.33, 7.3)}

HJC_CITATION = (
    "Harrington ME, Zavatsky AB, Lawson SEM, Yuan Z, Theologis TN (2007). Prediction of the "
    "hip joint centre in adults, children, and patients with cerebral palsy based on magnetic "
    "resonance imaging. J Biomech 40:595-602."
)


def _arr(p) -> np.ndarray:
    a = np.asarray(p, dtype=float)
    if a.shape[-1] != 3:
        raise AnalysisError(f"marker positions must have 3 coordinates, got shape {a.shape}")
    return a


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    if np.any(n < 1e-9) or not np.all(np.isfinite(n)):
        raise AnalysisError("coincident or missing markers: a segment axis is undefined")
    return v / n


def _frame(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> Rotation:
    """Rotation whose matrix columns are the (orthonormal) axes x, y, z."""
    return Rotation.from_matrix(np.stack(np.broadcast_arrays(x, y, z), axis=-1))


def _right_sign(side: str) -> float:
    if side not in ("right", "left"):
        raise AnalysisError(f"unknown side '{side}'")
    return 1.0 if side == "right" else -1.0


def pelvis_isb_axes_mm(r_asis_mm, l_asis_mm, r_psis_mm, l_psis_mm):
    """Origin (mid-ASIS, mm) and ISB unit axes (anterior, up, right) of the pelvis."""
    ra, la, rp, lp = (_arr(p) for p in (r_asis_mm, l_asis_mm, r_psis_mm, l_psis_mm))
    origin = 0.5 * (ra + la)
    right = _unit(ra - la)
    back = origin - 0.5 * (rp + lp)  # mid-PSIS -> mid-ASIS: roughly anterior
    anterior = _unit(back - np.sum(back * right, axis=-1, keepdims=True) * right)
    up = np.cross(right, anterior)
    return origin, anterior, up, right


def pelvis_frame(r_asis_mm, l_asis_mm, r_psis_mm, l_psis_mm) -> Rotation:
    """Pelvis body frame (x up, y left, z posterior) from both ASIS and PSIS."""
    _, anterior, up, right = pelvis_isb_axes_mm(r_asis_mm, l_asis_mm, r_psis_mm, l_psis_mm)
    return _frame(up, -right, -anterior)


def hip_joint_centre_mm(side: str, r_asis_mm, l_asis_mm, r_psis_mm, l_psis_mm) -> np.ndarray:
    """Hip joint centre of one side (mm, lab frame): Harrington et al. 2007 regression."""
    s = _right_sign(side)
    ra, la, rp, lp = (_arr(p) for p in (r_asis_mm, l_asis_mm, r_psis_mm, l_psis_mm))
    origin, anterior, up, right = pelvis_isb_axes_mm(ra, la, rp, lp)
    pw = np.linalg.norm(ra - la, axis=-1, keepdims=True)
    pd = np.linalg.norm(origin - 0.5 * (rp + lp), axis=-1, keepdims=True)
    (ax, bx), (ay, by), (az, bz) = (HARRINGTON_2007[k] for k in "xyz")
    return origin + (ax * pd + bx) * anterior + (ay * pw + by) * up + s * (az * pw + bz) * right


def _long_axis_frame(side: str, distal_mm, proximal_mm, lateral_mm, medial_mm) -> Rotation:
    """x from distal to proximal point; z the medial/lateral line (to the right), made
    perpendicular to x; y = z x x (posterior)."""
    s = _right_sign(side)
    x = _unit(_arr(proximal_mm) - _arr(distal_mm))
    ml = s * (_arr(lateral_mm) - _arr(medial_mm))  # to the subject's right on both sides
    z = _unit(ml - np.sum(ml * x, axis=-1, keepdims=True) * x)
    return _frame(x, np.cross(z, x), z)


def knee_centre_mm(lat_epicondyle_mm, med_epicondyle_mm) -> np.ndarray:
    """Knee joint centre: midpoint of the femoral epicondyles (mm)."""
    return 0.5 * (_arr(lat_epicondyle_mm) + _arr(med_epicondyle_mm))


def ankle_centre_mm(lat_malleolus_mm, med_malleolus_mm) -> np.ndarray:
    """Ankle joint centre: midpoint of the malleoli (mm)."""
    return 0.5 * (_arr(lat_malleolus_mm) + _arr(med_malleolus_mm))


def thigh_frame(side: str, hjc_mm, lat_epicondyle_mm, med_epicondyle_mm) -> Rotation:
    """Femur body frame (x up, y posterior, z right) from the HJC and the epicondyles."""
    kjc = knee_centre_mm(lat_epicondyle_mm, med_epicondyle_mm)
    return _long_axis_frame(side, kjc, hjc_mm, lat_epicondyle_mm, med_epicondyle_mm)


def shank_frame(side: str, knee_centre, lat_malleolus_mm, med_malleolus_mm) -> Rotation:
    """Tibia body frame (x up, y posterior, z right): knee centre (mm) and the malleoli."""
    ajc = ankle_centre_mm(lat_malleolus_mm, med_malleolus_mm)
    return _long_axis_frame(side, ajc, knee_centre, lat_malleolus_mm, med_malleolus_mm)


def foot_frame(side: str, calcaneus_mm, met1_mm, met2_mm, met5_mm) -> Rotation:
    """Foot body frame (x right, y anterior, z up): calcaneus, 1st, 2nd and 5th MT heads."""
    s = _right_sign(side)
    y = _unit(_arr(met2_mm) - _arr(calcaneus_mm))
    ml = s * (_arr(met5_mm) - _arr(met1_mm))  # to the right on both sides
    z = _unit(np.cross(ml, y))
    return _frame(np.cross(y, z), y, z)


#: ISB / Van Sint Jan landmark labels (as in Schreiber & Moissenet 2019) per role; {s} = R|L
ISB_LABELS = {
    "asis": "{s}_IAS",
    "psis": "{s}_IPS",
    "lat_epicondyle": "{s}_FLE",
    "med_epicondyle": "{s}_FME",
    "lat_malleolus": "{s}_FAL",
    "med_malleolus": "{s}_TAM",
    "calcaneus": "{s}_FCC",
    "met1": "{s}_FM1",
    "met2": "{s}_FM2",
    "met5": "{s}_FM5",
}


def _m(markers: dict, role: str, side: str) -> np.ndarray:
    label = ISB_LABELS[role].format(s="R" if side == "right" else "L")
    if label not in markers:
        raise AnalysisError(f"marker {label} is missing")
    return _arr(markers[label])


def segment_frames(markers: dict[str, np.ndarray], sides=("right", "left")) -> dict[str, Rotation]:
    """Body frames ``{pelvis, right_thigh, .., left_foot}`` from ISB-labelled markers (mm).

    The keys are the sensor names of :mod:`gaitdash.core.segments`, so the result goes
    straight into :func:`gaitdash.core.angles.leg_angles`.
    """
    pel = [_m(markers, r, s) for r, s in (("asis", "right"), ("asis", "left"))]
    pel += [_m(markers, "psis", "right"), _m(markers, "psis", "left")]
    out = {"pelvis": pelvis_frame(*pel)}
    for side in sides:
        hjc = hip_joint_centre_mm(side, *pel)
        fle, fme = _m(markers, "lat_epicondyle", side), _m(markers, "med_epicondyle", side)
        out[f"{side}_thigh"] = thigh_frame(side, hjc, fle, fme)
        out[f"{side}_shank"] = shank_frame(
            side,
            knee_centre_mm(fle, fme),
            _m(markers, "lat_malleolus", side),
            _m(markers, "med_malleolus", side),
        )
        out[f"{side}_foot"] = foot_frame(
            side, *(_m(markers, r, side) for r in ("calcaneus", "met1", "met2", "met5"))
        )
    return out
