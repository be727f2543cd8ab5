"""Logging in and out, the first administrator, and whose a session token is.

Each function opens its own units of work; every audited step writes its entry in the same
unit of work as the change it records (``services.audit.record``)."""

from __future__ import annotations

import ipaddress
import secrets
from dataclasses import dataclass

from ..storage.db import unit_of_work
from ..storage.repositories import UserRepo
from ..storage.roles import ADMIN
from .audit import record
from .errors import Conflict, Forbidden, Unauthorized
from .security import LoginLimiter, TokenSigner, check_login_password, hash_password, login_key_name

SETUP_DONE = "gaitdash is already set up: ask an administrator for an account"


@dataclass(frozen=True)
class CurrentUser:
    """The logged-in user: account id, user name and role ('admin' or 'clinician')."""

    id: int
    username: str
    role: str


def account_for(read_factory, payload: dict) -> CurrentUser:
    """The user a verified token's ``payload`` belongs to; Unauthorized when the account is
    gone or disabled, or the token's generation is older than the account's (logged out)."""
    try:
        uid = int(payload["uid"])
        generation = int(payload.get("gen", 0))
    except (KeyError, TypeError, ValueError):
        raise Unauthorized("invalid credentials: please log in again") from None
    with unit_of_work(read_factory) as s:
        user = UserRepo(s).get(uid) if 0 < uid < 2**62 else None
        if user is None or not user.active:
            raise Unauthorized("this account no longer exists or is disabled")
        if generation != (user.token_version or 0):
            # logout (or a password change) moved the account's token version on
            raise Unauthorized("this session has ended (logged out): please log in again")
        return CurrentUser(user.id, user.username, user.role)


def login(
    factory,
    read_factory,
    limiter: LoginLimiter,
    signer: TokenSigner,
    username: str,
    password: str,
    client: str | None,
) -> tuple[str, CurrentUser]:
    """A session token for a good user name and password; Unauthorized otherwise (audited
    ``auth.login_failed``; ``auth.login`` with the login's record on success).

    The password is checked with no transaction open (argon2 takes tens of milliseconds;
    under a write transaction it would hold SQLite's write lock and starve the trial chunk
    writer): the user is read in a read-only session, then the login is written. The
    attempt is counted (per normalised user name and per client address) before the
    password is checked; a good login takes back only its own attempt."""
    name = login_key_name(username)
    keys = (f"user:{name}", f"addr:{'?' if client is None else client}")
    attempt = limiter.begin(*keys)
    with unit_of_work(read_factory) as s:
        user = UserRepo(s).get_by_username(name)
        found = (user.id, user.username, user.role, user.active) if user else None
        stored_hash = user.password_hash if user else None
        generation = (user.token_version or 0) if user else 0
    # unknown names are checked against a dummy hash: they take as long as known ones
    good = check_login_password(stored_hash, password)
    if found is None or not found[3] or not good:
        with unit_of_work(factory) as s:
            record(s, "auth.login_failed", None, client, detail={"username": name[:64]})
        raise Unauthorized("wrong username or password")
    ok = CurrentUser(found[0], found[1], found[2])
    with unit_of_work(factory) as s:
        UserRepo(s).record_login(ok.id)
        record(s, "auth.login", ok, client)
    limiter.succeeded(attempt, *keys)
    return signer.issue(ok.id, ok.role, generation), ok


def logout(factory, user: CurrentUser, client: str | None) -> None:
    """End every session of the account: its token version moves on (audited)."""
    with unit_of_work(factory) as s:
        UserRepo(s).revoke_tokens(user.id)
        record(s, "auth.logout", user, client)


def needs_setup(read_factory) -> bool:
    """Whether the first administrator still has to be created (no user exists)."""
    with unit_of_work(read_factory) as s:
        return UserRepo(s).count() == 0


def new_setup_code() -> str:
    """A one-time code for the first-run set-up from another computer: 8 characters, as
    ``XXXX-XXXX`` (letters and digits that cannot be misread)."""
    alphabet = "ABCDEFGHJKMNPQRSTUVWXYZ23456789"
    raw = "".join(secrets.choice(alphabet) for _ in range(8))
    return f"{raw[:4]}-{raw[4:]}"


def is_local_client(client: str | None) -> bool:
    """Whether a request comes from this machine: a loopback address, or no network peer at
    all (a Unix socket, an in-process client)."""
    if client is None:
        return True
    try:
        return ipaddress.ip_address(client).is_loopback
    except ValueError:
        return True


def create_first_admin(
    factory,
    read_factory,
    username: str,
    password: str,
    client: str | None,
    *,
    setup_code: str | None = None,
    expected_code: str | None = None,
) -> dict:
    """Create the first administrator (audited ``user.setup_admin``); Conflict once any
    user exists. From another computer the one-time ``expected_code`` (printed on the
    server's console at start) must be given as ``setup_code`` (Forbidden otherwise).
    Returns the account (``id``, ``username``, ``role``)."""
    if not needs_setup(read_factory):
        raise Conflict(SETUP_DONE)
    if not is_local_client(client) and not (
        expected_code
        and setup_code
        and secrets.compare_digest(setup_code.strip().upper(), expected_code)
    ):
        raise Forbidden(
            "creating the first administrator from another computer needs the set-up code "
            "printed on the server's console when it started (or set it up on the server "
            "itself)"
        )
    password_hash = hash_password(password)  # before the write transaction, not in it
    with unit_of_work(factory) as s:
        repo = UserRepo(s)
        if repo.count() > 0:
            raise Conflict(SETUP_DONE)
        user = repo.create(username, password_hash, role=ADMIN)
        me = CurrentUser(user.id, user.username, user.role)
        record(s, "user.setup_admin", me, client)
        return {"id": me.id, "username": me.username, "role": me.role}
