"""Device options from a client, made safe for the server before the device is created."""

from __future__ import annotations

import os
import stat

from ..config import Settings
from ..devices.base import DeviceConfigError


def server_device_options(settings: Settings, driver: str, options: dict) -> dict:
    """``options`` for ``create_device(driver, ...)`` on the server.

    The replay driver plays only recordings in ``<data dir>/recordings``, chosen by file
    name (``"recording": "walk.csv"``); a ``path`` from a client is refused, since it could
    name any file the server can read."""
    if driver != "replay":
        for path in _client_ports(options):
            _check_serial_port(path)
        return options
    from ..devices.simulator import resolve_recording

    options = dict(options)
    if "path" in options:
        raise DeviceConfigError(
            "the server replays recordings from its recordings folder (<data dir>/recordings) "
            'by name: give "recording": "<file name>" instead of "path"'
        )
    name = options.pop("recording", None)
    return {
        **options,
        "path": str(resolve_recording(settings.recordings_dir, name)),
        # the server's limit, whatever a client sent: a gzip bomb never inflates whole
        "max_bytes": settings.max_inflated_bytes,
    }


def _client_ports(options: dict) -> list[str]:
    """The serial ports a client's options name (``port``, or the values of ``ports``)."""
    found = [options["port"]] if isinstance(options.get("port"), str) else []
    ports = options.get("ports")
    if isinstance(ports, dict):
        found += [p for p in ports.values() if isinstance(p, str)]
    return found


def _check_serial_port(path: str) -> None:
    """Refuse a port that is not a serial device of this computer, in one sentence whatever
    the path is (missing, a file, a folder, a URL): the answer must not tell a client which
    files exist on the server, and a pyserial URL (``socket://``, ``rfc2217://``) would make
    the server open network connections."""
    shown = path.strip()[:80]
    refused = DeviceConfigError(
        f"{shown!r} is not a serial port of this computer: choose one from the list of "
        "serial ports (a path such as /dev/ttyUSB0)"
    )
    if "://" in path or not os.path.isabs(path.strip()):
        raise refused
    try:
        mode = os.stat(os.path.realpath(path.strip())).st_mode
    except (OSError, ValueError):
        raise refused from None
    if not stat.S_ISCHR(mode):
        raise refused
