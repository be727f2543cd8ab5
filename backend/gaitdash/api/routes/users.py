"""Accounts (administrators only)."""

from __future__ import annotations

from fastapi import APIRouter, Request

from ...services.security import hash_password
from ...storage.db import unit_of_work
from ...storage.repositories import UserRepo
from ..deps import AdminUser, audit, state
from ..schemas import UserIn, UserOut

router = APIRouter(prefix="/api/users", tags=["users"])


@router.get("", response_model=list[UserOut])
def list_users(request: Request, admin: AdminUser) -> list[UserOut]:
    with unit_of_work(state(request).read_factory) as s:
        return [
            UserOut(id=u.id, username=u.username, role=u.role, active=u.active)
            for u in UserRepo(s).list()
        ]


@router.post("", response_model=UserOut, status_code=201)
def add_user(request: Request, body: UserIn, admin: AdminUser) -> UserOut:
    password_hash = hash_password(body.password)  # before the write transaction, not in it
    with unit_of_work(state(request).factory) as s:
        u = UserRepo(s).create(body.username, password_hash, role=body.role)
        out = UserOut(id=u.id, username=u.username, role=u.role, active=u.active)
    audit(request, admin, "user.create", "user", out.id, {"role": out.role})
    return out
