"""The one Settings object (environment prefix ``GAITDASH_``); only api/ and the CLI read it."""

from __future__ import annotations

import os
import secrets
from datetime import datetime, tzinfo
from pathlib import Path

from pydantic import Field, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict


def default_data_dir() -> Path:
    """``$XDG_DATA_HOME/gaitdash`` (or ``~/.local/share/gaitdash``)."""
    base = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(base) / "gaitdash"


def local_zone_name() -> str:
    """The server's local zone as an IANA name when the system says (``TZ``,
    ``/etc/timezone``, the ``/etc/localtime`` link), else ``UTC`` when the local offset is
    0; else the zone's abbreviation."""
    tz = os.environ.get("TZ", "").lstrip(":")
    if (tz and "/" in tz) or tz == "UTC":
        return tz
    try:
        name = Path("/etc/timezone").read_text().strip()
        if name:
            return name
    except OSError:
        pass
    try:
        target = os.readlink("/etc/localtime")
        if "zoneinfo/" in target:
            return target.split("zoneinfo/", 1)[1]
    except OSError:
        pass
    local = datetime.now().astimezone()
    return "UTC" if not local.utcoffset() else (local.tzname() or "UTC")


def clinic_zone(name: str | None) -> tzinfo:
    """``name`` (IANA) as a tzinfo; None: the server's local zone (by its IANA name when the
    system gives one, so that summer and winter time follow the date; else its offset now)."""
    from zoneinfo import ZoneInfo, ZoneInfoNotFoundError

    try:
        return ZoneInfo(name or local_zone_name())
    except (ZoneInfoNotFoundError, ValueError):
        local = datetime.now().astimezone().tzinfo
        assert local is not None
        return local


class Settings(BaseSettings):
    """Server settings. Safe by default: localhost only, secrets generated per install."""

    model_config = SettingsConfigDict(env_prefix="GAITDASH_", extra="ignore")

    data_dir: Path = Field(default_factory=default_data_dir)
    database_url: str | None = None  #: default: SQLite in the data dir
    host: str = "127.0.0.1"
    port: int = 8000
    device: str = "simulator"  #: default device driver for new sessions
    token_ttl_s: int = 8 * 3600
    max_body_bytes: int = 64 * 1024 * 1024  #: largest upload (a recording CSV import)
    #: largest body of every other request (JSON, login forms): counted as it arrives
    max_json_body_bytes: int = 1024 * 1024
    #: largest size a compressed (.gz) upload may inflate to
    max_inflated_bytes: int = 128 * 1024 * 1024
    #: addresses (or networks) of reverse proxies whose X-Forwarded-For/-Proto are believed;
    #: default none: the TCP peer is the client (JSON list in GAITDASH_TRUSTED_PROXIES)
    trusted_proxies: list[str] = Field(default_factory=list)
    #: browser origins besides the server's own allowed to open the live WebSocket
    allowed_origins: list[str] = Field(default_factory=list)
    #: host names the server answers to besides ``localhost``, the one it listens on and (when
    #: it listens on every address) this machine's name; an address is always answered.
    #: JSON list in GAITDASH_ALLOWED_HOSTS, e.g. the name a reverse proxy passes on
    allowed_hosts: list[str] = Field(default_factory=list)
    login_attempts_per_minute: int = 10
    #: WebSocket messages per second per viewer, at least: 50 keeps the batching wait (uniform
    #: up to one period) under 20 ms, so the p99 delay stays under 25 ms; devices faster than
    #: 250 Hz get one message per 5 samples, up to 100/s (``acquisition.live_message_rate_hz``)
    live_rate_hz: float = 50.0
    #: run each live session (device, alignment, angles, storage) in a process of its own,
    #: so that several rooms recording at once never starve the API (health checks, Stop)
    session_processes: bool = True
    #: the most live sessions open at once (``GAITDASH_MAX_LIVE_SESSIONS``); one more is 503.
    #: Default (None): from this machine's cores and memory,
    #: :func:`gaitdash.services.capacity.default_max_live_sessions`; one more is refused
    max_live_sessions: int | None = Field(default=None, ge=1)
    #: a live session's process that sends nothing at all for this long (seconds; it sends
    #: its status twice a second) is frozen: it is killed and its walk kept as interrupted
    session_silence_s: float = Field(default=20.0, gt=0)
    #: the session cookie is always Secure (``serve --https``); it is also Secure on any
    #: request that arrived over HTTPS (TLS here, or X-Forwarded-Proto from a trusted proxy)
    cookie_secure: bool = False
    secret_key: str | None = None  #: default: generated once into the data dir
    #: the clinic's time zone (IANA name, e.g. ``Europe/Berlin``; GAITDASH_TIME_ZONE): the
    #: times in the PDFs and on the pages, named next to them ("14:05 CET"); default the
    #: server's local zone
    time_zone: str | None = None

    @field_validator("time_zone")
    @classmethod
    def _known_zone(cls, v: str | None) -> str | None:
        if v is None or not v.strip():
            return None
        from zoneinfo import ZoneInfo, ZoneInfoNotFoundError

        try:
            ZoneInfo(v.strip())
        except (ZoneInfoNotFoundError, ValueError):
            raise ValueError(
                f"GAITDASH_TIME_ZONE {v!r} is not a time zone name (e.g. Europe/Berlin, UTC)"
            ) from None
        return v.strip()

    def clinic_zone(self) -> tzinfo:
        """The clinic's time zone: :attr:`time_zone`, else the server's local zone."""
        return clinic_zone(self.time_zone)

    def clinic_zone_name(self) -> str:
        """Its name for the page (an IANA name the browser knows)."""
        return self.time_zone or local_zone_name()

    @property
    def resolved_database_url(self) -> str:
        return self.database_url or f"sqlite:///{self.data_dir / 'gaitdash.db'}"

    @property
    def live_session_cap(self) -> int:
        """``max_live_sessions``, or the default computed for this machine."""
        if self.max_live_sessions is not None:
            return self.max_live_sessions
        from .services.capacity import default_max_live_sessions

        return default_max_live_sessions()

    @property
    def spill_dir(self) -> Path:
        """Where a trial's samples wait while the database refuses writes (see
        :mod:`gaitdash.services.trial_writer`)."""
        return self.data_dir / "spill"

    @property
    def recordings_dir(self) -> Path:
        """The only folder the replay device plays recordings from (by file name)."""
        return self.data_dir / "recordings"

    def ensure_data_dir(self) -> Path:
        self.data_dir.mkdir(parents=True, exist_ok=True)
        try:
            os.chmod(self.data_dir, 0o700)
        except OSError:
            pass
        return self.data_dir

    def resolved_secret_key(self) -> str:
        """The signing key: from the environment, else a file in the data dir made on first use."""
        if self.secret_key:
            return self.secret_key
        path = self.ensure_data_dir() / "secret.key"
        if not path.exists():
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
            with os.fdopen(fd, "w") as f:
                f.write(secrets.token_urlsafe(48))
        return path.read_text().strip()
