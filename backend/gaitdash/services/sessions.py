"""Clinic sessions as stored: their rows, calibrations (the clinician's decision), walks,
analyses (read, again, with a choice of cycles, with sensors swapped) and imported
recordings. The live device of a session is :mod:`gaitdash.services.acquisition`'s engine;
this module is what the database holds of it.

Every change is audited in the same unit of work as the change; a short read is audited in
the same (write) unit of work as the read; an analysis, a long read, is read from a
read-only snapshot and audited after (``services.audit``)."""

from __future__ import annotations

import datetime as dt
from typing import Any

from ..core.conditions import condition_label
from ..core.summary import AnalysisSummary
from ..devices.base import current_option_names
from ..formats.recorded_time import recorded_at
from ..storage.db import read_only_twin, unit_of_work
from ..storage.repositories import (
    AnalysisRepo,
    CalibrationRepo,
    PatientRepo,
    SessionRepo,
    TrialRepo,
)
from .audit import Actor, record, record_alone, record_read
from .auth import CurrentUser
from .errors import AnalysisFailed, Conflict, InvalidInput, NotFound
from .memory import heavy_job
from .reports.data import imported_calibration
from .store import SessionStore
from .stored_analysis import read_uploaded_recording, stored_sensor_map

#: the fields of a calibration a live summary takes from the stored decision
DECISION_KEYS = ("number", "decision", "decision_reason", "decided_by", "decided_at")


def _iso(t: dt.datetime | None) -> str | None:
    return t.isoformat() if t else None


def calibration_dict(c, number: int) -> dict[str, Any]:
    """A stored calibration: the core's verdict and the clinician's decision. ``number``:
    its place in the session, oldest first ("calibration 2 of this session"), the one
    numbering of the session page, the results page and the PDF. Times as ISO 8601 text."""
    return {
        "id": c.id,
        "number": number,
        "verdict": c.verdict,
        "reason": c.reason,
        "spread_deg": c.spread_deg,
        "pelvis_tilt_deg": c.pelvis_tilt_deg,
        "created_at": _iso(c.created_at),
        "decision": c.decision,
        "decision_reason": c.decision_reason,
        "decided_by": c.decided_by,
        "decided_at": _iso(c.decided_at),
        # came with an imported recording: nobody reviewed it ("from the imported file")
        "imported": imported_calibration(c.decision_reason),
    }


def _calibrations(s, session_id: int) -> list[dict[str, Any]]:
    return [
        calibration_dict(c, i + 1)
        for i, c in enumerate(CalibrationRepo(s).list_for_session(session_id))
    ]


def session_calibrations(read_factory, session_id: int) -> list[dict[str, Any]]:
    """The session's stored calibrations, oldest first (:func:`calibration_dict`)."""
    with unit_of_work(read_factory) as s:
        return _calibrations(s, session_id)


def with_decision(summary: dict | None, cals: list[dict]) -> dict | None:
    """A live calibration summary with the stored decision of that calibration."""
    if not summary or summary.get("id") is None:
        return summary
    c = next((c for c in cals if c["id"] == summary["id"]), None)
    if c is None:
        return summary
    return {**summary, **{k: c[k] for k in DECISION_KEYS}}


def create_session(
    factory,
    patient_id: int,
    driver: str,
    options: dict,
    *,
    sensor_placement: dict | None,
    notes: str | None,
    user: CurrentUser,
    client: str | None,
) -> int:
    """A new session row of the patient (state 'connected'), audited ``session.create``
    with the patient and the driver; returns its id. NotFound for an unknown patient."""
    with unit_of_work(factory) as s:
        PatientRepo(s).require(patient_id)
        row = SessionRepo(s).create(
            patient_id,
            user.id,
            driver,
            device_options=current_option_names(options),
            sensor_placement=sensor_placement or {},
            notes=notes,
            state="connected",
        )
        detail = {"patient_id": patient_id, "driver": driver}
        record(s, "session.create", user, client, "session", row.id, detail)
        return row.id


def _session_dict(s, session_id: int) -> dict[str, Any]:
    sess = SessionRepo(s).require(session_id)
    trials = TrialRepo(s).list_for_session(session_id)
    cals = _calibrations(s, session_id)
    numbers = {c["id"]: c["number"] for c in cals}
    imported = {c["id"] for c in cals if c["imported"]}
    return {
        "id": sess.id,
        "patient_id": sess.patient_id,
        "state": sess.state,
        "started_at": sess.started_at.isoformat() if sess.started_at else None,
        "device": {"driver": sess.device_driver, **current_option_names(sess.device_options)},
        "sensor_placement": sess.sensor_placement,
        "notes": sess.notes,
        "report_trials": sess.report_trials,
        "trials": [
            {
                "id": t.id,
                # the walk's place in the session, oldest first (the pooled analysis's numbering)
                "number": i + 1,
                "label": t.label,
                "notes": t.notes,
                "excluded_from_reports": bool(t.excluded_from_reports),
                "excluded_reason": t.excluded_reason,
                "condition": t.condition,
                "condition_label": condition_label(t.condition),
                "state": t.state,
                "n_samples": t.n_samples,
                # samples per second per sensor, as the device or file stated it
                "sampling_rate_hz": t.sampling_rate_hz,
                "started_at": t.started_at.isoformat() if t.started_at else None,
                "stopped_at": t.stopped_at.isoformat() if t.stopped_at else None,
                "calibration_id": t.calibration_id,
                "calibration_number": numbers.get(t.calibration_id),
                # why its analysis failed, in words (None: analysed, or not tried yet)
                "analysis_problem": t.analysis_problem,
                # an imported recording: started_at is the upload, not when it was recorded
                "imported": t.calibration_id in imported,
                # an imported recording's own time, as its file says (None: unknown)
                "recorded_at": _iso(t.recorded_at),
            }
            for i, t in enumerate(trials)
        ],
        "calibrations": cals,
    }


def read_session(factory, session_id: int, *, user: Actor, client: str | None) -> dict:
    """The stored session with its walks and calibrations (audited ``session.read``)."""
    with unit_of_work(read_only_twin(factory)) as s:
        out = _session_dict(s, session_id)
    record_read(factory, "session.read", user, client, "session", session_id)
    return out


def decide_calibration(
    factory,
    session_id: int,
    calibration_id: int,
    accept: bool,
    reason: str | None,
    *,
    user: Actor,
    client: str | None,
) -> dict[str, Any]:
    """Accept or reject a calibration of the session (once; audited
    ``calibration.decision.<accepted|rejected>``). Returns the calibration as stored."""
    if not accept and not reason:
        raise InvalidInput("say why the calibration is rejected (reason)")
    decision = "accepted" if accept else "rejected"
    with unit_of_work(factory) as s:
        cal = CalibrationRepo(s).require(calibration_id)
        if cal.session_id != session_id:
            raise NotFound(f"session {session_id} has no calibration {calibration_id}")
        CalibrationRepo(s).decide(
            calibration_id, decision, reason=reason, user_id=user.id, username=user.username
        )
        record(
            s,
            f"calibration.decision.{decision}",
            user,
            client,
            "calibration",
            calibration_id,
            {"session_id": session_id, "reason": reason},
        )
        return next(c for c in _calibrations(s, session_id) if c["id"] == cal.id)


def accepted_calibration(read_factory, session_id: int, summary: dict | None) -> int:
    """The live calibration's id when the clinician accepted it; Conflict in words if not."""
    cal_id = (summary or {}).get("id")
    if cal_id is None:
        raise Conflict("calibrate first: a trial needs a calibration you accepted")
    cals = session_calibrations(read_factory, session_id)
    c = next((c for c in cals if c["id"] == cal_id), None)
    if c is None:
        raise Conflict("calibrate first: a trial needs a calibration you accepted")
    name = f"calibration {c['number']} of this session"
    if c["verdict"] != "accepted":
        raise Conflict(f"{name} was refused by the check: calibrate again")
    if c["decision"] is None:
        raise Conflict(f"{name} is awaiting your decision: accept it before starting a trial")
    if c["decision"] != "accepted":
        raise Conflict(
            f"{name} was rejected"
            + (f" by {c['decided_by']}" if c["decided_by"] else "")
            + (f" ({c['decision_reason']})" if c["decision_reason"] else "")
            + ": calibrate again"
        )
    return cal_id


def mark_closed(factory, session_id: int, *, user: Actor, client: str | None) -> None:
    """The session's row says 'closed' (its device was closed); audited ``session.close``."""
    with unit_of_work(factory) as s:
        SessionRepo(s).update(session_id, state="closed")
        record(s, "session.close", user, client, "session", session_id)


def trial_session_id(read_factory, trial_id: int) -> int:
    """The session a trial belongs to; NotFound for an unknown trial."""
    with unit_of_work(read_factory) as s:
        return TrialRepo(s).require(trial_id).session_id


def trial_analysis(read_factory, factory, trial_id: int, *, user: Actor, client: str | None):
    """The trial's latest analysis: ``summary.json`` of ``gaitdash analyze`` plus the cycle
    curves, the calibration it used (``calibration_record``) and the software version. A
    stopped walk not analysed yet is analysed now; AnalysisFailed (in words) when that
    failed before. Audited ``trial.analysis.read``."""
    with unit_of_work(read_factory) as s:
        trial = TrialRepo(s).require(trial_id)
        a = AnalysisRepo(s).latest_for_trial(trial_id)
        state_ = trial.state
        problem = trial.analysis_problem
        cal_record = next(
            (c for c in _calibrations(s, trial.session_id) if c["id"] == trial.calibration_id),
            None,
        )
    if a is None:
        if problem is not None:  # it failed before: say why; "Analyse again" retries
            raise AnalysisFailed(problem)
        if state_ in ("stopped", "interrupted"):
            SessionStore(factory, user.id, user.username).analyse_trial(trial_id)
            with unit_of_work(read_factory) as s:
                a = AnalysisRepo(s).latest_for_trial(trial_id)
        else:
            raise Conflict("the trial is still recording; stop it to analyse it")
    if a is None:  # analyse_trial stores one or raises; a concurrent delete could remove it
        raise NotFound(f"trial {trial_id} has no analysis")
    record_read(factory, "trial.analysis.read", user, client, "trial", trial_id)
    # the stored summary in today's shape (an old one gains the spatiotemporal map)
    out = {**a.summary, **AnalysisSummary.from_dict(a.summary).to_dict()}
    out["curves"] = a.curves
    out["trial_id"] = trial_id
    #: the stored calibration the trial used, with its number in the session and decision
    out["calibration_record"] = cal_record
    out["software_version"] = a.software_version
    return out


def analyse_again(read_factory, factory, trial_id: int, *, user: Actor, client: str | None):
    """Analyse a stopped walk again from its stored samples, keeping its swap correction
    and, while it still fits, the clinician's choice of cycles (audited
    ``trial.analysis.run`` with the outcome, failed or not); then :func:`trial_analysis`."""
    with unit_of_work(read_factory) as s:
        if TrialRepo(s).require(trial_id).state == "recording":
            raise Conflict("the walk is still recording; stop it to analyse it")
        latest = AnalysisRepo(s).latest_for_trial(trial_id)
        choice = ((latest.settings or {}).get("clinician_choice") or None) if latest else None
    store = SessionStore(factory, user.id, user.username)
    outcome = "analysed"
    try:
        try:
            store.analyse_trial(trial_id, choice)
        except InvalidInput:  # the choice no longer fits the cycles found: start afresh
            store.analyse_trial(trial_id)
    except AnalysisFailed:
        outcome = "failed"
        raise
    finally:
        detail = {"outcome": outcome}
        record_alone(factory, "trial.analysis.run", user, client, "trial", trial_id, detail)
    return trial_analysis(read_factory, factory, trial_id, user=user, client=client)


def _not_recording(read_factory, trial_id: int) -> None:
    with unit_of_work(read_factory) as s:
        if TrialRepo(s).require(trial_id).state == "recording":
            raise Conflict("the trial is still recording; stop it first")


def choose_cycles(
    read_factory,
    factory,
    trial_id: int,
    keep: dict[str, list[bool]],
    *,
    user: Actor,
    client: str | None,
):
    """Re-analyse a stopped trial with the clinician's choice of cycles (one flag per
    candidate cycle and side; audited ``trial.cycles.choose`` with the number left out per
    side); then :func:`trial_analysis`."""
    _not_recording(read_factory, trial_id)
    SessionStore(factory, user.id, user.username).analyse_trial(trial_id, dict(keep))
    detail = {side: sum(not k for k in flags) for side, flags in keep.items()}
    record_alone(factory, "trial.cycles.choose", user, client, "trial", trial_id, detail)
    return trial_analysis(read_factory, factory, trial_id, user=user, client=client)


def swap_sensors(
    read_factory,
    factory,
    trial_id: int,
    pairs: list[list[str]],
    reset: bool,
    *,
    user: Actor,
    client: str | None,
):
    """Re-analyse a stopped trial with pairs of sensors exchanged (``reset``: from the
    samples as recorded first); audited ``trial.sensors.swap`` with the sensor map before
    and after; then :func:`trial_analysis`."""
    with unit_of_work(read_factory) as s:
        if TrialRepo(s).require(trial_id).state == "recording":
            raise Conflict("the trial is still recording; stop it first")
        before = stored_sensor_map(AnalysisRepo(s).latest_for_trial(trial_id))
    if not pairs and not reset:
        raise InvalidInput("name at least one pair of sensors to swap, or reset")
    summary = SessionStore(factory, user.id, user.username).analyse_trial(
        trial_id, swap=pairs, reset_swaps=reset
    )
    detail = {
        "pairs": pairs,
        "reset": reset,
        "sensor_map_before": before,
        "sensor_map": summary.get("sensor_swaps", {}).get("applied", {}),
    }
    record_alone(factory, "trial.sensors.swap", user, client, "trial", trial_id, detail)
    return trial_analysis(read_factory, factory, trial_id, user=user, client=client)


def import_trial(
    factory,
    session_id: int,
    data: bytes,
    window: str,
    *,
    max_inflated_bytes: int | None,
    zone,
    filename: str,
    user: Actor,
    client: str | None,
) -> dict[str, Any]:
    """Store an uploaded recording CSV (``data``) as a walk of the session, its calibration
    window (``window``, "START:END" in s from its start) as an accepted calibration. The
    answer gains ``recorded_at`` (the file's own time, in ``zone`` when it gives none; None:
    unknown) and ``number`` (its place in the session). Audited ``trial.import``."""
    try:
        a, b = (float(x) for x in window.split(":"))
    except ValueError:
        raise InvalidInput("calibration must look like START:END in seconds") from None
    store = SessionStore(factory, user.id, user.username)
    with heavy_job():  # one import parses at a time; its memory is handed back after
        rec = read_uploaded_recording(data, max_inflated_bytes)
        out = store.import_recording(session_id, rec, (a, b))
        metadata = dict(rec.metadata)
        del rec
    # when the file says it was recorded (its started_at is the upload, not the recording)
    when = recorded_at(metadata, zone)
    with unit_of_work(factory) as s:
        if when is not None:
            TrialRepo(s).require(out["id"]).recorded_at = when
        ids = [t.id for t in TrialRepo(s).list_for_session(session_id)]
        detail = {"session_id": session_id, "filename": filename[:100]}
        record(s, "trial.import", user, client, "trial", out["id"], detail)
    out["recorded_at"] = when.isoformat() if when is not None else None
    # its place in the session: "stored as walk 3" (a walk has one name, "Walk N", everywhere)
    out["number"] = ids.index(out["id"]) + 1
    return out
