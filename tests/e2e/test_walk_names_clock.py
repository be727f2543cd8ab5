"""Names and times in Chromium: a walk is "Walk N" on its results page (the trial id in small
print), times are on the clinic's clock with the zone named (a server of its own with
GAITDASH_TIME_ZONE=Europe/Berlin), an imported walk says its recording time is unknown and
its calibration was not reviewed, and a patient without a birth date sees the adult band
with the "age unknown" note."""

from __future__ import annotations

import pytest
from gaitdash.testing.browser import Server
from gaitdash.testing.sessions import own_admin

from tests.helpers.browser import login

pytest.importorskip("playwright.sync_api")
from playwright.sync_api import expect

pytestmark = pytest.mark.e2e

USER = ("names-admin", "correct horse 5")


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """A server of this module's own, in the clinic's zone Europe/Berlin."""
    srv = Server(
        tmp_path_factory.mktemp("gaitdash-berlin"), env={"GAITDASH_TIME_ZONE": "Europe/Berlin"}
    ).start()
    yield srv
    srv.stop()


@pytest.fixture(scope="module")
def visit(server, tmp_path_factory):
    """A patient without a birth date, a closed session of two imported walks."""
    from gaitdash.formats.recording_csv import write_recording
    from gaitdash.lab.simulate import simulate_walk

    tmp = tmp_path_factory.mktemp("names")
    c = own_admin(server, USER)
    pid = c.post("/api/patients", json={"name": "Noa Nobirth"}).json()["id"]
    sid = c.post(f"/api/patients/{pid}/sessions", json={"device": {"driver": "simulator"}})
    sid = sid.json()["id"]
    tids = []
    for k in range(2):
        f = tmp / f"walk-{k}.csv"
        write_recording(f, simulate_walk(duration_s=25, seed=60 + k).recording())
        with open(f, "rb") as fh:
            r = c.post(f"/api/sessions/{sid}/trials/import", files={"file": (f.name, fh)})
        assert r.status_code == 201, r.text
        tids.append(r.json()["id"])
    c.post(f"/api/sessions/{sid}/close")
    yield {"client": c, "sid": sid, "tids": tids}
    c.close()


def test_walk_page_names_clock_import_and_age(page, server, visit, artifacts):
    c, sid, (_, t2) = visit["client"], visit["sid"], visit["tids"]
    assert c.get("/api/health").json()["time_zone"] == "Europe/Berlin"
    login(page, server, USER)
    page.goto(f"{server.url}/#/sessions/{sid}/trials/{t2}")
    expect(page.locator("#cycle-charts .js-plotly-plot")).to_have_count(9, timeout=60_000)
    # the walk's one name: its place in the session; the trial id in small print
    expect(page.locator("h1")).to_have_text("Walk 2: Noa Nobirth")
    expect(page.locator("#trial-id")).to_have_text(f"(trial id {t2})")
    expect(page.locator("nav.breadcrumbs [aria-current=page]")).to_have_text("Walk 2")
    assert f"Trial {t2}" not in page.locator("h1").inner_text()
    # an imported walk: when it was recorded is not known; the upload time on Berlin's clock
    lead = page.locator("p.lead").first
    expect(lead).to_contain_text("Recorded: unknown, imported on")
    expect(lead).to_contain_text("CET")
    expect(page.locator("#calibration-record")).to_contain_text(
        "Calibration 2 of this session, from the imported file, not reviewed"
    )
    # no birth date: the adult band, said on the page
    expect(page.locator(".band-warning")).to_contain_text(
        "Age unknown (no birth date): adult norms shown"
    )
    page.screenshot(path=str(artifacts / "walk-names-clock.png"), full_page=True)
    # the session page: the walks by number, the calibrations as imported, times in CET
    page.goto(f"{server.url}/#/sessions/{sid}")
    body = page.locator("main")
    expect(body).to_contain_text("Calibration 1: from the imported file, not reviewed")
    expect(body).to_contain_text("Calibration 2: from the imported file, not reviewed")
    expect(body).not_to_contain_text("accepted by")
    expect(body).to_contain_text("CET")
    assert not page.watch.page_errors, page.watch.page_errors
