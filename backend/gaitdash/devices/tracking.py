"""Per-sensor bookkeeping shared by the drivers: rate, drops, latency, staleness, words.

A :class:`SensorTracker` is fed every delivered batch (and every bad frame) and turns that
into a :class:`~gaitdash.devices.base.SensorStatus` on demand.

Rate
    Samples received over the last :attr:`RATE_WINDOW_S` seconds of host time, divided by
    the window (or by the time since the first sample while the window is not yet full).
Dropped
    From the device's packet counter when the driver has one (``dropped=`` argument), else
    from gaps in the device timestamps: a gap of ``k`` nominal intervals (more than 1.5)
    counts ``k - 1`` lost samples; the nominal interval is the median of the last 64
    intervals (the configured rate until 16 are known). Sources stamped with host time
    (``device_clock=False``) count no drops: arrival gaps are scheduling jitter as often
    as lost samples.
Latency
    When the driver knows the host time at which each sample was taken (simulator, replay):
    receipt minus that. Otherwise (a device clock of unknown offset): how much later than
    the fastest sample of the last 10 s each sample arrived, i.e. ``received - t_device``
    minus its 10 s minimum. That is the queuing and jitter delay; the fixed transport delay
    of the link is not observable from one end and is not included. ``None`` when samples
    carry no device time at all (WitMotion).
Connected
    The port is open and a sample arrived within :attr:`STALE_AFTER_S` seconds.
"""

from __future__ import annotations

import statistics
import threading
import time
from collections import deque

import numpy as np

from .base import SampleBatch, SensorStatus


class SensorTracker:
    STALE_AFTER_S = 0.5
    RATE_WINDOW_S = 2.0
    FLOOR_WINDOW_S = 10.0

    def __init__(
        self,
        sensor: str,
        *,
        port: str | None = None,
        sampling_rate_hz: float | None = None,
        device_clock: bool = True,
    ):
        self.sensor = sensor
        self.port = port
        #: the configured samples per second (the nominal interval until 16 are known)
        self.sampling_rate_hz = sampling_rate_hz
        self.device_clock = device_clock
        self._lock = threading.Lock()
        self.samples = 0
        self.dropped = 0
        self.bad_frames = 0
        self._rate: deque[tuple[float, int]] = deque()
        self._window_start: float | None = None  # first receipt since the port (re)opened
        self._last_receipt: float | None = None
        self._gaps = GapCounter(1.0 / sampling_rate_hz if sampling_rate_hz else None)
        self._floor: deque[tuple[float, float]] = deque()
        self._latency: deque[tuple[float, float]] = deque()
        self._bad: deque[float] = deque()
        self._port_ok = False
        self._opened_at = -np.inf
        self._problem: str | None = "not started"
        self._finished: str | None = None
        self.note: str | None = None
        self._reported_connected: bool | None = None

    # -- feeding --
    def record(
        self,
        batch: SampleBatch,
        dropped: int | None = None,
        sample_host_s: np.ndarray | None = None,
    ) -> None:
        """Account for a delivered batch; ``dropped`` from the driver's packet counters if any."""
        n = len(batch)
        if n == 0:
            return
        # plain floats: batches hold a few samples, and numpy calls on tiny arrays cost more
        # than the loop (this runs for every batch of every sensor)
        t = batch.time_s.tolist()
        rec = batch.received_s.tolist()
        now = rec[-1]
        with self._lock:
            self.samples += n
            self._rate.append((now, n))
            if self._window_start is None:
                self._window_start = rec[0]
            self._last_receipt = now
            # drops
            if dropped is not None:
                self.dropped += int(dropped)
            self.dropped += self._gaps.feed(t, count=dropped is None and self.device_clock)
            # latency
            if sample_host_s is not None:
                host = sample_host_s.tolist()
                self._latency.append((now, sum(r - h for r, h in zip(rec, host, strict=True)) / n))
            elif self.device_clock:
                d = [r - x for r, x in zip(rec, t, strict=True)]
                floor = sliding_min(self._floor, now, min(d), self.FLOOR_WINDOW_S)
                self._latency.append((now, sum(d) / n - floor))

    def record_bad(self, n: int = 1, now: float | None = None) -> None:
        if n <= 0:
            return
        now = time.monotonic() if now is None else now
        with self._lock:
            self.bad_frames += n
            self._bad.extend([now] * min(n, 1000))

    def port_opened(self, now: float) -> None:
        with self._lock:
            self._port_ok = True
            self._problem = None
            self._opened_at = now
            self._window_start = None
            self._rate.clear()

    def port_lost(self, message: str) -> None:
        with self._lock:
            self._port_ok = False
            self._problem = message
            self._window_start = None
            self._rate.clear()

    def finished(self, message: str) -> None:
        with self._lock:
            self._finished = message
            self._port_ok = False

    def restart_clock(self) -> None:
        """The device clock restarted (replug, reset): do not count the jump as drops."""
        with self._lock:
            self._gaps.last_t = None
            self._floor.clear()

    # -- reading --
    def _connected(self, now: float) -> bool:
        return (
            self._port_ok
            and self._finished is None
            and self._last_receipt is not None
            and self._last_receipt >= self._opened_at
            and now - self._last_receipt <= self.STALE_AFTER_S
        )

    def changed(self, now: float) -> SensorStatus | None:
        """The status if ``connected`` differs from the last one reported this way, else None."""
        with self._lock:
            c = self._connected(now)
            if c == self._reported_connected:
                return None
            self._reported_connected = c
        return self.snapshot(now)

    def snapshot(self, now: float) -> SensorStatus:
        with self._lock:
            connected = self._connected(now)
            w = self.RATE_WINDOW_S
            while self._rate and self._rate[0][0] <= now - w:
                self._rate.popleft()
            while self._latency and self._latency[0][0] <= now - w:
                self._latency.popleft()
            while self._bad and self._bad[0] <= now - w:
                self._bad.popleft()
            measured_hz = 0.0  # samples received per second
            if connected and self._rate:
                if self._window_start is not None and now - self._window_start < w:
                    span = now - self._window_start
                    first_n = self._rate[0][1] if self._rate[0][0] <= self._window_start else 0
                    count = sum(n for _, n in self._rate) - first_n
                    measured_hz = count / span if span > 0.2 else 0.0
                else:
                    measured_hz = sum(n for _, n in self._rate) / w
            latency = None
            if self._latency:
                latency = 1000.0 * float(np.mean([v for _, v in self._latency]))
            age = None if self._last_receipt is None else max(0.0, now - self._last_receipt)
            message = self._message(connected, measured_hz, age, len(self._bad))
            return SensorStatus(
                self.sensor,
                connected,
                measured_hz,
                self.samples,
                self.dropped,
                self.bad_frames,
                age,
                latency,
                message,
            )

    def _message(
        self, connected: bool, measured_hz: float, age: float | None, recent_bad: int
    ) -> str:
        where = f" on {self.port}" if self.port else ""
        if self._finished is not None:
            return self._finished
        if not self._port_ok:
            return self._problem or "not connected"
        if connected:
            text = f"receiving {measured_hz:.0f} Hz" if measured_hz else "receiving"
            if self.dropped:
                text += f"; {self.dropped} samples lost so far"
        elif self._last_receipt is None or self._last_receipt < self._opened_at:
            text = f"waiting for data from {self.sensor}{where}"
            if self.port:
                text += ": is the sensor switched on and sending?"
        else:
            text = (
                f"no data from {self.sensor}{where} for {age:.1f} s: "
                "is the sensor switched on, charged and in range?"
            )
        if recent_bad:
            text += (
                f"; {recent_bad} damaged frames in the last {self.RATE_WINDOW_S:.0f} s "
                "(check the cable and the baud rate)"
            )
        if self.note:
            text += f"; {self.note}"
        return text


class GapCounter:
    """Lost samples from gaps in one sensor's device time.

    The nominal interval is the median of the last 64 intervals, once ``min_intervals`` are
    known and then refreshed every ``refresh`` new ones (``fallback_s`` before that); a gap
    of ``k`` nominal intervals (more than :attr:`FACTOR`) counts ``k - 1`` lost samples.
    Plain floats: batches hold a few samples, and numpy calls on tiny arrays cost more.
    """

    FACTOR = 1.5

    def __init__(self, fallback_s: float | None = None, min_intervals: int = 16, refresh: int = 16):
        self.fallback_s = fallback_s
        self.min_intervals = min_intervals
        self.refresh = refresh
        self.intervals: deque[float] = deque(maxlen=64)
        self.last_t: float | None = None  #: set to None when the device clock restarts
        self._new = 0
        self._nominal: float | None = None

    def nominal_s(self) -> float | None:
        if len(self.intervals) >= self.min_intervals:
            if self._nominal is None or self._new >= self.refresh:
                self._nominal = statistics.median(self.intervals)
                self._new = 0
            return self._nominal
        return self.fallback_s

    def feed(self, times: list[float], count: bool = True) -> int:
        """Take a batch's device times (s); the samples lost before and inside it."""
        nominal = self.nominal_s() if count else None
        lost = 0
        prev = self.last_t
        for x in times:
            if prev is not None:
                dt = x - prev
                if dt > 0:
                    self.intervals.append(dt)
                    self._new += 1
                    if nominal and dt > self.FACTOR * nominal:
                        lost += round(dt / nominal) - 1
            prev = x
        self.last_t = prev
        return lost


def sliding_min(window: deque, t: float, value: float, span: float) -> float:
    """Add ``(t, value)`` and return the minimum over the last ``span`` seconds.

    ``window`` holds increasing values only (a monotonic queue): O(1) amortised per call.
    """
    while window and window[-1][1] >= value:
        window.pop()
    window.append((t, value))
    while window[0][0] < t - span:
        window.popleft()
    return window[0][1]
