"""What a session report shows, read from the database: :class:`SessionData` and its trials.

:func:`load_session_report` reads everything in one read-only unit of work (patient,
session, clinician, calibrations, trials and their stored analyses); the numbers are the
stored analysis' (what ``GET /api/trials/{id}/analysis`` returns: degrees, seconds, %).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any

from ...storage.db import unit_of_work
from ...storage.repositories import (
    AnalysisRepo,
    CalibrationRepo,
    PatientRepo,
    SessionRepo,
    TrialRepo,
    UserRepo,
)
from .. import normative
from ..errors import Conflict, NotFound

__all__ = ["SessionData", "TrialData", "load_session_report", "report_filename", "report_trial_id"]

log = logging.getLogger(__name__)


@dataclass
class TrialData:
    id: int
    state: str
    started_at: datetime | None
    stopped_at: datetime | None
    n_samples: int
    sample_rate_hz: float
    calibration_id: int | None
    summary: dict | None
    curves: dict | None
    software_version: str | None

    @property
    def duration_s(self) -> float:
        return self.n_samples / self.sample_rate_hz if self.sample_rate_hz else 0.0

    def cycles(self, side: str) -> tuple[int, int]:
        d = (self.summary or {}).get("sides", {}).get(side)
        return (d["cycles"], d["rejected_cycles"]) if d else (0, 0)

    @property
    def accepted(self) -> int:
        return sum(self.cycles(s)[0] for s in ("right", "left"))


@dataclass
class SessionData:
    patient: dict
    session: dict
    clinician: str | None
    calibrations: dict[int, dict]
    trials: list[TrialData]
    trial: TrialData  #: the trial the kinematics and parameters come from
    age_years: float | None
    reference: normative.Reference
    alignment: str = "published"
    extra: dict = field(default_factory=dict)

    @property
    def calibration(self) -> dict | None:
        cid = self.trial.calibration_id
        if cid in self.calibrations:
            return self.calibrations[cid]
        acc = [c for c in self.calibrations.values() if c["verdict"] == "accepted"]
        return acc[-1] if acc else None


def _patient_dict(p) -> dict:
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
    }


def report_trial_id(accepted_cycles: dict[int, int]) -> int | None:
    """The trial a session's report and comparison show, from {trial id: accepted cycles}
    of its analysed trials: the most accepted cycles, the latest trial on a tie."""
    return max(accepted_cycles, key=lambda t: (accepted_cycles[t], t), default=None)


def load_session_report(
    read_factory,
    session_id: int,
    *,
    trial_id: int | None = None,
    reference: str | None = None,
    alignment: str = "published",
    factory=None,
) -> SessionData:
    """Everything the session report shows, read in one read-only unit of work.

    ``trial_id``: the trial whose kinematics and parameters are reported (default: the
    analysed trial with the most accepted cycles, the latest on a tie). Stopped trials
    without a stored analysis are analysed first when ``factory`` (a write factory) is given.
    ``reference``: a manual normative choice (see :func:`normative.choose_reference`).
    """
    if alignment not in normative.ALIGNMENTS:
        raise ValueError(f"alignment must be one of {', '.join(normative.ALIGNMENTS)}")
    if factory is not None:
        with unit_of_work(read_factory) as s:
            SessionRepo(s).require(session_id)
            todo = [
                t.id
                for t in TrialRepo(s).list_for_session(session_id)
                if t.state in ("stopped", "interrupted")
                and AnalysisRepo(s).latest_for_trial(t.id) is None
                and t.n_samples > 0
            ]
        from ..store import SessionStore

        for tid in todo:
            try:
                SessionStore(factory).analyse_trial(tid)
            except Exception:
                log.warning("trial %s could not be analysed for the report", tid, exc_info=True)
    with unit_of_work(read_factory) as s:
        sess = SessionRepo(s).require(session_id)
        patient = _patient_dict(PatientRepo(s).require(sess.patient_id))
        user = UserRepo(s).get(sess.clinician_id)
        cals = {
            c.id: {
                "id": c.id,
                # the place in the session, oldest first: the numbering of the page too
                "number": i + 1,
                "verdict": c.verdict,
                "reason": c.reason,
                "spread_deg": dict(c.spread_deg or {}),
                "pelvis_tilt_deg": c.pelvis_tilt_deg,
                "created_at": c.created_at,
                "decision": c.decision,
                "decision_reason": c.decision_reason,
                "decided_by": c.decided_by,
                "decided_at": c.decided_at,
            }
            for i, c in enumerate(CalibrationRepo(s).list_for_session(session_id))
        }
        trials = []
        for t in TrialRepo(s).list_for_session(session_id):
            a = AnalysisRepo(s).latest_for_trial(t.id)
            trials.append(
                TrialData(
                    t.id,
                    t.state,
                    t.started_at,
                    t.stopped_at,
                    t.n_samples,
                    t.sample_rate_hz,
                    t.calibration_id,
                    dict(a.summary) if a else None,
                    dict(a.curves) if a else None,
                    a.software_version if a else None,
                )
            )
        session: dict[str, Any] = {
            "id": sess.id,
            "started_at": sess.started_at,
            "device_driver": sess.device_driver,
            "device_options": dict(sess.device_options or {}),
            "sensor_placement": dict(sess.sensor_placement or {}),
            "notes": sess.notes,
            "state": sess.state,
        }
        clinician = user.username if user else None
    analysed = [t for t in trials if t.summary]
    if trial_id is not None:
        chosen = next((t for t in trials if t.id == trial_id), None)
        if chosen is None:
            raise NotFound(f"trial {trial_id} is not in session {session_id}")
        if not chosen.summary:
            raise Conflict(f"trial {trial_id} has no analysis yet")
    elif analysed:
        best = report_trial_id({t.id: t.accepted for t in analysed})
        chosen = next(t for t in analysed if t.id == best)
    else:
        raise Conflict("this session has no analysed trial to report")
    on = (session["started_at"] or datetime.now(UTC)).date()
    age = normative.age_years(patient["birth_date"], on)
    ref = normative.choose_reference(age, reference)
    return SessionData(patient, session, clinician, cals, trials, chosen, age, ref, alignment)


def report_filename(data: SessionData, kind: str = "session") -> str:
    """The PDF's download name: ``gaitdash_<identifier>_session-<id>_<YYYY-MM-DD>.pdf``
    (the session's date, UTC; ``formats.exports.dated_filename`` sanitises the identifier).
    *kind* other than ``session`` is put in front of the session word."""
    from ...formats.exports import dated_filename

    p, s = data.patient, data.session
    what = f"session-{s['id']}" if kind == "session" else f"{kind}-session-{s['id']}"
    started = s["started_at"]
    if started is not None and started.tzinfo is None:
        started = started.replace(tzinfo=UTC)  # stored as UTC
    day = started.astimezone(UTC).date() if started is not None else None
    return dated_filename(p["identifier"] or f"patient-{p['id']}", what, day, "pdf")


def trial_normative_payload(
    read_factory, trial_id: int, reference: str | None, alignment: str
) -> dict:
    """The normal bands, Table 6 ranges and Gait Profile Score for a trial's patient (the
    body of ``GET /api/trials/{id}/normative``): the reference chosen by age or by
    ``reference`` (``ref[:condition]``), the bands as published or offset-aligned."""
    import datetime as dt

    norm = normative
    with unit_of_work(read_factory) as s:
        trial = TrialRepo(s).require(trial_id)
        sess = SessionRepo(s).require(trial.session_id)
        patient = PatientRepo(s).require(sess.patient_id)
        birth = patient.birth_date
        on = (sess.started_at or dt.datetime.now(dt.UTC)).date()
        a = AnalysisRepo(s).latest_for_trial(trial_id)
        curves = a.curves if a is not None else {}
        sex = patient.sex
    age = norm.age_years(birth, on)
    ref = norm.choose_reference(age, reference)
    bands = norm.bands_for(ref, alignment, curves)
    meta = ref.metadata()
    return {
        "reference": {
            "id": ref.id,
            "condition": ref.condition,
            "label": ref.label,
            "title": ref.title,
            "citation": ref.citation,
            "licence": ref.licence,
            "population": ref.population,
            "measurement": ref.measurement,
            "toe_off_percent": ref.toe_off_percent,
            "reason": ref.reason,
            "warnings": list(ref.warnings),
            "n": meta["n"],
            "age_years": meta["age_years"],
            "speed": meta["speed"],
            "band_alignment": meta["alignment"],
            "band_alignment_text": meta["alignment_text"],
            "caption": meta["caption"],
        },
        "alignment": alignment,
        "choices": norm.choice_help(),
        "table6": norm.table6_ranges(ref, bands),
        # cadence .. speed and stride length, by the patient's age (and sex): low, high, source
        "spatiotemporal": norm.spatiotemporal_ranges(age, sex),
        "gps": norm.gait_profile(ref, curves),
        "gps_absolute": _gps_absolute(ref, curves),
        "bands": {
            k: {
                "lower": [round(float(x), 3) for x in b.lower],
                "upper": [round(float(x), 3) for x in b.upper],
                "offset": b.offset,
            }
            for k, b in bands.items()
        },
    }


def _gps_absolute(ref, curves: dict) -> dict | None:
    """The GPS against the absolute counterpart of a standing-referenced Schreiber band
    (``comfortable`` -> ``comfortable_absolute``); None for bands already absolute."""
    if ref.id != "schreiber2019" or ref.referencing != "standing":
        return None
    speed = ref.condition.split("_")[0]
    return normative.gait_profile(normative.reference(ref.id, f"{speed}_absolute"), curves)
