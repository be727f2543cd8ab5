"""Clinic users (usernames, roles, password hashes, token versions)."""

from __future__ import annotations

from datetime import datetime

from sqlalchemy import func, select

from .. import limits
from ..errors import DuplicateUsername, InvalidValue
from ..models import User
from ..roles import CLINICIAN, USER_ROLES
from ..types import utcnow
from .base import _aware, _choice, _Repo, _text


class UserRepo(_Repo):
    """Clinic users. Usernames are stored stripped and casefolded (lookups normalise too), so
    "Straße" and "STRASSE" are one account that can log in (lower() at
    creation and casefold() at login made "Straße" an account nobody could log in to)."""

    @staticmethod
    def normalise_username(username: str) -> str:
        name = _text(username, "username", max_len=limits.USERNAME, required=True)
        assert name is not None
        return name.casefold()

    def create(
        self,
        username: str,
        password_hash: str,
        *,
        role: str = CLINICIAN,
        active: bool = True,
        created_at: datetime | None = None,
    ) -> User:
        name = self.normalise_username(username)
        user = User(
            username=name,
            password_hash=_text(
                password_hash, "password_hash", max_len=limits.PASSWORD_HASH, required=True
            ),
            role=_choice(role, USER_ROLES, "role", nullable=False),
            active=bool(active),
            created_at=_aware(created_at, "created_at") or utcnow(),
        )
        self._unique_write(
            lambda: self.session.add(user),
            lambda: self.get_by_username(name) is not None,
            DuplicateUsername(f"username {name!r} is taken"),
        )
        return user

    def get(self, user_id: int) -> User | None:
        return self.session.get(User, user_id)

    def require(self, user_id: int) -> User:
        return self._require(User, "user", user_id)

    def get_by_username(self, username: str) -> User | None:
        try:
            name = self.normalise_username(username)
        except InvalidValue:
            return None
        return self.session.scalars(select(User).where(User.username == name)).one_or_none()

    def list(self, *, include_inactive: bool = True) -> list[User]:
        stmt = select(User).order_by(User.username)
        if not include_inactive:
            stmt = stmt.where(User.active.is_(True))
        return list(self.session.scalars(stmt))

    def count(self, *, role: str | None = None, active: bool | None = None) -> int:
        stmt = select(func.count()).select_from(User)
        if role is not None:
            stmt = stmt.where(User.role == role)
        if active is not None:
            stmt = stmt.where(User.active.is_(active))
        return int(self.session.scalar(stmt) or 0)

    def set_role(self, user_id: int, role: str) -> User:
        user = self.require(user_id)
        user.role = _choice(role, USER_ROLES, "role", nullable=False)
        self.session.flush()
        return user

    def set_active(self, user_id: int, active: bool) -> User:
        user = self.require(user_id)
        user.active = bool(active)
        self.session.flush()
        return user

    def set_password_hash(self, user_id: int, password_hash: str) -> User:
        """A new password; tokens issued with the old one stop working."""
        user = self.require(user_id)
        user.password_hash = _text(
            password_hash, "password_hash", max_len=limits.PASSWORD_HASH, required=True
        )
        user.token_version = (user.token_version or 0) + 1
        self.session.flush()
        return user

    def revoke_tokens(self, user_id: int) -> User:
        """Refuse every token issued to the user so far (logout)."""
        user = self.require(user_id)
        user.token_version = (user.token_version or 0) + 1
        self.session.flush()
        return user

    def record_login(self, user_id: int, at: datetime | None = None) -> User:
        user = self.require(user_id)
        user.last_login_at = _aware(at, "at") or utcnow()
        self.session.flush()
        return user
