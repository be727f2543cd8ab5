"""The one error hierarchy of gaitdash: every error raised on purpose, by any layer.

:class:`GaitdashError` is the base of the core's, the formats', the devices', the storage
layer's and the services' errors; each class says how the API answers it (``status``,
``kind``) and whether its message is meant for the user (``public``; otherwise the API logs
it and answers in general words). The API maps them in one handler. Imports nothing.
"""

from __future__ import annotations


class GaitdashError(Exception):
    """Base of every error gaitdash raises on purpose; ``str(exc)`` is in the user's words."""

    status: int = 400  #: HTTP status of the API's answer
    kind: str = "error"  #: the ``error`` field of the API's answer
    public: bool = True  #: False: logged, and the user gets a general sentence
