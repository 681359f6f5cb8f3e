"""The workcell's hardware configuration (TOML sections [robot], [gripper], [loadcell], [camera], [safety]).

The same file carries the episode's sections ([vision], [envelope], [controller], and [scene] for the twin that
`v2f handoff` compares against), so one file describes one cell. See hw/example.toml.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

from v2f.config import build_sections
from v2f.errors import InputError
from v2f.hw.safety import SafetyLimits
from v2f.robot.gripper_2f85 import TOOL_OFFSET_M


@dataclass(frozen=True)
class RobotConfig:
    host: str = ""  # no default: a config must say which robot (see DEVICE_ADDRESSES)
    rtde_frequency_hz: float = 500.0
    tcp_offset_m: tuple[float, float, float] = TOOL_OFFSET_M  # the 2F-85's pinch point from the flange
    stale_s: float = 0.1  # the receive timestamp must advance within this
    watchdog_hz: float = 10.0  # the controller stops the program if the PC is silent for 1 / this


@dataclass(frozen=True)
class GripperConfig:
    url: str = ""  # socket://HOST:63352 (the URCap) or rtu:///dev/ttyUSB0 (Modbus RTU, 115200 8N1); no default
    modbus_slave: int = 9


@dataclass(frozen=True)
class LoadCellConfig:
    url: str = ""  # any pyserial URL, e.g. /dev/ttyACM0; no default
    baudrate: int = 115200
    stale_s: float = 0.1
    scale: float = 1.0  # reference-weight calibration on top of the firmware's own
    rate_hz: int = 200  # asked of the firmware at connect (R<hz>)


@dataclass(frozen=True)
class CameraConfig:
    source: str = "0"  # a V4L2 index, a video file or stream URL, or "zed-sdk"
    calibration_file: str = "hw/SN000000.conf"  # the ZED factory calibration (relative to the config file)
    resolution: str = "HD"
    camera_to_base: tuple[float, ...] = ()  # 16 numbers, row-major 4x4 (hand-eye calibration); empty: unknown
    flush_frames: int = 2


@dataclass(frozen=True)
class HardwareConfig:
    robot: RobotConfig = field(default_factory=RobotConfig)
    gripper: GripperConfig = field(default_factory=GripperConfig)
    loadcell: LoadCellConfig = field(default_factory=LoadCellConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    safety: SafetyLimits = field(default_factory=SafetyLimits)
    source: Path | None = None

    def camera_source(self) -> int | str:
        return int(self.camera.source) if self.camera.source.isdigit() else self.camera.source

    def calibration_path(self) -> Path:
        path = Path(self.camera.calibration_file)
        return path if path.is_absolute() or self.source is None else self.source.parent / path


HW_SECTIONS = {
    "robot": RobotConfig,
    "gripper": GripperConfig,
    "loadcell": LoadCellConfig,
    "camera": CameraConfig,
    "safety": SafetyLimits,
}


# Where each device is: a hardware config names every one itself. A missing section or key is refused before any
# socket opens, so that a typo never reaches whatever robot sits at a familiar default address.
DEVICE_ADDRESSES = (("robot", "host"), ("gripper", "url"), ("loadcell", "url"))


def split_overrides(overrides: list[str]) -> tuple[list[str], list[str]]:
    """(hardware overrides, episode overrides) from SECTION.KEY=VALUE items."""
    hw = [o for o in overrides if o.partition(".")[0] in HW_SECTIONS]
    return hw, [o for o in overrides if o not in hw]


def load_hw_config(path: Path, overrides: list[str] | None = None) -> HardwareConfig:
    if not Path(path).is_file():
        raise InputError(f"--config {path}: file not found")
    parts = build_sections({name: cls() for name, cls in HW_SECTIONS.items()}, path, overrides)
    config = HardwareConfig(**parts, source=Path(path))
    for section, key in DEVICE_ADDRESSES:
        if not getattr(getattr(config, section), key).strip():
            raise InputError(
                f"{path}: [{section}] {key} is not set: the hardware backend has no default device address"
            )
    if len(config.camera.camera_to_base) not in (0, 16):
        raise InputError(
            f"{path} [camera]: camera_to_base needs 16 numbers (a row-major 4x4), got "
            f"{len(config.camera.camera_to_base)}"
        )
    if not (config.gripper.url.startswith("socket://") or config.gripper.url.startswith("rtu://")):
        raise InputError(
            f"{path} [gripper]: url must be socket://HOST:PORT or rtu:///dev/PORT, got {config.gripper.url!r}"
        )
    return config


def to_toml(config: HardwareConfig) -> str:
    """The hardware sections as TOML text (for generated configs)."""
    lines = []
    for name in HW_SECTIONS:
        lines.append(f"[{name}]")
        for key, value in dataclasses.asdict(getattr(config, name)).items():
            lines.append(f"{key} = {_toml_value(value)}")
        lines.append("")
    return "\n".join(lines)


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, tuple | list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return repr(float(value) if isinstance(value, float) else value)
