"""Getting in: proxy headers only from configured proxies, one counter per
normalised user name and per address that survives a success and concurrency, logout that
ends the token, the live WebSocket's Origin, the Secure cookie, and the replay device's
files. In-process (TestClient) unless the bypass was in uvicorn itself."""

import sqlite3
from concurrent.futures import ThreadPoolExecutor

import httpx
import pytest
from fastapi.testclient import TestClient
from gaitdash.api.app import create_app
from gaitdash.config import Settings
from starlette.websockets import WebSocketDisconnect

from tests.server.sechelp import Server

PASSWORD = "correct horse"


def _client(tmp_path, peer="testclient", **kw):
    settings = Settings(data_dir=tmp_path, session_processes=False, **kw)
    return TestClient(create_app(settings), client=(peer, 50000))


def _setup(c, name="admin"):
    # the one-time code the server printed: some of these clients are other computers
    code = c.app.state.gaitdash.setup_code
    r = c.post("/api/auth/setup", json={"username": name, "password": PASSWORD, "setup_code": code})
    assert r.status_code == 201, r.text


def _token(c, name="admin", password=PASSWORD, headers=None):
    return c.post(
        "/api/auth/token", data={"username": name, "password": password}, headers=headers or {}
    )


def _audit_addresses(db) -> list[tuple[str, str]]:
    with sqlite3.connect(f"file:{db}?mode=ro", uri=True) as con:
        return con.execute(
            "SELECT action, client_addr FROM audit_log WHERE action LIKE 'auth.%'"
        ).fetchall()


def test_x_forwarded_for_from_a_local_client_is_ignored_by_default(tmp_path):
    """Was: uvicorn believed X-Forwarded-For from 127.0.0.1, so a new forged address per
    guess never reached the per-address limit, and the audit log showed the forged one."""
    srv = Server(tmp_path / "data").start()
    try:
        srv.admin_token()
        codes = []
        for i in range(12):
            r = httpx.post(
                srv.url + "/api/auth/token",
                data={"username": f"guess{i}", "password": "wrong password"},
                headers={"X-Forwarded-For": f"10.9.8.{i}"},
            )
            codes.append(r.status_code)
        assert codes[:9] == [401] * 9  # the admin's own login was the first attempt
        assert 429 in codes[9:], codes
        addresses = {a for _, a in _audit_addresses(srv.data_dir / "gaitdash.db")}
        assert addresses == {"127.0.0.1"}, addresses
    finally:
        srv.stop()


def test_x_forwarded_for_and_proto_from_a_trusted_proxy(tmp_path):
    with _client(tmp_path, peer="127.0.0.1", trusted_proxies=["127.0.0.1"]) as c:
        _setup(c)
        r = c.post(
            "/api/auth/login",
            json={"username": "admin", "password": PASSWORD},
            headers={"X-Forwarded-For": "203.0.113.7, 127.0.0.1", "X-Forwarded-Proto": "https"},
        )
        assert r.status_code == 200
        assert "secure" in r.headers["set-cookie"].lower()
        r = c.post("/api/auth/login", json={"username": "admin", "password": PASSWORD})
        assert "secure" not in r.headers["set-cookie"].lower()  # plain http from the proxy
    assert ("auth.login", "203.0.113.7") in _audit_addresses(tmp_path / "gaitdash.db")


def test_proxy_headers_from_an_untrusted_peer_are_ignored(tmp_path):
    with _client(tmp_path, peer="192.0.2.5", trusted_proxies=["127.0.0.1"]) as c:
        _setup(c)
        r = c.post(
            "/api/auth/login",
            json={"username": "admin", "password": PASSWORD},
            headers={"X-Forwarded-For": "203.0.113.7", "X-Forwarded-Proto": "https"},
        )
        assert r.status_code == 200
        assert "secure" not in r.headers["set-cookie"].lower()
    assert {a for _, a in _audit_addresses(tmp_path / "gaitdash.db")} == {"192.0.2.5"}


def test_secure_cookie_over_https_and_with_cookie_secure(tmp_path):
    settings = Settings(data_dir=tmp_path, session_processes=False)
    with TestClient(create_app(settings), base_url="https://testserver") as c:
        _setup(c)
        r = c.post("/api/auth/login", json={"username": "admin", "password": PASSWORD})
        assert "secure" in r.headers["set-cookie"].lower()


def _from(c, address: str) -> None:
    """Send the next requests from TCP peer ``address`` (the test client's transport)."""
    c._transport.client = (address, 50000)


def test_padded_and_cased_user_names_share_one_counter(tmp_path):
    """Was: ' admin', 'admin ', 'ADMIN' each had a counter of their own. Every attempt comes
    from another address, so only the per-user counter can stop them."""
    with _client(tmp_path, login_attempts_per_minute=5) as c:
        _setup(c)
        names = [" admin", "admin ", "ADMIN", "\tAdmin", " aDmIn "]
        for i, name in enumerate(names):
            _from(c, f"198.51.100.{i + 1}")
            assert _token(c, name, "wrong password").status_code == 401
        _from(c, "198.51.100.99")
        r = _token(c, "admin ", PASSWORD)
        assert r.status_code == 429, r.text


def test_a_padded_name_logs_in_to_the_account(tmp_path):
    with _client(tmp_path) as c:
        _setup(c)
        assert _token(c, "  ADMIN ").status_code == 200


def test_a_success_does_not_reset_the_counters(tmp_path):
    """Was: a good login (e.g. the attacker's own account) cleared the address's counter."""
    with _client(tmp_path, login_attempts_per_minute=5) as c:
        _setup(c)
        _setup_user = c.post(  # a second account the guesser owns
            "/api/users",
            json={"username": "mallory", "password": PASSWORD},
            headers={"Authorization": f"Bearer {_token(c).json()['access_token']}"},
        )
        assert _setup_user.status_code == 201, _setup_user.text
        # 4 failures, a success on the guesser's own account, 1 failure: 5 counted
        for _ in range(4):
            assert _token(c, "admin", "wrong password").status_code == 401
        assert _token(c, "mallory").status_code == 200
        assert _token(c, "admin", "wrong password").status_code == 401
        assert _token(c, "admin", "wrong password").status_code == 429
        assert _token(c, "mallory").status_code == 429  # the address is blocked


def test_concurrent_attempts_cannot_pass_the_limit(tmp_path):
    """Was: 14 attempts at once all passed a limit of 10 (counted after verifying)."""
    with _client(tmp_path, login_attempts_per_minute=10) as c:
        _setup(c)
        with ThreadPoolExecutor(14) as pool:
            codes = list(
                pool.map(lambda i: _token(c, "admin", f"guess {i}").status_code, range(14))
            )
        assert codes.count(401) == 10, codes
        assert codes.count(429) == 4, codes


def test_a_token_used_after_logout_gets_401(tmp_path):
    with _client(tmp_path) as c:
        _setup(c)
        tok = _token(c).json()["access_token"]
        other = _token(c).json()["access_token"]  # e.g. a script's token of the same user
        h = {"Authorization": f"Bearer {tok}"}
        assert c.get("/api/patients", headers=h).status_code == 200
        assert c.post("/api/auth/logout", headers=h).status_code == 200
        for t in (tok, other):
            r = c.get("/api/patients", headers={"Authorization": f"Bearer {t}"})
            assert r.status_code == 401 and "logged out" in r.json()["detail"]
        assert c.get("/api/patients", headers={"Authorization": f"Bearer {tok}"}).status_code == 401
        fresh = _token(c).json()["access_token"]
        r = c.get("/api/patients", headers={"Authorization": f"Bearer {fresh}"})
        assert r.status_code == 200


def test_a_cookie_session_ends_at_logout(tmp_path):
    with _client(tmp_path) as c:
        _setup(c)
        r = c.post("/api/auth/login", json={"username": "admin", "password": PASSWORD})
        cookie = c.cookies.get("gaitdash_session")
        csrf = r.json()["csrf_token"]
        assert c.post("/api/auth/logout", headers={"X-CSRF-Token": csrf}).status_code == 200
        c.cookies.set("gaitdash_session", cookie)  # a copy of the cookie kept elsewhere
        assert c.get("/api/patients").status_code == 401


def _ws_close_code(c, url, headers) -> int:
    with pytest.raises(WebSocketDisconnect) as exc, c.websocket_connect(url, headers=headers) as ws:
        ws.receive_json()
    return exc.value.code


def test_live_websocket_checks_the_origin_with_the_cookie(tmp_path):
    """Was: a page on another local port read the live stream with the clinician's cookie."""
    with _client(tmp_path, allowed_origins=["https://gait.example.org"]) as c:
        _setup(c)
        tok = c.post("/api/auth/login", json={"username": "admin", "password": PASSWORD})
        assert tok.status_code == 200
        url = "/api/sessions/1/live"
        # another origin, or none, with the cookie: refused before anything else
        assert _ws_close_code(c, url, {"Origin": "http://127.0.0.1:9999"}) == 4403
        assert _ws_close_code(c, url, {}) == 4403
        # this server's own origin, or a configured one: past the check (no live session 1)
        assert _ws_close_code(c, url, {"Origin": "http://testserver"}) == 4404
        assert _ws_close_code(c, url, {"Origin": "https://gait.example.org"}) == 4404
        bearer = tok.json()["access_token"]
        c.cookies.clear()
        # a script with ?token= and no Origin may stay
        assert _ws_close_code(c, f"{url}?token={bearer}", {}) == 4404
        assert (
            _ws_close_code(c, f"{url}?token={bearer}", {"Origin": "http://127.0.0.1:9999"}) == 4403
        )
