"""Memory of one-off large jobs (imports): one at a time, and freed memory handed back.

CPython's allocator and glibc's malloc keep freed arenas for reuse, so a server that parsed
three 40 MB recordings at once kept ~500 MB it no longer used. :data:`HEAVY_JOB` lets one
such job run at a time (the others wait their turn, each with only its upload in memory);
:func:`release_memory` asks glibc to return the free pages to the operating system.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import gc
import logging
import threading
from collections.abc import Iterator

log = logging.getLogger(__name__)

#: one memory-heavy job (an import's parse and store) at a time in this process
HEAVY_JOB = threading.BoundedSemaphore(1)

_libc: ctypes.CDLL | None = None
_libc_missing = False


def release_memory() -> bool:
    """Collect garbage and give free heap pages back to the OS (glibc ``malloc_trim``);
    False where the C library has no such call (then the memory stays reusable in-process)."""
    global _libc, _libc_missing
    gc.collect()
    if _libc is None and not _libc_missing:
        name = ctypes.util.find_library("c")
        try:
            lib = ctypes.CDLL(name) if name else None
            if lib is None or not hasattr(lib, "malloc_trim"):
                raise OSError("no malloc_trim")
            _libc = lib
        except OSError:
            _libc_missing = True
            log.info("this C library cannot hand freed memory back (no malloc_trim)")
    if _libc is None:
        return False
    _libc.malloc_trim(0)
    return True


@contextlib.contextmanager
def heavy_job() -> Iterator[None]:
    """Run the block as the one heavy job of the process, then release its memory."""
    with HEAVY_JOB:
        try:
            yield
        finally:
            release_memory()
