"""Stored samples: :class:`Samples` and the sample-chunk store shared by trials and
calibrations (validation of chunks, raw-signal BLOBs)."""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import numpy as np
from sqlalchemy import func, select
from sqlalchemy.orm import Session as OrmSession

from ..arrays import from_blob, to_blob
from ..errors import InvalidSamples, StorageError
from ..models import SampleChunk


class Samples(tuple[np.ndarray, dict[str, np.ndarray]]):
    """A stretch of stored samples: unpacks as ``(time_s (n,), {sensor: (n, 4) quaternions})``
    and carries the optional raw signals as ``gyro`` (rad/s) and ``acc`` (m/s²), {sensor:
    (n, 3)} in the sensor frame, for the sensors that have any (NaN rows where a sample had
    none; empty for samples stored without them)."""

    gyro: dict[str, np.ndarray]
    acc: dict[str, np.ndarray]

    def __new__(cls, time_s, quats, gyro=None, acc=None):
        self = super().__new__(cls, (time_s, quats))
        self.gyro = dict(gyro or {})
        self.acc = dict(acc or {})
        return self

    @property
    def time_s(self) -> np.ndarray:
        return self[0]

    @property
    def quats(self) -> dict[str, np.ndarray]:
        return self[1]


#: the raw signals a chunk may carry, with their unit (for messages)
RAW_SIGNALS = {"gyro": "rad/s", "acc": "m/s²"}


def _check_chunk(seq: int, time_s: Any, quats: Mapping[str, Any]) -> tuple[np.ndarray, dict]:
    if isinstance(seq, bool) or not isinstance(seq, (int, np.integer)) or seq < 0:
        raise InvalidSamples(f"seq must be a non-negative integer, got {seq!r}")
    t = np.asarray(time_s, dtype=np.float64)
    if t.ndim != 1 or t.size == 0:
        raise InvalidSamples(f"time_s must be a non-empty 1-D array, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise InvalidSamples(f"time_s of chunk {seq} has non-finite values")
    if t.size > 1 and not np.all(np.diff(t) > 0):
        raise InvalidSamples(f"time_s of chunk {seq} is not strictly increasing")
    if not quats:
        raise InvalidSamples(f"chunk {seq} has no sensors")
    q = {}
    for sensor, arr in quats.items():
        if not isinstance(sensor, str) or not sensor:
            raise InvalidSamples(f"sensor names must be non-empty text, got {sensor!r}")
        a = np.asarray(arr, dtype=np.float64)
        if a.shape != (t.size, 4):
            raise InvalidSamples(
                f"quaternions of {sensor} in chunk {seq} have shape {a.shape}, "
                f"expected ({t.size}, 4)"
            )
        q[sensor] = a
    return t, q


def _raw_blob(
    seq: int, kind: str, values: Mapping[str, Any] | None, sensors: Sequence[str], n: int
) -> bytes | None:
    """One raw signal of a chunk as a float32 (n, len(sensors), 3) BLOB, NaN for sensors
    without it; None when no sensor has any."""
    if not values:
        return None
    unknown = sorted(set(values) - set(sensors))
    if unknown:
        raise InvalidSamples(f"{kind} of chunk {seq} names unknown sensors: {', '.join(unknown)}")
    out = np.full((n, len(sensors), 3), np.nan, dtype=np.float32)
    for i, sensor in enumerate(sensors):
        v = values.get(sensor)
        if v is None:
            continue
        a = np.asarray(v, dtype=np.float64)
        if a.shape != (n, 3):
            raise InvalidSamples(
                f"{kind} ({RAW_SIGNALS[kind]}) of {sensor} in chunk {seq} has shape {a.shape}, "
                f"expected ({n}, 3)"
            )
        out[:, i, :] = a
    return None if np.isnan(out).all() else to_blob(out)


class _ChunkStore:
    """Sample chunks of one kind of owner (trials or calibrations)."""

    def __init__(self, session: OrmSession, owner_column: str):
        self.session = session
        self.owner = getattr(SampleChunk, owner_column)
        self.owner_column = owner_column

    def last(self, owner_id: int) -> tuple[int, float, list[str]] | None:
        row = self.session.execute(
            select(SampleChunk.seq, SampleChunk.t_end_s, SampleChunk.sensors)
            .where(self.owner == owner_id)
            .order_by(SampleChunk.seq.desc())
            .limit(1)
        ).first()
        return None if row is None else (row[0], row[1], list(row[2]))

    def append(
        self,
        owner_id: int,
        seq: int,
        time_s: Any,
        quats: Mapping[str, Any],
        sensors: Sequence[str] | None,
        gyro: Mapping[str, Any] | None = None,
        acc: Mapping[str, Any] | None = None,
    ) -> SampleChunk:
        t, q = _check_chunk(seq, time_s, quats)
        last = self.last(owner_id)
        if sensors is None:  # calibrations: the first chunk fixes the sensors and their order
            sensors = last[2] if last is not None else list(q)
        if set(q) != set(sensors):
            missing, extra = sorted(set(sensors) - set(q)), sorted(set(q) - set(sensors))
            raise InvalidSamples(
                f"chunk {seq} sensors differ from the recording's"
                + (f"; missing {', '.join(missing)}" if missing else "")
                + (f"; unexpected {', '.join(extra)}" if extra else "")
            )
        if last is not None:
            if seq <= last[0]:
                raise InvalidSamples(f"chunk {seq} comes after chunk {last[0]}: seq must increase")
            if t[0] <= last[1]:
                raise InvalidSamples(
                    f"chunk {seq} starts at {t[0]:.6f} s, not after the previous chunk's end "
                    f"({last[1]:.6f} s)"
                )
        stacked = np.stack([q[s] for s in sensors], axis=1)  # (n, n_sensors, 4)
        raw = {k: _raw_blob(seq, k, v, sensors, t.size) for k, v in (("gyro", gyro), ("acc", acc))}
        chunk = SampleChunk(
            seq=int(seq),
            t_start_s=float(t[0]),
            t_end_s=float(t[-1]),
            n=int(t.size),
            sensors=list(sensors),
            time_s=to_blob(t),
            quats=to_blob(stacked),
            **raw,
            **{self.owner_column: owner_id},
        )
        self.session.add(chunk)
        self.session.flush()
        return chunk

    def iter(self, owner_id: int) -> Iterator[tuple[int, np.ndarray, dict[str, np.ndarray]]]:
        for seq, t, q, _raw in self.iter_raw(owner_id):
            yield seq, t, q

    def iter_raw(
        self, owner_id: int
    ) -> Iterator[tuple[int, np.ndarray, dict[str, np.ndarray], dict[str, np.ndarray | None]]]:
        """``(seq, time_s, quats, {"gyro": (n, sensors, 3) float64 | None, "acc": ...})``."""
        rows = self.session.execute(
            select(
                SampleChunk.seq,
                SampleChunk.n,
                SampleChunk.sensors,
                SampleChunk.time_s,
                SampleChunk.quats,
                SampleChunk.gyro,
                SampleChunk.acc,
            )
            .where(self.owner == owner_id)
            .order_by(SampleChunk.seq)
        )
        for seq, n, sensors, time_blob, quat_blob, gyro_blob, acc_blob in rows:
            t, qs = from_blob(time_blob), from_blob(quat_blob)
            raw = {
                k: None if b is None else from_blob(b).astype(np.float64)
                for k, b in (("gyro", gyro_blob), ("acc", acc_blob))
            }
            shapes_ok = t.shape == (n,) and qs.shape == (n, len(sensors), 4)
            shapes_ok &= all(v is None or v.shape == (n, len(sensors), 3) for v in raw.values())
            if not shapes_ok:
                raise StorageError(
                    f"sample chunk {seq} of {self.owner_column} {owner_id} is damaged: "
                    f"shapes {t.shape} and {qs.shape} for n={n} and {len(sensors)} sensors"
                )
            yield seq, t, {s: qs[:, i, :] for i, s in enumerate(sensors)}, raw

    def load(self, owner_id: int, sensors: Sequence[str] | None) -> Samples:
        times: list[np.ndarray] = []
        parts: dict[str, list[np.ndarray]] = {s: [] for s in sensors or ()}
        raw_parts: dict[str, list[np.ndarray | None]] = {k: [] for k in RAW_SIGNALS}
        for seq, t, q, raw in self.iter_raw(owner_id):
            if not parts:
                parts = {s: [] for s in q}
            if set(q) != set(parts):
                raise StorageError(
                    f"sample chunk {seq} of {self.owner_column} {owner_id} "
                    "has different sensors from the first chunk"
                )
            times.append(t)
            for s, a in q.items():
                parts[s].append(a)
            for k, v in raw.items():  # reordered to the first chunk's sensor order
                order = [list(q).index(s) for s in parts]
                raw_parts[k].append(None if v is None else v[:, order, :])
        if not times:
            return Samples(np.empty(0), {s: np.empty((0, 4)) for s in parts})
        names = list(parts)
        signals: dict[str, dict[str, np.ndarray]] = {}
        for k, chunks in raw_parts.items():
            signals[k] = {}
            if all(c is None for c in chunks):
                continue
            full = np.concatenate(
                [
                    np.full((t.size, len(names), 3), np.nan) if c is None else c
                    for t, c in zip(times, chunks, strict=True)
                ]
            )
            for i, s in enumerate(names):
                if not np.isnan(full[:, i, :]).all():
                    signals[k][s] = full[:, i, :]
        return Samples(
            np.concatenate(times),
            {s: np.concatenate(v, axis=0) for s, v in parts.items()},
            signals["gyro"],
            signals["acc"],
        )

    def count(self, owner_id: int) -> int:
        return int(
            self.session.scalar(
                select(func.count()).select_from(SampleChunk).where(self.owner == owner_id)
            )
            or 0
        )
