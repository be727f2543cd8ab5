"""Sessions, calibration, trials, exports and the live WebSocket."""

from __future__ import annotations

import asyncio
import datetime as dt
import json
from typing import Literal

from fastapi import APIRouter, Request, UploadFile, WebSocket, WebSocketDisconnect
from fastapi.responses import Response
from pydantic import BaseModel, ConfigDict, Field

from ...core.conditions import condition_label
from ...core.summary import AnalysisSummary
from ...devices.registry import (
    available_drivers,
    create_device,
    driver_class,
    list_serial_ports,
)
from ...formats.recorded_time import recorded_at
from ...services import live
from ...services.acquisition import SessionEngine
from ...services.errors import (
    AnalysisFailed,
    Conflict,
    Forbidden,
    InvalidInput,
    NotFound,
    TooManySessions,
)
from ...services.reports.stored_exports import trial_export_recording_csv
from ...services.session_process import open_session
from ...services.store import SessionStore
from ...services.stored_analysis import (
    read_uploaded_recording,
    stored_sensor_map,
)
from ...services.visit import update_trial
from ...storage import limits
from ...storage.db import unit_of_work
from ...storage.repositories import (
    AnalysisRepo,
    AuditRepo,
    CalibrationRepo,
    PatientRepo,
    SessionRepo,
    TrialRepo,
)
from ..deps import LoggedInUser, audit, authenticate, state, websocket_origin_ok
from ..device_options import server_device_options
from ..schemas import SessionIn, TrialStartIn

router = APIRouter(prefix="/api", tags=["sessions"])


def _engine(request_or_ws, session_id: int) -> SessionEngine:
    eng = request_or_ws.app.state.gaitdash.sessions.get(session_id)
    if eng is None:
        raise Conflict(
            "this session's device is not connected (sessions are live only while "
            "the server runs): start a new session"
        )
    return eng


def live_sessions(st) -> int:
    """Sessions that count against ``max_live_sessions``: open, their process running (one
    that died or was closed does not count), and the ones being opened."""
    return st.opening + sum(1 for eng in st.sessions.values() if getattr(eng, "alive", True))


@router.get("/devices")
def devices(user: LoggedInUser) -> dict:
    """Available drivers and the serial ports this machine sees."""
    return {"drivers": available_drivers(), "serial_ports": list_serial_ports()}


@router.post("/patients/{patient_id}/sessions", status_code=201)
async def create_session(
    request: Request, patient_id: int, body: SessionIn, user: LoggedInUser
) -> dict:
    st = state(request)
    # the cap first: a refused session leaves no row and no process (issue 22 N8)
    n_live, cap = live_sessions(st), st.settings.live_session_cap
    if n_live >= cap:
        raise TooManySessions(
            f"{n_live} live sessions are open, the most this server takes: close one first"
        )
    st.opening += 1
    try:
        return await _create_session(request, st, patient_id, body, user)
    finally:
        st.opening -= 1


async def _create_session(request: Request, st, patient_id: int, body: SessionIn, user) -> dict:
    options = body.device.model_dump()
    driver = options.pop("driver")
    options = server_device_options(st.settings, driver, options)  # replay: by name only
    device = create_device(driver, **options)  # bad options -> DeviceConfigError (400)

    def make_row() -> int:
        with unit_of_work(st.factory) as s:
            PatientRepo(s).require(patient_id)
            row = SessionRepo(s).create(
                patient_id,
                user.id,
                driver,
                device_options=options,
                sensor_placement=body.sensor_placement or {},
                notes=body.notes,
                state="connected",
            )
            return row.id

    session_id = await asyncio.to_thread(make_row)
    engine = open_session(st.settings, st.factory, session_id, driver, options, device, user)
    await engine.start()
    st.sessions[session_id] = engine
    await asyncio.to_thread(
        audit,
        request,
        user,
        "session.create",
        "session",
        session_id,
        {"patient_id": patient_id, "driver": driver},
    )
    return {"id": session_id, "state": engine.state, "sensors": engine.sensors}


def _iso(t) -> str | None:
    return t.isoformat() if t else None


def calibration_dict(c, number: int) -> dict:
    """A stored calibration: the core's verdict and the clinician's decision. ``number``:
    its place in the session, oldest first ("calibration 2 of this session"), the one
    numbering of the session page, the results page and the PDF."""
    from ...services.reports.data import imported_calibration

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


def session_calibrations(s, session_id: int) -> list[dict]:
    return [
        calibration_dict(c, i + 1)
        for i, c in enumerate(CalibrationRepo(s).list_for_session(session_id))
    ]


def _session_dict(s, session_id: int) -> dict:
    sess = SessionRepo(s).require(session_id)
    trials = TrialRepo(s).list_for_session(session_id)
    cals = session_calibrations(s, session_id)
    numbers = {c["id"]: c["number"] for c in cals}
    imported = {c["id"] for c in cals if c["imported"]}
    return {
        "id": sess.id,
        "patient_id": sess.patient_id,
        "state": sess.state,
        "started_at": sess.started_at.isoformat() if sess.started_at else None,
        "device": {"driver": sess.device_driver, **(sess.device_options or {})},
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


def _with_decision(summary: dict | None, cals: list[dict]) -> dict | None:
    """The live calibration summary with the stored decision of that calibration."""
    if not summary or summary.get("id") is None:
        return summary
    c = next((c for c in cals if c["id"] == summary["id"]), None)
    if c is None:
        return summary
    keys = ("number", "decision", "decision_reason", "decided_by", "decided_at")
    return {**summary, **{k: c[k] for k in keys}}


@router.get("/sessions/{session_id}")
async def get_session(request: Request, session_id: int, user: LoggedInUser) -> dict:
    st = state(request)

    def read() -> dict:
        with unit_of_work(st.read_factory) as s:
            return _session_dict(s, session_id)

    out = await asyncio.to_thread(read)
    eng = st.sessions.get(session_id)
    if eng is not None:
        snap = eng.snapshot()
        snap["calibration"] = _with_decision(snap["calibration"], out["calibrations"])
        out["state"] = snap["state"]
        out["live"] = snap
        out["sensors"] = eng.sensors
        out["calibration"] = snap["calibration"]
        # the page's trial timer runs on the server's clock (live.trial_started_at)
        out["server_time"] = dt.datetime.now(dt.UTC).isoformat()
    await asyncio.to_thread(audit, request, user, "session.read", "session", session_id)
    return out


@router.post("/sessions/{session_id}/calibration", status_code=202)
async def calibrate(request: Request, session_id: int, user: LoggedInUser) -> dict:
    eng = _engine(request, session_id)
    await eng.calibrate()
    return {"state": eng.state, "detail": eng.detail, "duration_s": 5.0}


class DecisionIn(BaseModel):
    """The clinician's decision on a calibration: accept it, or reject it with a reason."""

    # strict: "yes" or 1 is not a decision (issue 22 N11)
    model_config = ConfigDict(extra="forbid", str_strip_whitespace=True, strict=True)
    accept: bool
    reason: str | None = Field(default=None, max_length=limits.REASON)


@router.post("/sessions/{session_id}/calibrations/{calibration_id}/decision")
async def decide_calibration(
    request: Request,
    session_id: int,
    calibration_id: int,
    body: DecisionIn,
    user: LoggedInUser,
) -> dict:
    """Accept or reject a calibration (once; audited). The core's rejection is final: only a
    calibration the check passed can be accepted. A trial starts only on an accepted one."""
    st = state(request)
    if not body.accept and not body.reason:
        raise InvalidInput("say why the calibration is rejected (reason)")
    decision = "accepted" if body.accept else "rejected"

    def store() -> dict:
        with unit_of_work(st.factory) as s:
            cal = CalibrationRepo(s).require(calibration_id)
            if cal.session_id != session_id:
                raise NotFound(f"session {session_id} has no calibration {calibration_id}")
            CalibrationRepo(s).decide(
                calibration_id,
                decision,
                reason=body.reason,
                user_id=user.id,
                username=user.username,
            )
            AuditRepo(s).append(
                f"calibration.decision.{decision}",
                user_id=user.id,
                username=user.username,
                entity="calibration",
                entity_id=calibration_id,
                detail={"session_id": session_id, "reason": body.reason},
                client_addr=request.client.host if request.client else None,
            )
            return next(c for c in session_calibrations(s, session_id) if c["id"] == cal.id)

    out = await asyncio.to_thread(store)
    eng = st.sessions.get(session_id)
    if eng is not None:  # every viewer of the live session follows
        keys = ("number", "decision", "decision_reason", "decided_by", "decided_at")
        eng.hub.publish(live.decision_message(calibration_id, {k: out[k] for k in keys}))
    return out


def _accepted_calibration(st, session_id: int, summary: dict | None) -> int:
    """The live calibration's id when the clinician accepted it; Conflict in words if not."""
    cal_id = (summary or {}).get("id")
    if cal_id is None:
        raise Conflict("calibrate first: a trial needs a calibration you accepted")
    with unit_of_work(st.read_factory) as s:
        cals = session_calibrations(s, session_id)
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


@router.post("/sessions/{session_id}/trials", status_code=201)
async def start_trial(
    request: Request, session_id: int, user: LoggedInUser, body: TrialStartIn | None = None
) -> dict:
    """Start a walk under the session's accepted calibration. ``simulation`` (simulator
    sessions only): this walk's simulated gait, speed, turns and sensor swap; the answer's
    ``simulation`` is the walk's (None for other devices). ``condition`` (optional: the
    walk's footwear, aid, speed, note) is stored on it and audited (``trial.update``)."""
    eng = _engine(request, session_id)
    simulation = None
    if body is not None and body.simulation is not None:
        if not hasattr(driver_class(eng.driver), "set_walk"):
            raise InvalidInput(
                "simulation settings are for the simulator only: this session records from "
                f"the {eng.driver} device, whose walks are the patient's own; start the walk "
                "without them"
            )
        simulation = body.simulation.model_dump()
    if eng.state not in ("calibrated", "stopped"):
        raise Conflict(
            f"cannot start a trial while {eng.state}"
            if eng.state in ("recording", "closed")
            else "calibrate first: a trial needs a calibration you accepted"
        )
    cal_id = await asyncio.to_thread(
        _accepted_calibration, state(request), session_id, eng.calibration_summary
    )
    trial_id = await eng.start_trial(calibration_id=cal_id, simulation=simulation)
    snap = eng.snapshot()
    out = {
        "id": trial_id,
        "state": "recording",
        "started_at": snap.get("trial_started_at"),
        "simulation": snap.get("simulation"),
    }
    if body is not None and body.condition is not None:
        changes = {"condition": body.condition.model_dump()}
        client = request.client.host if request.client else None
        stored = await asyncio.to_thread(
            update_trial, state(request).factory, trial_id, changes, user=user, client=client
        )
        out["condition"], out["condition_label"] = stored["condition"], stored["condition_label"]
    return out


@router.post("/sessions/{session_id}/close")
async def close_session(request: Request, session_id: int, user: LoggedInUser) -> dict:
    st = state(request)
    eng = _engine(request, session_id)
    await eng.close()
    st.sessions.pop(session_id, None)

    def mark() -> None:
        with unit_of_work(st.factory) as s:
            SessionRepo(s).update(session_id, state="closed")

    await asyncio.to_thread(mark)
    await asyncio.to_thread(audit, request, user, "session.close", "session", session_id)
    return {"state": "closed"}


def _trial_session(request: Request, trial_id: int) -> int:
    with unit_of_work(state(request).read_factory) as s:
        return TrialRepo(s).require(trial_id).session_id


@router.post("/trials/{trial_id}/stop")
async def stop_trial(request: Request, trial_id: int, user: LoggedInUser) -> dict:
    session_id = await asyncio.to_thread(_trial_session, request, trial_id)
    eng = _engine(request, session_id)
    if eng.trial_id == trial_id and not getattr(eng, "alive", True):
        # its process ended (killed, crashed, frozen): the walk is kept, say how (N6)
        raise Conflict(f"trial {trial_id} is no longer recording: {eng.detail}")
    if eng.trial_id != trial_id or eng.state != "recording":
        raise Conflict(f"trial {trial_id} is not recording")
    await eng.stop_trial()
    return {"id": trial_id, "state": "stopped", "detail": eng.detail}


@router.get("/trials/{trial_id}/analysis")
def trial_analysis(request: Request, trial_id: int, user: LoggedInUser) -> dict:
    """The trial's analysis: ``summary.json`` of ``gaitdash analyze`` plus the cycle curves."""
    st = state(request)
    with unit_of_work(st.read_factory) as s:
        trial = TrialRepo(s).require(trial_id)
        a = AnalysisRepo(s).latest_for_trial(trial_id)
        state_ = trial.state
        problem = trial.analysis_problem
        cal_record = next(
            (
                c
                for c in session_calibrations(s, trial.session_id)
                if c["id"] == trial.calibration_id
            ),
            None,
        )
    if a is None:
        if problem is not None:  # it failed before: say why; "Analyse again" retries
            raise AnalysisFailed(problem)
        if state_ in ("stopped", "interrupted"):
            SessionStore(st.factory, user.id, user.username).analyse_trial(trial_id)
            with unit_of_work(st.read_factory) as s:
                a = AnalysisRepo(s).latest_for_trial(trial_id)
        else:
            raise Conflict("the trial is still recording; stop it to analyse it")
    if a is None:  # analyse_trial stores one or raises; a concurrent delete could remove it
        raise NotFound(f"trial {trial_id} has no analysis")
    audit(request, user, "trial.analysis.read", "trial", trial_id)
    # the stored summary in today's shape (an old one gains the spatiotemporal map)
    out = {**a.summary, **AnalysisSummary.from_dict(a.summary).to_dict()}
    out["curves"] = a.curves
    out["trial_id"] = trial_id
    #: the stored calibration the trial used, with its number in the session and decision
    out["calibration_record"] = cal_record
    out["software_version"] = a.software_version
    return out


@router.post("/trials/{trial_id}/analysis")
def analyse_again(request: Request, trial_id: int, user: LoggedInUser) -> dict:
    """Analyse a stopped walk again from its stored samples ("Analyse again"), keeping its
    swap correction and, while it still fits, the clinician's choice of cycles; stored as
    the latest analysis (earlier ones are kept). Audited; 422 in words if it fails again."""
    st = state(request)
    with unit_of_work(st.read_factory) as s:
        if TrialRepo(s).require(trial_id).state == "recording":
            raise Conflict("the walk is still recording; stop it to analyse it")
        latest = AnalysisRepo(s).latest_for_trial(trial_id)
        choice = ((latest.settings or {}).get("clinician_choice") or None) if latest else None
    store = SessionStore(st.factory, user.id, user.username)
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
        audit(request, user, "trial.analysis.run", "trial", trial_id, {"outcome": outcome})
    return trial_analysis(request, trial_id, user)


class CycleChoice(BaseModel):
    """One flag per candidate cycle and side (the order of ``cycle_list``); False excludes."""

    model_config = ConfigDict(extra="forbid", strict=True)  # "yes" or 1 is not a flag
    keep: dict[Literal["right", "left"], list[bool]]


@router.post("/trials/{trial_id}/cycles")
def choose_cycles(request: Request, trial_id: int, body: CycleChoice, user: LoggedInUser) -> dict:
    """Re-analyse a stopped trial with the clinician's choice of cycles; stored as the latest
    analysis (earlier analyses are kept)."""
    st = state(request)
    with unit_of_work(st.read_factory) as s:
        if TrialRepo(s).require(trial_id).state == "recording":
            raise Conflict("the trial is still recording; stop it first")
    keep: dict[str, list[bool]] = dict(body.keep.items())
    SessionStore(st.factory, user.id, user.username).analyse_trial(trial_id, keep)
    audit(
        request,
        user,
        "trial.cycles.choose",
        "trial",
        trial_id,
        {side: sum(not k for k in flags) for side, flags in body.keep.items()},
    )
    return trial_analysis(request, trial_id, user)


class SwapRequest(BaseModel):
    """Pairs of sensor labels whose samples to exchange, on top of the trial's current
    correction; ``reset`` first returns to the samples as recorded."""

    model_config = ConfigDict(extra="forbid", strict=True)  # "reset": "yes" is refused
    pairs: list[list[str]] = []
    reset: bool = False


@router.post("/trials/{trial_id}/swap")
def swap_sensors(request: Request, trial_id: int, body: SwapRequest, user: LoggedInUser) -> dict:
    """ "Swap and recompute": re-analyse a stopped trial with pairs of sensors exchanged.

    The stored samples are untouched: the swap is kept as the analysis's ``sensor_map``
    ({label: recorded sensor}), applied to the calibration's and the trial's samples alike
    on every read, so the offsets are recomputed for each sensor's real segment. The new
    analysis is the latest; the earlier ones are kept; the change is audited.
    """
    st = state(request)
    with unit_of_work(st.read_factory) as s:
        if TrialRepo(s).require(trial_id).state == "recording":
            raise Conflict("the trial is still recording; stop it first")
        before = stored_sensor_map(AnalysisRepo(s).latest_for_trial(trial_id))
    if not body.pairs and not body.reset:
        raise InvalidInput("name at least one pair of sensors to swap, or reset")
    summary = SessionStore(st.factory, user.id, user.username).analyse_trial(
        trial_id, swap=body.pairs, reset_swaps=body.reset
    )
    audit(
        request,
        user,
        "trial.sensors.swap",
        "trial",
        trial_id,
        {
            "pairs": body.pairs,
            "reset": body.reset,
            "sensor_map_before": before,
            "sensor_map": summary.get("sensor_swaps", {}).get("applied", {}),
        },
    )
    return trial_analysis(request, trial_id, user)


@router.get("/trials/{trial_id}/recording.csv")
async def trial_recording(request: Request, trial_id: int, user: LoggedInUser) -> Response:
    """Calibration window then the trial's samples, t = 0 at the window's start (contract CSV)."""
    st = state(request)
    exp = await asyncio.to_thread(trial_export_recording_csv, st.read_factory, trial_id)
    await asyncio.to_thread(
        audit, request, user, "trial.export", "trial", trial_id, {"format": "recording.csv"}
    )
    return Response(
        exp.data,
        media_type="text/csv",
        headers={"Content-Disposition": f'attachment; filename="{exp.filename}"'},
    )


@router.post("/sessions/{session_id}/trials/import", status_code=201)
async def import_trial(
    request: Request,
    user: LoggedInUser,
    session_id: int,
    file: UploadFile,
    calibration: str = "0:5",
) -> dict:
    """Upload a recording CSV as a trial: its calibration window is stored as a calibration."""
    st = state(request)
    data = await file.read()
    rec = await asyncio.to_thread(read_uploaded_recording, data, st.settings.max_inflated_bytes)
    try:
        a, b = (float(x) for x in calibration.split(":"))
    except ValueError:
        raise InvalidInput("calibration must look like START:END in seconds") from None

    out = await asyncio.to_thread(
        SessionStore(st.factory, user.id, user.username).import_recording, session_id, rec, (a, b)
    )
    # when the file says it was recorded (its started_at is the upload): issue 18 §3
    when = recorded_at(rec.metadata, st.settings.clinic_zone())
    if when is not None:

        def note_recorded_at() -> None:
            with unit_of_work(st.factory) as s:
                TrialRepo(s).require(out["id"]).recorded_at = when

        await asyncio.to_thread(note_recorded_at)
    out["recorded_at"] = when.isoformat() if when is not None else None

    def walk_number() -> int:
        with unit_of_work(st.read_factory) as s:
            ids = [t.id for t in TrialRepo(s).list_for_session(session_id)]
        return ids.index(out["id"]) + 1

    # its place in the session: "stored as walk 3" (the one name of a walk, issue 18 §3)
    out["number"] = await asyncio.to_thread(walk_number)
    await asyncio.to_thread(
        audit,
        request,
        user,
        "trial.import",
        "trial",
        out["id"],
        {"session_id": session_id, "filename": (file.filename or "")[:100]},
    )
    return out


#: how often (s) an open live view checks that its login still holds
LIVE_RECHECK_S = 3.0
#: the longest message a viewer may send on the live socket (characters)
LIVE_MESSAGE_CHARS = 4096


@router.websocket("/sessions/{session_id}/live")
async def live_ws(ws: WebSocket, session_id: int, token: str | None = None):
    """Live angles, sensor status and state changes; token as ``?token=`` or the cookie."""
    try:
        tok = token or ws.cookies.get("gaitdash_session")
        if not websocket_origin_ok(ws, via_cookie=token is None):
            raise Forbidden("this page's origin may not open the live view")
        await asyncio.to_thread(authenticate, ws, tok, False, "GET")
        eng = _engine(ws, session_id)
    except Exception as exc:  # refuse the socket with the reason
        await ws.close(
            code=4403
            if isinstance(exc, Forbidden)
            else 4401
            if "log in" in str(exc) or "credentials" in str(exc)
            else 4404,
            reason=str(exc)[:120],
        )
        return
    await ws.accept()
    viewer = eng.hub.subscribe()
    snap = eng.snapshot()

    def cals() -> list[dict]:
        with unit_of_work(ws.app.state.gaitdash.read_factory) as s:
            return session_calibrations(s, session_id)

    await ws.send_json(
        live.state_message(
            snap["state"],
            snap["detail"],
            snap["trial_id"],
            _with_decision(snap["calibration"], await asyncio.to_thread(cals)),
            trial_started_at=snap.get("trial_started_at"),
            sensor_swaps=snap.get("sensor_swaps"),
        )
    )

    async def pump():
        while True:
            await ws.send_text(await viewer.queue.get())  # JSON text, serialised once

    async def still_logged_in():
        """Every few seconds: the token still holds (a logout or a disabled account ends
        the live view too, issue 22 N12)."""
        while True:
            await asyncio.sleep(LIVE_RECHECK_S)
            try:
                await asyncio.to_thread(authenticate, ws, tok, False, "GET")
            except Exception:
                await ws.close(code=4401, reason="logged out: log in again to watch")
                return

    sender = asyncio.create_task(pump())
    checker = asyncio.create_task(still_logged_in())
    try:
        while True:
            msg = await ws.receive()
            if msg["type"] == "websocket.disconnect":
                break
            text = msg.get("text")
            if text is None:  # a binary frame: said in words, never a traceback (N15)
                await ws.send_json(live.error_message("send JSON text, not binary messages"))
                continue
            if len(text) > LIVE_MESSAGE_CHARS:
                await ws.send_json(live.error_message("message too long"))
                continue
            try:
                live.parse_client_message(json.loads(text))
                await ws.send_json({"type": "pong"})
            except (ValueError, RecursionError) as exc:  # JSONDecodeError is a ValueError
                why = "nested too deeply" if isinstance(exc, RecursionError) else str(exc)
                await ws.send_json(live.error_message(why))
    except (WebSocketDisconnect, RuntimeError):  # RuntimeError: closed by the check above
        pass
    finally:
        sender.cancel()
        checker.cancel()
        eng.hub.unsubscribe(viewer)
