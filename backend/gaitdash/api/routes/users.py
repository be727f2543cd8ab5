"""Accounts (administrators only)."""

from __future__ import annotations

from fastapi import APIRouter, Request

from ...services import users
from ..deps import AdminUser, client_of, state
from ..schemas import UserIn, UserOut

router = APIRouter(prefix="/api/users", tags=["users"])


@router.get("", response_model=list[UserOut])
def list_users(request: Request, admin: AdminUser) -> list[UserOut]:
    return [UserOut(**u) for u in users.list_users(state(request).read_factory)]


@router.post("", response_model=UserOut, status_code=201)
def add_user(request: Request, body: UserIn, admin: AdminUser) -> UserOut:
    out = users.add_user(
        state(request).factory,
        body.username,
        body.password,
        body.role,
        by=admin,
        client=client_of(request),
    )
    return UserOut(**out)
