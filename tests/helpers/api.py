"""The in-process API tests' helpers (the ``client`` fixture of ``tests/server/conftest.py``,
FastAPI's TestClient on a database of the test's own): an administrator's header, a
simulator session, its calibration checked, a refusal's shape and words (exact, or any case
with ``error_answer``)."""

from __future__ import annotations

from gaitdash.testing.sessions import open_session, wait_state


def admin_header(c) -> dict:
    """Set up the administrator ann and log in: the bearer header."""
    c.post("/api/auth/setup", json={"username": "ann", "password": "correct horse"})
    tok = c.post("/api/auth/token", data={"username": "ann", "password": "correct horse"})
    return {"Authorization": f"Bearer {tok.json()['access_token']}"}


def simulator_session(c, h) -> int:
    """A new patient's simulator session: its id."""
    return open_session(c, {"driver": "simulator"}, h, patient="Decided")["id"]


def calibrated(c, h, sid: int) -> dict:
    """Calibrate session ``sid`` and wait (up to 60 s) for a passed check: the session."""
    assert c.post(f"/api/sessions/{sid}/calibration", headers=h).status_code == 202
    st = wait_state(c, sid, ("calibrated", "calibration_failed"), h, timeout=60)
    assert st["state"] == "calibrated", st["live"]["detail"]
    return st


def refused(r, status: int, *words: str) -> None:
    """``r`` is the one error shape with ``status``, its detail saying each of ``words``."""
    assert r.status_code == status, r.text
    assert set(r.json()) == {"error", "detail"}
    for w in words:
        assert w in r.json()["detail"], r.json()


def first_admin(c, name="admin", password="correct horse") -> dict:
    """Set up the first administrator (must be the first: 201) and log in: the bearer
    header."""
    assert (
        c.post("/api/auth/setup", json={"username": name, "password": password}).status_code == 201
    )
    tok = c.post("/api/auth/token", data={"username": name, "password": password}).json()
    return {"Authorization": f"Bearer {tok['access_token']}"}


def error_answer(r, status, *words) -> None:
    """``r`` is the one error shape with ``status``, its detail saying each of ``words``
    (lower case; any case in the detail), and no traceback."""
    assert r.status_code == status, r.text
    body = r.json()
    assert set(body) == {"error", "detail"}
    for w in words:
        assert w in body["detail"].lower(), body
    assert "traceback" not in r.text.lower()
