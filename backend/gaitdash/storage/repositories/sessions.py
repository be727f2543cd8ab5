"""Clinic sessions (visits)."""

from __future__ import annotations

from collections.abc import Mapping
from datetime import datetime
from typing import Any

from sqlalchemy import select

from .. import limits
from ..models import ClinicSession, Patient, User
from ..types import utcnow
from .base import _aware, _id_list, _json, _placement, _Repo, _text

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
