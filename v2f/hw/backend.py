"""The hardware backend: the drivers of one workcell, assembled from a `HardwareConfig`, behind the safety layer."""

from __future__ import annotations

import socket
import time
from urllib.parse import urlparse

import numpy as np

from v2f.errors import InputError
from v2f.hw.config import HardwareConfig
from v2f.hw.safety import SafetyMonitor, safe_robot
from v2f.hw.zed import DepthFromPair, ZedCamera
from v2f.robot.faults import DeviceFault
from v2f.robot.interfaces import Robot


class WallClock:
    def now(self) -> float:
        return time.monotonic()

    def sleep(self, seconds: float) -> None:
        time.sleep(seconds)


class ControllerClock:
    """The cell's time is the arm controller's: its RTDE timestamp, which advances in real time on a UR10e and with
    the physics behind an emulator. A settle, a deadline or a cycle time then spans the same stretch of the physical
    process even when the controller's host falls behind real time (a loaded PC running the twin-backed emulators).

    Between two timestamps the local clock carries it on by at most one receive period. When the timestamp stops
    (a stale or lost link, or no link yet) the local clock carries it on after `stale_s`, so that a safe stop's
    gripper opening never waits on the arm."""

    def __init__(self, arm) -> None:
        self.arm = arm
        self._time_s, self._local_s = 0.0, time.monotonic()  # the last time given, and when
        self._offset_s: float | None = None  # controller time to this clock's, fixed when a link's first reading comes

    def now(self) -> float:
        local = time.monotonic()
        carried = self._time_s + (local - self._local_s)
        reading = self.arm.controller_time()
        if reading is None:
            self._offset_s, t = None, carried
        else:
            stamp, seen_at = reading
            quiet = local - seen_at
            t = stamp + min(quiet, 1.0 / self.arm.frequency_hz) + max(0.0, quiet - self.arm.stale_s)
            if self._offset_s is None:
                self._offset_s = carried - t
            t += self._offset_s
        self._time_s, self._local_s = max(t, self._time_s), local
        return self._time_s

    def sleep(self, seconds: float) -> None:
        end = self.now() + seconds
        while (left := end - self.now()) > 0:
            time.sleep(min(left, 0.5 / self.arm.frequency_hz))


def make_gripper(url: str, slave: int = 9):
    """`socket://HOST:PORT` (the URCap socket) or `rtu:///dev/PORT` (Modbus RTU)."""
    from v2f.hw.preflight import check_host
    from v2f.hw.robotiq_modbus import ModbusGripper
    from v2f.hw.robotiq_socket import SocketGripper

    parsed = urlparse(url)
    if parsed.scheme == "socket" and parsed.hostname:
        try:
            port = parsed.port or 63352
        except ValueError:  # not a number, or past 65535
            raise InputError(f"--gripper {url!r}: the port must be a number in 1-65535") from None
        return SocketGripper(check_host(parsed.hostname, "--gripper"), port)
    if parsed.scheme == "rtu" and parsed.path:
        return ModbusGripper(parsed.path, slave)
    raise InputError(f"--gripper {url!r}: expected socket://HOST:PORT or rtu:///dev/PORT")


def make_camera(config: HardwareConfig, depth_from_pair: DepthFromPair):
    c = config.camera
    pose = np.asarray(c.camera_to_base, float).reshape(4, 4) if c.camera_to_base else None
    return ZedCamera(
        config.camera_source(), config.calibration_path(), depth_from_pair, c.resolution, pose, c.flush_frames
    )


def hw_robot(config: HardwareConfig, depth_from_pair: DepthFromPair) -> tuple[Robot, SafetyMonitor]:
    """The cell's devices behind the safety layer; the camera computes depth with `depth_from_pair`."""
    from v2f.hw.loadcell import SerialLoadCell
    from v2f.hw.ur_arm import URArm

    r, lc = config.robot, config.loadcell
    arm = URArm(r.host, tuple(r.tcp_offset_m), r.rtde_frequency_hz, r.stale_s, r.watchdog_hz)
    robot = Robot(
        arm,
        make_gripper(config.gripper.url, config.gripper.modbus_slave),
        SerialLoadCell(lc.url, lc.stale_s, lc.baudrate, lc.scale, lc.rate_hz),
        make_camera(config, depth_from_pair),
        ControllerClock(arm),
    )
    return safe_robot(robot, config.safety)


# --- probing -------------------------------------------------------------------------------------------------------


def dashboard_query(host: str, commands: list[str], timeout_s: float = 2.0) -> dict[str, str]:
    """One answer line per command; OSError (a timeout included) when the server is missing or silent."""
    from v2f.hw.preflight import DASHBOARD_WELCOME

    with socket.create_connection((host, 29999), timeout=timeout_s) as conn:
        reader = conn.makefile("r", errors="replace")
        welcome = reader.readline(256)
        if not welcome.startswith(DASHBOARD_WELCOME):
            raise DeviceFault(f"arm at {host}: not a UR dashboard server on port 29999 (it said {welcome[:60]!r})")
        answers = {}
        for command in commands:
            conn.sendall(command.encode() + b"\n")
            answers[command] = reader.readline(4096).strip()
        return answers


def probe_arm(host: str, frequency_hz: float = 125.0) -> dict:
    """Read-only: the RTDE receive interface and the dashboard; no program is uploaded."""
    import rtde_receive

    from v2f.hw.preflight import RTDE_CONNECT_TIMEOUT_S, check_host, rtde_handshake, within

    rtde_handshake(check_host(host))  # ur_rtde would wait for a silent or foreign host forever
    try:
        receive = within(
            RTDE_CONNECT_TIMEOUT_S,
            f"arm at {host}: RTDE",
            lambda: rtde_receive.RTDEReceiveInterface(host, frequency_hz),
        )
    except DeviceFault:
        raise
    except RuntimeError as exc:
        raise DeviceFault(f"arm at {host}: cannot connect to RTDE ({exc})") from None
    try:
        first = receive.getTimestamp()
        time.sleep(0.1)
        state = {
            "q_rad": [round(v, 5) for v in receive.getActualQ()],
            "tcp_pose": [round(v, 5) for v in receive.getActualTCPPose()],
            "timestamp_s": receive.getTimestamp(),
            "protective_stop": receive.isProtectiveStopped(),
            "emergency_stop": receive.isEmergencyStopped(),
        }
        if state["timestamp_s"] == first:
            raise DeviceFault(f"arm at {host}: stale data (the controller timestamp does not advance)")
    finally:
        receive.disconnect()
    try:
        state["dashboard"] = dashboard_query(host, ["robotmode", "safetystatus", "PolyscopeVersion"])
    except OSError as exc:
        raise DeviceFault(f"arm at {host}: no dashboard server on port 29999 ({exc})") from None
    if state["protective_stop"] or state["emergency_stop"]:
        raise DeviceFault(f"arm at {host}: {'emergency' if state['emergency_stop'] else 'protective'} stop")
    return state


def probe_gripper(url: str) -> dict:
    gripper = make_gripper(url)
    gripper.connect()
    try:
        gripper.activate()
        s = gripper.observe()
    finally:
        gripper.disconnect()
    if s.fault:
        from v2f.hw.robotiq_socket import fault_name

        raise DeviceFault(f"gripper {url}: fault {fault_name(s.fault)}")
    return {"position": s.position, "width_mm": round(s.width_m * 1e3, 2), "object_status": s.object_status}


def probe_load_cell(url: str, seconds: float = 0.5) -> dict:
    from v2f.hw.loadcell import SerialLoadCell

    cell = SerialLoadCell(url)
    cell.connect()
    try:
        time.sleep(seconds)
        reading = cell.observe()
        return {
            "force_n": round(reading.force_n, 4),
            "bad_lines": cell.bad_lines,
            "resets": cell.resets,
            "gaps": cell.gaps,
        }
    finally:
        cell.disconnect()


def probe(robot_host: str | None, gripper_url: str | None, load_cell_url: str | None) -> tuple[dict, list[str]]:
    """Each named device's state, and the reasons of those that are missing or faulty."""
    report, failures = {}, []
    for name, target, check in (
        ("arm", robot_host, probe_arm),
        ("gripper", gripper_url, probe_gripper),
        ("load_cell", load_cell_url, probe_load_cell),
    ):
        if target is None:
            continue
        try:
            report[name] = {"ok": True, "target": target, **check(target)}
        except DeviceFault as exc:
            report[name] = {"ok": False, "target": target, "error": str(exc)}
            failures.append(str(exc))
    return report, failures
