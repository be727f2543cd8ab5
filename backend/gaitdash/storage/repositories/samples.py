"""One repository per aggregate. Repositories own every query; they never commit.

Each repository wraps the ``sqlalchemy.orm.Session`` of the current unit of work
(``with unit_of_work(factory) as s: PatientRepo(s).create(...)``). Methods that create rows
flush so that the new id is known; nothing is committed until the unit of work ends.

Conventions:

- ``get(id)`` returns the row or ``None``; ``require(id)`` returns it or raises ``NotFound``.
- Uniqueness (usernames, patient identifiers) surfaces as ``DuplicateUsername`` /
  ``DuplicateIdentifier`` (both ``Conflict``), never as a bare ``IntegrityError``: the insert
  or update runs inside a SAVEPOINT, so the rest of the unit of work stays usable after one.
- Bad values (unknown choice, empty name, naive datetime) raise ``InvalidValue``; malformed
  sample chunks ``InvalidSamples``; changes the row's state does not allow ``InvalidState``.
- Timestamps given to a repository must be timezone-aware; they are stored in UTC.
- JSON values may contain numpy arrays and scalars; non-finite floats are stored as null.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from datetime import datetime
from typing import Any, Literal, TypeVar, overload

import numpy as np
from sqlalchemy import and_, func, or_, select, update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session as OrmSession

from .. import limits
from ..arrays import from_blob, to_blob
from ..errors import (
    DuplicateIdentifier,
    DuplicateUsername,
    InvalidSamples,
    InvalidState,
    InvalidValue,
    NotFound,
    StorageError,
)
from ..models import (
    AFFECTED_SIDES,
    CALIBRATION_DECISIONS,
    CALIBRATION_VERDICTS,
    USER_ROLES,
    Analysis,
    AnalysisCycle,
    AuditLog,
    Base,
    Calibration,
    ClinicSession,
    Patient,
    SampleChunk,
    Trial,
    User,
)
from ..types import jsonable, utcnow

M = TypeVar("M", bound=Base)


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


# --------------------------------------------------------------------------- helpers


def _aware(value: datetime | None, what: str) -> datetime | None:
    if value is None:
        return None
    if not isinstance(value, datetime) or value.tzinfo is None or value.utcoffset() is None:
        raise InvalidValue(f"{what} must be a timezone-aware datetime, got {value!r}")
    return value


@overload
def _choice(
    value: str | None, allowed: Sequence[str], what: str, *, nullable: Literal[False]
) -> str: ...
@overload
def _choice(
    value: str | None, allowed: Sequence[str], what: str, *, nullable: bool
) -> str | None: ...
def _choice(value: str | None, allowed: Sequence[str], what: str, *, nullable: bool) -> str | None:
    if value is None and nullable:
        return None
    if value not in allowed:
        raise InvalidValue(f"{what} must be one of {', '.join(allowed)}; got {value!r}")
    return value


@overload
def _text(value: str | None, what: str, *, max_len: int, required: Literal[True]) -> str: ...
@overload
def _text(value: str | None, what: str, *, max_len: int, required: bool = ...) -> str | None: ...
def _text(value: str | None, what: str, *, max_len: int, required: bool = False) -> str | None:
    """``value`` stripped; empty becomes None (or an error when required)."""
    if value is None:
        if required:
            raise InvalidValue(f"{what} is required")
        return None
    if not isinstance(value, str):
        raise InvalidValue(f"{what} must be text, got {type(value).__name__}")
    value = value.strip()
    if not value:
        if required:
            raise InvalidValue(f"{what} is required")
        return None
    if len(value) > max_len:
        raise InvalidValue(f"{what} is longer than {max_len} characters")
    return value


def _positive(value: float | None, what: str) -> float | None:
    if value is None:
        return None
    v = float(value)
    if not np.isfinite(v) or v <= 0:
        raise InvalidValue(f"{what} must be a positive number, got {value!r}")
    return v


def _placement(value: Mapping[str, Any] | None) -> dict[str, str]:
    """A sensor placement ({sensor: where}), within the limits of :mod:`.limits`."""
    out = dict(value or {})
    if len(out) > limits.PLACEMENT_ENTRIES:
        raise InvalidValue(f"sensor_placement has more than {limits.PLACEMENT_ENTRIES} entries")
    for k, v in out.items():
        if not isinstance(k, str) or not isinstance(v, str):
            raise InvalidValue("sensor_placement maps sensor names to text")
        if len(k) > limits.PLACEMENT_KEY or len(v) > limits.PLACEMENT_VALUE:
            raise InvalidValue(
                f"sensor_placement: names up to {limits.PLACEMENT_KEY} characters, "
                f"places up to {limits.PLACEMENT_VALUE}"
            )
    return out


def _id_list(value: Any, what: str) -> list[int] | None:
    """A list of distinct positive ids (order kept), or None."""
    if value is None:
        return None
    if not isinstance(value, (list, tuple)) or not all(
        isinstance(x, int) and not isinstance(x, bool) and 0 < x <= limits.MAX_ID for x in value
    ):
        raise InvalidValue(f"{what} must be a list of ids, got {value!r}")
    return list(dict.fromkeys(int(x) for x in value))


def _json(value: Any, what: str) -> Any:
    try:
        return jsonable(value)
    except TypeError as exc:
        raise InvalidValue(f"{what}: {exc}") from exc


class _Repo:
    def __init__(self, session: OrmSession):
        self.session = session

    def _require(self, model: type[M], entity: str, id_: int) -> M:
        row = self.session.get(model, id_)
        if row is None:
            raise NotFound(entity, id_)
        return row

    def _unique_write(
        self,
        change: Callable[[], None],
        duplicate: Callable[[], bool],
        error: Exception,
    ) -> None:
        """Apply ``change`` and flush inside a SAVEPOINT; a uniqueness failure becomes ``error``.

        The SAVEPOINT is opened before the change (``begin_nested`` flushes what is already
        pending first), so a failed insert or update is undone alone and the caller's unit of
        work carries on. Other integrity errors propagate unchanged.
        """
        try:
            with self.session.begin_nested():
                change()
        except IntegrityError:
            if duplicate():
                raise error from None
            raise


# --------------------------------------------------------------------------- users


class UserRepo(_Repo):
    """Clinic users. Usernames are stored stripped and lower-case (lookups normalise too)."""

    @staticmethod
    def normalise_username(username: str) -> str:
        name = _text(username, "username", max_len=limits.USERNAME, required=True)
        assert name is not None
        return name.lower()

    def create(
        self,
        username: str,
        password_hash: str,
        *,
        role: str = "clinician",
        active: bool = True,
        created_at: datetime | None = None,
    ) -> User:
        name = self.normalise_username(username)
        user = User(
            username=name,
            password_hash=_text(password_hash, "password_hash", max_len=255, required=True),
            role=_choice(role, USER_ROLES, "role", nullable=False),
            active=bool(active),
            created_at=_aware(created_at, "created_at") or utcnow(),
        )
        self._unique_write(
            lambda: self.session.add(user),
            lambda: self.get_by_username(name) is not None,
            DuplicateUsername(f"username {name!r} is taken"),
        )
        return user

    def get(self, user_id: int) -> User | None:
        return self.session.get(User, user_id)

    def require(self, user_id: int) -> User:
        return self._require(User, "user", user_id)

    def get_by_username(self, username: str) -> User | None:
        try:
            name = self.normalise_username(username)
        except InvalidValue:
            return None
        return self.session.scalars(select(User).where(User.username == name)).one_or_none()

    def list(self, *, include_inactive: bool = True) -> list[User]:
        stmt = select(User).order_by(User.username)
        if not include_inactive:
            stmt = stmt.where(User.active.is_(True))
        return list(self.session.scalars(stmt))

    def count(self, *, role: str | None = None, active: bool | None = None) -> int:
        stmt = select(func.count()).select_from(User)
        if role is not None:
            stmt = stmt.where(User.role == role)
        if active is not None:
            stmt = stmt.where(User.active.is_(active))
        return int(self.session.scalar(stmt) or 0)

    def set_role(self, user_id: int, role: str) -> User:
        user = self.require(user_id)
        user.role = _choice(role, USER_ROLES, "role", nullable=False)
        self.session.flush()
        return user

    def set_active(self, user_id: int, active: bool) -> User:
        user = self.require(user_id)
        user.active = bool(active)
        self.session.flush()
        return user

    def set_password_hash(self, user_id: int, password_hash: str) -> User:
        """A new password; tokens issued with the old one stop working."""
        user = self.require(user_id)
        user.password_hash = _text(password_hash, "password_hash", max_len=255, required=True)
        user.token_version = (user.token_version or 0) + 1
        self.session.flush()
        return user

    def revoke_tokens(self, user_id: int) -> User:
        """Refuse every token issued to the user so far (logout)."""
        user = self.require(user_id)
        user.token_version = (user.token_version or 0) + 1
        self.session.flush()
        return user

    def record_login(self, user_id: int, at: datetime | None = None) -> User:
        user = self.require(user_id)
        user.last_login_at = _aware(at, "at") or utcnow()
        self.session.flush()
        return user


# --------------------------------------------------------------------------- patients

_PATIENT_FIELDS = frozenset(
    {
        "name",
        "identifier",
        "birth_date",
        "sex",
        "height_cm",
        "mass_kg",
        "affected_side",
        "diagnosis",
        "notes",
    }
)


class PatientRepo(_Repo):
    """Patients. Archived, never deleted; the identifier (MRN) is unique when present."""

    def _clean(self, fields: Mapping[str, Any]) -> dict[str, Any]:
        unknown = set(fields) - _PATIENT_FIELDS
        if unknown:
            raise TypeError(f"unknown patient field(s): {', '.join(sorted(unknown))}")
        out: dict[str, Any] = {}
        for key, value in fields.items():
            if key == "name":
                value = _text(value, "name", max_len=limits.PATIENT_NAME, required=True)
            elif key == "identifier":
                value = _text(value, "identifier", max_len=limits.IDENTIFIER)
            elif key == "sex":
                value = _text(value, "sex", max_len=limits.SEX)
            elif key in ("height_cm", "mass_kg"):
                value = _positive(value, key)
            elif key == "affected_side":
                value = _choice(value, AFFECTED_SIDES, "affected_side", nullable=True)
            elif key == "diagnosis":
                value = _text(value, key, max_len=limits.DIAGNOSIS)
            elif key == "notes":
                value = _text(value, key, max_len=limits.NOTES)
            out[key] = value
        return out

    def _identifier_taken(self, identifier: str | None, except_id: int | None) -> bool:
        if identifier is None:
            return False
        stmt = select(Patient.id).where(Patient.identifier == identifier)
        if except_id is not None:
            stmt = stmt.where(Patient.id != except_id)
        return self.session.scalar(stmt.limit(1)) is not None

    def create(self, name: str, **fields: Any) -> Patient:
        """A new patient. Fields: identifier, birth_date, sex, height_cm, mass_kg,
        affected_side ('left'|'right'|'both'|'none'), diagnosis, notes."""
        values = self._clean({"name": name, **fields})
        patient = Patient(**values)
        ident = values.get("identifier")
        self._unique_write(
            lambda: self.session.add(patient),
            lambda: self._identifier_taken(ident, None),
            DuplicateIdentifier(f"identifier {ident!r} belongs to another patient"),
        )
        return patient

    def get(self, patient_id: int) -> Patient | None:
        return self.session.get(Patient, patient_id)

    def require(self, patient_id: int) -> Patient:
        return self._require(Patient, "patient", patient_id)

    def get_by_identifier(self, identifier: str) -> Patient | None:
        ident = _text(identifier, "identifier", max_len=64)
        if ident is None:
            return None
        return self.session.scalars(
            select(Patient).where(Patient.identifier == ident)
        ).one_or_none()

    def _filtered(self, stmt, q: str | None, include_archived: bool, archived_only: bool):
        if archived_only:
            stmt = stmt.where(Patient.archived_at.is_not(None))
        elif not include_archived:
            stmt = stmt.where(Patient.archived_at.is_(None))
        for term in (q or "").split():
            # every word must appear in the name (case-folded) or the identifier (any case)
            stmt = stmt.where(
                or_(
                    Patient.name_folded.contains(term.casefold(), autoescape=True),
                    Patient.identifier.icontains(term, autoescape=True),
                )
            )
        return stmt

    def list(
        self,
        q: str | None = None,
        *,
        include_archived: bool = False,
        archived_only: bool = False,
        limit: int | None = None,
        offset: int = 0,
    ) -> list[Patient]:
        """Patients ordered by name. ``q``: words that must each appear in the name or the
        identifier, case-insensitively (``%`` and ``_`` are literal). Archived patients are
        left out unless ``include_archived`` (or ``archived_only``)."""
        stmt = self._filtered(select(Patient), q, include_archived, archived_only)
        stmt = stmt.order_by(Patient.name_folded, Patient.id).offset(offset)
        if limit is not None:
            stmt = stmt.limit(limit)
        return list(self.session.scalars(stmt))

    search = list

    def count(
        self, q: str | None = None, *, include_archived: bool = False, archived_only: bool = False
    ) -> int:
        stmt = self._filtered(
            select(func.count()).select_from(Patient), q, include_archived, archived_only
        )
        return int(self.session.scalar(stmt) or 0)

    def update(self, patient_id: int, **changes: Any) -> Patient:
        """Change the given fields (same names as ``create``; None clears an optional one)."""
        patient = self.require(patient_id)
        values = self._clean(changes)
        if not values:
            return patient

        def apply() -> None:
            for key, value in values.items():
                setattr(patient, key, value)

        ident = values.get("identifier")
        self._unique_write(
            apply,
            lambda: self._identifier_taken(ident, patient_id),
            DuplicateIdentifier(f"identifier {ident!r} belongs to another patient"),
        )
        return patient

    def archive(self, patient_id: int, at: datetime | None = None) -> Patient:
        """Hide the patient from lists; their sessions and data stay. Idempotent."""
        patient = self.require(patient_id)
        if patient.archived_at is None:
            patient.archived_at = _aware(at, "at") or utcnow()
            self.session.flush()
        return patient

    def unarchive(self, patient_id: int) -> Patient:
        patient = self.require(patient_id)
        if patient.archived_at is not None:
            patient.archived_at = None
            self.session.flush()
        return patient


# --------------------------------------------------------------------------- sessions

_SESSION_FIELDS = frozenset(
    {"state", "ended_at", "notes", "device_options", "sensor_placement", "report_trials"}
)


class SessionRepo(_Repo):
    """Clinic sessions (visits)."""

    def create(
        self,
        patient_id: int,
        clinician_id: int,
        device_driver: str,
        *,
        device_options: Mapping[str, Any] | None = None,
        sensor_placement: Mapping[str, Any] | None = None,
        notes: str | None = None,
        state: str = "open",
        started_at: datetime | None = None,
    ) -> ClinicSession:
        self._require(Patient, "patient", patient_id)
        self._require(User, "user", clinician_id)
        row = ClinicSession(
            patient_id=patient_id,
            clinician_id=clinician_id,
            device_driver=_text(device_driver, "device_driver", max_len=64, required=True),
            device_options=_json(dict(device_options or {}), "device_options"),
            sensor_placement=_placement(sensor_placement),
            notes=_text(notes, "notes", max_len=limits.NOTES),
            state=_text(state, "state", max_len=32, required=True),
            started_at=_aware(started_at, "started_at") or utcnow(),
        )
        self.session.add(row)
        self.session.flush()
        return row

    def get(self, session_id: int) -> ClinicSession | None:
        return self.session.get(ClinicSession, session_id)

    def require(self, session_id: int) -> ClinicSession:
        return self._require(ClinicSession, "session", session_id)

    def list_for_patient(
        self, patient_id: int, *, limit: int | None = None, offset: int = 0
    ) -> list[ClinicSession]:
        """The patient's sessions, newest first."""
        stmt = (
            select(ClinicSession)
            .where(ClinicSession.patient_id == patient_id)
            .order_by(ClinicSession.started_at.desc(), ClinicSession.id.desc())
            .offset(offset)
        )
        if limit is not None:
            stmt = stmt.limit(limit)
        return list(self.session.scalars(stmt))

    def update(self, session_id: int, **changes: Any) -> ClinicSession:
        """Change state, ended_at, notes, device_options, sensor_placement or report_trials
        (a list of trial ids, or None for the default selection; the caller checks that they
        are the session's)."""
        unknown = set(changes) - _SESSION_FIELDS
        if unknown:
            raise TypeError(f"unknown session field(s): {', '.join(sorted(unknown))}")
        row = self.require(session_id)
        for key, value in changes.items():
            if key == "state":
                value = _text(value, "state", max_len=32, required=True)
            elif key == "ended_at":
                value = _aware(value, "ended_at")
            elif key == "notes":
                value = _text(value, "notes", max_len=limits.NOTES)
            elif key == "sensor_placement":
                value = _placement(value)
            elif key == "report_trials":
                value = _id_list(value, "report_trials")
            else:
                value = _json(dict(value or {}), key)
            setattr(row, key, value)
        self.session.flush()
        return row


# --------------------------------------------------------------------------- sample chunks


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


# --------------------------------------------------------------------------- calibrations


class CalibrationRepo(_Repo):
    """Calibrations and their raw samples (same chunk API as trials)."""

    def __init__(self, session: OrmSession):
        super().__init__(session)
        self._chunks = _ChunkStore(session, "calibration_id")

    def create(
        self,
        session_id: int,
        *,
        window_start_s: float,
        window_end_s: float,
        offsets: Mapping[str, Any],
        spread_deg: Mapping[str, Any],
        verdict: str,
        reason: str | None = None,
        pelvis_tilt_deg: float | None = None,
        created_at: datetime | None = None,
    ) -> Calibration:
        """``offsets``: sensor -> scalar-first quaternion [w, x, y, z] (empty when rejected);
        ``spread_deg``: sensor -> degrees; ``verdict``: 'accepted' or 'rejected'."""
        self._require(ClinicSession, "session", session_id)
        start, end = float(window_start_s), float(window_end_s)
        if not (np.isfinite(start) and np.isfinite(end) and end > start):
            raise InvalidValue(f"calibration window [{start}, {end}] s is not a valid interval")
        offs = _json(dict(offsets), "offsets")
        for sensor, quat in offs.items():
            if not (
                isinstance(quat, list)
                and len(quat) == 4
                and all(isinstance(x, (int, float)) for x in quat)
            ):
                raise InvalidValue(
                    f"offset of {sensor} must be 4 numbers [w, x, y, z], got {quat!r}"
                )
        row = Calibration(
            session_id=session_id,
            window_start_s=start,
            window_end_s=end,
            offsets=offs,
            spread_deg=_json(dict(spread_deg), "spread_deg"),
            pelvis_tilt_deg=None if pelvis_tilt_deg is None else float(pelvis_tilt_deg),
            verdict=_choice(verdict, CALIBRATION_VERDICTS, "verdict", nullable=False),
            reason=_text(reason, "reason", max_len=limits.REASON),
            created_at=_aware(created_at, "created_at") or utcnow(),
        )
        self.session.add(row)
        self.session.flush()
        return row

    def decide(
        self,
        calibration_id: int,
        decision: str,
        *,
        reason: str | None,
        user_id: int | None,
        username: str | None,
        at: datetime | None = None,
    ) -> Calibration:
        """Record the clinician's decision ('accepted' or 'rejected'), once. The core's
        rejection is final: accepting a calibration it rejected raises ``InvalidState``."""
        row = self.require(calibration_id)
        decision = _choice(decision, CALIBRATION_DECISIONS, "decision", nullable=False)
        if row.decision is not None:
            raise InvalidState(
                f"this calibration was already {row.decision}"
                + (f" by {row.decided_by}" if row.decided_by else "")
            )
        if decision == "accepted" and row.verdict != "accepted":
            raise InvalidState(
                "the check refused this calibration"
                + (f" ({row.reason})" if row.reason else "")
                + ": it cannot be accepted; calibrate again"
            )
        row.decision = decision
        row.decision_reason = _text(reason, "reason", max_len=2000)
        row.decided_by_id = user_id
        row.decided_by = username
        row.decided_at = _aware(at, "decided_at") or utcnow()
        self.session.flush()
        return row

    def get(self, calibration_id: int) -> Calibration | None:
        return self.session.get(Calibration, calibration_id)

    def require(self, calibration_id: int) -> Calibration:
        return self._require(Calibration, "calibration", calibration_id)

    def list_for_session(self, session_id: int) -> list[Calibration]:
        """The session's calibrations, oldest first."""
        return list(
            self.session.scalars(
                select(Calibration)
                .where(Calibration.session_id == session_id)
                .order_by(Calibration.created_at, Calibration.id)
            )
        )

    def latest_for_session(
        self, session_id: int, *, accepted_only: bool = True
    ) -> Calibration | None:
        stmt = select(Calibration).where(Calibration.session_id == session_id)
        if accepted_only:
            stmt = stmt.where(Calibration.verdict == "accepted")
        return self.session.scalars(
            stmt.order_by(Calibration.created_at.desc(), Calibration.id.desc()).limit(1)
        ).first()

    def append_chunk(
        self,
        calibration_id: int,
        seq: int,
        time_s: Any,
        quats: Mapping[str, Any],
        gyro: Mapping[str, Any] | None = None,
        acc: Mapping[str, Any] | None = None,
    ) -> SampleChunk:
        """Store samples of the calibration window; the first chunk fixes the sensor set.
        ``gyro`` / ``acc``: optional raw signals as for :meth:`TrialRepo.append_chunk`."""
        self.require(calibration_id)
        return self._chunks.append(calibration_id, seq, time_s, quats, None, gyro, acc)

    def load_samples(self, calibration_id: int) -> Samples:
        self.require(calibration_id)
        return self._chunks.load(calibration_id, None)

    def iter_chunks(
        self, calibration_id: int
    ) -> Iterator[tuple[int, np.ndarray, dict[str, np.ndarray]]]:
        return self._chunks.iter(calibration_id)

    def chunk_count(self, calibration_id: int) -> int:
        return self._chunks.count(calibration_id)


# --------------------------------------------------------------------------- trials


class TrialRepo(_Repo):
    """Walking trials and their samples."""

    def __init__(self, session: OrmSession):
        super().__init__(session)
        self._chunks = _ChunkStore(session, "trial_id")

    def create(
        self,
        session_id: int,
        *,
        sensors: Iterable[str],
        sample_rate_hz: float,
        calibration_id: int | None = None,
        notes: str | None = None,
        started_at: datetime | None = None,
    ) -> Trial:
        """A trial in state 'recording'. ``sensors`` fixes the set (and stored order) of every
        chunk; ``calibration_id`` (same session) is the calibration it is recorded under."""
        self._require(ClinicSession, "session", session_id)
        names = list(sensors)
        if (
            not names
            or len(set(names)) != len(names)
            or not all(isinstance(s, str) and s for s in names)
        ):
            raise InvalidValue(f"sensors must be distinct non-empty names, got {names!r}")
        if calibration_id is not None:
            cal = self._require(Calibration, "calibration", calibration_id)
            if cal.session_id != session_id:
                raise InvalidValue(f"calibration {calibration_id} belongs to another session")
        row = Trial(
            session_id=session_id,
            calibration_id=calibration_id,
            sensors=names,
            sample_rate_hz=_positive(sample_rate_hz, "sample_rate_hz"),
            state="recording",
            n_samples=0,
            notes=_text(notes, "notes", max_len=limits.NOTES),
            started_at=_aware(started_at, "started_at") or utcnow(),
        )
        self.session.add(row)
        self.session.flush()
        return row

    def get(self, trial_id: int) -> Trial | None:
        return self.session.get(Trial, trial_id)

    def require(self, trial_id: int) -> Trial:
        return self._require(Trial, "trial", trial_id)

    def list_for_session(self, session_id: int) -> list[Trial]:
        """The session's trials, oldest first."""
        return list(
            self.session.scalars(
                select(Trial)
                .where(Trial.session_id == session_id)
                .order_by(Trial.started_at, Trial.id)
            )
        )

    def list_recording(self) -> list[Trial]:
        return list(
            self.session.scalars(select(Trial).where(Trial.state == "recording").order_by(Trial.id))
        )

    def stop(self, trial_id: int, at: datetime | None = None) -> Trial:
        trial = self.require(trial_id)
        if trial.state != "recording":
            raise InvalidState(f"trial {trial_id} is {trial.state}, not recording")
        trial.state = "stopped"
        trial.stopped_at = _aware(at, "at") or utcnow()
        self.session.flush()
        return trial

    def set_notes(self, trial_id: int, notes: str | None) -> Trial:
        trial = self.require(trial_id)
        trial.notes = _text(notes, "notes", max_len=limits.NOTES)
        self.session.flush()
        return trial

    def update(self, trial_id: int, **changes: Any) -> Trial:
        """Change ``label``, ``notes``, ``excluded_from_reports`` (bool) or
        ``excluded_reason`` (None clears a text). Taking a walk back into reports clears its
        reason."""
        unknown = set(changes) - {"label", "notes", "excluded_from_reports", "excluded_reason"}
        if unknown:
            raise TypeError(f"unknown trial field(s): {', '.join(sorted(unknown))}")
        trial = self.require(trial_id)
        for key, value in changes.items():
            if key == "label":
                value = _text(value, "label", max_len=limits.TRIAL_LABEL)
            elif key == "notes":
                value = _text(value, "notes", max_len=limits.NOTES)
            elif key == "excluded_reason":
                value = _text(value, "the reason", max_len=limits.REASON)
            elif not isinstance(value, bool):
                raise InvalidValue(f"excluded_from_reports must be true or false, got {value!r}")
            setattr(trial, key, value)
        if not trial.excluded_from_reports:
            trial.excluded_reason = None
        self.session.flush()
        return trial

    def last_chunk_seq(self, trial_id: int) -> int | None:
        """The sequence number of the trial's newest stored chunk; None before the first."""
        last = self._chunks.last(trial_id)
        return None if last is None else last[0]

    def append_chunk(
        self,
        trial_id: int,
        seq: int,
        time_s: Any,
        quats: Mapping[str, Any],
        gyro: Mapping[str, Any] | None = None,
        acc: Mapping[str, Any] | None = None,
    ) -> SampleChunk:
        """Store one chunk of a recording trial: ``time_s`` (n,) seconds, strictly increasing
        and after the previous chunk; ``quats`` {sensor: (n, 4) scalar-first quaternions} with
        exactly the trial's sensors; ``seq`` greater than the previous chunk's. Values are
        stored as float64, as received (no normalisation). ``gyro`` (rad/s) / ``acc`` (m/s²):
        optional {sensor: (n, 3)} raw signals in the sensor frame, stored as float32 (NaN
        where a sensor has none). Adds n to ``trial.n_samples``."""
        trial = self.require(trial_id)
        if trial.state != "recording":
            raise InvalidState(f"trial {trial_id} is {trial.state}; samples can no longer be added")
        chunk = self._chunks.append(trial_id, seq, time_s, quats, list(trial.sensors), gyro, acc)
        self.session.execute(
            update(Trial)
            .where(Trial.id == trial_id)
            .values(n_samples=Trial.n_samples + chunk.n)
            .execution_options(synchronize_session=False)
        )
        self.session.expire(trial, ["n_samples"])
        return chunk

    def load_samples(self, trial_id: int) -> Samples:
        """All samples of the trial, chunks concatenated in seq order: ``(time_s (N,),
        {sensor: (N, 4)})`` with ``.gyro`` / ``.acc`` (:class:`Samples`); empty arrays for a
        trial without samples."""
        trial = self.require(trial_id)
        return self._chunks.load(trial_id, list(trial.sensors))

    def iter_chunks(self, trial_id: int) -> Iterator[tuple[int, np.ndarray, dict[str, np.ndarray]]]:
        """``(seq, time_s, {sensor: (n, 4)})`` per chunk in seq order, for streaming exports."""
        return self._chunks.iter(trial_id)

    def chunk_count(self, trial_id: int) -> int:
        return self._chunks.count(trial_id)

    def mark_interrupted_on_startup(self) -> list[int]:
        """Trials still 'recording' (the server stopped while recording) become 'interrupted';
        their committed samples stay. Call once at start-up, before any recording begins.
        Returns the ids of the trials changed. ``stopped_at`` stays empty: when the recording
        really ended is unknown (its last chunk's ``t_end_s`` is the best evidence)."""
        ids = list(self.session.scalars(select(Trial.id).where(Trial.state == "recording")))
        if ids:
            self.session.execute(
                update(Trial)
                .where(and_(Trial.id.in_(ids), Trial.state == "recording"))
                .values(state="interrupted")
            )
        return ids


# --------------------------------------------------------------------------- analyses


class AnalysisRepo(_Repo):
    """Stored analyses of trials (recomputable from the samples)."""

    def create(
        self,
        trial_id: int,
        *,
        settings: Mapping[str, Any],
        summary: Mapping[str, Any],
        curves: Mapping[str, Any],
        software_version: str,
        created_at: datetime | None = None,
    ) -> Analysis:
        self._require(Trial, "trial", trial_id)
        row = Analysis(
            trial_id=trial_id,
            settings=_json(dict(settings), "settings"),
            summary=_json(dict(summary), "summary"),
            curves=_json(dict(curves), "curves"),
            software_version=_text(software_version, "software_version", max_len=32, required=True),
            created_at=_aware(created_at, "created_at") or utcnow(),
        )
        self.session.add(row)
        self.session.flush()
        return row

    def get(self, analysis_id: int) -> Analysis | None:
        return self.session.get(Analysis, analysis_id)

    def require(self, analysis_id: int) -> Analysis:
        return self._require(Analysis, "analysis", analysis_id)

    def latest_for_trial(self, trial_id: int) -> Analysis | None:
        return self.session.scalars(
            select(Analysis)
            .where(Analysis.trial_id == trial_id)
            .order_by(Analysis.created_at.desc(), Analysis.id.desc())
            .limit(1)
        ).first()

    def add_cycles(self, analysis_id: int, cycles: Iterable[Mapping[str, Any]]) -> int:
        """Store an analysis's candidate cycles: each ``{side, cycle_index, start_s, end_s,
        accepted, reason, angles: [names], curves: (len(angles), 101) array, parameters:
        {id: value}}``. Returns how many were stored."""
        self.require(analysis_id)
        rows = []
        for c in cycles:
            curves = np.asarray(c["curves"], dtype=np.float64)
            angles = [str(a) for a in c["angles"]]
            if curves.ndim != 2 or curves.shape[0] != len(angles):
                raise InvalidValue(
                    f"cycle curves must be (len(angles), n_points), got {curves.shape} for "
                    f"{len(angles)} angles"
                )
            rows.append(
                AnalysisCycle(
                    analysis_id=analysis_id,
                    side=_choice(c["side"], ("right", "left"), "side", nullable=False),
                    cycle_index=int(c["cycle_index"]),
                    start_s=float(c["start_s"]),
                    end_s=float(c["end_s"]),
                    accepted=bool(c["accepted"]),
                    reason=_text(c.get("reason"), "reason", max_len=limits.REASON),
                    angles=angles,
                    curves=to_blob(curves),
                    parameters=_json(dict(c.get("parameters") or {}), "parameters"),
                )
            )
        self.session.add_all(rows)
        self.session.flush()
        return len(rows)

    def has_cycles(self, analysis_id: int) -> bool:
        return (
            self.session.scalar(
                select(AnalysisCycle.id).where(AnalysisCycle.analysis_id == analysis_id).limit(1)
            )
            is not None
        )

    def cycles(self, analysis_id: int) -> list[dict[str, Any]]:
        """The analysis's stored cycles, by side then index, as :meth:`add_cycles` takes
        them (``curves`` a numpy array)."""
        rows = self.session.scalars(
            select(AnalysisCycle)
            .where(AnalysisCycle.analysis_id == analysis_id)
            .order_by(AnalysisCycle.side, AnalysisCycle.cycle_index)
        )
        return [
            {
                "side": r.side,
                "cycle_index": r.cycle_index,
                "start_s": r.start_s,
                "end_s": r.end_s,
                "accepted": r.accepted,
                "reason": r.reason or "",
                "angles": list(r.angles),
                "curves": from_blob(r.curves),
                "parameters": dict(r.parameters or {}),
            }
            for r in rows
        ]

    def list_for_trial(self, trial_id: int) -> list[Analysis]:
        """The trial's analyses, newest first."""
        return list(
            self.session.scalars(
                select(Analysis)
                .where(Analysis.trial_id == trial_id)
                .order_by(Analysis.created_at.desc(), Analysis.id.desc())
            )
        )


# --------------------------------------------------------------------------- audit log


class AuditRepo(_Repo):
    """The append-only audit log: ``append`` and ``list``, nothing else."""

    def append(
        self,
        action: str,
        *,
        user_id: int | None = None,
        username: str | None = None,
        entity: str | None = None,
        entity_id: int | str | None = None,
        detail: Mapping[str, Any] | None = None,
        client_addr: str | None = None,
        at: datetime | None = None,
    ) -> AuditLog:
        """Record ``action`` ('patient.read', 'patient.update', 'trial.export', ...).
        ``username`` is copied from the user when only ``user_id`` is given."""
        if user_id is not None and username is None:
            user = self.session.get(User, user_id)
            username = user.username if user is not None else None
        row = AuditLog(
            at=_aware(at, "at") or utcnow(),
            user_id=user_id,
            username=_text(username, "username", max_len=64),
            action=_text(action, "action", max_len=64, required=True),
            entity=_text(entity, "entity", max_len=32),
            entity_id=None if entity_id is None else _text(str(entity_id), "entity_id", max_len=64),
            detail=_json(dict(detail or {}), "detail"),
            client_addr=_text(client_addr, "client_addr", max_len=64),
        )
        self.session.add(row)
        self.session.flush()
        return row

    def list(
        self,
        *,
        entity: str | None = None,
        entity_id: int | str | None = None,
        user_id: int | None = None,
        action: str | None = None,
        since: datetime | None = None,
        until: datetime | None = None,
        limit: int | None = 100,
        offset: int = 0,
        newest_first: bool = True,
    ) -> list[AuditLog]:
        """Entries matching every filter given, ordered by time (then insertion order),
        newest first unless ``newest_first=False``. ``action`` ending in '.*' matches a prefix
        ('patient.*'). ``since`` is inclusive, ``until`` exclusive."""
        stmt = select(AuditLog)
        if entity is not None:
            stmt = stmt.where(AuditLog.entity == entity)
        if entity_id is not None:
            stmt = stmt.where(AuditLog.entity_id == str(entity_id))
        if user_id is not None:
            stmt = stmt.where(AuditLog.user_id == user_id)
        if action is not None:
            if action.endswith(".*"):
                stmt = stmt.where(AuditLog.action.startswith(action[:-1], autoescape=True))
            else:
                stmt = stmt.where(AuditLog.action == action)
        if since is not None:
            stmt = stmt.where(AuditLog.at >= _aware(since, "since"))
        if until is not None:
            stmt = stmt.where(AuditLog.at < _aware(until, "until"))
        if newest_first:
            stmt = stmt.order_by(AuditLog.at.desc(), AuditLog.id.desc())
        else:
            stmt = stmt.order_by(AuditLog.at, AuditLog.id)
        stmt = stmt.offset(offset)
        if limit is not None:
            stmt = stmt.limit(limit)
        return list(self.session.scalars(stmt))
