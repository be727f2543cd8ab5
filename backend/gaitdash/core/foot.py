"""Gait events from one foot sensor without a calibration: any mounting, gyro or orientation.

The event detector (:mod:`gaitdash.core.events`) needs the foot's sagittal angular velocity,
toes-up positive. With a standing calibration the foot body frame gives its axis; a
feet-only recording has none, so the axis is estimated from the walking itself:

1. Angular velocity in the sensor frame: the measured gyroscope (rad/s) when the recording
   has one, else derived from the orientation
   (Eq. 9, :func:`~gaitdash.core.rotations.body_angular_velocity`).
2. Axis: the principal direction of the angular-velocity vectors. Walking rotates the foot
   mostly about its mediolateral axis, and the second-moment matrix ``sum w w^T`` weights
   every sample by its squared speed, so standing and small movements hardly count.
3. Sign: the foot's pitch angle (the integral of the projected velocity, with the drift of
   the integration removed by a 0.3 Hz high-pass) is skewed towards toes-down: the foot
   pitches ~60 degrees toes-down at toe off but only ~20 degrees toes-up at heel strike.
   The axis is oriented so that this skewness is negative, which makes the mid-swing peak
   positive. Unlike "the largest peak is the swing peak" this holds whatever the shape of
   the lobes (on real feet the push-off minimum is often deeper than the swing peak).

Everything is vectorised; the only loops are over recording segments between pauses.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import AnalysisError
from .events import GaitEventDetector, GaitEvents, continuous_runs, lowpass
from .recording import GAP_S, Recording
from .rotations import body_angular_velocity
from .segments import SIDES

#: high-pass cut-off (Hz) that removes the integration drift from the pitch angle while
#: keeping the stride frequency (0.4-1.7 Hz for strides of 0.6-2.5 s)
PITCH_HIGHPASS_HZ = 0.3


@dataclass(frozen=True)
class SagittalAxis:
    """An estimated sagittal (mediolateral) axis in the sensor frame, toes-up positive.

    ``axis`` unit (3,); ``dominance`` the share of the angular-velocity energy about it
    (largest eigenvalue over the trace; ~0.8-0.9 in walking, 1/3 for isotropic noise);
    ``skewness`` of the pitch angle in [-1, 1] (negative by construction; near 0 the sign
    is uncertain, e.g. when the recording holds no walking).
    """

    axis: np.ndarray
    dominance: float
    skewness: float


def estimate_sagittal_axis(
    gyro_rad_s: np.ndarray, time_s: np.ndarray, max_gap_s: float = GAP_S
) -> SagittalAxis:
    """The foot's sagittal axis from its angular velocity (n, 3) in the sensor frame.

    Steps 2 and 3 of the module docstring. Any unit of angular velocity works.
    """
    g = np.asarray(gyro_rad_s, dtype=float)
    t = np.asarray(time_s, dtype=float)
    if g.ndim != 2 or g.shape[1] != 3 or g.shape[0] != t.shape[0]:
        raise AnalysisError("angular velocity must be (n, 3) with one row per time")
    # 2. principal direction: eigenvector of the largest eigenvalue of sum w w^T
    m = g.T @ g
    eigval, eigvec = np.linalg.eigh(m)
    axis = eigvec[:, -1]
    trace = float(np.trace(m))
    dominance = float(eigval[-1] / trace) if trace > 0 else float("nan")
    # 3. sign: the pitch angle, integrated and high-passed per segment, skews toes-down
    w = g @ axis
    num = den = 0.0
    for seg in continuous_runs(t, max_gap_s):
        ts = t[seg]
        if ts.size < 10:
            continue
        dt = np.diff(ts, prepend=ts[0])
        pitch = np.cumsum(w[seg] * dt)
        pitch = pitch - lowpass(pitch, 1.0 / np.median(np.diff(ts)), PITCH_HIGHPASS_HZ)
        num += float(np.sum(pitch**3))
        den += float(np.sum(np.abs(pitch) ** 3))
    skew = num / den if den > 0 else 0.0
    if skew > 0:
        axis, skew = -axis, -skew
    return SagittalAxis(axis, dominance, skew)


def sagittal_angular_velocity_dps(
    gyro_rad_s: np.ndarray, time_s: np.ndarray, axis: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Sagittal angular velocity (deg/s, toes-up positive) and the sensor-frame axis used.

    ``gyro_rad_s`` is (n, 3) rad/s in the sensor frame. ``axis`` (3,) in that frame, pointing
    so that toes-up rotation is positive; estimated by :func:`estimate_sagittal_axis` when
    None (normalised otherwise).
    """
    g = np.asarray(gyro_rad_s, dtype=float)
    if axis is None:
        ax = estimate_sagittal_axis(g, time_s).axis
    else:
        ax = np.asarray(axis, dtype=float).reshape(3)
        norm = np.linalg.norm(ax)
        if not np.isfinite(norm) or norm == 0:
            raise AnalysisError("the sagittal axis must be a non-zero 3-vector")
        ax = ax / norm
    return np.degrees(g @ ax), ax


@dataclass(frozen=True)
class FootEvents:
    """Events of one foot and how they were found.

    ``source`` is ``"gyro"`` (measured angular velocity) or ``"orientation"`` (derived);
    ``axis`` the sensor-frame sagittal axis used; ``estimated`` whether it was estimated
    (then ``dominance`` and ``skewness`` say how clear the estimate is, else they are NaN);
    ``omega_dps`` the unfiltered sagittal angular velocity the events were detected in.
    """

    events: GaitEvents
    source: str
    axis: np.ndarray
    estimated: bool
    dominance: float
    skewness: float
    omega_dps: np.ndarray


def detect_foot_events(
    time_s: np.ndarray,
    gyro_rad_s: np.ndarray | None = None,
    orientation=None,
    axis: np.ndarray | None = None,
    detector: GaitEventDetector | None = None,
) -> FootEvents:
    """Heel strikes and toe offs of one foot sensor mounted in any orientation.

    Give the measured ``gyro_rad_s`` ((n, 3), rad/s, sensor frame) or the sensor's
    ``orientation`` (a Rotation or (n, 4) scalar-first quaternions, sensor to global); the
    gyroscope wins when both are given. ``axis`` (sensor frame, toes-up positive) skips the
    estimation, e.g. when a calibration gives it.
    """
    t = np.asarray(time_s, dtype=float)
    if gyro_rad_s is not None:
        g, source = np.asarray(gyro_rad_s, dtype=float), "gyro"
    elif orientation is not None:
        g, source = body_angular_velocity(orientation, t), "orientation"
    else:
        raise AnalysisError("a foot sensor needs a gyroscope or an orientation signal")
    if g.shape != (t.size, 3):
        raise AnalysisError(f"expected {t.size} x 3 angular velocities, got {g.shape}")
    if axis is None:
        est = estimate_sagittal_axis(g, t)
        ax, dominance, skew = est.axis, est.dominance, est.skewness
    else:
        ax, dominance, skew = None, float("nan"), float("nan")
    omega, ax = sagittal_angular_velocity_dps(g, t, axis if axis is not None else ax)
    events = (detector or GaitEventDetector()).detect(omega, t)
    return FootEvents(events, source, ax, axis is None, dominance, skew, omega)


def recording_foot_events(
    recording: Recording, detector: GaitEventDetector | None = None, source: str = "auto"
) -> dict[str, FootEvents]:
    """:func:`detect_foot_events` for every foot sensor of a recording, keyed by side.

    ``source``: ``"auto"`` (the gyroscope when the recording has one, else the orientation),
    ``"gyro"`` or ``"orientation"`` (a foot without that signal is then an error). Other
    sensors are ignored; no calibration is needed.
    """
    if source not in ("auto", "gyro", "orientation"):
        raise ValueError("source must be 'auto', 'gyro' or 'orientation'")
    t = recording.time_s
    out = {}
    for side in SIDES:
        name = f"{side}_foot"
        gyro = recording.gyro.get(name)
        quat = recording.quaternions.get(name)
        if gyro is None and quat is None:
            continue
        if source == "gyro" and gyro is None:
            raise AnalysisError(f"sensor {name} has no gyroscope columns ({name}_gx, _gy, _gz)")
        if source == "orientation":
            if quat is None:
                raise AnalysisError(f"sensor {name} has no orientation columns ({name}_qw, ...)")
            gyro = None
        out[side] = detect_foot_events(t, gyro_rad_s=gyro, orientation=quat, detector=detector)
    if not out:
        raise AnalysisError(
            "the recording has no foot sensor: columns right_foot_* or left_foot_* "
            "(quaternion _qw.._qz or gyroscope _gx.._gz)"
        )
    return out
