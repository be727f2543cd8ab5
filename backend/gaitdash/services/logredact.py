"""Tokens never reach a log, whatever logged them: :class:`RedactSecrets`.

A live page opens its WebSocket with ``?token=...`` (a browser cannot set a header on a
WebSocket), and uvicorn writes the path with its query into its log: the "[accepted]" line
at level info, the whole request line and its headers (Cookie, Authorization) at debug, the
ASGI scope at trace. A token copied from such a line logged its reader in as the clinician.

The filter rewrites every record before any handler formats it: the value of every
``token=`` (also ``access_token=``, ``csrf_token=``) query or form field, a ``Bearer``
credential and the session cookie become ``[redacted]``. It is installed on the uvicorn
loggers (``uvicorn``, ``uvicorn.error``, ``uvicorn.access``, ``uvicorn.asgi``), on the
handlers of the log configuration ``gaitdash serve`` gives uvicorn
(:func:`uvicorn_log_config`) so that records propagated from any child logger pass it too,
and on :data:`logging.lastResort` (the handler of the package's own warnings).
"""

from __future__ import annotations

import copy
import logging
import re
from typing import Any

#: what replaces a secret in a log line
REDACTED = "[redacted]"
#: the session cookie's name (api/deps.py COOKIE; not imported: services do not import api)
SESSION_COOKIE = "gaitdash_session"
#: the loggers uvicorn writes to
UVICORN_LOGGERS = ("uvicorn", "uvicorn.error", "uvicorn.access", "uvicorn.asgi")

_PATTERNS = (
    # ?token=..., &access_token=..., b'token=...' (a query string's repr): up to the next
    # separator of a query, a header, a quoted string or a log line
    re.compile(r"(?i)(token=)[^&\s'\"<>\[\](),;]+"),
    re.compile(r"(?i)(token%3D)[^&\s'\"<>\[\](),;%]+"),
    re.compile(r"(?i)(bearer\s+)[^\s'\",;]+"),
    re.compile(rf"(?i)({SESSION_COOKIE}=)[^;\s'\",]+"),
)


def redact(text: str) -> str:
    """``text`` with every token, bearer credential and session cookie value replaced."""
    for pattern in _PATTERNS:
        text = pattern.sub(lambda m: m.group(1) + REDACTED, text)
    return text


class RedactSecrets(logging.Filter):
    """Rewrites a record's message (its arguments merged in) with :func:`redact`; never
    drops a record. The exception text, when there is one, is redacted too."""

    def filter(self, record: logging.LogRecord) -> bool:
        try:
            message = record.getMessage()
        except Exception:  # a malformed record: leave it to the handler to report
            return True
        clean = redact(message)
        if clean != message:
            record.msg, record.args = clean, None
            # uvicorn's coloured copy of the message would be formatted instead: drop it
            record.__dict__.pop("color_message", None)
        if record.exc_info and not record.exc_text:
            record.exc_text = logging.Formatter().formatException(record.exc_info)
        if record.exc_text:
            record.exc_text = redact(record.exc_text)
        return True


_FILTER = RedactSecrets()


def install() -> None:
    """Put the filter on the uvicorn loggers, their handlers and :data:`logging.lastResort`
    (idempotent: once per logger or handler)."""
    targets: list[logging.Filterer] = []
    for name in UVICORN_LOGGERS:
        logger = logging.getLogger(name)
        targets.append(logger)
        targets.extend(logger.handlers)
    if logging.lastResort is not None:
        targets.append(logging.lastResort)
    for target in targets:
        if not any(isinstance(f, RedactSecrets) for f in target.filters):
            target.addFilter(_FILTER)


def uvicorn_log_config() -> dict[str, Any]:
    """uvicorn's own log configuration with :class:`RedactSecrets` on every handler (for
    ``uvicorn.run(log_config=...)``): a record passes it whichever logger it came from."""
    from uvicorn.config import LOGGING_CONFIG

    config = copy.deepcopy(LOGGING_CONFIG)
    config.setdefault("filters", {})["redact_secrets"] = {"()": f"{__name__}.RedactSecrets"}
    for handler in config.get("handlers", {}).values():
        handler["filters"] = [*handler.get("filters", []), "redact_secrets"]
    for name in UVICORN_LOGGERS:
        logger = config.setdefault("loggers", {}).get(name)
        if logger is not None:
            logger["filters"] = [*logger.get("filters", []), "redact_secrets"]
    return config
