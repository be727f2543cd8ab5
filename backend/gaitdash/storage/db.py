"""Engine, sessions and the unit of work.

``make_engine(url)`` returns an engine whose SQLite connections are all set up the same way
(WAL, foreign keys, busy timeout, ``synchronous=NORMAL``) and whose transactions are real
SQLite transactions: SQLAlchemy emits ``BEGIN`` itself (the recipe of SQLAlchemy's SQLite
documentation), so reads are repeatable, SAVEPOINTs nest properly and migrations' DDL rolls
back on failure. Sessions made by ``session_factory`` start their transaction with
``BEGIN IMMEDIATE``: nearly every request writes (the audit log records reads too), and a
deferred transaction that reads and then writes fails at once with "database is locked" when
another connection committed in between, whereas ``BEGIN IMMEDIATE`` waits for the write lock
(up to ``busy_timeout``). Readers are never blocked in WAL mode; writers queue. Keep write
transactions short; use ``read_only=True`` sessions for long reads (exports, reports).

Nothing here runs at import time: no engine or settings are created until asked for.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from sqlalchemy import Engine, MetaData, create_engine, event
from sqlalchemy.engine import make_url
from sqlalchemy.orm import Session, sessionmaker
from sqlalchemy.pool import StaticPool

from .errors import ReadOnlySession, StorageError

#: Constraint and index names, so that migrations can name what they alter (SQLite batch mode
#: needs names) and the names are the same on SQLite and PostgreSQL. Keep names under 63 chars.
NAMING_CONVENTION: dict[str, str] = {
    "ix": "ix_%(table_name)s_%(column_0_N_name)s",
    "uq": "uq_%(table_name)s_%(column_0_N_name)s",
    "ck": "ck_%(table_name)s_%(constraint_name)s",
    "fk": "fk_%(table_name)s_%(column_0_name)s_%(referred_table_name)s",
    "pk": "pk_%(table_name)s",
}


def make_metadata() -> MetaData:
    return MetaData(naming_convention=NAMING_CONVENTION)


DEFAULT_BUSY_TIMEOUT_MS = 5000
_BEGIN_OPTION = "gaitdash_sqlite_begin"


def sqlite_url(path: str | Path) -> str:
    """The SQLAlchemy URL of a SQLite database file (absolute path)."""
    return "sqlite:///" + str(Path(path).expanduser().resolve())


def make_engine(
    url: str,
    *,
    busy_timeout_ms: int = DEFAULT_BUSY_TIMEOUT_MS,
    foreign_keys: bool = True,
    echo: bool = False,
    **engine_kwargs: Any,
) -> Engine:
    """An engine for ``url``. For SQLite, every new connection gets:

    - ``PRAGMA busy_timeout`` (wait for a lock instead of failing at once),
    - ``PRAGMA journal_mode=WAL`` (readers never block the writer nor the other way round;
      a file database must end up in WAL mode or ``StorageError`` is raised),
    - ``PRAGMA synchronous=NORMAL`` (in WAL mode a commit survives the process being killed;
      a power cut may lose the last commits but never corrupts the file),
    - ``PRAGMA foreign_keys=ON`` (``foreign_keys=False`` is for migrations only: SQLite batch
      mode rebuilds tables, which would otherwise trip or cascade the foreign keys).

    Other databases (PostgreSQL) get a plain engine with ``pool_pre_ping``.
    """
    u = make_url(url)
    if u.get_backend_name() != "sqlite":
        engine_kwargs.setdefault("pool_pre_ping", True)
        return create_engine(u, echo=echo, **engine_kwargs)

    in_memory = u.database in (None, "", ":memory:") or "mode=memory" in str(u)
    connect_args = dict(engine_kwargs.pop("connect_args", {}))
    connect_args.setdefault("check_same_thread", False)  # the pool hands connections across threads
    connect_args.setdefault("timeout", busy_timeout_ms / 1000)
    if in_memory:
        engine_kwargs.setdefault("poolclass", StaticPool)  # one shared in-memory database
    engine = create_engine(u, echo=echo, connect_args=connect_args, **engine_kwargs)

    @event.listens_for(engine, "connect")
    def _on_connect(dbapi_connection, _record) -> None:
        # sqlite3 must not open transactions on its own; the "begin" listener below does.
        dbapi_connection.isolation_level = None
        cur = dbapi_connection.cursor()
        try:
            cur.execute(f"PRAGMA busy_timeout = {int(busy_timeout_ms)}")
            mode = cur.execute("PRAGMA journal_mode = WAL").fetchone()[0]
            if not in_memory and str(mode).lower() != "wal":
                raise StorageError(f"could not switch {u.database} to WAL mode (got {mode!r})")
            cur.execute("PRAGMA synchronous = NORMAL")
            cur.execute(f"PRAGMA foreign_keys = {'ON' if foreign_keys else 'OFF'}")
        finally:
            cur.close()

    @event.listens_for(engine, "begin")
    def _on_begin(conn) -> None:
        mode = conn.get_execution_options().get(_BEGIN_OPTION, "DEFERRED")
        conn.exec_driver_sql("BEGIN IMMEDIATE" if mode == "IMMEDIATE" else "BEGIN")

    return engine


def session_factory(engine: Engine, *, read_only: bool = False) -> sessionmaker[Session]:
    """A ``sessionmaker`` for ``engine`` (``expire_on_commit=False``: objects stay readable
    after the unit of work commits).

    Write sessions (the default) begin with ``BEGIN IMMEDIATE`` on SQLite. ``read_only=True``
    sessions begin a deferred transaction (a consistent snapshot that never takes the write
    lock) and refuse to flush any change (``ReadOnlySession``).
    """
    bind = engine
    if engine.dialect.name == "sqlite" and not read_only:
        bind = engine.execution_options(**{_BEGIN_OPTION: "IMMEDIATE"})
    factory = sessionmaker(
        bind=bind, expire_on_commit=False, info={"read_only": read_only, "engine": engine}
    )
    if read_only:
        event.listen(factory, "before_flush", _refuse_flush)
    return factory


def read_only_twin(factory: sessionmaker[Session]) -> sessionmaker[Session]:
    """The read-only factory on the same engine as ``factory`` (made once, then kept): a
    service given the write factory reads in it without taking the write lock."""
    info = factory.kw.get("info") or {}
    if info.get("read_only"):
        return factory
    twin = info.get("read_twin")
    if twin is None:
        twin = info["read_twin"] = session_factory(info["engine"], read_only=True)
    return twin


@contextmanager
def quick_write(factory: sessionmaker[Session], wait_s: float) -> Iterator[Session]:
    """A write unit of work on ``factory``'s engine that waits at most ``wait_s`` for the
    write lock (SQLite; elsewhere the engine's own wait): for writes a reader must not queue
    behind, such as the audit entry of a read."""
    engine: Engine = (factory.kw.get("info") or {})["engine"]
    if engine.dialect.name != "sqlite":
        with unit_of_work(factory) as s:
            yield s
        return
    with engine.connect() as conn:
        raw = conn.connection.dbapi_connection
        assert raw is not None
        normal_ms = int(raw.execute("PRAGMA busy_timeout").fetchone()[0])
        raw.execute(f"PRAGMA busy_timeout = {int(wait_s * 1000)}")
        # a deferred BEGIN: the first insert takes the write lock, waiting wait_s at most
        session = Session(bind=conn, expire_on_commit=False)
        try:
            yield session
            session.flush()
            conn.commit()
        except BaseException:
            conn.rollback()
            raise
        finally:
            session.close()
            raw.execute(f"PRAGMA busy_timeout = {normal_ms}")  # back to the pool as it was


def _refuse_flush(session: Session, _flush_context, _instances) -> None:
    if session.new or session.dirty or session.deleted:
        raise ReadOnlySession("this session is read-only; use a write session to change data")


@contextmanager
def unit_of_work(factory: sessionmaker[Session]) -> Iterator[Session]:
    """One transaction: commits when the block ends, rolls back if it raises, always closes.

    Services and repositories never commit; this (or the API's request dependency built on it)
    is the only place that does.
    """
    session = factory()
    try:
        yield session
        session.commit()
    except BaseException:
        session.rollback()
        raise
    finally:
        session.close()
