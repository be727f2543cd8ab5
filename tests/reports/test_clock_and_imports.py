"""Times on the clinic's clock with the zone named (GAITDASH_TIME_ZONE, served
to the page by /api/health), and an imported recording said as such: its calibration "from
the imported file, not reviewed" (never "accepted by <user>"), its time "recorded: unknown,
imported on <date>"."""

from __future__ import annotations

import io

import pypdf
import pytest
from fastapi.testclient import TestClient
from gaitdash.api.app import create_app
from gaitdash.config import Settings
from gaitdash.services.reports.layout import clock_text
from gaitdash.testing.reportdata import build

USER = {"username": "admin", "password": "long password"}


def _client(settings: Settings) -> TestClient:
    c = TestClient(create_app(settings))
    c.__enter__()
    assert c.post("/api/auth/setup", json=USER).status_code == 201
    tok = c.post("/api/auth/token", data=USER).json()["access_token"]
    c.headers.update({"Authorization": f"Bearer {tok}"})
    return c


def _text(pdf: bytes) -> str:
    return " ".join(
        " ".join(p.extract_text().split()) for p in pypdf.PdfReader(io.BytesIO(pdf)).pages
    )


def test_clock_text_names_the_zone():
    import datetime as dt
    from zoneinfo import ZoneInfo

    t = dt.datetime(2026, 1, 10, 9, 30, tzinfo=dt.UTC)
    assert clock_text(t, ZoneInfo("Europe/Berlin")) == "2026-01-10 10:30 CET"
    summer = dt.datetime(2026, 7, 10, 9, 30, tzinfo=dt.UTC)
    assert clock_text(summer, ZoneInfo("Europe/Berlin")) == "2026-07-10 11:30 CEST"
    assert clock_text(t.replace(tzinfo=None), ZoneInfo("UTC")) == "2026-01-10 09:30 UTC"


def test_an_unknown_time_zone_is_refused_in_words():
    with pytest.raises(ValueError, match="not a time zone name"):
        Settings(time_zone="Mars/Olympus")


def test_the_pdf_and_the_page_use_the_clinics_zone(tmp_path):
    d = tmp_path / "berlin"
    c = _client(Settings(data_dir=d, time_zone="Europe/Berlin"))
    b = build(d)  # session started 2026-01-10 09:30 UTC
    try:
        assert c.get("/api/health").json()["time_zone"] == "Europe/Berlin"
        r = c.get(f"/api/sessions/{b.session_ids[0]}/report.pdf")
        assert r.status_code == 200, r.text
        text = _text(r.content)
        assert "2026-01-10 10:30 CET" in text  # the session date on the clinic's clock
        assert "09:30 UTC" not in text
        assert "CET" in text.split("generated", 1)[1][:40]  # the footer's generation time
    finally:
        c.__exit__(None, None, None)


def test_an_imported_recording_is_said_to_be_one(tmp_path):
    from gaitdash.formats.recording_csv import write_recording
    from gaitdash.lab.simulate import simulate_walk

    c = _client(Settings(data_dir=tmp_path / "imp", time_zone="UTC"))
    try:
        pid = c.post("/api/patients", json={"name": "Imp Ort", "birth_date": "1970-02-03"})
        pid = pid.json()["id"]
        sid = c.post(f"/api/patients/{pid}/sessions", json={"device": {"driver": "simulator"}})
        sid = sid.json()["id"]
        f = tmp_path / "walk.csv"
        write_recording(f, simulate_walk(duration_s=25, seed=4).recording())
        with open(f, "rb") as fh:
            r = c.post(f"/api/sessions/{sid}/trials/import", files={"file": (f.name, fh)})
        assert r.status_code == 201, r.text
        tid = r.json()["id"]
        sess = c.get(f"/api/sessions/{sid}").json()
        (cal,) = sess["calibrations"]
        assert cal["imported"] is True and cal["number"] == 1
        (trial,) = sess["trials"]
        assert trial["imported"] is True and trial["number"] == 1 and trial["id"] == tid
        pdf = c.get(f"/api/sessions/{sid}/report.pdf")
        assert pdf.status_code == 200, pdf.text
        text = _text(pdf.content)
        assert "Calibration 1 of this session: from the imported file, not reviewed." in text
        assert "accepted by admin" not in text
        assert "recorded:unknown,importedon" in text.replace(" ", "")
        # a file that says when it was recorded: that time, the upload's only as "imported"
        g = tmp_path / "dated.csv"
        write_recording(
            g,
            simulate_walk(duration_s=25, seed=5).recording(),
            {"recorded_at": "2026-03-10T14:05:00+01:00"},
        )
        with open(g, "rb") as fh:
            r = c.post(f"/api/sessions/{sid}/trials/import", files={"file": (g.name, fh)})
        assert r.status_code == 201, r.text
        assert r.json()["recorded_at"] == "2026-03-10T13:05:00+00:00"
        assert r.json()["number"] == 2  # "stored as walk 2"
        trials = c.get(f"/api/sessions/{sid}").json()["trials"]
        assert [(t["number"], t["recorded_at"]) for t in trials] == [
            (1, None),
            (2, "2026-03-10T13:05:00+00:00"),
        ]
        text = _text(c.get(f"/api/sessions/{sid}/report.pdf").content)
        packed = text.replace(" ", "")  # the walks table wraps inside its cells
        assert "2026-03-1013:05UTC(thefile'stime),importedon" in packed
        assert "Calibration 2 of this session: from the imported file, not reviewed." in text
    finally:
        c.__exit__(None, None, None)
