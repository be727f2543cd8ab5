"""What a session report shows, read from the database: :class:`SessionData`.

:func:`load_session_report` reads the session's pooled analysis (the accepted cycles of the
walks that count, :mod:`gaitdash.services.session_pool`; what ``GET /api/sessions/{id}/analysis``
returns: degrees, seconds, %) and the patient, session, clinician and calibrations.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import UTC, datetime, tzinfo
from typing import Any

from ...core.summary import AnalysisSummary
from ...devices.base import current_option_names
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
from ..errors import Conflict
from ..session_pool import (
    PooledSession,
    SessionTrial,
    parse_trial_numbers,
    pooled_session,
    session_trials,
)

__all__ = ["SessionData", "load_session_report", "report_filename"]


#: the decision reason ``services.store`` records for the calibration of an imported
#: recording (accepted with the file, never reviewed by a clinician)
IMPORTED_CALIBRATION_REASON = "imported with the recording"


def imported_calibration(decision_reason: str | None) -> bool:
    """Whether a calibration came with an imported recording (nobody reviewed it)."""
    return decision_reason == IMPORTED_CALIBRATION_REASON


@dataclass
class SessionData:
    patient: dict
    session: dict
    clinician: str | None
    calibrations: dict[int, dict]
    #: the session's pooled analysis: its walks, the pooled summary and curves
    pooled: PooledSession
    age_years: float | None
    reference: normative.Reference
    alignment: str = "published"
    extra: dict = field(default_factory=dict)
    #: trial id -> the stored summary of each pooled walk (its own sensor check and turns)
    trial_summaries: dict[int, AnalysisSummary] = field(default_factory=dict)
    #: the walks were chosen for this report (``trial_numbers`` / ``trial_id``), not the visit's
    #: own selection: the file is named after them (:func:`report_filename`)
    chosen_trials: bool = False
    #: the clinic's time zone for the times printed (None: the server's local zone)
    zone: tzinfo | None = None
    #: trial id -> when an imported recording was recorded, as its file says
    recorded_at: dict[int, datetime] = field(default_factory=dict)

    @property
    def trials(self) -> list[SessionTrial]:
        """Every walk of the session, in order (walk 1, 2, ...)."""
        return self.pooled.trials

    @property
    def summary(self) -> dict:
        """The pooled summary (the typed summary's dict: ``sides``, symmetry)."""
        return self.pooled.summary.to_dict()

    @property
    def curves(self) -> dict:
        """The pooled curves: side -> angle -> {mean, sd, n}, side -> _toe_off_percent."""
        return self.pooled.curves

    @property
    def caption(self) -> str:
        """Which walks the report holds: "walks 1, 3, 4; 23 left and 24 right cycles"."""
        return self.pooled.caption

    @property
    def used_calibrations(self) -> list[dict]:
        """The calibrations the pooled walks were recorded under, in session order."""
        ids = {w.calibration_id for w in self.pooled.included}
        return [c for cid, c in self.calibrations.items() if cid in ids]

    @property
    def calibration(self) -> dict | None:
        """The (first) calibration of the pooled walks; else the latest accepted one."""
        used = self.used_calibrations
        if used:
            return used[0]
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


def load_session_report(
    read_factory,
    session_id: int,
    *,
    trial_ids: list[int] | None = None,
    trial_numbers: str | None = None,
    trial_id: int | None = None,
    reference: str | None = None,
    alignment: str = "published",
    factory=None,
    zone: tzinfo | None = None,
) -> SessionData:
    """Everything the session report shows: the session's pooled analysis
    (:func:`gaitdash.services.session_pool.pooled_session`) and its patient, clinician and
    calibrations.

    The walks pooled are the session's stored selection (default: every finished walk with
    accepted cycles not left out of reports), or ``trial_numbers`` ("1,3,4": walk numbers of the
    session), ``trial_ids``, or the one walk ``trial_id``, overriding it. With ``factory``
    (a write factory) walks not analysed yet are analysed first. ``reference``: a manual
    normative choice (see :func:`normative.choose_reference`). Conflict when no walk gives
    an accepted cycle.
    """
    if alignment not in normative.ALIGNMENTS:
        raise ValueError(f"alignment must be one of {', '.join(normative.ALIGNMENTS)}")
    if trial_numbers is not None:
        with unit_of_work(read_factory) as s:
            trial_ids = parse_trial_numbers(session_trials(s, session_id), trial_numbers)
    elif trial_id is not None:
        trial_ids = [trial_id]
    pooled = pooled_session(read_factory, session_id, factory=factory, trial_ids=trial_ids)
    if pooled.empty:
        # say why the default took none: "walk 1: sensors probably swapped — resolve or tick…"
        why = "; ".join(
            f"walk {w.number}: {w.default_reason}"
            for w in pooled.trials
            if w.default_reason and not w.included
        )
        raise Conflict(
            "this session has no walk with accepted cycles to report"
            + ("" if pooled.included else " (no walk is selected)")
            + (f"; left out by default: {why}" if why and trial_ids is None else "")
        )
    with unit_of_work(read_factory) as s:
        sess = SessionRepo(s).require(session_id)
        patient = _patient_dict(PatientRepo(s).require(sess.patient_id))
        user = UserRepo(s).get(sess.clinician_id)
        recorded = {
            t.id: t.recorded_at
            for t in TrialRepo(s).list_for_session(session_id)
            if t.recorded_at is not None
        }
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
                "imported": imported_calibration(c.decision_reason),
            }
            for i, c in enumerate(CalibrationRepo(s).list_for_session(session_id))
        }
        session: dict[str, Any] = {
            "id": sess.id,
            "started_at": sess.started_at,
            "device_driver": sess.device_driver,
            "device_options": current_option_names(sess.device_options),
            "sensor_placement": dict(sess.sensor_placement or {}),
            "notes": sess.notes,
            "state": sess.state,
        }
        clinician = user.username if user else None
        trial_summaries = {}
        for w in pooled.included:
            a = AnalysisRepo(s).get(w.analysis_id) if w.analysis_id is not None else None
            if a is not None:
                trial_summaries[w.trial_id] = AnalysisSummary.from_dict(a.summary)
    on = (session["started_at"] or datetime.now(UTC)).date()
    age = normative.age_years(patient["birth_date"], on)
    ref = normative.choose_reference(age, reference)
    return SessionData(
        patient,
        session,
        clinician,
        cals,
        pooled,
        age,
        ref,
        alignment,
        {},
        trial_summaries,
        chosen_trials=trial_numbers is not None or trial_id is not None or trial_ids is not None,
        zone=zone,
        recorded_at=recorded,
    )


def report_filename(data: SessionData, kind: str = "session") -> str:
    """The PDF's download name, one per kind of report so that a walk's PDF and the
    visit's never share a name: ``gaitdash_<identifier>_session-<id>-visit_<YYYY-MM-DD>.pdf``
    for the visit (its own selection of walks), ``..._session-<id>-walk-3_<date>.pdf`` for
    one walk chosen for it (by number or trial id), ``..._session-<id>-walks-1-3-4_<date>.pdf``
    for several (the session's date, UTC; ``formats.exports.dated_filename`` sanitises the
    identifier). *kind* other than ``session`` is put in front of the session word."""
    from ...formats.exports import dated_filename

    p, s = data.patient, data.session
    numbers = [w.number for w in data.pooled.included]
    if not data.chosen_trials or not numbers:
        scope = "visit"
    elif len(numbers) == 1:
        scope = f"walk-{numbers[0]}"
    else:
        scope = "walks-" + "-".join(str(n) for n in numbers)
    what = f"session-{s['id']}-{scope}"
    what = what if kind == "session" else f"{kind}-{what}"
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
    return norm.normative_payload(ref, alignment, curves, age, sex)
