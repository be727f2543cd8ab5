"""Patients: create, search, read, update (archive rather than delete), their sessions and
the trend of key parameters across them. Every read and change is audited; a change and its
entry commit together (one unit of work); the trend, a long read, reads read-only
snapshots and writes its entry after."""

from __future__ import annotations

import datetime as dt
from typing import Any

from ..core.catalogue import Parameter, parameter
from ..core.summary import AnalysisSummary, SideSummary
from ..storage.db import read_only_twin, unit_of_work
from ..storage.repositories import AnalysisRepo, PatientRepo, SessionRepo, TrialRepo
from . import normative, session_pool
from .audit import Actor, record, record_read


def _patient(p) -> dict[str, Any]:
    """A patient's fields as ``api.schemas.PatientOut`` takes them."""
    return {
        "id": p.id,
        "name": p.name,
        "identifier": p.identifier,
        "birth_date": p.birth_date,
        "sex": p.sex,
        "height_cm": p.height_cm,
        "mass_kg": p.mass_kg,
        "affected_side": p.affected_side,
        "diagnosis": p.diagnosis,
        "notes": p.notes,
        "archived": p.archived_at is not None,
        "created_at": p.created_at,
    }


def create_patient(factory, fields: dict[str, Any], *, user: Actor, client: str | None) -> dict:
    """A new patient from ``fields`` (audited ``patient.create``)."""
    with unit_of_work(factory) as s:
        out = _patient(PatientRepo(s).create(**fields))
        record(s, "patient.create", user, client, "patient", out["id"])
        return out


def list_patients(
    factory,
    q: str | None,
    *,
    archived: bool,
    limit: int,
    offset: int,
    user: Actor,
    client: str | None,
) -> list[dict]:
    """Patients matching the search ``q``, at most ``limit`` from ``offset`` (audited
    ``patient.list`` with the search and the number found)."""
    with unit_of_work(read_only_twin(factory)) as s:
        rows = [
            _patient(p)
            for p in PatientRepo(s).list(
                q, include_archived=archived, limit=limit, offset=max(0, offset)
            )
        ]
    detail = {"q": q, "count": len(rows)}
    record_read(factory, "patient.list", user, client, "patient", None, detail)
    return rows


def get_patient(factory, patient_id: int, *, user: Actor, client: str | None) -> dict:
    """One patient (audited ``patient.read``); NotFound when there is none."""
    with unit_of_work(read_only_twin(factory)) as s:
        out = _patient(PatientRepo(s).require(patient_id))
    record_read(factory, "patient.read", user, client, "patient", patient_id)
    return out


def update_patient(
    factory, patient_id: int, changes: dict[str, Any], *, user: Actor, client: str | None
) -> dict:
    """Change a patient's fields; ``archived`` True/False archives or restores (audited
    ``patient.update`` with the names of the fields given)."""
    changes = dict(changes)
    archived = changes.pop("archived", None)
    with unit_of_work(factory) as s:
        repo = PatientRepo(s)
        if changes:
            repo.update(patient_id, **changes)
        if archived is True:
            repo.archive(patient_id)
        elif archived is False:
            repo.unarchive(patient_id)
        out = _patient(repo.require(patient_id))
        fields = sorted(changes) + (["archived"] if archived is not None else [])
        record(s, "patient.update", user, client, "patient", patient_id, {"fields": fields})
        return out


def _iso(t: dt.datetime | None) -> str | None:
    return t.isoformat() if t is not None else None


def patient_sessions(factory, patient_id: int, *, user: Actor, client: str | None) -> list[dict]:
    """The patient's sessions, newest first, with their trials (walk ``number``, ``label``,
    ``excluded_from_reports``) and the stored choice of walks (``report_trials``); times
    as ISO 8601 text. Audited ``patient.sessions.read``."""
    with unit_of_work(read_only_twin(factory)) as s:
        PatientRepo(s).require(patient_id)
        out = []
        for sess in SessionRepo(s).list_for_patient(patient_id):
            trials = TrialRepo(s).list_for_session(sess.id)
            out.append(
                {
                    "id": sess.id,
                    "started_at": _iso(sess.started_at),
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
                            "started_at": _iso(t.started_at),
                            "n_samples": t.n_samples,
                        }
                        for i, t in enumerate(trials)
                    ],
                }
            )
    record_read(factory, "patient.sessions.read", user, client, "patient", patient_id)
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


def patient_trend(
    read_factory, factory, patient_id: int, *, user: Actor, client: str | None
) -> dict:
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
    session's date (:func:`normative.choose_reference`; adults: referenced to standing).
    Times are ISO 8601 text. Audited ``patient.trend.read`` after the read."""
    with unit_of_work(read_factory) as s:
        birth = PatientRepo(s).require(patient_id).birth_date
        dated_sessions = [(v.id, v.started_at) for v in SessionRepo(s).list_for_patient(patient_id)]
    trials, sessions = [], []
    for sid, started in dated_sessions:
        on = (started or dt.datetime.now(dt.UTC)).date()
        ref = normative.choose_reference(normative.age_years(birth, on))
        reference = f"{ref.id}:{ref.condition}"
        v = session_pool.pooled_session(read_factory, sid, factory=factory)
        with unit_of_work(read_factory) as s:
            analyses = {
                w.trial_id: AnalysisRepo(s).require(w.analysis_id)
                for w in v.trials
                if w.analysis_id is not None
            }
            rows = {
                tid: (dict(a.summary or {}), dict(a.curves or {})) for tid, a in analyses.items()
            }
        pooled_rows = []
        # the point is the main condition's pool (services/session_pool.py): its walks are the dots
        main_ids = {w.trial_id for w in v.main.trials} if v.main is not None else set()
        for w in v.trials:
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
                pooled_rows.append(
                    {k: row[k] for k in ("trial_id", "number", "label", "sides", "gps")}
                )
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
                "started_at": _iso(started),
                "report_trials": [w.trial_id for w in v.included],
                "report_trial_id": best.trial_id if best is not None and point else None,
                "selection_is_default": v.selection_is_default,
                "point": point,
                "walks": pooled_rows if point else [],
            }
        )
    trials.sort(key=lambda r: (str(r["date"] or ""), r["trial_id"]))
    for r in trials:
        r["date"] = _iso(r["date"])
    record_read(factory, "patient.trend.read", user, client, "patient", patient_id)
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
