"""Alembic environment of the clinic database.

The database URL comes, in this order, from ``config.attributes["url"]`` (what
``gaitdash.storage.migrate`` passes), ``-x url=...`` on the alembic command line, or
``sqlalchemy.url`` in an ini file. A ready connection may also be passed as
``config.attributes["connection"]``.

SQLite specifics: batch mode (``render_as_batch=True``) so ALTERs become table rebuilds;
foreign keys are switched off for the migration connection (a rebuild drops and recreates
tables, which with foreign keys on would cascade or fail) and ``PRAGMA foreign_key_check``
runs before the commit, so a migration that leaves dangling references rolls back. DDL is
transactional (``make_engine`` emits BEGIN itself), so a failed migration leaves nothing
half done.
"""

from __future__ import annotations

from logging.config import fileConfig

from alembic import context
from gaitdash.storage.db import make_engine
from gaitdash.storage.models import Base
from gaitdash.storage.types import UTCDateTime
from sqlalchemy import text

config = context.config
target_metadata = Base.metadata

if config.config_file_name is not None:  # the alembic command line with migrations/alembic.ini
    fileConfig(config.config_file_name, disable_existing_loggers=False)


def _url() -> str:
    url = (
        config.attributes.get("url")
        or context.get_x_argument(as_dictionary=True).get("url")
        or config.get_main_option("sqlalchemy.url")
    )
    if not url:
        raise RuntimeError(
            "no database URL: pass -x url=sqlite:////path/to/gaitdash.db "
            "(or use gaitdash.storage.migrate)"
        )
    return url


def render_item(type_: str, obj, autogen_context):
    """Render the application's column types as plain SQLAlchemy types, so migration files
    never import gaitdash (a migration must keep working after the models change)."""
    if type_ == "type" and isinstance(obj, UTCDateTime):
        return "sa.DateTime(timezone=True)"
    return False


def _configure(**kwargs) -> None:
    context.configure(
        target_metadata=target_metadata,
        render_as_batch=True,
        compare_type=True,
        render_item=render_item,
        **kwargs,
    )


def run_migrations_offline() -> None:
    _configure(url=_url(), literal_binds=True, dialect_opts={"paramstyle": "named"})
    with context.begin_transaction():
        context.run_migrations()


def _run(connection) -> None:
    # one transaction for the whole upgrade, on SQLite too (alembic assumes SQLite DDL is not
    # transactional because the sqlite3 driver's legacy mode autocommits it; make_engine fixes that)
    _configure(connection=connection, transactional_ddl=True)
    with context.begin_transaction():
        context.run_migrations()
        if connection.dialect.name == "sqlite" and not context.is_offline_mode():
            bad = connection.execute(text("PRAGMA foreign_key_check")).fetchall()
            if bad:
                raise RuntimeError(f"migration left rows with dangling foreign keys: {bad[:10]}")


def run_migrations_online() -> None:
    connection = config.attributes.get("connection")
    if connection is not None:
        _run(connection)
        return
    engine = make_engine(_url(), foreign_keys=False)
    try:
        with engine.connect() as connection:
            _run(connection)
    finally:
        engine.dispose()


if context.is_offline_mode():
    run_migrations_offline()
else:
    run_migrations_online()
