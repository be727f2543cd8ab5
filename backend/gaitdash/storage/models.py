"""The clinic database as SQLAlchemy 2 typed models.

These are storage rows, never API schemas: the API layer maps them to its own pydantic models.
Every model is portable to PostgreSQL: timestamps are timezone-aware UTC (``UTCDateTime``),
JSON columns use ``sqlalchemy.JSON``, arrays are ``LargeBinary`` (BLOB / BYTEA), choices are
plain strings held by named CHECK constraints (no native ENUM types to migrate), and no
column relies on SQLite-only SQL. Defaults are Python-side, so autogenerate has nothing
dialect-specific to compare.

Nothing clinical is ever deleted by the application: patients are archived, users are
deactivated, the audit log is append-only (ORM guard here, database triggers in the
migration). Sample chunks and analyses are deleted with their trial (ON DELETE CASCADE)
should a trial ever be removed by hand.
"""

from __future__ import annotations

from datetime import date, datetime
from typing import Any, ClassVar

from sqlalchemy import (
    JSON,
    Boolean,
    CheckConstraint,
    Date,
    Float,
    ForeignKey,
    Index,
    Integer,
    LargeBinary,
    String,
    Text,
    UniqueConstraint,
    event,
    false,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, relationship, validates

from . import limits
from .db import make_metadata
from .errors import StorageError
from .roles import CLINICIAN, USER_ROLES
from .types import UTCDateTime, utcnow

AFFECTED_SIDES = ("left", "right", "both", "none")
CALIBRATION_VERDICTS = ("accepted", "rejected")
#: the clinician's decision on a calibration (None: not decided yet)
CALIBRATION_DECISIONS = ("accepted", "rejected")
TRIAL_STATES = ("recording", "stopped", "interrupted")


def _one_of(column: str, values: tuple[str, ...]) -> str:
    return f"{column} IN ({', '.join(repr(v) for v in values)})"


class Base(DeclarativeBase):
    metadata = make_metadata()
    type_annotation_map: ClassVar[dict[Any, Any]] = {
        datetime: UTCDateTime(),
        dict[str, Any]: JSON,
        list[Any]: JSON,
    }


class User(Base):
    __tablename__ = "users"
    __table_args__ = (CheckConstraint(_one_of("role", USER_ROLES), name="role"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    #: stored lower-case and stripped (``UserRepo`` normalises); unique.
    username: Mapped[str] = mapped_column(String(limits.USERNAME), unique=True)
    password_hash: Mapped[str] = mapped_column(String(limits.PASSWORD_HASH))
    role: Mapped[str] = mapped_column(String(16), default=CLINICIAN)
    active: Mapped[bool] = mapped_column(Boolean, default=True)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    last_login_at: Mapped[datetime | None]
    #: signed into every token; logout (or a new password) moves it on, which refuses every
    #: token issued before
    token_version: Mapped[int] = mapped_column(Integer, default=0, server_default="0")

    def __repr__(self) -> str:
        return f"User(id={self.id!r}, username={self.username!r}, role={self.role!r})"


class Patient(Base):
    __tablename__ = "patients"
    __table_args__ = (
        CheckConstraint(_one_of("affected_side", AFFECTED_SIDES), name="affected_side"),
        CheckConstraint("length(name) > 0", name="name_not_empty"),
        CheckConstraint("height_cm > 0", name="height_positive"),
        CheckConstraint("mass_kg > 0", name="mass_positive"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(limits.PATIENT_NAME))
    #: ``name.casefold()``, kept by the ``name`` validator: SQLite's lower()/LIKE only fold
    #: ASCII, so searching for "ødegaard" needs a folded copy to find "Ødegaard".
    name_folded: Mapped[str] = mapped_column(String(limits.PATIENT_NAME), index=True)
    #: medical record number; unique when present (several patients may have none).
    identifier: Mapped[str | None] = mapped_column(String(limits.IDENTIFIER), unique=True)
    birth_date: Mapped[date | None] = mapped_column(Date)
    sex: Mapped[str | None] = mapped_column(String(limits.SEX))
    height_cm: Mapped[float | None] = mapped_column(Float)
    mass_kg: Mapped[float | None] = mapped_column(Float)
    affected_side: Mapped[str | None] = mapped_column(String(8))
    diagnosis: Mapped[str | None] = mapped_column(Text)
    notes: Mapped[str | None] = mapped_column(Text)
    archived_at: Mapped[datetime | None]
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    updated_at: Mapped[datetime] = mapped_column(default=utcnow, onupdate=utcnow)

    sessions: Mapped[list[ClinicSession]] = relationship(
        back_populates="patient", order_by="ClinicSession.started_at", viewonly=True
    )

    @validates("name")
    def _fold_name(self, _key: str, value: str) -> str:
        self.name_folded = value.casefold()
        return value

    @property
    def archived(self) -> bool:
        return self.archived_at is not None

    def __repr__(self) -> str:
        return f"Patient(id={self.id!r}, name={self.name!r}, identifier={self.identifier!r})"


class ClinicSession(Base):
    """A clinic visit: one patient, one clinician, one device set-up, calibrations and trials."""

    __tablename__ = "sessions"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    patient_id: Mapped[int] = mapped_column(ForeignKey("patients.id"), index=True)
    clinician_id: Mapped[int] = mapped_column(ForeignKey("users.id"), index=True)
    started_at: Mapped[datetime] = mapped_column(default=utcnow)
    ended_at: Mapped[datetime | None]
    device_driver: Mapped[str] = mapped_column(String(64))
    device_options: Mapped[dict[str, Any]] = mapped_column(default=dict)
    #: sensor name -> where and how it is worn, as the acquisition service describes it.
    sensor_placement: Mapped[dict[str, Any]] = mapped_column(default=dict)
    notes: Mapped[str | None] = mapped_column(Text)  #: the visit notes
    #: free text owned by the acquisition service's state machine (no CHECK constraint here).
    state: Mapped[str] = mapped_column(String(32), default="open")
    #: the trial ids the clinician ticked for the session's pooled analysis and reports;
    #: None: the default selection (every finished trial with accepted cycles, not excluded)
    report_trials: Mapped[list[Any] | None] = mapped_column(JSON)

    patient: Mapped[Patient] = relationship(back_populates="sessions")
    clinician: Mapped[User] = relationship()

    def __repr__(self) -> str:
        return (
            f"ClinicSession(id={self.id!r}, patient_id={self.patient_id!r}, state={self.state!r})"
        )


class Calibration(Base):
    """The standing calibration (``core.calibration.CALIBRATION_WINDOW_S``): its result,
    and (as sample chunks) its raw samples."""

    __tablename__ = "calibrations"
    __table_args__ = (
        CheckConstraint(_one_of("verdict", CALIBRATION_VERDICTS), name="verdict"),
        CheckConstraint("window_end_s > window_start_s", name="window_order"),
        CheckConstraint(
            "decision IS NULL OR " + _one_of("decision", CALIBRATION_DECISIONS), name="decision"
        ),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    session_id: Mapped[int] = mapped_column(ForeignKey("sessions.id"), index=True)
    window_start_s: Mapped[float] = mapped_column(Float)
    window_end_s: Mapped[float] = mapped_column(Float)
    #: sensor -> sensor-to-segment offset, scalar-first quaternion [w, x, y, z].
    offsets: Mapped[dict[str, Any]] = mapped_column(default=dict)
    #: sensor -> RMS spread of its orientation during the window, degrees.
    spread_deg: Mapped[dict[str, Any]] = mapped_column(default=dict)
    pelvis_tilt_deg: Mapped[float | None] = mapped_column(Float)
    verdict: Mapped[str] = mapped_column(String(16))
    reason: Mapped[str | None] = mapped_column(Text)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    #: the clinician's decision: ``verdict`` is the core's check, ``decision`` the person's
    #: (a trial may start only on an accepted decision; the core's rejection is final)
    decision: Mapped[str | None] = mapped_column(String(16))
    decision_reason: Mapped[str | None] = mapped_column(Text)
    decided_by_id: Mapped[int | None] = mapped_column(ForeignKey("users.id"))
    #: the user name at the time (kept when the account is renamed or deactivated)
    decided_by: Mapped[str | None] = mapped_column(String(limits.USERNAME))
    decided_at: Mapped[datetime | None] = mapped_column()

    session: Mapped[ClinicSession] = relationship()

    def __repr__(self) -> str:
        return (
            f"Calibration(id={self.id!r}, session_id={self.session_id!r}, verdict={self.verdict!r})"
        )


class Trial(Base):
    """A walking trial; its samples are the sample chunks that belong to it."""

    __tablename__ = "trials"
    __table_args__ = (
        CheckConstraint(_one_of("state", TRIAL_STATES), name="state"),
        CheckConstraint("sampling_rate_hz > 0", name="sampling_rate_positive"),
        CheckConstraint("n_samples >= 0", name="n_samples_not_negative"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    session_id: Mapped[int] = mapped_column(ForeignKey("sessions.id"), index=True)
    #: the calibration the trial was recorded under (needed to export or re-analyse it).
    calibration_id: Mapped[int | None] = mapped_column(ForeignKey("calibrations.id"), index=True)
    started_at: Mapped[datetime] = mapped_column(default=utcnow)
    stopped_at: Mapped[datetime | None]
    state: Mapped[str] = mapped_column(String(16), default="recording")
    sampling_rate_hz: Mapped[float] = mapped_column(Float)
    #: sensor names, in the order of axis 1 of every chunk's quaternion array.
    sensors: Mapped[list[Any]] = mapped_column()
    #: total samples over the trial's chunks, updated in the same transaction as each chunk.
    n_samples: Mapped[int] = mapped_column(Integer, default=0)
    notes: Mapped[str | None] = mapped_column(Text)
    #: samples the server dropped while recording because the computer was too busy (None:
    #: not recorded live, or before this was counted)
    host_dropped_samples: Mapped[int | None] = mapped_column(Integer)
    #: how far (s) the server fell behind the sensors while recording (None: as above)
    host_lag_max_s: Mapped[float | None] = mapped_column(Float)
    #: a short label: "barefoot", "with orthosis"
    label: Mapped[str | None] = mapped_column(String(limits.TRIAL_LABEL))
    #: "leave this walk out of reports": soft, nothing is deleted
    excluded_from_reports: Mapped[bool] = mapped_column(
        Boolean, default=False, server_default=false()
    )
    excluded_reason: Mapped[str | None] = mapped_column(Text)
    #: why the walk's last analysis failed, in words (None: it analyses, or was not tried)
    analysis_problem: Mapped[str | None] = mapped_column(Text)
    #: the walk's condition ``{footwear, walking_aid, speed, note}`` (``core/conditions.py``);
    #: NULL: not given. The visit pools per condition.
    condition: Mapped[dict[str, Any] | None] = mapped_column(JSON)
    #: when an imported recording was recorded, as its file says (``started_at`` is then
    #: the upload); None for a live trial or a file that does not say
    recorded_at: Mapped[datetime | None]

    session: Mapped[ClinicSession] = relationship()
    calibration: Mapped[Calibration | None] = relationship()

    def __repr__(self) -> str:
        return f"Trial(id={self.id!r}, session_id={self.session_id!r}, state={self.state!r})"


class SampleChunk(Base):
    """About one second of raw samples of one trial or of one calibration (never both).

    ``time_s`` is a float64 (n,) array and ``quats`` a float64 (n, len(sensors), 4) array of
    scalar-first quaternions, each an ``arrays.to_blob`` BLOB. float64 is what the devices and
    the core hand over, so a stored recording exports byte-for-byte what was received; float32
    would cost time resolution (about 0.25 ms at t = 1 h) to halve ~90 MB per hour (7 sensors
    at 100 Hz).

    ``gyro`` (rad/s) and ``acc`` (specific force, m/s²), both sensor frame, are optional
    float32 (n, len(sensors), 3) BLOBs, NaN rows where a sensor delivered none; NULL when no
    sensor of the chunk had any (chunks stored before migration 0005 too). float32: its 1e-7
    relative precision is far below any MEMS gyroscope's or accelerometer's noise, and it
    stores 30 MB per signal per hour (7 sensors at 100 Hz) instead of 60 MB.
    """

    __tablename__ = "sample_chunks"
    __table_args__ = (
        CheckConstraint(
            "(trial_id IS NOT NULL AND calibration_id IS NULL)"
            " OR (trial_id IS NULL AND calibration_id IS NOT NULL)",
            name="one_owner",
        ),
        CheckConstraint("n > 0", name="n_positive"),
        CheckConstraint("seq >= 0", name="seq_not_negative"),
        CheckConstraint("t_end_s >= t_start_s", name="time_order"),
        UniqueConstraint("trial_id", "seq"),
        UniqueConstraint("calibration_id", "seq"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    trial_id: Mapped[int | None] = mapped_column(ForeignKey("trials.id", ondelete="CASCADE"))
    calibration_id: Mapped[int | None] = mapped_column(
        ForeignKey("calibrations.id", ondelete="CASCADE")
    )
    seq: Mapped[int] = mapped_column(Integer)
    t_start_s: Mapped[float] = mapped_column(Float)
    t_end_s: Mapped[float] = mapped_column(Float)
    n: Mapped[int] = mapped_column(Integer)
    sensors: Mapped[list[Any]] = mapped_column()
    time_s: Mapped[bytes] = mapped_column(LargeBinary)
    quats: Mapped[bytes] = mapped_column(LargeBinary)
    gyro: Mapped[bytes | None] = mapped_column(LargeBinary, nullable=True)
    acc: Mapped[bytes | None] = mapped_column(LargeBinary, nullable=True)

    def __repr__(self) -> str:
        owner = (
            f"trial_id={self.trial_id!r}"
            if self.trial_id
            else f"calibration_id={self.calibration_id!r}"
        )
        return f"SampleChunk({owner}, seq={self.seq!r}, n={self.n!r})"


class Analysis(Base):
    """An analysis of a trial; recomputable from the samples, kept so reports are instant."""

    __tablename__ = "analyses"
    __table_args__ = (Index(None, "trial_id", "created_at"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    trial_id: Mapped[int] = mapped_column(ForeignKey("trials.id", ondelete="CASCADE"))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    settings: Mapped[dict[str, Any]] = mapped_column(default=dict)
    #: the shape of ``gaitdash analyze``'s summary.json.
    summary: Mapped[dict[str, Any]] = mapped_column(default=dict)
    #: side -> angle -> {"mean": [101], "sd": [101]} (or whatever the analysis service stores).
    curves: Mapped[dict[str, Any]] = mapped_column(default=dict)
    software_version: Mapped[str] = mapped_column(String(32))

    trial: Mapped[Trial] = relationship()

    def __repr__(self) -> str:
        return f"Analysis(id={self.id!r}, trial_id={self.trial_id!r})"


class AnalysisCycle(Base):
    """One candidate gait cycle of an analysis: its times, verdict, time-normalised curves and
    parameters, so that the cycles of several walks can be pooled without re-analysing.

    ``curves`` is an ``arrays.to_blob`` float64 (len(angles), 101) array, degrees, one row per
    name of ``angles`` (``hip_flexion``.., without the side); ``parameters`` the cycle's Table 6
    and spatio-temporal values by catalogue id (empty for a rejected cycle).
    """

    __tablename__ = "analysis_cycles"
    __table_args__ = (
        CheckConstraint("side IN ('right', 'left')", name="side"),
        CheckConstraint("cycle_index >= 0", name="index_not_negative"),
        UniqueConstraint("analysis_id", "side", "cycle_index"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    analysis_id: Mapped[int] = mapped_column(ForeignKey("analyses.id", ondelete="CASCADE"))
    side: Mapped[str] = mapped_column(String(8))
    #: the place among the side's candidate cycles (the order of the summary's cycle_list)
    cycle_index: Mapped[int] = mapped_column(Integer)
    start_s: Mapped[float] = mapped_column(Float)
    end_s: Mapped[float] = mapped_column(Float)
    accepted: Mapped[bool] = mapped_column(Boolean)
    reason: Mapped[str | None] = mapped_column(Text)
    angles: Mapped[list[Any]] = mapped_column()
    curves: Mapped[bytes] = mapped_column(LargeBinary)
    parameters: Mapped[dict[str, Any]] = mapped_column(default=dict)

    def __repr__(self) -> str:
        return (
            f"AnalysisCycle(analysis_id={self.analysis_id!r}, side={self.side!r}, "
            f"cycle_index={self.cycle_index!r})"
        )


class AuditLog(Base):
    """Who did what to which record, when and from where. Append-only."""

    __tablename__ = "audit_log"
    __table_args__ = (
        Index(None, "entity", "entity_id"),
        Index(None, "at"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    at: Mapped[datetime] = mapped_column(default=utcnow)
    #: null for actions without a logged-in user (a failed login, the system itself).
    user_id: Mapped[int | None] = mapped_column(ForeignKey("users.id"), index=True)
    #: copied, so the entry reads the same after a rename;
    #: also the attempted name of a failed login.
    username: Mapped[str | None] = mapped_column(String(64))
    #: ``entity.verb``: 'patient.read', 'patient.update', 'trial.export', 'user.login', ...
    action: Mapped[str] = mapped_column(String(64))
    entity: Mapped[str | None] = mapped_column(String(32))
    entity_id: Mapped[str | None] = mapped_column(String(64))
    detail: Mapped[dict[str, Any]] = mapped_column(default=dict)
    #: client IP address (IPv6 fits in 45 characters).
    client_addr: Mapped[str | None] = mapped_column(String(64))

    def __repr__(self) -> str:
        return f"AuditLog(id={self.id!r}, action={self.action!r}, entity_id={self.entity_id!r})"


@event.listens_for(AuditLog, "before_update")
@event.listens_for(AuditLog, "before_delete")
def _audit_log_is_append_only(_mapper, _connection, target: AuditLog) -> None:
    raise StorageError(f"the audit log is append-only (entry {target.id} was about to change)")
