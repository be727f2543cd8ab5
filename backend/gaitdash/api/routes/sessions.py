"""Sessions, calibration, trials, exports and the live WebSocket."""

from __future__ import annotations

import asyncio
import datetime as dt
import json

from fastapi import APIRouter, Request, UploadFile, WebSocket, WebSocketDisconnect
from fastapi.responses import Response

from ...core.calibration import CALIBRATION_WINDOW_S
from ...devices.registry import (
    available_drivers,
    create_device,
    driver_class,
    list_serial_ports,
)
from ...services import live, sessions
from ...services.acquisition import SessionEngine
from ...services.errors import Conflict, Forbidden, InvalidInput, TooManySessions
from ...services.reports.audited import trial_recording_csv
from ...services.session_pool import update_trial
from ...services.session_process import open_session
from ..deps import LoggedInUser, authenticate, client_of, state, websocket_origin_ok
from ..device_options import server_device_options
from ..schemas import (
    CalibrationOut,
    CalibrationStartedOut,
    CycleChoice,
    DecisionIn,
    DevicesOut,
    SessionClosedOut,
    SessionCreatedOut,
    SessionDetailOut,
    SessionIn,
    SwapRequest,
    TrialAnalysisOut,
    TrialImportedOut,
    TrialStartedOut,
    TrialStartIn,
    TrialStoppedOut,
)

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


@router.get("/devices", response_model=DevicesOut)
def devices(user: LoggedInUser) -> dict:
    """Available drivers and the serial ports this machine sees."""
    return {"drivers": available_drivers(), "serial_ports": list_serial_ports()}


@router.post("/patients/{patient_id}/sessions", response_model=SessionCreatedOut, status_code=201)
async def create_session(
    request: Request, patient_id: int, body: SessionIn, user: LoggedInUser
) -> dict:
    st = state(request)
    # the cap first: a refused session leaves no row and no process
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
    # off the event loop: a replay parses its whole file (bad options -> DeviceConfigError)
    device = await asyncio.to_thread(lambda: create_device(driver, **options))

    session_id = await asyncio.to_thread(
        lambda: sessions.create_session(
            st.factory,
            patient_id,
            driver,
            options,
            sensor_placement=body.sensor_placement,
            notes=body.notes,
            user=user,
            client=client_of(request),
        )
    )
    engine = open_session(st.settings, st.factory, session_id, driver, options, device, user)
    await engine.start()
    st.sessions[session_id] = engine
    return {"id": session_id, "state": engine.state, "sensors": engine.sensors}


@router.get("/sessions/{session_id}", response_model=SessionDetailOut)
async def get_session(request: Request, session_id: int, user: LoggedInUser) -> dict:
    st = state(request)
    out = await asyncio.to_thread(
        lambda: sessions.read_session(st.factory, session_id, user=user, client=client_of(request))
    )
    eng = st.sessions.get(session_id)
    if eng is not None:
        snap = eng.snapshot()
        snap["calibration"] = sessions.with_decision(snap["calibration"], out["calibrations"])
        out["state"] = snap["state"]
        out["live"] = snap
        out["sensors"] = eng.sensors
        out["calibration"] = snap["calibration"]
        # the page's trial timer runs on the server's clock (live.trial_started_at)
        out["server_time"] = dt.datetime.now(dt.UTC).isoformat()
    return out


@router.post(
    "/sessions/{session_id}/calibration", response_model=CalibrationStartedOut, status_code=202
)
async def calibrate(request: Request, session_id: int, user: LoggedInUser) -> dict:
    eng = _engine(request, session_id)
    await eng.calibrate()
    return {"state": eng.state, "detail": eng.detail, "duration_s": CALIBRATION_WINDOW_S}


@router.post(
    "/sessions/{session_id}/calibrations/{calibration_id}/decision", response_model=CalibrationOut
)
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
    out = await asyncio.to_thread(
        lambda: sessions.decide_calibration(
            st.factory,
            session_id,
            calibration_id,
            body.accept,
            body.reason,
            user=user,
            client=client_of(request),
        )
    )
    eng = st.sessions.get(session_id)
    if eng is not None:  # every viewer of the live session follows
        decision = {k: out[k] for k in sessions.DECISION_KEYS}
        eng.hub.publish(live.decision_message(calibration_id, decision))
    return out


@router.post("/sessions/{session_id}/trials", response_model=TrialStartedOut, status_code=201)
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
        sessions.accepted_calibration,
        state(request).read_factory,
        session_id,
        eng.calibration_summary,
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
        client = client_of(request)
        stored = await asyncio.to_thread(
            update_trial, state(request).factory, trial_id, changes, user=user, client=client
        )
        out["condition"], out["condition_label"] = stored["condition"], stored["condition_label"]
    return out


@router.post("/sessions/{session_id}/close", response_model=SessionClosedOut)
async def close_session(request: Request, session_id: int, user: LoggedInUser) -> dict:
    st = state(request)
    eng = _engine(request, session_id)
    await eng.close()
    st.sessions.pop(session_id, None)
    await asyncio.to_thread(
        lambda: sessions.mark_closed(st.factory, session_id, user=user, client=client_of(request))
    )
    return {"state": "closed"}


@router.post("/trials/{trial_id}/stop", response_model=TrialStoppedOut)
async def stop_trial(request: Request, trial_id: int, user: LoggedInUser) -> dict:
    session_id = await asyncio.to_thread(
        sessions.trial_session_id, state(request).read_factory, trial_id
    )
    eng = _engine(request, session_id)
    if eng.trial_id == trial_id and not getattr(eng, "alive", True):
        # its process ended (killed, crashed, frozen): the walk is kept, say how
        raise Conflict(f"trial {trial_id} is no longer recording: {eng.detail}")
    if eng.trial_id != trial_id or eng.state != "recording":
        raise Conflict(f"trial {trial_id} is not recording")
    await eng.stop_trial()
    return {"id": trial_id, "state": "stopped", "detail": eng.detail}


@router.get("/trials/{trial_id}/analysis", response_model=TrialAnalysisOut)
def trial_analysis(request: Request, trial_id: int, user: LoggedInUser) -> dict:
    """The trial's analysis: ``summary.json`` of ``gaitdash analyze`` plus the cycle curves."""
    st = state(request)
    return sessions.trial_analysis(
        st.read_factory, st.factory, trial_id, user=user, client=client_of(request)
    )


@router.post("/trials/{trial_id}/analysis", response_model=TrialAnalysisOut)
def analyse_again(request: Request, trial_id: int, user: LoggedInUser) -> dict:
    """Analyse a stopped walk again from its stored samples ("Analyse again"), keeping its
    swap correction and, while it still fits, the clinician's choice of cycles; stored as
    the latest analysis (earlier ones are kept). Audited; 422 in words if it fails again."""
    st = state(request)
    return sessions.analyse_again(
        st.read_factory, st.factory, trial_id, user=user, client=client_of(request)
    )


@router.post("/trials/{trial_id}/cycles", response_model=TrialAnalysisOut)
def choose_cycles(request: Request, trial_id: int, body: CycleChoice, user: LoggedInUser) -> dict:
    """Re-analyse a stopped trial with the clinician's choice of cycles; stored as the latest
    analysis (earlier analyses are kept)."""
    st = state(request)
    keep: dict[str, list[bool]] = dict(body.keep.items())
    return sessions.choose_cycles(
        st.read_factory, st.factory, trial_id, keep, user=user, client=client_of(request)
    )


@router.post("/trials/{trial_id}/swap", response_model=TrialAnalysisOut)
def swap_sensors(request: Request, trial_id: int, body: SwapRequest, user: LoggedInUser) -> dict:
    """ "Swap and recompute": re-analyse a stopped trial with pairs of sensors exchanged.

    The stored samples are untouched: the swap is kept as the analysis's ``sensor_map``
    ({label: recorded sensor}), applied to the calibration's and the trial's samples alike
    on every read, so the offsets are recomputed for each sensor's real segment. The new
    analysis is the latest; the earlier ones are kept; the change is audited.
    """
    st = state(request)
    return sessions.swap_sensors(
        st.read_factory,
        st.factory,
        trial_id,
        body.pairs,
        body.reset,
        user=user,
        client=client_of(request),
    )


@router.get("/trials/{trial_id}/recording.csv", response_model=None)
async def trial_recording(request: Request, trial_id: int, user: LoggedInUser) -> Response:
    """Calibration window then the trial's samples, t = 0 at the window's start (contract CSV)."""
    st = state(request)
    exp = await asyncio.to_thread(
        lambda: trial_recording_csv(
            st.read_factory, st.factory, trial_id, user=user, client=client_of(request)
        )
    )
    return Response(
        exp.data,
        media_type="text/csv",
        headers={"Content-Disposition": f'attachment; filename="{exp.filename}"'},
    )


@router.post(
    "/sessions/{session_id}/trials/import", response_model=TrialImportedOut, status_code=201
)
async def import_trial(
    request: Request,
    user: LoggedInUser,
    session_id: int,
    file: UploadFile,
    calibration: str = f"0:{CALIBRATION_WINDOW_S:g}",
) -> dict:
    """Upload a recording CSV as a trial: its calibration window is stored as a calibration."""
    st = state(request)
    data = await file.read()
    return await asyncio.to_thread(
        lambda: sessions.import_trial(
            st.factory,
            session_id,
            data,
            calibration,
            max_inflated_bytes=st.settings.max_inflated_bytes,
            zone=st.settings.clinic_zone(),
            filename=file.filename or "",
            user=user,
            client=client_of(request),
        )
    )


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

    await ws.send_json(
        live.state_message(
            snap["state"],
            snap["detail"],
            snap["trial_id"],
            sessions.with_decision(
                snap["calibration"],
                await asyncio.to_thread(
                    sessions.session_calibrations, ws.app.state.gaitdash.read_factory, session_id
                ),
            ),
            trial_started_at=snap.get("trial_started_at"),
            sensor_swaps=snap.get("sensor_swaps"),
        )
    )

    async def pump():
        while True:
            await ws.send_text(await viewer.queue.get())  # JSON text, serialised once

    async def still_logged_in():
        """Every few seconds: the token still holds (a logout or a disabled account ends
        the live view too, with close code 4401)."""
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
            if text is None:  # a binary frame: said in words, never a traceback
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
