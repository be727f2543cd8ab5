"""One timeline for sensors on different ports and clocks: :class:`Aligner`.

Sensors on separate ports (one Xsens or WitMotion per USB port) each stamp samples with
their own clock, started at a different moment and running at a slightly different speed;
their batches also arrive with different delays. The joint-angle pipeline needs all
sensors at the same instants. The aligner is pure (no threads, no clock reads): feed it
batches with :meth:`Aligner.add`, take aligned frames with :meth:`Aligner.pull`.

Method
    1. **Common clock: host receipt time.** Each sensor's device time ``t`` is mapped to
       host time as ``t + offset``. The offset is the minimum of ``received_s - t`` over
       the last ``offset_window_s`` (10 s) of that sensor's samples: the sample that came
       through fastest fixes the mapping, slower ones are not allowed to drag it. The
       sliding window follows clock drift (tens of ppm: a few ms per minute); a jump of the
       offset by more than ``max_jump_s`` (a device clock restart) resets the estimate.
       Mapped times are therefore "when this sample would have arrived on the fastest
       path"; sensors are aligned to within the difference of their ports' minimum
       transport delays (about 1 ms between USB serial ports), not better.
    2. **Output grid.** Times ``k / rate_hz`` on the host clock, from the first sample of
       the first sensor seen.
    3. **Waiting for late sensors.** A grid time ``T`` is emitted as soon as every sensor
       has a sample at or after ``T`` (mapped), or, at the latest, when the host clock
       (``now_s``, by default the newest receipt time seen) passes ``T + delay_s``: the
       fixed output delay (default 50 ms) up to which a late sensor is waited for.
    4. **Resampling.** SLERP between the two samples that bracket ``T`` (``method=
       "nearest"``: the closer one), if they are at most ``max_gap_s`` apart; otherwise
       the sensor is missing at ``T``: a NaN row and ``present`` False. Samples that
       arrive after their grid times were emitted are used for later grid times only.

Reports (:meth:`Aligner.report`): per sensor the rate (from device time), drops (gaps of
more than 1.5 intervals), latency (receipt minus mapped time: the delay above the fastest
path), the offset, and how many grid points it was missing from.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from .base import SampleBatch
from .tracking import sliding_min


@dataclass(frozen=True)
class AlignedFrames:
    """Samples of every sensor on one grid: ``time_s`` (m,) host-clock seconds,
    ``quaternions`` sensor -> (m, 4) (NaN rows where missing), ``present`` sensor -> (m,)."""

    time_s: np.ndarray
    quaternions: dict[str, np.ndarray]
    present: dict[str, np.ndarray]

    def __len__(self) -> int:
        return int(self.time_s.shape[0])


@dataclass(frozen=True)
class AlignmentReport:
    sensor: str
    rate_hz: float  #: from device time over the buffered samples (nan before 2 samples)
    dropped: int
    latency_ms: float | None  #: mean delay above the fastest path, recent samples
    offset_s: float | None  #: host time minus device time
    missing: int  #: grid points emitted without this sensor
    samples: int


class _Track:
    """One sensor's buffered samples (device time), offset estimate and counters."""

    def __init__(self):
        self.t = np.empty(0)
        self.q = np.empty((0, 4))
        self.floor: deque[tuple[float, float]] = deque()  # (receipt, min received - t)
        self.offset: float | None = None
        self.latency: deque[float] = deque(maxlen=200)
        self.dts: deque[float] = deque(maxlen=64)
        self.last_t: float | None = None
        self.dropped = 0
        self.missing = 0
        self.samples = 0
        self.resets = 0


class Aligner:
    """Align per-sensor batches onto one grid at ``rate_hz`` (see the module docstring)."""

    def __init__(self, sensors, rate_hz: float = 100.0, delay_s: float = 0.05,
                 max_gap_s: float = 0.1, method: str = "slerp", offset_window_s: float = 10.0,
                 max_jump_s: float = 1.0):
        if method not in ("slerp", "nearest"):
            raise ValueError("method must be 'slerp' or 'nearest'")
        if rate_hz <= 0 or delay_s < 0 or max_gap_s <= 0:
            raise ValueError("rate_hz and max_gap_s must be positive, delay_s not negative")
        self.sensors = list(sensors)
        self.rate_hz = float(rate_hz)
        self.delay_s = float(delay_s)
        self.max_gap_s = float(max_gap_s)
        self.method = method
        self.offset_window_s = float(offset_window_s)
        self.max_jump_s = float(max_jump_s)
        self._tracks = {s: _Track() for s in self.sensors}
        self._k_next: int | None = None  # index of the next grid time (k / rate_hz)
        self._latest_receipt = -np.inf
        self.ignored = 0

    # -- input --
    def add(self, batch: SampleBatch) -> None:
        """Buffer a batch; batches of sensors not in :attr:`sensors` are counted and ignored."""
        tr = self._tracks.get(batch.sensor)
        if tr is None:
            self.ignored += len(batch)
            return
        if len(batch) == 0:
            return
        t = np.asarray(batch.time_s, dtype=float)
        q = np.asarray(batch.quaternions, dtype=float)
        rec = np.asarray(batch.received_s, dtype=float)
        self._latest_receipt = max(self._latest_receipt, float(rec.max()))
        # 1. offset: sliding minimum of received - t; a jump means the device clock restarted
        d = rec - t
        d_min = float(d.min())
        if tr.offset is not None and abs(d_min - tr.offset) > self.max_jump_s:
            tr.t, tr.q = np.empty(0), np.empty((0, 4))
            tr.floor.clear()
            tr.last_t = None
            tr.resets += 1
        tr.offset = sliding_min(tr.floor, float(rec[-1]), d_min, self.offset_window_s)
        # keep device time increasing within the track
        if tr.last_t is not None:
            keep = t > tr.last_t
            t, q, d = t[keep], q[keep], d[keep]
        if t.size == 0:
            return
        keep = np.concatenate([[True], np.diff(t) > 0])
        t, q, d = t[keep], q[keep], d[keep]
        # drops: gaps of more than 1.5 nominal intervals
        dts = np.diff(t, prepend=tr.last_t) if tr.last_t is not None else np.diff(t)
        if dts.size:
            # the median interval, refreshed every 64 batches (a median per batch dominated
            # the live path's CPU at 7 x 100 Hz)
            tr.n_batches = getattr(tr, "n_batches", 0) + 1
            if len(tr.dts) >= 8 and (tr.n_batches % 64 == 1 or getattr(tr, "nominal", None) is None):
                tr.nominal = float(np.median(tr.dts))
            nominal = getattr(tr, "nominal", None) or 1.0 / self.rate_hz
            big = dts[dts > 1.5 * nominal]
            tr.dropped += int(np.sum(np.rint(big / nominal) - 1))
            tr.dts.extend(dts.tolist())
        tr.latency.extend((d - tr.offset).tolist())
        tr.last_t = float(t[-1])
        tr.samples += t.size
        tr.t = np.concatenate([tr.t, t])
        tr.q = np.concatenate([tr.q, q])
        if tr.t[-1] - tr.t[0] > self.offset_window_s:  # pull() not called: bound the buffer
            cut = int(np.searchsorted(tr.t, tr.t[-1] - self.offset_window_s))
            tr.t, tr.q = tr.t[cut:], tr.q[cut:]
        if self._k_next is None:
            self._k_next = int(np.ceil((t[0] + tr.offset) * self.rate_hz - 1e-9))

    # -- output --
    def pull(self, now_s: float | None = None) -> AlignedFrames | None:
        """Frames for every grid time that is ready (step 3); None when there is none yet."""
        if self._k_next is None:
            return None
        now = self._latest_receipt if now_s is None else float(now_s)
        # every sensor has data up to here: no need to wait for anyone
        heads = [tr.t[-1] + tr.offset if tr.t.size else -np.inf for tr in self._tracks.values()]
        limit = max(now - self.delay_s, min(heads))
        k_last = int(np.floor(limit * self.rate_hz + 1e-9))
        if k_last < self._k_next:
            return None
        grid = np.arange(self._k_next, k_last + 1) / self.rate_hz
        self._k_next = k_last + 1
        quats, present = {}, {}
        for s, tr in self._tracks.items():
            quats[s], present[s] = self._resample(tr, grid)
            tr.missing += int((~present[s]).sum())
        return AlignedFrames(grid, quats, present)

    def _resample(self, tr: _Track, grid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        m = grid.size
        out = np.full((m, 4), np.nan)
        ok = np.zeros(m, dtype=bool)
        n = tr.t.size
        if n == 0:
            return out, ok
        td = grid - tr.offset
        hi = np.searchsorted(tr.t, td, side="left")  # first sample at or after td
        exact = (hi < n) & (tr.t[np.minimum(hi, n - 1)] == td)
        lo = hi - 1
        inside = (lo >= 0) & (hi < n)
        lo_c, hi_c = np.clip(lo, 0, n - 1), np.clip(hi, 0, n - 1)
        gap = tr.t[hi_c] - tr.t[lo_c]
        ok = exact | (inside & (gap <= self.max_gap_s))
        if ok.any():
            i0, i1 = lo_c[ok], hi_c[ok]
            span = np.where(gap[ok] > 0, gap[ok], 1.0)
            u = np.where(exact[ok], 1.0, (td[ok] - tr.t[i0]) / span)
            if self.method == "nearest":
                out[ok] = np.where((u < 0.5)[:, None], tr.q[i0], tr.q[i1])
            else:
                out[ok] = slerp(tr.q[i0], tr.q[i1], u)
        # forget samples no later grid time can need (keep one before the last grid time)
        cut = max(0, int(np.searchsorted(tr.t, td[-1], side="right")) - 1)
        if cut:
            tr.t, tr.q = tr.t[cut:], tr.q[cut:]
        return out, ok

    # -- reports --
    def report(self) -> dict[str, AlignmentReport]:
        out = {}
        for s, tr in self._tracks.items():
            rate = 1.0 / float(np.median(tr.dts)) if len(tr.dts) else float("nan")
            lat = 1000.0 * float(np.mean(tr.latency)) if tr.latency else None
            out[s] = AlignmentReport(s, rate, tr.dropped, lat, tr.offset, tr.missing, tr.samples)
        return out


def slerp(q0: np.ndarray, q1: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Row-wise spherical interpolation of scalar-first unit quaternions (sign-safe)."""
    q0 = np.asarray(q0, float)
    q1 = np.asarray(q1, float)
    u = np.asarray(u, float)[:, None]
    dot = np.einsum("ij,ij->i", q0, q1)
    q1 = np.where((dot < 0)[:, None], -q1, q1)  # the short way round
    dot = np.abs(dot)[:, None]
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin = np.sin(theta)
    small = sin < 1e-6
    with np.errstate(invalid="ignore", divide="ignore"):
        a = np.where(small, 1.0 - u, np.sin((1.0 - u) * theta) / sin)
        b = np.where(small, u, np.sin(u * theta) / sin)
    q = a * q0 + b * q1
    return q / np.linalg.norm(q, axis=1, keepdims=True)
