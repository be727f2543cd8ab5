"""A synthetic foot path of known stride length, and its gyroscope and accelerometer signals.

Minimal forward kinematics for testing :mod:`gaitdash.core.trajectory`: the foot rests flat
in stance and moves during each swing window, from ``heel_off_s`` before a toe off to
``foot_flat_s`` after the next heel strike, along a straight line at ``heading_deg``:

- forward: ``L * m(s)``, ``m(s) = 10 s^3 - 15 s^4 + 6 s^5`` (minimum jerk), ``s`` in [0, 1]
  over the window; height ``h * 64 s^3 (1 - s)^3`` (peak ``h`` at mid-window);
- pitch (toes-up positive) ``sin^2(pi s) (a + b s)``, with ``a`` and ``b`` chosen so that
  the pitch is ``foot_angle_to_deg`` at toe off and ``foot_angle_hs_deg`` at heel strike.

Orientation: ``R_GS = R_z(heading) R_y(-pitch) M`` (foot frame x forward, y left, z up;
``M`` the sensor mounting, sensor to foot). Angular velocity in the sensor frame
``M^T (0, -pitch', 0)``; specific force ``R_GS^T (p'' + g e_z)``; everything analytic.
Noise and constant biases are added on request. Pure and vectorised.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from ..core.rotations import to_wxyz

GRAVITY_M_S2 = 9.81


@dataclass(frozen=True)
class SyntheticFoot:
    """Signals of one synthetic foot and its truth.

    ``gyro_rad_s`` / ``acc_m_s2`` (n, 3) sensor frame; ``quaternions`` (n, 4) scalar-first
    sensor -> global; ``position_m`` (n, 3) of the sensor; per swing ``stride_length_m``
    and ``clearance_m``; events in seconds and sample indices.
    """

    time_s: np.ndarray
    gyro_rad_s: np.ndarray
    acc_m_s2: np.ndarray
    quaternions: np.ndarray
    position_m: np.ndarray
    pitch_deg: np.ndarray
    heel_strike_s: np.ndarray
    toe_off_s: np.ndarray
    heel_strike_idx: np.ndarray
    toe_off_idx: np.ndarray
    #: per swing k (from toe off k to the heel strike after it)
    stride_length_m: np.ndarray
    clearance_m: np.ndarray

    def stride_truth(self) -> dict[str, np.ndarray]:
        """Truth per stride heel strike k -> k+1 (the swing inside it), for the strides
        whose swing is complete: start_idx, end_idx, stride_length_m, clearance_m."""
        hs, to = self.heel_strike_s, self.toe_off_s
        a, b = hs[:-1], hs[1:]
        j = np.searchsorted(to, a, side="right")
        ok = (j < to.size) & (to[np.minimum(j, to.size - 1)] < b)
        jj = j[ok]
        return {
            "start_idx": self.heel_strike_idx[:-1][ok],
            "end_idx": self.heel_strike_idx[1:][ok],
            "stride_length_m": self.stride_length_m[jj],
            "clearance_m": self.clearance_m[jj],
        }


def _min_jerk(s):
    return (
        s**3 * (10 - 15 * s + 6 * s * s),
        30 * s * s * (1 - s) ** 2,
        60 * s * (1 - s) * (1 - 2 * s),
    )


def _height(s):
    # 64 s^3 (1-s)^3 and its first two derivatives in s
    u = s * (1 - s)
    du = 1 - 2 * s
    return 64 * u**3, 192 * u * u * du, 192 * (2 * u * du * du - 2 * u * u)


def synthetic_foot(
    time_s: np.ndarray,
    heel_strike_s: np.ndarray,
    toe_off_s: np.ndarray,
    stride_length_m: float | np.ndarray = 1.3,
    clearance_m: float | np.ndarray = 0.12,
    foot_angle_hs_deg: float = 20.0,
    foot_angle_to_deg: float = -50.0,
    heel_off_s: float = 0.15,
    foot_flat_s: float = 0.1,
    heading_deg: float = 0.0,
    mounting: Rotation | None = None,
    gyro_noise_rad_s: float = 0.0,
    acc_noise_m_s2: float = 0.0,
    gyro_bias_rad_s: np.ndarray | float = 0.0,
    acc_bias_m_s2: np.ndarray | float = 0.0,
    seed: int | None = 0,
) -> SyntheticFoot:
    """Foot signals for a walk with the given events (module docstring).

    Each toe off starts a swing that ends at the first heel strike after it;
    ``stride_length_m`` / ``clearance_m`` per swing (scalar or one value per toe off).
    The swing windows (``heel_off_s`` before the toe off to ``foot_flat_s`` after the heel
    strike) must not overlap.
    """
    t = np.asarray(time_s, float)
    to = np.sort(np.asarray(toe_off_s, float))
    hs = np.sort(np.asarray(heel_strike_s, float))
    j = np.searchsorted(hs, to, side="right")
    keep = j < hs.size
    to, hs_end = to[keep], hs[j[keep]]
    k = to.size
    length = np.broadcast_to(np.asarray(stride_length_m, float), (keep.size,))[keep]
    height = np.broadcast_to(np.asarray(clearance_m, float), (keep.size,))[keep]
    w0, w1 = to - heel_off_s, hs_end + foot_flat_s
    if k > 1 and np.any(w0[1:] <= w1[:-1]):
        raise ValueError("swing windows overlap: shorten heel_off_s / foot_flat_s")
    dur = w1 - w0
    # pitch coefficients: sin^2(pi s)(a + b s) hits the two angles at toe off / heel strike
    s_to, s_hs = heel_off_s / dur, 1.0 - foot_flat_s / dur
    e_to, e_hs = np.sin(np.pi * s_to) ** 2, np.sin(np.pi * s_hs) ** 2
    # a + b s_to = A_to / e_to ; a + b s_hs = A_hs / e_hs
    r_to, r_hs = np.radians(foot_angle_to_deg) / e_to, np.radians(foot_angle_hs_deg) / e_hs
    b = (r_hs - r_to) / (s_hs - s_to)
    a = r_to - b * s_to

    # which swing each sample is in (or the last one before it)
    i = np.searchsorted(w0, t, side="right") - 1
    ic = np.clip(i, 0, max(k - 1, 0))
    s = np.clip((t - w0[ic]) / dur[ic], 0.0, 1.0) if k else np.zeros_like(t)
    moving = (i >= 0) & (t < w1[ic]) if k else np.zeros(t.size, bool)
    before = np.concatenate([[0.0], np.cumsum(length)])  # forward position before swing i
    fwd0 = np.where(i >= 0, before[ic], 0.0)
    m, _dm, ddm = _min_jerk(s)
    hh, _dhh, ddhh = _height(s)
    T = dur[ic] if k else np.ones_like(t)
    L = length[ic] if k else np.zeros_like(t)
    H = height[ic] if k else np.zeros_like(t)
    x = fwd0 + np.where(moving, L * m, np.where(i >= 0, L, 0.0))
    z = np.where(moving, H * hh, 0.0)
    ax = np.where(moving, L * ddm / T**2, 0.0)
    az = np.where(moving, H * ddhh / T**2, 0.0)
    sin2 = np.sin(np.pi * s) ** 2
    dsin2 = np.pi * np.sin(2 * np.pi * s)
    A = a[ic] if k else np.zeros_like(t)
    B = b[ic] if k else np.zeros_like(t)
    pitch = np.where(moving, sin2 * (A + B * s), 0.0)
    dpitch = np.where(moving, (dsin2 * (A + B * s) + sin2 * B) / T, 0.0)

    psi = np.radians(heading_deg)
    c, sn = np.cos(psi), np.sin(psi)
    pos = np.column_stack([c * x, sn * x, z])
    acc_g = np.column_stack([c * ax, sn * ax, az + GRAVITY_M_S2])
    mount = mounting if mounting is not None else Rotation.identity()
    foot = Rotation.from_euler("ZY", np.column_stack([np.full(t.size, psi), -pitch]))
    r_gs = foot * mount
    w_foot = np.column_stack([np.zeros(t.size), -dpitch, np.zeros(t.size)])
    gyro = mount.inv().apply(w_foot)
    acc = r_gs.inv().apply(acc_g)
    rng = np.random.default_rng(seed)
    gyro = (
        gyro
        + np.asarray(gyro_bias_rad_s, float)
        + gyro_noise_rad_s * rng.standard_normal(gyro.shape)
    )
    acc = acc + np.asarray(acc_bias_m_s2, float) + acc_noise_m_s2 * rng.standard_normal(acc.shape)

    def idx(times):
        return np.clip(np.searchsorted(t, times), 0, t.size - 1)

    hs_all = np.sort(np.asarray(heel_strike_s, float))
    return SyntheticFoot(
        t,
        gyro,
        acc,
        to_wxyz(r_gs),
        pos,
        np.degrees(pitch),
        hs_all,
        to,
        idx(hs_all),
        idx(to),
        length,
        height,
    )


def synthetic_walk_events(
    duration_s: float,
    sampling_rate_hz: float,
    stride_time_s: float = 1.1,
    stance_fraction: float = 0.6,
    standing_s: float = 2.0,
    phase: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Time (s, at ``sampling_rate_hz`` samples per second), heel strikes and toe offs (s)
    of a regular walk after ``standing_s`` of standing.

    ``phase`` (fraction of a stride) delays this foot (0.5 for the other foot). The walk
    ends with a heel strike followed by standing.
    """
    t = np.arange(round(duration_s * sampling_rate_hz)) / sampling_rate_hz
    start = standing_s + phase * stride_time_s
    n = int((duration_s - start - 1.0) // stride_time_s)
    hs = start + stride_time_s * np.arange(n + 1)
    to = hs[:-1] + stance_fraction * stride_time_s
    return t, hs, to
