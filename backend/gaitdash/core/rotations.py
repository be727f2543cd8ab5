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


def to_wxyz(r: Rotation, canonical: bool = True) -> np.ndarray:
    """Scalar-first quaternion(s) of a Rotation, shape (4,) or (n, 4); with ``canonical``
    the sign with w >= 0, else scipy's own (sign continuity of a stream is kept)."""
    return r.as_quat(canonical=canonical, scalar_first=True)


def bad_quaternion_rows(q: np.ndarray) -> np.ndarray:
    """Indices of rows of an (n, 4) array that are non-finite, zero, or far from unit norm."""
    q = np.asarray(q, dtype=float)
    n2 = np.einsum("ij,ij->i", q, q)
    lo, hi = (1.0 - NORM_TOLERANCE) ** 2, (1.0 + NORM_TOLERANCE) ** 2
    return np.flatnonzero(~((n2 >= lo) & (n2 <= hi)))  # NaN and inf fail the comparison


def quat_multiply(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product ``p ⊗ q`` of scalar-first quaternion arrays (broadcasting)."""
    p = np.asarray(p, float)
    q = np.asarray(q, float)
    if q.ndim == 1 and p.ndim == 2:
        # many times one: p ⊗ q is linear in p, one small matrix product
        w, x, y, z = q
        right = np.array([[w, -x, -y, -z], [x, w, z, -y], [y, -z, w, x], [z, y, -x, w]])
        return p @ right.T
    # contiguous components: strided column access is ~3x slower on long arrays
    pw, px, py, pz = np.ascontiguousarray(np.moveaxis(p, -1, 0))
    qw, qx, qy, qz = np.ascontiguousarray(np.moveaxis(q, -1, 0))
    out = np.empty(np.broadcast_shapes(p.shape, q.shape))
    out[..., 0] = pw * qw - px * qx - py * qy - pz * qz
    out[..., 1] = pw * qx + px * qw + py * qz - pz * qy
    out[..., 2] = pw * qy - px * qz + py * qw + pz * qx
    out[..., 3] = pw * qz + px * qy - py * qx + pz * qw
    return out


def axis_angle(axis, angle_rad) -> Rotation:
    """Rotation by ``angle_rad`` about ``axis`` (normalised here); vectorised over angles."""
    axis = np.asarray(axis, dtype=float)
    axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    return Rotation.from_rotvec(np.asarray(angle_rad, dtype=float)[..., None] * axis)


def as_wxyz_array(r) -> np.ndarray:
    """Scalar-first quaternion array of a Rotation, or the array itself (no copy)."""
    return r.as_quat(scalar_first=True) if isinstance(r, Rotation) else np.asarray(r, float)


def frame_axes(r) -> tuple[tuple[np.ndarray, ...], ...]:
    """Columns of M(q) (Eq. 1), ``(x, y, z)``, each an ``(x, y, z)`` tuple of arrays.

    ``r`` is a Rotation or unit scalar-first quaternions. Component tuples of contiguous
    1-D arrays make long-recording arithmetic several times faster than (n, 3) arrays.
    """
    w, x, y, z = np.ascontiguousarray(np.moveaxis(as_wxyz_array(r), -1, 0))
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz, wx, wy, wz = x * y, x * z, y * z, w * x, w * y, w * z
    ex = (1 - 2 * (yy + zz), 2 * (xy + wz), 2 * (xz - wy))
    ey = (2 * (xy - wz), 1 - 2 * (xx + zz), 2 * (yz + wx))
    ez = (2 * (xz + wy), 2 * (yz - wx), 1 - 2 * (xx + yy))
    return ex, ey, ez


def axes(r) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The body x, y, z axes in the global frame: the columns of M(q), each (n, 3) or (3,).

    ``r`` is a Rotation or an array of unit scalar-first quaternions.
    """
    return tuple(np.stack(v, axis=-1) for v in frame_axes(r))  # type: ignore[return-value]


def body_angular_velocity(r, time_s: np.ndarray) -> np.ndarray:
    """Angular velocity in the body frame, rad/s, shape (n, 3) (Eq. 9, robust discrete form).

    ``omega_k = log(q_k* ⊗ q_{k+1}) / dt``, assigned to the midpoint and resampled onto the
    sample times; the rotation-vector form is immune to quaternion sign flips.
    """
    t = np.asarray(time_s, dtype=float)
    if t.size < 2:
        return np.zeros((t.size, 3))
    dt = np.diff(t)
    w0, x0, y0, z0 = np.ascontiguousarray(as_wxyz_array(r).T)
    a = (w0[:-1], x0[:-1], y0[:-1], z0[:-1])
    b = (w0[1:], x0[1:], y0[1:], z0[1:])
    # d = a* ⊗ b, component-wise (contiguous rows are several times faster than columns)
    dw = a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]
    dx = a[0] * b[1] - a[1] * b[0] - a[2] * b[3] + a[3] * b[2]
    dy = a[0] * b[2] + a[1] * b[3] - a[2] * b[0] - a[3] * b[1]
    dz = a[0] * b[3] - a[1] * b[2] + a[2] * b[1] - a[3] * b[0]
    s = np.sqrt(dx * dx + dy * dy + dz * dz)
    # log: angle 2 atan2(|v|, |w|) about v/|v|, shortest path whatever the sign of d
    with np.errstate(invalid="ignore", divide="ignore"):
        scale = np.where(s > 1e-12, 2.0 * np.arctan2(s, np.abs(dw)) / s, 2.0)
    scale = np.where(dw < 0, -scale, scale) / dt
    w = np.column_stack([dx * scale, dy * scale, dz * scale])
    # from interval midpoints back onto the sample times (linear; ends held)
    out = np.empty((t.size, 3))
    out[0], out[-1] = w[0], w[-1]
    frac = (dt[:-1] / (dt[:-1] + dt[1:]))[:, None]
    out[1:-1] = w[:-1] + frac * (w[1:] - w[:-1])
    return out
