"""Adult normal bands: Schreiber 2019 (referenced to standing, the IMU's zero) and Fukuchi 2018
(absolute, by age group). The committed files against a rebuild from the shared data, the
standing offsets, the metadata every band carries, the choice by age and by hand, the flags
of simulated walks, and the API and CLI choices."""

import json

import numpy as np
import pytest
from gaitdash.core.analysis import analyze
from gaitdash.lab.simulate import simulate_walk
from gaitdash.services import normative


@pytest.fixture(scope="module")
def rebuilt(shared_data):
    pytest.importorskip("c3d")  # the build reads c3d files (test extra)
    from gaitdash.services import normative_build

    return normative_build.build_documents(shared_data)


def _close(a, b, path="$"):
    """JSON documents equal: same keys, strings and lengths, numbers within 2e-3."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), path
        for k in a:
            _close(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _close(x, y, f"{path}[{i}]")
    elif isinstance(a, float | int) and not isinstance(a, bool):
        assert b == pytest.approx(a, abs=2e-3), path
    else:
        assert a == b, path


def test_rebuilt_files_equal_the_committed_ones(rebuilt, shared_data, tmp_path):
    for name, doc in rebuilt.items():
        committed = json.loads((normative.DATA_DIR / name).read_text(encoding="utf-8"))
        _close(committed, json.loads(json.dumps(doc)))
    # the older three rebuild byte-identically, and the files stay small
    written = normative.convert_sources(shared_data, tmp_path)
    for path in written:
        assert path.read_bytes() == (normative.DATA_DIR / path.name).read_bytes()
    for name in ("normative_schreiber2019.json", "normative_fukuchi2018.json"):
        assert (normative.DATA_DIR / name).stat().st_size < 150_000


def test_docs_table_is_the_generated_one(rebuilt):
    from gaitdash.services.normative_build import offsets_table

    docs = normative.DATA_DIR.parents[2] / "docs" / "normative.md"
    assert offsets_table(rebuilt["normative_schreiber2019.json"]) in docs.read_text("utf-8")


def test_standing_offsets_are_plausible():
    doc = normative.load_document("schreiber2019")
    off = doc["standing_offsets"]
    assert len(doc["subjects"]) == 18
    # standing hip flexion of the absolute angles (ISB pelvis, Harrington hip centre)
    assert 0 < off["hip_flexion"]["both"]["mean"] < 25
    assert abs(off["knee_flexion"]["both"]["mean"]) < 10  # knees nearly straight
    assert abs(off["knee_abduction"]["both"]["mean"]) < 8
    assert 0 < off["ankle_dorsiflexion"]["both"]["mean"] < 20
    # tibial torsion: the malleolar axis is externally rotated against the knee's
    assert -30 < off["knee_internal_rotation"]["both"]["mean"] < -5
    for v in off.values():
        assert 0 < v["both"]["sd"] < 12


def test_referenced_bands_are_zero_at_standing_and_differ_from_absolute_by_the_offset():
    doc = normative.load_document("schreiber2019")
    ref = normative.reference("schreiber2019", "comfortable")
    ab = normative.reference("schreiber2019", "comfortable_absolute")
    assert ref.referencing == "standing" and ab.referencing == "absolute"
    assert set(ref.bands) == set(normative_build_angles())
    for angle, band in ref.bands.items():
        assert band.mean.shape == (101,) and np.all(band.sd > 0)
        # the subtraction: absolute - referenced = mean standing angle of the walkers
        d = ab.bands[angle].mean - band.mean
        assert np.ptp(d) < 0.01, angle
    off = doc["standing_offsets"]["hip_flexion"]["both"]["mean"]
    d = float(np.mean(ab.bands["hip_flexion"].mean - ref.bands["hip_flexion"].mean))
    assert d == pytest.approx(off, abs=2.0)  # 16 walkers of the 18
    knee = ref.bands["knee_flexion"].mean
    assert 50 < knee.max() < 70 and abs(knee[0]) < 8  # swing peak; heel strike near straight
    hip_ab = ref.bands["hip_abduction"].mean
    assert hip_ab[5:25].min() < -2  # adduction in loading (abduction positive)


def test_the_emulated_imu_view_agrees_in_the_sagittal_plane():
    doc = normative.load_document("schreiber2019")
    assert set(doc["conditions"]) == set(normative.SCHREIBER_CONDITIONS)
    imu = normative.reference("schreiber2019", "comfortable_imu")
    sub = normative.reference("schreiber2019", "comfortable")
    assert imu.referencing == "standing" and "emulated" in imu.label
    for angle in ("hip_flexion", "knee_flexion"):
        assert np.max(np.abs(imu.bands[angle].mean - sub.bands[angle].mean)) < 1.0
        assert doc["referenced_vs_imu"][angle]["rms_mean"] < 1.0
    assert doc["referenced_vs_imu"]["knee_flexion"]["cycles"] == 64  # 16 x 2 speeds x 2 sides


def normative_build_angles():
    from gaitdash.services.normative_build import ANGLES

    return ANGLES


def test_fukuchi_groups_and_signs():
    for group, (lo, hi), n in (("young", (21, 37), 24), ("older", (50, 84), 18)):
        ref = normative.reference("fukuchi2018", group)
        assert ref.n == n and ref.age_years == (lo, hi) and ref.referencing == "absolute"
        assert 1.0 < float(ref.speed.split("(")[1].split()[0]) < 1.6  # m/s
        ab = ref.bands["hip_abduction"].mean
        assert ab[10:20].min() < -3 and ab[60:75].max() > 2  # abduction positive
        assert 50 < ref.bands["knee_flexion"].mean.max() < 70
        assert set(ref.bands) == {
            "hip_flexion",
            "hip_abduction",
            "hip_internal_rotation",
            "knee_flexion",
            "ankle_dorsiflexion",
        }


def test_every_band_carries_what_the_screen_and_pdf_print():
    for ref_id in normative.REFERENCES:
        for cond in normative.conditions(ref_id):
            ref = normative.reference(ref_id, cond)
            meta = ref.metadata()
            for key in ("population", "speed", "alignment", "alignment_text", "citation"):
                assert meta[key], (ref_id, cond, key)
            assert meta["age_years"] and meta["alignment"] in ("standing", "absolute")
            assert meta["alignment_text"] in meta["caption"]
            if ref_id in ("schreiber2019", "fukuchi2018"):
                assert meta["n"] and f"n = {meta['n']}" in meta["caption"]
                assert "CC BY 4.0" in ref.licence
    cap = normative.band_caption(normative.reference("schreiber2019"), "offset", 3.25)
    assert "referenced to standing, as the sensors are" in cap and "OFFSET-ALIGNED" in cap


def test_default_by_age_and_manual_choice():
    adult = normative.choose_reference(45.0)
    assert (
        (adult.id, adult.condition) == normative.ADULT_DEFAULT == ("schreiber2019", "comfortable")
    )
    assert adult.referencing_text == "referenced to standing, as the sensors are"
    child = normative.choose_reference(8.0)
    assert (child.id, child.condition) == ("schwartz2008", "free") and not child.warnings
    old = normative.choose_reference(75.0)
    assert old.id == "schreiber2019" and any("outside the band" in w for w in old.warnings)
    f = normative.choose_reference(70.0, "fukuchi2018:older")
    assert f.condition == "older" and any("Absolute optical band" in w for w in f.warnings)
    assert normative.choose_reference(30.0, "schreiber2019:fast").toe_off_percent < 64
    with pytest.raises(ValueError, match="fukuchi2018"):
        normative.choose_reference(40.0, "fukuchi2018:middle")
    assert normative.parse_choice("schreiber2019") == ("schreiber2019", None)


def _flags(preset, seed):
    a = analyze(simulate_walk(duration_s=60, seed=seed, preset=preset).recording())
    return normative.table6_flags(normative.choose_reference(40.0), a.summary())


@pytest.mark.parametrize("seed", [0, 1])
def test_simulated_normal_walk_is_inside_the_default_adult_band(seed):
    flags = _flags("normal", seed)
    assert set(flags) == {"right", "left"}
    for side, params in flags.items():
        assert len(params) == 9
        out = {k: v for k, v in params.items() if v["flag"]}
        assert not out, (side, out)


def test_stiff_knee_is_flagged_low_on_the_right_kfe3():
    flags = _flags("stiff_knee", 0)
    assert flags["right"]["KFE3"]["flag"] == "LOW"
    assert flags["left"]["KFE3"]["flag"] == ""
    rng = normative.table6_ranges(normative.choose_reference(40.0))
    assert all(r["source"] == "per-subject" for r in rng.values())
    assert normative.flag(None, 1, 2) == "" and normative.flag(float("nan"), 1, 2) == ""


def test_api_reports_the_adult_band_and_its_metadata(tmp_path):
    from fastapi.testclient import TestClient
    from gaitdash.api.app import create_app
    from gaitdash.config import Settings
    from gaitdash.testing.reportdata import build

    d = tmp_path / "d"
    with TestClient(create_app(Settings(data_dir=d))) as c:
        c.post("/api/auth/setup", json={"username": "admin", "password": "long password"})
        tok = c.post("/api/auth/token", data={"username": "admin", "password": "long password"})
        c.headers.update({"Authorization": f"Bearer {tok.json()['access_token']}"})
        b = build(d, sessions=1, trial_s=20.0)  # an adult (born 1980)
        tid = b.trial_ids[0][0]
        n = c.get(f"/api/trials/{tid}/normative").json()
        r = n["reference"]
        assert (r["id"], r["condition"], r["band_alignment"]) == (
            "schreiber2019",
            "comfortable",
            "standing",
        )
        assert r["n"] == 16 and r["age_years"] == [21.0, 63.0] and "m/s" in r["speed"]
        assert "as the sensors are" in r["caption"] and r["citation"].startswith("Schreiber")
        assert len(n["bands"]["knee_flexion"]["lower"]) == 101 and n["alignment"] == "published"
        assert n["table6"]["KFE3"]["low"] < n["table6"]["KFE3"]["high"]
        old = c.get(f"/api/trials/{tid}/normative?reference=fukuchi2018:older").json()
        assert old["reference"]["band_alignment"] == "absolute" and old["reference"]["n"] == 18
        bad = c.get(f"/api/trials/{tid}/normative?reference=fukuchi2018:middle")
        assert bad.status_code == 400 and "schreiber2019" in bad.text


def test_cli_report_takes_a_reference(tmp_path, capsys):
    from gaitdash.cli import main
    from gaitdash.testing.reportdata import build

    b = build(tmp_path / "d", sessions=1, trial_s=20.0)
    out = tmp_path / "r.pdf"
    args = ["report", str(b.session_ids[0]), "--out", str(out), "--data-dir", str(tmp_path / "d")]
    assert main([*args, "--reference", "fukuchi2018:young"]) == 0
    assert "Fukuchi 2018: healthy young adults 21-37 y, n = 24" in capsys.readouterr().err
    assert main([*args, "--reference", "nonsense"]) == 2
    assert "--reference must be one of" in capsys.readouterr().err
