"""Real ``gaitdash`` processes for tests and benches: a server on a free localhost port, and
one-shot commands, with the environment and options a test asks for."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import IO, Any


def free_port() -> int:
    """A TCP port on 127.0.0.1 that is free now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def gaitdash(
    *args: Any, env: dict[str, str] | None = None, stdin: str | None = None, timeout: float = 60
) -> subprocess.CompletedProcess[str]:
    """Run ``python -m gaitdash.cli ARGS`` to completion (``timeout`` in seconds)."""
    return subprocess.run(
        [sys.executable, "-m", "gaitdash.cli", *map(str, args)],
        input=stdin,
        capture_output=True,
        text=True,
        timeout=timeout,
        env={**os.environ, **(env or {})},
    )


class Server:
    """``gaitdash serve`` on a free port; ``start()`` waits for /api/health.

    Its output goes to pipes (read by :meth:`finish`), or with ``log_path`` to that file
    (a server that runs for a whole test module must not fill a pipe nobody reads)."""

    def __init__(
        self,
        data_dir: os.PathLike[str] | str,
        *extra: Any,
        env: dict[str, str] | None = None,
        log_path: os.PathLike[str] | str | None = None,
    ):
        self.data_dir = data_dir
        self.extra = [str(x) for x in extra]
        self.env = {**os.environ, **(env or {})}
        self.port = free_port()
        self.proc: subprocess.Popen[str] | None = None
        self.log_path = log_path
        self._log: IO[str] | None = None

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def spawn(self) -> subprocess.Popen[str]:
        """Start the server process (without waiting for it to answer)."""
        cmd = [sys.executable, "-m", "gaitdash.cli", "serve", "--port", str(self.port)]
        cmd += ["--data-dir", str(self.data_dir), "--log-level", "warning", *self.extra]
        out: IO[str] | int
        err: int
        if self.log_path is not None:
            self._log = open(self.log_path, "w")  # closed in stop()
            out, err = self._log, subprocess.STDOUT
        else:
            out = err = subprocess.PIPE
        self.proc = subprocess.Popen(cmd, stdout=out, stderr=err, text=True, env=self.env)
        return self.proc

    def log(self) -> str:
        """The end of the server's log file ("" without one)."""
        if not self.log_path:
            return ""
        try:
            with open(self.log_path) as f:
                return f.read()[-4000:]
        except OSError:
            return ""

    def start(self, timeout: float = 60) -> Server:
        """Spawn the server and wait up to ``timeout`` seconds for /api/health to answer."""
        import httpx

        proc = self.spawn()
        deadline = time.time() + timeout
        while time.time() < deadline:
            if proc.poll() is not None:
                break
            try:
                if httpx.get(self.url + "/api/health", timeout=1).status_code == 200:
                    return self
            except httpx.HTTPError:
                time.sleep(0.2)
        proc.kill()
        out, err = proc.communicate()
        if self.log_path is not None:
            self.stop()
            raise RuntimeError(f"server did not start within {timeout:g} s:\n{self.log()}")
        raise RuntimeError(f"server did not start: {out[-1000:]} {err[-2000:]}")

    def _running(self) -> subprocess.Popen[str]:
        if self.proc is None:
            raise RuntimeError("the server was not started")
        return self.proc

    def finish(self, timeout: float = 60) -> tuple[int, str, str]:
        """Wait for a server expected to exit by itself: (status, stdout, stderr)."""
        proc = self._running()
        try:
            out, err = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, err = proc.communicate()
            raise AssertionError(f"the server did not exit: {out} {err}") from None
        return proc.returncode, out, err

    def kill9(self) -> None:
        """SIGKILL the server and reap it (up to 10 s)."""
        proc = self._running()
        os.kill(proc.pid, signal.SIGKILL)
        proc.communicate(timeout=10)

    def stop(self, timeout: float = 15) -> None:
        """SIGINT the server and wait up to ``timeout`` seconds for it (then kill it); close
        its log."""
        if self.proc and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.communicate(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.communicate()
        if self._log is not None:
            self._log.close()
            self._log = None


def session_processes(server_pid: int) -> set[int]:
    """The PIDs of a server's live session processes: its ``multiprocessing`` children
    (spawned with ``spawn_main``), not its resource tracker. Zombies are left out."""
    out = subprocess.run(
        ["ps", "-ww", "--ppid", str(server_pid), "-o", "pid=,stat=,args="],
        capture_output=True,
        text=True,
    ).stdout
    pids = set()
    for line in out.splitlines():
        pid, stat, args = line.split(None, 2)
        if "spawn_main" in args and "resource_tracker" not in args and not stat.startswith("Z"):
            pids.add(int(pid))
    return pids


def new_session_process(server_pid: int, before: set[int], timeout: float = 10.0) -> int:
    """The one session process of ``server_pid`` that is not in ``before`` (a session was
    just opened)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        new = session_processes(server_pid) - before
        if len(new) == 1:
            return new.pop()
        time.sleep(0.1)
    raise AssertionError(f"no single new session process: {session_processes(server_pid)}")


def wait_no_session_processes(server_pid: int, timeout: float = 15.0) -> None:
    """Fail unless every session process of ``server_pid`` is gone within ``timeout``."""
    deadline = time.monotonic() + timeout
    while (left := session_processes(server_pid)) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not left, f"session processes still running: {left}"


def oom_score_adj(pid: int) -> int:
    """The process's ``/proc/PID/oom_score_adj``."""
    with open(f"/proc/{pid}/oom_score_adj") as f:
        return int(f.read())


def thread_niceness(pid: int) -> set[int]:
    """The niceness of every thread of the process (``/proc/PID/task/*/stat``, field 19)."""
    out = set()
    for task in Path(f"/proc/{pid}/task").iterdir():
        stat = (task / "stat").read_text()
        out.add(int(stat.rsplit(")", 1)[1].split()[16]))  # fields after the name: 3.. -> 19
    return out
