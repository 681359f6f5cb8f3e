"""The cell fails closed on any configuration: every hardware value is bounded by the devices' published limits (no
value can switch a safety check off: a load-cell scale of 0, a watchdog at 0 Hz, an over-force limit past what the
gripper can push, a stale limit of a day), and a device that cannot be reached is a device fault: exit 3, one line,
nothing written."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from v2f.hw.config import load_hw_config

EXAMPLE = Path(__file__).resolve().parents[1] / "hw" / "example.toml"


@pytest.mark.parametrize(
    "override, message",
    [
        ("loadcell.scale=0", "[loadcell] scale"),
        ("loadcell.scale=100", "[loadcell] scale"),
        ("robot.watchdog_hz=0", "[robot] watchdog_hz"),
        ("robot.watchdog_hz=0.5", "[robot] watchdog_hz"),
        ("robot.stale_s=1e9", "[robot] stale_s"),
        ("robot.stale_s=0.2", "[robot] stale_s"),  # older than the watchdog's 100 ms: the program stopped by then
        ("robot.rtde_frequency_hz=300", "[robot] rtde_frequency_hz"),
        ("robot.tcp_offset_m=0,0,5", "[robot] tcp_offset_m"),
        ("loadcell.stale_s=1e9", "[loadcell] stale_s"),
        ("loadcell.rate_hz=0", "[loadcell] rate_hz"),
        ("loadcell.baudrate=1234", "[loadcell] baudrate"),
        ("gripper.modbus_slave=0", "[gripper] modbus_slave"),
        ("camera.resolution=8K", "[camera] resolution"),
        ("camera.camera_to_base=2,0,0,0,0,1,0,0,0,0,1,0,0,0,0,1", "[camera] camera_to_base"),
        ("safety.max_force_n=1e300", "[safety] max_force_n"),
        ("safety.max_force_n=25", "[safety] max_force_n"),  # FOR 0 pushes ~20 N: 25 N could never trip
        ("safety.max_force_n=0", "[safety] max_force_n"),
        ("safety.max_tcp_speed_m_s=3", "[safety] max_tcp_speed_m_s"),
        ("safety.max_joint_speed_rad_s=3", "[safety] max_joint_speed_rad_s"),
        ("safety.max_joint_accel_rad_s2=1e6", "[safety] max_joint_accel_rad_s2"),
        ("safety.workspace_max_m=1.1,0.8,1e9", "[safety] workspace_max_m"),
    ],
)
def test_a_value_that_would_weaken_a_check_is_refused_in_one_line(override, message):
    with pytest.raises(Exception) as refused:
        load_hw_config(EXAMPLE, [override])
    text = str(refused.value)
    assert type(refused.value).__name__ == "InputError" and message in text and "\n" not in text


def test_the_example_config_lies_within_the_limits():
    config = load_hw_config(EXAMPLE)
    assert config.safety.max_force_n == 5.0 and config.robot.watchdog_hz == 10.0


def test_a_device_that_cannot_be_reached_is_a_device_fault_with_nothing_written(tmp_path, small_model_dir):
    # Every device on loopback, where nothing listens: no packet leaves the machine.
    config = tmp_path / "hw.toml"
    text = EXAMPLE.read_text().replace('host = "192.168.1.10"', 'host = "127.0.0.1"')
    text = text.replace("socket://192.168.1.10:63352", "socket://127.0.0.1:9").replace("/dev/ttyACM0", "/dev/null-v2f")
    config.write_text(text)
    out = tmp_path / "cell"
    command = ["run", "--backend", "hw", "--config", str(config), "--model", str(small_model_dir), "--out", str(out)]
    done = subprocess.run([sys.executable, "-m", "v2f.cli", *command], capture_output=True, text=True, timeout=120)
    assert done.returncode == 3, done.stderr
    assert done.stderr.startswith("v2f: device fault: ") and done.stderr.count("\n") == 1, done.stderr
    assert not out.exists()


def _numeric_fields():
    import dataclasses
    import typing

    from v2f.hw.config import HW_SECTIONS

    for section, cls in HW_SECTIONS.items():
        hints = typing.get_type_hints(cls)
        for field in dataclasses.fields(cls):
            kind = hints[field.name]
            if kind in (int, float):
                yield section, field.name, 1
            elif typing.get_origin(kind) is tuple:
                default = getattr(cls(), field.name)
                yield section, field.name, max(len(default), 16 if field.name == "camera_to_base" else 1)


@pytest.mark.parametrize(("section", "name", "count"), list(_numeric_fields()))
@pytest.mark.parametrize("extreme", ["1e300", "-1e300"])
def test_every_numeric_hardware_value_is_bounded(section, name, count, extreme):
    """Generic over the config classes: a numeric value added without a bound fails here."""
    with pytest.raises(Exception) as refused:
        load_hw_config(EXAMPLE, [f"{section}.{name}={','.join([extreme] * count)}"])
    assert type(refused.value).__name__ == "InputError" and "\n" not in str(refused.value)
