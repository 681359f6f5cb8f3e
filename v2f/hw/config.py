"""The workcell's hardware configuration (TOML sections [robot], [gripper], [loadcell], [camera], [safety]).

The same file carries the episode's sections ([vision], [envelope], [controller], and [scene] for the twin that
`v2f handoff` compares against), so one file describes one cell. See hw/example.toml.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from v2f.config import build_sections, ranged
from v2f.errors import InputError
from v2f.hw.safety import SafetyLimits
from v2f.robot.camera import ZED_RESOLUTIONS, is_rigid
from v2f.robot.gripper_2f85 import TOOL_OFFSET_M
from v2f.robot.pads import PAD_MASS_KG
from v2f.robot.ur10e import UR10E_RTDE_FREQUENCIES_HZ

# The devices' own limits (hw/README.md gives the sources). Each value of a hardware config is checked against them
# where the config is built, so that no value can switch a check off (a scale of 0, a watchdog at 0 Hz, a stale
# limit of a day) or ask a device for what it cannot do.
MAX_TCP_OFFSET_M = 0.3  # the 2F-85's pinch point lies 0.15 m from the flange; a tool twice as long is a typo
MODBUS_SLAVE_IDS = (1, 247)  # Modbus RTU unit addresses
SERIAL_BAUDRATES = (9600, 19200, 38400, 57600, 115200, 230400, 460800, 921600)
LOADCELL_RATE_HZ = (1, 1000)  # what the firmware's R<hz> accepts (hw/firmware/v2f_loadcell)
# A reference-weight correction on top of the firmware's own COUNTS_PER_NEWTON: past a factor of 2 either way the
# firmware's calibration is wrong, and a scale near 0 would read every force as none.
LOADCELL_SCALE_RANGE = (0.5, 2.0)
# The pad that the load cell weighs at connect: below 2 g its weight drowns in the amplifier's noise; past 200 g it is
# not a fingertip pad.
PAD_MASS_RANGE_G = (2.0, 200.0)
MAX_STALE_S = 0.5  # no reading may be older than this, whatever the rates
MAX_FLUSH_FRAMES = 30


@dataclass(frozen=True)
class RobotConfig:
    host: str = ""  # no default: a config must say which robot (see DEVICE_ADDRESSES)
    rtde_frequency_hz: float = 500.0
    tcp_offset_m: tuple[float, float, float] = TOOL_OFFSET_M  # the 2F-85's pinch point from the flange
    stale_s: float = 0.1  # the receive timestamp must advance within this
    watchdog_hz: float = 10.0  # the controller stops the program if the PC is silent for 1 / this

    def __post_init__(self) -> None:
        if self.rtde_frequency_hz not in UR10E_RTDE_FREQUENCIES_HZ:
            rates = " or ".join(f"{f:g}" for f in UR10E_RTDE_FREQUENCIES_HZ)
            raise InputError(f"[robot] rtde_frequency_hz: a UR runs RTDE at {rates} Hz, got {self.rtde_frequency_hz!r}")
        ranged("[robot] watchdog_hz", self.watchdog_hz, float, 1.0, self.rtde_frequency_hz)
        # Data older than the watchdog's period cannot be current: the controller would have stopped by then.
        ranged("[robot] stale_s", self.stale_s, float, 2.0 / self.rtde_frequency_hz, 1.0 / self.watchdog_hz)
        offset = np.asarray(self.tcp_offset_m, float)
        if (
            offset.shape != (3,)
            or not np.all(np.abs(offset) <= MAX_TCP_OFFSET_M)
            or math.hypot(*offset) > MAX_TCP_OFFSET_M
        ):
            raise InputError(f"[robot] tcp_offset_m: 3 finite metres within {MAX_TCP_OFFSET_M:g} m of the flange")


@dataclass(frozen=True)
class GripperConfig:
    url: str = ""  # socket://HOST:63352 (the URCap) or rtu:///dev/ttyUSB0 (Modbus RTU, 115200 8N1); no default
    modbus_slave: int = 9

    def __post_init__(self) -> None:
        ranged("[gripper] modbus_slave", self.modbus_slave, int, *MODBUS_SLAVE_IDS)


@dataclass(frozen=True)
class LoadCellConfig:
    url: str = ""  # any pyserial URL, e.g. /dev/ttyACM0; no default
    baudrate: int = 115200
    stale_s: float = 0.1
    scale: float = 1.0  # reference-weight calibration on top of the firmware's own
    rate_hz: int = 200  # asked of the firmware at connect (R<hz>)
    pad_mass_g: float = PAD_MASS_KG * 1e3  # what the cell carries in front of it, weighed at commissioning

    def __post_init__(self) -> None:
        if self.baudrate not in SERIAL_BAUDRATES:
            raise InputError(
                f"[loadcell] baudrate: one of {', '.join(map(str, SERIAL_BAUDRATES))}, got {self.baudrate!r}"
            )
        ranged("[loadcell] rate_hz", self.rate_hz, int, *LOADCELL_RATE_HZ)
        ranged("[loadcell] scale", self.scale, float, *LOADCELL_SCALE_RANGE)
        ranged("[loadcell] pad_mass_g", self.pad_mass_g, float, *PAD_MASS_RANGE_G)
        # At least two samples within the stale limit, so that one late line is not a fault, and never a long one.
        ranged("[loadcell] stale_s", self.stale_s, float, 2.0 / self.rate_hz, MAX_STALE_S)


@dataclass(frozen=True)
class CameraConfig:
    source: str = "0"  # a V4L2 index, a video file or stream URL, or "zed-sdk"
    calibration_file: str = "hw/SN000000.conf"  # the ZED factory calibration (relative to the config file)
    resolution: str = "HD"
    camera_to_base: tuple[float, ...] = ()  # 16 numbers, row-major 4x4 (hand-eye calibration); empty: unknown
    flush_frames: int = 2

    def __post_init__(self) -> None:
        if self.resolution not in ZED_RESOLUTIONS:
            raise InputError(f"[camera] resolution: one of {', '.join(ZED_RESOLUTIONS)}, got {self.resolution!r}")
        ranged("[camera] flush_frames", self.flush_frames, int, 0, MAX_FLUSH_FRAMES)
        if len(self.camera_to_base) not in (0, 16):
            raise InputError(f"[camera] camera_to_base: 16 numbers (a row-major 4x4), got {len(self.camera_to_base)}")
        if self.camera_to_base and not is_rigid(np.reshape(np.asarray(self.camera_to_base, float), (4, 4))):
            raise InputError("[camera] camera_to_base: not a rigid transform (an orthonormal rotation and an offset)")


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
