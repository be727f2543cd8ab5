"""The condition of a walk: footwear, walking aid, speed instruction, a note.

A visit often holds walks of different conditions (barefoot and with an orthosis, at the
self-selected speed and fast); averaging them gives a gait that is neither. Each walk
carries a condition from a small fixed vocabulary plus free text, and the visit pools per
condition (``services/session_pool.py``). The **canonical label** ("barefoot · self-selected",
"orthosis · stick · fast") names the group: walks with the same label pool together. It is
made of the fixed fields only (the note is free text and never splits a group); a walking
aid of "none" is the same as an aid not given and is not printed.

Pure Python: no I/O. :func:`normalise_condition` checks a condition given by a client or
read from the database and raises :class:`ConditionError` in words.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from .errors import CoreError

__all__ = [
    "AIDS",
    "FOOTWEAR",
    "NOTE_MAX",
    "NOT_GIVEN",
    "SPEEDS",
    "ConditionError",
    "condition_label",
    "normalise_condition",
]

FOOTWEAR = ("barefoot", "shoes", "orthosis")
AIDS = ("none", "stick", "crutches", "frame", "other")
SPEEDS = ("self-selected", "slow", "fast")
NOTE_MAX = 500
#: the label of a walk without a condition (or with only a note, or "no aid")
NOT_GIVEN = "condition not given"

_FIELDS = {"footwear": FOOTWEAR, "walking_aid": AIDS, "speed": SPEEDS}
_AID_WORDS = {"stick": "stick", "crutches": "crutches", "frame": "frame", "other": "other aid"}


class ConditionError(CoreError):
    """A walk's condition is not one of the choices."""


def normalise_condition(value: Mapping[str, Any] | None) -> dict[str, str | None] | None:
    """``{footwear, walking_aid, speed, note}`` with every field a choice or None (the note:
    stripped text up to :data:`NOTE_MAX` characters); None for no condition at all.
    Unknown keys or values raise :class:`ConditionError` naming the choices."""
    if value is None:
        return None
    if not isinstance(value, Mapping):
        raise ConditionError("the walk's condition must be an object (footwear, walking aid, …)")
    unknown = set(value) - {*_FIELDS, "note"}
    if unknown:
        raise ConditionError(
            f"unknown part of the walk's condition: {', '.join(sorted(map(str, unknown)))} "
            "(the parts are footwear, walking_aid, speed and note)"
        )
    out: dict[str, str | None] = {}
    for key, choices in _FIELDS.items():
        v = value.get(key)
        if v is not None and v not in choices:
            what = key.replace("_", " ")
            raise ConditionError(f"{what} must be one of {', '.join(choices)} (got {v!r})")
        out[key] = v
    note = value.get("note")
    if note is not None and not isinstance(note, str):
        raise ConditionError("the condition's note must be text")
    note = (note or "").strip() or None
    if note is not None and len(note) > NOTE_MAX:
        raise ConditionError(f"the condition's note is longer than {NOTE_MAX} characters")
    out["note"] = note
    return out if any(v is not None for v in out.values()) else None


def condition_label(value: Mapping[str, Any] | None) -> str:
    """The canonical label the visit groups by: "barefoot · self-selected" (footwear, aid,
    speed in that order; an aid of "none" left out); :data:`NOT_GIVEN` without any."""
    if not value:
        return NOT_GIVEN
    parts = [
        value.get("footwear"),
        _AID_WORDS.get(value.get("walking_aid") or ""),
        value.get("speed"),
    ]
    words = [p for p in parts if p]
    return " · ".join(words) if words else NOT_GIVEN
