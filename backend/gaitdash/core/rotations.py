"""The one place that knows quaternion order.

Inside gaitdash every orientation is a :class:`scipy.spatial.transform.Rotation`
(sensor frame -> global frame, global z up). Files and devices carry scalar-first
``(w, x, y, z)`` arrays; convert them here and nowhere else.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

#: quaternions whose norm is further than this from 1 are rejected rather than normalised.
NORM_TOLERANCE = 0.1


def from_wxyz(q: np.ndarray) -> Rotation:
    """Rotation(s) from scalar-first quaternions of shape (4,) or (n, 4); normalises."""
    return Rotation.from_quat(np.asarray(q, dtype=float), scalar_first=True)


def to_wxyz(r: Rotation) -> np.ndarray:
    """Scalar-first quaternion(s) of a Rotation, shape (4,) or (n, 4), canonical sign (w >= 0)."""
    return r.as_quat(canonical=True, scalar_first=True)


def bad_quaternion_rows(q: np.ndarray) -> np.ndarray:
    """Indices of rows of an (n, 4) array that are non-finite, zero, or far from unit norm."""
    q = np.asarray(q, dtype=float)
    finite = np.isfinite(q).all(axis=1)
    norm = np.linalg.norm(np.where(finite[:, None], q, 0.0), axis=1)
    bad = ~finite | (np.abs(norm - 1.0) > NORM_TOLERANCE)
    return np.flatnonzero(bad)


def axis_angle(axis, angle_rad) -> Rotation:
    """Rotation by ``angle_rad`` about ``axis`` (normalised here); vectorised over angles."""
    axis = np.asarray(axis, dtype=float)
    axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    return Rotation.from_rotvec(np.asarray(angle_rad, dtype=float)[..., None] * axis)


def axes(r: Rotation) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The body x, y, z axes in the global frame: the columns of M(q), each (n, 3) or (3,)."""
    m = r.as_matrix()
    return m[..., :, 0], m[..., :, 1], m[..., :, 2]


def angular_distance_deg(a: Rotation, b: Rotation) -> np.ndarray:
    """Angle of the rotation between ``a`` and ``b``, degrees (sign-safe)."""
    return np.degrees((a.inv() * b).magnitude())


def body_angular_velocity(r: Rotation, time_s: np.ndarray) -> np.ndarray:
    """Angular velocity in the body frame, rad/s, shape (n, 3) (Eq. 9, robust discrete form).

    ``omega_k = log(q_k* ⊗ q_{k+1}) / dt``, assigned to the midpoint and resampled onto the
    sample times; the rotation-vector form is immune to quaternion sign flips.
    """
    t = np.asarray(time_s, dtype=float)
    if len(r) < 2:
        return np.zeros((len(r), 3))
    dt = np.diff(t)
    w = (r[:-1].inv() * r[1:]).as_rotvec() / dt[:, None]
    mid = 0.5 * (t[:-1] + t[1:])
    return np.column_stack([np.interp(t, mid, w[:, i]) for i in range(3)])
