"""The HTTP API in-process (FastAPI TestClient, real SQLite built by the migrations):
auth, roles, patients, the one error shape, the audit trail."""

import pytest
from fastapi.testclient import TestClient
from gaitdash.api.app import create_app
from gaitdash.config import Settings
from gaitdash.core import catalogue
from gaitdash.storage.db import make_engine, session_factory, unit_of_work
from gaitdash.storage.repositories import AuditRepo

from tests.helpers.api import error_answer, first_admin


@pytest.fixture()
def client(tmp_path):
    settings = Settings(
        data_dir=tmp_path,
        login_attempts_per_minute=5,
        max_body_bytes=200_000,
        max_json_body_bytes=200_000,
    )
    with TestClient(create_app(settings)) as c:
        c.settings = settings
        yield c


def test_health_needs_no_login(client):
    health = client.get("/api/health").json()
    assert health["status"] == "ok" and health["time_zone"]  # the clinic's zone, for the page


def test_everything_else_needs_login(client):
    error_answer(client.get("/api/patients"), 401, "log in")
    error_answer(client.get("/api/patients", headers={"Authorization": "Bearer nonsense"}), 401)
    error_answer(client.post("/api/patients", json={"name": "x"}), 401)


def test_first_admin_then_setup_is_closed(client):
    assert client.get("/api/auth/setup").json() == {"needs_setup": True, "code_needed": False}
    first_admin(client)
    assert client.get("/api/auth/setup").json() == {"needs_setup": False, "code_needed": False}
    error_answer(
        client.post("/api/auth/setup", json={"username": "eve", "password": "12345678"}), 409
    )


def test_wrong_password_and_rate_limit(client):
    first_admin(client)
    for _ in range(5):
        error_answer(
            client.post("/api/auth/token", data={"username": "admin", "password": "nope"}),
            401,
            "wrong username or password",
        )
    error_answer(
        client.post("/api/auth/token", data={"username": "admin", "password": "correct horse"}),
        429,
        "too many",
    )


def test_roles(client):
    h = first_admin(client)
    r = client.post(
        "/api/users",
        json={"username": "physio", "password": "physio-pass", "role": "clinician"},
        headers=h,
    )
    assert r.status_code == 201
    tok = client.post(
        "/api/auth/token", data={"username": "physio", "password": "physio-pass"}
    ).json()
    hc = {"Authorization": f"Bearer {tok['access_token']}"}
    error_answer(client.get("/api/users", headers=hc), 403, "administrator")
    assert client.get("/api/patients", headers=hc).status_code == 200
    assert client.get("/api/auth/me", headers=hc).json()["role"] == "clinician"


def test_patients_crud_search_archive(client):
    h = first_admin(client)
    r = client.post(
        "/api/patients",
        json={
            "name": "Ada Ødegaard",
            "identifier": "MRN-7",
            "birth_date": "1950-02-03",
            "sex": "female",
            "height_cm": 165,
            "mass_kg": 60,
            "affected_side": "left",
            "diagnosis": "stroke",
        },
        headers=h,
    )
    assert r.status_code == 201
    pid = r.json()["id"]
    client.post("/api/patients", json={"name": "Bob"}, headers=h)
    names = [p["name"] for p in client.get("/api/patients?q=ødeg", headers=h).json()]
    assert names == ["Ada Ødegaard"]
    r = client.patch(f"/api/patients/{pid}", json={"notes": "walks with a cane"}, headers=h)
    assert r.json()["notes"] == "walks with a cane"
    client.patch(f"/api/patients/{pid}", json={"archived": True}, headers=h)
    assert [p["name"] for p in client.get("/api/patients", headers=h).json()] == ["Bob"]
    assert client.get(f"/api/patients/{pid}", headers=h).json()["archived"] is True
    error_answer(
        client.post("/api/patients", json={"name": "Eve", "identifier": "MRN-7"}, headers=h), 409
    )
    error_answer(client.get("/api/patients/9999", headers=h), 404)


@pytest.mark.parametrize(
    "body,status,word",
    [
        ({"name": "x", "colour": "red"}, 422, "unknown field"),
        ({"name": "x", "height_cm": "tall"}, 422, "height_cm"),
        ({"name": "x", "birth_date": "2999-01-01"}, 422, "future"),
        ({}, 422, "name"),
    ],
)
def test_bad_patient_bodies(client, body, status, word):
    h = first_admin(client)
    error_answer(client.post("/api/patients", json=body, headers=h), status, word)


def test_bad_json_and_huge_bodies(client):
    h = {**first_admin(client), "Content-Type": "application/json"}
    error_answer(client.post("/api/patients", content=b"{not json", headers=h), 422, "json")
    big = b'{"name": "' + b"x" * 300_000 + b'"}'
    error_answer(client.post("/api/patients", content=big, headers=h), 413, "larger")


def test_cookie_login_requires_csrf_for_changes(client):
    first_admin(client)
    r = client.post("/api/auth/login", json={"username": "admin", "password": "correct horse"})
    csrf = r.json()["csrf_token"]
    assert client.cookies.get("gaitdash_session")
    assert client.get("/api/patients").status_code == 200  # reads with the cookie
    error_answer(client.post("/api/patients", json={"name": "x"}), 403, "csrf")
    assert (
        client.post("/api/patients", json={"name": "x"}, headers={"X-CSRF-Token": csrf}).status_code
        == 201
    )


def test_unknown_device_and_option_are_refused(client):
    h = first_admin(client)
    pid = client.post("/api/patients", json={"name": "P"}, headers=h).json()["id"]
    error_answer(
        client.post(
            f"/api/patients/{pid}/sessions", json={"device": {"driver": "teleporter"}}, headers=h
        ),
        400,
    )
    error_answer(
        client.post(
            f"/api/patients/{pid}/sessions",
            json={"device": {"driver": "simulator", "warp": 9}},
            headers=h,
        ),
        400,
        "warp",
    )


def test_reads_and_changes_are_audited(client):
    h = first_admin(client)
    pid = client.post("/api/patients", json={"name": "Audited"}, headers=h).json()["id"]
    client.get(f"/api/patients/{pid}", headers=h)
    client.patch(f"/api/patients/{pid}", json={"notes": "n"}, headers=h)
    engine = make_engine(client.settings.resolved_database_url)
    with unit_of_work(session_factory(engine, read_only=True)) as s:
        actions = [
            (e.action, e.username) for e in AuditRepo(s).list(entity="patient", newest_first=False)
        ]
    engine.dispose()
    assert ("patient.create", "admin") in actions
    assert ("patient.read", "admin") in actions
    assert ("patient.update", "admin") in actions


def test_no_secret_in_the_repo_and_a_private_key_file(client):
    key = client.settings.data_dir / "secret.key"
    assert key.exists() and (key.stat().st_mode & 0o077) == 0


def test_normative_bands_for_a_trial(tmp_path):
    """Bands chosen by the patient's age, 101 points, lower < upper; offset variant labelled."""
    import numpy as np
    from gaitdash.formats.recording_csv import write_recording
    from gaitdash.lab.simulate import simulate_walk

    with TestClient(create_app(Settings(data_dir=tmp_path / "d"))) as client:
        _normative_checks(client, tmp_path, np, simulate_walk, write_recording)


def _normative_checks(client, tmp_path, np, simulate_walk, write_recording):
    h = first_admin(client)
    pid = client.post(
        "/api/patients", json={"name": "Child", "birth_date": "2018-05-01"}, headers=h
    ).json()["id"]
    sid = client.post(
        f"/api/patients/{pid}/sessions", json={"device": {"driver": "simulator"}}, headers=h
    ).json()["id"]
    walk = simulate_walk(duration_s=30, seed=2, sides=("right",), sampling_rate_hz=50)
    write_recording(tmp_path / "w.csv", walk.recording())  # small: the test client caps bodies
    with open(tmp_path / "w.csv", "rb") as f:
        r = client.post(
            f"/api/sessions/{sid}/trials/import", files={"file": ("w.csv", f)}, headers=h
        )
    assert r.status_code == 201, r.text
    tid = r.json()["id"]
    n = client.get(f"/api/trials/{tid}/normative", headers=h).json()
    assert n["reference"]["id"] == "schwartz2008"  # a child
    knee = n["bands"]["knee_flexion"]
    assert len(knee["lower"]) == len(knee["upper"]) == 101
    assert np.all(np.array(knee["upper"]) > np.array(knee["lower"]))
    assert 50 < max(knee["upper"]) < 80  # swing knee flexion of typical gait
    off = client.get(f"/api/trials/{tid}/normative?alignment=offset", headers=h).json()
    assert np.isfinite(off["bands"]["knee_flexion"]["offset"])
    assert off["alignment"] == "offset" and off["bands"]["knee_flexion"]["offset"] != 0
    error_answer(client.get(f"/api/trials/{tid}/normative?reference=moon", headers=h), 400)


def test_an_unreadable_upload_is_named_upload_csv(client):
    """The upload is parsed from memory; messages still call it upload.csv."""
    h = first_admin(client)
    pid = client.post("/api/patients", json={"name": "U"}, headers=h).json()["id"]
    sid = client.post(
        f"/api/patients/{pid}/sessions", json={"device": {"driver": "simulator"}}, headers=h
    ).json()["id"]
    for content, words in (
        (b"", ("upload.csv is empty",)),
        (b"PK\x03\x04\x00", ("upload.csv is not a text csv file", "spreadsheet")),
    ):
        r = client.post(
            f"/api/sessions/{sid}/trials/import", files={"file": ("x.csv", content)}, headers=h
        )
        error_answer(r, 422, *words)


def test_patch_checks_like_create(client):
    h = first_admin(client)
    pid = client.post("/api/patients", json={"name": "P"}, headers=h).json()["id"]
    error_answer(
        client.patch(f"/api/patients/{pid}", json={"birth_date": "2999-01-01"}, headers=h),
        422,
        "future",
    )
    error_answer(
        client.patch(f"/api/patients/{pid}", json={"colour": "red"}, headers=h),
        422,
        "unknown field",
    )


def test_clinician_chooses_the_cycles(tmp_path):
    from gaitdash.formats.recording_csv import write_recording
    from gaitdash.lab.simulate import simulate_walk

    with TestClient(create_app(Settings(data_dir=tmp_path / "d"))) as c:
        h = first_admin(c)
        pid = c.post("/api/patients", json={"name": "P"}, headers=h).json()["id"]
        sid = c.post(
            f"/api/patients/{pid}/sessions", json={"device": {"driver": "simulator"}}, headers=h
        ).json()["id"]
        write_recording(tmp_path / "w.csv", simulate_walk(duration_s=30, seed=4).recording())
        with open(tmp_path / "w.csv", "rb") as f:
            tid = c.post(
                f"/api/sessions/{sid}/trials/import", files={"file": ("w.csv", f)}, headers=h
            ).json()["id"]
        before = c.get(f"/api/trials/{tid}/analysis", headers=h).json()
        cycles = before["sides"]["right"]["cycle_list"]
        assert len(cycles) >= 15 and all(cl["accepted"] for cl in cycles)
        keep = [i % 3 != 0 for i in range(len(cycles))]  # drop every third cycle
        after = c.post(f"/api/trials/{tid}/cycles", json={"keep": {"right": keep}}, headers=h)
        assert after.status_code == 200, after.text
        right = after.json()["sides"]["right"]
        assert right["cycles"] == sum(keep)
        assert {r["reason"] for r in right["rejections"]} == {"excluded by the clinician"}
        assert after.json()["curves"]["right"]["knee_flexion"]["cycles"] == sum(keep)
        assert after.json()["sides"]["left"]["cycles"] == before["sides"]["left"]["cycles"]
        # the choice is what GET returns from now on
        assert c.get(f"/api/trials/{tid}/analysis", headers=h).json()["sides"]["right"][
            "cycles"
        ] == sum(keep)
        error_answer(
            c.post(f"/api/trials/{tid}/cycles", json={"keep": {"right": [True]}}, headers=h),
            400,
            "expected",
        )
        error_answer(
            c.post(f"/api/trials/{tid}/cycles", json={"keep": {"middle": [True]}}, headers=h), 422
        )
        error_answer(  # strict flags: "yes" or 0 is not coerced
            c.post(f"/api/trials/{tid}/cycles", json={"keep": {"right": ["yes"]}}, headers=h), 422
        )


def test_trend_across_sessions_and_the_trial_each_session_reports(tmp_path):
    """Two sessions: a normal walk, then a stiff-knee walk (two trials, one short). The trend
    lists every analysed trial oldest first with the analysis's own values; each session
    is one point, its pooled analysis, with its walks as dots."""
    from gaitdash.formats.recording_csv import write_recording
    from gaitdash.lab.simulate import simulate_walk

    with TestClient(create_app(Settings(data_dir=tmp_path / "d"))) as c:
        h = first_admin(c)
        pid = c.post("/api/patients", json={"name": "T"}, headers=h).json()["id"]

        def session_with(*walks):
            sid = c.post(
                f"/api/patients/{pid}/sessions", json={"device": {"driver": "simulator"}}, headers=h
            ).json()["id"]
            ids = []
            for i, (preset, seconds) in enumerate(walks):
                f = tmp_path / f"{sid}-{i}.csv"
                write_recording(
                    f, simulate_walk(duration_s=seconds, seed=i + sid, preset=preset).recording()
                )
                with open(f, "rb") as fh:
                    ids.append(
                        c.post(
                            f"/api/sessions/{sid}/trials/import",
                            files={"file": (f.name, fh)},
                            headers=h,
                        ).json()["id"]
                    )
            return sid, ids

        s1, (t1,) = session_with(("normal", 30))
        s2, (t2, t3) = session_with(("stiff_knee", 30), ("stiff_knee", 16))
        r = c.get(f"/api/patients/{pid}/trend", headers=h)
        assert r.status_code == 200, r.text
        body = r.json()
        assert [t["trial_id"] for t in body["trials"]] == [t1, t2, t3]
        for row in body["trials"]:
            a = c.get(f"/api/trials/{row['trial_id']}/analysis", headers=h).json()
            for side in ("right", "left"):
                d = a["sides"][side]
                assert row["sides"][side]["cycles"] == d["cycles"]
                assert row["sides"][side]["KFE3"] == d["parameters"]["KFE3"]["mean"]
                assert row["sides"][side]["cadence_steps_per_min"] == d["cadence_steps_per_min"]
        # the stiff knee shows in the trend: less right-knee swing flexion than the normal walk
        first, second = body["trials"][0]["sides"], body["trials"][1]["sides"]
        assert second["right"]["KFE3"] < first["right"]["KFE3"] - 15
        # and in the Gait Profile Score of the right side, against the default band by age
        assert second["right"]["gps"] > first["right"]["gps"] + 1
        # no birth date: the adult band, never the children's silently
        assert body["trials"][0]["gps"]["reference"] == "schreiber2019:comfortable"
        assert body["gps_parameter"]["key"] == "gps"
        # one point per session: the pooled walks (both walks of session 2), with walk dots
        by_id = {s["id"]: s for s in body["sessions"]}
        assert by_id[s1]["report_trials"] == [t1] and by_id[s2]["report_trials"] == [t2, t3]
        assert [w["trial_id"] for w in by_id[s2]["walks"]] == [t2, t3]
        assert [w["number"] for w in by_id[s2]["walks"]] == [1, 2]
        pooled = c.get(f"/api/sessions/{s2}/analysis", headers=h).json()
        point = by_id[s2]["point"]
        assert point["caption"] == pooled["caption"] and point["caption"].startswith("walks 1, 2")
        for side in ("right", "left"):
            assert point["sides"][side]["KFE3"] == pooled["parameters"][side]["KFE3"]["mean"]
            assert point["sides"][side]["cycles"] == pooled["n_cycles"][side]
            dots = [w["sides"][side]["KFE3"] for w in by_id[s2]["walks"]]
            assert min(dots) <= point["sides"][side]["KFE3"] <= max(dots)
        assert (
            by_id[s1]["point"]["sides"]["right"]["KFE3"]
            == body["trials"][0]["sides"]["right"]["KFE3"]
        )
        assert by_id[s2]["report_trial_id"] == t2  # older clients: the pooled walk with most cycles
        assert {p["key"] for p in body["parameters"]} >= {"cadence_steps_per_min", "KFE3"}
        for p in body["parameters"]:  # units and decimals are the catalogue's
            assert (p["unit"], p["decimals"]) == (
                catalogue.parameter(p["key"]).unit,
                catalogue.parameter(p["key"]).decimals,
            )
        error_answer(c.get("/api/patients/999/trend", headers=h), 404)
        assert c.get(f"/api/patients/{pid}/trend").status_code == 401


def test_parameter_catalogue_is_public_and_documented(client):
    from gaitdash.core.catalogue import CATALOGUE

    r = client.get("/api/parameters")  # no login: it holds no patient data
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["groups"] == ["table6", "spatiotemporal", "symmetry"]
    assert [p["id"] for p in body["parameters"]] == [p.id for p in CATALOGUE]
    got = {p["id"]: p for p in body["parameters"]}
    assert got["KFE1"]["unit"] == "deg" and got["KFE1"]["group"] == "table6"
    assert got["cadence_steps_per_min"]["heading"] == "Cadence (steps/min)"
    assert got["cadence_steps_per_min"]["decimals"] == 1
    assert got["stride_time_s"]["csv_column"] == "stride_time"
    assert got["symmetry_stance_percent"]["key"] == "stance_percent"
    spec = client.get("/openapi.json").json()
    op = spec["paths"]["/api/parameters"]["get"]
    assert op["responses"]["200"]["content"]["application/json"]["schema"]["$ref"].endswith(
        "ParameterCatalogueOut"
    )
    assert "ParameterOut" in spec["components"]["schemas"]


def test_the_catalogue_serves_the_angles_and_the_calibration_length(client):
    """The browser's angle names and signs and its calibration countdown are the core's."""
    from gaitdash.core.angle_catalogue import ANGLES
    from gaitdash.core.calibration import CALIBRATION_WINDOW_S
    from gaitdash.core.segments import JOINT_ANGLES

    body = client.get("/api/parameters").json()
    assert body["calibration_window_s"] == CALIBRATION_WINDOW_S
    assert [a["id"] for a in body["angles"]] == [f"{j}_{n}" for j, n in JOINT_ANGLES]
    for served, a in zip(body["angles"], ANGLES, strict=True):
        assert served == {**a.to_dict(), "pig_sign": a.pig_sign}
    knee = {a["id"]: a for a in body["angles"]}["knee_abduction"]
    assert knee["signs"] == "abduction (valgus) +, adduction (varus) −"
    assert (knee["pig_component"], knee["pig_sign"]) == ("Y", -1.0)
    schemas = client.get("/openapi.json").json()["components"]["schemas"]
    props = schemas["ParameterCatalogueOut"]["properties"]
    assert props["angles"]["items"]["$ref"].endswith("AngleOut")
    assert props["calibration_window_s"]["type"] == "number"


def _max_length(prop: dict) -> int:
    """A schema property's maxLength, through ``anyOf`` (optional fields)."""
    return next(x["maxLength"] for x in [prop, *prop.get("anyOf", [])] if "maxLength" in x)


def test_the_catalogue_serves_the_limits_the_api_checks(client):
    """The pages' maxlength values and the shortest password are storage.limits', served
    (the pages hold no copy), and the same numbers the request schemas check."""
    from gaitdash.core.conditions import NOTE_MAX
    from gaitdash.storage import limits

    served = client.get("/api/parameters").json()["limits"]
    assert served == {
        "username": limits.USERNAME,
        "password": limits.PASSWORD,
        "password_min": limits.PASSWORD_MIN,
        "patient_name": limits.PATIENT_NAME,
        "identifier": limits.IDENTIFIER,
        "diagnosis": limits.DIAGNOSIS,
        "notes": limits.NOTES,
        "reason": limits.REASON,
        "trial_label": limits.TRIAL_LABEL,
        "condition_note": NOTE_MAX,
    }
    schemas = client.get("/openapi.json").json()["components"]["schemas"]
    checked = {
        "username": ("UserIn", "username"),
        "password": ("UserIn", "password"),
        "patient_name": ("PatientIn", "name"),
        "identifier": ("PatientIn", "identifier"),
        "diagnosis": ("PatientIn", "diagnosis"),
        "notes": ("TrialPatch", "notes"),
        "reason": ("DecisionIn", "reason"),
        "trial_label": ("TrialPatch", "label"),
        "condition_note": ("ConditionIn", "note"),
    }
    for key, (model, prop) in checked.items():
        assert _max_length(schemas[model]["properties"][prop]) == served[key], key
    assert schemas["UserIn"]["properties"]["password"]["minLength"] == served["password_min"]
    for model, prop in (
        ("PatientIn", "notes"),
        ("SessionIn", "notes"),
        ("TrialPatch", "excluded_reason"),
    ):
        assert _max_length(schemas[model]["properties"][prop]) in (
            served["notes"],
            served["reason"],
        )
    assert set(schemas["AngleOut"]["required"]) >= {"id", "positive", "negative", "pig_sign"}


def test_an_analysis_stored_before_the_typed_summary_still_loads(tmp_path):
    """An analysis row written with the old summary (cadence a bare number, no
    spatiotemporal map) is served in today's shape, and the trend reads it."""
    from gaitdash.formats.recording_csv import write_recording
    from gaitdash.lab.simulate import simulate_walk
    from gaitdash.storage.repositories import AnalysisRepo

    with TestClient(create_app(Settings(data_dir=tmp_path / "d"))) as c:
        h = first_admin(c)
        pid = c.post("/api/patients", json={"name": "Old"}, headers=h).json()["id"]
        sid = c.post(
            f"/api/patients/{pid}/sessions", json={"device": {"driver": "simulator"}}, headers=h
        ).json()["id"]
        f = tmp_path / "rec.csv"
        write_recording(f, simulate_walk(duration_s=20, seed=1).recording())
        with open(f, "rb") as fh:
            r = c.post(
                f"/api/sessions/{sid}/trials/import", files={"file": (f.name, fh)}, headers=h
            )
        tid = r.json()["id"]
        new = c.get(f"/api/trials/{tid}/analysis", headers=h).json()
        old = {"sides": {}, "calibration": new["calibration"]}
        for side, d in new["sides"].items():
            old["sides"][side] = {k: v for k, v in d.items() if k != "spatiotemporal"}
            assert isinstance(d["cadence_steps_per_min"], float)  # the contract's number
        with unit_of_work(c.app.state.gaitdash.factory) as s:
            AnalysisRepo(s).create(
                tid, settings={}, summary=old, curves=new["curves"], software_version="0.0.1"
            )
        got = c.get(f"/api/trials/{tid}/analysis", headers=h).json()
        assert got["software_version"] == "0.0.1"
        assert "schema_version" not in old and got["schema_version"] == 2  # version 1, read
        for side, d in got["sides"].items():
            cad = d["spatiotemporal"]["cadence_steps_per_min"]
            assert cad == {"mean": new["sides"][side]["cadence_steps_per_min"], "sd": None}
            assert d["spatiotemporal"]["stride_time_s"] == new["sides"][side]["stride_time_s"]
        trend = c.get(f"/api/patients/{pid}/trend", headers=h).json()
        row = trend["trials"][0]["sides"]["right"]
        assert row["cadence_steps_per_min"] == new["sides"]["right"]["cadence_steps_per_min"]
        assert row["KFE3"] == new["sides"]["right"]["parameters"]["KFE3"]["mean"]
