"""The repositories' base class and the validators every repository shares."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from datetime import datetime
from typing import Any, Literal, TypeVar, overload

import numpy as np
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session as OrmSession

from .. import limits
from ..errors import InvalidValue, NotFound
from ..models import Base
from ..types import jsonable

M = TypeVar("M", bound=Base)


def _aware(value: datetime | None, what: str) -> datetime | None:
    if value is None:
        return None
    if not isinstance(value, datetime) or value.tzinfo is None or value.utcoffset() is None:
        raise InvalidValue(f"{what} must be a timezone-aware datetime, got {value!r}")
    return value


@overload
def _choice(
    value: str | None, allowed: Sequence[str], what: str, *, nullable: Literal[False]
) -> str: ...
@overload
def _choice(
    value: str | None, allowed: Sequence[str], what: str, *, nullable: bool
) -> str | None: ...
def _choice(value: str | None, allowed: Sequence[str], what: str, *, nullable: bool) -> str | None:
    if value is None and nullable:
        return None
    if value not in allowed:
        raise InvalidValue(f"{what} must be one of {', '.join(allowed)}; got {value!r}")
    return value


@overload
def _text(value: str | None, what: str, *, max_len: int, required: Literal[True]) -> str: ...
@overload
def _text(value: str | None, what: str, *, max_len: int, required: bool = ...) -> str | None: ...
def _text(value: str | None, what: str, *, max_len: int, required: bool = False) -> str | None:
    """``value`` stripped; empty becomes None (or an error when required)."""
    if value is None:
        if required:
            raise InvalidValue(f"{what} is required")
        return None
    if not isinstance(value, str):
        raise InvalidValue(f"{what} must be text, got {type(value).__name__}")
    value = value.strip()
    if not value:
        if required:
            raise InvalidValue(f"{what} is required")
        return None
    if len(value) > max_len:
        raise InvalidValue(f"{what} is longer than {max_len} characters")
    return value


def _positive(value: float | None, what: str) -> float | None:
    if value is None:
        return None
    v = float(value)
    if not np.isfinite(v) or v <= 0:
        raise InvalidValue(f"{what} must be a positive number, got {value!r}")
    return v


def _placement(value: Mapping[str, Any] | None) -> dict[str, str]:
    """A sensor placement ({sensor: where}), within the limits of :mod:`.limits`."""
    out = dict(value or {})
    if len(out) > limits.PLACEMENT_ENTRIES:
        raise InvalidValue(f"sensor_placement has more than {limits.PLACEMENT_ENTRIES} entries")
    for k, v in out.items():
        if not isinstance(k, str) or not isinstance(v, str):
            raise InvalidValue("sensor_placement maps sensor names to text")
        if len(k) > limits.PLACEMENT_KEY or len(v) > limits.PLACEMENT_VALUE:
            raise InvalidValue(
                f"sensor_placement: names up to {limits.PLACEMENT_KEY} characters, "
                f"places up to {limits.PLACEMENT_VALUE}"
            )
    return out


def _id_list(value: Any, what: str) -> list[int] | None:
    """A list of distinct positive ids (order kept), or None."""
    if value is None:
        return None
    if not isinstance(value, (list, tuple)) or not all(
        isinstance(x, int) and not isinstance(x, bool) and 0 < x <= limits.MAX_ID for x in value
    ):
        raise InvalidValue(f"{what} must be a list of ids, got {value!r}")
    return list(dict.fromkeys(int(x) for x in value))


def _json(value: Any, what: str) -> Any:
    try:
        return jsonable(value)
    except TypeError as exc:
        raise InvalidValue(f"{what}: {exc}") from exc


class _Repo:
    def __init__(self, session: OrmSession):
        self.session = session

    def _require(self, model: type[M], entity: str, id_: int) -> M:
        row = self.session.get(model, id_)
        if row is None:
            raise NotFound(entity, id_)
        return row

    def _unique_write(
        self,
        change: Callable[[], None],
        duplicate: Callable[[], bool],
        error: Exception,
    ) -> None:
        """Apply ``change`` and flush inside a SAVEPOINT; a uniqueness failure becomes ``error``.

        The SAVEPOINT is opened before the change (``begin_nested`` flushes what is already
        pending first), so a failed insert or update is undone alone and the caller's unit of
        work carries on. Other integrity errors propagate unchanged.
        """
        try:
            with self.session.begin_nested():
                change()
        except IntegrityError:
            if duplicate():
                raise error from None
            raise
