"""Checks before a process opens the clinic database: one process per data directory, and a
database file that is what it claims to be.

``lock_data_dir(data_dir)`` takes an exclusive ``fcntl.flock`` on ``<data_dir>/gaitdash.lock``
(the file holds the PID of the holder) and keeps it until the returned lock is released or
the process ends; the kernel drops it when the process dies, even on ``kill -9``, so a stale
file never blocks a restart. ``check_database_file(url, init=...)`` refuses an existing empty
file, a file holding other tables only, and a damaged or unreadable file, before any
migration touches it. Only SQLite files are checked; other URLs pass through.
"""

from __future__ import annotations

import fcntl
import os
import sqlite3
import struct
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from sqlalchemy.engine import make_url

from .errors import DatabaseDamaged, DatabaseEmpty, DatabaseUnusable, DataDirInUse

LOCK_NAME = "gaitdash.lock"
_MAGIC = b"SQLite format 3\x00"
_RESTORE = "restore it from a backup made with 'gaitdash backup', or move it away to start afresh"


class DataDirLock:
    """An exclusive lock on a file, held while this object lives (or until ``release``)."""

    def __init__(self, path: Path, fd: int):
        self.path = path
        self._fd: int | None = fd

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # closing the descriptor drops the flock
            self._fd = None

    def __enter__(self) -> DataDirLock:
        return self

    def __exit__(self, *_exc) -> None:
        self.release()


def _read_pid(fd: int) -> int | None:
    try:
        text = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
        return int(text) if text else None
    except (OSError, ValueError):
        return None


def _lock_file(path: Path, what: str) -> DataDirLock:
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o600)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        pid = _read_pid(fd)
        os.close(fd)
        holder = f"PID {pid}" if pid else "PID unknown"
        raise DataDirInUse(
            f"another gaitdash process ({holder}) is already using {what}: stop it first, "
            "or give this one another --data-dir",
            pid,
        ) from None
    except BaseException:
        os.close(fd)
        raise
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
    return DataDirLock(path, fd)


def sqlite_path(url: str) -> Path | None:
    """The file of a SQLite URL (None for in-memory databases and other backends)."""
    u = make_url(url)
    if u.get_backend_name() != "sqlite" or u.database in (None, "", ":memory:"):
        return None
    if "mode=memory" in str(u):
        return None
    return Path(u.database).expanduser().resolve()


def lock_data_dir(data_dir: str | os.PathLike[str], database_url: str | None = None) -> list:
    """Lock ``data_dir`` for this process (``DataDirInUse`` if another process holds it).

    When ``database_url`` is a SQLite file, ``<file>.lock`` next to it is locked too,
    wherever the file is (inside ``data_dir`` as well: a second server given this data
    directory's database from another data directory must meet the same lock),
    so two data directories cannot share one database. Returns the locks; keep them for as
    long as the database is in use.
    """
    root = Path(data_dir).expanduser().resolve()
    locks = [_lock_file(root / LOCK_NAME, f"the data directory {root}")]
    db = sqlite_path(database_url) if database_url else None
    if db is not None:
        if not db.parent.is_dir():
            locks[0].release()
            raise DatabaseUnusable(f"the folder of the database file {db} does not exist")
        try:
            locks.append(_lock_file(db.with_name(db.name + ".lock"), f"the database {db}"))
        except BaseException:
            locks[0].release()
            raise
    return locks


def check_database_file(url: str, *, init: bool = False) -> None:
    """Refuse a SQLite database file that exists but cannot be the clinic's database.

    A missing file is a first start (the migrations create it). An empty file, or a SQLite
    file without gaitdash's tables, raises ``DatabaseEmpty`` unless ``init`` is true (then
    the migrations build the schema in it). A file that is not a SQLite database, is
    truncated or fails ``PRAGMA quick_check`` raises ``DatabaseDamaged`` (``init`` does not
    override it: the file may still be recoverable). Never writes to the file.
    """
    path = sqlite_path(url)
    if path is None or not os.path.lexists(path):
        return
    if path.is_dir():
        raise DatabaseUnusable(f"the database path {path} is a folder, not a database file")
    try:
        with open(path, "rb") as f:
            header = f.read(100)
        size = path.stat().st_size
    except OSError as exc:
        raise DatabaseUnusable(
            f"cannot read the database file {path} ({exc.strerror or exc}): "
            "check that it exists and that this account may read and write it"
        ) from None
    if size == 0:
        if init:
            return
        raise DatabaseEmpty(
            f"the database file {path} exists but is empty: if this is a new installation "
            "start once with --init; otherwise restore the database from a backup made with "
            "'gaitdash backup' (an empty file would let anyone create the first administrator)"
        )
    if len(header) < 100 or not header.startswith(_MAGIC):
        raise DatabaseDamaged(
            f"the database file {path} is damaged (not a SQLite database): {_RESTORE}"
        )
    _check_size(path, header, size)
    tables = _read_tables(path)
    if "alembic_version" in tables or init:
        return
    if not tables:
        raise DatabaseEmpty(
            f"the database file {path} holds no tables: if this is a new installation start "
            "once with --init; otherwise restore it from a backup made with 'gaitdash backup'"
        )
    shown = ", ".join(sorted(tables)[:5]) + (", ..." if len(tables) > 5 else "")
    raise DatabaseEmpty(
        f"the database file {path} is not a gaitdash database (it holds other tables: {shown}): "
        "check --data-dir / --database-url, or give --init to add gaitdash's tables to it"
    )


def _check_size(path: Path, header: bytes, size: int) -> None:
    """A file shorter than the page count its header records is truncated (unless a WAL with
    frames is next to it: a checkpoint may have been cut short, SQLite recovers that)."""
    (page_size,) = struct.unpack(">H", header[16:18])
    page_size = 65536 if page_size == 1 else page_size
    (changes,) = struct.unpack(">I", header[24:28])
    (pages,) = struct.unpack(">I", header[28:32])
    (valid_for,) = struct.unpack(">I", header[92:96])
    wal = Path(str(path) + "-wal")
    wal_frames = wal.exists() and wal.stat().st_size > 32
    if pages and changes == valid_for and size < pages * page_size and not wal_frames:
        raise DatabaseDamaged(
            f"the database file {path} is damaged (truncated: {size} bytes of "
            f"{pages * page_size}): {_RESTORE}"
        )


def _read_tables(path: Path) -> set[str]:
    try:
        conn = sqlite3.connect(path, timeout=5)
    except sqlite3.Error as exc:
        raise DatabaseDamaged(f"the database file {path} is damaged ({exc}): {_RESTORE}") from None
    try:
        conn.execute("PRAGMA query_only = ON")  # look, never touch
        names = {
            r[0]
            for r in conn.execute(
                "SELECT name FROM sqlite_master WHERE type = 'table' AND name NOT LIKE 'sqlite_%'"
            )
        }
        problems = [r[0] for r in conn.execute("PRAGMA quick_check(3)")]
    except sqlite3.OperationalError as exc:
        if "locked" in str(exc):
            raise DatabaseUnusable(
                f"the database file {path} is locked by another program: close it and try again"
            ) from None
        raise DatabaseDamaged(f"the database file {path} is damaged ({exc}): {_RESTORE}") from None
    except sqlite3.DatabaseError as exc:
        raise DatabaseDamaged(f"the database file {path} is damaged ({exc}): {_RESTORE}") from None
    finally:
        conn.close()
    if problems != ["ok"]:
        detail = "; ".join(problems)[:200]
        raise DatabaseDamaged(f"the database file {path} is damaged ({detail}): {_RESTORE}")
    return names


@contextmanager
def damage_reported(url: str) -> Iterator[None]:
    """Turn SQLite's "not a database" / "malformed" errors inside the block into one
    ``DatabaseDamaged`` naming the file (errors such as "locked" pass through)."""
    try:
        yield
    except Exception as exc:
        orig = getattr(exc, "orig", exc)
        if isinstance(orig, sqlite3.DatabaseError) and not isinstance(
            orig, sqlite3.OperationalError
        ):
            path = sqlite_path(url) or url
            raise DatabaseDamaged(
                f"the database file {path} is damaged ({orig}): {_RESTORE}"
            ) from exc
        raise
