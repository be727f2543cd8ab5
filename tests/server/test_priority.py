"""The server and its session processes ask to run ahead of ordinary programs (a busy
computer then delays reading the sensors and the live display less), and say so in the log
when the OS refuses. Each case runs in a process of its own: niceness cannot be lowered back
without privileges, and pytest's own process must not change."""

import os
import subprocess
import sys

import pytest
from gaitdash.services.capacity import REALTIME_NICE

CHECK = """
import logging, os, sys
logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
if len(sys.argv) > 1:
    os.setuid(int(sys.argv[1]))  # an ordinary user: no CAP_SYS_NICE
from gaitdash.services.capacity import raise_priority
ok = raise_priority("the test")
print("result", ok, os.getpriority(os.PRIO_PROCESS, 0))
"""


def _run(*args: str) -> tuple[str, str]:
    p = subprocess.run(
        [sys.executable, "-c", CHECK, *args], capture_output=True, text=True, timeout=60
    )
    assert p.returncode == 0, p.stderr
    return p.stdout.strip().splitlines()[-1], p.stderr


@pytest.mark.skipif(os.geteuid() != 0, reason="raising the priority needs root here")
def test_raised_when_the_os_allows_it():
    out, log = _run()
    assert out == f"result True {REALTIME_NICE}"
    assert f"runs at raised priority (nice {REALTIME_NICE})" in log


@pytest.mark.skipif(os.geteuid() != 0, reason="needs root to become an ordinary user")
def test_refused_is_said_in_the_log_and_the_process_carries_on():
    out, log = _run("65534")
    assert out == "result False 0"
    assert "could not raise its priority" in log and "CAP_SYS_NICE" in log
