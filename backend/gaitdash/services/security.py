"""Passwords (argon2), signed bearer tokens, CSRF tokens and the login rate limiter."""

from __future__ import annotations

import base64
import contextlib
import hashlib
import hmac
import json
import os
import secrets
import threading
import time
from collections import OrderedDict, deque

from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerificationError

from ..storage import limits
from .errors import TooManyRequests, Unauthorized

_hasher = PasswordHasher()
#: argon2 runs at most this many at once (each takes ~64 MiB and a core for tens of ms): a
#: storm of logins queues here instead of taking the memory and the CPU from acquisition
_hash_slots = threading.BoundedSemaphore(max(1, os.cpu_count() or 1))


def hash_password(password: str) -> str:
    """Argon2id hash of a password."""
    if len(password) < limits.PASSWORD_MIN:
        from .errors import InvalidInput

        raise InvalidInput(f"a password needs at least {limits.PASSWORD_MIN} characters")
    with _hash_slots:
        return _hasher.hash(password)


def verify_password(stored_hash: str, password: str) -> bool:
    """True when ``password`` matches; constant-time via argon2."""
    try:
        with _hash_slots:
            return _hasher.verify(stored_hash, password)
    except (VerificationError, InvalidHashError):
        return False


_dummy_lock = threading.Lock()
_dummy_hash: str | None = None


def dummy_password_hash() -> str:
    """A hash of a random password, made once per process with the same parameters as real
    hashes: verifying against it costs what verifying a real user's password costs."""
    global _dummy_hash
    with _dummy_lock:
        if _dummy_hash is None:
            _dummy_hash = hash_password(secrets.token_urlsafe(24))
        return _dummy_hash


def check_login_password(stored_hash: str | None, password: str) -> bool:
    """``verify_password``, or the same work against the dummy hash when there is no user
    (``stored_hash`` None): unknown user names take as long as known ones."""
    if stored_hash is None:
        verify_password(dummy_password_hash(), password)
        return False
    return verify_password(stored_hash, password)


def _b64(data: bytes) -> str:
    return base64.urlsafe_b64encode(data).rstrip(b"=").decode()


def _unb64(text: str) -> bytes:
    return base64.urlsafe_b64decode(text + "=" * (-len(text) % 4))


class TokenSigner:
    """HMAC-SHA256 signed tokens ``payload.signature`` carrying user id, role and expiry."""

    def __init__(self, secret: str, ttl_s: int):
        self._key = hashlib.sha256(secret.encode()).digest()
        self.ttl_s = ttl_s

    def issue(self, user_id: int, role: str, generation: int = 0) -> str:
        payload = {
            "uid": user_id,
            "role": role,
            "exp": int(time.time()) + self.ttl_s,
            "gen": generation,
            "n": secrets.token_urlsafe(6),
        }
        body = _b64(json.dumps(payload, separators=(",", ":")).encode())
        sig = _b64(hmac.new(self._key, body.encode(), hashlib.sha256).digest())
        return f"{body}.{sig}"

    def verify(self, token: str) -> dict:
        """The payload of a valid, unexpired token; :class:`Unauthorized` otherwise."""
        try:
            body, sig = token.split(".", 1)
            good = _b64(hmac.new(self._key, body.encode(), hashlib.sha256).digest())
            if not hmac.compare_digest(sig.encode("utf-8"), good.encode()):
                raise ValueError
            payload = json.loads(_unb64(body))
        except (ValueError, TypeError, json.JSONDecodeError, UnicodeError):
            raise Unauthorized("invalid credentials: please log in again") from None
        if not isinstance(payload, dict) or not isinstance(payload.get("exp"), int | float):
            raise Unauthorized("invalid credentials: please log in again")
        if payload["exp"] < time.time():
            raise Unauthorized("your session has expired: please log in again")
        return payload

    def csrf_for(self, token: str) -> str:
        """The CSRF token bound to a session token (double-submit check for cookie logins)."""
        return _b64(hmac.new(self._key, b"csrf:" + token.encode(), hashlib.sha256).digest())


def login_key_name(username: str) -> str:
    """The user name as the limiter counts it and the lookup finds it: stripped, casefolded
    (``" Admin "`` and ``admin`` are one account and share one counter)."""
    return username.strip().casefold()


#: the limiter's table holds at most this many keys (names and addresses): a flood of
#: made-up names cannot grow the server's memory; about 0.5 kB a key
LIMITER_MAX_KEYS = 4096
#: a counted key is at most this long (a name longer than any account's is cut)
LIMITER_KEY_CHARS = 96


class LoginLimiter:
    """At most ``per_minute`` login attempts per username and per client address.

    An attempt is counted *before* its password is checked (:meth:`begin`, under a lock), so
    concurrent attempts cannot all pass a nearly full counter; a successful login takes only
    its own attempt back (:meth:`succeeded`): the failures before it still count.

    Memory is bounded: keys are cut to :data:`LIMITER_KEY_CHARS`, a key whose attempts are
    all older than a minute is removed (never recreated), and the table holds at most
    ``max_keys``: when full, expired keys go first, then the least recently used."""

    def __init__(self, per_minute: int, max_keys: int = LIMITER_MAX_KEYS):
        self.per_minute = per_minute
        self.max_keys = max_keys
        self._attempts: OrderedDict[str, deque] = OrderedDict()
        self._lock = threading.Lock()

    def __len__(self) -> int:
        return len(self._attempts)

    @staticmethod
    def _key(key: str) -> str:
        return key[:LIMITER_KEY_CHARS]

    def _live(self, key: str, now: float) -> deque | None:
        """The key's attempts of the last minute, or None (an expired key is removed)."""
        q = self._attempts.get(key)
        if q is None:
            return None
        while q and now - q[0][0] > 60:
            q.popleft()
        if not q:
            del self._attempts[key]
            return None
        return q

    def _room(self, now: float) -> None:
        """Make room for one more key: expired keys first, then the least recently used."""
        if len(self._attempts) < self.max_keys:
            return
        for key in list(self._attempts):
            self._live(key, now)
        while len(self._attempts) >= self.max_keys:
            self._attempts.popitem(last=False)

    def begin(self, *keys: str) -> tuple[float, int]:
        """Count one attempt for every key, or raise :class:`TooManyRequests` (not counted)
        when any key has had ``per_minute`` attempts in the last minute."""
        now = time.monotonic()
        attempt = (now, secrets.randbits(64))
        keys = tuple(self._key(k) for k in keys)
        with self._lock:
            queues = [self._live(key, now) for key in keys]
            if any(q is not None and len(q) >= self.per_minute for q in queues):
                raise TooManyRequests("too many failed logins: wait a minute and try again")
            for key, q in zip(keys, queues, strict=True):
                if q is None:
                    self._room(now)
                    q = self._attempts[key] = deque()
                q.append(attempt)
                self._attempts.move_to_end(key)
        return attempt

    def succeeded(self, attempt: tuple[float, int], *keys: str) -> None:
        """The attempt was a good login: it no longer counts (earlier failures still do)."""
        with self._lock:
            for key in keys:
                key = self._key(key)
                q = self._attempts.get(key)
                if q is not None:
                    with contextlib.suppress(ValueError):
                        q.remove(attempt)
                    if not q:
                        del self._attempts[key]
