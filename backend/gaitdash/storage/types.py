"""Column types shared by the models: timezone-aware UTC timestamps, JSON-safe values."""

from __future__ import annotations

import math
from datetime import UTC, datetime
from typing import Any

import numpy as np
from sqlalchemy import DateTime
from sqlalchemy.engine import Dialect
from sqlalchemy.types import TypeDecorator


def utcnow() -> datetime:
    """The current time, timezone-aware, in UTC."""
    return datetime.now(UTC)


class UTCDateTime(TypeDecorator[datetime]):
    """A timestamp that is always timezone-aware UTC in Python.

    PostgreSQL stores it as ``timestamp with time zone``. SQLite has no time zone type, so the
    value is stored as naive UTC text (fixed width, so text order is time order) and the UTC
    zone is put back on read. Naive datetimes are refused on write: whether one meant local
    time or UTC cannot be guessed. Migrations render this type as ``sa.DateTime(timezone=True)``
    (see ``migrations/env.py``) so that they never import the application.
    """

    impl = DateTime(timezone=True)
    cache_ok = True

    def process_bind_param(self, value: datetime | None, dialect: Dialect) -> datetime | None:
        if value is None:
            return None
        if not isinstance(value, datetime):
            raise TypeError(f"expected a datetime, got {type(value).__name__}")
        if value.tzinfo is None or value.tzinfo.utcoffset(value) is None:
            raise ValueError(f"naive datetime {value.isoformat()}: give a timezone-aware one")
        value = value.astimezone(UTC)
        if dialect.name == "sqlite":
            value = value.replace(tzinfo=None)
        return value

    def process_result_value(self, value: datetime | None, dialect: Dialect) -> datetime | None:
        if value is None:
            return None
        if value.tzinfo is None:
            return value.replace(tzinfo=UTC)
        return value.astimezone(UTC)


def jsonable(value: Any) -> Any:
    """``value`` made storable in a JSON column on SQLite and PostgreSQL alike.

    numpy arrays and scalars become lists and Python numbers, tuples become lists, and
    non-finite floats become ``None`` (JSON has no NaN; PostgreSQL's json type rejects it,
    and ``gaitdash analyze``'s summary.json already writes ``null`` for them).
    """
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, np.generic):
        return jsonable(value.item())
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if value is None or isinstance(value, (str, bool, int)):
        return value
    raise TypeError(f"cannot store a {type(value).__name__} in a JSON column")
