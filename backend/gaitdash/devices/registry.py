"""Driver name -> class, imported on first use (python-can's interface registry, in small).

>>> dev = create_device("simulator", sampling_rate_hz=100)        # doctest: +SKIP
>>> dev.open(on_samples=print)                                   # doctest: +SKIP

A new driver is one module with a :class:`~gaitdash.devices.base.Device` subclass and one
line in :data:`DRIVERS` (or a :func:`register_driver` call from outside the package).
"""

from __future__ import annotations

import importlib

from .base import Device, DeviceConfigError

#: driver name -> "module:Class"; modules are imported only when the driver is used
DRIVERS: dict[str, str] = {
    "simulator": "gaitdash.devices.simulator:SimulatorDevice",
    "replay": "gaitdash.devices.simulator:ReplayDevice",
    "serial-text": "gaitdash.devices.serial_drivers:SerialTextDevice",
    "xsens-mti": "gaitdash.devices.serial_drivers:XsensMtiDevice",
    "witmotion": "gaitdash.devices.serial_drivers:WitmotionDevice",
}

#: the device the dashboard uses when none is configured
DEFAULT_DRIVER = "simulator"


def register_driver(name: str, target: str | type[Device]) -> None:
    """Add (or replace) a driver: ``target`` is a Device subclass or ``"module:Class"``."""
    if isinstance(target, type):
        target = f"{target.__module__}:{target.__qualname__}"
    DRIVERS[name] = target


def available_drivers() -> list[str]:
    """Names of the registered drivers (default first)."""
    return sorted(DRIVERS, key=lambda n: (n != DEFAULT_DRIVER, n))


def driver_class(name: str) -> type[Device]:
    """The Device subclass of a driver name; DeviceConfigError for an unknown name."""
    try:
        target = DRIVERS[name]
    except KeyError:
        raise DeviceConfigError(
            f"unknown device driver '{name}'; available: {', '.join(available_drivers())}"
        ) from None
    module, _, attr = target.partition(":")
    try:
        cls = getattr(importlib.import_module(module), attr)
    except ImportError as exc:
        raise DeviceConfigError(
            f"the {name} driver cannot be loaded: {exc} (is the package installed?)"
        ) from None
    if not (isinstance(cls, type) and issubclass(cls, Device)):
        raise DeviceConfigError(f"driver '{name}' ({target}) is not a Device class")
    return cls


def driver_options(name: str) -> dict[str, dict]:
    """option name -> {type, default, required, help} of a driver (for forms and docs)."""
    cls = driver_class(name)
    return {
        k: {"type": o.kind.__name__, "default": o.default, "required": o.required, "help": o.help}
        for k, o in cls.OPTIONS.items()
    }


def create_device(name: str = DEFAULT_DRIVER, **options) -> Device:
    """A device of driver ``name`` with validated ``options`` (not yet open).

    Raises DeviceConfigError for an unknown driver, an unknown option (naming it and
    listing the valid ones) or a bad value.
    """
    return driver_class(name)(**options)


def list_serial_ports() -> list[dict[str, str]]:
    """Serial ports the system sees: ``device`` (path), ``name``, ``description``, ``hwid``."""
    from serial.tools import list_ports

    ports = [
        {
            "device": p.device,
            "name": p.name or p.device,
            "description": p.description or "",
            "hwid": p.hwid or "",
        }
        for p in list_ports.comports()
    ]
    return sorted(ports, key=lambda p: p["device"])
