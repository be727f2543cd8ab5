"""Login: OAuth2 password form for scripts, JSON + HttpOnly cookie (with CSRF) for the UI."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends, Form, Request, Response

from ...services import auth
from ...storage import limits
from ..deps import COOKIE, LoggedInUser, client_of, same_origin, state
from ..schemas import LoginIn, LogoutOut, SetupIn, SetupNeededOut, Token, UserOut

router = APIRouter(prefix="/api/auth", tags=["auth"])


def _login(request: Request, username: str, password: str) -> str:
    """A session token for this user name and password (see :func:`services.auth.login`)."""
    st = state(request)
    token, _ = auth.login(
        st.factory, st.read_factory, st.limiter, st.signer, username, password, client_of(request)
    )
    return token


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


@router.post("/token", response_model=Token, dependencies=[Depends(same_origin)])
def token(request: Request, form: Annotated[PasswordForm, Depends()]) -> Token:
    """OAuth2 password flow: form fields ``username`` and ``password``."""
    return Token(access_token=_login(request, form.username, form.password))


@router.post("/login", response_model=Token, dependencies=[Depends(same_origin)])
def login(request: Request, response: Response, body: LoginIn) -> Token:
    """Browser login: sets an HttpOnly session cookie; send ``csrf_token`` as X-CSRF-Token."""
    st = state(request)
    tok = _login(request, body.username, body.password)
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


@router.post("/logout", response_model=LogoutOut)
def logout(request: Request, response: Response, user: LoggedInUser) -> LogoutOut:
    """End the session: the account's token version moves on, so every token issued to it
    before (this browser's and any script's) is refused from now on."""
    auth.logout(state(request).factory, user, client_of(request))
    response.delete_cookie(COOKIE)
    return LogoutOut(status="logged out")


@router.get("/me", response_model=UserOut)
def me(user: LoggedInUser) -> UserOut:
    return UserOut(id=user.id, username=user.username, role=user.role)


@router.get("/setup", response_model=SetupNeededOut)
def setup_needed(request: Request) -> SetupNeededOut:
    """Whether the first administrator still has to be created (no user exists), and
    whether this client must give the set-up code (it is another computer)."""
    needed = auth.needs_setup(state(request).read_factory)
    remote = not auth.is_local_client(client_of(request))
    return SetupNeededOut(needs_setup=needed, code_needed=needed and remote)


@router.post("/setup", response_model=UserOut, status_code=201, dependencies=[Depends(same_origin)])
def first_admin(request: Request, body: SetupIn) -> UserOut:
    """Create the first administrator; refused once any user exists. From another computer
    it needs ``setup_code``, the one-time code printed on the server's console."""
    st = state(request)
    out = auth.create_first_admin(
        st.factory,
        st.read_factory,
        body.username,
        body.password,
        client_of(request),
        setup_code=body.setup_code,
        expected_code=st.setup_code,
    )
    st.setup_code = None  # one time
    return UserOut(**out)
