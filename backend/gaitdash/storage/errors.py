"""Errors of the storage layer. ``NotFound`` (404) and ``Conflict`` (409) are the shared
classes of :mod:`gaitdash.errors`, re-exported here; ``InvalidValue`` is answered 400; any
other is logged and answered 500 in general words."""

from __future__ import annotations

from ..errors import Conflict, GaitdashError, NotFound

__all__ = [
    "Conflict",
    "DataDirInUse",
    "DatabaseDamaged",
    "DatabaseEmpty",
    "DatabaseUnusable",
    "DuplicateIdentifier",
    "DuplicateUsername",
    "InvalidSamples",
    "InvalidState",
    "InvalidValue",
    "MigrationError",
    "NotFound",
    "ReadOnlySession",
    "SchemaDrift",
    "StorageError",
]


class StorageError(GaitdashError):
    """Base of every error the storage layer raises on purpose."""

    status, kind, public = 500, "storage_error", False


class DuplicateUsername(Conflict, StorageError):
    """Another user already has this username."""


class DuplicateIdentifier(Conflict, StorageError):
    """Another patient (archived or not) already has this identifier (MRN)."""


class InvalidState(Conflict, StorageError):
    """The row is not in a state that allows the change (e.g. samples for a stopped trial)."""


class InvalidValue(StorageError, ValueError):
    """A value a repository was given cannot be stored (unknown choice, empty name, naive time)."""

    status, kind, public = 400, "invalid_input", True


class InvalidSamples(InvalidValue):
    """A sample chunk is malformed: shapes, sensors, sequence number or time order."""


class ReadOnlySession(StorageError):
    """A write was flushed through a session made with ``session_factory(..., read_only=True)``."""


class MigrationError(StorageError):
    """The migrations cannot be found or run, or the database does not match the models."""


class SchemaDrift(MigrationError):
    """``check()`` found differences between the models and the migrated schema."""

    def __init__(self, diffs: list):
        super().__init__("the models and the migrations differ: " + "; ".join(map(repr, diffs)))
        self.diffs = list(diffs)


class DataDirInUse(StorageError):
    """Another gaitdash process holds the lock of the data directory (``pid`` when known)."""

    def __init__(self, message: str, pid: int | None = None):
        super().__init__(message)
        self.pid = pid


class DatabaseUnusable(StorageError):
    """The database file cannot be used as it is: see ``DatabaseEmpty``, ``DatabaseDamaged``."""


class DatabaseEmpty(DatabaseUnusable):
    """The file exists but holds no gaitdash database (empty, or other tables only)."""


class DatabaseDamaged(DatabaseUnusable):
    """The file is not a readable SQLite database (damaged, truncated, unreadable)."""
