"""Pooling the gait cycles of several walks of one visit (pure numpy).

A visit is several walks; each walk's analysis keeps its candidate cycles
(:func:`cycle_records`: times, verdict, the cycle's time-normalised curves, its
parameters). The visit's analysis pools the accepted cycles of the walks the clinician
chose, per side, and takes mean and SD over the pooled cycles: every cycle weighs the same,
whichever walk it comes from (not a mean of the walks' means).

- curves: :func:`pool_curves`, mean and sample SD (ddof 1) per point over the pooled
  cycles, as :func:`gaitdash.core.cycles.mean_sd` does for one walk;
- parameters: :func:`pool_side`, mean and sample SD per catalogue parameter over the
  pooled cycles that have it; cadence as for one walk: 120 / the mean pooled stride time,
  SD of 120 / stride time;
- symmetry: the Robinson index of the pooled means (:func:`.analysis.symmetry_of`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from .analysis import GaitAnalysis, side_parameter_ids, symmetry_of
from .cycles import N_POINTS, mean_sd, normalise
from .parameters import TABLE6, cadence_steps_per_min
from .parameters import mean_sd as param_mean_sd
from .segments import angle_columns
from .summary import AnalysisSummary, MeanSD, Rejection, SideSummary

__all__ = [
    "DIFFERS_RATIO",
    "cycle_records",
    "pool_curves",
    "pool_side",
    "pooled_summary",
    "trial_differences",
]

_CADENCE = "cadence_steps_per_min"


def cycle_records(result: GaitAnalysis) -> list[dict[str, Any]]:
    """Every candidate cycle of an analysis, per side in order: ``{side, cycle_index,
    start_s, end_s, accepted, reason, angles, curves, parameters}``.

    ``angles`` are the angle names without the side (``hip_flexion``..), ``curves`` the
    (len(angles), 101) time-normalised angles of the cycle in degrees (the same resampling
    as the walk's own curves); ``parameters`` the accepted cycle's Table 6 and
    spatio-temporal values by catalogue id (None where the cycle has none; empty for a
    rejected cycle).
    """
    out: list[dict[str, Any]] = []
    for side, r in result.sides.items():
        cols = [c for c in angle_columns(side) if c in result.angles]
        c = r.cycles
        curves = np.stack(
            [
                normalise(result.time_s, result.angles[col], c.start_s, c.end_s, N_POINTS)
                for col in cols
            ],
            axis=1,
        )  # (n_cycles, n_angles, 101)
        accepted_at = {int(i): k for k, i in enumerate(np.flatnonzero(c.accepted))}
        values = {pid: np.asarray(r.per_cycle(pid), float) for pid in side_parameter_ids(r)}
        for i in range(c.reason.size):
            k = accepted_at.get(i)
            params = (
                {}
                if k is None
                else {
                    pid: (float(v[k]) if np.isfinite(v[k]) else None) for pid, v in values.items()
                }
            )
            out.append(
                {
                    "side": side,
                    "cycle_index": i,
                    "start_s": float(c.start_s[i]),
                    "end_s": float(c.end_s[i]),
                    "accepted": k is not None,
                    "reason": str(c.reason[i]),
                    "angles": [col[len(side) + 1 :] for col in cols],
                    "curves": curves[i],
                    "parameters": params,
                }
            )
    return out


def pool_curves(cycles: Sequence[Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    """Mean and SD (ddof 1) per point over the given cycles, per angle:
    ``{angle: {"mean": (101,), "sd": (101,), "n": cycles}}``. An angle missing from some
    cycles is pooled over those that have it."""
    by_angle: dict[str, list[np.ndarray]] = {}
    for c in cycles:
        for name, row in zip(c["angles"], np.asarray(c["curves"], float), strict=True):
            by_angle.setdefault(name, []).append(row)
    out = {}
    for name, rows in by_angle.items():
        m, s = mean_sd(np.vstack(rows))
        out[name] = {"mean": m, "sd": s, "n": len(rows)}
    return out


def _values(cycles: Iterable[Mapping[str, Any]], pid: str) -> np.ndarray:
    v = [c["parameters"].get(pid) for c in cycles]
    return np.asarray([np.nan if x is None else x for x in v], float)


def pool_side(
    cycles: Sequence[Mapping[str, Any]],
) -> tuple[dict[str, MeanSD], dict[str, MeanSD], dict[str, int]]:
    """Table 6 and spatio-temporal parameters over one side's pooled accepted cycles:
    ``(table6, spatiotemporal, n)`` with :class:`MeanSD` per catalogue id and ``n`` the
    cycles each value is taken over (cycles without the value are left out)."""
    ids = list(dict.fromkeys(pid for c in cycles for pid in c["parameters"]))
    table6: dict[str, MeanSD] = {}
    st: dict[str, MeanSD] = {}
    n: dict[str, int] = {}
    for pid in ids:
        v = _values(cycles, pid)
        ok = v[np.isfinite(v)]
        m, s = param_mean_sd(ok)
        n[pid] = int(ok.size)
        msd = MeanSD(_num(m), _num(s))
        (table6 if pid in TABLE6 else st)[pid] = msd
    if _CADENCE in st:  # the overall value, as for one walk: 120 / the mean stride time
        stride = _values(cycles, "stride_time_s")
        stride = stride[np.isfinite(stride)]
        st[_CADENCE] = MeanSD(_num(cadence_steps_per_min(stride)), st[_CADENCE].sd)
    return {k: table6[k] for k in TABLE6 if k in table6}, st, n


def _num(x: float) -> float | None:
    x = float(x)
    return round(x, 6) if np.isfinite(x) else None


def pooled_summary(
    accepted: Mapping[str, Sequence[Mapping[str, Any]]],
    rejected: Mapping[str, Sequence[Mapping[str, Any]]],
) -> tuple[AnalysisSummary, dict[str, dict[str, int]]]:
    """The typed summary of pooled cycles: per side the accepted cycles' parameters
    (:func:`pool_side`) and the rejected cycles (count and reasons), and the symmetry
    indices of the pooled means. Returns the summary and ``{side: {id: n}}``."""
    sides: dict[str, SideSummary] = {}
    counts: dict[str, dict[str, int]] = {}
    for side in ("right", "left"):
        acc, rej = list(accepted.get(side, ())), list(rejected.get(side, ()))
        if not acc and not rej:
            continue
        t6, st, n = pool_side(acc)
        sides[side] = SideSummary(
            cycles=len(acc),
            rejected_cycles=len(rej),
            table6=t6,
            spatiotemporal=st,
            rejections=tuple(
                Rejection(_num(c["start_s"]), _num(c["end_s"]), str(c.get("reason") or ""))
                for c in rej
            ),
        )
        counts[side] = n
    return AnalysisSummary(sides, symmetry_of(sides)), counts


def stance_percent(cycles: Sequence[Mapping[str, Any]]) -> float | None:
    """Mean stance (% of the cycle) of pooled cycles: where the charts draw toe off."""
    v = _values(cycles, "stance_percent")
    v = v[np.isfinite(v)]
    return round(float(v.mean()), 3) if v.size else None


#: a walk "differs from the other walks" of its condition when, for some angle, the RMS over
#: the cycle of (its mean curve - the other walks' pooled mean) exceeds this many times the
#: other walks' cycle-to-cycle SD (RMS over the cycle). Simulated evidence (docs/visit.md):
#: normal walks of different seeds 0.26-0.47, a stiff-knee walk among them 22.6, crouch 38.6.
DIFFERS_RATIO = 2.0
#: the spread is taken as at least this (degrees): below it a difference of curves is not
#: clinically meaningful, and the simulator's cycles (SD ~0.3°) would otherwise flag 1°
DIFFERS_MIN_SD_DEG = 1.0


def trial_differences(
    trials: Mapping[Any, Sequence[Mapping[str, Any]]],
) -> dict[Any, dict[str, Any]]:
    """How far each walk's mean curves lie from the other walks of its pool.

    ``trials``: trial key -> its accepted cycles (:func:`cycle_records` rows, with ``side``,
    ``angles`` and ``curves``). For each walk, side and angle: ``D`` = RMS over the 101
    points of (the walk's mean curve - the pooled mean of the *other* walks' cycles), ``S``
    = RMS over the points of the other walks' pooled per-point SD (ddof 1), at least
    :data:`DIFFERS_MIN_SD_DEG`; the ratio ``D / S``. The walk's figure is its largest ratio:
    ``{ratio, side, angle, rms_deg, sd_deg, differs}`` with ``differs`` when the ratio
    exceeds :data:`DIFFERS_RATIO`. Needs two walks (with two, both get the same ratio: they
    differ from each other) and two cycles of the others; walks without give nothing.
    """
    keys = list(trials)
    out: dict[Any, dict[str, Any]] = {}
    if len(keys) < 2:
        return out
    # walk -> (side, angle) -> (n_cycles, 101)
    rows: dict[Any, dict[tuple[str, str], list[np.ndarray]]] = {}
    for k in keys:
        d: dict[tuple[str, str], list[np.ndarray]] = {}
        for c in trials[k]:
            for name, row in zip(c["angles"], np.asarray(c["curves"], float), strict=True):
                d.setdefault((str(c["side"]), str(name)), []).append(row)
        rows[k] = d
    for k in keys:
        best: dict[str, Any] | None = None
        for key, mine in rows[k].items():
            others = [r for o in keys if o != k for r in rows[o].get(key, ())]
            if len(others) < 2:
                continue
            other = np.vstack(others)
            m = np.nanmean(np.vstack(mine), axis=0) - np.nanmean(other, axis=0)
            rms = float(np.sqrt(np.nanmean(m**2)))
            sd = float(np.sqrt(np.nanmean(np.nanvar(other, axis=0, ddof=1))))
            if not (np.isfinite(rms) and np.isfinite(sd)):
                continue
            ratio = rms / max(sd, DIFFERS_MIN_SD_DEG)
            if best is None or ratio > best["ratio"]:
                best = {
                    "ratio": round(ratio, 3),
                    "side": key[0],
                    "angle": key[1],
                    "rms_deg": round(rms, 3),
                    "sd_deg": round(sd, 3),
                }
        if best is not None:
            best["differs"] = best["ratio"] > DIFFERS_RATIO
            out[k] = best
    return out
