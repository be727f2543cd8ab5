"""The replay device on the server plays only recordings in
``<data dir>/recordings``, by name, and its errors never quote a file's contents (it used to
leak the start of the signing key and /etc/shadow's root line)."""

import os

import pytest
from fastapi.testclient import TestClient
from gaitdash.api.app import create_app
from gaitdash.config import Settings
from gaitdash.formats.recording_csv import write_recording
from gaitdash.lab.simulate import simulate_walk

SECRET = "TOPSECRET-signing-key-do-not-show"


@pytest.fixture()
def c(tmp_path):
    settings = Settings(data_dir=tmp_path, session_processes=False, secret_key=None)
    with TestClient(create_app(settings)) as client:
        r = client.post("/api/auth/setup", json={"username": "admin", "password": "correct horse"})
        assert r.status_code == 201
        tok = client.post(
            "/api/auth/token", data={"username": "admin", "password": "correct horse"}
        ).json()["access_token"]
        client.headers["Authorization"] = f"Bearer {tok}"
        pid = client.post("/api/patients", json={"name": "Test Patient"}).json()["id"]
        client.new_session = lambda device: client.post(
            f"/api/patients/{pid}/sessions", json={"device": {"driver": "replay", **device}}
        )
        client.data_dir = tmp_path
        yield client


def _refused(r, *words):
    assert r.status_code == 400, r.text
    body = r.json()
    assert set(body) == {"error", "detail"}
    for w in words:
        assert w in body["detail"], body
    assert SECRET not in r.text and "root:" not in r.text
    return body["detail"]


def test_a_path_is_refused(c):
    (c.data_dir / "notes.csv").write_text(SECRET + "\n")
    for path in ("/etc/shadow", "/etc/passwd", str(c.data_dir / "notes.csv")):
        _refused(c.new_session({"path": path}), "by name")


@pytest.mark.parametrize(
    "name",
    ["../secret.key", "/etc/shadow", "sub/walk.csv", "..", "secret.key", "walk.txt", "", "a\0.csv"],
)
def test_names_outside_the_folder_are_refused(c, name):
    (c.data_dir / "recordings").mkdir(exist_ok=True)
    _refused(c.new_session({"recording": name}), "recording")


def test_a_symlink_out_of_the_folder_is_refused(c):
    rec = c.data_dir / "recordings"
    rec.mkdir(exist_ok=True)
    (c.data_dir / "key.csv").write_text(SECRET + "\n")
    os.symlink(c.data_dir / "key.csv", rec / "key.csv")
    _refused(c.new_session({"recording": "key.csv"}), "no recording")


def test_errors_never_quote_the_file(c):
    rec = c.data_dir / "recordings"
    rec.mkdir(exist_ok=True)
    (rec / "bad.csv").write_text(f"{SECRET},x,y\n1,2,3\n")
    detail = _refused(c.new_session({"recording": "bad.csv"}), "not a valid recording")
    assert str(c.data_dir) not in detail


def test_a_recording_in_the_folder_plays(c):
    rec = c.data_dir / "recordings"
    rec.mkdir(exist_ok=True)
    write_recording(rec / "walk.csv", simulate_walk(duration_s=2.0, seed=1).recording())
    r = c.new_session({"recording": "walk.csv", "speed": 5.0})
    assert r.status_code == 201, r.text
    assert c.post(f"/api/sessions/{r.json()['id']}/close").status_code == 200
