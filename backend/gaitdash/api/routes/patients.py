"""Patients: create, search, read, update (archive rather than delete), their sessions."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, Request

from ...core.catalogue import Parameter, parameter
from ...core.summary import AnalysisSummary, SideSummary
from ...services import normative, visit
from ...services.errors import InvalidInput
from ...storage import limits
from ...storage.db import unit_of_work
from ...storage.repositories import AnalysisRepo, PatientRepo, SessionRepo, TrialRepo
from ..deps import LoggedInUser, audit, state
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
def create_patient(request: Request, body: PatientIn, user: LoggedInUser) -> PatientOut:
    with unit_of_work(state(request).factory) as s:
        out = patient_out(PatientRepo(s).create(**body.model_dump()))
    audit(request, user, "patient.create", "patient", out.id)
    return out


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
def get_patient(request: Request, patient_id: int, user: LoggedInUser) -> PatientOut:
    with unit_of_work(state(request).read_factory) as s:
        out = patient_out(PatientRepo(s).require(patient_id))
    audit(request, user, "patient.read", "patient", patient_id)
    return out


@router.patch("/{patient_id}", response_model=PatientOut)
def update_patient(
    request: Request, patient_id: int, body: PatientPatch, user: LoggedInUser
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
def patient_sessions(request: Request, patient_id: int, user: LoggedInUser) -> list[dict]:
    """The patient's sessions, newest first, with their trials (walk ``number``, ``label``,
    ``excluded_from_reports``) and the stored choice of walks (``report_trials``)."""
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
                    "report_trials": sess.report_trials,
                    "trials": [
                        {
                            "id": t.id,
                            "number": i + 1,  # the walk's place in the session
                            "label": t.label,
                            "excluded_from_reports": bool(t.excluded_from_reports),
                            "state": t.state,
                            "started_at": t.started_at,
                            "n_samples": t.n_samples,
                        }
                        for i, t in enumerate(trials)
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


def _trend_values(summary: AnalysisSummary, curves: dict, ref, reference: str) -> dict:
    """``sides`` (the trend's parameters and GPS per side) and ``gps`` {overall, reference}
    of one walk's or one pooled session's summary and mean curves."""
    sides = {side: _trend_side(d) for side, d in summary.sides.items()}
    gp = normative.gait_profile(ref, curves)
    for side, v in sides.items():
        v["gps"] = gp["gps"].get(side)
    return {"sides": sides, "gps": {"overall": gp["overall"], "reference": reference}}


@router.get("/{patient_id}/trend")
def patient_trend(request: Request, patient_id: int, user: LoggedInUser) -> dict:
    """Key parameters across the patient's sessions: one point per session (``sessions``,
    newest first as ever; ``trials`` oldest first),
    its pooled analysis (the walks that count, :mod:`gaitdash.services.visit`), with the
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
    import datetime as dt

    st = state(request)
    with unit_of_work(st.read_factory) as s:
        birth = PatientRepo(s).require(patient_id).birth_date
        visits = [(v.id, v.started_at) for v in SessionRepo(s).list_for_patient(patient_id)]
    trials, sessions = [], []
    for sid, started in visits:
        on = (started or dt.datetime.now(dt.UTC)).date()
        ref = normative.choose_reference(normative.age_years(birth, on))
        reference = f"{ref.id}:{ref.condition}"
        v = visit.pooled_visit(st.read_factory, sid, factory=st.factory)
        with unit_of_work(st.read_factory) as s:
            analyses = {
                w.trial_id: AnalysisRepo(s).require(w.analysis_id)
                for w in v.walks
                if w.analysis_id is not None
            }
            rows = {
                tid: (dict(a.summary or {}), dict(a.curves or {})) for tid, a in analyses.items()
            }
        walks = []
        # the point is the main condition's pool (services/visit.py): its walks are the dots
        main_ids = {w.trial_id for w in v.main.walks} if v.main is not None else set()
        for w in v.walks:
            if w.trial_id not in rows or not rows[w.trial_id][0]:
                continue
            summary, curves = rows[w.trial_id]
            row = {
                "session_id": sid,
                "trial_id": w.trial_id,
                "number": w.number,
                "label": w.label,
                "included": w.included,
                "condition": w.condition_label,
                "date": w.started_at or started,
                "accepted_cycles": w.accepted,
                **_trend_values(AnalysisSummary.from_dict(summary), curves, ref, reference),
            }
            trials.append(row)
            if w.trial_id in main_ids:
                walks.append({k: row[k] for k in ("trial_id", "number", "label", "sides", "gps")})
        point = None
        if not v.empty:
            point = {
                "caption": v.caption,
                "condition": v.main.label if v.main is not None else None,
                "n_cycles": v.n_cycles,
                **_trend_values(v.summary, v.curves, ref, reference),
            }
        best = max(v.included, key=lambda w: (w.accepted, w.trial_id), default=None)
        sessions.append(
            {
                "id": sid,
                "started_at": started,
                "report_trials": [w.trial_id for w in v.included],
                "report_trial_id": best.trial_id if best is not None and point else None,
                "selection_is_default": v.selection_is_default,
                "point": point,
                "walks": walks if point else [],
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
