"""Login: OAuth2 password form for scripts, JSON + HttpOnly cookie (with CSRF) for the UI."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends, Form, Request, Response

from ...services.errors import Conflict, Unauthorized
from ...services.security import check_login_password, hash_password, login_key_name
from ...storage import limits
from ...storage.db import unit_of_work
from ...storage.repositories import UserRepo
from ...storage.roles import ADMIN
from ..deps import COOKIE, CurrentUser, LoggedInUser, audit, state
from ..schemas import LoginIn, Token, UserIn, UserOut

router = APIRouter(prefix="/api/auth", tags=["auth"])


def _login(request: Request, username: str, password: str) -> tuple[str, CurrentUser]:
    """Check a password with no transaction open (argon2 takes tens of milliseconds; under a
    write transaction it would hold SQLite's write lock and starve the trial chunk writer):
    read the user in a read-only session, verify, then record the login in short writes.

    The attempt is counted (per normalised user name and per client address) before the
    password is checked; a good login takes back only its own attempt."""
    st = state(request)
    client = request.client.host if request.client else "?"
    name = login_key_name(username)
    keys = (f"user:{name}", f"addr:{client}")
    attempt = st.limiter.begin(*keys)
    with unit_of_work(st.read_factory) as s:
        user = UserRepo(s).get_by_username(name)
        found = (user.id, user.username, user.role, user.active) if user else None
        stored_hash = user.password_hash if user else None
        generation = (user.token_version or 0) if user else 0
    # unknown names are checked against a dummy hash: they take as long as known ones
    good = check_login_password(stored_hash, password)
    if found is None or not found[3] or not good:
        audit(request, None, "auth.login_failed", detail={"username": name[:64]})
        raise Unauthorized("wrong username or password")
    ok = CurrentUser(found[0], found[1], found[2])
    with unit_of_work(st.factory) as s:
        UserRepo(s).record_login(ok.id)
    st.limiter.succeeded(attempt, *keys)
    audit(request, ok, "auth.login")
    return st.signer.issue(ok.id, ok.role, generation), ok


class PasswordForm:
    """The OAuth2 password form's two fields, capped as :class:`LoginIn` caps them (a
    megabyte of user name is refused before anything counts it)."""

    def __init__(
        self,
        username: Annotated[str, Form(min_length=1, max_length=limits.USERNAME)],
        password: Annotated[str, Form(min_length=1, max_length=limits.PASSWORD)],
    ):
        self.username = username
        self.password = password


@router.post("/token", response_model=Token)
def token(request: Request, form: Annotated[PasswordForm, Depends()]) -> Token:
    """OAuth2 password flow: form fields ``username`` and ``password``."""
    tok, _ = _login(request, form.username, form.password)
    return Token(access_token=tok)


@router.post("/login", response_model=Token)
def login(request: Request, response: Response, body: LoginIn) -> Token:
    """Browser login: sets an HttpOnly session cookie; send ``csrf_token`` as X-CSRF-Token."""
    st = state(request)
    tok, _ = _login(request, body.username, body.password)
    response.set_cookie(
        COOKIE,
        tok,
        httponly=True,
        samesite="strict",
        # Secure when configured (serve --https) or when this request came over HTTPS
        secure=st.settings.cookie_secure or request.url.scheme == "https",
        max_age=st.settings.token_ttl_s,
    )
    return Token(access_token=tok, csrf_token=st.signer.csrf_for(tok))


@router.post("/logout")
def logout(request: Request, response: Response, user: LoggedInUser) -> dict:
    """End the session: the account's token version moves on, so every token issued to it
    before (this browser's and any script's) is refused from now on."""
    with unit_of_work(state(request).factory) as s:
        UserRepo(s).revoke_tokens(user.id)
    response.delete_cookie(COOKIE)
    audit(request, user, "auth.logout")
    return {"status": "logged out"}


@router.get("/me", response_model=UserOut)
def me(user: LoggedInUser) -> UserOut:
    return UserOut(id=user.id, username=user.username, role=user.role)


@router.get("/setup")
def setup_needed(request: Request) -> dict:
    """Whether the first administrator still has to be created (no user exists)."""
    with unit_of_work(state(request).read_factory) as s:
        return {"needs_setup": UserRepo(s).count() == 0}


@router.post("/setup", response_model=UserOut, status_code=201)
def first_admin(request: Request, body: UserIn) -> UserOut:
    """Create the first administrator; refused once any user exists."""
    st = state(request)
    with unit_of_work(st.read_factory) as s:
        taken = UserRepo(s).count() > 0
    if taken:
        raise Conflict("gaitdash is already set up: ask an administrator for an account")
    password_hash = hash_password(body.password)  # before the write transaction, not in it
    with unit_of_work(st.factory) as s:
        repo = UserRepo(s)
        if repo.count() > 0:
            raise Conflict("gaitdash is already set up: ask an administrator for an account")
        user = repo.create(body.username, password_hash, role=ADMIN)
        out = UserOut(id=user.id, username=user.username, role=user.role)
    audit(request, CurrentUser(out.id, out.username, out.role), "user.setup_admin")
    return out
