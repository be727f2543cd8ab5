"""A trial's samples reach the database, whatever the database does: :class:`TrialWriter`.

The session engine hands the writer one chunk of aligned frames about once a second. The
writer stores them in order, one short unit of work each, on a worker thread. A write that
fails (disk full, "database is locked", the file gone read-only) is never the end of the
trial: the chunk and every later one stay queued in memory and are retried with a growing
pause (0.25 s to 2 s). While the database refuses them, queued chunks are also appended to a
spill file beside the database (``<data_dir>/spill/trial-<id>.chunks``), so that a server
killed during the problem loses nothing either; :func:`recover_spilled` merges such files at
the next start. When the disk itself is full the spill fails too and the chunks are kept in
memory only; :meth:`TrialWriter.status` says which, in words for the clinician.

Retries are idempotent: a chunk whose sequence number is already stored is skipped, so a
commit that succeeded but reported an error is not stored twice.

Spill file: a sequence of records ``b"GDC2" | uint32 header length | uint32 payload length
| uint32 CRC-32 of header and payload | JSON header | payload``, the payload ``float64 time
(n,) | float64 quaternions (sensors, n, 4) | per raw signal named in the header's ``raw``
list ("gyro", "acc"), float64 (sensors, n, 3)``, the header holding ``trial_id``, ``seq``,
``n``, ``sensors`` and ``raw``. A record whose lengths or checksum do not hold (cut short by
a full disk or a kill) is skipped, with a log line saying how many samples it held, and the
reader looks for the next record's marker: the records after it still count. A write that
fails part-way is cut back off the file. Files of the older layout (``b"GDCK"`` records
without lengths or checksum, ``raw`` absent before the raw signals) still read.
"""

from __future__ import annotations

import asyncio
import json
import logging
import os
import struct
import time
import zlib
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

log = logging.getLogger(__name__)

MAGIC = b"GDC2"
#: the records of files written before the lengths and checksum (read, never written)
MAGIC_V1 = b"GDCK"
_HEAD_V2 = struct.Struct("<4sIII")  # marker, header length, payload length, CRC-32
RETRY_MIN_S = 0.25
RETRY_MAX_S = 2.0
#: a write still waiting after this long (seconds) counts as a storage problem
STALL_S = 2.0

#: writers with work in progress (a closed session's writer must outlive it), by their task
_ACTIVE: dict[asyncio.Task, TrialWriter] = {}


#: the raw signals a chunk may carry, in the spill file's order
RAW_NAMES = ("gyro", "acc")


@dataclass
class Chunk:
    """One chunk of a trial: (n,) times in seconds, {sensor: (n, 4)} quaternions and the
    optional raw signals {sensor: (n, 3)}: ``gyro`` rad/s, ``acc`` m/s² (NaN where none)."""

    seq: int
    time_s: np.ndarray
    quats: dict[str, np.ndarray]
    spilled: bool = False
    gyro: dict[str, np.ndarray] | None = None
    acc: dict[str, np.ndarray] | None = None

    @property
    def duration_s(self) -> float:
        """Seconds covered: n sample intervals (the chunk's mean interval times n)."""
        n = self.time_s.size
        return float(self.time_s[-1] - self.time_s[0]) * n / (n - 1) if n > 1 else 0.0


def describe_storage_error(exc: BaseException) -> str:
    """A storage failure in a clinician's words."""
    text = str(exc).lower()
    if ("disk" in text and "full" in text) or "no space" in text or "file too large" in text:
        return "the disk is full"
    if "locked" in text or "busy" in text:
        return "the database is busy (locked by another program)"
    if "readonly" in text or "read-only" in text or "permission" in text:
        return "the database cannot be written (read-only or no permission)"
    return f"the database could not be written ({type(exc).__name__})"


# ------------------------------------------------------------------------------ spill file


def spill_path(spill_dir: Path, trial_id: int) -> Path:
    return Path(spill_dir) / f"trial-{int(trial_id)}.chunks"


def append_spill(path: Path, trial_id: int, sensors: list[str], chunk: Chunk) -> None:
    """Append one chunk as a record to the spill file (flushed and fsynced). A write that
    fails part-way (the disk filled) is cut back off the file before the error is raised,
    so no torn record is left between complete ones."""
    t = np.ascontiguousarray(chunk.time_s, dtype="<f8")
    q = np.ascontiguousarray(np.stack([chunk.quats[s] for s in sensors]), dtype="<f8")
    raw = {k: getattr(chunk, k) for k in RAW_NAMES if getattr(chunk, k) is not None}
    blobs = b"".join(
        np.ascontiguousarray(
            np.stack([v.get(s, np.full((t.size, 3), np.nan)) for s in sensors]), dtype="<f8"
        ).tobytes()
        for v in raw.values()
    )
    header = json.dumps(
        {
            "trial_id": trial_id,
            "seq": chunk.seq,
            "n": int(t.size),
            "sensors": sensors,
            "raw": list(raw),
        }
    ).encode()
    payload = t.tobytes() + q.tobytes() + blobs
    crc = zlib.crc32(payload, zlib.crc32(header))
    record = _HEAD_V2.pack(MAGIC, len(header), len(payload), crc) + header + payload
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "ab") as f:
        size = f.seek(0, os.SEEK_END)
        try:
            f.write(record)
            f.flush()
            os.fsync(f.fileno())
        except OSError:
            try:  # a torn record would corrupt the records appended after it
                f.truncate(size)
            except OSError:
                log.warning("spill file %s: a torn record could not be cut off", path)
            raise


@dataclass
class SpillRead:
    """What :func:`read_spill_file` found: the good records, and the damaged ones."""

    records: list[tuple[int, list[str], Chunk]]
    #: (byte offset, bytes, samples it said it held or None) of every record skipped
    damaged: list[tuple[int, int, int | None]]


def read_spill(path: Path) -> Iterator[tuple[int, list[str], Chunk]]:
    """The complete, intact records of a spill file: (trial_id, sensors, chunk)."""
    yield from read_spill_file(path).records


def read_spill_file(path: Path) -> SpillRead:
    """Every intact record of a spill file, and where the damaged ones were: a record cut
    short or failing its checksum is skipped (logged with the samples it held) and reading
    goes on at the next record marker."""
    data = Path(path).read_bytes()
    out = SpillRead([], [])
    pos = 0
    while pos < len(data):
        got = _record_at(data, pos)
        if got is not None:
            record, end = got
            out.records.append(record)
            pos = end
            continue
        nxt = _next_marker(data, pos + 1)
        n = _claimed_samples(data, pos)
        out.damaged.append((pos, nxt - pos, n))
        log.warning(
            "spill file %s: skipped a damaged record at byte %d (%d bytes, %s)",
            path,
            pos,
            nxt - pos,
            "holding an unknown number of samples" if n is None else f"holding {n} samples",
        )
        pos = nxt
    return out


def _next_marker(data: bytes, start: int) -> int:
    hits = [i for i in (data.find(MAGIC, start), data.find(MAGIC_V1, start)) if i >= 0]
    return min(hits) if hits else len(data)


def _claimed_samples(data: bytes, pos: int) -> int | None:
    """The ``n`` a damaged record's header says, when its header still parses."""
    try:
        if data[pos : pos + 4] == MAGIC:
            _, hlen, _, _ = _HEAD_V2.unpack_from(data, pos)
            head = json.loads(data[pos + _HEAD_V2.size : pos + _HEAD_V2.size + hlen])
        else:
            (hlen,) = struct.unpack_from("<I", data, pos + 4)
            head = json.loads(data[pos + 8 : pos + 8 + hlen])
        return int(head["n"])
    except (ValueError, KeyError, TypeError, struct.error):
        return None


def _record_at(data: bytes, pos: int) -> tuple[tuple[int, list[str], Chunk], int] | None:
    """The record starting at ``pos`` and the offset after it; None when it is damaged."""
    marker = data[pos : pos + 4]
    end: int | None
    try:
        if marker == MAGIC:
            _, hlen, plen, crc = _HEAD_V2.unpack_from(data, pos)
            start = pos + _HEAD_V2.size + hlen
            end = start + plen
            if end > len(data):
                return None
            header = data[pos + _HEAD_V2.size : start]
            if zlib.crc32(data[start:end], zlib.crc32(header)) != crc:
                return None
        elif marker == MAGIC_V1:
            (hlen,) = struct.unpack_from("<I", data, pos + 4)
            header = data[pos + 8 : pos + 8 + hlen]
            start, end = pos + 8 + hlen, None
        else:
            return None
        head = json.loads(header)
        n, sensors = int(head["n"]), [str(x) for x in head["sensors"]]
        raw_names = [str(k) for k in head.get("raw", [])]  # none before raw signals
        if not set(raw_names) <= set(RAW_NAMES) or n < 0:
            return None
    except (ValueError, KeyError, TypeError, AttributeError, struct.error):
        return None
    m = len(sensors)
    size = 8 * n * (1 + 4 * m + 3 * m * len(raw_names))
    if end is None:
        end = start + size
    if end > len(data) or end - start != size:
        return None
    t = np.frombuffer(data, "<f8", n, start).copy()
    q = np.frombuffer(data, "<f8", 4 * n * m, start + 8 * n).reshape(m, n, 4).copy()
    at = start + 8 * n * (1 + 4 * m)
    raw: dict[str, dict[str, np.ndarray]] = {}
    for k in raw_names:
        v = np.frombuffer(data, "<f8", 3 * n * m, at).reshape(m, n, 3).copy()
        raw[k] = dict(zip(sensors, v, strict=True))
        at += 8 * 3 * n * m
    chunk = Chunk(
        int(head["seq"]),
        t,
        dict(zip(sensors, q, strict=True)),
        gyro=raw.get("gyro"),
        acc=raw.get("acc"),
    )
    return (int(head["trial_id"]), sensors, chunk), end


def recover_spilled(store, spill_dir: Path) -> dict[int, int]:
    """Merge every spill file in ``spill_dir`` into the database (chunks not yet stored).
    Returns {trial_id: chunks merged}.

    The file is removed only once every intact record is merged (each chunk is committed
    on its own, and a retry skips what is stored). Damaged records are logged and their
    bytes kept beside it (``<file>.damaged``); a file whose merge fails part-way (database
    still unwritable) stays whole for the next start."""
    merged: dict[int, int] = {}
    for path in sorted(Path(spill_dir).glob("trial-*.chunks")):
        try:
            _merge_spill_file(store, path, merged)
        except Exception:
            log.exception("could not merge the spilled samples in %s; kept for later", path)
    return merged


def recover_spilled_trial(store, spill_dir: Path, trial_id: int) -> int:
    """Merge one trial's spill file (its session's process ended while the database refused
    its samples), as :func:`recover_spilled` does at start-up; the chunks
    merged (0 without a file). Raises when the database still refuses: the file is kept."""
    path = spill_path(spill_dir, trial_id)
    if not path.exists():
        return 0
    return _merge_spill_file(store, path, {}).get(trial_id, 0)


def _merge_spill_file(store, path: Path, merged: dict[int, int]) -> dict[int, int]:
    """Merge one spill file; ``merged`` ({trial_id: chunks}) is filled as chunks commit, so
    it tells what went in also when the merge fails part-way."""
    found = read_spill_file(path)
    n = 0
    for trial_id, _sensors, chunk in found.records:
        n += store.append_trial_chunk(trial_id, chunk.seq, chunk)
        merged[trial_id] = n
    if found.damaged:
        data = path.read_bytes()
        keep = path.with_name(path.name + ".damaged")
        with open(keep, "ab") as f:
            for at, size, _ in found.damaged:
                f.write(data[at : at + size])
            f.flush()
            os.fsync(f.fileno())
        lost = [x for _, _, x in found.damaged]
        log.warning(
            "%s: %d damaged record(s) could not be merged (%s samples); their bytes are kept in %s",
            path,
            len(lost),
            "unknown" if None in lost else sum(x for x in lost if x is not None),
            keep,
        )
    path.unlink()
    return merged


async def drain_writers(timeout_s: float) -> bool:
    """Wait for every writer still storing a trial (at shutdown); False on timeout."""
    if not _ACTIVE:
        return True
    _done, pending = await asyncio.wait(set(_ACTIVE), timeout=timeout_s)
    for task in pending:  # last chance: what is still queued goes to the spill file
        _ACTIVE[task]._spill_pending()
    return not pending


# ------------------------------------------------------------------------------ the writer


class TrialWriter:
    """Stores one trial's chunks in order, retrying forever, never dropping one.

    ``store`` needs ``append_trial_chunk(trial_id, seq, frames)`` (idempotent per seq),
    ``stop_trial(trial_id)`` and ``analyse_trial(trial_id)``. Call every method from the event
    loop.
    """

    def __init__(
        self,
        store,
        trial_id: int,
        sensors: list[str],
        spill_dir: Path | None = None,
        on_change: Callable[[], None] | None = None,
    ):
        self.store = store
        self.trial_id = trial_id
        self.sensors = list(sensors)
        self.spill_file = None if spill_dir is None else spill_path(spill_dir, trial_id)
        self.on_change = on_change or (lambda: None)
        self._queue: deque[Chunk] = deque()
        self._seq = 0
        self._task: asyncio.Task | None = None
        self._finish = False
        self.stored = asyncio.Event()  #: every chunk stored and the trial marked stopped
        self.finished = asyncio.Event()  #: ... and the analysis attempted
        self.error: str | None = None  #: the last write's failure, in words; None when fine
        self._write_started: float | None = None  #: monotonic start of the write in progress
        self.since: float | None = None  #: monotonic time the current problem began
        self.retries = 0
        self.analysis_error: str | None = None
        self._host: dict[str, float] = {}

    # -- input --
    def add(
        self,
        time_s: np.ndarray,
        quats: dict[str, np.ndarray],
        gyro: dict[str, np.ndarray] | None = None,
        acc: dict[str, np.ndarray] | None = None,
    ) -> None:
        """Queue one chunk (times strictly after the previous chunk's); ``gyro`` (rad/s) and
        ``acc`` (m/s²) {sensor: (n, 3)} when the device delivers them."""
        if time_s.size == 0:
            return
        chunk = Chunk(self._seq, time_s, {s: quats[s] for s in self.sensors}, gyro=gyro, acc=acc)
        self._seq += 1
        self._queue.append(chunk)
        if self.problem is not None:
            self._spill_pending()
        self._kick()

    def finish(self, **host: float) -> None:
        """No more chunks: once all are stored, stop the trial (with what ``host`` says of
        the recording: ``host_dropped_samples``, ``host_lag_max_s``) and analyse it."""
        self._host = dict(host)
        self._finish = True
        self._kick()

    # -- state --
    @property
    def pending(self) -> int:
        return len(self._queue)

    @property
    def buffered_s(self) -> float:
        """Seconds of recording waiting to be stored."""
        return float(sum(c.duration_s for c in self._queue))

    @property
    def kept_on_disk(self) -> bool:
        return bool(self._queue) and all(c.spilled for c in self._queue)

    @property
    def problem(self) -> str | None:
        """The storage problem in words: the last failure, or a write that hangs."""
        if self.error is not None:
            return self.error
        started = self._write_started
        if started is not None and time.monotonic() - started > STALL_S:
            return "the database is not answering (busy or slow)"
        return None

    def status(self) -> dict | None:
        """None when storage is fine; otherwise what the clinician is told."""
        problem = self.problem
        if problem is None:
            return None
        since = self.since if self.since is not None else self._write_started
        where = "on disk" if self.kept_on_disk else "in memory"
        return {
            "problem": problem,
            "kept": where,
            "buffered_s": round(self.buffered_s, 1),
            "since_s": round(time.monotonic() - (since or time.monotonic()), 1),
            "message": (
                f"storage problem: {problem}. The recording is kept {where}, "
                f"{self.buffered_s:.0f} s buffered; it is stored as soon as the database "
                "can be written again. Do not close the server."
            ),
        }

    async def wait_stored(self, timeout_s: float) -> bool:
        """After :meth:`finish`: wait until every chunk is stored and the trial marked
        stopped; False on timeout (the writer carries on in the background)."""
        try:
            await asyncio.wait_for(self.stored.wait(), timeout_s)
        except TimeoutError:
            return False
        return True

    # -- the loop --
    def _kick(self) -> None:
        if self._task is None or self._task.done():
            task = self._task = asyncio.ensure_future(self._run())
            _ACTIVE[task] = self
            task.add_done_callback(lambda t: _ACTIVE.pop(t, None))

    async def _run(self) -> None:
        pause = RETRY_MIN_S
        while self._queue or (self._finish and not self.finished.is_set()):
            try:
                self._write_started = time.monotonic()
                if self._queue:
                    chunk = self._queue[0]
                    await asyncio.to_thread(
                        self.store.append_trial_chunk, self.trial_id, chunk.seq, chunk
                    )
                    self._write_started = None
                    self._queue.popleft()
                else:
                    await asyncio.to_thread(self.store.stop_trial, self.trial_id, **self._host)
                    self._write_started = None
                    self._recovered()
                    self.stored.set()
                    try:
                        await asyncio.to_thread(self.store.analyse_trial, self.trial_id)
                    except Exception as exc:  # the samples are safe; the analysis is not
                        log.exception("analysis of trial %s failed", self.trial_id)
                        self.analysis_error = getattr(exc, "words", None) or str(exc)
                    self.finished.set()
                    self.on_change()
                    return
            except Exception as exc:
                self._write_started = None
                if self.error is None:
                    log.error("trial %s: storing samples failed: %s", self.trial_id, exc)
                    self.since = time.monotonic()
                    self.error = describe_storage_error(exc)
                    self._spill_pending()
                    self.on_change()
                self.retries += 1
                await asyncio.sleep(pause)
                pause = min(RETRY_MAX_S, 2 * pause)
                continue
            pause = RETRY_MIN_S
            if not self._queue:
                self._recovered()

    def _recovered(self) -> None:
        """A write went through: clear the problem; once nothing is queued, the spill file
        (all of it now in the database) goes."""
        had_error = self.error is not None
        self.error = None
        self.since = None
        if self.spill_file is not None and not self._queue:
            try:
                self.spill_file.unlink(missing_ok=True)
            except OSError:
                pass
        if had_error:
            log.warning(
                "trial %s: storage works again after %d retries", self.trial_id, self.retries
            )
            self.on_change()

    def _spill_pending(self) -> None:
        if self.spill_file is None:
            return
        for chunk in self._queue:
            if chunk.spilled:
                continue
            try:
                append_spill(self.spill_file, self.trial_id, self.sensors, chunk)
                chunk.spilled = True
            except OSError:  # the disk itself is full: memory it is
                return
