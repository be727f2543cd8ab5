"""The clinic database: engine and unit of work, models, repositories, sample chunks,
migrations and backups. Imports nothing of gaitdash outside this package.

    from gaitdash.storage import make_engine, session_factory, unit_of_work, migrate
    from gaitdash.storage.repositories import PatientRepo

    migrate.upgrade(url)                      # at start-up, before serving
    engine = make_engine(url)
    factory = session_factory(engine)
    with unit_of_work(factory) as s:
        TrialRepo(s).mark_interrupted_on_startup()
"""

from . import migrate
from .db import make_engine, session_factory, sqlite_url, unit_of_work
from .errors import (
    Conflict,
    DuplicateIdentifier,
    DuplicateUsername,
    InvalidSamples,
    InvalidState,
    InvalidValue,
    MigrationError,
    NotFound,
    ReadOnlySession,
    SchemaDrift,
    StorageError,
)
from .repositories import (
    AnalysisRepo,
    AuditRepo,
    CalibrationRepo,
    PatientRepo,
    SessionRepo,
    TrialRepo,
    UserRepo,
)

__all__ = [
    "AnalysisRepo",
    "AuditRepo",
    "CalibrationRepo",
    "Conflict",
    "DuplicateIdentifier",
    "DuplicateUsername",
    "InvalidSamples",
    "InvalidState",
    "InvalidValue",
    "MigrationError",
    "NotFound",
    "PatientRepo",
    "ReadOnlySession",
    "SchemaDrift",
    "SessionRepo",
    "StorageError",
    "TrialRepo",
    "UserRepo",
    "make_engine",
    "migrate",
    "session_factory",
    "sqlite_url",
    "unit_of_work",
]
