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
       offset by more than ``max_jump_s`` (a device clock restart) resets the estimate,
       except a jump up while the device time simply went on (samples delivered late by a
       busy machine, which keep the offset).
       Mapped times are therefore "when this sample would have arrived on the fastest
       path"; sensors are aligned to within the difference of their ports' minimum
       transport delays (about 1 ms between USB serial ports), not better.
    2. **Output grid.** Times ``t0 + k / sampling_rate_hz`` on the host clock, ``t0`` the first
       sample seen. The grid's phase follows the *reference sensor* (the first of
       ``sensors`` with data): when its newest sample lies more than ``snap_s / 2`` off the
       grid (the offset estimate settling at start-up, clock drift of tens of ppm), the grid
       is moved onto it, once, by less than half an interval (counted in ``rephased``).
       Sensors sharing the reference's clock (one bridge on one port) therefore sit on the
       grid and are neither interpolated nor waited for.
    3. **Waiting for late sensors.** A grid time ``T`` is emitted as soon as every sensor
       has a sample at or after ``T - snap_s`` (mapped), or, at the latest, when the host
       clock (``now_s``, by default the newest receipt time seen) passes ``T + delay_s``:
       the fixed output delay (default 50 ms) up to which a late sensor is waited for.
    4. **Resampling.** A sample within ``snap_s`` (default 0.5 ms, at most 5 % of the
       interval) of ``T`` is taken as it is; otherwise SLERP between the two samples that
       bracket ``T`` (``method="nearest"``: the closer one), if they are at most
       ``max_gap_s`` apart; otherwise the sensor is missing at ``T``: a NaN row and
       ``present`` False. Samples that arrive after their grid times were emitted are used
       for later grid times only. Sensors on other clocks (one per port) are interpolated
       and may be waited for up to one sample interval. Gyroscope and accelerometer samples
       (when the batches carry them) follow the same choice: taken as they are when
       snapped, linearly interpolated otherwise, NaN where the quaternion is missing or the
       sample had none.

Reports (:meth:`Aligner.report`): per sensor the measured rate (from device time), drops (gaps of
more than 1.5 intervals), latency (receipt minus mapped time: the delay above the fastest
path), the offset, and how many grid points it was missing from.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from itertools import pairwise

import numpy as np

from .base import SampleBatch
from .tracking import GapCounter, sliding_min


@dataclass(frozen=True)
class AlignedFrames:
    """Samples of every sensor on one grid: ``time_s`` (m,) host-clock seconds,
    ``quaternions`` sensor -> (m, 4) (NaN rows where missing), ``present`` sensor -> (m,);
    ``gyro`` (rad/s) / ``acc`` (m/s²) sensor -> (m, 3) in the sensor frame (NaN rows where
    missing), None while no batch has carried any."""

    time_s: np.ndarray
    quaternions: dict[str, np.ndarray]
    present: dict[str, np.ndarray]
    gyro: dict[str, np.ndarray] | None = None
    acc: dict[str, np.ndarray] | None = None

    def __len__(self) -> int:
        return int(self.time_s.shape[0])


@dataclass(frozen=True)
class AlignmentReport:
    sensor: str
    measured_rate_hz: float  #: from device time over the buffered samples (nan before 2 samples)
    dropped: int
    latency_ms: float | None  #: mean delay above the fastest path, recent samples
    offset_s: float | None  #: host time minus device time
    missing: int  #: grid points emitted without this sensor
    samples: int


class _Track:
    """One sensor's buffered samples (device time), offset estimate and counters."""

    def __init__(self, interval_s: float):
        self.t = np.empty(0)
        self.q = np.empty((0, 4))
        self.r = np.empty((0, 6))  # gyro (rad/s) then acc (m/s²), NaN where none
        self.floor: deque[tuple[float, float]] = deque()  # (receipt, min received - t)
        self.offset: float | None = None
        self.latency: deque[float] = deque(maxlen=200)
        self.gaps = GapCounter(interval_s, min_intervals=8, refresh=64)  # drops, rate
        self.dropped = 0
        self.missing = 0
        self.samples = 0
        self.resets = 0


class Aligner:
    """Align per-sensor batches onto one grid at ``sampling_rate_hz`` (samples per second,
    the rate the device states: there is no assumed one; see the module docstring)."""

    def __init__(
        self,
        sensors,
        sampling_rate_hz: float,
        delay_s: float = 0.05,
        max_gap_s: float = 0.1,
        method: str = "slerp",
        offset_window_s: float = 10.0,
        max_jump_s: float = 1.0,
        snap_s: float | None = None,
    ):
        if method not in ("slerp", "nearest"):
            raise ValueError("method must be 'slerp' or 'nearest'")
        if sampling_rate_hz <= 0 or delay_s < 0 or max_gap_s <= 0:
            raise ValueError(
                "sampling_rate_hz and max_gap_s must be positive, delay_s not negative"
            )
        self.sensors = list(sensors)
        self.sampling_rate_hz = float(sampling_rate_hz)
        self.delay_s = float(delay_s)
        self.max_gap_s = float(max_gap_s)
        self.method = method
        self.offset_window_s = float(offset_window_s)
        self.max_jump_s = float(max_jump_s)
        self._tracks = {s: _Track(1.0 / self.sampling_rate_hz) for s in self.sensors}
        #: a sample this close to a grid time is taken as is (default 0.5 ms, at most 5 %
        #: of the interval): sensors sharing one clock are never interpolated or waited for
        self.snap_s = min(5e-4, 0.05 / self.sampling_rate_hz) if snap_s is None else float(snap_s)
        self._t0: float | None = None  # host time of grid point 0
        self._k_next = 0  # index of the next grid time, t0 + k / sampling_rate_hz
        self.rephased = 0
        self._latest_receipt = -np.inf
        self.ignored = 0
        self.has_raw = False  #: a batch carried gyroscope or accelerometer samples
        #: the most any sample arrived after its mapped time (s): how far the host fell
        #: behind the sensors (a busy machine); the caller may reset it
        self.max_latency_s = 0.0

    # -- input --
    def add(self, batch: SampleBatch) -> None:
        """Buffer a batch; batches of sensors not in :attr:`sensors` are counted and ignored.

        Live batches hold a handful of samples, so the bookkeeping is plain Python on lists:
        a numpy call on a 2-element array costs more than the arithmetic it saves.
        """
        tr = self._tracks.get(batch.sensor)
        if tr is None:
            self.ignored += len(batch)
            return
        if len(batch) == 0:
            return
        t = np.asarray(batch.time_s, dtype=float)
        q = np.asarray(batch.quaternions, dtype=float)
        rec = np.asarray(batch.received_s, dtype=float)
        g, a = batch.gyro_rad_s, batch.acc_m_s2
        if g is not None or a is not None:
            self.has_raw = True
        nan3 = np.full((t.size, 3), np.nan)
        r = np.hstack(
            [
                nan3 if g is None else np.asarray(g, float),
                nan3 if a is None else np.asarray(a, float),
            ]
        )
        tl = t.tolist()
        dl = (rec - t).tolist()
        self._latest_receipt = max(self._latest_receipt, max(rec.tolist()))
        # 1. offset: sliding minimum of received - t; a jump means the device clock restarted,
        # unless its time simply went on and the samples came late (a busy machine's catch-up:
        # received - t then jumps up, and the window's minimum keeps the old offset)
        d_min = min(dl)
        last = tr.gaps.last_t
        late = (
            (last is not None and d_min > tr.offset and 0.0 < tl[0] - last <= self.max_jump_s)
            if tr.offset is not None
            else False
        )
        if tr.offset is not None and abs(d_min - tr.offset) > self.max_jump_s and not late:
            tr.t, tr.q, tr.r = np.empty(0), np.empty((0, 4)), np.empty((0, 6))
            tr.floor.clear()
            tr.gaps.last_t = None
            tr.resets += 1
        tr.offset = sliding_min(tr.floor, float(rec[-1]), d_min, self.offset_window_s)
        # keep device time increasing within the track
        prev = tr.gaps.last_t
        if not ((prev is None or tl[0] > prev) and all(b > a for a, b in pairwise(tl))):
            keep, last = [], -np.inf if prev is None else prev
            for i, x in enumerate(tl):
                if x > last:
                    keep.append(i)
                    last = x
            if not keep:
                return
            t, q, r = t[keep], q[keep], r[keep]
            tl, dl = [tl[i] for i in keep], [dl[i] for i in keep]
        tr.dropped += tr.gaps.feed(tl)
        off = tr.offset
        tr.latency.extend(x - off for x in dl)
        self.max_latency_s = max(self.max_latency_s, max(dl) - off)
        tr.samples += len(tl)
        tr.t = np.concatenate((tr.t, t))
        tr.q = np.concatenate((tr.q, q))
        tr.r = np.concatenate((tr.r, r))
        if tl[-1] - float(tr.t[0]) > self.offset_window_s:  # pull() not called: bound it
            cut = int(np.searchsorted(tr.t, tl[-1] - self.offset_window_s))
            tr.t, tr.q, tr.r = tr.t[cut:], tr.q[cut:], tr.r[cut:]
        if self._t0 is None:
            self._t0 = tl[0] + off

    @property
    def clock_s(self) -> float:
        """The host clock as the aligner sees it: the newest receipt time (-inf before any)."""
        return self._latest_receipt

    @property
    def newest_sample_s(self) -> float:
        """The newest buffered sample of any sensor, on the host clock (-inf before any):
        a clock that advances with the data, not with when the process got to run."""
        heads = [tr.t[-1] + tr.offset for tr in self._tracks.values() if tr.t.size]
        return max(heads) if heads else -np.inf

    def heads_s(self) -> dict[str, float]:
        """Each sensor's newest buffered sample on the host clock (-inf while it has none)."""
        return {
            s: float(tr.t[-1] + tr.offset) if tr.t.size and tr.offset is not None else -np.inf
            for s, tr in self._tracks.items()
        }

    @property
    def next_time_s(self) -> float | None:
        """The next grid time :meth:`pull` will emit (None before the first sample)."""
        return None if self._t0 is None else self._t0 + self._k_next / self.sampling_rate_hz

    # -- output --
    def pull(self, now_s: float | None = None) -> AlignedFrames | None:
        """Frames for every grid time that is ready (step 3); None when there is none yet."""
        if self._t0 is None:
            return None
        now = self._latest_receipt if now_s is None else float(now_s)
        period = 1.0 / self.sampling_rate_hz
        tracks = [self._tracks[s] for s in self.sensors]
        self._follow_reference(tracks, period)
        # every sensor has data up to here: no need to wait for anyone
        heads = [tr.t[-1] + tr.offset if tr.t.size else -np.inf for tr in tracks]
        limit = max(now - self.delay_s, min(heads) + self.snap_s)
        k_last = int(np.floor((limit - self._t0) * self.sampling_rate_hz + 1e-9))
        if k_last < self._k_next:
            return None
        grid = self._t0 + np.arange(self._k_next, k_last + 1) * period
        self._k_next = k_last + 1
        quats, present, raw = self._resample(tracks, grid)
        for tr, ok in zip(tracks, present.values(), strict=True):
            tr.missing += int(ok.size - np.count_nonzero(ok))
        if raw is None:
            return AlignedFrames(grid, quats, present)
        gyro = {s: v[:, :3] for s, v in raw.items()}
        acc = {s: v[:, 3:] for s, v in raw.items()}
        return AlignedFrames(grid, quats, present, gyro, acc)

    def _follow_reference(self, tracks: list[_Track], period: float) -> None:
        """Step 2: move the grid's phase onto the reference sensor's newest sample when they
        are more than half the snap tolerance apart (start-up, clock drift)."""
        ref = next((tr for tr in tracks if tr.t.size), None)
        if ref is None or ref.offset is None or self._t0 is None:
            return
        t_next = self._t0 + self._k_next * period
        cycles = (ref.t[-1] + ref.offset - t_next) / period
        shift = (cycles - round(cycles)) * period  # in [-period/2, period/2]
        if abs(shift) > 0.5 * self.snap_s:
            self._t0, self._k_next = t_next + shift, 0
            self.rephased += 1

    def _resample(self, tracks: list[_Track], grid: np.ndarray):
        """Step 4 for every sensor at once: the sensors' mapped times are laid end to end on
        one axis (sensor i shifted by i x span) so that one ``searchsorted`` and one SLERP
        serve all of them; per-call numpy overhead, not arithmetic, is the live path's cost."""
        n_s, m = len(tracks), grid.size
        sizes = np.array([tr.t.size for tr in tracks])
        out = np.full((n_s * m, 4), np.nan)
        raw = np.full((n_s * m, 6), np.nan) if self.has_raw else None
        ok = np.zeros(n_s * m, dtype=bool)
        if sizes.sum():
            base = grid[0]
            filled = np.flatnonzero(sizes)  # sensors with buffered samples
            rel = [tracks[i].t + (tracks[i].offset - base) for i in filled]  # mapped - base
            lo_all = min(0.0, min(float(r[0]) for r in rel))
            span = max(float(grid[-1] - base), max(float(r[-1]) for r in rel)) - lo_all + 1.0
            keys = np.concatenate(
                [r + (i * span - lo_all) for i, r in zip(filled, rel, strict=True)]
            )
            q_all = np.concatenate([tracks[i].q for i in filled])
            first = np.cumsum(sizes) - sizes  # each sensor's first index in keys
            starts = np.repeat(first, m)
            ends = starts + np.repeat(sizes, m)
            shift = np.arange(n_s) * span - lo_all - base
            query = (grid[None, :] + shift[:, None]).ravel()
            c = np.searchsorted(keys, query - self.snap_s)  # first sample >= T - snap
            has_c = c < ends
            c_c = np.minimum(c, keys.size - 1)
            snapped = has_c & (keys[c_c] <= query + self.snap_s)
            lo = np.maximum(c - 1, 0)
            gap = keys[c_c] - keys[lo]
            interp = has_c & (c - 1 >= starts) & ~snapped & (gap <= self.max_gap_s)
            out[snapped] = q_all[c_c[snapped]]
            if raw is not None:
                r_all = np.concatenate([tracks[i].r for i in filled])
                raw[snapped] = r_all[c_c[snapped]]
            ok = snapped | interp
            if interp.any():
                i0, i1 = lo[interp], c_c[interp]
                u = (query[interp] - keys[i0]) / gap[interp]
                if self.method == "nearest":
                    out[interp] = np.where((u < 0.5)[:, None], q_all[i0], q_all[i1])
                else:
                    out[interp] = slerp(q_all[i0], q_all[i1], u)
                if raw is not None:
                    uu = u[:, None]
                    raw[interp] = (1.0 - uu) * r_all[i0] + uu * r_all[i1]
            # forget samples no later grid time can need (keep one before the last grid time)
            cuts = np.searchsorted(keys, shift[filled] + grid[-1] - self.snap_s) - 1 - first[filled]
            for i, cut in zip(filled.tolist(), cuts.tolist(), strict=True):
                if cut > 0:
                    tr = tracks[i]
                    tr.t, tr.q, tr.r = tr.t[cut:], tr.q[cut:], tr.r[cut:]
        quats = {s: out[i * m : (i + 1) * m] for i, s in enumerate(self.sensors)}
        present = {s: ok[i * m : (i + 1) * m] for i, s in enumerate(self.sensors)}
        raws = (
            None
            if raw is None
            else {s: raw[i * m : (i + 1) * m] for i, s in enumerate(self.sensors)}
        )
        return quats, present, raws

    # -- reports --
    def report(self) -> dict[str, AlignmentReport]:
        out = {}
        for s, tr in self._tracks.items():
            ivs = tr.gaps.intervals
            measured = 1.0 / float(np.median(ivs)) if ivs else float("nan")
            lat = 1000.0 * float(np.mean(tr.latency)) if tr.latency else None
            out[s] = AlignmentReport(
                s, measured, tr.dropped, lat, tr.offset, tr.missing, tr.samples
            )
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
