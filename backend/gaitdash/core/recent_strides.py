"""The last strides of a walk in progress, from a foot sensor's recent samples (live display).

:func:`last_strides` runs the foot trajectory of :func:`~gaitdash.core.trajectory.foot_trajectory`
(zero-velocity aided, drift removed between stances) over a bounded window of one foot's
gyroscope and accelerometer samples, and takes each pair of consecutive stance (foot still)
phases as one stride: stride length is the horizontal displacement between them, stride time
the time between their starts (foot flat shortly after each heel strike), speed their ratio.
A stride leaving a stance that the window cuts, or a standing one (gait initiation), is left
out: its start-to-start time would count the time stood.
The trial's analysis after Stop, which cuts strides at the detected heel strikes, remains the
reference; this estimate needs no calibration, gait events or cycle checks, so it is for the
screen only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import AnalysisError
from .recording import GAP_S
from .trajectory import TrajectorySettings, foot_trajectory, true_runs

#: a "stride" longer than this (s) is a pause, not a stride
MAX_STRIDE_S = 2.5
#: a stride shorter than this (m) is shuffling on the spot, not walking
MIN_STRIDE_M = 0.1
#: a foot whose angular rate never reaches this (rad/s) did not swing (a walking foot: 5-10)
MIN_SWING_RAD_S = 1.0
#: a stance this many times the window's median stance is standing: the stride that leaves
#: it is gait initiation, whose start-to-start time includes the time stood
STANDING_STANCE_FACTOR = 2.0
#: stances closer than this (s), or than this fraction of the window's median swing, are
#: one: the foot moved without swinging (a twitch while standing, a shuffle into the walk)
MIN_SWING_S = 0.15
MIN_SWING_FRACTION = 0.5


@dataclass(frozen=True)
class RecentStrides:
    """Mean stride length (m), speed (m/s) and stride time (s) of the last ``n`` strides
    (NaN when ``n`` is 0), the strides' end time (s, on the samples' clock)."""

    n: int
    stride_length_m: float
    speed_m_s: float
    stride_time_s: float
    end_s: float

    def to_dict(self) -> dict:
        def num(x: float, nd: int) -> float | None:
            return round(float(x), nd) if np.isfinite(x) else None

        return {
            "n": self.n,
            "stride_length_m": num(self.stride_length_m, 3),
            "speed_m_s": num(self.speed_m_s, 3),
            "stride_time_s": num(self.stride_time_s, 3),
        }


NONE = RecentStrides(0, float("nan"), float("nan"), float("nan"), float("nan"))


def last_strides(
    time_s: np.ndarray,
    gyro_rad_s: np.ndarray,
    acc_m_s2: np.ndarray,
    n_last: int = 3,
    settings: TrajectorySettings | None = None,
) -> RecentStrides:
    """The last ``n_last`` strides of one foot in the samples given (see the module
    docstring). ``gyro_rad_s`` (n, 3) rad/s and ``acc_m_s2`` (n, 3) m/s², sensor frame; rows
    with a missing value are left out (a pause when longer than the recording gap). Returns
    :data:`NONE` (n = 0) when the window holds no complete stride."""
    t = np.asarray(time_s, float)
    g = np.asarray(gyro_rad_s, float)
    a = np.asarray(acc_m_s2, float)
    ok = np.isfinite(g).all(axis=1) & np.isfinite(a).all(axis=1) & np.isfinite(t)
    t, g, a = t[ok], g[ok], a[ok]
    if t.size < 20 or np.max(np.linalg.norm(g, axis=1)) < MIN_SWING_RAD_S:
        return NONE  # the foot never swung: standing
    try:
        with np.errstate(invalid="ignore", divide="ignore"):  # the pitch of a still foot
            tr = foot_trajectory(t, g, a, settings=settings)
    except AnalysisError:
        return NONE
    st = tr.stance & tr.valid
    runs = true_runs(st)
    starts, ends = runs[:, 0], runs[:, 1] - 1
    if starts.size > 1:
        swing_s = t[starts[1:]] - t[ends[:-1]]
        twitch = swing_s < max(MIN_SWING_S, MIN_SWING_FRACTION * float(np.median(swing_s)))
        starts = starts[np.concatenate([[True], ~twitch])]
        ends = ends[np.concatenate([~twitch, [True]])]
    if starts.size < 2:
        return NONE
    mid = (starts + ends) // 2  # the position is constant within a stance
    p = tr.position_m[mid]
    length = np.hypot(*(p[1:, :2] - p[:-1, :2]).T)
    dt = t[starts[1:]] - t[starts[:-1]]
    gap_at = np.flatnonzero(np.diff(t) > GAP_S)
    same_run = np.searchsorted(gap_at, starts[:-1]) == np.searchsorted(gap_at, starts[1:])
    # a stride that leaves a stance cut by the window's (or a run's) first sample, or a
    # standing one, has no true start: its start-to-start time is not a stride time
    run_first = np.concatenate([[0], gap_at + 1])
    cut = np.isin(starts[:-1], run_first)
    stance_s = t[ends] - t[starts]
    typical = np.median(stance_s[1:-1]) if stance_s.size > 2 else np.inf
    standing = stance_s[:-1] > STANDING_STANCE_FACTOR * typical
    good = (
        same_run
        & ~cut
        & ~standing
        & (dt <= MAX_STRIDE_S)
        & (length >= MIN_STRIDE_M)
        & np.isfinite(length)
    )
    idx = np.flatnonzero(good)[-n_last:]
    if idx.size == 0:
        return NONE
    return RecentStrides(
        int(idx.size),
        float(np.mean(length[idx])),
        float(np.sum(length[idx]) / np.sum(dt[idx])),
        float(np.mean(dt[idx])),
        float(t[starts[idx[-1] + 1]]),
    )


__all__ = ["NONE", "RecentStrides", "last_strides"]
