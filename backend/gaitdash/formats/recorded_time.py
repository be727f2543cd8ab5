"""When a recording was made, as its file says (not when it was uploaded).

A recording CSV's ``# recorded_at: 2026-03-10T14:05:00+01:00`` comment (also
``recording_start``, ``start_time``, ``date_time``), or an Xsens export's ``// Start Time:
...`` header line, as the file's reader puts them in ``Recording.metadata``. ISO 8601, with
or without a zone: a time without one is the recording computer's clock, taken to be the
clinic's zone. "Unknown", an empty value, text that is not a time, or a time after now
gives None: the time is then unknown and is said so ("recorded: unknown, imported on ...").
"""

from __future__ import annotations

from collections.abc import Mapping
from datetime import UTC, datetime, tzinfo

__all__ = ["RECORDED_AT_KEYS", "recorded_at"]

#: the metadata keys read, in this order (compared without case, spaces or underscores)
RECORDED_AT_KEYS = ("recorded_at", "recording_start", "start_time", "date_time")


def _norm(key: str) -> str:
    return "".join(ch for ch in key.lower() if ch.isalnum())


def recorded_at(
    metadata: Mapping[str, str], zone: tzinfo | None = None, now: datetime | None = None
) -> datetime | None:
    """The recording's own start time (aware, UTC) from its ``metadata``, or None."""
    by_key = {_norm(k): str(v).strip() for k, v in metadata.items()}
    for key in RECORDED_AT_KEYS:
        value = by_key.get(_norm(key))
        if not value or value.lower() in ("unknown", "none", "n/a", "-"):
            continue
        try:
            t = datetime.fromisoformat(value)
        except ValueError:
            continue
        if t.tzinfo is None:
            t = t.replace(tzinfo=zone or UTC)
        t = t.astimezone(UTC)
        if t > (now or datetime.now(UTC)) or t.year < 1990:
            continue
        return t
    return None
