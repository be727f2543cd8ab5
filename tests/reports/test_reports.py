"""Session and comparison PDFs, trial exports, through the service, the API and the CLI.

PDF checks use poppler (pdftotext, pdfinfo, pdftoppm; skipped when absent) and pypdf (a
pure-Python reader; skipped when not installed)."""

from __future__ import annotations

import csv
import io
import shutil
import subprocess
import zipfile

import numpy as np
import pytest
from fastapi.testclient import TestClient
from gaitdash import __version__
from gaitdash.api.app import create_app
from gaitdash.config import Settings
from gaitdash.core import catalogue
from gaitdash.formats.exports import neutralise, read_mot, safe_filename
from gaitdash.formats.opensim import read_opensim_sto
from gaitdash.services.reports import layout, session_report
from gaitdash.services.reports.compare_report import COMPARED, compare_pdf
from gaitdash.services.reports.data import load_session_report
from gaitdash.storage.db import unit_of_work
from gaitdash.storage.repositories import AuditRepo, CalibrationRepo, TrialRepo
from gaitdash.testing.reportdata import build, stored_recording

from tests.helpers.pdf import pdf_pages, pdftotext

POPPLER = all(shutil.which(t) for t in ("pdftotext", "pdfinfo", "pdftoppm"))
needs_poppler = pytest.mark.skipif(not POPPLER, reason="poppler-utils not installed")
NAME = "Ada <b>Lovelace</b> & Co"


def read_csv(data: bytes) -> tuple[dict, list[dict]]:
    text = data.decode("utf-8")
    meta, body = {}, []
    for line in text.splitlines():
        if line.startswith("# "):
            k, _, v = line[2:].partition(": ")
            meta[k] = v
        else:
            body.append(line)
    return meta, list(csv.DictReader(io.StringIO("\n".join(body))))


@pytest.fixture(scope="module")
def session_pdf(built):
    data = load_session_report(built.read_factory, built.session_ids[0])
    return data, session_report.session_pdf(data)


# --------------------------------------------------------------------------- PDF


@needs_poppler
def test_pdf_opens_with_the_patient_and_every_section(session_pdf, tmp_path):
    _, pdf = session_pdf
    assert pdf.startswith(b"%PDF")
    text = pdftotext(pdf, tmp_path)
    # markup in patient data is text, not markup
    assert NAME in text and "Stroke <img src=x> =1+1" in text and "MRN/../42" in text
    for title in (
        "Gait analysis report",
        "Calibration",
        "Walks",
        "Spatio-temporal parameters",
        "Normal reference",
        "Kinematics",
        "Discrete kinematic parameters",
        "Visit notes",
        "Walks without aid.",
        "less reliable with IMUs",
        "page 1 of 3",
        "page 3 of 3",
        f"gaitdash {__version__}",
        "generated",
    ):
        assert title in text, title
    # an adult: the adult band, referenced to standing like the IMU angles, and said so
    flat = " ".join(text.split())
    assert "Schreiber 2019" in flat and "referenced to standing, as the sensors are" in flat
    assert pdf_pages(pdf, tmp_path) == 3


@needs_poppler
def test_every_page_renders(session_pdf, tmp_path):
    _, pdf = session_pdf
    (tmp_path / "r.pdf").write_bytes(pdf)
    subprocess.run(
        ["pdftoppm", "-r", "40", "-png", str(tmp_path / "r.pdf"), str(tmp_path / "p")],
        check=True,
        capture_output=True,
    )
    pngs = sorted(tmp_path.glob("p-*.png"))
    assert len(pngs) == 3 and all(p.stat().st_size > 3000 for p in pngs)


@needs_poppler
def test_pdf_labels_are_the_catalogues(session_pdf, built, tmp_path):
    """Every parameter the PDFs show is named as the catalogue names it (one line each)."""
    _, pdf = session_pdf
    lines = [x.strip() for x in pdftotext(pdf, tmp_path, layout=True).splitlines()]
    for p in catalogue.in_group("table6"):
        assert any(x.startswith(f"{p.id} ") and p.label in x for x in lines), p.label
    for p in catalogue.in_group("spatiotemporal"):
        assert any(x.startswith(p.heading) for x in lines), p.heading
    a, b = (load_session_report(built.read_factory, sid) for sid in built.session_ids)
    lines = [x.strip() for x in pdftotext(compare_pdf(a, b), tmp_path, True).splitlines()]
    shown = [catalogue.parameter(pid).heading for pid in COMPARED]
    shown += [f"{p.id} {p.heading}" for p in catalogue.in_group("table6")]
    for label in shown:
        assert sum(x.startswith(label) for x in lines) == 2, label  # right and left


@needs_poppler
def test_pdf_chart_titles_are_the_angle_catalogues(session_pdf, tmp_path):
    """The nine kinematics charts are titled with the angle catalogue's words and signs."""
    from gaitdash.core.angle_catalogue import ANGLES

    _, pdf = session_pdf
    lines = [x.strip() for x in pdftotext(pdf, tmp_path).splitlines()]
    for a in ANGLES:
        assert a.title in lines, a.title
    assert "Knee abd. (valgus) (+) / add." in lines  # the catalogue's knee word, not "varus +"


def test_pdf_with_a_pure_python_reader(session_pdf):
    pypdf = pytest.importorskip("pypdf")
    _, pdf = session_pdf
    r = pypdf.PdfReader(io.BytesIO(pdf))
    assert len(r.pages) == 3
    assert "Lovelace" in r.pages[0].extract_text()
    assert r.metadata.title == "Gait analysis report"


def test_markup_in_user_text_is_escaped():
    st = layout.styles()
    p = layout.P("<b>x</b> <img src='/etc/passwd'/> & <font size=90>", st["base"])
    assert "<b>" not in p.text and "&lt;b&gt;" in p.text  # text, not a tag
    assert not p.frags or all("img" not in str(getattr(f, "cbDefn", "")) for f in p.frags)


@needs_poppler
def test_offset_aligned_variant_is_labelled(built, tmp_path):
    data = load_session_report(built.read_factory, built.session_ids[0], alignment="offset")
    text = pdftotext(session_report.session_pdf(data), tmp_path)
    assert "OFFSET-ALIGNED" in text and "offset-aligned (" in text


# --------------------------------------------------------------------------- API + golden numbers


@pytest.fixture(scope="module")
def api(tmp_path_factory):
    d = tmp_path_factory.mktemp("api")
    settings = Settings(data_dir=d)
    with TestClient(create_app(settings)) as c:
        assert (
            c.post(
                "/api/auth/setup", json={"username": "admin", "password": "long password"}
            ).status_code
            == 201
        )
        tok = c.post(
            "/api/auth/token", data={"username": "admin", "password": "long password"}
        ).json()
        c.headers.update({"Authorization": f"Bearer {tok['access_token']}"})
        c.built = build(d, sessions=2, name=NAME, identifier='=HYPERLINK("http://x")/..')
        yield c


def _audit(c, action):
    with unit_of_work(c.built.read_factory) as s:
        return [
            (e.entity, e.entity_id, e.username, e.detail) for e in AuditRepo(s).list(action=action)
        ]


def test_golden_numbers_agree_in_api_pdf_and_csv(api, tmp_path):
    b = api.built
    tid = b.trial_ids[0][0]
    analysis = api.get(f"/api/trials/{tid}/analysis").json()
    kfe3 = analysis["sides"]["right"]["parameters"]["KFE3"]
    r = api.get(f"/api/sessions/{b.session_ids[0]}/report.pdf")
    assert r.status_code == 200 and r.headers["content-type"] == "application/pdf"
    z = zipfile.ZipFile(io.BytesIO(api.get(f"/api/trials/{tid}/export.zip").content))
    _, summary_rows = read_csv(z.read("parameters_summary.csv"))
    row = next(x for x in summary_rows if x["side"] == "right" and x["parameter"] == "KFE3")
    assert float(row["mean"]) == pytest.approx(kfe3["mean"], abs=1e-6)
    assert float(row["sd"]) == pytest.approx(kfe3["sd"], abs=1e-6)
    _, cycles = read_csv(z.read("cycles.csv"))
    per_cycle = [
        float(x["KFE3_deg"]) for x in cycles if x["side"] == "right" and x["accepted"] == "yes"
    ]
    assert len(per_cycle) == analysis["sides"]["right"]["cycles"]
    assert np.mean(per_cycle) == pytest.approx(kfe3["mean"], abs=1e-3)
    _, curves = read_csv(z.read("curves.csv"))
    knee = [
        float(x["mean_deg"])
        for x in curves
        if x["side"] == "right" and x["angle"] == "knee_flexion"
    ]
    assert knee == pytest.approx(analysis["curves"]["right"]["knee_flexion"]["mean"], abs=1e-9)
    if POPPLER:
        text = pdftotext(r.content, tmp_path, layout=True)
        line = next(x for x in text.splitlines() if x.strip().startswith("KFE3"))
        assert f"{kfe3['mean']:.1f} ({kfe3['sd']:.1f})" in line
        cad = analysis["sides"]["right"]["cadence_steps_per_min"]
        assert f"{cad:.1f}" in next(x for x in text.splitlines() if "Cadence" in x)


def test_session_report_file_name_and_audit(api):
    b = api.built
    r = api.get(
        f"/api/sessions/{b.session_ids[0]}/report.pdf?reference=schwartz2008:slow&alignment=offset"
    )
    assert r.status_code == 200
    cd = r.headers["content-disposition"]
    name = cd.split('filename="')[1].rstrip('"')
    sid = b.session_ids[0]
    assert name == f"gaitdash_HYPERLINK-http-x_session-{sid}-visit_2026-01-10.pdf"
    assert "/" not in name and ".." not in name and '"' not in name and name.endswith(".pdf")
    entries = _audit(api, "session.report")
    assert any(
        e[1] == str(b.session_ids[0])
        and e[2] == "admin"
        and e[3]["alignment"] == "offset"
        and e[3]["reference"] == "schwartz2008:slow"
        for e in entries
    )
    assert (
        api.get(f"/api/sessions/{b.session_ids[0]}/report.pdf?alignment=sideways").status_code
        == 400
    )
    assert api.get(f"/api/sessions/{b.session_ids[0]}/report.pdf?reference=x").status_code == 400
    assert api.get("/api/sessions/999/report.pdf").status_code == 404


def test_reports_need_login(api):
    b = api.built
    for url in (
        f"/api/sessions/{b.session_ids[0]}/report.pdf",
        f"/api/trials/{b.trial_ids[0][0]}/export.zip",
        f"/api/patients/{b.patient_id}/compare.pdf?a=1&b=2",
    ):
        assert api.get(url, headers={"Authorization": "Bearer nope"}).status_code == 401


def test_comparison_report(api, tmp_path):
    b = api.built
    a_, b_ = b.session_ids
    r = api.get(f"/api/patients/{b.patient_id}/compare.pdf?a={a_}&b={b_}")
    assert r.status_code == 200, r.text
    assert r.headers["content-disposition"].endswith(f'_compare-{a_}-{b_}_2026-02-10.pdf"')
    if POPPLER:
        text = pdftotext(r.content, tmp_path)
        assert "Gait comparison report" in text and "Parameter changes" in text
        assert "Kinematics, right side" in text and "Kinematics, left side" in text
        assert pdf_pages(r.content, tmp_path) == 3
        sa = api.get(f"/api/trials/{b.trial_ids[0][0]}/analysis").json()["sides"]["right"][
            "parameters"
        ]["KFE3"]
        sb = api.get(f"/api/trials/{b.trial_ids[1][0]}/analysis").json()["sides"]["right"][
            "parameters"
        ]["KFE3"]
        line = next(
            x
            for x in pdftotext(r.content, tmp_path, layout=True).splitlines()
            if x.strip().startswith(f"KFE3 {catalogue.parameter('KFE3').heading}") and "right" in x
        )
        assert f"{sb['mean'] - sa['mean']:+.1f}" in line  # stiff knee: less swing flexion
        assert sb["mean"] < sa["mean"] - 5
    assert any(e[1] == str(b.patient_id) for e in _audit(api, "patient.compare"))
    assert (
        api.get(f"/api/patients/{b.patient_id + 99}/compare.pdf?a={a_}&b={b_}").status_code == 409
    )


# --------------------------------------------------------------------------- exports


def test_export_zip_contents_units_metadata_and_injection(api):
    b = api.built
    tid = b.trial_ids[0][0]
    r = api.get(f"/api/trials/{tid}/export.zip")
    assert r.status_code == 200 and r.headers["content-type"] == "application/zip"
    name = r.headers["content-disposition"].split('filename="')[1].rstrip('"')
    assert name == f"gaitdash-hyperlink-http-x-session-{b.session_ids[0]}-trial-{tid}.zip"
    z = zipfile.ZipFile(io.BytesIO(r.content))
    assert sorted(z.namelist()) == [
        "README.txt",
        "angles.csv",
        "angles.mot",
        "curves.csv",
        "cycles.csv",
        "events.csv",
        "orientations.sto",
        "parameters_summary.csv",
        "trial.c3d",
        "trial.csv",
    ]
    meta, rows = read_csv(z.read("angles.csv"))
    assert meta["patient_identifier"].startswith("'=HYPERLINK")  # neutralised in the header too
    assert meta["trial_id"] == str(tid) and meta["software"].startswith("gaitdash")
    assert "time_s" in rows[0] and "right_knee_flexion_deg" in rows[0]
    assert any(float(x["right_hip_flexion_deg"]) < 0 for x in rows)  # numbers keep their sign
    _, info = read_csv(z.read("trial.csv"))
    ident = next(x["value"] for x in info if x["field"] == "patient_identifier")
    assert ident == '\'=HYPERLINK("http://x")/..'
    _, ev = read_csv(z.read("events.csv"))
    assert {x["event"] for x in ev} == {"heel_strike", "toe_off"} and "time_s" in ev[0]
    _, cyc = read_csv(z.read("cycles.csv"))
    assert {"stride_time_s", "stance_percent", "KFE3_deg", "accepted", "reason"} <= set(cyc[0])
    assert list(cyc[0]) == [  # the file's column order, names from the catalogue
        "side",
        "cycle",
        "accepted",
        "reason",
        "start_s",
        "end_s",
        "toe_off_s",
        "session_start_s",
        "stride_time_s",
        "stance_percent",
        "swing_percent",
        "step_time_s",
        *(f"{p.id}_deg" for p in catalogue.in_group("table6")),
        *(
            p.export_column
            for p in catalogue.in_group("spatiotemporal")
            if p.export_column
            and p.id not in ("stride_time_s", "stance_percent", "swing_percent", "step_time_s")
        ),
    ]
    stride = next(x["stride_time_s"] for x in cyc if x["accepted"] == "yes")
    assert len(stride.split(".")[1]) == catalogue.parameter("stride_time_s").csv_decimals
    _, summary_rows = read_csv(z.read("parameters_summary.csv"))
    stored = api.get(f"/api/trials/{tid}/analysis").json()["sides"]
    for side in ("right", "left"):
        has = {**stored[side]["spatiotemporal"], **stored[side]["parameters"]}
        shown = [
            p
            for p in (*catalogue.in_group("spatiotemporal"), *catalogue.in_group("table6"))
            if p.id in has
        ]
        assert {"cadence_steps_per_min", "step_time_s", "KFE3"} <= {p.id for p in shown}
        rows = [x for x in summary_rows if x["side"] == side]
        assert [x["parameter"] for x in rows] == [p.id for p in shown]  # catalogue order
        assert [x["unit"] for x in rows] == [p.unit for p in shown]
        cadence = next(x for x in rows if x["parameter"] == "cadence_steps_per_min")
        assert float(cadence["sd"]) > 0  # the cadence has its SD too
    entries = _audit(api, "trial.export")
    assert any(e[1] == str(tid) and e[3]["format"] == "zip" for e in entries)


def test_opensim_files_round_trip(api, tmp_path):
    b = api.built
    tid = b.trial_ids[0][0]
    z = zipfile.ZipFile(io.BytesIO(api.get(f"/api/trials/{tid}/export.zip").content))
    header, t, cols = read_mot(z.read("angles.mot"))
    assert header["version"] == "1" and header["inDegrees"] == "yes"
    assert int(header["nColumns"]) == len(cols) + 1 and int(header["nRows"]) == t.size
    _, rows = read_csv(z.read("angles.csv"))
    assert t.size == len(rows)
    np.testing.assert_allclose(
        cols["right_knee_flexion"][:200],
        [float(x["right_knee_flexion_deg"]) for x in rows[:200]],
        atol=1e-4,
    )
    (tmp_path / "o.sto").write_bytes(z.read("orientations.sto"))
    back = read_opensim_sto(tmp_path / "o.sto").recording
    rec, _ = stored_recording(b.read_factory, tid)
    assert back.n_samples == rec.n_samples
    # both count from the walk's first sample; the calibration's rows before it
    with unit_of_work(b.read_factory) as s:
        trial = TrialRepo(s).require(tid)
        walk0 = TrialRepo(s).load_samples(tid)[0][0]
        walk0 -= CalibrationRepo(s).load_samples(trial.calibration_id)[0][0]
    assert walk0 > 4.9
    # the stored recording as the analysis reads it counts from the walk's first sample too
    assert rec.time_s[0] == pytest.approx(-walk0, abs=1e-6)
    np.testing.assert_allclose(back.time_s, rec.time_s, atol=1e-6)
    # the angles are the walk's (the analysis is of the walk alone: its rows from time 0)
    np.testing.assert_allclose(t, rec.time_s[rec.time_s >= 0], atol=1e-6)
    for sensor in rec.sensors:
        q0, q1 = rec.normalised().quaternions[sensor], back.quaternions[sensor]
        dots = np.abs(np.sum(q0 * q1, axis=1))  # q and -q are the same orientation
        assert dots.min() > 1 - 1e-8, sensor


def test_neutralise_and_safe_names():
    for bad in ("=1+1", "+1", "-2+3", "@SUM(A1)", "\tx", "\rx"):
        assert neutralise(bad) == "'" + bad
    assert neutralise("Ødegaard") == "Ødegaard" and neutralise(None) == ""
    for ident in ("../../etc/passwd", "C:\\x\\y", "a\x00b", '"; rm -rf /', "Ödön /x", ""):
        n = safe_filename(ident, "session-3", ext="pdf")
        assert all(ch.isalnum() or ch in "-." for ch in n) and ".." not in n and n.endswith(".pdf")
    assert safe_filename("Ödön /x", "session-3", ext="pdf") == "gaitdash-odon-x-session-3.pdf"


# --------------------------------------------------------------------------- CLI


@needs_poppler
def test_cli_report(tmp_path, capsys):
    from gaitdash.cli import main

    b = build(tmp_path / "d", name="Cli Patient", identifier="MRN-9")
    out = tmp_path / "r.pdf"
    assert (
        main(
            ["report", str(b.session_ids[0]), "--out", str(out), "--data-dir", str(tmp_path / "d")]
        )
        == 0
    )
    assert "Cli Patient" in pdftotext(out.read_bytes(), tmp_path)
    with unit_of_work(b.read_factory) as s:
        assert AuditRepo(s).list(action="session.report")[0].detail["via"] == "command line"
    assert main(["report", "999", "--out", str(out), "--data-dir", str(tmp_path / "d")]) == 2
    assert "error:" in capsys.readouterr().err
