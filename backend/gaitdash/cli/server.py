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
    if getattr(args, "https", False) or getattr(args, "ssl_certfile", None):
        overrides["cookie_secure"] = True
    if getattr(args, "trusted_proxy", None):
        overrides["trusted_proxies"] = list(args.trusted_proxy)
    return Settings(**overrides)


def _add_db_options(p, *, init: bool = False) -> None:
    p.add_argument("--data-dir", default=None, help="folder of the database (GAITDASH_DATA_DIR)")
    p.add_argument("--database-url", default=None, help="default: SQLite in the data dir")
    if init:
        p.add_argument(
            "--init",
            action="store_true",
            help="build the database in an existing empty file (a missing file needs no --init)",
        )


def _lock(settings) -> list:
    """Lock the data dir (and a SQLite file outside it) for this process, before anything
    touches the database: a second server would mark the first one's live trial interrupted."""
    from ..storage.startup import lock_data_dir

    settings.ensure_data_dir()
    return lock_data_dir(settings.data_dir, settings.resolved_database_url)


def cmd_serve(args) -> int:
    import uvicorn

    from ..api.app import create_app
    from ..services import logredact
    from ..services.capacity import raise_priority
    from ..services.startup import prepare_database
    from ..storage.startup import damage_reported

    if not raise_priority("the server"):  # first: the threads started later inherit it
        print(
            "note: the server runs at normal priority (raising it needs CAP_SYS_NICE); on a "
            "busy computer the live display may lag",
            file=sys.stderr,
        )
    settings = _settings(args)
    if settings.host not in ("127.0.0.1", "localhost", "::1"):
        print(
            f"warning: listening on {settings.host}: reachable from other machines; "
            "use HTTPS in front of it",
            file=sys.stderr,
        )
    locks = _lock(settings)  # held until this process ends
    with damage_reported(settings.resolved_database_url):
        interrupted = prepare_database(settings, init=args.init)
    if interrupted:
        print(
            f"trials interrupted by a previous shutdown (their samples are kept): {interrupted}",
            file=sys.stderr,
        )
    app = create_app(settings, prepared=True)
    scheme = "https" if args.ssl_certfile else "http"
    print(
        f"gaitdash on {scheme}://{settings.host}:{settings.port}/  (data in {settings.data_dir})",
        flush=True,
    )
    # no access log (the audit log records who did what); the WebSocket lines uvicorn still
    # writes carry the URL with its ?token=: every handler and uvicorn logger redacts it
    uvicorn.run(
        app,
        host=settings.host,
        port=settings.port,
        log_level=args.log_level,
        log_config=logredact.uvicorn_log_config(),
        ws="websockets",
        access_log=False,
        # live messages are small and sent 50 times a second to every viewer:
        # compressing each one per connection cost more CPU than it saved
        ws_per_message_deflate=False,
        # X-Forwarded-* are believed only from Settings.trusted_proxies (our ProxyHeaders);
        # uvicorn's own handling would believe any local client
        proxy_headers=False,
        ssl_certfile=args.ssl_certfile,
        ssl_keyfile=args.ssl_keyfile,
    )
    for lock in locks:
        lock.release()
    return 0


def prepare_for_command(settings, *, init: bool = False) -> None:
    """Make the database ready for a one-shot command (``users add``, ``report``).

    With no server running, it is prepared as ``serve`` does it (checked, migrated, crashed
    trials marked interrupted) under the data-dir lock, released once that is done (a
    server may start while the command runs). Beside a running server (the lock is taken)
    it is used as the server left it: the server has prepared it, and its live trial must
    not be marked interrupted.
    """
    from ..services.startup import prepare_database
    from ..storage import migrate
    from ..storage.errors import DataDirInUse, MigrationError
    from ..storage.startup import damage_reported

    url = settings.resolved_database_url
    try:
        locks = _lock(settings)
    except DataDirInUse:
        with damage_reported(url):
            up_to_date = migrate.is_up_to_date(url)
        if not up_to_date:
            raise MigrationError(
                "the running server's database is not up to date: stop the server, "
                "run 'gaitdash db upgrade', start it again"
            ) from None
        return
    try:
        with damage_reported(url):
            prepare_database(settings, init=init)
    finally:
        for lock in locks:
            lock.release()


def cmd_users_add(args) -> int:
    from ..services.audit import record
    from ..services.security import hash_password
    from ..storage.db import make_engine, session_factory, unit_of_work
    from ..storage.repositories import UserRepo
    from ..storage.startup import damage_reported
    from . import UsageError

    if not args.password_stdin:
        raise UsageError("give the password on standard input with --password-stdin")
    password = sys.stdin.readline().rstrip("\r\n")
    password_hash = hash_password(password)  # before the write transaction, not in it
    settings = _settings(args)
    url = settings.resolved_database_url
    prepare_for_command(settings, init=args.init)
    engine = make_engine(url)
    try:
        with damage_reported(url), unit_of_work(session_factory(engine)) as s:
            user = UserRepo(s).create(args.name, password_hash, role=args.role)
            record(
                s,
                "user.create",
                user=None,  # the command line: no account
                client=None,
                entity="user",
                entity_id=user.id,
                detail={"role": args.role, "via": "command line"},
            )
            print(f"added {args.role} '{user.username}'")
    finally:
        engine.dispose()
    return 0


def cmd_db_upgrade(args) -> int:
    from ..services.startup import prepare_database
    from ..storage import migrate
    from ..storage.startup import damage_reported

    settings = _settings(args)
    locks = _lock(settings)  # never while a server uses the database
    try:
        with damage_reported(settings.resolved_database_url):
            interrupted = prepare_database(settings, init=args.init)
            revision = migrate.current(settings.resolved_database_url)
    finally:
        for lock in locks:
            lock.release()
    print(
        f"database at revision {revision}"
        + (f"; trials marked interrupted: {interrupted}" if interrupted else "")
    )
    return 0


def cmd_backup(args) -> int:
    from ..storage import migrate
    from ..storage.errors import DatabaseEmpty
    from ..storage.startup import check_database_file, damage_reported
    from . import UsageError

    settings = _settings(args)
    url = settings.resolved_database_url
    if not url.startswith("sqlite:///"):
        raise UsageError("backup copies SQLite databases; use pg_dump for PostgreSQL")
    try:
        check_database_file(url)  # reads only: safe while the server runs
    except DatabaseEmpty as exc:
        raise DatabaseEmpty(f"nothing to back up: {exc}") from None
    with damage_reported(url):
        migrate.backup(url.removeprefix("sqlite:///"), args.out)
    print(f"backup written to {args.out}")
    return 0


def register(sub) -> None:
    from ..storage.roles import CLINICIAN, USER_ROLES

    p = sub.add_parser("serve", help="run the clinic server (localhost by default)")
    _add_db_options(p, init=True)
    p.add_argument("--host", default=None, help="default 127.0.0.1 (this machine only)")
    p.add_argument("--port", type=int, default=None, help="default 8000")
    p.add_argument("--device", default=None, help="default device driver (simulator)")
    p.add_argument("--log-level", default="info")
    p.add_argument(
        "--https",
        action="store_true",
        help="the server is reached over HTTPS (e.g. behind a proxy): Secure session cookie",
    )
    p.add_argument(
        "--trusted-proxy",
        action="append",
        metavar="ADDR",
        help="address or network of a reverse proxy whose X-Forwarded-For/-Proto are believed "
        "(repeatable; default none)",
    )
    p.add_argument("--ssl-certfile", default=None, help="serve HTTPS with this certificate")
    p.add_argument("--ssl-keyfile", default=None, help="the certificate's private key")
    p.set_defaults(func=cmd_serve)

    users = sub.add_parser("users", help="manage accounts").add_subparsers(
        dest="users_cmd", required=True
    )
    p = users.add_parser("add", help="add an account")
    p.add_argument("name")
    p.add_argument("--role", choices=USER_ROLES, default=CLINICIAN)
    p.add_argument("--password-stdin", action="store_true", help="read the password from stdin")
    _add_db_options(p, init=True)
    p.set_defaults(func=cmd_users_add)

    db = sub.add_parser("db", help="database maintenance").add_subparsers(
        dest="db_cmd", required=True
    )
    p = db.add_parser("upgrade", help="apply the migrations")
    _add_db_options(p, init=True)
    p.set_defaults(func=cmd_db_upgrade)

    p = sub.add_parser("backup", help="consistent copy of the database, also while serving")
    p.add_argument("--out", required=True)
    _add_db_options(p)
    p.set_defaults(func=cmd_backup)
