"""A fresh clinic cannot be claimed from afar. A request whose ``Host`` names a
host the server does not know (a DNS-rebinding page) is refused before anything runs, and
the first administrator can be made from another computer only with the one-time code the
server printed on its console. Before, any page that could reach the server, under any
name, could create the first administrator of a data dir whose database was missing."""

from __future__ import annotations

import logging

import pytest
from fastapi.testclient import TestClient
from gaitdash.api.app import create_app
from gaitdash.api.middleware import host_ok, known_host_names
from gaitdash.config import Settings

PASSWORD = "correct horse"
ADMIN = {"username": "admin", "password": PASSWORD}


@pytest.mark.parametrize(
    ("header", "ok"),
    [
        ("localhost:8000", True),
        ("LOCALHOST.", True),
        ("127.0.0.1:8000", True),
        ("[::1]:8000", True),
        ("192.168.1.20:8000", True),  # an address: the connection reached us by it
        ("clinic.example", True),  # configured
        ("evil.example:8000", False),  # a rebinding name
        ("localhost.evil.example", False),
        ("", False),
    ],
)
def test_host_names(header, ok):
    assert host_ok(header, known_host_names("127.0.0.1", ["clinic.example"])) is ok


def test_listening_everywhere_knows_this_machines_name():
    import socket

    names = known_host_names("0.0.0.0", [])
    assert socket.gethostname().lower() in names and "localhost" in names


def test_an_unknown_host_name_is_refused_before_anything(tmp_path):
    settings = Settings(data_dir=tmp_path, session_processes=False, allowed_hosts=[])
    with TestClient(create_app(settings), base_url="http://evil.example") as c:
        for url in ("/api/health", "/api/auth/setup", "/"):
            r = c.get(url)
            assert r.status_code == 400, (url, r.text)
            assert r.json()["error"] == "unknown_host"
        assert c.post("/api/auth/setup", json=ADMIN).status_code == 400
    with TestClient(create_app(settings), base_url="http://localhost:8000") as c:
        assert c.get("/api/auth/setup").json()["needs_setup"] is True  # nobody claimed it


def test_setup_from_another_computer_needs_the_printed_code(tmp_path, caplog):
    caplog.set_level(logging.WARNING, logger="gaitdash.api.app")
    app = create_app(Settings(data_dir=tmp_path, session_processes=False))
    with TestClient(app, client=("192.0.2.7", 50000)) as c:
        printed = [r.getMessage() for r in caplog.records if "set-up code" in r.getMessage()]
        assert len(printed) == 1
        code = printed[0].rsplit(" ", 1)[-1]
        assert code == app.state.gaitdash.setup_code and len(code) == 9
        for body in (ADMIN, {**ADMIN, "setup_code": "AAAA-AAAA"}):
            r = c.post("/api/auth/setup", json=body)
            assert r.status_code == 403, r.text
            assert "set-up code printed on the server's console" in r.json()["detail"]
        assert c.get("/api/auth/setup").json()["needs_setup"] is True
        r = c.post("/api/auth/setup", json={**ADMIN, "setup_code": code.lower()})
        assert r.status_code == 201, r.text
        assert app.state.gaitdash.setup_code is None  # used up
        assert c.post("/api/auth/token", data=ADMIN).status_code == 200


def test_setup_on_the_server_itself_needs_no_code(tmp_path):
    app = create_app(Settings(data_dir=tmp_path, session_processes=False))
    with TestClient(app, client=("127.0.0.1", 50000)) as c:
        assert c.post("/api/auth/setup", json=ADMIN).status_code == 201


def test_no_code_is_printed_once_an_account_exists(tmp_path, caplog):
    with TestClient(create_app(Settings(data_dir=tmp_path, session_processes=False))) as c:
        assert c.post("/api/auth/setup", json=ADMIN).status_code == 201
    caplog.clear()
    caplog.set_level(logging.WARNING, logger="gaitdash.api.app")
    app = create_app(Settings(data_dir=tmp_path, session_processes=False))
    with TestClient(app):
        assert app.state.gaitdash.setup_code is None
    assert not [r for r in caplog.records if "set-up code" in r.getMessage()]
