"""The API outlives its session processes when memory runs out, with the real
kernel OOM killer: a real ``gaitdash serve`` moved into a memory cgroup (v1) of its own, with
a limit a few sessions past what it holds, and the cap lifted. Sessions are opened until the
kernel kills one: it must be a session process (``oom_score_adj`` 500), never the API, and
the API reports that session as killed and goes on serving.

Needs root and a writable cgroup-v1 memory hierarchy (``/sys/fs/cgroup/memory``); elsewhere
the test is skipped with that reason.
"""

from __future__ import annotations

import contextlib
import os
import time
import uuid
from pathlib import Path

import httpx
import pytest
from gaitdash.testing.procs import Server, session_processes, wait_no_session_processes
from gaitdash.testing.sessions import login

CGROUP_ROOT = Path("/sys/fs/cgroup/memory")
MB = 1024 * 1024


def _cgroup_v1_writable() -> bool:
    if os.geteuid() != 0 or not (CGROUP_ROOT / "memory.limit_in_bytes").exists():
        return False
    probe = CGROUP_ROOT / f"gaitdash-probe-{uuid.uuid4().hex[:8]}"
    try:
        probe.mkdir()
        probe.rmdir()
    except OSError:
        return False
    return True


pytestmark = pytest.mark.skipif(
    not _cgroup_v1_writable(), reason="needs root and a writable cgroup-v1 memory hierarchy"
)


def _oom_kills(cg: Path) -> int:
    for line in (cg / "memory.oom_control").read_text().splitlines():
        if line.startswith("oom_kill "):
            return int(line.split()[1])
    return 0


def test_the_oom_killer_takes_a_session_never_the_api(tmp_path):
    cg = CGROUP_ROOT / f"gaitdash-test-{uuid.uuid4().hex[:8]}"
    cg.mkdir()
    srv = Server(tmp_path / "data", env={"GAITDASH_MAX_LIVE_SESSIONS": "50"}).start()
    c = httpx.Client(base_url=srv.url, timeout=60)
    sids: list[int] = []
    h: dict = {}
    try:
        h, _ = login(c)
        pid = c.post("/api/patients", json={"name": "Memory"}, headers=h).json()["id"]
        with contextlib.suppress(OSError):  # not every kernel moves the charges
            (cg / "memory.move_charge_at_immigrate").write_text("3")
        (cg / "cgroup.procs").write_text(str(srv.proc.pid))  # its children follow it
        usage = int((cg / "memory.usage_in_bytes").read_text())
        # room for about three idle sessions (about 110 MB each) beyond what is charged
        # (the API's memory, where the kernel moved its charges); the API is in the cgroup,
        # so it is one of the OOM killer's candidates either way
        (cg / "memory.limit_in_bytes").write_text(str(usage + 350 * MB))
        killed_at = None
        for _ in range(8):
            r = c.post(
                f"/api/patients/{pid}/sessions",
                json={"device": {"driver": "simulator"}},
                headers=h,
            )
            if r.status_code == 201:
                sids.append(r.json()["id"])
            time.sleep(2)  # the new process grows to its idle size
            if _oom_kills(cg):
                killed_at = len(sids)
                break
        assert killed_at is not None, "memory never ran out: the limit is too high"
        time.sleep(1)
        assert srv.proc.poll() is None, "the OOM killer took the API"
        assert c.get("/api/health").status_code == 200
        states = [c.get(f"/api/sessions/{sid}", headers=h).json() for sid in sids]
        dead = [s for s in states if s.get("live", {}).get("state") == "closed"]
        alive = len(session_processes(srv.proc.pid))
        print(
            f"OOM: {len(sids)} sessions opened, {_oom_kills(cg)} killed by the kernel, "
            f"{alive} still running; the API lives"
        )
        print(f"  sessions the API reports killed: {len(dead)} of {len(sids)} started")
        if dead:  # killed after it had started: said in words
            assert "killed (SIGKILL" in dead[0]["live"]["detail"], dead[0]["live"]
    finally:
        for sid in sids:
            with contextlib.suppress(httpx.HTTPError):  # the API may be gone (a failure)
                c.post(f"/api/sessions/{sid}/close", headers=h)
        if srv.proc.poll() is None:
            wait_no_session_processes(srv.proc.pid)
        srv.stop()
        with contextlib.suppress(OSError):
            srv.proc.wait(10)
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            try:
                cg.rmdir()
                break
            except OSError:
                time.sleep(0.2)
