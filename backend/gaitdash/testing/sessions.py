"""A real server's API driven as the clinician drives it: log in as an administrator,
accept a live session's calibration."""

from __future__ import annotations

from typing import Any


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
