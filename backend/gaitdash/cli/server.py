"""``gaitdash serve``, ``users``, ``db`` and ``backup``: the clinic server and its database."""

from __future__ import annotations

import sys


def _settings(args):
    from ..config import Settings

    overrides = {}
    for key in ("data_dir", "database_url", "host", "port", "device"):
        value = getattr(args, key, None)
        if value is not None:
            overrides[key] = value
    return Settings(**overrides)


def _add_db_options(p) -> None:
    p.add_argument("--data-dir", default=None, help="folder of the database (GAITDASH_DATA_DIR)")
    p.add_argument("--database-url", default=None, help="default: SQLite in the data dir")


def cmd_serve(args) -> int:
    import uvicorn

    from ..api.app import create_app

    settings = _settings(args)
    if settings.host not in ("127.0.0.1", "localhost", "::1"):
        print(
            f"warning: listening on {settings.host}: reachable from other machines; "
            "use HTTPS in front of it",
            file=sys.stderr,
        )
    app = create_app(settings)
    print(
        f"gaitdash on http://{settings.host}:{settings.port}/  (data in {settings.data_dir})",
        flush=True,
    )
    # no access log: WebSocket URLs may carry a token, and the audit log records the rest
    uvicorn.run(
        app,
        host=settings.host,
        port=settings.port,
        log_level=args.log_level,
        ws="websockets",
        access_log=False,
        # live messages are small and sent 50 times a second to every viewer:
        # compressing each one per connection cost more CPU than it saved
        ws_per_message_deflate=False,
    )
    return 0


def cmd_users_add(args) -> int:
    from ..api.app import prepare_database
    from ..services.security import hash_password
    from ..storage.db import make_engine, session_factory, unit_of_work
    from ..storage.repositories import AuditRepo, UserRepo
    from . import UsageError

    if not args.password_stdin:
        raise UsageError("give the password on standard input with --password-stdin")
    password = sys.stdin.readline().rstrip("\r\n")
    password_hash = hash_password(password)  # before the write transaction, not in it
    settings = _settings(args)
    prepare_database(settings)
    engine = make_engine(settings.resolved_database_url)
    try:
        with unit_of_work(session_factory(engine)) as s:
            user = UserRepo(s).create(args.name, password_hash, role=args.role)
            AuditRepo(s).append(
                "user.create",
                entity="user",
                entity_id=user.id,
                detail={"role": args.role, "via": "command line"},
            )
            print(f"added {args.role} '{user.username}'")
    finally:
        engine.dispose()
    return 0


def cmd_db_upgrade(args) -> int:
    from ..api.app import prepare_database
    from ..storage import migrate

    settings = _settings(args)
    interrupted = prepare_database(settings)
    print(
        f"database at revision {migrate.current(settings.resolved_database_url)}"
        + (f"; trials marked interrupted: {interrupted}" if interrupted else "")
    )
    return 0


def cmd_backup(args) -> int:
    from ..storage import migrate
    from . import UsageError

    settings = _settings(args)
    url = settings.resolved_database_url
    if not url.startswith("sqlite:///"):
        raise UsageError("backup copies SQLite databases; use pg_dump for PostgreSQL")
    migrate.backup(url.removeprefix("sqlite:///"), args.out)
    print(f"backup written to {args.out}")
    return 0


def register(sub) -> None:
    p = sub.add_parser("serve", help="run the clinic server (localhost by default)")
    _add_db_options(p)
    p.add_argument("--host", default=None, help="default 127.0.0.1 (this machine only)")
    p.add_argument("--port", type=int, default=None, help="default 8000")
    p.add_argument("--device", default=None, help="default device driver (simulator)")
    p.add_argument("--log-level", default="info")
    p.set_defaults(func=cmd_serve)

    users = sub.add_parser("users", help="manage accounts").add_subparsers(
        dest="users_cmd", required=True
    )
    p = users.add_parser("add", help="add an account")
    p.add_argument("name")
    p.add_argument("--role", choices=("admin", "clinician"), default="clinician")
    p.add_argument("--password-stdin", action="store_true", help="read the password from stdin")
    _add_db_options(p)
    p.set_defaults(func=cmd_users_add)

    db = sub.add_parser("db", help="database maintenance").add_subparsers(
        dest="db_cmd", required=True
    )
    p = db.add_parser("upgrade", help="apply the migrations")
    _add_db_options(p)
    p.set_defaults(func=cmd_db_upgrade)

    p = sub.add_parser("backup", help="consistent copy of the database, also while serving")
    p.add_argument("--out", required=True)
    _add_db_options(p)
    p.set_defaults(func=cmd_backup)
