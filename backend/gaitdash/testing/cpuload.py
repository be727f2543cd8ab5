"""A busy machine for timing-sensitive tests: more CPU-bound processes than cores."""

import contextlib
import os
import subprocess
import sys


@contextlib.contextmanager
def busy_cpu(per_core: int = 2, total: int | None = None):
    """Run ``per_core`` x cores spinning Python processes (or ``total`` of them), at normal
    priority, meanwhile; yields how many."""
    n = per_core * (os.cpu_count() or 1) if total is None else total
    # at normal priority even when the caller runs raised (niceness is inherited)
    code = (
        "import os\n"
        "try:\n    os.setpriority(os.PRIO_PROCESS, 0, max(0, os.getpriority(os.PRIO_PROCESS, 0)))\n"
        "except OSError:\n    pass\n"
        "while True: pass"
    )
    procs = [subprocess.Popen([sys.executable, "-c", code]) for _ in range(n)]
    try:
        yield n
    finally:
        for p in procs:
            p.kill()
        for p in procs:
            p.wait()
