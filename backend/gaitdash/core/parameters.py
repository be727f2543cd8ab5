"""Discrete parameters (paper Table 6) and spatio-temporal parameters per cycle.

Stance is heel strike -> toe off, swing toe off -> next heel strike (method.md):
HFE1/HFE3 max hip flexion in stance/swing, HFE2 max hip extension (min) in stance;
KFE1/KFE3 max knee flexion in stance/swing, KFE2 max knee extension (min) in stance;
AFE1 max plantarflexion (min) in stance, AFE2 max dorsiflexion in stance, AFE3 max
plantarflexion (min) in swing. Degrees; times in seconds.

One reading is ours: KFE1 and AFE1 are searched in the first half of stance (the
loading-response knee flexion peak and plantarflexion), because knee flexion and
plantarflexion grow fast up to toe off, so the extreme over the whole stance would just be
the angle at (detected) toe off; the paper's Table 10 values (KFE1 10-16 deg, AFE1 -1 to
-7 deg) are loading-response values.
"""

from __future__ import annotations

import numpy as np

from .cycles import Cycles

#: The one definition of Table 6: parameter -> (sagittal angle, phase, "max" | "min").
#: Phases: ``stance`` heel strike -> toe off, ``early_stance`` its first half, ``swing`` toe
#: off -> next heel strike. Labels, units and decimals are in :mod:`.catalogue`; the normal
#: ranges of ``services/normative.py`` search the same phases of the normative curves.
TABLE6_DEFINITION: dict[str, tuple[str, str, str]] = {
    "HFE1": ("hip_flexion", "stance", "max"),
    "HFE2": ("hip_flexion", "stance", "min"),
    "HFE3": ("hip_flexion", "swing", "max"),
    "KFE1": ("knee_flexion", "early_stance", "max"),
    "KFE2": ("knee_flexion", "stance", "min"),
    "KFE3": ("knee_flexion", "swing", "max"),
    "AFE1": ("ankle_dorsiflexion", "early_stance", "min"),
    "AFE2": ("ankle_dorsiflexion", "stance", "max"),
    "AFE3": ("ankle_dorsiflexion", "swing", "min"),
}
TABLE6 = tuple(TABLE6_DEFINITION)
_REDUCE = {"max": np.maximum, "min": np.minimum}


def _phase_extreme(values: np.ndarray, lo: np.ndarray, hi: np.ndarray, ufunc) -> np.ndarray:
    """``ufunc.reduce(values[lo_i:hi_i + 1])`` for every (lo_i, hi_i), vectorised by reduceat."""
    if lo.size == 0:
        return np.empty(0)
    # reduceat over [lo, hi+1) pairs: interleave and keep every other result.
    idx = np.empty(2 * lo.size, dtype=np.intp)
    idx[0::2] = lo
    idx[1::2] = hi + 1  # <= values.size: valid in the padded array
    padded = np.append(values, values[-1])
    return ufunc.reduceat(padded, idx)[0::2]


def table6(cycles: Cycles, angles: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Table 6 parameters of accepted cycles of one side, each (n_accepted,) degrees."""
    c = cycles.only_accepted()
    out = {}
    for name, (angle, phase, kind) in TABLE6_DEFINITION.items():
        key = f"{c.side}_{angle}"
        if key not in angles:
            continue
        if phase == "stance":
            lo, hi = c.start_idx, c.toe_off_idx
        elif phase == "early_stance":
            lo, hi = c.start_idx, c.start_idx + (c.toe_off_idx - c.start_idx) // 2
        else:
            lo, hi = c.toe_off_idx, c.end_idx
        out[name] = _phase_extreme(np.asarray(angles[key], float), lo, hi, _REDUCE[kind])
    return out


def spatiotemporal(cycles: Cycles) -> dict[str, np.ndarray]:
    """Stride time (s), stance and swing (% of the cycle) of accepted cycles."""
    c = cycles.only_accepted()
    stride = c.end_s - c.start_s
    stance = 100.0 * (c.toe_off_s - c.start_s) / stride
    return {"stride_time": stride, "stance_percent": stance, "swing_percent": 100.0 - stance}


def step_times(
    cycles: Cycles, other_heel_strikes_s: np.ndarray, max_step_s: float = 1.5
) -> np.ndarray:
    """Time from the other foot's last heel strike to each accepted cycle's heel strike, s.

    NaN where the other foot has no heel strike in the preceding ``max_step_s``.
    """
    c = cycles.only_accepted()
    other = np.sort(np.asarray(other_heel_strikes_s, float))
    j = np.searchsorted(other, c.start_s, side="left") - 1
    prev = np.where(
        j >= 0, other[np.clip(j, 0, max(other.size - 1, 0))] if other.size else np.nan, np.nan
    )
    step = c.start_s - prev
    return np.where((step > 0) & (step <= max_step_s), step, np.nan)


def cadence_steps_per_min(stride_time_s: np.ndarray) -> float:
    """Cadence from stride times: two steps per stride."""
    if stride_time_s.size == 0:
        return float("nan")
    return float(120.0 / np.mean(stride_time_s))


def symmetry_index_percent(right: float, left: float) -> float:
    """Robinson symmetry index 100 (R - L) / (0.5 (R + L)); 0 is perfect symmetry."""
    denom = 0.5 * (right + left)
    if not np.isfinite(denom) or denom == 0:
        return float("nan")
    return float(100.0 * (right - left) / denom)


def mean_sd(values: np.ndarray) -> tuple[float, float]:
    """Mean and sample SD (ddof=1) of a 1-D array; NaN when undefined."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return float("nan"), float("nan")
    return float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else float("nan")
