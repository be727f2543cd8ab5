"""Patients (archived, never deleted)."""

from __future__ import annotations

from collections.abc import Mapping
from datetime import datetime
from typing import Any

from sqlalchemy import func, or_, select

from .. import limits
from ..errors import DuplicateIdentifier
from ..models import AFFECTED_SIDES, Patient
from ..types import utcnow
from .base import _aware, _choice, _positive, _Repo, _text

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
