"""Printing a trial's results (Ctrl+P). With print media the navigation and
buttons are gone, the nine gait-cycle charts are redrawn at the print size (charts.js
PRINT_PLOT_MM) inside the page width, the tables start on a page of their own, and in the
PDF Chromium prints every chart's x axis reaches its "100%" tick (it used to be cut at
about 65 % of the cycle)."""

from __future__ import annotations

import shutil
import subprocess

import pytest

pytest.importorskip("playwright.sync_api")
from playwright.sync_api import expect

from tests.helpers.browser import ADMIN

pytestmark = pytest.mark.e2e
A4_W_MM, MARGIN_MM = 210.0, 12.0


def _seed(server, tmp_path):
    import httpx
    from gaitdash.formats.recording_csv import write_recording
    from gaitdash.lab.simulate import simulate_walk

    c = httpx.Client(base_url=server.url, timeout=60)
    c.post("/api/auth/setup", json={"username": ADMIN[0], "password": ADMIN[1]}).raise_for_status()
    tok = c.post("/api/auth/token", data={"username": ADMIN[0], "password": ADMIN[1]}).json()
    c.headers["Authorization"] = f"Bearer {tok['access_token']}"
    pid = c.post("/api/patients", json={"name": "Print Patient"}).json()["id"]
    sid = c.post(f"/api/patients/{pid}/sessions", json={"device": {"driver": "simulator"}}).json()[
        "id"
    ]
    f = tmp_path / "walk.csv"
    write_recording(f, simulate_walk(duration_s=30, seed=3).recording())
    with open(f, "rb") as fh:
        r = c.post(f"/api/sessions/{sid}/trials/import", files={"file": (f.name, fh)})
    assert r.status_code == 201, r.text
    tid = r.json()["id"]
    c.post(f"/api/sessions/{sid}/close")
    c.close()
    return sid, tid


def _boxes(page):
    return page.evaluate(
        """() => [...document.querySelectorAll('#cycle-charts .js-plotly-plot')].map((el) => {
            const r = el.getBoundingClientRect();
            const svg = el.querySelector('svg.main-svg').getBoundingClientRect();
            return {left: r.left, right: r.right, svgRight: svg.right, svgWidth: svg.width};
        })"""
    )


def test_results_print_fits_the_page(page, own_server, tmp_path, artifacts):
    sid, tid = _seed(own_server, tmp_path)
    page.goto(own_server.url + "/#/login")
    page.get_by_label("User name").fill(ADMIN[0])
    page.get_by_label("Password").fill(ADMIN[1])
    page.get_by_label("Password").press("Enter")
    expect(page.locator("#whoami-text")).to_contain_text("Logged in as")
    page.goto(f"{own_server.url}/#/sessions/{sid}/trials/{tid}")
    expect(page.locator("#cycle-charts .js-plotly-plot")).to_have_count(9, timeout=30_000)
    # the C3D download next to the zip: the server's file, Plug-in Gait points
    from gaitdash.formats.c3dfile import read_c3d_angles

    c3d = page.request.get(own_server.url + page.locator("#export-c3d").get_attribute("href"))
    assert c3d.ok and "RKneeAngles" in read_c3d_angles(c3d.body())[1]
    screen = _boxes(page)
    assert min(b["svgWidth"] for b in screen) > 300  # drawn for the 1280 px screen

    page.emulate_media(media="print")
    # the plots are redrawn at the print size (55 mm = 207 px) on the switch to print media
    page.wait_for_function(
        """() => [...document.querySelectorAll('#cycle-charts svg.main-svg')]
            .every((s) => Math.abs(s.getBoundingClientRect().width - 207) < 2)"""
    )
    assert page.locator(".topbar").is_hidden() and page.locator(".head-actions").is_hidden()
    assert page.locator("#export-pdf").is_hidden() and page.locator("#export-c3d").is_hidden()
    page_px = (A4_W_MM - 2 * MARGIN_MM) * 96 / 25.4
    pdf = page.pdf(format="A4", prefer_css_page_size=True, print_background=True)
    boxes = _boxes(page)
    assert len(boxes) == 9
    for b in boxes:  # each chart (its SVG too) inside the printable width
        assert b["left"] >= 0 and b["right"] <= page_px + 1 and b["svgRight"] <= page_px + 1, b
    f = tmp_path / "results.pdf"
    f.write_bytes(pdf)
    (artifacts / "30-results-print.pdf").write_bytes(pdf)
    if shutil.which("pdftotext"):
        text = subprocess.run(
            ["pdftotext", "-f", "1", "-l", "1", str(f), "-"],
            check=True,
            capture_output=True,
            text=True,
        ).stdout
        # nine charts on the first page, each with its 0 % ... 100 % axis
        assert text.count("100%") >= 9, text
        assert "Joint angles over the gait cycle" in text
        assert "PDF report" not in text and "Log out" not in text
        rest = subprocess.run(
            ["pdftotext", "-f", "2", str(f), "-"],
            check=True,
            capture_output=True,
            text=True,
        ).stdout
        # the time line and the tables follow on pages of their own, none on the charts' page
        assert "Discrete parameters (Table 6)" in rest and "Discrete parameters" not in text
    if shutil.which("pdftoppm"):
        subprocess.run(
            [
                "pdftoppm",
                "-png",
                "-r",
                "60",
                "-f",
                "1",
                "-l",
                "2",
                str(f),
                str(artifacts / "30-print"),
            ],
            check=True,
        )
    # back to the screen: the plots fill their cells again
    page.emulate_media(media="screen")
    page.wait_for_function(
        """() => [...document.querySelectorAll('#cycle-charts svg.main-svg')]
            .every((s) => s.getBoundingClientRect().width > 300)"""
    )
