"""Ground truth of the simulated strides: length, speed and foot clearance.

:func:`stride_truth` measures each stride on the true positions; the stride length a
preset's legs make (:func:`kinematic_stride_length_m`) sets the stride time when a walking
speed is asked for. Metres and seconds.
"""

from __future__ import annotations

import numpy as np

from .body import body_dimensions
from .motion import _drive_pelvis, _motion, _Support
from .patterns import GaitPattern, gait_pattern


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
