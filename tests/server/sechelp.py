"""Helpers of the security tests: a real ``gaitdash serve`` with extra environment, raw
HTTP requests whose bodies stream from a generator, and the server's memory."""

from __future__ import annotations

import select
import socket

import httpx
from gaitdash.testing.procs import Server as _Server


class Server(_Server):
    """The real-server harness's ``gaitdash serve`` with its memory and an administrator's
    token."""

    def reset_peak(self) -> None:
        """Start VmHWM afresh at the current RSS (``clear_refs`` 5, Linux 4.0+)."""
        with open(f"/proc/{self.proc.pid}/clear_refs", "w") as f:
            f.write("5")

    def memory(self, reset: bool = False) -> dict[str, int]:
        """VmRSS (now) and VmHWM (peak so far, or since ``reset``) of the server, in bytes."""
        if reset:
            self.reset_peak()
        out = {}
        with open(f"/proc/{self.proc.pid}/status") as f:
            for line in f:
                key, _, value = line.partition(":")
                if key in ("VmRSS", "VmHWM"):
                    out[key] = int(value.split()[0]) * 1024
        return out

    def admin_token(self, name="admin", password="correct horse") -> str:
        r = httpx.post(self.url + "/api/auth/setup", json={"username": name, "password": password})
        assert r.status_code == 201, r.text
        r = httpx.post(self.url + "/api/auth/token", data={"username": name, "password": password})
        assert r.status_code == 200, r.text
        return r.json()["access_token"]


def stream_request(
    port: int,
    path: str,
    chunks,
    *,
    headers: dict | None = None,
    content_length: int | None = None,
    timeout: float = 60.0,
) -> tuple[int, bytes, int]:
    """POST ``chunks`` (an iterable of bytes) to 127.0.0.1:port, chunked unless
    ``content_length`` is given; stop sending as soon as the server answers or closes.

    Returns (status, response body, bytes of body sent)."""
    sock = socket.create_connection(("127.0.0.1", port), timeout=timeout)
    lines = [f"POST {path} HTTP/1.1", f"Host: 127.0.0.1:{port}"]
    lines += [f"{k}: {v}" for k, v in (headers or {}).items()]
    if content_length is None:
        lines.append("Transfer-Encoding: chunked")
    else:
        lines.append(f"Content-Length: {content_length}")
    sock.sendall(("\r\n".join(lines) + "\r\n\r\n").encode())
    sent = 0
    try:
        for chunk in chunks:
            if select.select([sock], [], [], 0)[0]:
                break  # the server has answered (or closed): stop sending
            frame = chunk if content_length is not None else b"%x\r\n%s\r\n" % (len(chunk), chunk)
            sock.sendall(frame)
            sent += len(chunk)
        else:
            if content_length is None:
                sock.sendall(b"0\r\n\r\n")
    except (BrokenPipeError, ConnectionResetError):
        pass
    data = b""
    try:
        while True:
            part = sock.recv(65536)
            if not part:
                break
            data += part
            head, sep, body = data.partition(b"\r\n\r\n")
            if sep:
                length = next(
                    (
                        int(line.split(b":", 1)[1])
                        for line in head.split(b"\r\n")
                        if line.lower().startswith(b"content-length:")
                    ),
                    None,
                )
                if length is not None and len(body) >= length:
                    break
    except (ConnectionResetError, TimeoutError):
        pass
    finally:
        sock.close()
    assert data.startswith(b"HTTP/1.1 "), data[:200]
    status = int(data.split(b" ", 2)[1])
    return status, data.partition(b"\r\n\r\n")[2], sent


def zeros(total: int, chunk: int = 64 * 1024):
    """``total`` zero bytes in chunks (a generator: nothing is held in memory)."""
    block = b"0" * chunk
    left = total
    while left > 0:
        n = min(chunk, left)
        yield block[:n]
        left -= n
