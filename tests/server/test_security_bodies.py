"""Memory exhaustion before login, against a real ``gaitdash serve``: chunked
bodies over the limit get 413 as they arrive, unauthenticated requests get 401 before their
body is read, and a gzip bomb is refused while it inflates. Memory: the server's VmRSS
before, and its peak (VmHWM) after."""

import json
import time
import zlib

import pytest

from tests.server.sechelp import Server, stream_request, zeros

MB = 1024 * 1024


@pytest.fixture(scope="module")
def srv(tmp_path_factory):
    s = Server(tmp_path_factory.mktemp("sec") / "data").start()
    s.token = s.admin_token()
    yield s
    s.stop()


def _grew(srv, before) -> int:
    return srv.memory()["VmHWM"] - before["VmRSS"]


def _error(body: bytes, kind: str) -> dict:
    out = json.loads(body)
    assert set(out) == {"error", "detail"} and out["error"] == kind, out
    return out


def test_chunked_json_body_over_the_limit_is_refused_as_it_arrives(srv):
    before = srv.memory(reset=True)
    t0 = time.monotonic()
    status, body, sent = stream_request(
        srv.port,
        "/api/patients",
        zeros(200 * MB),
        headers={"Authorization": f"Bearer {srv.token}", "Content-Type": "application/json"},
    )
    assert status == 413
    assert "larger than" in _error(body, "too_large")["detail"]
    assert sent < 32 * MB  # the server stopped reading at the 1 MB limit
    assert time.monotonic() - t0 < 30
    grew = _grew(srv, before)
    print(f"chunked 200 MB JSON: RSS {before['VmRSS'] / MB:.0f} MB, peak after +{grew / MB:.0f} MB")
    assert grew < 40 * MB


def test_chunked_upload_over_the_limit_is_refused_without_holding_it(srv):
    before = srv.memory(reset=True)
    boundary = "gaitdashboundary"
    head = (
        f'--{boundary}\r\nContent-Disposition: form-data; name="file"; filename="a.csv"\r\n'
        "Content-Type: text/csv\r\n\r\n"
    ).encode()

    def body():
        yield head
        yield from zeros(200 * MB, 256 * 1024)

    status, out, sent = stream_request(
        srv.port,
        "/api/sessions/1/trials/import",
        body(),
        headers={
            "Authorization": f"Bearer {srv.token}",
            "Content-Type": f"multipart/form-data; boundary={boundary}",
        },
    )
    assert status == 413, out
    _error(out, "too_large")
    assert sent < 100 * MB  # stopped at the 64 MB upload limit, not 200 MB
    grew = _grew(srv, before)
    print(f"chunked 200 MB upload: RSS {before['VmRSS'] / MB:.0f} MB, peak +{grew / MB:.0f} MB")
    assert grew < 48 * MB


@pytest.mark.parametrize("chunked", [True, False])
@pytest.mark.parametrize("path", ["/api/patients", "/api/sessions/1/trials/import"])
def test_unauthenticated_big_post_gets_401_before_the_body_is_read(srv, chunked, path):
    before = srv.memory(reset=True)
    t0 = time.monotonic()
    status, body, sent = stream_request(
        srv.port,
        path,
        zeros(50 * MB),
        headers={
            "Content-Type": "multipart/form-data; boundary=b"
            if path.endswith("/import")
            else "application/json"
        },
        content_length=None if chunked else 50 * MB,
    )
    took = time.monotonic() - t0  # (the body is zeros: a multipart parser would spool it)
    assert status == 401
    assert "log in" in _error(body, "unauthorized")["detail"]
    assert sent < 16 * MB  # answered while most of the body was still unsent
    assert took < 10
    assert _grew(srv, before) < 16 * MB


def _gzip_bomb(inflated: int) -> bytes:
    z = zlib.compressobj(9, zlib.DEFLATED, 31)
    block = b"\0" * MB
    parts = [z.compress(block) for _ in range(inflated // MB)]
    parts.append(z.flush())
    return b"".join(parts)


def test_gzip_bomb_is_refused_while_it_inflates(srv):
    bomb = _gzip_bomb(1024 * MB)  # 1 GB of zeros in about 1 MB
    assert len(bomb) < 2 * MB
    boundary = "gaitdashboundary"
    payload = (
        (
            f'--{boundary}\r\nContent-Disposition: form-data; name="file"; '
            'filename="walk.csv.gz"\r\nContent-Type: application/gzip\r\n\r\n'
        ).encode()
        + bomb
        + f"\r\n--{boundary}--\r\n".encode()
    )
    before = srv.memory(reset=True)
    t0 = time.monotonic()
    status, body, _ = stream_request(
        srv.port,
        "/api/sessions/1/trials/import",
        [payload[i : i + MB] for i in range(0, len(payload), MB)],
        headers={
            "Authorization": f"Bearer {srv.token}",
            "Content-Type": f"multipart/form-data; boundary={boundary}",
        },
        content_length=len(payload),
    )
    assert status == 413, body
    assert "inflates to more than" in _error(body, "too_large")["detail"]
    assert time.monotonic() - t0 < 30
    grew = _grew(srv, before)
    print(f"1 GB gzip bomb: RSS {before['VmRSS'] / MB:.0f} MB, peak after +{grew / MB:.0f} MB")
    assert grew < 200 * MB  # the 128 MB inflate limit, not 1 GB


def test_server_still_answers(srv):
    import httpx

    r = httpx.get(srv.url + "/api/patients", headers={"Authorization": f"Bearer {srv.token}"})
    assert r.status_code == 200
