"""The interface, option validation, the registry, and the layer's import rules."""

import ast
import subprocess
import sys
from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest
from gaitdash import devices
from gaitdash.devices import (
    DEFAULT_DRIVER,
    Device,
    DeviceConfigError,
    DeviceError,
    DeviceLost,
    DeviceOpenError,
    Option,
    SampleBatch,
    available_drivers,
    create_device,
    driver_class,
    driver_options,
    list_serial_ports,
    register_driver,
)
from gaitdash.devices.registry import DRIVERS

PACKAGE = Path(devices.__file__).parent


def test_errors_by_phase():
    for cls in (DeviceConfigError, DeviceOpenError, DeviceLost):
        assert issubclass(cls, DeviceError)


def test_sample_batch_checks_shapes():
    b = SampleBatch("pelvis", np.zeros(3), np.tile([1.0, 0, 0, 0], (3, 1)), np.zeros(3))
    assert len(b) == 3 and b.gyro_rad_s is None
    with pytest.raises(ValueError, match="pelvis"):
        SampleBatch("pelvis", np.zeros(3), np.zeros((2, 4)), np.zeros(3))
    with pytest.raises(ValueError):
        SampleBatch("pelvis", np.zeros(3), np.zeros((3, 4)), np.zeros(3), np.zeros((3, 2)))
    with pytest.raises(AttributeError):
        b.sensor = "left_foot"  # frozen


def test_available_drivers_default_first():
    names = available_drivers()
    assert names[0] == DEFAULT_DRIVER == "simulator"
    assert set(names) >= {"simulator", "replay", "serial-text", "xsens-mti", "witmotion"}


def test_unknown_driver_lists_the_available_ones():
    with pytest.raises(DeviceConfigError, match=r"unknown device driver 'xsens'.*simulator"):
        create_device("xsens")


def test_option_coercion_from_form_text():
    dev = create_device("simulator", sampling_rate_hz="200", seed="7", noise_deg=0)
    assert dev.options["sampling_rate_hz"] == 200.0 and dev.options["seed"] == 7
    dev = create_device("serial-text", port="/dev/ttyX", sensors="pelvis, left_foot")
    assert dev.sensors == ["pelvis", "left_foot"]
    with pytest.raises(DeviceConfigError, match=r"sampling_rate_hz.*a number.*'fast'"):
        create_device("simulator", sampling_rate_hz="fast")
    dev = create_device("xsens-mti", ports='{"pelvis": "/dev/ttyUSB0"}')  # JSON text
    assert dev.ports() == {"pelvis": "/dev/ttyUSB0"}
    with pytest.raises(DeviceConfigError, match="true or false"):
        create_device("replay", path="x.csv", loop="perhaps")


@pytest.mark.parametrize("driver", ["simulator", "serial-text", "xsens-mti", "witmotion"])
def test_the_old_rate_option_name_is_still_accepted(driver):
    # sessions stored and scripts written before 0.2.0 say sample_rate_hz
    ports = {"port": "/dev/ttyX"} if driver == "serial-text" else {"ports": {"pelvis": "/dev/x"}}
    extra = {} if driver == "simulator" else ports
    dev = create_device(driver, sample_rate_hz="120", **extra)
    assert dev.options["sampling_rate_hz"] == 120.0 and dev.sampling_rate_hz == 120.0
    assert "sample_rate_hz" not in dev.options and "sample_rate_hz" not in dev.describe()["options"]
    with pytest.raises(DeviceConfigError, match=r"both 'sampling_rate_hz' and its old name"):
        create_device(driver, sample_rate_hz=120, sampling_rate_hz=100, **extra)


def test_the_old_rate_option_name_is_unknown_to_a_driver_without_a_rate():
    with pytest.raises(DeviceConfigError, match=r"unknown option 'sample_rate_hz' for the replay"):
        create_device("replay", path="x.csv", sample_rate_hz=100)


def test_required_option_missing():
    with pytest.raises(DeviceConfigError, match="needs the option 'port'"):
        create_device("serial-text")
    with pytest.raises(DeviceConfigError, match="needs the option 'ports'"):
        create_device("xsens-mti")
    with pytest.raises(DeviceConfigError, match="needs the option 'path'"):
        create_device("replay")


def test_driver_options_describe_every_option():
    for name in available_drivers():
        opts = driver_options(name)
        assert opts, name
        for o in opts.values():
            assert set(o) == {"type", "default", "required", "help"} and o["help"]


def test_list_serial_ports_shape():
    ports = list_serial_ports()
    assert isinstance(ports, list)
    for p in ports:
        assert set(p) == {"device", "name", "description", "hwid"}


class _Constant(Device):
    """A driver in a dozen lines: one sensor, never any data."""

    NAME = "constant"
    OPTIONS: ClassVar[dict] = {"sensor": Option(str, "pelvis", "the sensor name")}

    @property
    def sensors(self):
        return [self.options["sensor"]]

    def status(self):
        return []

    def _start(self):
        pass

    def _stop(self):
        pass


def test_register_a_driver_from_outside():
    register_driver("constant", _Constant)
    try:
        dev = create_device("constant", sensor="left_foot")
        assert dev.sensors == ["left_foot"] and driver_class("constant") is _Constant
        dev.open(lambda b: None)
        assert dev.is_open and not dev.supports_walking
        dev.set_walking(True)  # the default is a no-op
        dev.close()
        with pytest.raises(
            DeviceConfigError, match=r"unknown option 'colour'.*valid options: sensor"
        ):
            create_device("constant", colour="red")
    finally:
        DRIVERS.pop("constant")


def test_callback_errors_do_not_kill_the_device(caplog):
    dev = create_device("simulator", seed=0)
    calls = []

    def bad(batch):
        calls.append(batch)
        raise RuntimeError("consumer bug")

    dev.open(bad)
    try:
        import time

        time.sleep(0.15)
    finally:
        dev.close()
    assert len(calls) > 7  # kept going after the first failure
    assert "on_samples callback failed" in caplog.text


def test_importing_devices_does_not_import_serial_or_drivers():
    code = (
        "import sys, gaitdash.devices as d; d.available_drivers(); "
        "print('serial' in sys.modules, 'gaitdash.devices.serial_drivers' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


def test_devices_layer_imports_only_core_lab_and_formats():
    # gaitdash.errors: the one error hierarchy, which imports nothing
    allowed_ours = (
        "gaitdash.core",
        "gaitdash.lab",
        "gaitdash.formats",
        "gaitdash.devices",
        "gaitdash.errors",
    )
    forbidden = {"fastapi", "starlette", "sqlalchemy", "asyncio", "pydantic", "uvicorn"}
    for path in PACKAGE.glob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                if node.level:  # relative: resolve against gaitdash.devices
                    base = ["gaitdash", "devices"][: 3 - node.level] if node.level <= 2 else []
                    mod = ".".join(base + ([node.module] if node.module else []))
                else:
                    mod = node.module or ""
                names = [mod]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            else:
                continue
            for mod in names:
                top = mod.split(".")[0]
                assert top not in forbidden, f"{path.name} imports {mod}"
                if top == "gaitdash":
                    assert mod.startswith(allowed_ours), f"{path.name} imports {mod}"
