"""Input hygiene: strict JSON types, one length limit per text field (schema
and repository alike), bounded ids, offsets and searches, non-ASCII tokens, and export
header lines in which no spreadsheet cell can start a formula."""

import pytest
from fastapi.testclient import TestClient
from gaitdash.api.app import create_app
from gaitdash.config import Settings
from gaitdash.formats.exports import metadata_header
from gaitdash.storage import limits
from gaitdash.storage.db import make_engine, session_factory, unit_of_work
from gaitdash.storage.errors import InvalidValue
from gaitdash.storage.repositories import PatientRepo, SessionRepo


@pytest.fixture()
def c(tmp_path):
    with TestClient(create_app(Settings(data_dir=tmp_path, session_processes=False))) as client:
        r = client.post("/api/auth/setup", json={"username": "admin", "password": "correct horse"})
        assert r.status_code == 201
        tok = client.post(
            "/api/auth/token", data={"username": "admin", "password": "correct horse"}
        ).json()["access_token"]
        client.headers["Authorization"] = f"Bearer {tok}"
        client.db_url = f"sqlite:///{tmp_path / 'gaitdash.db'}"
        yield client


def _status(r, status, *words):
    assert r.status_code == status, r.text
    body = r.json()
    assert set(body) == {"error", "detail"}, body
    for w in words:
        assert w in body["detail"], body


def test_wrong_json_types_are_refused_not_coerced(c):
    pid = c.post("/api/patients", json={"name": "A", "birth_date": "2001-02-03"}).json()["id"]
    _status(c.patch(f"/api/patients/{pid}", json={"archived": "yes"}), 422, "archived")
    _status(c.patch(f"/api/patients/{pid}", json={"archived": 1}), 422, "archived")
    _status(c.post("/api/patients", json={"name": "B", "birth_date": 0}), 422, "birth_date")
    _status(c.post("/api/patients", json={"name": "B", "height_cm": "170"}), 422, "height_cm")
    _status(c.post("/api/patients", json={"name": 5}), 422, "name")
    assert c.get(f"/api/patients/{pid}").json()["archived"] is False
    assert c.patch(f"/api/patients/{pid}", json={"archived": True}).json()["archived"] is True
    r = c.post("/api/patients", json={"name": "C", "height_cm": 170, "birth_date": "1990-05-06"})
    assert r.status_code == 201 and r.json()["birth_date"] == "1990-05-06"


def test_identifiers_that_could_break_a_csv_header_are_refused(c):
    for ident in ("A,=HYPERLINK(1)", "=1+1", "-x", "a;b", 'a"b', "@x"):
        _status(c.post("/api/patients", json={"name": "P", "identifier": ident}), 422)
    r = c.post("/api/patients", json={"name": "P", "identifier": "MRN-0012/3 b.c_d"})
    assert r.status_code == 201, r.text


def test_header_values_cannot_start_a_cell_with_a_formula():
    head = metadata_header({"patient_identifier": 'A,=HYPERLINK("x"); +1, "=2", @y, -z'})
    line = head.splitlines()[0].removeprefix("# patient_identifier: ")
    for cell in line.replace(";", ",").split(","):
        assert not cell.strip().startswith(("=", "+", "-", "@", '"')), cell


def test_text_fields_have_one_limit_in_schema_and_repository(c):
    pid = c.post("/api/patients", json={"name": "P"}).json()["id"]
    big = "x" * 2_000_000
    r = c.post(f"/api/patients/{pid}/sessions", json={"sensor_placement": {"pelvis": big}})
    _status(r, 413)
    long_place = "x" * (limits.PLACEMENT_VALUE + 1)
    r = c.post(f"/api/patients/{pid}/sessions", json={"sensor_placement": {"pelvis": long_place}})
    _status(r, 422, "sensor_placement")
    many = {f"s{i}": "x" for i in range(limits.PLACEMENT_ENTRIES + 1)}
    _status(c.post(f"/api/patients/{pid}/sessions", json={"sensor_placement": many}), 422)
    _status(c.patch(f"/api/patients/{pid}", json={"notes": "n" * (limits.NOTES + 1)}), 422)
    _status(c.patch(f"/api/patients/{pid}", json={"diagnosis": "d" * (limits.DIAGNOSIS + 1)}), 422)
    engine = make_engine(c.db_url)
    try:
        with unit_of_work(session_factory(engine)) as s:
            with pytest.raises(InvalidValue):
                PatientRepo(s).update(pid, notes="n" * (limits.NOTES + 1))
            with pytest.raises(InvalidValue):
                PatientRepo(s).update(pid, diagnosis="d" * (limits.DIAGNOSIS + 1))
            with pytest.raises(InvalidValue):
                SessionRepo(s).create(pid, 1, "simulator", sensor_placement={"pelvis": long_place})
    finally:
        engine.dispose()


@pytest.mark.parametrize(
    "url",
    [
        "/api/patients/99999999999999999999",
        "/api/patients/9223372036854775808",
        "/api/sessions/99999999999999999999",
        "/api/trials/99999999999999999999/analysis",
        "/api/sessions/99999999999999999999/report.pdf",
        "/api/patients?offset=99999999999999999999",
        "/api/patients?limit=100000",
        "/api/patients?q=" + "+".join(["w"] * 5000),
        "/api/patients?q=" + "+".join(["w"] * 20),
    ],
)
def test_huge_ids_offsets_and_searches_are_clear_errors(c, url):
    r = c.get(url)
    assert r.status_code in (400, 404, 422), r.text
    assert set(r.json()) == {"error", "detail"}


def test_non_ascii_and_malformed_tokens_get_401(c):
    for token in ("é.ü", "abc", "a.b.c", "€" * 50 + "." + "x"):
        r = c.get("/api/patients", headers=[(b"authorization", f"Bearer {token}".encode())])
        _status(r, 401)
    del c.headers["Authorization"]
    cookie = "gaitdash_session=" + "é.ü"
    _status(c.get("/api/patients", headers=[(b"cookie", cookie.encode())]), 401)
