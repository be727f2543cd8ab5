"""The IMU signals of the simulated motion: orientation, gyroscope, accelerometer.

Integrating outputs, as a real IMU's: a sample's gyroscope is the sensor's rotation over
its interval, its accelerometer the change of velocity over the interval with gravity
(:data:`GRAVITY_M_S2`) added, in the sensor frame. rad/s and m/s².
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from ...core.rotations import from_wxyz, quat_multiply, to_wxyz
from ...core.segments import PELVIS, angle_columns, leg_sensors
from .body import BODY_FROM_ANATOMICAL, BodyDimensions, _segment
from .motion import _drive_pelvis, _motion, _Support
from .patterns import GaitPattern

GRAVITY_M_S2 = 9.81


@dataclass(frozen=True)
class _Imu:
    """True sensor signals and positions of a stretch of samples."""

    angles: dict[str, np.ndarray]
    orientation: dict[str, Rotation]  #: sensor -> sensor frame to global
    gyro: dict[str, np.ndarray]
    acc: dict[str, np.ndarray]
    positions: dict[str, np.ndarray]


def _imu(
    state: _Support,
    pattern: GaitPattern,
    coef: dict,
    dims: BodyDimensions,
    drive: np.ndarray,
    dt: float,
    mountings: dict[str, Rotation],
    sides,
    placement: dict[str, str] | None = None,
) -> _Imu:
    """Orientation, gyroscope, accelerometer and positions of the sensors of ``sides``.

    ``drive`` (3, 3, 2n) on a grid of half sample steps ``dt / 2``: each sample followed by
    the instant half a step after it. Like the integrating output of a real IMU, the
    gyroscope of sample k is the sensor's rotation from ``t_k - dt/2`` to ``t_k + dt/2``
    over ``dt`` (sensor frame), the accelerometer the change of velocity over the same
    interval over ``dt``, gravity added and turned into the sensor frame at ``t_k``: so
    integrating the samples gives back the motion even where it changes within a sample
    (heel strike). The half-step before the first sample comes from the state.

    ``placement``: sensor -> the segment it sits on, when not its own (a swapped pair: each
    sensor keeps its mounting on the other segment, as when the sensors were put on the wrong
    segments before the calibration; the calibration cannot tell, see ``core/swaps.py``).
    """
    m = _motion(pattern, coef, dims, drive)
    pelvis = _drive_pelvis(state, pattern, m, drive[0], 0.5 * dt)
    g = np.array([0.0, 0.0, GRAVITY_M_S2])
    sensors = [PELVIS] + [s for side in sides for s in leg_sensors(side)]
    orient, gyro, acc = {}, {}, {}
    placement = placement or {}
    for s in sensors:  # in quaternion arrays: scipy's per-call cost dominates small chunks
        on = placement.get(s, s)  # the segment the sensor sits on
        mount = to_wxyz(BODY_FROM_ANATOMICAL[_segment(on)] * mountings[s], canonical=False)
        q = quat_multiply(to_wxyz(m.frames[on], canonical=False), mount)
        v = pelvis[1] + m.velocity[on]
        if s in state.half:
            v_prev, q_prev = state.half[s]
        else:  # the very first sample (standing still): continue its own motion backwards
            v_prev = v[0]
            back = to_wxyz(Rotation.from_rotvec(-0.5 * dt * m.omega[on][0]), canonical=False)
            q_prev = quat_multiply(back, q[0])
        q_half, q_now = q[1::2], q[::2]
        q_before = np.concatenate([q_prev[None, :], q_half[:-1]])
        v_half = v[1::2]
        v_before = np.concatenate([v_prev[None, :], v_half[:-1]])
        orient[s] = from_wxyz(q_now)
        gyro[s] = _quat_rotvec(quat_multiply(q_before * _CONJ, q_half)) / dt
        acc[s] = _quat_rotate(q_now * _CONJ, (v_half - v_before) / dt + g)
        state.half[s] = (v_half[-1].copy(), q_half[-1].copy())
    positions = {k: (pelvis[0] + v)[::2] for k, v in m.points.items()}
    positions["hip_centre"] = pelvis[0][::2]
    cols = [c for side in sides for c in angle_columns(side)]
    return _Imu({c: m.angles[c][::2] for c in cols}, orient, gyro, acc, positions)


_CONJ = np.array([1.0, -1.0, -1.0, -1.0])


def _quat_rotvec(q: np.ndarray) -> np.ndarray:
    """Rotation vectors (n, 3) of scalar-first quaternions (n, 4), the shorter way round."""
    q = np.where(q[:, :1] < 0, -q, q)
    sin_half = np.linalg.norm(q[:, 1:], axis=1)
    angle = 2.0 * np.arctan2(sin_half, q[:, 0])
    small = sin_half < 1e-12
    scale = np.where(small, 2.0, angle / np.where(small, 1.0, sin_half))
    return q[:, 1:] * scale[:, None]


def _quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Vectors (n, 3) turned by unit scalar-first quaternions (n, 4)."""
    u = q[:, 1:]
    t = 2.0 * np.cross(u, v)
    return v + q[:, :1] * t + np.cross(u, t)
