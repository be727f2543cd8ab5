"""Each live session in a process of its own: :class:`SessionProcess`.

A session's device (decoding, or the simulator), both aligners, the calibration, the live
angles and the trial writer are all Python that holds the GIL. With five rooms recording
on one server, running them in the API's process starved the event loop: health checks
took seconds and Stop took minutes. Here every session's
:class:`~gaitdash.services.acquisition.SessionEngine` runs unchanged in a child process
with its own event loop and its own database connection (SQLite in WAL mode takes writers
from several processes); the API's process keeps only a proxy with the same interface the
routes use, and forwards the live messages, already serialised once in the child, to the
viewers as they are.

Protocol (one ``multiprocessing`` pipe, pickled tuples):

- child -> parent: ``("hello", snapshot)`` once the device is open, or ``("failed", kind,
  message)``; ``("pub", type, json_text, snapshot)`` for every live message (``snapshot``:
  the engine's whole :meth:`~gaitdash.services.acquisition.SessionEngine.snapshot` with a
  ``state`` or ``status`` message, None with the others, so ``GET /api/sessions/{id}``
  shows every field the in-process engine shows: live strides included); ``("ret",
  call_id, ok, value_or_(kind, message), snapshot)`` for every command.
- parent -> child: ``("call", call_id, method, kwargs)`` with method one of :data:`COMMANDS`
  (``start_trial`` takes ``calibration_id``: the calibration whose accepted decision the API
  read from the database; the engine refuses it when its calibration is another).

The child dies with the parent (Linux ``PR_SET_PDEATHSIG``, and end-of-pipe elsewhere): a
server killed with ``kill -9`` takes its acquisition with it, exactly as when both ran in
one process, and the next start marks the trial interrupted with its stored samples. The
child makes itself the OOM killer's first choice (``oom_score_adj`` 500): when memory runs
out, a room is lost, never the API and every room with it.

The parent outlives a child that dies or freezes (the samples stored so far are kept):

- every command has a bound (:data:`CALL_TIMEOUT_S`); on time-out it fails with
  :class:`~gaitdash.services.errors.SessionNotAnswering` (503) in words;
- a child that sends nothing for ``silence_s`` (20 s; it sends its status twice a second)
  is frozen: it is killed;
- a child that ended (killed, crashed, or killed as frozen) is noticed at once (end of
  pipe): its trial's spill file is merged, the trial marked *interrupted* with the reason
  (audit ``trial.interrupted``), and the session says so in its ``detail``; the session
  no longer counts as live, and the patient's next session starts as usual.
"""

from __future__ import annotations

import asyncio
import contextlib
import ctypes
import json
import logging
import multiprocessing
import os
import signal
import sys
import threading
import time
from dataclasses import dataclass
from multiprocessing.connection import Connection
from multiprocessing.process import BaseProcess
from pathlib import Path

from ..core.errors import CoreError
from ..devices.base import DeviceError
from . import errors as se
from . import live
from .capacity import raise_priority
from .hub import Hub

log = logging.getLogger(__name__)

COMMANDS = ("calibrate", "start_trial", "stop_trial", "close")
START_TIMEOUT_S = 60.0
#: how long the API waits for the child's answer to each command, in seconds. Stop waits
#: up to 1 s for late sensors and 3 s for storage in the child (then answers anyway); a new
#: trial retries a locked database for up to 15 s (``store.BUSY_RETRY_S``); close stops the
#: trial as Stop does
CALL_TIMEOUT_S = {"calibrate": 10.0, "start_trial": 20.0, "stop_trial": 10.0, "close": 15.0}
#: after its answer to close, how long a child that still talks may take to store what is
#: left and exit (it drains its trial writers for up to 10 s) before it is killed
EXIT_WAIT_S = 12.0
#: no message at all from a child for this long (seconds): it is frozen, and killed
SILENCE_S = 20.0
#: a child heard from within this long is working (its status comes every 0.5 s)
HEARD_RECENTLY_S = 2.0
#: the child's ``/proc/self/oom_score_adj``: the OOM killer takes a session before the API
CHILD_OOM_SCORE_ADJ = 500
_WHAT = {
    "calibrate": "the calibration",
    "start_trial": "starting the walk",
    "stop_trial": "Stop",
    "close": "closing the session",
}
_ERRORS: dict[str, type[Exception]] = {
    "Conflict": se.Conflict,
    "InvalidInput": se.InvalidInput,
    "NotFound": se.NotFound,
    "StorageUnavailable": se.StorageUnavailable,
    "DeviceError": DeviceError,
    "CoreError": CoreError,
}


@dataclass(frozen=True)
class SessionConfig:
    """What the child needs to run a session (picklable)."""

    session_id: int
    driver: str
    options: dict
    database_url: str
    user_id: int | None
    username: str | None
    spill_dir: str | None
    live_rate_hz: float


def _error_kind(exc: BaseException) -> str:
    for kind, cls in _ERRORS.items():
        if isinstance(exc, cls):
            return kind
    return "ServiceError"


# ------------------------------------------------------------------------------ the child


#: the live messages that carry the engine's snapshot to the parent
_SNAPSHOT_TYPES = ("state", "status")


class _PipeHub:
    """The child's stand-in for :class:`Hub`: every message goes to the parent as JSON; a
    state or status message with the engine's snapshot (``snapshot``: the engine's method)."""

    def __init__(self, send, snapshot=None):
        self._send = send
        self._snapshot = snapshot

    n_viewers = 0

    def publish(self, message: dict) -> None:
        mtype = message["type"]
        snap = None
        if self._snapshot is not None and mtype in _SNAPSHOT_TYPES:
            snap = self._snapshot()
        self._send(("pub", mtype, json.dumps(message, separators=(",", ":")), snap))


def _die_with_parent() -> None:
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG


def _prefer_as_oom_victim() -> None:
    """Raise this process's ``oom_score_adj`` (allowed without privileges): when memory
    runs out, the kernel kills a session process rather than the API and every room."""
    with contextlib.suppress(OSError):
        with open("/proc/self/oom_score_adj", "w") as f:
            f.write(str(CHILD_OOM_SCORE_ADJ))


def child_main(conn, config: SessionConfig, parent_pid: int) -> None:
    """Entry point of the session process: run the engine until told to close or the
    parent goes away."""
    _prefer_as_oom_victim()
    _die_with_parent()
    raise_priority(f"session {config.session_id}")  # before the device's threads start
    if os.getppid() != parent_pid:  # the parent died before prctl took effect
        return
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl+C is for the server to handle
    asyncio.run(_child(conn, config))


async def _child(conn, config: SessionConfig) -> None:
    from ..devices.registry import create_device
    from ..storage.db import make_engine, session_factory
    from .acquisition import SessionEngine
    from .store import SessionStore

    loop = asyncio.get_running_loop()
    lock = threading.Lock()

    def send(msg) -> None:
        with lock:
            conn.send(msg)

    db = make_engine(config.database_url)
    store = SessionStore(
        session_factory(db),
        config.user_id,
        config.username,
        spill_dir=None if config.spill_dir is None else Path(config.spill_dir),
    )
    try:
        device = create_device(config.driver, **config.options)
        engine = SessionEngine(
            config.session_id, device, store, loop, live_rate_hz=config.live_rate_hz
        )
        engine.hub = _PipeHub(send, engine.snapshot)  # type: ignore[assignment]
        await engine.start()
    except Exception as exc:
        send(("failed", _error_kind(exc), str(exc)))
        db.dispose()
        return
    send(("hello", engine.snapshot(), list(engine.sensors)))
    commands: asyncio.Queue = asyncio.Queue()

    def read() -> None:  # blocking reads on a thread; EOF: the parent went away
        while True:
            try:
                msg = conn.recv()
            except (EOFError, OSError):
                loop.call_soon_threadsafe(commands.put_nowait, None)
                return
            loop.call_soon_threadsafe(commands.put_nowait, msg)

    threading.Thread(target=read, daemon=True, name="gaitdash-session-commands").start()
    try:
        while True:
            msg = await commands.get()
            if msg is None:
                await engine.close()
                return
            _, call_id, method, kwargs = msg
            try:
                value = await _run(engine, method, kwargs)
                reply = ("ret", call_id, True, value, engine.snapshot())
            except Exception as exc:
                if not isinstance(
                    exc, (se.ServiceError, se.NotFound, se.Conflict, CoreError, DeviceError)
                ):
                    log.exception("session %s: %s failed", config.session_id, method)
                reply = ("ret", call_id, False, (_error_kind(exc), str(exc)), engine.snapshot())
            with contextlib.suppress(OSError, EOFError):
                send(reply)
            if method == "close":
                return
    finally:
        from .trial_writer import drain_writers

        await drain_writers(timeout_s=10.0)
        db.dispose()


async def _run(engine, method: str, kwargs: dict):
    if method == "calibrate":
        engine.begin_calibration()
        return None
    if method == "start_trial":
        return await engine.start_trial(
            calibration_id=kwargs.get("calibration_id"), simulation=kwargs.get("simulation")
        )
    if method == "stop_trial":
        return await engine.stop_trial()
    if method == "close":
        await engine.close()
        return None
    raise se.InvalidInput(f"unknown session command {method!r}")


# ------------------------------------------------------------------------------ the parent


class SessionProcess:
    """The API's handle on a session running in its own process; the same interface as
    :class:`~gaitdash.services.acquisition.SessionEngine` offers the routes. Call every
    method from the event loop."""

    def __init__(
        self,
        config: SessionConfig,
        loop: asyncio.AbstractEventLoop,
        factory=None,
        silence_s: float = SILENCE_S,
    ):
        self.config = config
        #: the API's database sessions, to keep the walk of a child that ended (None: not kept
        #: here; the next start marks it interrupted)
        self.factory = factory
        self.silence_s = silence_s
        self.session_id = config.session_id
        self.driver = config.driver
        self.loop = loop
        self.hub = Hub()
        self.sensors: list[str] = []
        self._snap: dict = {
            "state": "connecting",
            "detail": "",
            "trial_id": None,
            "trial_started_at": None,
            "calibration": None,
            "sensors": [],
            "storage": None,
            "sensor_swaps": None,
            "strides": None,
            "simulation": None,
        }
        self._calls: dict[int, asyncio.Future] = {}
        self._next_call = 0
        self._hello: asyncio.Future = loop.create_future()
        self._conn: Connection | None = None
        self._proc: BaseProcess | None = None
        self._send_lock = threading.Lock()
        self._last_heard = time.monotonic()  #: when the child's last message arrived
        self._ended = False  #: the child's end of the pipe is closed: it has ended
        self._ended_event = asyncio.Event()
        self._closing = False  #: close() was asked for: the end is expected
        self._silent_for: float | None = None  #: set when killed as frozen
        self._after: asyncio.Task | None = None  #: keeping the walk of a child that ended
        self._watch: asyncio.Task | None = None

    # the engine's attributes the routes read
    state = property(lambda self: self._snap["state"])
    detail = property(lambda self: self._snap["detail"])
    trial_id = property(lambda self: self._snap["trial_id"])
    trial_started_at = property(lambda self: self._snap["trial_started_at"])
    calibration_summary = property(lambda self: self._snap["calibration"])
    sensor_swaps = property(lambda self: self._snap.get("sensor_swaps"))
    simulation = property(lambda self: self._snap.get("simulation"))

    def snapshot(self) -> dict:
        return {**self._snap, "viewers": self.hub.n_viewers}

    @property
    def alive(self) -> bool:
        """The child runs and has not been closed: the session counts as live."""
        return (
            not self._ended
            and not self._closing
            and self._proc is not None
            and self._proc.is_alive()
        )

    @property
    def pid(self) -> int | None:
        return None if self._proc is None else self._proc.pid

    async def start(self) -> None:
        ctx = multiprocessing.get_context("spawn")
        parent_conn, child_conn = ctx.Pipe()
        self._conn = parent_conn
        # started from the loop's thread: PR_SET_PDEATHSIG follows the thread that forked
        self._proc = ctx.Process(
            target=child_main,
            args=(child_conn, self.config, os.getpid()),
            name=f"gaitdash-session-{self.session_id}",
            daemon=True,
        )
        self._proc.start()
        child_conn.close()
        threading.Thread(
            target=self._read, daemon=True, name=f"gaitdash-session-{self.session_id}-reader"
        ).start()
        try:
            kind, payload = await asyncio.wait_for(self._hello, START_TIMEOUT_S)
        except TimeoutError:
            self._kill()
            raise se.ServiceError("the session's acquisition process did not start") from None
        if kind == "failed":
            self._proc.join(5)
            err_kind, message = payload
            raise _ERRORS.get(err_kind, se.ServiceError)(message)
        snap, self.sensors = payload
        self._update(snap)
        self._watch = asyncio.ensure_future(self._watchdog())

    async def calibrate(self) -> None:
        await self._call("calibrate")

    def begin_calibration(self) -> None:
        raise TypeError("use 'await calibrate()' on a session process")

    async def start_trial(
        self, calibration_id: int | None = None, simulation: dict | None = None
    ) -> int:
        return await self._call("start_trial", calibration_id=calibration_id, simulation=simulation)

    async def stop_trial(self) -> int:
        trial_id = self.trial_id
        try:
            return await self._call("stop_trial")
        except se.SessionNotAnswering:
            # the child stopped recording and still stores or analyses the walk (a long one,
            # a slow database): that is Stop done; ``detail`` says what is left
            if (
                self._heard_recently()
                and self._snap["state"] == "stopped"
                and self._snap["trial_id"] == trial_id
            ):
                return trial_id
            raise

    async def close(self) -> None:
        """Close the session: the child stops its trial, stores it and exits, within
        :data:`CALL_TIMEOUT_S` (answer) and :data:`EXIT_WAIT_S` (exit); else it is killed,
        and a walk it had not stored is kept as interrupted."""
        self._closing = True
        proc = self._proc
        if proc is not None and proc.is_alive() and not self._ended:
            try:
                await self._call("close")
            except se.ServiceError as exc:
                log.error("session %s did not close (%s); stopping it", self.session_id, exc)
            if self._heard_recently():  # working: it stores what is left, then exits
                await asyncio.to_thread(proc.join, EXIT_WAIT_S)
            await asyncio.to_thread(self._kill)
        if proc is not None:
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._ended_event.wait(), 5.0)
        if self._after is not None:
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(asyncio.shield(self._after), 15.0)
        self._snap["state"] = "closed"

    # -- plumbing --
    async def _call(self, method: str, **kwargs):
        conn = self._conn
        if self._ended or self._proc is None or conn is None or not self._proc.is_alive():
            raise se.Conflict("this session's acquisition process has stopped: start a new session")
        self._next_call += 1
        call_id = self._next_call
        fut = self.loop.create_future()
        self._calls[call_id] = fut
        with self._send_lock:
            conn.send(("call", call_id, method, kwargs))
        timeout = CALL_TIMEOUT_S[method]
        try:
            ok, value, snap = await asyncio.wait_for(fut, timeout)
        except TimeoutError:
            self._calls.pop(call_id, None)
            log.error(
                "session %s: %s got no answer from its process within %g s (last message "
                "%.1f s ago)",
                self.session_id,
                method,
                timeout,
                time.monotonic() - self._last_heard,
            )
            raise se.SessionNotAnswering(
                f"the session's acquisition process does not answer: {_WHAT[method]} got no "
                f"reply within {timeout:g} s. The samples stored so far are kept; if the "
                f"process stays silent for {self.silence_s:g} s it is stopped and the walk is "
                "kept as interrupted."
            ) from None
        self._update(snap)
        if not ok:
            kind, message = value
            raise _ERRORS.get(kind, se.ServiceError)(message)
        return value

    def _update(self, snap: dict) -> None:
        self._snap.update({k: v for k, v in snap.items() if k != "viewers"})

    def _read(self) -> None:
        """Reader thread: child messages -> the loop (live text straight to the viewers)."""
        conn = self._conn
        assert conn is not None
        while True:
            try:
                msg = conn.recv()
            except (EOFError, OSError):
                with contextlib.suppress(RuntimeError):  # RuntimeError: the loop has closed
                    self.loop.call_soon_threadsafe(self._gone)
                return
            self._last_heard = time.monotonic()
            try:
                self.loop.call_soon_threadsafe(self._dispatch, msg)
            except RuntimeError:  # the loop has closed
                return

    def _dispatch(self, msg) -> None:
        kind = msg[0]
        if kind == "pub":
            _, _mtype, text, snap = msg
            if snap is not None:  # the child engine's own snapshot: every field, as in-process
                self._update(snap)
            self.hub.publish_text(text)
        elif kind == "ret":
            _, call_id, ok, value, snap = msg
            fut = self._calls.pop(call_id, None)
            if fut is not None and not fut.done():
                fut.set_result((ok, value, snap))
            elif snap:  # the answer to a call that timed out: its state still counts
                self._update(snap)
        elif kind in ("hello", "failed") and not self._hello.done():
            self._hello.set_result((kind, msg[1:]))

    def _gone(self) -> None:
        """The child ended (closed, crashed, killed): its end of the pipe closed."""
        if self._ended:
            return
        self._ended = True
        if not self._hello.done():
            self._hello.set_result(("failed", ("ServiceError", "the session process ended")))
        for fut in self._calls.values():
            if not fut.done():
                fut.set_result(
                    (
                        False,
                        (
                            "Conflict",
                            "the session's acquisition process "
                            "stopped; the samples stored so far are kept",
                        ),
                        {},
                    )
                )
        self._calls.clear()
        if self._watch is not None:
            self._watch.cancel()
        self._ended_event.set()
        if not self._closing:
            self._snap["detail"] = (
                "the acquisition process stopped unexpectedly: keeping what it recorded"
            )
        self._after = asyncio.ensure_future(self._after_end())

    async def _after_end(self) -> None:
        """Keep the walk of a child that ended before storing it: merge its spill file, mark
        the trial interrupted with the reason, and say so (live state, ``detail``)."""
        closing = self._closing
        reason = await asyncio.to_thread(self._end_words)
        trial_id = self._snap.get("trial_id")
        kept = None
        if trial_id is not None and self.factory is not None:
            kept = await self._interrupt(int(trial_id), reason)
        if kept is not None:
            detail = (
                f"{reason}: the walk is kept up to {kept['kept_s']:.1f} s after its start "
                f"({kept['n_samples']} samples); start a new session to go on"
            )
        elif closing:
            detail = "closed"
        else:
            detail = f"{reason}; start a new session to go on"
        if not closing or kept is not None:
            log.warning("session %s: %s", self.session_id, detail)
        # nothing of the process goes on: no storage problem to wait for, no live strides
        sensors = [
            {**x, "connected": False, "message": "the acquisition process stopped"}
            for x in self._snap.get("sensors") or []
        ]
        self._snap.update(state="closed", detail=detail, storage=None, strides=None)
        self._snap["sensors"] = sensors
        self.hub.publish(live.state_message("closed", detail, self._snap["trial_id"], None))

    def _end_words(self) -> str:
        """Why the child ended, in words (waits for its exit status)."""
        proc = self._proc
        if proc is None:
            return "the acquisition process stopped unexpectedly"
        proc.join(5)
        if proc.is_alive():  # closed its pipe but lives on: it is broken
            proc.kill()
            proc.join(5)
        code = proc.exitcode
        if self._closing:
            return "the session was closed before its acquisition process had stored the walk"
        if self._silent_for is not None:
            return (
                "the acquisition process stopped unexpectedly: it did not answer for "
                f"{self._silent_for:.0f} s and was stopped"
            )
        if code is not None and code < 0:
            try:
                name = signal.Signals(-code).name
            except ValueError:
                name = f"signal {-code}"
            if -code == signal.SIGKILL:
                return (
                    "the acquisition process stopped unexpectedly: it was killed (SIGKILL, by "
                    "another program or by the system when memory ran out)"
                )
            return f"the acquisition process stopped unexpectedly: it was killed ({name})"
        if code:
            return (
                f"the acquisition process stopped unexpectedly: it ended with an error (exit "
                f"status {code}; see the server log)"
            )
        return "the acquisition process stopped unexpectedly: it ended on its own"

    async def _interrupt(self, trial_id: int, reason: str) -> dict | None:
        """``SessionStore.interrupt_trial`` for the walk, retried for up to 10 s while the
        database refuses (after that, the next start marks it interrupted)."""
        from .store import SessionStore

        store = SessionStore(
            self.factory,
            self.config.user_id,
            self.config.username,
            spill_dir=None if self.config.spill_dir is None else Path(self.config.spill_dir),
        )
        deadline = time.monotonic() + 10.0
        pause = 0.25
        while True:
            try:
                return await asyncio.to_thread(
                    store.interrupt_trial, trial_id, self.session_id, reason
                )
            except Exception:
                if time.monotonic() + pause > deadline:
                    log.exception(
                        "session %s: trial %s could not be marked interrupted now; the next "
                        "start does it (its samples are kept)",
                        self.session_id,
                        trial_id,
                    )
                    return None
            await asyncio.sleep(pause)
            pause = min(2.0, 2 * pause)

    def _heard_recently(self) -> bool:
        return time.monotonic() - self._last_heard < HEARD_RECENTLY_S

    async def _watchdog(self) -> None:
        """Kill a child that sends nothing for ``silence_s`` (frozen: SIGSTOP, a hung
        driver): its end is then handled like a crash's, and the walk kept."""
        while not self._ended:
            await asyncio.sleep(min(1.0, self.silence_s / 4))
            if self._closing or self._ended:
                return
            silent = time.monotonic() - self._last_heard
            if silent >= self.silence_s:
                log.error(
                    "session %s: its acquisition process sent nothing for %.0f s; stopping it",
                    self.session_id,
                    silent,
                )
                self._silent_for = silent
                if self._proc is not None:
                    with contextlib.suppress(OSError, ValueError):
                        self._proc.kill()  # SIGKILL ends a stopped process too
                return

    def _kill(self) -> None:
        if self._proc is not None and self._proc.is_alive():
            self._proc.kill()
            self._proc.join(5)


def open_session(settings, factory, session_id: int, driver: str, options: dict, device, user):
    """A live session for the API: in its own process (``settings.session_processes``, the
    default) or, in the API's process, on the already created ``device``. Not started."""
    from .acquisition import SessionEngine
    from .store import SessionStore

    if settings.session_processes:
        return SessionProcess(
            SessionConfig(
                session_id=session_id,
                driver=driver,
                options=options,
                database_url=settings.resolved_database_url,
                user_id=user.id,
                username=user.username,
                spill_dir=str(settings.spill_dir),
                live_rate_hz=settings.live_rate_hz,
            ),
            asyncio.get_running_loop(),
            factory=factory,
            silence_s=settings.session_silence_s,
        )
    return SessionEngine(
        session_id,
        device,
        SessionStore(factory, user.id, user.username, spill_dir=settings.spill_dir),
        asyncio.get_running_loop(),
        live_rate_hz=settings.live_rate_hz,
    )
