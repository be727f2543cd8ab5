"""Accounts, as administrators manage them: list and add (audited)."""

from __future__ import annotations

from ..storage.db import unit_of_work
from ..storage.repositories import UserRepo
from .audit import Actor, record
from .security import hash_password


def _account(u) -> dict:
    return {"id": u.id, "username": u.username, "role": u.role, "active": u.active}


def list_users(read_factory) -> list[dict]:
    """Every account: ``id``, ``username``, ``role``, ``active``."""
    with unit_of_work(read_factory) as s:
        return [_account(u) for u in UserRepo(s).list()]


def add_user(
    factory, username: str, password: str, role: str, *, by: Actor, client: str | None
) -> dict:
    """Create an account (audited ``user.create`` with its role, in the same transaction)."""
    password_hash = hash_password(password)  # before the write transaction, not in it
    with unit_of_work(factory) as s:
        out = _account(UserRepo(s).create(username, password_hash, role=role))
        record(s, "user.create", by, client, "user", out["id"], {"role": out["role"]})
        return out
