"""The append-only audit log."""

from __future__ import annotations

from collections.abc import Mapping
from datetime import datetime
from typing import Any

from sqlalchemy import select

from ..models import AuditLog, User
from ..types import utcnow
from .base import _aware, _json, _Repo, _text


class AuditRepo(_Repo):
    """The append-only audit log: ``append`` and ``list``, nothing else."""

    def append(
        self,
        action: str,
        *,
        user_id: int | None = None,
        username: str | None = None,
        entity: str | None = None,
        entity_id: int | str | None = None,
        detail: Mapping[str, Any] | None = None,
        client_addr: str | None = None,
        at: datetime | None = None,
    ) -> AuditLog:
        """Record ``action`` ('patient.read', 'patient.update', 'trial.export', ...).
        ``username`` is copied from the user when only ``user_id`` is given."""
        if user_id is not None and username is None:
            user = self.session.get(User, user_id)
            username = user.username if user is not None else None
        row = AuditLog(
            at=_aware(at, "at") or utcnow(),
            user_id=user_id,
            username=_text(username, "username", max_len=64),
            action=_text(action, "action", max_len=64, required=True),
            entity=_text(entity, "entity", max_len=32),
            entity_id=None if entity_id is None else _text(str(entity_id), "entity_id", max_len=64),
            detail=_json(dict(detail or {}), "detail"),
            client_addr=_text(client_addr, "client_addr", max_len=64),
        )
        self.session.add(row)
        self.session.flush()
        return row

    def list(
        self,
        *,
        entity: str | None = None,
        entity_id: int | str | None = None,
        user_id: int | None = None,
        action: str | None = None,
        since: datetime | None = None,
        until: datetime | None = None,
        limit: int | None = 100,
        offset: int = 0,
        newest_first: bool = True,
    ) -> list[AuditLog]:
        """Entries matching every filter given, ordered by time (then insertion order),
        newest first unless ``newest_first=False``. ``action`` ending in '.*' matches a prefix
        ('patient.*'). ``since`` is inclusive, ``until`` exclusive."""
        stmt = select(AuditLog)
        if entity is not None:
            stmt = stmt.where(AuditLog.entity == entity)
        if entity_id is not None:
            stmt = stmt.where(AuditLog.entity_id == str(entity_id))
        if user_id is not None:
            stmt = stmt.where(AuditLog.user_id == user_id)
        if action is not None:
            if action.endswith(".*"):
                stmt = stmt.where(AuditLog.action.startswith(action[:-1], autoescape=True))
            else:
                stmt = stmt.where(AuditLog.action == action)
        if since is not None:
            stmt = stmt.where(AuditLog.at >= _aware(since, "since"))
        if until is not None:
            stmt = stmt.where(AuditLog.at < _aware(until, "until"))
        if newest_first:
            stmt = stmt.order_by(AuditLog.at.desc(), AuditLog.id.desc())
        else:
            stmt = stmt.order_by(AuditLog.at, AuditLog.id)
        stmt = stmt.offset(offset)
        if limit is not None:
            stmt = stmt.limit(limit)
        return list(self.session.scalars(stmt))
