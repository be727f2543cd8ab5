"""The device interface: what every sample source (simulator, replay, serial sensors) offers.

A :class:`Device` is created with its options (validated against the driver's
:attr:`Device.OPTIONS`), then :meth:`Device.open` starts its background thread(s), which
call ``on_samples`` with one :class:`SampleBatch` per sensor as data arrives and
``on_status`` with a :class:`SensorStatus` when a sensor connects, goes quiet, loses its
port or comes back (and about once a second while streaming). :meth:`Device.close` stops
the threads promptly; after it returns no callback runs any more.

Callbacks run on the device's thread(s), one at a time (the device serialises them). They
must be quick: hand the batch on (``loop.call_soon_threadsafe``, ``queue.put``) and return.

Errors are :class:`DeviceError` subclasses by phase, worded for the clinician:
:class:`DeviceConfigError` (bad options, raised by ``create_device`` or the constructor),
:class:`DeviceOpenError` (``open`` could not start: port missing, busy, no permission),
:class:`DeviceLost` (a port vanished while streaming; the device tries to reconnect and
reports the loss through ``on_status``, the error object is kept in ``last_error``).
"""

from __future__ import annotations

import json
import logging
import threading
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ..core.segments import SENSORS
from ..errors import GaitdashError

log = logging.getLogger("gaitdash.devices")


# --- errors ---------------------------------------------------------------------------------
class DeviceError(GaitdashError):
    """Base of every error of the devices layer (the API: 400)."""

    status, kind = 400, "device_error"


class DeviceConfigError(DeviceError):
    """The device options are wrong (unknown option, bad value, missing file or port name)."""


class DeviceOpenError(DeviceError):
    """The device could not be started (port not found, busy, no permission, already open)."""


class DeviceLost(DeviceError):
    """A port or sensor went away while streaming (unplugged, out of range, switched off)."""


# --- data -----------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class SampleBatch:
    """Consecutive samples of one sensor, as delivered by a device.

    ``time_s`` (n,) is the device's own clock in seconds (increasing; its zero is arbitrary
    and differs between ports), ``quaternions`` (n, 4) scalar-first unit quaternions mapping
    sensor-frame vectors to the global frame (z up), ``gyro_rad_s`` (n, 3) the optional rate
    of turn in the sensor frame (NaN rows where a sample had none), ``acc_m_s2`` (n, 3) the
    optional specific force (accelerometer, gravity included: about +9.81 m/s² up when
    still) in the sensor frame (NaN rows where a sample had none), ``received_s`` (n,) the
    host's ``time.monotonic()`` when the bytes arrived.
    """

    sensor: str
    time_s: np.ndarray
    quaternions: np.ndarray
    received_s: np.ndarray
    gyro_rad_s: np.ndarray | None = None
    acc_m_s2: np.ndarray | None = None

    def __post_init__(self):
        n = self.time_s.shape[0] if self.time_s.ndim == 1 else -1
        ok = (
            n >= 0
            and self.quaternions.shape == (n, 4)
            and self.received_s.shape == (n,)
            and (self.gyro_rad_s is None or self.gyro_rad_s.shape == (n, 3))
            and (self.acc_m_s2 is None or self.acc_m_s2.shape == (n, 3))
        )
        if not ok:
            raise ValueError(
                f"inconsistent batch shapes for {self.sensor}: time {self.time_s.shape}, "
                f"quaternions {self.quaternions.shape}, received {self.received_s.shape}, "
                f"gyro {None if self.gyro_rad_s is None else self.gyro_rad_s.shape}, "
                f"acc {None if self.acc_m_s2 is None else self.acc_m_s2.shape}"
            )

    def __len__(self) -> int:
        return int(self.time_s.shape[0])


@dataclass(frozen=True)
class SensorStatus:
    """How one sensor is doing, in numbers and in plain words (``message``)."""

    sensor: str
    connected: bool
    #: samples received per second, from host receipt times over the last ~2 s (0 when
    #: silent); not the sampling rate the device states. Sent to the browser as ``rate_hz``
    measured_rate_hz: float
    samples: int  #: delivered since open
    dropped: int  #: lost samples, from packet counters or timestamp gaps (0 when unknowable)
    bad_frames: int  #: frames that failed their checksum or could not be parsed
    last_sample_age_s: float | None  #: seconds since the last sample arrived (None: never)
    latency_ms: float | None  #: estimated delay from sampling to delivery (None: unknown)
    message: str


SamplesCallback = Callable[[SampleBatch], None]
StatusCallback = Callable[[SensorStatus], None]


# --- options --------------------------------------------------------------------------------
@dataclass(frozen=True)
class Option:
    """One driver option: its type, default and a line of help for forms and errors."""

    kind: type  #: float, int, str, bool, dict or list
    default: Any = None
    help: str = ""
    required: bool = False


def _coerce(driver: str, name: str, opt: Option, value: Any) -> Any:
    """``value`` as ``opt.kind`` (numbers and booleans may come as text from a form)."""
    if value is None:
        if opt.required:
            raise DeviceConfigError(f"the {driver} driver needs the option '{name}' ({opt.help})")
        return None
    kind = opt.kind
    words = _KIND_WORDS[kind]
    coerce = _COERCE.get(kind)
    if coerce is None:
        return value
    try:
        return coerce(value)
    except _Unfit:
        raise DeviceConfigError(
            f"option '{name}' of the {driver} driver must be {words}, got {value!r}"
        ) from None


class _Unfit(Exception):
    """The value is not of the option's kind (turned into a DeviceConfigError by _coerce)."""


_TRUE_WORDS = ("true", "1", "yes", "on")
_FALSE_WORDS = ("false", "0", "no", "off")


def _as_bool(value: Any) -> bool:
    """A bool, its words (true/false, 1/0, yes/no, on/off) or the integers 0 and 1."""
    if isinstance(value, bool):
        return value
    if isinstance(value, str) and value.strip().lower() in _TRUE_WORDS:
        return True
    if isinstance(value, str) and value.strip().lower() in _FALSE_WORDS:
        return False
    if isinstance(value, (int, np.integer)) and value in (0, 1):
        return bool(value)
    raise _Unfit


def _finite_number(value: Any) -> int | float:
    """A finite number from a number or its text (a bool is not a number)."""
    if isinstance(value, bool):
        raise _Unfit
    try:
        number = float(value) if not isinstance(value, (int, np.integer)) else int(value)
    except (TypeError, ValueError):
        raise _Unfit from None
    if not np.isfinite(number):
        raise _Unfit
    return number


def _as_int(value: Any) -> int:
    """A whole number (``3``, ``3.0``, ``"3"``)."""
    number = _finite_number(value)
    if float(number) != int(number):
        raise _Unfit
    return int(number)


def _as_float(value: Any) -> float:
    return float(_finite_number(value))


def _as_str(value: Any) -> str:
    """Text, or a path as text."""
    if isinstance(value, str):
        return value
    if hasattr(value, "__fspath__"):
        return str(value)
    raise _Unfit


def _as_dict(value: Any) -> dict:
    """A mapping, or its JSON text (from an environment variable or a command line)."""
    if isinstance(value, str) and value.strip().startswith("{"):
        try:
            value = json.loads(value)
        except ValueError:
            raise _Unfit from None
    if isinstance(value, Mapping):
        return dict(value)
    raise _Unfit


def _as_list(value: Any) -> list:
    """A list or tuple, or comma-separated text."""
    if isinstance(value, (list, tuple)):
        return list(value)
    if isinstance(value, str):
        return [v.strip() for v in value.split(",") if v.strip()]
    raise _Unfit


_COERCE: dict[type, Callable[[Any], Any]] = {
    bool: _as_bool,
    int: _as_int,
    float: _as_float,
    str: _as_str,
    dict: _as_dict,
    list: _as_list,
}


_KIND_WORDS = {
    float: "a number",
    int: "a whole number",
    str: "text",
    bool: "true or false",
    dict: 'a mapping (e.g. {"pelvis": "/dev/ttyUSB0"})',
    list: 'a list (e.g. ["pelvis", "right_thigh"])',
}


def check_sensor_names(names, where: str) -> list[str]:
    """The names, in canonical order, or a DeviceConfigError naming the first unknown one."""
    for n in names:
        if n not in SENSORS:
            raise DeviceConfigError(
                f"unknown sensor '{n}' in {where}; expected one of {', '.join(SENSORS)}"
            )
    return [s for s in SENSORS if s in set(names)]


#: old option name -> its name now; the old spelling is still accepted (stored sessions,
#: scripts) for a driver that has the new option
OPTION_ALIASES: dict[str, str] = {"sample_rate_hz": "sampling_rate_hz"}


def _renamed_options(driver: str, known: Mapping[str, Option], options: dict) -> dict:
    """``options`` with old option names (:data:`OPTION_ALIASES`) under their new names;
    DeviceConfigError when both spellings are given."""
    out = dict(options)
    for old, new in OPTION_ALIASES.items():
        if old in out and new in known:
            if new in out:
                raise DeviceConfigError(
                    f"the {driver} driver got both '{new}' and its old name '{old}'; give one"
                )
            out[new] = out.pop(old)
    return out


def current_option_names(options: Mapping[str, Any] | None) -> dict[str, Any]:
    """Stored or shown driver options with old names (:data:`OPTION_ALIASES`) under their new
    ones (a session stored before 0.2.0 says ``sample_rate_hz``); the new name wins."""
    out = dict(options or {})
    for old, new in OPTION_ALIASES.items():
        if old in out:
            value = out.pop(old)
            out.setdefault(new, value)
    return out


# --- the interface --------------------------------------------------------------------------
class Device(ABC):
    """A source of orientation samples: a driver instance with its options.

    Subclasses set :attr:`NAME`, :attr:`OPTIONS` (name -> :class:`Option`), and implement
    :meth:`_start`, :meth:`_stop`, :attr:`sensors` and :meth:`status`. The base class does
    option validation, the open/close state and serialised, exception-safe callbacks.
    """

    NAME: ClassVar[str] = ""
    OPTIONS: ClassVar[dict[str, Option]] = {}
    #: whether :meth:`set_walking` does something (the simulator only)
    supports_walking: ClassVar[bool] = False

    def __init__(self, **options):
        options = _renamed_options(self.NAME, self.OPTIONS, options)
        unknown = [k for k in options if k not in self.OPTIONS]
        if unknown:
            valid = ", ".join(self.OPTIONS) or "none"
            raise DeviceConfigError(
                f"unknown option '{unknown[0]}' for the {self.NAME} driver; valid options: {valid}"
            )
        self.options: dict[str, Any] = {
            name: _coerce(self.NAME, name, opt, options.get(name, opt.default))
            for name, opt in self.OPTIONS.items()
        }
        self._on_samples: SamplesCallback | None = None
        self._on_status: StatusCallback | None = None
        self._callback_lock = threading.RLock()  # close() may be called from a callback
        self._state_lock = threading.Lock()
        self._is_open = False
        self.last_error: DeviceError | None = None

    # -- public API --
    @property
    @abstractmethod
    def sensors(self) -> list[str]:
        """Segment names this device delivers, in :data:`~gaitdash.core.segments.SENSORS` order."""

    @abstractmethod
    def status(self) -> list[SensorStatus]:
        """The status of every sensor, in :attr:`sensors` order."""

    @property
    def sampling_rate_hz(self) -> float:
        """Samples per second per sensor, as the device or its file states it: the grid the
        session aligns and stores on. Drivers without a ``sampling_rate_hz`` option override
        this; there is no assumed rate."""
        stated = self.options.get("sampling_rate_hz")
        if not stated:
            raise DeviceConfigError(f"the {self.NAME} driver does not state its sampling rate")
        return float(stated)

    def describe(self) -> dict:
        """Driver name, options and ports, for the UI and the session record."""
        return {
            "driver": self.NAME,
            "options": dict(self.options),
            "sensors": self.sensors,
            "ports": self.ports(),
            "supports_walking": self.supports_walking,
            "open": self.is_open,
        }

    def ports(self) -> dict[str, str]:
        """sensor -> serial port path (empty for devices without ports)."""
        return {}

    @property
    def is_open(self) -> bool:
        return self._is_open

    def open(self, on_samples: SamplesCallback, on_status: StatusCallback | None = None) -> None:
        """Start delivering: ``on_samples(batch)`` per sensor batch, ``on_status(status)``."""
        with self._state_lock:
            if self._is_open:
                raise DeviceOpenError(f"the {self.NAME} device is already open")
            self._on_samples, self._on_status = on_samples, on_status
            self.last_error = None
            self._start()
            self._is_open = True

    def close(self) -> None:
        """Stop the threads (within ~0.1 s) and release the ports; safe to call twice."""
        with self._state_lock:
            if not self._is_open:
                return
            self._stop()
            with self._callback_lock:  # wait for a callback in flight, then cut them off
                self._on_samples = self._on_status = None
            self._is_open = False

    def set_walking(self, walking: bool) -> None:  # noqa: B027 - optional hook, no-op by default
        """Make the simulated subject walk or stand (a no-op for real sensors)."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.NAME} sensors={self.sensors} open={self.is_open}>"

    # -- for subclasses --
    @abstractmethod
    def _start(self) -> None:
        """Open ports and start threads; raise DeviceOpenError with a plain message."""

    @abstractmethod
    def _stop(self) -> None:
        """Stop threads and close ports; must return within ~0.5 s (use :func:`join`)."""

    def _emit_samples(self, batch: SampleBatch) -> None:
        with self._callback_lock:
            cb = self._on_samples
            if cb is None:
                return
            try:
                cb(batch)
            except Exception:  # a consumer bug must not kill the reader thread
                log.exception("on_samples callback failed for %s", batch.sensor)

    def _emit_status(self, status: SensorStatus) -> None:
        with self._callback_lock:
            cb = self._on_status
            if cb is None:
                return
            try:
                cb(status)
            except Exception:
                log.exception("on_status callback failed for %s", status.sensor)


def join(thread: threading.Thread | None, timeout_s: float = 2.0) -> None:
    """Join a device thread, unless we are that thread (close() called from a callback)."""
    if thread is None or thread is threading.current_thread():
        return
    thread.join(timeout=timeout_s)
    if thread.is_alive():
        log.warning("device thread %s did not stop within %.1f s", thread.name, timeout_s)
