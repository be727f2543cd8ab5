"""Sessions, calibration, trials, exports and the live WebSocket."""

from __future__ import annotations

import asyncio
import json
from typing import Literal

from fastapi import APIRouter, Depends, Request, UploadFile, WebSocket, WebSocketDisconnect
from fastapi.responses import Response
from pydantic import BaseModel, ConfigDict

from ... import __version__
from ...core.summary import AnalysisSummary
from ...devices.registry import available_drivers, create_device, list_serial_ports
from ...services import live
from ...services.acquisition import SessionEngine
from ...services.analysis import combined_recording, read_uploaded_recording, recording_csv_bytes
from ...services.errors import Conflict, Forbidden, InvalidInput, NotFound
from ...services.session_process import open_session
from ...services.store import SessionStore
from ...storage.db import unit_of_work
from ...storage.repositories import (
    AnalysisRepo,
    CalibrationRepo,
    PatientRepo,
    SessionRepo,
    TrialRepo,
)
from ..deps import CurrentUser, audit, authenticate, current_user, state, websocket_origin_ok
from ..device_options import server_device_options
from ..schemas import SessionIn

router = APIRouter(prefix="/api", tags=["sessions"])


def _engine(request_or_ws, session_id: int) -> SessionEngine:
    eng = request_or_ws.app.state.gaitdash.sessions.get(session_id)
    if eng is None:
        raise Conflict(
            "this session's device is not connected (sessions are live only while "
            "the server runs): start a new session"
        )
    return eng


@router.get("/devices")
def devices(user: CurrentUser = Depends(current_user)) -> dict:
    """Available drivers and the serial ports this machine sees."""
    return {"drivers": available_drivers(), "serial_ports": list_serial_ports()}


@router.post("/patients/{patient_id}/sessions", status_code=201)
async def create_session(
    request: Request, patient_id: int, body: SessionIn, user: CurrentUser = Depends(current_user)
) -> dict:
    st = state(request)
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


def _session_dict(s, session_id: int) -> dict:
    sess = SessionRepo(s).require(session_id)
    trials = TrialRepo(s).list_for_session(session_id)
    cals = CalibrationRepo(s).list_for_session(session_id)
    return {
        "id": sess.id,
        "patient_id": sess.patient_id,
        "state": sess.state,
        "started_at": sess.started_at.isoformat() if sess.started_at else None,
        "device": {"driver": sess.device_driver, **(sess.device_options or {})},
        "sensor_placement": sess.sensor_placement,
        "notes": sess.notes,
        "trials": [
            {
                "id": t.id,
                "state": t.state,
                "n_samples": t.n_samples,
                "started_at": t.started_at.isoformat() if t.started_at else None,
                "stopped_at": t.stopped_at.isoformat() if t.stopped_at else None,
            }
            for t in trials
        ],
        "calibrations": [
            {
                "id": c.id,
                "verdict": c.verdict,
                "reason": c.reason,
                "spread_deg": c.spread_deg,
                "pelvis_tilt_deg": c.pelvis_tilt_deg,
            }
            for c in cals
        ],
    }


@router.get("/sessions/{session_id}")
async def get_session(
    request: Request, session_id: int, user: CurrentUser = Depends(current_user)
) -> dict:
    st = state(request)

    def read() -> dict:
        with unit_of_work(st.read_factory) as s:
            return _session_dict(s, session_id)

    out = await asyncio.to_thread(read)
    eng = st.sessions.get(session_id)
    if eng is not None:
        snap = eng.snapshot()
        out["state"] = snap["state"]
        out["live"] = snap
        out["sensors"] = eng.sensors
        out["calibration"] = snap["calibration"]
    await asyncio.to_thread(audit, request, user, "session.read", "session", session_id)
    return out


@router.post("/sessions/{session_id}/calibration", status_code=202)
async def calibrate(
    request: Request, session_id: int, user: CurrentUser = Depends(current_user)
) -> dict:
    eng = _engine(request, session_id)
    await eng.calibrate()
    return {"state": eng.state, "detail": eng.detail, "duration_s": 5.0}


@router.post("/sessions/{session_id}/trials", status_code=201)
async def start_trial(
    request: Request, session_id: int, user: CurrentUser = Depends(current_user)
) -> dict:
    eng = _engine(request, session_id)
    trial_id = await eng.start_trial()
    return {"id": trial_id, "state": "recording"}


@router.post("/sessions/{session_id}/close")
async def close_session(
    request: Request, session_id: int, user: CurrentUser = Depends(current_user)
) -> dict:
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
async def stop_trial(
    request: Request, trial_id: int, user: CurrentUser = Depends(current_user)
) -> dict:
    session_id = await asyncio.to_thread(_trial_session, request, trial_id)
    eng = _engine(request, session_id)
    if eng.trial_id != trial_id or eng.state != "recording":
        raise Conflict(f"trial {trial_id} is not recording")
    await eng.stop_trial()
    return {"id": trial_id, "state": "stopped", "detail": eng.detail}


@router.get("/trials/{trial_id}/analysis")
def trial_analysis(
    request: Request, trial_id: int, user: CurrentUser = Depends(current_user)
) -> dict:
    """The trial's analysis: ``summary.json`` of ``gaitdash analyze`` plus the cycle curves."""
    st = state(request)
    with unit_of_work(st.read_factory) as s:
        trial = TrialRepo(s).require(trial_id)
        a = AnalysisRepo(s).latest_for_trial(trial_id)
        state_ = trial.state
    if a is None:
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
    out["software_version"] = a.software_version
    return out


class CycleChoice(BaseModel):
    """One flag per candidate cycle and side (the order of ``cycle_list``); False excludes."""

    model_config = ConfigDict(extra="forbid", strict=True)  # "yes" or 1 is not a flag
    keep: dict[Literal["right", "left"], list[bool]]


@router.post("/trials/{trial_id}/cycles")
def choose_cycles(
    request: Request, trial_id: int, body: CycleChoice, user: CurrentUser = Depends(current_user)
) -> dict:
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


@router.get("/trials/{trial_id}/recording.csv")
def trial_recording(
    request: Request, trial_id: int, user: CurrentUser = Depends(current_user)
) -> Response:
    """Calibration window then the trial's samples, t = 0 at the window's start (contract CSV)."""
    st = state(request)
    with unit_of_work(st.read_factory) as s:
        trial = TrialRepo(s).require(trial_id)
        if trial.calibration_id is None:
            raise NotFound("this trial has no calibration to export with it")
        sensors = list(trial.sensors)
        cal = CalibrationRepo(s).load_samples(trial.calibration_id)
        samples = TrialRepo(s).load_samples(trial_id)
    rec, window = combined_recording(cal, samples, sensors)
    data = recording_csv_bytes(
        rec,
        {
            "trial_id": trial_id,
            "calibration_window_s": f"{window[0]:g}:{window[1]:.3f}",
            "exported_by": f"gaitdash {__version__}",
        },
    )
    audit(request, user, "trial.export", "trial", trial_id, {"format": "recording.csv"})
    return Response(
        data,
        media_type="text/csv",
        headers={"Content-Disposition": f'attachment; filename="trial-{trial_id}.csv"'},
    )


@router.post("/sessions/{session_id}/trials/import", status_code=201)
async def import_trial(
    request: Request,
    session_id: int,
    file: UploadFile,
    calibration: str = "0:5",
    user: CurrentUser = Depends(current_user),
) -> dict:
    """Upload a recording CSV as a trial: its calibration window is stored as a calibration."""
    st = state(request)
    data = await file.read()
    rec = await asyncio.to_thread(read_uploaded_recording, data, st.settings.max_inflated_bytes)
    try:
        a, b = (float(x) for x in calibration.split(":"))
    except ValueError:
        raise InvalidInput("calibration must look like START:END in seconds") from None

    def store() -> dict:
        import numpy as np

        from ...core.analysis import AnalysisSettings, analyze
        from ...services.analysis import curves_payload

        result = analyze(rec, AnalysisSettings(calibration_window_s=(a, b)))  # checks first
        t = rec.time_s
        cal_mask = (t >= t[0] + a) & (t <= t[0] + b)
        with unit_of_work(st.factory) as s:
            SessionRepo(s).require(session_id)
            cal = result.calibration
            c = CalibrationRepo(s).create(
                session_id,
                window_start_s=float(t[cal_mask][0]),
                window_end_s=float(t[cal_mask][-1]),
                offsets={
                    k: [float(x) for x in v.as_quat(scalar_first=True)]
                    for k, v in cal.offsets.items()
                },
                spread_deg=cal.spread_deg,
                verdict="accepted",
                pelvis_tilt_deg=cal.pelvis_tilt_deg,
            )
            CalibrationRepo(s).append_chunk(
                c.id, 0, t[cal_mask], {k: v[cal_mask] for k, v in rec.quaternions.items()}
            )
            trial = TrialRepo(s).create(
                session_id,
                sensors=rec.sensors,
                sample_rate_hz=rec.sample_rate_hz,
                calibration_id=c.id,
            )
            rest = t > t[cal_mask][-1]
            n = int(rest.sum())
            for seq, start in enumerate(range(0, n, 10_000)):
                idx = np.flatnonzero(rest)[start : start + 10_000]
                TrialRepo(s).append_chunk(
                    trial.id, seq, t[idx], {k: v[idx] for k, v in rec.quaternions.items()}
                )
            TrialRepo(s).stop(trial.id)
            AnalysisRepo(s).create(
                trial.id,
                settings={"calibration_window_s": [a, b]},
                summary=result.summary().to_dict(),
                curves=curves_payload(result),
                software_version=__version__,
            )
            return {"id": trial.id, "state": "stopped", "n_samples": n, "calibration_id": c.id}

    out = await asyncio.to_thread(store)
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
    await ws.send_json(
        live.state_message(eng.state, eng.detail, eng.trial_id, eng.calibration_summary)
    )

    async def pump():
        while True:
            await ws.send_text(await viewer.queue.get())  # JSON text, serialised once

    sender = asyncio.create_task(pump())
    try:
        while True:
            text = await ws.receive_text()
            try:
                live.parse_client_message(json.loads(text))
                await ws.send_json({"type": "pong"})
            except (ValueError, json.JSONDecodeError) as exc:
                await ws.send_json(live.error_message(str(exc)))
    except WebSocketDisconnect:
        pass
    finally:
        sender.cancel()
        eng.hub.unsubscribe(viewer)
