"""Device options from a client, made safe for the server before the device is created."""

from __future__ import annotations

from ..config import Settings
from ..devices.base import DeviceConfigError


def server_device_options(settings: Settings, driver: str, options: dict) -> dict:
    """``options`` for ``create_device(driver, ...)`` on the server.

    The replay driver plays only recordings in ``<data dir>/recordings``, chosen by file
    name (``"recording": "walk.csv"``); a ``path`` from a client is refused, since it could
    name any file the server can read."""
    if driver != "replay":
        return options
    from ..devices.simulator import resolve_recording

    options = dict(options)
    if "path" in options:
        raise DeviceConfigError(
            "the server replays recordings from its recordings folder (<data dir>/recordings) "
            'by name: give "recording": "<file name>" instead of "path"'
        )
    name = options.pop("recording", None)
    return {**options, "path": str(resolve_recording(settings.recordings_dir, name))}
