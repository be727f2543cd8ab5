"""Gait Variable Score, Gait Profile Score and Movement Analysis Profile (Baker et al. 2009).

Baker R, McGinley JL, Schwartz MH, Beynon S, Rozumalski A, Graham HK, Tirosh O (2009). The
Gait Profile Score and Movement Analysis Profile. Gait Posture 30:265-269.

- GVS of one variable: RMS over the (time-normalised) cycle of the patient's mean curve minus
  the reference mean curve, ``sqrt(mean((x - r)^2))`` over the points.
- GPS: RMS of the GVS, ``sqrt(mean(GVS^2))`` over the variables (not their arithmetic mean).
  Per side over that side's variables; overall over both sides' GVS together.
- MAP: the GVS of each variable, shown against the reference subjects' own GVS (each subject
  against the mean of the others: leave-one-out, :func:`loo_gvs`).

Baker's nine variables are pelvic tilt, obliquity and rotation, hip flexion, abduction and
rotation, knee flexion, ankle dorsiflexion and foot progression. gaitdash measures no pelvic
angles relative to the room nor a foot progression angle, so its GPS uses the five it shares
with every reference (:data:`GPS_VARIABLES`); it is therefore not numerically comparable
with a nine-variable GPS from a laboratory.

Pure numpy: arrays in, numbers out; NaN points of a curve are skipped.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import numpy as np

#: Baker's variables that gaitdash has (angle names without the side), in Baker's order
GPS_VARIABLES = (
    "hip_flexion",
    "hip_abduction",
    "hip_internal_rotation",
    "knee_flexion",
    "ankle_dorsiflexion",
)
#: Baker's variables that gaitdash cannot compute (no room-referenced pelvis, no foot
#: progression angle)
GPS_MISSING = ("pelvic_tilt", "pelvic_obliquity", "pelvic_rotation", "foot_progression")


def gvs(patient, reference) -> float:
    """Gait Variable Score: RMS over the cycle of ``patient - reference`` (same points).

    NaN points (of either curve) are left out; NaN when no point is left.
    """
    d = np.asarray(patient, float) - np.asarray(reference, float)
    if d.ndim != 1:
        raise ValueError("gvs expects two 1-D curves of the same length")
    d = d[np.isfinite(d)]
    return float(np.sqrt(np.mean(d**2))) if d.size else float("nan")


def gps(scores: Iterable[float]) -> float:
    """Gait Profile Score: RMS of the GVS, ``sqrt(mean(GVS^2))`` (NaN scores left out)."""
    v = np.asarray(list(scores), float)
    v = v[np.isfinite(v)]
    return float(np.sqrt(np.mean(v**2))) if v.size else float("nan")


def profile(
    patient: Mapping[str, Mapping[str, np.ndarray]],
    reference: Mapping[str, np.ndarray],
    variables: Iterable[str] = GPS_VARIABLES,
) -> dict:
    """GVS per side and variable, GPS per side and overall.

    ``patient``: ``{side: {variable: mean curve}}``; ``reference``: ``{variable: mean curve}``
    on the same points. Only variables present in the reference and in the side are scored.
    Returns ``{"variables": [...], "gvs": {side: {variable: deg}}, "gps": {side: deg},
    "overall": deg}`` (overall = RMS over every side's GVS).
    """
    used = [v for v in variables if v in reference]
    scores: dict[str, dict[str, float]] = {}
    for side, curves in patient.items():
        s = {v: gvs(curves[v], reference[v]) for v in used if v in curves}
        scores[side] = {v: x for v, x in s.items() if np.isfinite(x)}
    return {
        "variables": used,
        "gvs": scores,
        "gps": {side: gps(s.values()) for side, s in scores.items()},
        "overall": gps(x for s in scores.values() for x in s.values()),
    }


def loo_gvs(curves) -> np.ndarray:
    """Leave-one-out GVS of reference subjects: ``curves`` (n_subjects, n_points) of one
    variable -> (n_subjects,) each subject's GVS against the mean of the other subjects."""
    c = np.asarray(curves, float)
    n = c.shape[0]
    if n < 2:
        raise ValueError("leave-one-out needs at least two subjects")
    others = (c.sum(axis=0, keepdims=True) - c) / (n - 1)
    return np.array([gvs(c[i], others[i]) for i in range(n)])


def summary_stats(values) -> dict:
    """mean, SD (ddof 1), median, quartiles and n of a set of scores (NaN left out)."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    q1, med, q3 = (float(x) for x in np.percentile(v, [25, 50, 75]))
    return {
        "mean": float(v.mean()),
        "sd": float(v.std(ddof=1)) if v.size > 1 else float("nan"),
        "median": med,
        "q1": q1,
        "q3": q3,
        "n": int(v.size),
    }
