"""The audit log as the services write it: one entry per audited action.

``record(s, ...)`` appends inside the caller's unit of work, so an audited change and its
entry commit (or roll back) together. ``record_alone(factory, ...)`` is for long reads done
in a read-only snapshot (reports, exports, analyses): the entry is one short write after
the read. ``user`` is anything with ``id`` and ``username`` (None: nobody logged in);
``client`` the client's address as the server saw it.

``record_read(factory, ...)`` is the entry of a read: it waits at most
:data:`READ_AUDIT_WAIT_S` for the write lock, and when the database cannot be written just
then (locked by a long write, disk full) the entry is kept in memory, with its own time, and
written before the next one that can be: the read is still answered (a clinician can look at
a patient while the disk is full) and no entry is lost while the server runs. At most
:data:`MAX_PENDING` entries wait; past that, reads are refused (503) until the database can
be written again."""

from __future__ import annotations

import logging
import threading
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol

from sqlalchemy.exc import OperationalError

from ..storage.db import quick_write, unit_of_work
from ..storage.repositories import AuditRepo
from ..storage.types import utcnow
from .errors import StorageUnavailable

log = logging.getLogger(__name__)

#: how long the audit entry of a read waits for the write lock (s) before it is kept pending
READ_AUDIT_WAIT_S = 0.25
#: audit entries of reads kept in memory while the database cannot be written
MAX_PENDING = 10_000
_setup_lock = threading.Lock()


@dataclass
class _Pending:
    """A database's audit entries of reads not yet written, and who may write them."""

    entries: deque[dict[str, Any]]
    lock: threading.Lock  # guards entries
    flush: threading.Lock  # one writer of the entries at a time: none written twice


def _pending_of(factory) -> _Pending:
    """The pending entries of ``factory``'s database (kept on the factory: one per database,
    so a process with two databases never writes one's entries into the other)."""
    info = factory.kw.setdefault("info", {})
    with _setup_lock:
        p = info.get("audit_pending")
        if p is None:
            p = info["audit_pending"] = _Pending(deque(), threading.Lock(), threading.Lock())
    return p


class Actor(Protocol):
    """Who did it: a logged-in user's id and name (None: unknown)."""

    @property
    def id(self) -> int | None: ...

    @property
    def username(self) -> str | None: ...


@dataclass(frozen=True)
class By:
    """An :class:`Actor` from its id and name; the name is looked up when only the id is
    given (``AuditRepo.append``)."""

    id: int | None
    username: str | None


def record(
    s,
    action: str,
    user: Actor | None,
    client: str | None,
    entity: str | None = None,
    entity_id: int | str | None = None,
    detail: Mapping[str, Any] | None = None,
) -> None:
    """Append one entry (``action`` such as 'patient.update') in the open unit of work ``s``."""
    AuditRepo(s).append(
        action,
        user_id=user.id if user is not None else None,
        username=user.username if user is not None else None,
        entity=entity,
        entity_id=entity_id,
        detail=dict(detail or {}),
        client_addr=client,
    )


def record_alone(
    factory,
    action: str,
    user: Actor | None,
    client: str | None,
    entity: str | None = None,
    entity_id: int | str | None = None,
    detail: Mapping[str, Any] | None = None,
) -> None:
    """Append one entry in its own short unit of work (after a read in a read-only session)."""
    with unit_of_work(factory) as s:
        record(s, action, user, client, entity, entity_id, detail)


def _entry(action, user, client, entity, entity_id, detail) -> dict[str, Any]:
    return {
        "action": action,
        "user_id": user.id if user is not None else None,
        "username": user.username if user is not None else None,
        "entity": entity,
        "entity_id": entity_id,
        "detail": dict(detail or {}),
        "client_addr": client,
        "at": utcnow(),
    }


def pending_count(factory) -> int:
    """Audit entries of reads waiting in memory for ``factory``'s database to be writable."""
    return len(_pending_of(factory).entries)


def record_read(
    factory,
    action: str,
    user: Actor | None,
    client: str | None,
    entity: str | None = None,
    entity_id: int | str | None = None,
    detail: Mapping[str, Any] | None = None,
) -> None:
    """The audit entry of a read, after it (see the module docstring): written with the
    entries still pending before it, or kept pending when the database cannot be written."""
    entry = _entry(action, user, client, entity, entity_id, detail)
    pending = _pending_of(factory)
    with pending.lock:
        if len(pending.entries) >= MAX_PENDING:
            raise StorageUnavailable(
                "the database cannot be written and too many reads wait to be recorded: "
                "try again when the disk has room or the database is free"
            )
        pending.entries.append(entry)
    _write_pending(factory, READ_AUDIT_WAIT_S)


def flush_pending(factory, wait_s: float = 5.0) -> int:
    """Write the pending entries of reads now (at shutdown); the number still unwritten
    (logged as lost when the process ends with them)."""
    _write_pending(factory, wait_s)
    return pending_count(factory)


def _write_pending(factory, wait_s: float) -> None:
    pending = _pending_of(factory)
    with pending.flush:
        with pending.lock:
            batch = list(pending.entries)
        if not batch:  # another read's write took ours along
            return
        try:
            with quick_write(factory, wait_s) as s:
                repo = AuditRepo(s)
                for e in batch:
                    repo.append(**e)
        except OperationalError as exc:
            log.warning(
                "audit entries kept in memory until the database can be written (%d waiting): %s",
                len(batch),
                str(exc.orig) if exc.orig is not None else exc,
            )
            return
        with pending.lock:
            for _ in batch:  # written: only the entries added since stay
                pending.entries.popleft()
