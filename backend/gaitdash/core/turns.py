"""Turns from the rotation about the vertical (pelvis yaw).

The approach of El-Gohary et al. 2014 (as in mobgap's and gaitmap's turn detection), our
own code:

1. Heading rate, deg/s, left (counter-clockwise seen from above) positive: the global-z
   component of the angular velocity (:func:`vertical_rate_dps`). With the pelvis's measured
   gyroscope and its orientation the sensor-frame gyro is rotated into the global frame;
   with the orientation alone its angular velocity is derived (Eq. 9) and rotated likewise;
   with a gyroscope and an accelerometer but no orientation (the mobgap lower-back data) the
   gyro is projected on the direction of gravity (the low-passed acceleration). Without a
   pelvis sensor the feet's heading rates are averaged (:func:`recording_turns`).
2. A zero-phase low-pass at ``lowpass_hz`` (0.5 Hz) removes the pelvis's and feet's
   rotation within each stride and keeps the turn.
3. Candidate turns: runs where the filtered rate keeps one sign and stays above
   ``edge_dps``, holding a peak above ``min_peak_dps``. Runs of the same sign closer than
   ``merge_gap_s`` are merged.
4. Each run's angle is the integral of the filtered rate over it; runs shorter than
   ``min_duration_s``, longer than ``max_duration_s``, or turning less than
   ``min_angle_deg`` (or more than ``max_angle_deg``) are dropped.

Validation: ``bench/validate_turns.py`` on the mobgap example (lower-back IMU, optical
reference turns), ``tests/core/test_turns.py``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import AnalysisError
from .events import continuous_runs, lowpass
from .recording import GAP_S, Recording
from .rotations import body_angular_velocity, from_wxyz
from .segments import PELVIS, SIDES

#: cut-off (Hz) of the low-pass that finds the direction of gravity in an accelerometer
GRAVITY_LOWPASS_HZ = 0.2


@dataclass(frozen=True)
class TurnSettings:
    """How turns are found. Rates in deg/s, times in s, angles in degrees."""

    lowpass_hz: float = 0.5  #: low-pass of the heading rate
    min_peak_dps: float = 15.0  #: a turn's filtered heading rate peaks above this
    edge_dps: float = 5.0  #: a turn starts and ends where the filtered rate crosses this
    merge_gap_s: float = 0.05  #: same-sign runs closer than this are one turn
    min_duration_s: float = 0.5
    max_duration_s: float = 10.0
    min_angle_deg: float = 45.0
    max_angle_deg: float = float("inf")
    max_gap_s: float = GAP_S  #: pauses longer than this split the signal


@dataclass(frozen=True)
class Turn:
    """One turn: start and end (s, the recording's clock) and signed angle (deg, left +)."""

    start_s: float
    end_s: float
    angle_deg: float

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s


def vertical_rate_dps(
    time_s: np.ndarray,
    gyro_rad_s: np.ndarray | None = None,
    orientation=None,
    acc: np.ndarray | None = None,
) -> np.ndarray:
    """Angular velocity about the global vertical, deg/s, left (counter-clockwise) positive.

    ``gyro_rad_s`` (n, 3) sensor frame; ``orientation`` a Rotation or (n, 4) scalar-first
    sensor-to-global quaternions; ``acc`` (n, 3) sensor frame, any unit. Uses, in order of
    preference: gyro and orientation; orientation alone (differentiated); gyro and acc
    (gyro projected on the low-passed acceleration, which points up when still).
    """
    t = np.asarray(time_s, dtype=float)
    rot = None
    if orientation is not None:
        rot = orientation if not isinstance(orientation, np.ndarray) else from_wxyz(orientation)
    if gyro_rad_s is not None:
        g = np.asarray(gyro_rad_s, dtype=float)
        if g.shape != (t.size, 3):
            raise AnalysisError(f"expected {t.size} x 3 angular velocities, got {g.shape}")
    else:
        g = None
    if rot is not None:
        w_body = g if g is not None else body_angular_velocity(rot, t)
        return np.degrees(rot.apply(w_body)[:, 2])
    if g is not None and acc is not None:
        a = np.asarray(acc, dtype=float)
        if a.shape != (t.size, 3):
            raise AnalysisError(f"expected {t.size} x 3 accelerations, got {a.shape}")
        up = np.empty_like(a)
        for seg in continuous_runs(t):
            sampling_rate_hz = 1.0 / np.median(np.diff(t[seg])) if t[seg].size > 1 else 1.0
            up[seg] = np.column_stack(
                [lowpass(a[seg, k], sampling_rate_hz, GRAVITY_LOWPASS_HZ) for k in range(3)]
            )
        up /= np.maximum(np.linalg.norm(up, axis=1, keepdims=True), 1e-12)
        return np.degrees(np.einsum("ij,ij->i", g, up))
    raise AnalysisError(
        "the vertical rotation needs an orientation, or a gyroscope and an accelerometer"
    )


def detect_turns(
    heading_rate_dps: np.ndarray, time_s: np.ndarray, settings: TurnSettings | None = None
) -> list[Turn]:
    """Turns in a heading rate (deg/s, left positive) sampled at ``time_s`` (steps 2-4)."""
    cfg = settings or TurnSettings()
    t = np.asarray(time_s, dtype=float)
    w_all = np.asarray(heading_rate_dps, dtype=float)
    if t.ndim != 1 or t.shape != w_all.shape:
        raise AnalysisError("heading rate and time must have the same length")
    turns: list[Turn] = []
    for seg in continuous_runs(t, cfg.max_gap_s):
        ts = t[seg]
        if ts.size < 10:
            continue
        sampling_rate_hz = 1.0 / np.median(np.diff(ts))
        w = lowpass(w_all[seg], sampling_rate_hz, cfg.lowpass_hz)
        turns.extend(_turns_in(w, ts, cfg))
    return turns


def _turns_in(w: np.ndarray, t: np.ndarray, cfg: TurnSettings) -> list[Turn]:
    """Steps 3-4 on one continuous, filtered segment."""
    sign = np.sign(w) * (np.abs(w) > cfg.edge_dps)
    # runs of constant, non-zero sign: [start, stop) sample indices
    change = np.flatnonzero(np.diff(sign) != 0) + 1
    bounds = np.concatenate([[0], change, [w.size]])
    starts, stops = bounds[:-1], bounds[1:]
    run_sign = sign[starts]
    keep = run_sign != 0
    starts, stops, run_sign = starts[keep], stops[keep], run_sign[keep]
    if starts.size == 0:
        return []
    # merge same-sign runs separated by a short dip below the edge
    dt = float(np.median(np.diff(t)))
    gap_s = (starts[1:] - stops[:-1]) * dt
    join = (gap_s <= cfg.merge_gap_s) & (run_sign[1:] == run_sign[:-1])
    # every run that does not join its predecessor starts a new turn
    first = np.concatenate([[True], ~join])
    g_start = starts[first]
    g_stop = np.maximum.reduceat(stops, np.flatnonzero(first))
    g_sign = run_sign[first]
    # peak |rate| of each turn: the even entries of a reduceat over [start, stop) pairs
    ext = np.append(np.abs(w), 0.0)
    peak = np.maximum.reduceat(ext, np.column_stack([g_start, g_stop]).ravel())[::2]
    # angle: trapezoidal integral of the filtered rate over the turn
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) * np.diff(t))])
    last = np.minimum(g_stop, w.size) - 1
    angle = cum[last] - cum[g_start]
    start_s, end_s = t[g_start], t[last]
    dur = end_s - start_s
    ok = (
        (peak >= cfg.min_peak_dps)
        & (dur >= cfg.min_duration_s)
        & (dur <= cfg.max_duration_s)
        & (np.abs(angle) >= cfg.min_angle_deg)
        & (np.abs(angle) <= cfg.max_angle_deg)
        & (np.sign(angle) == g_sign)
    )
    return [
        Turn(float(a), float(b), float(c))
        for a, b, c in zip(start_s[ok], end_s[ok], angle[ok], strict=True)
    ]


def turns_overlap(turns: list[Turn], start_s: np.ndarray, end_s: np.ndarray) -> np.ndarray:
    """Which of the intervals ``[start_s_i, end_s_i]`` overlap a turn (bool array)."""
    a = np.asarray(start_s, dtype=float)
    b = np.asarray(end_s, dtype=float)
    hit = np.zeros(a.shape, dtype=bool)
    for turn in turns:  # a handful of turns per trial
        hit |= (a < turn.end_s) & (b > turn.start_s)
    return hit


def recording_turns(recording: Recording, settings: TurnSettings | None = None) -> list[Turn]:
    """Turns of a recording: from the pelvis sensor, else from the feet's mean heading rate.

    The pelvis uses its gyroscope (rotated by its orientation) when it has one, else its
    orientation's rotation. An empty list when the recording has no pelvis or foot
    orientation.
    """
    t = np.asarray(recording.time_s, dtype=float)
    if PELVIS in recording.quaternions:
        heading_rate = vertical_rate_dps(
            t, recording.gyro.get(PELVIS), orientation=recording.quaternions[PELVIS]
        )
        return detect_turns(heading_rate, t, settings)
    feet = [
        vertical_rate_dps(t, recording.gyro.get(f"{s}_foot"), recording.quaternions[f"{s}_foot"])
        for s in SIDES
        if f"{s}_foot" in recording.quaternions
    ]
    if not feet:
        return []
    return detect_turns(np.mean(feet, axis=0), t, settings)
