"""Patients: create, search, read, update (archive rather than delete), their sessions."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends, Query, Request

from ...core.catalogue import Parameter, parameter
from ...core.summary import AnalysisSummary, SideSummary
from ...services import normative
from ...services.errors import InvalidInput
from ...services.reports.data import report_trial_id
from ...storage import limits
from ...storage.db import unit_of_work
from ...storage.repositories import AnalysisRepo, PatientRepo, SessionRepo, TrialRepo
from ..deps import CurrentUser, audit, current_user, state
from ..schemas import PatientIn, PatientOut, PatientPatch

router = APIRouter(prefix="/api/patients", tags=["patients"])


def patient_out(p) -> PatientOut:
    return PatientOut(
        id=p.id,
        name=p.name,
        identifier=p.identifier,
        birth_date=p.birth_date,
        sex=p.sex,
        height_cm=p.height_cm,
        mass_kg=p.mass_kg,
        affected_side=p.affected_side,
        diagnosis=p.diagnosis,
        notes=p.notes,
        archived=p.archived_at is not None,
        created_at=p.created_at,
    )


@router.post("", response_model=PatientOut, status_code=201)
def create_patient(
    request: Request, body: PatientIn, user: CurrentUser = Depends(current_user)
) -> PatientOut:
    with unit_of_work(state(request).factory) as s:
        out = patient_out(PatientRepo(s).create(**body.model_dump()))
    audit(request, user, "patient.create", "patient", out.id)
    return out


@router.get("", response_model=list[PatientOut])
def list_patients(
    request: Request,
    q: Annotated[str | None, Query(max_length=limits.SEARCH_TEXT)] = None,
    archived: bool = False,
    limit: Annotated[int, Query(ge=1, le=500)] = 100,
    offset: Annotated[int, Query(ge=0, le=limits.MAX_ID)] = 0,
    user: CurrentUser = Depends(current_user),
) -> list[PatientOut]:
    if q is not None and len(q.split()) > limits.SEARCH_WORDS:
        raise InvalidInput(f"search with at most {limits.SEARCH_WORDS} words")
    with unit_of_work(state(request).read_factory) as s:
        rows = [
            patient_out(p)
            for p in PatientRepo(s).list(
                q, include_archived=archived, limit=limit, offset=max(0, offset)
            )
        ]
    audit(request, user, "patient.list", "patient", None, {"q": q, "count": len(rows)})
    return rows


@router.get("/{patient_id}", response_model=PatientOut)
def get_patient(
    request: Request, patient_id: int, user: CurrentUser = Depends(current_user)
) -> PatientOut:
    with unit_of_work(state(request).read_factory) as s:
        out = patient_out(PatientRepo(s).require(patient_id))
    audit(request, user, "patient.read", "patient", patient_id)
    return out


@router.patch("/{patient_id}", response_model=PatientOut)
def update_patient(
    request: Request, patient_id: int, body: PatientPatch, user: CurrentUser = Depends(current_user)
) -> PatientOut:
    changes = body.model_dump(exclude_unset=True)
    archived = changes.pop("archived", None)
    with unit_of_work(state(request).factory) as s:
        repo = PatientRepo(s)
        if changes:
            repo.update(patient_id, **changes)
        if archived is True:
            repo.archive(patient_id)
        elif archived is False:
            repo.unarchive(patient_id)
        out = patient_out(repo.require(patient_id))
    audit(
        request,
        user,
        "patient.update",
        "patient",
        patient_id,
        {"fields": sorted(changes) + (["archived"] if archived is not None else [])},
    )
    return out


@router.get("/{patient_id}/sessions")
def patient_sessions(
    request: Request, patient_id: int, user: CurrentUser = Depends(current_user)
) -> list[dict]:
    """The patient's sessions, newest first, with their trials."""
    with unit_of_work(state(request).read_factory) as s:
        PatientRepo(s).require(patient_id)
        out = []
        for sess in SessionRepo(s).list_for_patient(patient_id):
            trials = TrialRepo(s).list_for_session(sess.id)
            out.append(
                {
                    "id": sess.id,
                    "started_at": sess.started_at,
                    "state": sess.state,
                    "device": sess.device_driver,
                    "clinician_id": sess.clinician_id,
                    "notes": sess.notes,
                    "trials": [
                        {
                            "id": t.id,
                            "state": t.state,
                            "started_at": t.started_at,
                            "n_samples": t.n_samples,
                        }
                        for t in trials
                    ],
                }
            )
    audit(request, user, "patient.sessions.read", "patient", patient_id)
    return out


#: the trend's parameters (catalogue ids); labels and units are the catalogue's
TREND_PARAMETERS = (
    "cadence_steps_per_min",
    "stride_time_s",
    "stance_percent",
    "KFE3",
    "HFE3",
    "AFE2",
)


def _trend_label(p: Parameter) -> str:
    return f"{p.label} ({p.id})" if p.group == "table6" else p.label


def _trend_side(d: SideSummary) -> dict:
    out: dict = {"cycles": d.cycles}
    for key in TREND_PARAMETERS:
        v = d.value(key)
        out[key] = v.mean if v is not None else None
    return out


@router.get("/{patient_id}/trend")
def patient_trend(
    request: Request, patient_id: int, user: CurrentUser = Depends(current_user)
) -> dict:
    """Key parameters of every analysed trial, oldest first (the trend across sessions), and
    per session the trial its report and comparison use (most accepted cycles, latest on a
    tie). Trials not analysed yet are left out; opening their results analyses them.

    Each side also has ``gps`` (Gait Profile Score, deg) and each trial ``gps`` {overall,
    reference}: against the default band for the patient's age on the session's date
    (:func:`normative.choose_reference`; adults: referenced to standing)."""
    import datetime as dt

    trials, sessions = [], []
    with unit_of_work(state(request).read_factory) as s:
        birth = PatientRepo(s).require(patient_id).birth_date
        analyses = AnalysisRepo(s)
        for sess in SessionRepo(s).list_for_patient(patient_id):
            on = (sess.started_at or dt.datetime.now(dt.UTC)).date()
            ref = normative.choose_reference(normative.age_years(birth, on))
            accepted = {}
            for t in TrialRepo(s).list_for_session(sess.id):
                a = analyses.latest_for_trial(t.id)
                if a is None or not a.summary:
                    continue
                summary = AnalysisSummary.from_dict(a.summary)
                sides = {side: _trend_side(d) for side, d in summary.sides.items()}
                gp = normative.gait_profile(ref, a.curves or {})
                for side, v in sides.items():
                    v["gps"] = gp["gps"].get(side)
                accepted[t.id] = sum(v["cycles"] or 0 for v in sides.values())
                trials.append(
                    {
                        "session_id": sess.id,
                        "trial_id": t.id,
                        "date": t.started_at or sess.started_at,
                        "sides": sides,
                        "accepted_cycles": accepted[t.id],
                        "gps": {
                            "overall": gp["overall"],
                            "reference": f"{ref.id}:{ref.condition}",
                        },
                    }
                )
            sessions.append(
                {
                    "id": sess.id,
                    "started_at": sess.started_at,
                    "report_trial_id": report_trial_id(accepted),
                }
            )
    trials.sort(key=lambda r: (str(r["date"] or ""), r["trial_id"]))
    audit(request, user, "patient.trend.read", "patient", patient_id)
    return {
        "parameters": [
            {"key": p.id, "label": _trend_label(p), "unit": p.unit, "decimals": p.decimals}
            for p in map(parameter, TREND_PARAMETERS)
        ],
        "trials": trials,
        "sessions": sessions,
        # not a catalogue parameter: the GPS of every side, drawn after the parameters
        "gps_parameter": {
            "key": "gps",
            "label": "Gait Profile Score",
            "unit": "deg",
            "decimals": 1,
        },
    }
