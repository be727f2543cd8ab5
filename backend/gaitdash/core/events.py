"""Heel strike and toe off from the foot's sagittal angular velocity (paper Section 4.2).

Steps (mirrored in :meth:`GaitEventDetector.detect`):

1. Sagittal angular velocity of the foot body frame (Eq. 9, robust discrete form): the
   component about the foot's mediolateral x axis, positive when the toes rotate up.
2. Zero-phase Butterworth low-pass.
3. Mid-swing peaks: the maximum of each positive lobe, above a height, at a minimum spacing.
4. Heel strike: the minimum of the first negative lobe after each peak; toe off: the
   minimum of the last negative lobe before it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from .errors import AnalysisError
from .recording import GAP_S
from .rotations import body_angular_velocity


@dataclass(frozen=True)
class GaitEvents:
    """Detected events of one foot, times in seconds (sorted)."""

    heel_strike_s: np.ndarray
    toe_off_s: np.ndarray
    mid_swing_s: np.ndarray
    heel_strike_idx: np.ndarray
    toe_off_idx: np.ndarray
    mid_swing_idx: np.ndarray


def foot_sagittal_velocity_dps(foot_body: Rotation, time_s: np.ndarray) -> np.ndarray:
    """Angular velocity of the foot body frame about its x (mediolateral) axis, deg/s."""
    return np.degrees(body_angular_velocity(foot_body, time_s)[:, 0])


def _segments(time_s: np.ndarray, max_gap_s: float) -> list[slice]:
    """Runs of samples without a pause longer than ``max_gap_s``."""
    cut = np.flatnonzero(np.diff(time_s) > max_gap_s) + 1
    bounds = np.concatenate([[0], cut, [time_s.size]])
    return [slice(a, b) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]


class GaitEventDetector:
    """Detect heel strikes and toe offs in a foot's sagittal angular velocity.

    Settings: ``cutoff_hz`` low-pass cut-off; ``min_peak_dps`` the smallest mid-swing peak
    (deg/s); ``min_stride_s`` the shortest time
    between mid-swing peaks; ``hs_window`` / ``to_window`` the longest negative lobe searched
    for the heel-strike / toe-off minimum, as fractions of the local stride time.
    """

    def __init__(
        self,
        cutoff_hz: float = 8.0,
        min_peak_dps: float = 100.0,
        min_stride_s: float = 0.6,
        hs_window: float = 0.25,
        to_window: float = 0.35,
        max_gap_s: float = GAP_S,
    ):
        self.cutoff_hz = cutoff_hz
        self.min_peak_dps = min_peak_dps
        self.min_stride_s = min_stride_s
        self.hs_window = hs_window
        self.to_window = to_window
        self.max_gap_s = max_gap_s

    def filtered(self, omega_dps: np.ndarray, sampling_rate_hz: float) -> np.ndarray:
        """Zero-phase Butterworth low-pass (step 2).

        Applies ``|H(f)|^2 = 1 / (1 + (f/fc)^4)``, the magnitude of a 2nd-order Butterworth
        filter run forwards and backwards (what ``filtfilt`` does), in the frequency domain
        after odd-reflection padding of one cut-off period at each end.
        """
        x = np.asarray(omega_dps, dtype=float)
        if self.cutoff_hz >= 0.5 * sampling_rate_hz or x.size < 8:
            return x.copy()
        pad = min(x.size - 1, int(np.ceil(3 * sampling_rate_hz / self.cutoff_hz)))
        ext = np.concatenate([2 * x[0] - x[pad:0:-1], x, 2 * x[-1] - x[-2:-pad - 2:-1]])
        n_fft = 1 << int(np.ceil(np.log2(ext.size)))
        f = np.fft.rfftfreq(n_fft, d=1.0 / sampling_rate_hz)
        spectrum = np.fft.rfft(ext, n_fft) / (1.0 + (f / self.cutoff_hz) ** 4)
        return np.fft.irfft(spectrum, n_fft)[pad : pad + x.size]

    def detect(self, omega_dps: np.ndarray, time_s: np.ndarray) -> GaitEvents:
        """Events from a sagittal angular velocity (deg/s, toes-up positive) sampled at ``time_s``."""
        t = np.asarray(time_s, dtype=float)
        w_all = np.asarray(omega_dps, dtype=float)
        if t.shape != w_all.shape:
            raise AnalysisError("angular velocity and time must have the same length")
        hs_all, to_all, ms_all = [], [], []
        for seg in _segments(t, self.max_gap_s):
            ts = t[seg]
            if ts.size < 10:
                continue
            rate = 1.0 / np.median(np.diff(ts))
            # 2. low-pass
            w = self.filtered(w_all[seg], rate)
            # 3. mid-swing peaks
            peaks = _lobe_peaks(w, self.min_peak_dps, max(1, int(self.min_stride_s * rate)))
            if peaks.size == 0:
                continue
            # local stride time: spacing of neighbouring peaks (median where unknown)
            spacing = np.diff(peaks)
            typical = np.median(spacing) if spacing.size else rate * 1.1
            stride = np.minimum(np.concatenate([spacing, [typical]]), 1.5 * typical)
            stride_before = np.minimum(np.concatenate([[typical], spacing]), 1.5 * typical)
            # 4. heel strike: minimum of the first negative lobe after the peak; toe off:
            # minimum of the last negative lobe before it (robust to swing with two bumps)
            neg = np.flatnonzero((w[:-1] >= 0) & (w[1:] < 0)) + 1  # enters a negative lobe
            pos = np.flatnonzero((w[:-1] < 0) & (w[1:] >= 0)) + 1  # leaves it
            n = ts.size
            z1 = _next(neg, peaks, n)
            z2 = np.minimum(_next(pos, z1, n), z1 + (self.hs_window * stride).astype(int))
            hs = _window_argmin(w, z1, z2)
            u2 = _prev(pos, peaks)
            u1 = np.maximum(_prev(neg, u2), u2 - (self.to_window * stride_before).astype(int))
            to = _window_argmin(w, u1, u2)
            ok_hs = (z1 < n) & (hs > peaks) & (z1 - peaks < 0.6 * stride) & (hs < n - 1)
            ok_to = (u2 >= 0) & (to > 0) & (to < peaks) & (peaks - u2 < 0.5 * stride_before)
            ok_hs &= w[np.clip(hs, 0, n - 1)] < 0
            ok_to &= w[np.clip(to, 0, n - 1)] < 0
            off = seg.start
            hs_all.append(hs[ok_hs] + off)
            to_all.append(to[ok_to] + off)
            ms_all.append(peaks + off)
        cat = lambda xs: np.concatenate(xs).astype(int) if xs else np.empty(0, dtype=int)
        hs_i, to_i, ms_i = cat(hs_all), cat(to_all), cat(ms_all)
        return GaitEvents(t[hs_i], t[to_i], t[ms_i], hs_i, to_i, ms_i)


def _lobe_peaks(w: np.ndarray, min_height: float, min_distance: int) -> np.ndarray:
    """Index of the maximum of every positive lobe of ``w`` higher than ``min_height``.

    Of two peaks closer than ``min_distance`` samples the lower is dropped.
    """
    positive = w > 0
    if not positive.any():
        return np.empty(0, dtype=int)
    starts = np.flatnonzero(positive & ~np.concatenate([[False], positive[:-1]]))
    lobe = np.cumsum(np.concatenate([[False], positive[1:] & ~positive[:-1]]))
    if positive[0]:
        lobe = lobe + 1  # the first lobe starts at sample 0
    lobe_max = np.maximum.reduceat(np.where(positive, w, -np.inf), starts)
    # first index of each lobe's maximum
    cand = np.flatnonzero(positive & (w == lobe_max[np.clip(lobe - 1, 0, starts.size - 1)]))
    _, first = np.unique(lobe[cand], return_index=True)
    peaks = cand[first]
    peaks = peaks[w[peaks] > min_height]
    # enforce the spacing: a loop over the few close pairs, not over samples
    while peaks.size > 1:
        gaps = np.diff(peaks)
        k = int(np.argmin(gaps))
        if gaps[k] >= min_distance:
            break
        drop = k if w[peaks[k]] < w[peaks[k + 1]] else k + 1
        peaks = np.delete(peaks, drop)
    return peaks


def _next(crossings: np.ndarray, idx: np.ndarray, n: int) -> np.ndarray:
    """First crossing at or after each index (``n`` where none)."""
    j = np.searchsorted(crossings, idx, side="left")
    return np.where(j < crossings.size, crossings[np.minimum(j, crossings.size - 1)], n) \
        if crossings.size else np.full(idx.shape, n)


def _prev(crossings: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Last crossing strictly before each index (-1 where none)."""
    j = np.searchsorted(crossings, idx, side="left") - 1
    return np.where(j >= 0, crossings[np.maximum(j, 0)], -1) if crossings.size \
        else np.full(idx.shape, -1)


def _window_argmin(w: np.ndarray, start: np.ndarray, stop: np.ndarray) -> np.ndarray:
    """Index of the minimum of ``w[start_i:stop_i]`` for every window (clipped to the array).

    Vectorised over windows by padding them to one length; returns -1 for empty windows.
    """
    n = w.size
    start = np.clip(start, 0, n)
    stop = np.clip(stop, 0, n)
    length = int(np.max(stop - start, initial=0))
    if length == 0:
        return np.full(start.shape, -1)
    idx = start[:, None] + np.arange(length)[None, :]
    valid = idx < stop[:, None]
    vals = np.where(valid, w[np.clip(idx, 0, n - 1)], np.inf)
    best = np.argmin(vals, axis=1)
    out = start + best
    return np.where(np.isfinite(vals[np.arange(len(best)), best]), out, -1)
