"""A live session's calibration, decided like the clinician does in the page."""

from __future__ import annotations


def accept_calibration(c, sid: int, headers: dict | None = None) -> dict:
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
