"""Making the database ready before anything serves it (``prepare_database``) and opening
it for the server (``open_database``).

Used by the server's lifespan and by the one-shot commands (``gaitdash report``,
``gaitdash users add``, ``gaitdash db upgrade``), none of which needs the web app for it."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from ..storage import migrate
from ..storage.db import make_engine, session_factory, unit_of_work
from ..storage.repositories import TrialRepo
from ..storage.startup import check_database_file
from .store import SessionStore
from .trial_writer import recover_spilled

if TYPE_CHECKING:  # config sits on top of the layers: the type only, never the import
    from ..config import Settings

log = logging.getLogger(__name__)


def prepare_database(settings: Settings, *, init: bool = False) -> list[int]:
    """Check the database file (``storage.startup.check_database_file``), apply migrations,
    merge samples spilled to disk during a storage problem and mark trials left 'recording'
    by a crash as interrupted; returns those trials' ids. Call it with the data directory
    locked (``storage.startup.lock_data_dir``): never while a server runs."""
    settings.ensure_data_dir()
    settings.recordings_dir.mkdir(exist_ok=True)  # the replay device's only folder
    url = settings.resolved_database_url
    check_database_file(url, init=init)
    migrate.upgrade(url)
    engine = make_engine(url)
    try:
        factory = session_factory(engine)
        merged = recover_spilled(SessionStore(factory), settings.spill_dir)
        if merged:
            log.warning("samples kept on disk during a storage problem merged: %s", merged)
        with unit_of_work(factory) as s:
            return TrialRepo(s).mark_interrupted_on_startup()
    finally:
        engine.dispose()


@dataclass(frozen=True)
class Database:
    """An open database: its engine, the write session factory (``BEGIN IMMEDIATE`` on
    SQLite) and the read-only one (snapshots that never take the write lock)."""

    engine: Any
    factory: Any
    read_factory: Any

    def close(self) -> None:
        """Close every pooled connection."""
        self.engine.dispose()


def open_database(url: str) -> Database:
    """The engine and session factories of the (prepared) database at ``url``."""
    engine = make_engine(url)
    return Database(engine, session_factory(engine), session_factory(engine, read_only=True))
