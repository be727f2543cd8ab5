"""Real ``gaitdash`` processes for tests: a server on a free localhost port, and one-shot
commands, with the environment and options a test asks for."""

import os
import signal
import socket
import subprocess
import sys
import time

import httpx


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def gaitdash(*args, env=None, stdin=None, timeout=60) -> subprocess.CompletedProcess:
    """Run ``python -m gaitdash.cli ARGS`` to completion."""
    return subprocess.run(
        [sys.executable, "-m", "gaitdash.cli", *map(str, args)],
        input=stdin,
        capture_output=True,
        text=True,
        timeout=timeout,
        env={**os.environ, **(env or {})},
    )


class Server:
    """``gaitdash serve`` on a free port; ``start()`` waits for /api/health."""

    def __init__(self, data_dir, *extra, env=None):
        self.data_dir = data_dir
        self.extra = [str(x) for x in extra]
        self.env = {**os.environ, **(env or {})}
        self.port = free_port()
        self.proc = None

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def spawn(self) -> subprocess.Popen:
        cmd = [sys.executable, "-m", "gaitdash.cli", "serve", "--port", str(self.port)]
        cmd += ["--data-dir", str(self.data_dir), "--log-level", "warning", *self.extra]
        self.proc = subprocess.Popen(
            cmd,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=self.env,
        )
        return self.proc

    def start(self, timeout=60) -> "Server":
        self.spawn()
        deadline = time.time() + timeout
        while time.time() < deadline:
            if self.proc.poll() is not None:
                break
            try:
                if httpx.get(self.url + "/api/health", timeout=1).status_code == 200:
                    return self
            except httpx.HTTPError:
                time.sleep(0.2)
        self.proc.kill()
        out, err = self.proc.communicate()
        raise RuntimeError(f"server did not start: {out[-1000:]} {err[-2000:]}")

    def finish(self, timeout=60) -> tuple[int, str, str]:
        """Wait for a server expected to exit by itself: (status, stdout, stderr)."""
        try:
            out, err = self.proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            out, err = self.proc.communicate()
            raise AssertionError(f"the server did not exit: {out} {err}") from None
        return self.proc.returncode, out, err

    def kill9(self) -> None:
        os.kill(self.proc.pid, signal.SIGKILL)
        self.proc.communicate(timeout=10)

    def stop(self) -> None:
        if self.proc and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.communicate(timeout=15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.communicate()
