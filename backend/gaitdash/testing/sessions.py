"""A real server's API driven as the clinician drives it: log in as an administrator, open
a live session, wait for its state, calibrate it and accept its calibration."""

from __future__ import annotations

import time
from typing import Any

#: the first administrator :func:`login` sets up on a new server (user name, password)
ADMIN = ("admin", "long password")


def login(c: Any, first: bool = True, user: tuple[str, str] = ADMIN) -> tuple[dict, str]:
    """Log ``user`` in through ``POST /api/auth/token`` (``c``: an httpx or TestClient
    client); with ``first``, set the account up first through the first-run set-up (which
    must answer 201: the server has no account yet). Returns (the ``Authorization`` header
    to send, the bearer token itself)."""
    if first:
        r = c.post("/api/auth/setup", json={"username": user[0], "password": user[1]})
        if r.status_code != 201:
            raise AssertionError(f"first-run set-up refused: {r.status_code} {r.text}")
    r = c.post("/api/auth/token", data={"username": user[0], "password": user[1]})
    r.raise_for_status()
    token = r.json()["access_token"]
    return {"Authorization": f"Bearer {token}"}, token


def open_session(
    c: Any, device: dict, headers: dict | None = None, patient: str = "Walker"
) -> dict:
    """A new patient named ``patient`` and a live session of ``device`` (the request's
    ``device`` object) for it (AssertionError unless both are created). Returns the
    session as ``POST /api/patients/{id}/sessions`` answers it."""
    r = c.post("/api/patients", json={"name": patient}, headers=headers)
    if r.status_code != 201:
        raise AssertionError(f"patient not created: {r.status_code} {r.text}")
    r = c.post(f"/api/patients/{r.json()['id']}/sessions", json={"device": device}, headers=headers)
    if r.status_code != 201:
        raise AssertionError(f"session not opened: {r.status_code} {r.text}")
    return r.json()


def wait_state(
    c: Any, sid: int, states: tuple[str, ...], headers: dict | None = None, timeout: float = 15
) -> dict:
    """Poll ``GET /api/sessions/{sid}`` every 0.2 s until its ``state`` is one of ``states``
    (``timeout`` in seconds; AssertionError after it). Returns the session."""
    deadline = time.time() + timeout
    while True:
        st = c.get(f"/api/sessions/{sid}", headers=headers).json()
        if st["state"] in states:
            return st
        if time.time() >= deadline:
            raise AssertionError(f"session never reached {states}: {st}")
        time.sleep(0.2)


def accept_calibration(c: Any, sid: int, headers: dict | None = None) -> dict:
    """Accept the live calibration of session ``sid`` (``c``: an httpx or TestClient client)
    through ``POST /api/sessions/{sid}/calibrations/{cid}/decision``; a trial may then start.
    Returns the stored calibration."""
    live = c.get(f"/api/sessions/{sid}", headers=headers).json()["live"]
    cal_id = live["calibration"]["id"]
    r = c.post(
        f"/api/sessions/{sid}/calibrations/{cal_id}/decision",
        json={"accept": True},
        headers=headers,
    )
    r.raise_for_status()
    return r.json()


def calibrate(c: Any, sid: int, headers: dict | None = None, timeout: float = 15) -> dict:
    """Calibrate live session ``sid`` as the clinician does: start the calibration, wait
    up to ``timeout`` seconds for its check (AssertionError with the session's words unless
    it passed), and accept it (:func:`accept_calibration`); a trial may then start.
    Returns the stored calibration."""
    r = c.post(f"/api/sessions/{sid}/calibration", headers=headers)
    if r.status_code != 202:
        raise AssertionError(f"calibration not started: {r.status_code} {r.text}")
    st = wait_state(c, sid, ("calibrated", "calibration_failed"), headers, timeout)
    if st["state"] != "calibrated":
        raise AssertionError(f"calibration failed: {st['live']['detail']}")
    return accept_calibration(c, sid, headers)


#: administrators own_admin made in this process (any of them can make the next one)
_ADMINS: list[tuple[str, str]] = []


def own_admin(server: Any, user: tuple[str, str], first_admins=()) -> Any:
    """An ``httpx.Client`` logged in (bearer token) as an administrator ``user`` of a test
    file's own (``server``: anything with a ``url``, e.g. a :class:`~.procs.Server`): the
    first-run set-up makes it when no account exists yet, else one of ``first_admins``
    (accounts other test files set up first) or of the administrators made here before
    creates it, so the test files may run in any order."""
    import httpx

    c = httpx.Client(base_url=server.url, timeout=120)
    if c.get("/api/auth/setup").json()["needs_setup"]:
        c.post("/api/auth/setup", json={"username": user[0], "password": user[1]})
    for name, password in [*first_admins, *_ADMINS]:
        tok = c.post("/api/auth/token", data={"username": name, "password": password})
        if tok.status_code == 200:
            c.headers["Authorization"] = f"Bearer {tok.json()['access_token']}"
            c.post("/api/users", json={"username": user[0], "password": user[1], "role": "admin"})
            break
    tok = c.post("/api/auth/token", data={"username": user[0], "password": user[1]})
    tok.raise_for_status()
    c.headers["Authorization"] = f"Bearer {tok.json()['access_token']}"
    if user not in _ADMINS:
        _ADMINS.append(user)
    return c
