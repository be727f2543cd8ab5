"""The one error hierarchy of gaitdash: every error raised on purpose, by any layer.

:class:`GaitdashError` is the base of the core's, the formats', the devices', the storage
layer's and the services' errors; each class says how the API answers it (``status``,
``kind``) and whether its message is meant for the user (``public``; otherwise the API logs
it and answers in general words). The API maps them in one handler. Imports nothing.

:class:`NotFound` and :class:`Conflict` are the two kinds every layer shares: the storage
layer raises them from its repositories, the services from their checks, and the API sees
the one class of each (``storage.errors`` and ``services.errors`` re-export them).
"""

from __future__ import annotations


class GaitdashError(Exception):
    """Base of every error gaitdash raises on purpose; ``str(exc)`` is in the user's words."""

    status: int = 400  #: HTTP status of the API's answer
    kind: str = "error"  #: the ``error`` field of the API's answer
    public: bool = True  #: False: logged, and the user gets a general sentence


_NO_ID = object()


class NotFound(GaitdashError, LookupError):
    """The thing asked for does not exist (or is not visible to this user).

    ``NotFound("patient", 7)`` says "patient 7 not found" and keeps ``entity`` and
    ``entity_id``; ``NotFound("<a sentence>")`` says the sentence (``entity`` None)."""

    status, kind, public = 404, "not_found", True  # public: also under StorageError

    def __init__(self, what: str, entity_id: object = _NO_ID):
        if entity_id is _NO_ID:
            super().__init__(what)
            self.entity: str | None = None
            self.entity_id: object = None
        else:
            super().__init__(f"{what} {entity_id} not found")
            self.entity = what
            self.entity_id = entity_id


class Conflict(GaitdashError):
    """The request does not fit the current state or a rule of the stored data (uniqueness,
    state: e.g. recording before calibrating)."""

    status, kind, public = 409, "conflict", True  # public: also under StorageError
