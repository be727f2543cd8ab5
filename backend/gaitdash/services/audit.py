"""The audit log as the services write it: one entry per audited action.

``record(s, ...)`` appends inside the caller's unit of work, so an audited change and its
entry commit (or roll back) together. ``record_alone(factory, ...)`` is for long reads done
in a read-only snapshot (reports, exports, analyses): the entry is one short write after
the read. ``user`` is anything with ``id`` and ``username`` (None: nobody logged in);
``client`` the client's address as the server saw it."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol

from ..storage.db import unit_of_work
from ..storage.repositories import AuditRepo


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
