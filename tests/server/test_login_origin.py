"""A page of another origin cannot lock the clinic's users out: its login posts are refused
(403, in words) before the login limiter counts them, so the user logs in from gaitdash's
own page right after a flood. Before, the limiter counted them against the user's name and
the real login answered 429 for a minute after every flood."""

import pytest
from fastapi.testclient import TestClient
from gaitdash.api.app import create_app
from gaitdash.config import Settings

PASSWORD = "correct horse"
FOREIGN = [
    {"Origin": "http://localhost:9999"},  # another local origin (another port)
    {"Origin": "http://evil.example"},
    {"Origin": "null"},  # a sandboxed frame or a file:// page
    {"Sec-Fetch-Site": "same-site"},  # another port of this host, no Origin sent
    {"Sec-Fetch-Site": "cross-site"},
]


@pytest.fixture()
def c(tmp_path):
    settings = Settings(data_dir=tmp_path, session_processes=False, login_attempts_per_minute=5)
    with TestClient(create_app(settings)) as client:
        r = client.post("/api/auth/setup", json={"username": "admin", "password": PASSWORD})
        assert r.status_code == 201, r.text
        yield client


@pytest.mark.parametrize("headers", FOREIGN)
def test_a_foreign_page_cannot_spend_a_users_attempts(c, headers):
    for _ in range(12):
        bad = {"username": "admin", "password": "wrong password"}
        r = c.post("/api/auth/token", data=bad, headers=headers)
        assert r.status_code == 403, r.text
        assert "another site" in r.json()["detail"]
        r = c.post("/api/auth/login", json=bad, headers=headers)
        assert r.status_code == 403, r.text
    own = {"Origin": "http://testserver", "Sec-Fetch-Site": "same-origin"}
    r = c.post("/api/auth/login", json={"username": "admin", "password": PASSWORD}, headers=own)
    assert r.status_code == 200, r.text
    # a script (no Origin) still logs in, and its failures still count
    good = {"username": "admin", "password": PASSWORD}
    assert c.post("/api/auth/token", data=good).status_code == 200
    codes = [
        c.post("/api/auth/token", data={"username": "admin", "password": "nope"}).status_code
        for _ in range(6)
    ]
    assert codes[:5] == [401] * 5 and codes[5] == 429, codes


def test_setup_from_a_foreign_page_is_refused(tmp_path):
    settings = Settings(data_dir=tmp_path, session_processes=False)
    with TestClient(create_app(settings)) as client:
        body = {"username": "mallory", "password": PASSWORD}
        r = client.post("/api/auth/setup", json=body, headers={"Origin": "http://evil.example"})
        assert r.status_code == 403, r.text
        assert client.get("/api/auth/setup").json()["needs_setup"] is True


def test_an_allowed_origin_logs_in(tmp_path):
    settings = Settings(
        data_dir=tmp_path, session_processes=False, allowed_origins=["https://clinic.example"]
    )
    with TestClient(create_app(settings)) as client:
        body = {"username": "admin", "password": PASSWORD}
        hdr = {"Origin": "https://clinic.example"}
        assert client.post("/api/auth/setup", json=body, headers=hdr).status_code == 201
        assert client.post("/api/auth/login", json=body, headers=hdr).status_code == 200
