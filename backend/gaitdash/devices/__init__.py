"""Sample sources for the live dashboard: simulator, recording replay, serial IMUs.

Imports only :mod:`gaitdash.core` and :mod:`gaitdash.formats`; threads and callbacks, no
asyncio (the services layer bridges with ``loop.call_soon_threadsafe``). See
``docs/devices.md`` for the interface, the drivers, the wire protocols and the alignment.
"""

from .base import (
    Device,
    DeviceConfigError,
    DeviceError,
    DeviceLost,
    DeviceOpenError,
    Option,
    SampleBatch,
    SensorStatus,
)
from .registry import (
    DEFAULT_DRIVER,
    available_drivers,
    create_device,
    driver_class,
    driver_options,
    list_serial_ports,
    register_driver,
)

__all__ = [
    "DEFAULT_DRIVER",
    "Device",
    "DeviceConfigError",
    "DeviceError",
    "DeviceLost",
    "DeviceOpenError",
    "Option",
    "SampleBatch",
    "SensorStatus",
    "available_drivers",
    "create_device",
    "driver_class",
    "driver_options",
    "list_serial_ports",
    "register_driver",
]
