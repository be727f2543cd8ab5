"""Errors of the service layer, by kind; the API maps each to one HTTP status."""


class ServiceError(Exception):
    """Base of service errors; ``str(exc)`` is shown to the user."""


class NotFound(ServiceError):
    """The thing asked for does not exist (or is not visible to this user)."""


class Conflict(ServiceError):
    """The request does not fit the current state (e.g. recording before calibrating)."""


class InvalidInput(ServiceError):
    """The request is well-formed but its content cannot be used."""


class Unauthorized(ServiceError):
    """No or bad credentials."""


class Forbidden(ServiceError):
    """Authenticated, but this role may not do that."""


class TooManyRequests(ServiceError):
    """Rate limit reached (login attempts)."""


class StorageUnavailable(ServiceError):
    """The database cannot be written just now (full disk, locked); nothing was changed."""


class PayloadTooLarge(ServiceError):
    """A request body, or what it inflates to, is over the server's limit."""
