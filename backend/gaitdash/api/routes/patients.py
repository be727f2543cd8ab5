"""Patients: create, search, read, update (archive rather than delete), their sessions."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, Request

from ...services import patients
from ...services.errors import InvalidInput
from ...storage import limits
from ..deps import LoggedInUser, client_of, state
from ..schemas import PatientIn, PatientOut, PatientPatch, PatientSessionOut, TrendOut

router = APIRouter(prefix="/api/patients", tags=["patients"])


@router.post("", response_model=PatientOut, status_code=201)
def create_patient(request: Request, body: PatientIn, user: LoggedInUser) -> PatientOut:
    out = patients.create_patient(
        state(request).factory, body.model_dump(), user=user, client=client_of(request)
    )
    return PatientOut(**out)


@router.get("", response_model=list[PatientOut])
def list_patients(
    request: Request,
    user: LoggedInUser,
    q: Annotated[str | None, Query(max_length=limits.SEARCH_TEXT)] = None,
    archived: bool = False,
    limit: Annotated[int, Query(ge=1, le=500)] = 100,
    offset: Annotated[int, Query(ge=0, le=limits.MAX_ID)] = 0,
) -> list[PatientOut]:
    if q is not None and len(q.split()) > limits.SEARCH_WORDS:
        raise InvalidInput(f"search with at most {limits.SEARCH_WORDS} words")
    rows = patients.list_patients(
        state(request).factory,
        q,
        archived=archived,
        limit=limit,
        offset=offset,
        user=user,
        client=client_of(request),
    )
    return [PatientOut(**p) for p in rows]


@router.get("/{patient_id}", response_model=PatientOut)
def get_patient(request: Request, patient_id: int, user: LoggedInUser) -> PatientOut:
    out = patients.get_patient(
        state(request).factory, patient_id, user=user, client=client_of(request)
    )
    return PatientOut(**out)


@router.patch("/{patient_id}", response_model=PatientOut)
def update_patient(
    request: Request, patient_id: int, body: PatientPatch, user: LoggedInUser
) -> PatientOut:
    out = patients.update_patient(
        state(request).factory,
        patient_id,
        body.model_dump(exclude_unset=True),
        user=user,
        client=client_of(request),
    )
    return PatientOut(**out)


@router.get("/{patient_id}/sessions", response_model=list[PatientSessionOut])
def patient_sessions(request: Request, patient_id: int, user: LoggedInUser) -> list[dict]:
    """The patient's sessions, newest first, with their trials (walk ``number``, ``label``,
    ``excluded_from_reports``) and the stored choice of walks (``report_trials``)."""
    return patients.patient_sessions(
        state(request).factory, patient_id, user=user, client=client_of(request)
    )


@router.get("/{patient_id}/trend", response_model=TrendOut)
def patient_trend(request: Request, patient_id: int, user: LoggedInUser) -> dict:
    """Key parameters across the patient's sessions: one point per session (``sessions``,
    newest first as ever; ``trials`` oldest first),
    its pooled analysis (the walks that count, :mod:`gaitdash.services.session_pool`), with the
    walks it pools as faint dots.

    ``sessions[]``: ``point`` the pooled values (``sides.<side>.<parameter>``, ``cycles``,
    ``gps``; ``gps.overall``; ``caption`` naming the walks; null when no walk of the session
    has an accepted cycle: no point) and ``walks[]`` the pooled walks' own values
    (``trial_id``, ``number``, ``label``, ``sides``, ``gps``). ``report_trials`` lists the
    pooled trial ids; ``report_trial_id`` (older clients) the pooled walk with the most
    accepted cycles. ``trials[]`` keeps every analysed walk's values as before (with
    ``number`` and ``included``).

    GPS (Gait Profile Score, deg) against the default band for the patient's age on the
    session's date (:func:`normative.choose_reference`; adults: referenced to standing)."""
    st = state(request)
    return patients.patient_trend(
        st.read_factory, st.factory, patient_id, user=user, client=client_of(request)
    )
