"""The session engine: device -> aligned frames -> calibration, live angles, stored trials.

States (``SessionEngine.state``)::

    connected -> calibrating -> calibrated | calibration_failed
    calibrated | stopped -> recording -> stopped
    (calibrating is always possible again; any state -> closed)

The device delivers samples on its own thread into a bounded inbox. The loop is woken
(``loop.call_soon_threadsafe``, coalesced) when samples arrive and the previous live message
wake-up is at least 0.9 / ``live_rate_hz`` old: it then aligns what is there, computes the angles
and publishes them at once, so a sample waits for the next message slot, not for a timer
(at 100 Hz and 50 messages/s: 0 or 10 ms). A slow ticker covers a device that goes quiet.
Numpy work is cheap per batch and runs on the loop; database writes and the trial analysis
run in a worker thread so a slow disk never stalls the live stream.

Two aligners see every sample. The *live* one emits after at most 50 ms, so the screen never
waits for a late sensor. The *recording* one, which feeds the calibration and the stored
trial, runs on the data's own clock (the newest sample of any sensor, not the wall clock)
and waits up to ``RECORD_WAIT_S`` (3 s of data) for a late sensor: a loaded machine that
delays the device threads or the loop therefore never turns samples that did arrive into
gaps, while a sensor that really dropped out becomes NaN rows after 3 s. Recorded chunks go
to a :class:`~gaitdash.services.trial_writer.TrialWriter` at least once per second, which
stores them in order and keeps them (in memory, spilled to disk) while the database refuses.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime

import numpy as np

from ..core.angles import joint_angles
from ..core.calibration import CALIBRATION_WINDOW_S, Calibration, calibrate
from ..core.errors import CalibrationError
from ..core.recent_strides import last_strides
from ..core.segments import analysable_sides
from ..core.swaps import detect_swaps_calibrated
from ..devices.base import DeviceError, SampleBatch
from ..devices.clock_align import Aligner
from . import live
from .errors import Conflict, InvalidInput, StorageUnavailable
from .hub import Hub
from .trial_writer import TrialWriter, describe_storage_error

log = logging.getLogger(__name__)

FLUSH_S = 1.0
STATUS_S = 0.5
#: how long (seconds of data) the recording path waits for a late sensor: longer than a busy
#: machine keeps one port's reader from running while another's catches up
RECORD_WAIT_S = 3.0
#: Stop gives up waiting for a sensor the device reports disconnected once it is this many
#: seconds of data behind the others (a dropout, not a late delivery)
STOP_DEAD_LAG_S = 1.0
#: the session's inbox (device threads -> loop) holds this many batches (over a minute at
#: 7 x 100 Hz); beyond, the oldest go and are counted as dropped by the host
INBOX_BATCHES = 50_000
#: how long Stop waits for the last chunks to be stored before answering anyway
STOP_STORE_WAIT_S = 3.0
#: the swapped-sensor check runs on the trial's first samples: first after this much (about
#: 4 strides of walking once the gait has started), again every ``SWAP_RETRY_S`` while the
#: walk is too short to tell, giving up after ``SWAP_GIVE_UP_S`` (seconds of trial data)
SWAP_CHECK_S = 9.0
SWAP_RETRY_S = 4.0
SWAP_GIVE_UP_S = 40.0
#: the live strides (status message ``strides``): the last ``LIVE_STRIDES_N`` strides of each
#: foot in the last ``LIVE_STRIDES_WINDOW_S`` of recorded samples, recomputed every
#: ``LIVE_STRIDES_EVERY_S`` (about 5 ms per foot on a worker thread: bench/raw_signals.py)
LIVE_STRIDES_WINDOW_S = 8.0
LIVE_STRIDES_EVERY_S = 2.0
LIVE_STRIDES_N = 3


@dataclass
class Frames:
    """Aligned samples: (n,) times in seconds and {sensor: (n, 4)} quaternions; ``gyro``
    (rad/s) / ``acc`` (m/s²) {sensor: (n, 3)} sensor frame, NaN rows where missing, None
    when the device delivers none."""

    time_s: np.ndarray
    quats: dict[str, np.ndarray]
    gyro: dict[str, np.ndarray] | None = None
    acc: dict[str, np.ndarray] | None = None

    @property
    def n(self) -> int:
        return int(self.time_s.size)

    def select(self, keep: np.ndarray) -> Frames:
        """The rows where ``keep`` is True (a boolean mask)."""

        def sel(d):
            return None if d is None else {s: v[keep] for s, v in d.items()}

        return Frames(self.time_s[keep], sel(self.quats) or {}, sel(self.gyro), sel(self.acc))

    @staticmethod
    def concat(parts: list[Frames], sensors) -> Frames:
        if not parts:
            return Frames(np.empty(0), {s: np.empty((0, 4)) for s in sensors})

        def cat(name: str, width: int):
            got = [getattr(p, name) for p in parts]
            if all(g is None for g in got):
                return None
            return {
                s: np.concatenate(
                    [
                        np.full((p.n, width), np.nan) if g is None else g[s]
                        for p, g in zip(parts, got, strict=True)
                    ]
                )
                for s in sensors
            }

        return Frames(
            np.concatenate([p.time_s for p in parts]),
            {s: np.concatenate([p.quats[s] for p in parts]) for s in sensors},
            cat("gyro", 3),
            cat("acc", 3),
        )


def _cat_raw(values: list, batches: list) -> np.ndarray | None:
    """Concatenated raw signal rows of several batches (NaN for a batch without), None when
    none of them has any."""
    if all(v is None for v in values):
        return None
    return np.concatenate(
        [
            np.full((len(b), 3), np.nan) if v is None else v
            for v, b in zip(values, batches, strict=True)
        ]
    )


#: a sensor may miss at most this fraction of the calibration window (dropped packets)
MAX_MISSING_FRACTION = 0.05


#: SensorStatus field -> its key in the live ``status`` message (the browser's contract)
STATUS_WIRE_NAMES = {"measured_rate_hz": "rate_hz"}

#: the live message rate never exceeds this (messages per second per viewer)
MAX_LIVE_RATE_HZ = 100.0


def live_message_rate_hz(configured_hz: float, sampling_rate_hz: float) -> float:
    """Live messages per second: at least ``configured_hz``, and one per 5 samples up to
    :data:`MAX_LIVE_RATE_HZ` for fast devices.

    A sample waits up to one message period for its slot, so the period bounds the live
    delay: 20 ms at 50/s. At 400 Hz the pipe and the fan-out to 10 viewers add a few ms on
    top, which put the p99 just over the 25 ms target; 80/s (12.5 ms) keeps it under while
    each message still carries 5 rows, so the per-message cost stays amortised.
    """
    fast = min(MAX_LIVE_RATE_HZ, sampling_rate_hz / 5.0)
    return float(max(configured_hz, fast))


def _complete_rows(frames: Frames, sensors) -> Frames:
    """Frames where every sensor is present; CalibrationError if one missed too many."""
    present = {s: np.isfinite(frames.quats[s]).all(axis=1) for s in sensors}
    none = ~np.any(list(present.values()), axis=0)  # rows where every sensor is missing
    if len(present) > 1 and none.size and none.mean() > MAX_MISSING_FRACTION:
        # the same moments on every sensor: the computer did not read them, not a sensor
        raise CalibrationError(
            f"every sensor missed the same {100 * none.mean():.0f}% of the calibration's "
            "samples: the computer was too busy to read the sensors. Close other programs, "
            "then repeat"
        )
    for s, ok in present.items():
        missing = 1.0 - ok.mean() if ok.size else 1.0
        if missing > MAX_MISSING_FRACTION:
            raise CalibrationError(
                f"sensor {s} missed {100 * missing:.0f}% of its samples during calibration: "
                "check that it is switched on and in range, then repeat"
            )
    keep = np.all(list(present.values()), axis=0)
    return frames.select(keep)


class SessionEngine:
    """Runs one session's device. Call every method from the event loop.

    ``store`` persists calibrations, trial chunks and analyses (see
    :class:`~gaitdash.services.store.SessionStore`); ``on_event`` is called with a dict
    for state changes worth auditing.
    """

    def __init__(
        self,
        session_id: int,
        device,
        store,
        loop: asyncio.AbstractEventLoop,
        live_rate_hz: float = 50.0,
        on_event: Callable[[dict], None] | None = None,
    ):
        self.session_id = session_id
        self.device = device
        #: the device's driver name (the registry's)
        self.driver: str = getattr(device, "NAME", "")
        self.store = store
        self.loop = loop
        self.hub = Hub()
        self.on_event = on_event or (lambda e: None)
        self.sensors: list[str] = list(device.sensors)
        self.sides = analysable_sides(self.sensors)
        #: samples per second per sensor, as the device states it (its option, or a
        #: replayed file's own rate): the grid the session aligns and stores on
        self.sampling_rate_hz = float(device.sampling_rate_hz)
        self.live_rate_hz = live_message_rate_hz(live_rate_hz, self.sampling_rate_hz)
        self.aligner = Aligner(self.sensors, self.sampling_rate_hz)  # live display
        self.recorder = Aligner(self.sensors, self.sampling_rate_hz, delay_s=RECORD_WAIT_S)
        self._record_from_s = np.inf  # host-clock start of the calibration or trial
        self._record_until_s = np.inf  # host-clock end of the trial being stopped
        self.state = "connected"
        self.detail = ""
        self.calibration: Calibration | None = None
        self.calibration_id: int | None = None
        self.calibration_summary: dict | None = None
        self.trial_id: int | None = None
        #: when the current trial started (UTC), for every viewer's trial timer
        self.trial_started_at: datetime | None = None
        #: the simulated walk of the current or last trial (simulator only): {preset,
        #: walking_speed_m_s, turns, swap}; None for other devices
        self.simulation: dict | None = None
        #: the live swap check of the current trial: None, or {trial_id, findings, message}
        self.sensor_swaps: dict | None = None
        self._swap_parts: list[Frames] = []
        self._swap_due_s: float | None = None  # trial seconds of the next check; None: done
        self._swap_busy = False
        self._feet = [
            f"{side}_foot" for side in ("right", "left") if f"{side}_foot" in self.sensors
        ]
        #: the live strides of the current trial (status ``strides``); None when not recording
        self.live_strides: dict | None = None
        self._stride_parts: deque[Frames] = deque()
        self._strides_due_s = 0.0
        self._strides_busy = False
        self._cal_parts: list[Frames] = []
        self._trial_parts: list[Frames] = []
        self.writer: TrialWriter | None = None
        self._pending_t: list[np.ndarray] = []
        self._pending_angles: list[dict] = []
        self._last_flush = time.monotonic()
        self._tasks: list[asyncio.Task] = []
        self._background: set[asyncio.Future] = set()
        self._inbox: deque = deque()
        #: samples the host dropped since the session started (the loop fell behind)
        self.host_dropped_samples = 0
        self._trial_dropped_from = 0
        self._min_interval_s = 0.9 / self.live_rate_hz
        self._last_wake = 0.0
        self._last_process = 0.0
        self._wake_pending = False
        self._closed = False

    # --- lifecycle -------------------------------------------------------------------------
    async def start(self) -> None:
        await asyncio.to_thread(self.device.open, self._samples_from_thread, None)
        self._tasks = [asyncio.create_task(self._ticker()), asyncio.create_task(self._status())]
        self._publish_state()

    async def close(self) -> None:
        if self.state == "recording":
            await self.stop_trial()
        self._closed = True
        for t in self._tasks:
            t.cancel()
        await asyncio.to_thread(self.device.close)
        self.state = "closed"
        self._publish_state()

    # --- samples ---------------------------------------------------------------------------
    def _samples_from_thread(self, batch) -> None:
        # No event-loop callback per batch (hundreds per second): the device thread only
        # appends to a deque (thread-safe), which the display tick drains. If the loop ever
        # falls INBOX_BATCHES behind, the oldest batches are dropped (and counted) instead of
        # piling up without limit.
        if len(self._inbox) >= INBOX_BATCHES:
            try:
                old = self._inbox.popleft()
            except IndexError:  # the loop drained it meanwhile
                old = None
            if old is not None:
                if self.host_dropped_samples == 0:
                    log.warning(
                        "session %s: the computer is too busy to keep up with the sensors; "
                        "samples are being dropped",
                        self.session_id,
                    )
                self.host_dropped_samples += len(old)
        self._inbox.append(batch)
        now = time.monotonic()
        # paced by arrivals, not by when the last message went out: the loop's own delay
        # must not push every other message one sample later
        if (
            not self._wake_pending
            and not self._closed
            and now - self._last_wake >= self._min_interval_s
        ):
            self._wake_pending = True
            self._last_wake = now
            try:
                self.loop.call_soon_threadsafe(self._process)
            except RuntimeError:  # the loop is closing
                self._wake_pending = False

    def _ingest(self, batch) -> None:
        """Buffer one batch in both aligners (tests call this directly)."""
        self.aligner.add(batch)
        self.recorder.add(batch)

    def _drain(self) -> None:
        """Move the device's batches into the aligner, merged per sensor."""
        by_sensor: dict[str, list] = {}
        while self._inbox:
            b = self._inbox.popleft()
            by_sensor.setdefault(b.sensor, []).append(b)
        for sensor, batches in by_sensor.items():
            if len(batches) == 1:
                self._ingest(batches[0])
                continue
            self._ingest(
                SampleBatch(
                    sensor,
                    np.concatenate([b.time_s for b in batches]),
                    np.concatenate([b.quaternions for b in batches]),
                    np.concatenate([b.received_s for b in batches]),
                    _cat_raw([b.gyro_rad_s for b in batches], batches),
                    _cat_raw([b.acc_m_s2 for b in batches], batches),
                )
            )

    def _take_aligned(self) -> None:
        """Live frames into angles for the viewers; recorded frames into the calibration or
        the trial."""
        out = self.aligner.pull()
        if out is not None and len(out) and self.calibration is not None:
            names = [s for s in self.sensors if s in self.calibration.offsets]
            stack = np.stack([out.quaternions[s] for s in names])  # (sensors, n, 4)
            ok = np.isfinite(stack).all(axis=(0, 2))
            if not ok.all():
                stack[:, ~ok] = (1.0, 0.0, 0.0, 0.0)
            body = self.calibration.body_quaternion_stack(names, stack)
            angles = joint_angles(dict(zip(names, body, strict=True)), self.sides)
            if not ok.all():
                for v in angles.values():
                    v[~ok] = np.nan
            self._pending_t.append(out.time_s)
            self._pending_angles.append(angles)
        self._take_recorded()

    def _take_recorded(self, until_s: float | None = None) -> None:
        """Pull the recording aligner on the data's clock (``until_s``: also emit every grid
        time up to it, waiting no longer) and keep what falls in the calibration or trial."""
        now = self.recorder.newest_sample_s
        if until_s is not None:
            now = max(now, until_s + self.recorder.delay_s)
        if not np.isfinite(now):
            return
        rec = self.recorder.pull(now)
        if rec is None or len(rec) == 0 or self.state not in ("calibrating", "recording"):
            return
        t = rec.time_s
        keep = (t >= self._record_from_s) & (t <= self._record_until_s)
        if not keep.any():
            return
        frames = Frames(t, rec.quaternions, rec.gyro, rec.acc)
        if not keep.all():
            frames = frames.select(keep)
        if self.state == "calibrating":
            self._cal_parts.append(frames)
            if t[-1] - self._cal_parts[0].time_s[0] >= CALIBRATION_WINDOW_S:
                task = asyncio.ensure_future(self._finish_calibration())
                self._background.add(task)
                task.add_done_callback(self._background.discard)
        else:
            self._trial_parts.append(frames)
            self._swap_watch(frames)
            self._strides_watch(frames)
            if time.monotonic() - self._last_flush >= FLUSH_S:
                self._flush()

    # --- calibration -----------------------------------------------------------------------
    async def calibrate(self) -> None:
        """Begin the standing calibration of ``CALIBRATION_WINDOW_S`` (the same call as on a
        session process)."""
        self.begin_calibration()

    def begin_calibration(self) -> None:
        if self.state in ("recording", "calibrating", "closed"):
            raise Conflict(f"cannot calibrate while {self.state}")
        self._set_walking(False)
        self._cal_parts = []
        self._record_from_s, self._record_until_s = self.recorder.clock_s, np.inf
        self.state = "calibrating"
        self.detail = "stand upright and still for 5 seconds"
        self._publish_state()

    async def _finish_calibration(self) -> None:
        if self.state != "calibrating":
            return
        frames = Frames.concat(self._cal_parts, self.sensors)
        self._cal_parts = []
        self.state = "calibration_check"
        window = (float(frames.time_s[0]), float(frames.time_s[-1]))
        try:
            frames = _complete_rows(frames, self.sensors)
            cal = await asyncio.to_thread(calibrate, frames.time_s, dict(frames.quats), window)
        except CalibrationError as exc:
            self.state = "calibration_failed"
            self.detail = str(exc)
            self.calibration_summary = {
                "accepted": False,
                "reason": str(exc),
                "spread_deg": exc.spread_deg,
            }
            try:
                self.calibration_id = await asyncio.to_thread(
                    self.store.save_calibration,
                    self.session_id,
                    frames,
                    None,
                    str(exc),
                    exc.spread_deg,
                )
            except Exception as store_exc:
                self.calibration_id = None
                log.error("storing a rejected calibration failed: %s", store_exc)
            self.calibration_summary["id"] = self.calibration_id
            self.on_event({"action": "calibration.rejected", "reason": str(exc)})
            self._publish_state()
            return
        self.calibration = cal
        self.calibration_summary = {
            "accepted": True,
            "spread_deg": cal.spread_deg,
            "pelvis_tilt_deg": cal.pelvis_tilt_deg,
            "warnings": cal.warnings,
            "window_s": list(window),
        }
        try:
            self.calibration_id = await asyncio.to_thread(
                self.store.save_calibration, self.session_id, frames, cal, None, cal.spread_deg
            )
        except Exception as exc:
            log.error("storing the calibration failed: %s", exc)
            self.calibration, self.calibration_id = None, None
            self.state = "calibration_failed"
            self.detail = (
                f"the calibration could not be stored: {describe_storage_error(exc)}. "
                "Repeat it when the storage problem is solved."
            )
            self.calibration_summary = {"accepted": False, "reason": self.detail}
            self._publish_state()
            return
        self.calibration_summary["id"] = self.calibration_id
        self.state = "calibrated"
        # the core's check passed; the clinician decides (POST .../calibrations/{id}/decision)
        self.detail = "calibration checked"
        self.on_event({"action": "calibration.accepted"})
        self._publish_state()

    # --- trials ----------------------------------------------------------------------------
    async def start_trial(
        self, calibration_id: int | None = None, simulation: dict | None = None
    ) -> int:
        """Start recording. ``calibration_id``: the calibration the clinician accepted (the
        API checks the stored decision); refused when this engine's calibration is another.
        ``simulation``: the simulated walk (``preset``, ``walking_speed_m_s``, ``turns``,
        ``swap``; the simulator only, see
        :meth:`~gaitdash.devices.simulator.SimulatorDevice.set_walk`); a simulator walk
        without it has the session's settings, no turns and no swap."""
        if self.state not in ("calibrated", "stopped"):
            raise Conflict(
                "calibrate first: a trial needs an accepted calibration"
                if self.calibration is None
                else f"cannot start a trial while {self.state}"
            )
        if calibration_id is not None and calibration_id != self.calibration_id:
            raise Conflict(
                "the calibration changed since it was accepted: accept the new one first"
            )
        self.simulation = self._set_walk(simulation)  # before the trial exists: refusals
        try:
            trial_id = await asyncio.to_thread(
                self.store.create_trial,
                self.session_id,
                self.calibration_id,
                self.sensors,
                self.sampling_rate_hz,
            )
        except Exception as exc:
            raise StorageUnavailable(
                f"the trial was not started: {describe_storage_error(exc)}. "
                "Try again in a moment; if it persists, ask your administrator."
            ) from exc
        self.trial_id = trial_id
        self.trial_started_at = datetime.now(UTC)
        self.writer = TrialWriter(
            self.store,
            trial_id,
            self.sensors,
            spill_dir=getattr(self.store, "spill_dir", None),
            on_change=self._storage_changed,
        )
        self._trial_parts = []
        self.sensor_swaps, self._swap_parts, self._swap_due_s = None, [], SWAP_CHECK_S
        self._stride_parts.clear()
        self._strides_due_s = 0.0
        self.live_strides = self._strides_block({}) if self._feet else None
        self._last_flush = time.monotonic()
        self._record_from_s, self._record_until_s = self.recorder.clock_s, np.inf
        self._trial_dropped_from = self.host_dropped_samples
        self.recorder.max_latency_s = 0.0
        self.state = "recording"
        self.detail = "recording"
        self._set_walking(True)
        self._publish_state()
        return trial_id

    async def stop_trial(self) -> int:
        """Stop recording: wait (at most ``RECORD_WAIT_S``) for late sensors up to now, hand
        the rest to the writer, and wait for it to store the trial and analyse it. When the
        database refuses, answer after ``STOP_STORE_WAIT_S`` anyway: the writer keeps the
        samples and stores and analyses the trial once it can."""
        if self.state != "recording" or self.trial_id is None or self.writer is None:
            raise Conflict("no trial is recording")
        self._drain()
        until = time.monotonic()  # the host clock the aligners map every sensor onto
        self._record_until_s = until
        deadline = time.monotonic() + RECORD_WAIT_S
        while time.monotonic() < deadline:
            nxt = self.recorder.next_time_s
            if nxt is None or nxt > until or self._only_dead_sensors_behind(until):
                break
            await asyncio.sleep(0.02)  # arrivals keep being processed meanwhile
            self._drain()
            self._take_recorded()
        self._set_walking(False)
        # grid times past the newest sample of every sensor would be empty rows: none
        self._take_recorded(until_s=min(until, self.recorder.newest_sample_s))
        self._flush()
        trial_id, writer = self.trial_id, self.writer
        self.state = "stopped"
        self.detail = "analysing the trial"
        self._record_from_s = self._record_until_s = np.inf
        writer.finish(
            host_dropped_samples=self.host_dropped_samples - self._trial_dropped_from,
            host_lag_max_s=round(float(self.recorder.max_latency_s), 3),
        )
        self._publish_state()
        if await writer.wait_stored(STOP_STORE_WAIT_S):
            await writer.finished.wait()
        self._storage_changed()
        return trial_id

    def _only_dead_sensors_behind(self, until: float) -> bool:
        """Every sensor short of ``until`` (host clock) is reported disconnected and lies
        more than :data:`STOP_DEAD_LAG_S` behind the newest sample: waiting longer would
        only delay Stop (a late but live sensor is waited for)."""
        heads = self.recorder.heads_s()
        behind = {s for s, h in heads.items() if h < until}
        if not behind:
            return False
        newest = max(heads.values())
        connected = {st["sensor"] for st in self.sensor_status() if st.get("connected")}
        return all(s not in connected and heads[s] < newest - STOP_DEAD_LAG_S for s in behind)

    def _storage_changed(self) -> None:
        """The writer's state changed: say so (called from the loop)."""
        w = self.writer
        if w is None:
            return
        problem = w.status()
        if self.state == "stopped" and self.trial_id == w.trial_id:
            if problem is not None:
                self.detail = problem["message"]
            elif not w.finished.is_set():
                self.detail = "storing and analysing the trial"
            elif w.analysis_error is not None:
                self.detail = f"the trial was saved but could not be analysed: {w.analysis_error}"
            else:
                self.detail = "trial analysed"
        if not self._closed:
            self._publish_state()
            self.hub.publish(self._status_message())

    def _flush(self) -> None:
        """Hand the recorded frames to the writer (one chunk)."""
        self._last_flush = time.monotonic()
        if not self._trial_parts or self.writer is None:
            return
        frames = Frames.concat(self._trial_parts, self.sensors)
        self._trial_parts = []
        self.writer.add(frames.time_s, frames.quats, frames.gyro, frames.acc)

    # --- the last strides, live ------------------------------------------------------------
    def _strides_block(self, per_foot: dict) -> dict:
        """The status message's ``strides``: per side the last strides' mean speed (m/s),
        stride length (m) and count, or why there are none, in words."""
        sides = {f.split("_")[0]: per_foot.get(f) for f in self._feet}
        if self._feet and self._raw_missing:
            message = "no foot gyroscope and accelerometer: walking speed is not measured"
        elif not any(v and v["n"] for v in sides.values()):
            message = "waiting for the first strides"
        else:
            message = (
                f"live estimate over the last {LIVE_STRIDES_WINDOW_S:g} s; the trial's analysis "
                "after Stop gives the values to report"
            )
        return {
            "available": not self._raw_missing,
            "window_s": LIVE_STRIDES_WINDOW_S,
            "sides": sides,
            "message": message,
        }

    @property
    def _raw_missing(self) -> bool:
        part = self._stride_parts[-1] if self._stride_parts else None
        return part is not None and (part.gyro is None or part.acc is None)

    def _strides_watch(self, frames: Frames) -> None:
        """Keep the feet's last recorded samples; every ``LIVE_STRIDES_EVERY_S`` compute the
        last strides on a worker thread."""
        if not self._feet:
            return
        feet = Frames(
            frames.time_s,
            {},
            None if frames.gyro is None else {f: frames.gyro[f] for f in self._feet},
            None if frames.acc is None else {f: frames.acc[f] for f in self._feet},
        )
        self._stride_parts.append(feet)
        t_end = float(frames.time_s[-1])
        while (
            self._stride_parts and self._stride_parts[0].time_s[-1] < t_end - LIVE_STRIDES_WINDOW_S
        ):
            self._stride_parts.popleft()
        if self._raw_missing:
            self.live_strides = self._strides_block({})
            return
        if t_end >= self._strides_due_s and not self._strides_busy:
            self._strides_due_s = t_end + LIVE_STRIDES_EVERY_S
            self._strides_busy = True
            task = asyncio.ensure_future(self._compute_strides(self.trial_id))
            self._background.add(task)
            task.add_done_callback(self._background.discard)

    async def _compute_strides(self, trial_id: int | None) -> None:
        parts = list(self._stride_parts)
        t = np.concatenate([p.time_s for p in parts])
        pairs = ([(p, p.gyro) for p in parts], [(p, p.acc) for p in parts])

        def nan3(p: Frames) -> np.ndarray:  # a part without raw signals: NaN rows, left out
            return np.full((p.n, 3), np.nan)

        def compute() -> dict:
            out: dict[str, dict] = {}
            for f in self._feet:
                g, a = ([nan3(p) if d is None else d[f] for p, d in raw] for raw in pairs)
                res = last_strides(t, np.concatenate(g), np.concatenate(a), LIVE_STRIDES_N)
                out[f] = res.to_dict()
            return out

        try:
            per_foot = await asyncio.to_thread(compute)
        except Exception as exc:  # a failed estimate must never disturb the recording
            log.warning("the live strides failed: %s", exc)
            per_foot = {}
        finally:
            self._strides_busy = False
        if self.trial_id == trial_id and self.state == "recording":
            self.live_strides = self._strides_block(per_foot)

    # --- swapped sensors over the first strides ---------------------------------------------
    def _swap_watch(self, frames: Frames) -> None:
        """Keep the trial's first frames and start the swap check when enough are there."""
        if self._swap_due_s is None or self.calibration is None:
            return
        self._swap_parts.append(frames)
        span = float(frames.time_s[-1] - self._swap_parts[0].time_s[0])
        if span >= self._swap_due_s and not self._swap_busy:
            self._swap_busy = True
            task = asyncio.ensure_future(self._check_swaps(self.trial_id, span))
            self._background.add(task)
            task.add_done_callback(self._background.discard)

    async def _check_swaps(self, trial_id: int | None, span: float) -> None:
        """:func:`~gaitdash.core.swaps.detect_swaps_calibrated` on a worker thread; a finding
        becomes ``sensor_swaps`` in the state message (a warning: nothing is blocked)."""
        frames = Frames.concat(self._swap_parts, self.sensors)
        cal = self.calibration
        if cal is None:
            self._swap_busy = False
            return
        try:
            check = await asyncio.to_thread(
                detect_swaps_calibrated, frames.time_s, frames.quats, cal
            )
        except Exception as exc:  # a failed check must never disturb the recording
            log.warning("the live swap check failed: %s", exc)
            check = None
        finally:
            self._swap_busy = False
        if self.trial_id != trial_id or self.state != "recording":
            return
        if check is not None and not check.checked and span + SWAP_RETRY_S <= SWAP_GIVE_UP_S:
            self._swap_due_s = span + SWAP_RETRY_S  # not enough walking yet: look again
            return
        self._swap_due_s, self._swap_parts = None, []
        if check is None or not check.findings:
            return
        f = check.findings[0]
        self.sensor_swaps = {
            "trial_id": trial_id,
            "findings": [x.to_dict() for x in check.findings],
            "message": (
                f"Sensors probably swapped: {f.label} ({100 * f.confidence:.0f} % confidence). "
                "Check the sensors after this trial; the results page can swap and recompute."
            ),
        }
        self.on_event({"action": "trial.swap_suspected", "trial_id": trial_id, **f.to_dict()})
        self._publish_state()

    # --- live ------------------------------------------------------------------------------
    def _set_walk(self, simulation: dict | None) -> dict | None:
        """Give the simulator the walk's settings; the walk's settings (None for devices that
        do not simulate). InvalidInput in words for another device, or a bad setting."""
        setter = getattr(self.device, "set_walk", None)
        if setter is None:
            if simulation is not None:
                raise InvalidInput(
                    "simulation settings are for the simulator only: this session records "
                    f"from the {getattr(self.device, 'NAME', 'connected')} device, whose "
                    "walks are the patient's own; start the walk without them"
                )
            return None
        try:
            return setter(**(simulation or {}))
        except DeviceError as exc:
            raise InvalidInput(f"simulation: {exc}") from None

    def _set_walking(self, walking: bool) -> None:
        setter = getattr(self.device, "set_walking", None)
        if setter is not None:
            setter(walking)

    def _process(self) -> None:
        """Align what has arrived, compute its angles and publish them (on the loop)."""
        self._wake_pending = False
        self._last_process = time.monotonic()
        self._drain()
        # the aligner's own clock (newest receipt) rather than the wall clock: a loaded
        # machine delaying the device thread must not turn late samples into gaps
        self._take_aligned()
        if self.state == "recording" and time.monotonic() - self._last_flush >= FLUSH_S:
            self._flush()  # a quiet device still gets its frames stored
        if not self._pending_t:
            return
        t = self._pending_t[0] if len(self._pending_t) == 1 else np.concatenate(self._pending_t)
        angles = (
            self._pending_angles[0]
            if len(self._pending_angles) == 1
            else {
                k: np.concatenate([a[k] for a in self._pending_angles])
                for k in self._pending_angles[0]
            }
        )
        self._pending_t, self._pending_angles = [], []
        self.hub.publish(live.angles_message(t, angles))

    async def _ticker(self) -> None:
        """The fallback: processes when no arrival has woken the loop for two periods (a
        device gone quiet still gets its late frames emitted and its flushes done). Any
        shorter and this timer, not the arrivals, would set the pace."""
        period = 1.0 / self.live_rate_hz
        while True:
            await asyncio.sleep(period)
            if time.monotonic() - self._last_process >= 2 * period:
                self._process()

    async def _status(self) -> None:
        while True:
            await asyncio.sleep(STATUS_S)
            self.hub.publish(self._status_message())

    def _status_message(self) -> dict:
        return live.status_message(
            self.sensor_status(),
            storage=self.storage_status(),
            strides=self.live_strides if self.state == "recording" else None,
            host_dropped_s=self.host_dropped_samples
            / (max(1, len(self.sensors)) * self.sampling_rate_hz),
        )

    def storage_status(self) -> dict | None:
        """The current trial writer's storage problem in words, None when all is stored."""
        return None if self.writer is None else self.writer.status()

    def sensor_status(self) -> list[dict]:
        """Each sensor's status as the live ``status`` message sends it (floats to 3
        decimals; the measured rate under its wire name ``rate_hz``)."""
        out = []
        for s in self.device.status():
            d = s.__dict__.copy() if hasattr(s, "__dict__") else dict(s)
            d = {STATUS_WIRE_NAMES.get(k, k): v for k, v in d.items()}
            out.append({k: (round(v, 3) if isinstance(v, float) else v) for k, v in d.items()})
        return out

    def _started_at(self) -> str | None:
        if self.state != "recording" or self.trial_started_at is None:
            return None
        return self.trial_started_at.isoformat()

    def _publish_state(self) -> None:
        self.hub.publish(
            live.state_message(
                self.state,
                self.detail,
                self.trial_id,
                self.calibration_summary,
                trial_started_at=self._started_at(),
                sensor_swaps=self.sensor_swaps,
            )
        )

    def snapshot(self) -> dict:
        """What ``GET /api/sessions/{id}`` shows of the live engine."""
        return {
            "state": self.state,
            "detail": self.detail,
            "trial_id": self.trial_id,
            "trial_started_at": self._started_at(),
            "calibration": self.calibration_summary,
            "sensors": self.sensor_status(),
            "viewers": self.hub.n_viewers,
            "storage": self.storage_status(),
            "sensor_swaps": self.sensor_swaps,
            "strides": self.live_strides if self.state == "recording" else None,
            "simulation": self.simulation,
        }
