"""Gait Profile Score against the normal bands: the reference subjects' own leave-one-out
scores in the band files, the simulator's presets, the API, the session and comparison PDFs."""

import math

import pytest
from gaitdash.core.analysis import analyze
from gaitdash.core.gait_profile import GPS_VARIABLES
from gaitdash.lab.simulate import simulate_walk
from gaitdash.services import normative
from gaitdash.services.reports.compare_report import compare_pdf
from gaitdash.services.reports.data import load_session_report
from gaitdash.services.reports.gps_blocks import gps_change
from gaitdash.services.reports.session_report import session_pdf
from gaitdash.services.stored_analysis import curves_payload


def _profile(preset, ref):
    a = analyze(simulate_walk(duration_s=60, preset=preset, seed=0).recording())
    return normative.gait_profile(ref, curves_payload(a))


@pytest.fixture(scope="module")
def presets():
    ref = normative.choose_reference(40.0)
    return {p: _profile(p, ref) for p in ("normal", "stiff_knee", "crouch")}


def test_band_files_carry_the_leave_one_out_scores():
    for cond in ("comfortable", "comfortable_absolute", "fast_imu"):
        loo = normative.reference("schreiber2019", cond).gps_reference
        assert loo["variables"] == list(GPS_VARIABLES)
        assert loo["gps"]["n"] == 16 and loo["gps_side"]["n"] == 32
        assert all(v["n"] == 32 for v in loo["gvs"].values())
        assert 2.0 < loo["gps"]["mean"] < 8.0 and loo["gps"]["sd"] > 0
        assert loo["gps"]["q1"] <= loo["gps"]["median"] <= loo["gps"]["q3"]
    for cond, n in (("young", 24), ("older", 18)):
        loo = normative.reference("fukuchi2018", cond).gps_reference
        assert loo["gps"]["n"] == n and "side" in loo["method"]
    # curve-only sources: no per-subject curves, no leave-one-out
    for ref_id in ("schwartz2008", "pinzone2014"):
        gp = normative.gait_profile(normative.reference(ref_id), {})
        assert gp["reference"]["loo"] is None and "not available" in gp["reference"]["loo_note"]


def test_presets_order_normal_below_stiff_knee_and_crouch(presets):
    loo = normative.choose_reference(40.0).gps_reference["gps"]
    n, sk, cr = (presets[p] for p in ("normal", "stiff_knee", "crouch"))
    assert n["variables"] == list(GPS_VARIABLES)
    assert n["overall"] < sk["overall"] and n["overall"] < cr["overall"]
    # the normal walk is within the reference subjects' own spread, the crouch far outside
    assert n["overall"] < loo["mean"] + 2 * loo["sd"] < cr["overall"]
    # stiff knee: right side only, the right knee's GVS the largest
    assert sk["gps"]["right"] > sk["gps"]["left"] + 2
    assert max(sk["gvs"]["right"], key=sk["gvs"]["right"].get) == "knee_flexion"
    # overall = RMS over both sides' GVS, not the mean of the side GPS
    every = [x for s in sk["gvs"].values() for x in s.values()]
    assert sk["overall"] == pytest.approx(math.sqrt(sum(x * x for x in every) / 10), abs=0.01)


def test_api_normative_has_the_gps_standing_and_absolute(tmp_path):
    from fastapi.testclient import TestClient
    from gaitdash.api.app import create_app
    from gaitdash.config import Settings
    from gaitdash.testing.reportdata import build

    d = tmp_path / "d"
    with TestClient(create_app(Settings(data_dir=d))) as c:
        c.post("/api/auth/setup", json={"username": "admin", "password": "long password"})
        tok = c.post("/api/auth/token", data={"username": "admin", "password": "long password"})
        c.headers.update({"Authorization": f"Bearer {tok.json()['access_token']}"})
        b = build(d, sessions=1, trial_s=20.0)
        tid = b.trial_ids[0][0]
        n = c.get(f"/api/trials/{tid}/normative").json()
        g = n["gps"]
        assert g["reference"]["condition"] == "comfortable"
        assert g["reference"]["referencing"] == "standing"
        assert set(g["gps"]) == {"right", "left"} and g["overall"] > 0
        assert set(g["gvs"]["right"]) == set(GPS_VARIABLES)
        assert g["reference"]["loo"]["gps"]["n"] == 16
        assert n["gps_absolute"]["reference"]["condition"] == "comfortable_absolute"
        kid = c.get(f"/api/trials/{tid}/normative?reference=schwartz2008").json()
        assert kid["gps"]["reference"]["loo"] is None and kid["gps_absolute"] is None


def test_session_and_comparison_pdfs_show_the_gps(built):
    import io

    PdfReader = pytest.importorskip("pypdf").PdfReader

    a = load_session_report(built.read_factory, built.session_ids[0])
    b = load_session_report(built.read_factory, built.session_ids[1])
    text = "".join(p.extract_text() for p in PdfReader(io.BytesIO(session_pdf(a))).pages)
    assert "Gait Profile Score and Movement Analysis Profile" in text
    ch = gps_change(a, b)
    assert ch["gps"]["overall"]["change"] == pytest.approx(
        ch["gps"]["overall"]["b"] - ch["gps"]["overall"]["a"], abs=0.011
    )
    pdf = compare_pdf(a, b)
    text = "".join(p.extract_text() for p in PdfReader(io.BytesIO(pdf)).pages)
    assert "Gait Profile Score (B" in text
