"""Errors of the service layer, by kind; each says its HTTP status (see gaitdash.errors).

The one family the API sees: ``NotFound`` and ``Conflict`` are the shared classes of
:mod:`gaitdash.errors` (the storage layer raises the same ones), re-exported here."""

from ..errors import Conflict, GaitdashError, NotFound

__all__ = [
    "AnalysisFailed",
    "Conflict",
    "Forbidden",
    "InvalidInput",
    "NotFound",
    "PayloadTooLarge",
    "ServiceError",
    "SessionNotAnswering",
    "StorageUnavailable",
    "TooManyRequests",
    "TooManySessions",
    "Unauthorized",
    "Unprocessable",
]


class ServiceError(GaitdashError):
    """Base of service errors; ``str(exc)`` is shown to the user."""


class InvalidInput(ServiceError):
    """The request is well-formed but its content cannot be used."""

    status, kind = 400, "invalid_input"


class Unauthorized(ServiceError):
    """No or bad credentials."""

    status, kind = 401, "unauthorized"


class Forbidden(ServiceError):
    """Authenticated, but this role may not do that."""

    status, kind = 403, "forbidden"


class TooManyRequests(ServiceError):
    """Rate limit reached (login attempts)."""

    status, kind = 429, "too_many_requests"


class StorageUnavailable(ServiceError):
    """The database cannot be written just now (full disk, locked); nothing was changed."""

    status, kind = 503, "storage_unavailable"


class PayloadTooLarge(ServiceError):
    """A request body, or what it inflates to, is over the server's limit."""

    status, kind = 413, "too_large"


class Unprocessable(ServiceError):
    """The request names things that cannot be used for it (e.g. walks of another session)."""

    status, kind = 422, "validation_error"


class AnalysisFailed(ServiceError):
    """The walk's samples are stored but its analysis failed; ``str(exc)`` says why in words
    (the same words are stored on the trial, see ``TrialRepo.set_analysis_problem``)."""

    status, kind = 422, "analysis_failed"

    def __init__(self, words: str):
        super().__init__(f"this walk could not be analysed: {words}")
        self.words = words


class SessionNotAnswering(ServiceError):
    """A live session's own process did not answer a command within its bound (frozen or
    overloaded); the samples it stored so far are kept."""

    status, kind = 503, "session_not_answering"


class TooManySessions(ServiceError):
    """As many live sessions are open as this server takes (``max_live_sessions``)."""

    status, kind = 503, "too_many_sessions"
