"""How many live sessions this machine takes: one more is refused before it can exhaust the
machine's memory or cores.

Each live session runs in a process of its own (:mod:`.session_process`), with its own
Python, numpy, scipy, device, aligners and trial writer. Without a cap, 22 idle sessions in
a 2 GiB cgroup brought the OOM killer, which took the API process and every room with it.
The cap is ``Settings.max_live_sessions`` (``GAITDASH_MAX_LIVE_SESSIONS``); by default
:func:`default_max_live_sessions`.
"""

from __future__ import annotations

import contextlib
import logging
import os
import threading
from pathlib import Path

log = logging.getLogger(__name__)

#: the niceness the server and its session processes ask for (lower runs first; ordinary
#: programs run at 0): reading the sensors and the live display come before other work
REALTIME_NICE = -10

#: resident memory of one session process, rounded up from ``bench/session_memory.py``
#: (2026-12-22, the 2-core development machine; VmRSS of the child, ``/proc/<pid>/status``):
#: idle simulator session 109 MB, calibrated 113 MB, after 60 s of recording 119 MB, after
#: its Stop and analysis 135 MB (the API process: 138 MB). RSS counts the shared libraries
#: (numpy, scipy) in every process, so this overstates what each one adds
SESSION_RSS_BYTES = 140 * 1024 * 1024


def cores() -> int:
    """CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def memory_bytes() -> int:
    """The memory this server may use: the machine's (``MemTotal``), or its cgroup's limit
    (``memory.max``, v2; ``memory.limit_in_bytes``, v1) when that is lower."""
    total = _meminfo_total()
    for limit in _cgroup_limits():
        total = min(total, limit)
    return total


def _meminfo_total() -> int:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return 4 * 1024**3  # unknown: assume a small machine


def _cgroup_limits() -> list[int]:
    out: list[int] = []
    try:
        lines = Path("/proc/self/cgroup").read_text().splitlines()
    except OSError:
        return out
    for line in lines:
        parts = line.split(":", 2)
        if len(parts) != 3:
            continue
        rel = parts[2].lstrip("/")
        # the path as listed, and the mount's root (a container sees its own cgroup there)
        if parts[0] == "0":  # cgroup v2
            base, name = Path("/sys/fs/cgroup"), "memory.max"
        elif "memory" in parts[1].split(","):
            base, name = Path("/sys/fs/cgroup/memory"), "memory.limit_in_bytes"
        else:
            continue
        candidates = [base / rel / name, base / name]
        for path in candidates:
            try:
                text = path.read_text().strip()
            except OSError:
                continue
            if text.isdigit() and int(text) < 2**60:  # "max", or v1's "unlimited" figure
                out.append(int(text))
    return out


def default_max_live_sessions(n_cores: int | None = None, memory: int | None = None) -> int:
    """``min(2 x cores + 2, memory / (2 x SESSION_RSS_BYTES))``, at least 1.

    - **Cores.** A room recording at 7 x 100 Hz takes about a third of a core in its process
      (``bench/clinic.py``: 5 rooms on 2 cores kept every sample with the machine otherwise
      idle); 2 per core plus 2 leaves room for rooms that are open but idle.
    - **Memory.** Sessions may take at most half the memory at their measured size: the rest
      is for the API, the database's cache, and analyses and reports, which peak at a few
      hundred MB each. A 2 GiB cgroup: min(6, 7) = 6 on 2 cores, where 22 sessions brought the
      OOM killer; a 1 GiB one: 3.
    """
    n_cores = cores() if n_cores is None else n_cores
    memory = memory_bytes() if memory is None else memory
    return max(1, min(2 * n_cores + 2, memory // (2 * SESSION_RSS_BYTES)))


def raise_priority(who: str, nice: int = REALTIME_NICE) -> bool:
    """Ask the OS to run this process ahead of ordinary programs (niceness ``nice``), so a
    busy computer delays reading the sensors and the live display less. Call it early:
    Linux niceness is per thread, new threads inherit it and those already running are
    moved too. Raising needs root or ``CAP_SYS_NICE`` (systemd: ``Nice=-10``, or
    ``LimitNICE=-10`` for the server to do it itself); when refused, says so in the log and
    carries on. True when it runs raised."""
    if not hasattr(os, "setpriority"):
        log.info("%s: this system offers no process priority; it runs as it is", who)
        return False
    try:
        if os.getpriority(os.PRIO_PROCESS, 0) <= nice:
            return True
        os.setpriority(os.PRIO_PROCESS, 0, nice)
        # threads already running (numpy's BLAS pool) keep their own niceness on Linux
        for tid in _other_threads():
            with contextlib.suppress(OSError):
                os.setpriority(os.PRIO_PROCESS, tid, nice)
    except OSError as exc:
        log.warning(
            "%s: could not raise its priority (%s); on a busy computer the live display "
            "may lag and samples arrive late (they are still kept). Allow it with "
            "CAP_SYS_NICE or the service's Nice=%d",
            who,
            exc.strerror or exc,
            nice,
        )
        return False
    log.info("%s runs at raised priority (nice %d)", who, nice)
    return True


def _other_threads() -> list[int]:
    """The ids of this process's other threads (Linux ``/proc/self/task``; none elsewhere)."""
    try:
        tids = [int(p.name) for p in Path("/proc/self/task").iterdir()]
    except OSError:
        return []
    return [t for t in tids if t != threading.get_native_id()]
