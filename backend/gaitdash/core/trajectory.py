"""Foot trajectory from a foot-worn IMU (zero-velocity aided strapdown) and stride parameters.

Input: one foot sensor's gyroscope (rad/s) and accelerometer (specific force, m/s²), both
in the sensor frame, optionally with its orientation (scalar-first sensor -> global
quaternions, z up, as the recording CSV holds them). Steps of :func:`foot_trajectory`:

1. **Stance** (zero velocity): a SHOE/GLRT-type statistic (Skog et al. 2010) over a short
   moving window, ``T = (var(acc) + (|mean acc| - g)^2) / sigma_a^2 + mean |gyro|^2 /
   sigma_g^2``; samples with ``T < 1`` in runs of at least ``min_stance_s`` are stance.
   Every term is a moving average, so the detector is vectorised. Defaults: a 50 ms
   window and 0.6 rad/s (gaitmap's ZUPT threshold is 34 °/s), 0.6 m/s²; on the gaitmap
   example the stride-length median |error| stays within 0.96-1.17 cm for windows of
   20-100 ms, 0.3-1.0 rad/s and 0.3-1.5 m/s² (at 0.3 m/s², 6 strides lose a stance).
   Slow, non-walking motion needs far stricter ones (the OpenShoe loop: 0.02 rad/s,
   0.1 m/s², 100 ms).
2. **Orientation**: the gyroscope integrated as a product of per-sample rotations
   ``exp(omega dt)``; the cumulative product is a blocked parallel prefix scan (about two
   full-length vectorised quaternion products), not a per-sample loop. (Or the recording's
   orientation, ``orientation_source="quaternion"``; the gyroscope is the default: same
   chip and clock as the accelerometer, no fusion filter behind it, and with the tilt reset
   it loses little: on the noisy synthetic foot 0.33 cm median |error| against 0.29 cm
   with the *true* orientation.) Tilt is then reset at every stance:
   the mean specific force of a stance, turned into the integrated frame, must point
   straight up, and the minimal rotation that makes it do so is interpolated (slerp)
   between the stance mid-times and applied to the whole orientation. This removes the
   tilt drift of the gyroscope (and a fused orientation's mismatch to the accelerometer)
   stance by stance; heading is left as integrated (stride length is a horizontal norm).
3. **Acceleration** in the global frame minus gravity (``g`` = median ``|acc|`` in stance,
   which absorbs an accelerometer scale error), integrated once to a raw velocity.
4. **Drift**: the raw velocity at the stance samples is the drift. Between the last sample
   of one stance and the first of the next it is interpolated linearly in a *drift clock*
   ``c(t) = int 1 + (|a(t)| / a_ref)^4 dt`` (``a`` the gravity-free acceleration,
   ``a_ref = drift_acc_ref_m_s2``) and subtracted, so the velocity is exactly zero in
   every stance. Integrated once more to the position, which is therefore constant
   during each stance. With ``a_ref = None`` the clock is time itself: plain linear
   velocity de-drifting per stride (gaitmap's ``ForwardBackwardIntegration`` idea).

The drift clock is the cumulative variance of a velocity error that grows as a random
walk whose rate is ``1 + (|a| / a_ref)^4``: white accelerometer noise plus an error that
grows with the square of the acceleration (scale factor, cross-axis and nonlinearity
errors, ±16 g saturation and the aliasing of heel-strike impacts sampled at 100-200 Hz).
For such a walk pinned to zero at both stances (a Brownian bridge) the smoothed estimate
of the error, which is what an RTS smoother with ZUPT computes, is exactly the linear
interpolation in that clock. So this is the smoother's answer for this error model,
without the per-sample loop.

Why this and not an RTS Kalman smoother with ZUPT (gaitmap ``RtsKalman``), in numbers from
``bench/validate_strides.py`` (same stances for every method):

- gaitmap example (real foot IMUs, 204.8 Hz, 57 strides against the motion-capture heel
  marker): median |error| 1.11 cm, bias -0.55 cm (with our own detected events and cycles:
  1.10 cm, -0.26 cm over 56 matched strides). Plain linear de-drifting in time: 4.26 cm,
  -1.78 cm: on these sensors the velocity error is made at the heel-strike impacts (up to
  16 g; the accelerometer saturates at 13 of them), not uniformly in time. A forward
  error-state Kalman filter with ZUPT (9 states, OpenShoe's noise settings, the same
  stances): 3.61 cm, -1.57 cm.
- OpenShoe closed loop (not walking: a 0.3 m square traced twice, |acc| < 12 m/s²): end
  point 0.40 % of the 2.43 m travelled (linear in time 1.22 %, forward Kalman 1.77 %).
- Synthetic foot (``lab/footpath.py``), with 0.5 °/s gyroscope and 0.02 m/s²
  accelerometer noise and constant biases: median |error| 0.33 cm (noiseless: 0.19 cm).
- ``a_ref``: gaitmap is insensitive to it up to 10 m/s² (1.11-1.13 cm) and worsens
  slowly above (1.38 cm at 20); the OpenShoe loop closes at 0.4-1.0 % for 0.5-4 m/s²
  and at 1.2 % from 10 m/s²; the default 2 m/s² (0.2 g) is in the middle of both ranges.
- Speed: the chain above is vectorised: 0.5 s for 30 minutes of two feet at 100 Hz. A
  Kalman filter is a sequential per-sample loop (a 9 x 9 covariance update each sample):
  56 µs a sample in numpy for the forward pass alone, i.e. 20 s for the same recording,
  and the RTS pass is a second loop of the same kind, against a 1.5 s budget.

Limits: the position is that of the sensor (not heel or toe); a stance must be detected at
both ends of a stride (otherwise its values are NaN); on stairs or slopes the stride
length is still the horizontal displacement and the clearance is the height above the
straight line joining the two stance positions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import uniform_filter1d
from scipy.spatial.transform import Rotation

from .errors import AnalysisError
from .events import continuous_runs
from .foot import estimate_sagittal_axis
from .recording import GAP_S
from .rotations import from_wxyz, quat_multiply, to_wxyz

#: nominal gravity (m/s²); the value used is the median specific force in stance
GRAVITY_M_S2 = 9.81


@dataclass(frozen=True)
class TrajectorySettings:
    """Settings of :func:`foot_trajectory`.

    ``zupt_window_s``: the stance detector's moving window; ``zupt_acc_m_s2`` /
    ``zupt_gyro_rad_s``: its acceleration and angular-velocity scales (``sigma_a``,
    ``sigma_g`` of the module docstring: a sample is stance when the windowed statistic
    is below 1, e.g. a still foot turning at less than ``zupt_gyro_rad_s``);
    ``min_stance_s``: shorter runs are not stance; ``orientation_source``: ``"gyro"``
    (integrate the gyroscope) or ``"quaternion"`` (the orientation given);
    ``drift_acc_ref_m_s2``: ``a_ref`` of the drift clock (None: linear in time);
    ``max_gap_s``: longer pauses split the recording into runs integrated apart.
    """

    zupt_window_s: float = 0.05
    zupt_acc_m_s2: float = 0.6
    zupt_gyro_rad_s: float = 0.6
    min_stance_s: float = 0.04
    orientation_source: str = "gyro"
    drift_acc_ref_m_s2: float | None = 2.0
    max_gap_s: float = GAP_S


@dataclass(frozen=True)
class FootTrajectory:
    """A foot sensor's trajectory, one row per input sample.

    ``position_m`` / ``velocity_m_s`` (n, 3) of the sensor in a global frame with z up (the
    heading is that of the sensor at the start; x, y arbitrary), NaN outside ``valid``
    (before the first and after the last stance of each run); ``orientation`` (n, 4)
    scalar-first sensor -> global; ``stance`` (n,) the zero-velocity samples; ``pitch_deg``
    (n,) the foot's pitch, toes-up positive, 0 with the foot flat in stance;
    ``sagittal_axis`` (3,) the sensor-frame mediolateral axis it turns about (toes-up
    positive) and ``forward_axis`` (3,) the sensor-frame direction horizontal and
    forward in stance.
    """

    time_s: np.ndarray
    position_m: np.ndarray
    velocity_m_s: np.ndarray
    orientation: np.ndarray
    stance: np.ndarray
    valid: np.ndarray
    pitch_deg: np.ndarray
    sagittal_axis: np.ndarray
    forward_axis: np.ndarray
    gravity_m_s2: float

    @property
    def stance_idx(self) -> np.ndarray:
        return np.flatnonzero(self.stance)


@dataclass(frozen=True)
class StrideParameters:
    """Per stride (heel strike to the next heel strike of the same foot), parallel arrays.

    ``stride_length_m``: horizontal displacement between the stance after the starting and
    the stance after the ending heel strike; ``speed_m_s``: stride length over stride time;
    ``clearance_m``: the sensor's largest height above the line joining the two stance
    positions; ``foot_angle_hs_deg`` / ``foot_angle_to_deg``: pitch (toes-up positive)
    at the starting heel strike and at the stride's toe off. NaN where a stance or the toe
    off is missing.
    """

    start_idx: np.ndarray
    end_idx: np.ndarray
    start_s: np.ndarray
    end_s: np.ndarray
    stride_length_m: np.ndarray
    speed_m_s: np.ndarray
    clearance_m: np.ndarray
    foot_angle_hs_deg: np.ndarray
    foot_angle_to_deg: np.ndarray

    def __len__(self) -> int:
        return int(self.start_idx.size)

    def select(self, mask: np.ndarray) -> StrideParameters:
        return StrideParameters(*(getattr(self, f)[mask] for f in self.__dataclass_fields__))


# --- 1. stance ------------------------------------------------------------------------------
def stance_statistic(
    gyro_rad_s: np.ndarray,
    acc_m_s2: np.ndarray,
    sampling_rate_hz: float,
    settings: TrajectorySettings | None = None,
    gravity_m_s2: float = GRAVITY_M_S2,
) -> np.ndarray:
    """The SHOE-type statistic (n,) of the module docstring; stance where it is below 1."""
    cfg = settings or TrajectorySettings()
    w = max(1, round(cfg.zupt_window_s * sampling_rate_hz))
    acc = np.asarray(acc_m_s2, float)
    gyr = np.asarray(gyro_rad_s, float)
    mean_a = uniform_filter1d(acc, w, axis=0, mode="nearest")
    mean_a2 = uniform_filter1d(np.einsum("ij,ij->i", acc, acc), w, mode="nearest")
    mean_w2 = uniform_filter1d(np.einsum("ij,ij->i", gyr, gyr), w, mode="nearest")
    norm_mean = np.sqrt(np.einsum("ij,ij->i", mean_a, mean_a))
    # sum |a - g mean_a/|mean_a||^2 / W  =  mean|a|^2 - 2 g |mean_a| + g^2
    acc_term = np.maximum(mean_a2 - 2.0 * gravity_m_s2 * norm_mean + gravity_m_s2**2, 0.0)
    return acc_term / cfg.zupt_acc_m_s2**2 + mean_w2 / cfg.zupt_gyro_rad_s**2


def detect_stance(
    gyro_rad_s: np.ndarray,
    acc_m_s2: np.ndarray,
    sampling_rate_hz: float,
    settings: TrajectorySettings | None = None,
) -> np.ndarray:
    """Zero-velocity samples (n,) bool: statistic below 1 for at least ``min_stance_s``."""
    cfg = settings or TrajectorySettings()
    acc = np.asarray(acc_m_s2, float)
    # gravity from the stillest samples: the accelerometer's own scale. First guess: the
    # median |acc| of the quarter of samples turning slowest (not of all samples, which a
    # foot that spends little time flat pulls well away from g)
    norm = np.linalg.norm(acc, axis=1)
    turn = np.linalg.norm(np.asarray(gyro_rad_s, float), axis=1)
    slow = turn <= np.percentile(turn, 25)
    rough = stance_statistic(gyro_rad_s, acc, sampling_rate_hz, cfg, float(np.median(norm[slow])))
    still = rough < 1.0
    g = float(np.median(norm[still])) if still.sum() > 10 else GRAVITY_M_S2
    stat = stance_statistic(gyro_rad_s, acc, sampling_rate_hz, cfg, g)
    return _drop_short_runs(stat < 1.0, max(1, round(cfg.min_stance_s * sampling_rate_hz)))


def true_runs(mask: np.ndarray) -> np.ndarray:
    """(k, 2) [start, stop) of the runs of True in a boolean array."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    return edges.reshape(-1, 2)


def _drop_short_runs(mask: np.ndarray, min_len: int) -> np.ndarray:
    runs = true_runs(mask)
    short = runs[runs[:, 1] - runs[:, 0] < min_len]
    out = mask.copy()
    if short.size:
        d = np.zeros(mask.size + 1, np.int32)
        np.add.at(d, short[:, 0], 1)
        np.add.at(d, short[:, 1], -1)
        out &= np.cumsum(d[:-1]) == 0
    return out


# --- 2. orientation -------------------------------------------------------------------------
def integrate_gyro(gyro_rad_s: np.ndarray, time_s: np.ndarray) -> np.ndarray:
    """Orientation (n, 4) scalar-first, sensor -> start frame, from the angular velocity.

    ``q_k = q_{k-1} ⊗ exp((omega_{k-1} + omega_k) dt_k / 2)``, ``q_0`` identity; the
    cumulative product is a blocked parallel prefix scan (:func:`prefix_product`).
    """
    g = np.asarray(gyro_rad_s, float)
    t = np.asarray(time_s, float)
    n = t.size
    q = np.empty((n, 4))
    q[0] = (1.0, 0.0, 0.0, 0.0)
    if n > 1:
        rotvec = 0.5 * (g[1:] + g[:-1]) * np.diff(t)[:, None]
        q[1:] = to_wxyz(Rotation.from_rotvec(rotvec), canonical=False)
    q = prefix_product(q)
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def prefix_product(q: np.ndarray, block: int = 64) -> np.ndarray:
    """Cumulative Hamilton products ``q_0 ⊗ q_1 ⊗ ... ⊗ q_k`` of (n, 4) quaternions.

    Vectorised without a per-sample loop: the samples are cut into blocks of ``block``;
    the products inside every block are built column by column for all blocks at once
    (``block`` array products), the block totals by a Hillis-Steele scan (``log2`` of the
    number of blocks), and each block is finally multiplied by the product of the blocks
    before it: about two full-length array products in all.
    """
    q = np.asarray(q, float)
    n = q.shape[0]
    if n == 0:
        return q.copy()
    m = -(-n // block)
    qq = np.empty((m * block, 4))
    qq[:n] = q
    qq[n:] = (1.0, 0.0, 0.0, 0.0)
    qq = qq.reshape(m, block, 4)
    for k in range(1, block):
        qq[:, k] = quat_multiply(qq[:, k - 1], qq[:, k])
    total = qq[:, -1].copy()
    d = 1
    while d < m:
        total[d:] = quat_multiply(total[:-d], total[d:])
        d *= 2
    before = np.empty((m, 1, 4))
    before[0, 0] = (1.0, 0.0, 0.0, 0.0)
    before[1:, 0] = total[:-1]
    return quat_multiply(before, qq).reshape(-1, 4)[:n]


def _tilt_reset(q_rel: np.ndarray, acc: np.ndarray, t: np.ndarray, runs: np.ndarray) -> np.ndarray:
    """``C(t) ⊗ q_rel(t)`` (n, 4): turned so that the specific force in every stance is up.

    ``C`` is the correction of each stance at its mid-time, interpolated in between along
    the shortest arc (slerp, written out: ``C_j ⊗ exp(f log(C_j* ⊗ C_j+1))``).
    """
    up_rel = from_wxyz(q_rel).apply(acc)
    csum = np.concatenate([np.zeros((1, 3)), np.cumsum(up_rel, axis=0)])
    mean_up = csum[runs[:, 1]] - csum[runs[:, 0]]
    mean_up /= np.linalg.norm(mean_up, axis=1, keepdims=True)
    # level with the first stance, then the (small) minimal rotation taking each stance's up
    # to +z: minimal rotations from near -z would turn about ill-defined axes
    level = _minimal_rotation(mean_up[:1])
    corr = _minimal_rotation(level.apply(mean_up)) * level[0]
    c = to_wxyz(corr, canonical=False)
    t_mid = 0.5 * (t[runs[:, 0]] + t[runs[:, 1] - 1])
    if runs.shape[0] == 1:
        return quat_multiply(np.broadcast_to(c[0], q_rel.shape), q_rel)
    step = (corr[:-1].inv() * corr[1:]).as_rotvec()
    span = np.diff(t_mid)
    j = np.clip(np.searchsorted(t_mid, t, side="right") - 1, 0, runs.shape[0] - 2)
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = np.clip(np.where(span[j] > 0, (t - t_mid[j]) / span[j], 0.0), 0.0, 1.0)
    part = to_wxyz(Rotation.from_rotvec(step[j] * frac[:, None]), canonical=False)
    return quat_multiply(quat_multiply(c[j], part), q_rel)


def _minimal_rotation(up: np.ndarray) -> Rotation:
    """The rotations (k) of least angle taking unit vectors ``up`` (k, 3) to +z."""
    ez = np.array([0.0, 0.0, 1.0])
    axis = np.cross(up, ez)
    s = np.linalg.norm(axis, axis=1)
    angle = np.arctan2(s, up @ ez)
    ok = s > 1e-9
    unit = np.where(ok[:, None], axis / np.where(ok, s, 1.0)[:, None], [1.0, 0.0, 0.0])
    return Rotation.from_rotvec(unit * angle[:, None])


# --- pitch ----------------------------------------------------------------------------------
def _forward_axis(ml_s: np.ndarray, acc: np.ndarray, stance: np.ndarray) -> np.ndarray:
    """Sensor-frame direction that is horizontal and forward in stance: up x mediolateral."""
    up = acc[stance].mean(axis=0)
    f = np.cross(up, ml_s)
    return f / np.linalg.norm(f)


# --- the whole chain ------------------------------------------------------------------------
def foot_trajectory(
    time_s: np.ndarray,
    gyro_rad_s: np.ndarray,
    acc_m_s2: np.ndarray,
    orientation: np.ndarray | None = None,
    settings: TrajectorySettings | None = None,
    sagittal_axis: np.ndarray | None = None,
) -> FootTrajectory:
    """The zero-velocity-aided trajectory of one foot sensor (module docstring, steps 1-4).

    ``gyro_rad_s`` / ``acc_m_s2`` (n, 3) in the sensor frame; ``orientation`` (n, 4)
    scalar-first sensor -> global quaternions, used when ``settings.orientation_source`` is
    ``"quaternion"``; ``sagittal_axis`` (3,) the sensor-frame mediolateral axis (toes-up
    positive) for the pitch, estimated from the gyroscope when None.
    """
    cfg = settings or TrajectorySettings()
    t = np.asarray(time_s, float)
    gyr = np.asarray(gyro_rad_s, float)
    acc = np.asarray(acc_m_s2, float)
    n = t.size
    if gyr.shape != (n, 3) or acc.shape != (n, 3):
        raise AnalysisError(f"expected {n} x 3 gyroscope and accelerometer samples")
    if not (np.isfinite(gyr).all() and np.isfinite(acc).all()):
        raise AnalysisError("the foot gyroscope or accelerometer holds missing values")
    if cfg.orientation_source not in ("gyro", "quaternion"):
        raise ValueError("orientation_source must be 'gyro' or 'quaternion'")
    if cfg.orientation_source == "quaternion" and orientation is None:
        raise AnalysisError("orientation_source 'quaternion' needs the foot orientation")
    if n < 10:
        raise AnalysisError("too few samples for a foot trajectory")

    stance = np.zeros(n, bool)
    pos = np.full((n, 3), np.nan)
    vel = np.full((n, 3), np.nan)
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    valid = np.zeros(n, bool)
    g_all = []
    for seg in continuous_runs(t, cfg.max_gap_s):
        ts, ws, acc_seg = t[seg], gyr[seg], acc[seg]
        if ts.size < 10:
            continue
        sampling_rate_hz = 1.0 / float(np.median(np.diff(ts)))
        st = detect_stance(ws, acc_seg, sampling_rate_hz, cfg)
        runs = true_runs(st)
        if runs.shape[0] == 0:
            continue
        stance[seg] = st
        # 2. orientation with the tilt reset at every stance
        if cfg.orientation_source == "quaternion":
            q_rel = np.asarray(orientation, float)[seg]
        else:
            q_rel = integrate_gyro(ws, ts)
        q_seg = _tilt_reset(q_rel, acc_seg, ts, runs)
        quat[seg] = q_seg
        rot = from_wxyz(q_seg)
        # 3. acceleration in the global frame, gravity removed
        g = float(np.median(np.linalg.norm(acc_seg[st], axis=1)))
        g_all.append(g)
        a_g = rot.apply(acc_seg)
        a_g[:, 2] -= g
        v_raw = _cumtrapz(a_g, ts)
        # 4. velocity de-drifting between stances, linear in the drift clock
        clock = _drift_clock(a_g, ts, cfg.drift_acc_ref_m_s2)
        idx = np.flatnonzero(st)
        drift = np.column_stack([np.interp(clock, clock[idx], v_raw[idx, k]) for k in range(3)])
        v = v_raw - drift
        inside = np.zeros(ts.size, bool)
        inside[idx[0] : idx[-1] + 1] = True
        v[~inside] = 0.0
        p = _cumtrapz(v, ts)
        v[~inside] = np.nan
        p[~inside] = np.nan
        vel[seg], pos[seg], valid[seg] = v, p, inside
    if not stance.any():
        raise AnalysisError("no stance (zero-velocity) phase found in the foot signals")

    # pitch: forward axis turned into the global frame, its elevation
    if sagittal_axis is None:
        ml = estimate_sagittal_axis(gyr, t).axis
    else:
        ml = np.asarray(sagittal_axis, float).reshape(3)
        ml = ml / np.linalg.norm(ml)
    fwd = _forward_axis(ml, acc, stance)
    f_g = from_wxyz(quat).apply(fwd)
    pitch = np.degrees(np.arcsin(np.clip(f_g[:, 2], -1.0, 1.0)))
    return FootTrajectory(t, pos, vel, quat, stance, valid, pitch, ml, fwd, float(np.median(g_all)))


def _drift_clock(a_g: np.ndarray, t: np.ndarray, acc_ref_m_s2: float | None) -> np.ndarray:
    """Cumulative velocity-error variance, up to a factor: ``int 1 + (|a| / a_ref)^4 dt``.

    Time itself when ``acc_ref_m_s2`` is None (plain linear de-drifting).
    """
    if acc_ref_m_s2 is None:
        return t.copy()
    a2 = np.einsum("ij,ij->i", a_g, a_g) / acc_ref_m_s2**2
    variance_rate = 1.0 + a2 * a2
    return t[0] + _cumtrapz(variance_rate[:, None], t)[:, 0]


def _cumtrapz(x: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Cumulative trapezoidal integral along axis 0, starting at 0."""
    out = np.zeros_like(x)
    dt = np.diff(t)[:, None]
    np.cumsum(0.5 * (x[1:] + x[:-1]) * dt, axis=0, out=out[1:])
    return out


# --- per stride -----------------------------------------------------------------------------
def _stance_after(
    traj: FootTrajectory, hs_idx: np.ndarray, toe_off_idx: np.ndarray, max_stance: int
) -> np.ndarray:
    """First stance sample at or after each heel strike and before the next toe off (-1)."""
    st = traj.stance_idx
    to = np.sort(np.asarray(toe_off_idx, int))
    j = np.searchsorted(to, hs_idx, side="right")
    limit = np.where(j < to.size, to[np.minimum(j, max(to.size - 1, 0))], hs_idx + max_stance)
    limit = np.minimum(limit, hs_idx + max_stance) if to.size else limit
    k = np.searchsorted(st, hs_idx, side="left")
    first = np.where(k < st.size, st[np.minimum(k, max(st.size - 1, 0))], -1) if st.size else -1
    first = np.asarray(first)
    ok = (first >= 0) & (first < limit)
    ok &= traj.valid[np.clip(first, 0, traj.valid.size - 1)]
    return np.where(ok, first, -1)


def _clearance(tr: FootTrajectory, ka: np.ndarray, kb: np.ndarray) -> np.ndarray:
    """Largest height of the sensor above the line joining its positions at ka and kb."""
    t, z = tr.time_s, tr.position_m[:, 2]
    width = int(np.max(kb - ka)) + 1
    idx = np.minimum(ka[:, None] + np.arange(width)[None, :], kb[:, None])
    frac = (t[idx] - t[ka][:, None]) / (t[kb] - t[ka])[:, None]
    line = z[ka][:, None] + frac * (z[kb] - z[ka])[:, None]
    return np.max(z[idx] - line, axis=1)  # padding repeats kb, where the height is 0


def stride_parameters(
    trajectory: FootTrajectory,
    start_idx: np.ndarray,
    end_idx: np.ndarray,
    toe_off_idx: np.ndarray,
    max_stance_s: float = 1.5,
) -> StrideParameters:
    """Stride length, speed, clearance and foot angles per stride (heel strike to heel strike).

    ``start_idx`` / ``end_idx`` (k,) the sample indices of each stride's two heel strikes
    (e.g. ``Cycles.start_idx`` / ``end_idx``); ``toe_off_idx`` every toe off of the foot
    (e.g. ``GaitEvents.toe_off_idx``): it bounds the stance searched after each heel strike
    and gives the toe off inside each stride. ``max_stance_s`` bounds that search where no
    toe off follows.
    """
    tr = trajectory
    t = tr.time_s
    a = np.asarray(start_idx, int)
    b = np.asarray(end_idx, int)
    if a.shape != b.shape:
        raise AnalysisError("stride starts and ends must have the same length")
    to = np.sort(np.asarray(toe_off_idx, int))
    sampling_rate_hz = 1.0 / float(np.median(np.diff(t)))
    max_stance = round(max_stance_s * sampling_rate_hz)
    sa = _stance_after(tr, a, to, max_stance)
    sb = _stance_after(tr, b, to, max_stance)
    ok = (sa >= 0) & (sb > sa)
    # no pause between the two stances
    gap_at = np.flatnonzero(np.diff(t) > GAP_S)
    ok &= np.searchsorted(gap_at, sa) == np.searchsorted(gap_at, sb)
    pa = tr.position_m[np.clip(sa, 0, t.size - 1)]
    pb = tr.position_m[np.clip(sb, 0, t.size - 1)]
    d = pb - pa
    length = np.where(ok, np.hypot(d[:, 0], d[:, 1]), np.nan)
    speed = length / (t[b] - t[a]) if a.size else np.empty(0)
    clearance = np.full(a.size, np.nan)
    # windows padded to one length; the few long ones (a pause without a gap) one by one
    short = ok & (sb - sa <= 2 * max_stance)
    if short.any():
        clearance[short] = _clearance(tr, sa[short], sb[short])
    for i in np.flatnonzero(ok & ~short):
        clearance[i] = _clearance(tr, sa[i : i + 1], sb[i : i + 1])[0]
    # toe off inside each stride
    j = np.searchsorted(to, a, side="right")
    to_in = to[np.minimum(j, max(to.size - 1, 0))] if to.size else np.full(a.size, -1)
    has_to = (j < to.size) & (to_in < b) if to.size else np.zeros(a.size, bool)
    angle_hs = np.where(tr.valid[a], tr.pitch_deg[a], np.nan) if a.size else np.empty(0)
    to_c = np.clip(to_in, 0, t.size - 1)
    angle_to = np.where(has_to & tr.valid[to_c], tr.pitch_deg[to_c], np.nan)
    return StrideParameters(
        a, b, t[a], t[b], length, speed, clearance, angle_hs, angle_to.astype(float)
    )


def stride_parameters_of_cycles(trajectory: FootTrajectory, cycles, events) -> StrideParameters:
    """:func:`stride_parameters` for every candidate cycle of ``cycles`` (a ``Cycles``),
    with the toe offs of ``events`` (a ``GaitEvents``); ``.select(cycles.accepted)`` keeps
    the accepted ones."""
    return stride_parameters(trajectory, cycles.start_idx, cycles.end_idx, events.toe_off_idx)


def recording_strides(
    recording,
    cycles: dict,
    toe_off_idx: dict[str, np.ndarray],
    settings: TrajectorySettings | None = None,
) -> tuple[dict[str, StrideParameters], dict[str, str]]:
    """Stride parameters of every foot of a recording that has gyroscope and accelerometer.

    ``recording`` a :class:`~gaitdash.core.recording.Recording`; ``cycles`` side ->
    :class:`~gaitdash.core.cycles.Cycles` (all candidates; the result has one entry per
    candidate, select ``cycles[side].accepted`` for the accepted ones); ``toe_off_idx``
    side -> every toe off of that foot. Returns the parameters per side and, per side
    left out, the reason in words.
    """
    out: dict[str, StrideParameters] = {}
    why: dict[str, str] = {}
    for side, cyc in cycles.items():
        name = f"{side}_foot"
        gyro, acc = recording.gyro.get(name), recording.acc.get(name)
        missing = [w for w, x in (("gyroscope", gyro), ("accelerometer", acc)) if x is None]
        if missing:
            why[side] = f"sensor {name} has no {' or '.join(missing)} columns"
            continue
        try:
            tr = foot_trajectory(
                recording.time_s, gyro, acc, recording.quaternions.get(name), settings
            )
        except AnalysisError as exc:
            why[side] = f"{name}: {exc}"
            continue
        out[side] = stride_parameters(tr, cyc.start_idx, cyc.end_idx, toe_off_idx[side])
    return out, why


__all__ = [
    "FootTrajectory",
    "StrideParameters",
    "TrajectorySettings",
    "detect_stance",
    "foot_trajectory",
    "integrate_gyro",
    "prefix_product",
    "recording_strides",
    "stance_statistic",
    "stride_parameters",
    "stride_parameters_of_cycles",
    "true_runs",
]
