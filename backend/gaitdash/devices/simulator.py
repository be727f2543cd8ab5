"""Software sample sources: the live simulator (the default device) and recording replay.

Both run one background thread that wakes every :data:`BATCH_INTERVAL_S` on the wall clock
(``start + k * interval``, so no drift accumulates) and delivers, per sensor, every sample
whose time has come: sample ``i`` is due at ``start + t_i`` (``t_i / speed`` for replay).
Latency in the status is measured exactly: delivery time minus the due time.
"""

from __future__ import annotations

import re
import threading
import time
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from ..core.errors import CoreError
from ..core.segments import SENSORS
from ..lab.simulate import PRESETS, GaitStream
from .base import Device, DeviceConfigError, Option, SampleBatch, SensorStatus, join, log
from .tracking import SensorTracker

#: how often the thread wakes and delivers the samples that have come due
BATCH_INTERVAL_S = 0.01
#: a catch-up delivery (after a stall) goes out in slices of this many seconds of data
CATCH_UP_SLICE_S = 0.1
#: how often on_status is called while nothing changes
STATUS_INTERVAL_S = 1.0
#: the sensor swaps a simulated walk offers: the pair of sensors put on each
#: other's segment, left for right
WALK_SWAPS: dict[str, tuple[str, ...]] = {
    "none": (),
    "thighs": ("right_thigh", "left_thigh"),
    "shanks": ("right_shank", "left_shank"),
    "feet": ("right_foot", "left_foot"),
}


class _TimedSource(Device):
    """A device whose samples come from a computation paced by the wall clock."""

    def __init__(self, **options):
        super().__init__(**options)
        self._thread: threading.Thread | None = None
        self._stop_event = threading.Event()
        self._trackers: dict[str, SensorTracker] = {}

    def status(self) -> list[SensorStatus]:
        now = time.monotonic()
        return [self._tracker(s).snapshot(now) for s in self.sensors]

    def _tracker(self, sensor: str) -> SensorTracker:
        tr = self._trackers.get(sensor)
        if tr is None:
            tr = self._trackers[sensor] = SensorTracker(sensor, device_clock=False)
            tr.port_lost("not open")
        return tr

    def _start(self) -> None:
        self._trackers = {}
        self._stop_event.clear()
        self._prepare()
        start = time.monotonic()
        for s in self.sensors:
            self._tracker(s).port_opened(start)
        self._thread = threading.Thread(
            target=self._run, args=(start,), daemon=True, name=f"gaitdash-{self.NAME}"
        )
        self._thread.start()

    def _stop(self) -> None:
        self._stop_event.set()
        join(self._thread)
        self._thread = None
        for tr in self._trackers.values():
            tr.port_lost("closed")

    def _run(self, start: float) -> None:
        tick = 0
        last_status = start
        while True:
            tick += 1
            if self._stop_event.wait(max(0.0, start + tick * BATCH_INTERVAL_S - time.monotonic())):
                return
            now = time.monotonic()
            tick = max(tick, int((now - start) / BATCH_INTERVAL_S))  # after a stall: no spin
            try:
                more = self._produce(start, now)
            except Exception as exc:  # report it, do not die silently
                log.exception("%s device failed", self.NAME)
                for tr in self._trackers.values():
                    tr.finished(f"the {self.NAME} stopped with an error: {exc}")
                more = False
            for s in self.sensors:
                st = self._tracker(s).changed(now)
                if st is not None:
                    self._emit_status(st)
            if not more:
                return
            if now - last_status >= STATUS_INTERVAL_S:
                last_status = now
                for st in self.status():
                    self._emit_status(st)

    def _deliver(
        self,
        sensor: str,
        t: np.ndarray,
        q: np.ndarray,
        now: float,
        due: np.ndarray,
        gyro: np.ndarray | None = None,
        acc: np.ndarray | None = None,
    ) -> None:
        batch = SampleBatch(
            sensor,
            np.array(t, dtype=float),
            np.array(q, dtype=float),
            np.full(t.shape[0], now),
            None if gyro is None else np.array(gyro, float),
            None if acc is None else np.array(acc, float),
        )
        self._tracker(sensor).record(batch, sample_host_s=due)
        self._emit_samples(batch)

    def _prepare(self) -> None:
        """Set up the data source before the thread starts."""

    def _produce(self, start: float, now: float) -> bool:
        """Deliver the samples due by ``now``; return False when the source has ended."""
        raise NotImplementedError


class SimulatorDevice(_TimedSource):
    """Seven simulated sensors (pelvis, both legs) in real time, standing until told to walk:
    orientation, gyroscope (rad/s) and accelerometer (m/s²) of every sensor
    (:meth:`~gaitdash.lab.simulate.GaitStream.next_imu`)."""

    NAME = "simulator"
    supports_walking = True
    OPTIONS: ClassVar[dict[str, Option]] = {
        "sampling_rate_hz": Option(float, 100.0, "samples per second per sensor, 10 to 2000"),
        "preset": Option(str, "normal", f"gait pattern: {', '.join(PRESETS)}"),
        "stride_time_s": Option(float, None, "stride time in seconds (default: the preset's)"),
        "noise_deg": Option(float, 0.2, "orientation noise per sample, degrees RMS"),
        "walking_speed_m_s": Option(
            float,
            None,
            "true walking speed, 0.1 to 3 m/s (sets the stride time; default: the preset's "
            "stride time, about 1.2 m/s for 'normal')",
        ),
        "height_m": Option(
            float, 1.75, "the simulated walker's height, 1.0 to 2.3 m (leg lengths)"
        ),
        "seed": Option(int, None, "random seed (same seed, same mountings and noise)"),
        "swap": Option(
            str,
            None,
            "sensors put on the wrong segment, e.g. right_thigh:left_thigh (pairs, comma "
            "separated): a demonstration of the swapped-sensor warning",
        ),
    }

    def __init__(self, **options):
        super().__init__(**options)
        o = self.options
        self._swap: dict[str, str] = {}
        if o["swap"]:
            from ..core.swaps import normalise_pairs, swap_mapping

            try:
                pairs = [p.split(":") for p in str(o["swap"]).split(",") if p.strip()]
                self._swap = swap_mapping(normalise_pairs(pairs, SENSORS))
            except ValueError as exc:
                raise DeviceConfigError(f"swap: {exc}") from None
        if not 10 <= o["sampling_rate_hz"] <= 2000:
            raise DeviceConfigError(
                f"sampling_rate_hz must be between 10 and 2000, got {o['sampling_rate_hz']:g}"
            )
        if o["preset"] not in PRESETS:
            raise DeviceConfigError(
                f"unknown gait preset '{o['preset']}'; choose one of {', '.join(PRESETS)}"
            )
        if o["stride_time_s"] is not None and not 0.5 <= o["stride_time_s"] <= 3.0:
            raise DeviceConfigError(
                f"stride_time_s must be between 0.5 and 3 s, got {o['stride_time_s']:g}"
            )
        if o["walking_speed_m_s"] is not None and not 0.1 <= o["walking_speed_m_s"] <= 3.0:
            raise DeviceConfigError(
                f"walking_speed_m_s must be between 0.1 and 3 m/s, got {o['walking_speed_m_s']:g}"
            )
        if not 1.0 <= o["height_m"] <= 2.3:
            raise DeviceConfigError(
                f"height_m must be between 1.0 and 2.3 m, got {o['height_m']:g}"
            )
        if not 0 <= o["noise_deg"] <= 10:
            raise DeviceConfigError(f"noise_deg must be between 0 and 10, got {o['noise_deg']:g}")
        self._walking = False
        self._stream: GaitStream | None = None
        self._k = 0
        self._lock = threading.Lock()  # the stream between the device thread and set_walk
        #: the next walk's settings (kept for the stream, made when the device opens)
        self._walk: dict[str, Any] | None = None

    @property
    def sensors(self) -> list[str]:
        return list(SENSORS)

    @property
    def walking(self) -> bool:
        return self._walking

    def set_walking(self, walking: bool) -> None:
        self._walking = bool(walking)

    def set_walk(
        self,
        preset: str | None = None,
        walking_speed_m_s: float | None = None,
        turns: bool = False,
        swap: str = "none",
    ) -> dict:
        """The next walk's simulation: ``preset`` (default: the session's),
        true ``walking_speed_m_s`` (default: the session's, else the preset's stride time),
        ``turns`` (a 180° turn after every 5 s of walking, as at a walkway's ends) and
        ``swap`` (one of :data:`WALK_SWAPS`: that pair of sensors on each other's segment,
        each keeping its mounting, as if put on so before the calibration). It takes effect
        once the walker stands still, for the whole walk. Returns the walk's settings with
        its true speed (m/s); DeviceConfigError in words for a bad value."""
        from ..lab.simulate import kinematic_stride_length_m

        o = self.options
        preset = preset or o["preset"]
        if preset not in PRESETS:
            raise DeviceConfigError(
                f"unknown gait preset '{preset}'; choose one of {', '.join(PRESETS)}"
            )
        if walking_speed_m_s is None and preset == o["preset"]:
            walking_speed_m_s = o["walking_speed_m_s"]
        if walking_speed_m_s is not None and not 0.1 <= walking_speed_m_s <= 3.0:
            raise DeviceConfigError(
                f"walking speed must be between 0.1 and 3 m/s, got {walking_speed_m_s:g}"
            )
        if swap not in WALK_SWAPS:
            raise DeviceConfigError(
                f"unknown sensor swap '{swap}'; choose one of {', '.join(WALK_SWAPS)}"
            )
        pair = WALK_SWAPS[swap]
        placement = {pair[0]: pair[1], pair[1]: pair[0]} if pair else {}
        stride_time = o["stride_time_s"] if preset == o["preset"] else None
        walk: dict[str, Any] = {
            "preset": preset,
            "walking_speed_m_s": walking_speed_m_s,
            "stride_time_s": None if walking_speed_m_s is not None else stride_time,
            "turns": bool(turns),
            "placement": placement,
        }
        with self._lock:
            self._walk = walk
            if self._stream is not None:
                self._stream.set_walk(**walk)
        length = kinematic_stride_length_m(preset, o["height_m"])
        if walking_speed_m_s is None:
            from ..lab.simulate import gait_pattern

            walking_speed_m_s = length / (stride_time or gait_pattern(preset).stride_time_s)
        return {
            "preset": preset,
            "walking_speed_m_s": round(float(walking_speed_m_s), 3),
            "turns": bool(turns),
            "swap": swap,
        }

    def _prepare(self) -> None:
        o = self.options
        try:
            self._stream = GaitStream(
                o["sampling_rate_hz"],
                preset=o["preset"],
                stride_time_s=o["stride_time_s"],
                noise_deg=o["noise_deg"],
                seed=o["seed"],
                height_m=o["height_m"],
                walking_speed_m_s=o["walking_speed_m_s"],
            )
        except CoreError as exc:
            raise DeviceConfigError(str(exc)) from None
        if self._walk is not None:
            self._stream.set_walk(**self._walk)
        self._k = 0

    def _produce(self, start: float, now: float) -> bool:
        stream = self._stream
        assert stream is not None, "_prepare() runs before the first _produce()"
        sampling_rate_hz = stream.sampling_rate_hz
        # sample i is due at start + i / sampling_rate_hz
        due = int((now - start) * sampling_rate_hz) + 1 - self._k
        if due <= 0:
            return True
        with self._lock:
            stream.walking = self._walking
            imu = stream.next_imu(due)
        self._k += due
        # After a stall (a busy machine) many samples are due at once. They go out in slices
        # of CATCH_UP_SLICE_S, every sensor in turn, so that no sensor is ever seconds of
        # data ahead of another (a consumer that runs between two deliveries would otherwise
        # take the sensors not yet delivered for late ones).
        step = max(1, int(CATCH_UP_SLICE_S * sampling_rate_hz))
        for a in range(0, due, step):
            sl = slice(a, a + step)
            t = imu.time_s[sl]
            host = start + t
            for sensor in SENSORS:
                src = self._swap.get(sensor, sensor)
                self._deliver(
                    sensor,
                    t,
                    imu.quaternions[src][sl],
                    now,
                    host,
                    imu.gyro[src][sl],
                    imu.acc[src][sl],
                )
        return True


class ReplayDevice(_TimedSource):
    """A recording CSV played back in real time (or faster), optionally in a loop.

    Delivered ``time_s`` is the recording's time (from its first sample), plus the length
    of the recording per completed loop, so it keeps increasing; at ``speed`` 2 it advances
    twice as fast as the wall clock and the measured rate is twice the recording's.
    """

    NAME = "replay"
    OPTIONS: ClassVar[dict[str, Option]] = {
        "path": Option(str, None, "recording CSV (or .csv.gz) to play", required=True),
        "speed": Option(float, 1.0, "playback speed factor (2 = twice as fast), 0.1 to 50"),
        "loop": Option(bool, False, "start again at the end instead of stopping"),
        "max_bytes": Option(
            int, None, "refuse a recording larger than this, inflated (bytes); the server sets it"
        ),
    }

    def __init__(self, **options):
        super().__init__(**options)
        from ..formats.recording_csv import RecordingTooLarge, read_recording

        o = self.options
        if not 0.1 <= o["speed"] <= 50:
            raise DeviceConfigError(f"speed must be between 0.1 and 50, got {o['speed']:g}")
        path = Path(o["path"]).expanduser()
        shown = path.name  # messages never quote the file's contents, nor its folder
        if not path.is_file():
            raise DeviceConfigError(f"recording {shown} not found: check the file name")
        limit = o["max_bytes"]
        too_large = DeviceConfigError(
            f"cannot replay {shown}: it is larger than the {limit or 0:,} bytes this server replays"
        )
        if limit is not None and path.stat().st_size > limit:
            raise too_large
        try:
            rec = read_recording(path, max_inflated_bytes=limit)
        except RecordingTooLarge:
            raise too_large from None
        except CoreError:
            raise DeviceConfigError(
                f"cannot replay {shown}: it is not a valid recording CSV "
                "(check it with 'gaitdash analyze' on the server)"
            ) from None
        except OSError as exc:
            raise DeviceConfigError(
                f"cannot replay {shown}: it cannot be read ({exc.strerror or 'error'})"
            ) from None
        if rec.n_samples < 2:
            raise DeviceConfigError(f"cannot replay {shown}: it has fewer than 2 samples")
        self._rec = rec
        self._t = rec.time_s - rec.time_s[0]
        # a loop lasts the recording plus one median interval, so the next loop's first
        # sample does not land on the last one
        self._period = float(self._t[-1] + np.median(np.diff(self._t)))
        self._i = 0
        self._loops = 0

    @property
    def sensors(self) -> list[str]:
        return list(self._rec.sensors)

    @property
    def duration_s(self) -> float:
        return self._period

    @property
    def sampling_rate_hz(self) -> float:
        """The recording's own rate (Hz): the one its header states, else its median
        sample interval's."""
        stated = self._rec.metadata.get("sampling_rate_hz")
        try:
            stated_hz = float(stated) if stated else float("nan")
        except ValueError:
            stated_hz = float("nan")
        if np.isfinite(stated_hz) and stated_hz > 0:
            return stated_hz
        return float(self._rec.sampling_rate_hz)

    def describe(self) -> dict:
        d = super().describe()
        d["recording"] = {
            "samples": self._rec.n_samples,
            "duration_s": self._rec.duration_s,
            "sampling_rate_hz": self._rec.sampling_rate_hz,
        }
        return d

    def _prepare(self) -> None:
        self._i = 0
        self._loops = 0

    def _produce(self, start: float, now: float) -> bool:
        speed = self.options["speed"]
        position = (now - start) * speed  # recording seconds played so far (all loops)
        n = self._t.size
        while True:
            offset = self._loops * self._period
            j = int(np.searchsorted(self._t, position - offset, side="right"))
            if j > self._i:
                sl = slice(self._i, j)
                t = self._t[sl] + offset
                due = start + t / speed
                for sensor in self.sensors:
                    gyro, acc = self._rec.gyro.get(sensor), self._rec.acc.get(sensor)
                    self._deliver(
                        sensor,
                        t,
                        self._rec.quaternions[sensor][sl],
                        now,
                        due,
                        None if gyro is None else gyro[sl],
                        None if acc is None else acc[sl],
                    )
                self._i = j
            if self._i < n:
                return True
            if not self.options["loop"]:
                for s in self.sensors:
                    self._tracker(s).finished(
                        f"end of the recording ({self._rec.duration_s:.1f} s replayed)"
                    )
                return False
            self._loops += 1
            self._i = 0
            if position - self._loops * self._period < 0:
                return True


#: a recording's name in the server's recordings folder: a plain file name, no folders
_RECORDING_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._ -]{0,127}")


def resolve_recording(folder: Path, name: object) -> Path:
    """The file of recording ``name`` in ``folder`` (the server's ``<data dir>/recordings``).

    Only a plain file name ending in ``.csv`` or ``.csv.gz`` is accepted: no folder, no
    ``..``, no absolute path, and a symbolic link must not lead out of the folder."""
    if not isinstance(name, str) or not name.strip():
        raise DeviceConfigError(
            'give "recording": the file name of a recording in the server\'s recordings '
            "folder (<data dir>/recordings)"
        )
    if (
        not _RECORDING_NAME.fullmatch(name)
        or ".." in name
        or not name.lower().endswith((".csv", ".csv.gz"))
    ):
        raise DeviceConfigError(
            "recording must be a file name ending in .csv or .csv.gz (letters, digits, "
            "'.', '_', '-', spaces; no folders) in the server's recordings folder"
        )
    root = folder.resolve()
    path = (root / name).resolve()
    if path.parent != root or not path.is_file():
        raise DeviceConfigError(f"there is no recording {name} in the server's recordings folder")
    return path
