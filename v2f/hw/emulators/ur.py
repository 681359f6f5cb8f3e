"""A UR e-Series controller emulator that the real ur_rtde client can drive.

It serves, on one host address, the ports ur_rtde opens:
- 30004 RTDE: protocol version 2, controller version, output and input recipes, start / pause, data packages;
- 29999 dashboard: the text commands ur_rtde and a lab use (running, robotmode, safetystatus, stop, play,
  unlock protective stop, PolyscopeVersion, is in remote control, popup, ...);
- 30001-30003 script ports: a program uploaded there runs. The program ur_rtde uploads (`rtde_control`) is a
  register protocol: input_int_register_0 carries a command, input_double_register_0.. its arguments, and the
  program answers 1 (ready) or 2 (done) in output_int_register_0; this module executes that protocol the way the
  URScript does (blocking and asynchronous movej / movel, stopj / stopl, set_tcp, the RTDE watchdog, protective
  stop, stop script), with joint motion from `ur_motion`.

Faults for tests, as dashboard commands only this emulator knows: `emulate protective_stop`, `emulate
emergency_stop`, `emulate freeze` (data keeps flowing, the timestamp and state stop), `emulate thaw`,
`emulate drop` (every RTDE connection is closed), `emulate speed <x>` (the controller's clock runs at x times real
time, as a loaded PC running this emulator does).

Run it as its own process (`python -m v2f.hw.emulators.ur --host 127.0.0.2`): ur_rtde's constructors hold the
GIL while they wait for the controller, so an emulator in the same interpreter would deadlock.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import re
import socket
import struct
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from v2f.hw.emulators.ur_motion import linear_trajectory, stop_trajectory, tcp_pose
from v2f.robot.planner import joint_trajectory
from v2f.robot.so3 import pose_to_matrix
from v2f.robot.ur10e import CONTROL_PERIOD_S, HOME_Q, solve_ik

RTDE_PORT, DASHBOARD_PORT, SCRIPT_PORTS = 30004, 29999, (30001, 30002, 30003)
CONTROLLER_VERSION = (5, 11, 1, 108318)
POLYSCOPE = "URSoftware 5.11.1.108318 (Mar 22 2021)"

# RTDE message types
V, VERSION, TEXT, DATA, SETUP_OUT, SETUP_IN, START, PAUSE = b"V", b"v", b"M", b"U", b"O", b"I", b"S", b"P"

PACK = {
    "DOUBLE": ">d",
    "UINT32": ">I",
    "INT32": ">i",
    "UINT64": ">Q",
    "UINT8": ">B",
    "BOOL": ">?",
    "VECTOR6D": ">6d",
    "VECTOR3D": ">3d",
    "VECTOR6INT32": ">6i",
    "VECTOR6UINT32": ">6I",
}

# The controller's variable types (UR's RTDE guide); registers are matched by pattern below.
VARIABLE_TYPES = {
    "timestamp": "DOUBLE",
    "actual_execution_time": "DOUBLE",
    "speed_scaling": "DOUBLE",
    "target_speed_fraction": "DOUBLE",
    "actual_momentum": "DOUBLE",
    "actual_main_voltage": "DOUBLE",
    "actual_robot_voltage": "DOUBLE",
    "actual_robot_current": "DOUBLE",
    "standard_analog_input0": "DOUBLE",
    "standard_analog_input1": "DOUBLE",
    "standard_analog_output0": "DOUBLE",
    "standard_analog_output1": "DOUBLE",
    "io_current": "DOUBLE",
    "tool_analog_input0": "DOUBLE",
    "tool_analog_input1": "DOUBLE",
    "tool_output_current": "DOUBLE",
    "tool_temperature": "DOUBLE",
    "tcp_force_scalar": "DOUBLE",
    "payload": "DOUBLE",
    "target_q": "VECTOR6D",
    "target_qd": "VECTOR6D",
    "target_qdd": "VECTOR6D",
    "target_current": "VECTOR6D",
    "target_moment": "VECTOR6D",
    "actual_q": "VECTOR6D",
    "actual_qd": "VECTOR6D",
    "actual_current": "VECTOR6D",
    "joint_control_output": "VECTOR6D",
    "actual_TCP_pose": "VECTOR6D",
    "actual_TCP_speed": "VECTOR6D",
    "actual_TCP_force": "VECTOR6D",
    "target_TCP_pose": "VECTOR6D",
    "target_TCP_speed": "VECTOR6D",
    "joint_temperatures": "VECTOR6D",
    "actual_joint_voltage": "VECTOR6D",
    "ft_raw_wrench": "VECTOR6D",
    "payload_inertia": "VECTOR6D",
    "actual_current_as_torque": "VECTOR6D",
    "actual_tool_accelerometer": "VECTOR3D",
    "elbow_position": "VECTOR3D",
    "elbow_velocity": "VECTOR3D",
    "payload_cog": "VECTOR3D",
    "actual_digital_input_bits": "UINT64",
    "actual_digital_output_bits": "UINT64",
    "robot_mode": "INT32",
    "safety_mode": "INT32",
    "safety_status": "INT32",
    "tool_output_voltage": "INT32",
    "joint_mode": "VECTOR6INT32",
    "robot_status_bits": "UINT32",
    "safety_status_bits": "UINT32",
    "runtime_state": "UINT32",
    "analog_io_types": "UINT32",
    "tool_mode": "UINT32",
    "tool_analog_input_types": "UINT32",
    "script_control_line": "UINT32",
    "output_bit_registers0_to_31": "UINT32",
    "output_bit_registers32_to_63": "UINT32",
    "input_bit_registers0_to_31": "UINT32",
    "input_bit_registers32_to_63": "UINT32",
    "euromap67_input_bits": "UINT32",
    "euromap67_output_bits": "UINT32",
    "tool_output_mode": "UINT8",
    "tool_digital_output0_mode": "UINT8",
    "tool_digital_output1_mode": "UINT8",
    "standard_digital_output_mask": "UINT8",
    "standard_digital_output": "UINT8",
    "configurable_digital_output_mask": "UINT8",
    "configurable_digital_output": "UINT8",
    "tool_digital_output_mask": "UINT8",
    "tool_digital_output": "UINT8",
    "speed_slider_mask": "UINT32",
    "speed_slider_fraction": "DOUBLE",
    "external_force_torque": "VECTOR6D",
    "standard_analog_output_0": "DOUBLE",
    "standard_analog_output_1": "DOUBLE",
    "standard_analog_output_mask": "UINT8",
    "standard_analog_output_type": "UINT8",
}
REGISTER = re.compile(r"^(input|output)_(int|double|bit)_register_(\d+)$")

# safety_status_bits and robot_status_bits
SAFETY_NORMAL, SAFETY_PROTECTIVE, SAFETY_ESTOP_BITS = 1 << 0, 1 << 2, (1 << 5) | (1 << 6) | (1 << 7)
STATUS_POWER_ON, STATUS_PROGRAM_RUNNING = 1 << 0, 1 << 1
RUNTIME_STOPPED, RUNTIME_PLAYING, RUNTIME_PAUSED = 1, 2, 4
READY, DONE = 1, 2  # the control program's answers in output_int_register_0
REALTIME_COMMANDS = {6, 9, 10, 11, 24, 25, 26, 27, 38, 58, 66, 67, 68, 69, 70, 71}


def variable_type(name: str) -> str:
    match = REGISTER.match(name)
    if match:
        return {"int": "INT32", "double": "DOUBLE", "bit": "BOOL"}[match.group(2)]
    return VARIABLE_TYPES.get(name, "NOT_FOUND")


@dataclass
class Motion:
    trajectory: np.ndarray  # (n, 6) joint targets, one per control period
    blocking: bool  # the program's main loop waits for it
    index: int = 0
    servo: bool = False  # a servoJ target: no async operation to report


@dataclass
class URState:
    """The controller: joint state, registers, safety and the running program. Guarded by `lock`."""

    q: np.ndarray
    tcp_offset: np.ndarray = field(default_factory=lambda: np.zeros(6))
    time_s: float = 0.0
    qd: np.ndarray = field(default_factory=lambda: np.zeros(6))
    in_int: list[int] = field(default_factory=lambda: [0] * 48)
    in_double: list[float] = field(default_factory=lambda: [0.0] * 48)
    out_int: list[int] = field(default_factory=lambda: [0] * 48)
    out_double: list[float] = field(default_factory=lambda: [0.0] * 48)
    safety_bits: int = SAFETY_NORMAL
    runtime_state: int = RUNTIME_STOPPED
    program: str = "<unnamed>"
    frozen: bool = False
    events: list[str] = field(default_factory=list)
    lock: threading.RLock = field(default_factory=threading.RLock)


class ControlProgram:
    """The rtde_control URScript, executed as a state machine stepped once per control period."""

    SETTLE_RAD, SETTLE_TIMEOUT_S = 1e-3, 1.0

    def __init__(self, state: URState, register_offset: int, actual: Callable[[], np.ndarray]) -> None:
        self.s, self.offset, self.actual = state, register_offset, actual
        self.motion: Motion | None = None
        self.executing = False
        self.async_writes, self.async_operation = 0, 0
        self.watchdog_period_s = 0.0
        self.last_kick_s = state.time_s
        self._async_progress(-1)  # reset_async_progress()
        self._out_int(0, READY)

    # --- registers, with the program's offset ------------------------------------------------------------------

    def _in_int(self, k: int) -> int:
        return self.s.in_int[k + self.offset]

    def _in_double(self, k: int) -> float:
        return self.s.in_double[k + self.offset]

    def _vector(self, k: int) -> np.ndarray:
        return np.array([self._in_double(k + i) for i in range(6)])

    def _out_int(self, k: int, value: int) -> None:
        self.s.out_int[k + self.offset] = value

    def _out_vector(self, values: np.ndarray) -> None:
        for i, value in enumerate(values):
            self.s.out_double[i + self.offset] = float(value)

    def kicked(self) -> None:
        self.last_kick_s = self.s.time_s

    # --- one control period ------------------------------------------------------------------------------------

    def step(self) -> bool:
        """Advance the program; False once it has ended."""
        s = self.s
        if self.watchdog_period_s and s.time_s - self.last_kick_s > self.watchdog_period_s:
            s.events.append(f"{s.time_s:.3f} RTDE watchdog expired: program stopped")
            self._stop_motion(10.0)
            return False
        if self.motion is not None:
            m = self.motion
            q_target = m.trajectory[min(m.index, len(m.trajectory) - 1)]
            m.index += 1
            # A move is done when the joints are there: at once for the kinematic arm, after settling for the twin.
            finished = m.index >= len(m.trajectory) and (
                np.abs(self.actual() - q_target).max() < self.SETTLE_RAD
                or (m.index - len(m.trajectory)) * CONTROL_PERIOD_S > self.SETTLE_TIMEOUT_S
            )
            blocking = m.blocking
            if finished:
                self.motion = None
                if not blocking and not m.servo:
                    self._async_finished()
            self._command_q(q_target)
            if blocking:
                if finished:
                    self._out_int(0, DONE)
                return True
        cmd = self._in_int(0)
        if cmd in REALTIME_COMMANDS:
            self.process(cmd)
            self._out_int(0, READY)
        elif cmd == 0:
            self.executing = False
            self._out_int(0, READY)
        elif not self.executing:
            self.executing = True
            return self.process(cmd)
        return True

    def _command_q(self, q: np.ndarray) -> None:
        self.s.qd = (q - self.s.q) / CONTROL_PERIOD_S
        self.s.q = q

    def _async_progress(self, value: int) -> None:
        """The script's async status word in output_int_register (offset) 2: operation id in bits 24-30, a write
        counter in bits 16-22, bit 15 set while running, progress in bits 0-14."""
        self.async_writes = (self.async_writes + 1) % 128
        if value == 0:
            self.async_operation = (self.async_operation + 1) % 128
        word = self.async_writes * 65536 + self.async_operation * 16777216
        if value >= 0:
            word += min(value, 32767) + 32768
        self._out_int(2, word)

    def _async_finished(self) -> None:
        self._async_progress(-1)

    def _start(self, trajectory: np.ndarray, asynchronous: bool) -> None:
        self.motion = Motion(trajectory, blocking=not asynchronous)
        if asynchronous:
            self._async_progress(0)
            self._out_int(0, DONE)

    def _stop_motion(self, decel: float) -> None:
        if self.motion is not None and not self.motion.blocking and not self.motion.servo:
            self._async_finished()
        self.motion = None
        if np.abs(self.s.qd).max() > 1e-9:
            self.motion = Motion(stop_trajectory(self.s.q, self.s.qd, decel, CONTROL_PERIOD_S), blocking=True)
        else:
            self.s.qd = np.zeros(6)

    def process(self, cmd: int) -> bool:
        s = self.s
        asynchronous = self._in_int(1) == 1
        speed, accel = self._in_double(6), self._in_double(7)
        try:
            if cmd in (1, 2):  # movej, movej_ik
                q = self._vector(0) if cmd == 1 else solve_ik(self._pose_matrix(self._vector(0)), s.q)
                self._stop_async()
                self._start(joint_trajectory(s.q, q, speed, accel, CONTROL_PERIOD_S), asynchronous)
                return True
            if cmd in (3, 4):  # movel, movel_fk
                target = self._vector(0) if cmd == 3 else tcp_pose(self._vector(0), s.tcp_offset)
                self._stop_async()
                trajectory = linear_trajectory(s.q, target, s.tcp_offset, speed, accel, CONTROL_PERIOD_S)
                self._start(trajectory, asynchronous)
                return True
            if cmd == 11:  # servoj: reach the target in `time` (one command period), then hold it
                q, ticks = self._vector(0), max(1, round(self._in_double(8) / CONTROL_PERIOD_S))
                self._stop_async()
                path = s.q + (np.arange(1, ticks + 1) / ticks)[:, None] * (q - s.q)
                self.motion = Motion(path, blocking=False, servo=True)
                return True
            if cmd in (33, 34, 15, 16):  # stopl, stopj, speed_stop, servo_stop
                self._stop_async()
                self._stop_motion(self._in_double(0) if cmd in (33, 34) else 10.0)
                if self.motion is not None and cmd in (33, 34) and asynchronous:
                    self.motion.blocking = False  # the script's stop thread
                    self._async_progress(0)
                elif self.motion is not None:
                    return True
                self._out_int(0, DONE)
                return True
            if cmd == 255:
                s.events.append(f"{s.time_s:.3f} stop script")
                return False
            if cmd == 29:
                s.tcp_offset = self._vector(0)
            elif cmd == 31:
                s.events.append(f"{s.time_s:.3f} protective stop requested by the program")
                s.safety_bits = SAFETY_PROTECTIVE
                return False
            elif cmd == 35:
                frequency = self._in_double(0)
                self.watchdog_period_s = 1.0 / frequency if frequency > 0 else 0.0
                self.last_kick_s = s.time_s
            elif cmd == 40:
                self._out_vector(s.tcp_offset)
            elif cmd == 43:
                self._out_vector(tcp_pose(s.q, s.tcp_offset))
            elif cmd == 44:
                self._out_vector(tcp_pose(self._vector(0), np.array([self._in_double(6 + i) for i in range(6)])))
            elif cmd == 46:
                self._out_vector(solve_ik(self._pose_matrix(self._vector(0)), s.q))
            elif cmd == 38:
                self._out_vector(np.zeros(6))  # no dynamics here: zero joint torques
            elif cmd == 47:
                self._out_int(1, int(self.motion is None and np.abs(s.qd).max() < 1e-6))
            elif cmd not in (17, 99):  # set_payload and the watchdog kick change nothing here
                s.events.append(f"{s.time_s:.3f} command {cmd} is not emulated (answered done)")
        except ValueError as exc:  # the controller's own script error: no IK for a target
            s.events.append(f"{s.time_s:.3f} script error: {exc}")
            return False
        self._out_int(0, DONE)
        return True

    def _pose_matrix(self, pose: np.ndarray) -> np.ndarray:
        return pose_to_matrix(pose) @ np.linalg.inv(pose_to_matrix(self.s.tcp_offset))

    def _stop_async(self) -> None:
        if self.motion is not None and not self.motion.blocking:
            servo, self.motion = self.motion.servo, None
            if not servo:
                self._async_finished()


class URController:
    """Joint state, the running program and the safety state machine; `tick()` is one control period."""

    def __init__(self, q0: np.ndarray, drive: Callable[[np.ndarray], np.ndarray] | None = None) -> None:
        self.state = URState(q=np.asarray(q0, float).copy())
        self.program: ControlProgram | None = None
        # drive(q_target) -> q_actual: the twin's servos in shadow mode; kinematic (actual = target) otherwise.
        self.drive = drive
        self.actual_q = self.state.q.copy()

    # --- programs ----------------------------------------------------------------------------------------------

    def run_script(self, text: str) -> None:
        s = self.state
        with s.lock:
            name = re.search(r"^def\s+(\w+)\(", text, re.M)
            s.program = name.group(1) if name else "<unnamed>"
            if "read_input_integer_reg" in text or "rtde_control" in s.program:
                offset = re.search(r"reg_offset_int\s*=\s*(\d+)", text)
                if s.safety_bits != SAFETY_NORMAL:
                    s.events.append(f"{s.time_s:.3f} program {s.program} refused: robot not in normal mode")
                    return
                self.program = ControlProgram(s, int(offset.group(1)) if offset else 0, lambda: self.actual_q)
                s.runtime_state = RUNTIME_PLAYING
                s.events.append(f"{s.time_s:.3f} program {s.program} started")
            else:
                s.events.append(f"{s.time_s:.3f} program {s.program} not emulated (ignored)")

    def stop_program(self, why: str) -> None:
        s = self.state
        with s.lock:
            if self.program is not None:
                self.program._stop_motion(10.0)
                self._coast_motion = self.program.motion
            self.program = None
            s.runtime_state = RUNTIME_STOPPED
            s.events.append(f"{s.time_s:.3f} program stopped: {why}")

    def protective_stop(self) -> None:
        self._safety_stop(SAFETY_PROTECTIVE, RUNTIME_PAUSED, "protective stop")

    def emergency_stop(self) -> None:
        self._safety_stop(SAFETY_ESTOP_BITS, RUNTIME_STOPPED, "emergency stop")

    def _safety_stop(self, bits: int, runtime_state: int, what: str) -> None:
        """A safety stop halts the arm at once and ends the program."""
        s = self.state
        with s.lock:
            s.safety_bits, s.runtime_state = bits, runtime_state
            self.program, self._coast_motion = None, None
            s.qd = np.zeros(6)
            s.events.append(f"{s.time_s:.3f} {what}")

    def unlock_protective_stop(self) -> bool:
        s = self.state
        with s.lock:
            if s.safety_bits != SAFETY_PROTECTIVE:
                return False
            s.safety_bits = SAFETY_NORMAL
            s.runtime_state = RUNTIME_STOPPED
            return True

    # --- one control period ------------------------------------------------------------------------------------

    _coast_motion: Motion | None = None

    def tick(self) -> None:
        s = self.state
        with s.lock:
            if s.frozen:
                return
            s.time_s += CONTROL_PERIOD_S
            if self.program is not None and not self.program.step():
                ended, self.program = self.program, None
                self._coast_motion = ended.motion
                s.runtime_state = RUNTIME_STOPPED if s.safety_bits == SAFETY_NORMAL else RUNTIME_PAUSED
            elif self._coast_motion is not None:  # a stopped program's arm decelerates to rest
                m = self._coast_motion
                if m.index < len(m.trajectory):  # a motion may have ended in its settle ticks, past its last target
                    s.qd = (m.trajectory[m.index] - s.q) / CONTROL_PERIOD_S
                    s.q = m.trajectory[m.index]
                    m.index += 1
                if m.index >= len(m.trajectory):
                    self._coast_motion, s.qd = None, np.zeros(6)
            if self.program is None and self._coast_motion is None:
                s.qd = np.zeros(6)
            self.actual_q = self.drive(s.q) if self.drive else s.q.copy()

    # --- RTDE values -------------------------------------------------------------------------------------------

    def value(self, name: str):
        s = self.state
        match = REGISTER.match(name)
        if match:
            direction, kind, index = match.group(1), match.group(2), int(match.group(3))
            if kind == "bit":
                return False
            table = {
                ("input", "int"): s.in_int,
                ("input", "double"): s.in_double,
                ("output", "int"): s.out_int,
                ("output", "double"): s.out_double,
            }[direction, kind]
            return table[index] if index < len(table) else 0
        if name == "timestamp":
            return s.time_s
        if name in ("actual_q", "target_q"):
            return tuple(self.actual_q if name == "actual_q" else s.q)
        if name in ("actual_qd", "target_qd"):
            return tuple(s.qd)
        if name in ("actual_TCP_pose", "target_TCP_pose"):
            return tuple(tcp_pose(self.actual_q if name == "actual_TCP_pose" else s.q, s.tcp_offset))
        if name == "robot_mode":
            return 7 if s.safety_bits & SAFETY_ESTOP_BITS == 0 else 3  # RUNNING, or POWER_OFF after an e-stop
        if name in ("safety_mode", "safety_status"):
            return {SAFETY_NORMAL: 1, SAFETY_PROTECTIVE: 3}.get(s.safety_bits, 7)
        if name == "safety_status_bits":
            return s.safety_bits
        if name == "robot_status_bits":
            return STATUS_POWER_ON | (STATUS_PROGRAM_RUNNING if self.program is not None else 0)
        if name == "runtime_state":
            return s.runtime_state
        if name in ("speed_scaling", "target_speed_fraction"):
            return 1.0
        kind = variable_type(name)
        return {
            "VECTOR6D": (0.0,) * 6,
            "VECTOR3D": (0.0,) * 3,
            "VECTOR6INT32": (0,) * 6,
            "VECTOR6UINT32": (0,) * 6,
            "DOUBLE": 0.0,
            "BOOL": False,
        }.get(kind, 0)

    def write_input(self, name: str, value) -> None:
        match = REGISTER.match(name)
        if not match or match.group(1) != "input" or match.group(2) == "bit":
            return
        index = int(match.group(3))
        table = self.state.in_int if match.group(2) == "int" else self.state.in_double
        if index < len(table):
            table[index] = value


# --- servers -----------------------------------------------------------------------------------------------------


def _recv_exact(conn: socket.socket, n: int) -> bytes:
    data = b""
    while len(data) < n:
        chunk = conn.recv(n - len(data))
        if not chunk:
            raise ConnectionError("closed")
        data += chunk
    return data


class RTDESession:
    def __init__(self, emulator: UREmulator, conn: socket.socket) -> None:
        self.emulator, self.conn = emulator, conn
        self.inputs: dict[int, tuple[list[str], list[str]]] = {}
        self.outputs: tuple[list[str], list[str]] = ([], [])
        self.period_s = CONTROL_PERIOD_S
        self.started = threading.Event()
        self.closed = threading.Event()
        self.send_lock = threading.Lock()

    def send(self, kind: bytes, payload: bytes) -> None:
        with self.send_lock:
            self.conn.sendall(struct.pack(">H", len(payload) + 3) + kind + payload)

    def serve(self) -> None:
        threading.Thread(target=self._stream, daemon=True).start()
        try:
            while not self.closed.is_set():
                size, kind = struct.unpack(">Hc", _recv_exact(self.conn, 3))
                self._handle(kind, _recv_exact(self.conn, size - 3))
        except (ConnectionError, OSError, struct.error):
            pass
        finally:
            self.close()

    def close(self) -> None:
        self.closed.set()
        self.started.clear()
        with contextlib.suppress(OSError):
            self.conn.close()

    def _handle(self, kind: bytes, payload: bytes) -> None:
        ctrl = self.emulator.controller
        if kind == V:
            self.send(V, b"\x01" if struct.unpack(">H", payload[:2])[0] in (1, 2) else b"\x00")
        elif kind == VERSION:
            self.send(VERSION, struct.pack(">4I", *CONTROLLER_VERSION))
        elif kind == SETUP_OUT:
            self.period_s = 1.0 / max(struct.unpack(">d", payload[:8])[0], 1.0)
            names = [n for n in payload[8:].decode().split(",") if n]
            types = [variable_type(n) for n in names]
            self.outputs = (names, types)
            self.send(SETUP_OUT, bytes([1]) + ",".join(types).encode())
        elif kind == SETUP_IN:
            names = [n for n in payload.decode().split(",") if n]
            types = [variable_type(n) for n in names]
            recipe = len(self.inputs) + 1
            if "NOT_FOUND" not in types:
                self.inputs[recipe] = (names, types)
            self.send(SETUP_IN, bytes([recipe if "NOT_FOUND" not in types else 0]) + ",".join(types).encode())
        elif kind == START:
            self.started.set()
            self.send(START, b"\x01")
        elif kind == PAUSE:
            self.started.clear()
            self.send(PAUSE, b"\x01")
        elif kind == DATA and payload and payload[0] in self.inputs:
            names, types = self.inputs[payload[0]]
            offset = 1
            with ctrl.state.lock:
                if ctrl.state.frozen:
                    return
                for name, kind_name in zip(names, types, strict=True):
                    fmt = PACK[kind_name]
                    (value,) = struct.unpack_from(fmt, payload, offset)
                    offset += struct.calcsize(fmt)
                    ctrl.write_input(name, value)
                program = ctrl.program
                if program is not None and f"input_int_register_{program.offset}" in names:
                    program.kicked()

    def _stream(self) -> None:
        ctrl = self.emulator.controller
        next_send = time.monotonic()
        while not self.closed.is_set():
            if not self.started.wait(0.1):
                next_send = time.monotonic()
                continue
            names, types = self.outputs
            with ctrl.state.lock:
                values = [ctrl.value(n) for n in names]
            body = bytearray(b"\x01")
            for value, kind_name in zip(values, types, strict=True):
                if kind_name == "NOT_FOUND":
                    continue
                packed = value if isinstance(value, tuple) else (value,)
                body += struct.pack(PACK[kind_name], *packed)
            try:
                self.send(DATA, bytes(body))
            except OSError:
                self.close()
                return
            next_send += self.period_s
            time.sleep(max(0.0, next_send - time.monotonic()))


class UREmulator:
    """The servers around one `URController`; `run_realtime()` ticks it against the wall clock."""

    def __init__(self, host: str = "127.0.0.1", q0=None, drive=None, ports: dict[str, int] | None = None) -> None:
        self.host = host
        self.controller = URController(np.asarray(q0 if q0 is not None else HOME_Q), drive)
        self.speed = 1.0  # the controller clock against real time (`emulate speed`)
        self.ports = {"rtde": RTDE_PORT, "dashboard": DASHBOARD_PORT} | {f"script{p}": p for p in SCRIPT_PORTS}
        self.ports |= ports or {}
        self.sessions: list[RTDESession] = []
        self.scripts: list[str] = []
        self.extra_dashboard: Callable[[str], str | None] | None = None  # more emulator-only commands
        self._stop = threading.Event()
        self._servers = []
        for name, port in self.ports.items():
            server = socket.create_server((host, port), reuse_port=False)
            server.settimeout(0.1)
            self._servers.append(server)
            handler = {"rtde": self._rtde_client, "dashboard": self._dashboard_client}.get(name, self._script_client)
            threading.Thread(target=self._accept, args=(server, handler), daemon=True).start()

    def close(self) -> None:
        self._stop.set()
        for server in self._servers:
            server.close()
        for session in list(self.sessions):
            session.close()

    def _accept(self, server: socket.socket, handler) -> None:
        while not self._stop.is_set():
            try:
                conn, _ = server.accept()
            except (TimeoutError, OSError):
                continue
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            threading.Thread(target=handler, args=(conn,), daemon=True).start()

    def _rtde_client(self, conn: socket.socket) -> None:
        session = RTDESession(self, conn)
        self.sessions.append(session)
        session.serve()
        self.sessions.remove(session)

    def _script_client(self, conn: socket.socket) -> None:
        buffer = ""
        with conn:
            while not self._stop.is_set():
                try:
                    chunk = conn.recv(65536)
                except OSError:
                    return
                if not chunk:
                    return
                buffer += chunk.decode(errors="replace")
                # A program is complete at the top-level `end` of its `def`, or at the `run program` line.
                match = re.search(r"^def\s+\w+\(.*?^end\b[^\n]*\n(run program\n)?", buffer, re.M | re.S)
                if match:
                    text, buffer = match.group(0), buffer[match.end() :]
                    self.scripts.append(text)
                    self.controller.run_script(text)

    def _dashboard_client(self, conn: socket.socket) -> None:
        with conn:
            try:
                conn.sendall(b"Connected: Universal Robots Dashboard Server\n")
                buffer = b""
                while not self._stop.is_set():
                    chunk = conn.recv(4096)
                    if not chunk:
                        return
                    buffer += chunk
                    while b"\n" in buffer:
                        line, buffer = buffer.split(b"\n", 1)
                        reply = self.dashboard(line.decode(errors="replace").strip())
                        conn.sendall(reply.encode() + b"\n")
                        if reply == "Disconnected":
                            return
            except OSError:
                return

    def dashboard(self, command: str) -> str:
        ctrl, s = self.controller, self.controller.state
        lower = command.lower()
        with s.lock:
            running = ctrl.program is not None
            if lower == "running":
                return f"Program running: {str(running).lower()}"
            if lower == "robotmode":
                return "Robotmode: " + ("RUNNING" if s.safety_bits & SAFETY_ESTOP_BITS == 0 else "POWER_OFF")
            if lower in ("safetystatus", "safetymode"):
                label = {SAFETY_NORMAL: "NORMAL", SAFETY_PROTECTIVE: "PROTECTIVE_STOP"}.get(
                    s.safety_bits, "ROBOT_EMERGENCY_STOP"
                )
                return ("Safetystatus: " if lower == "safetystatus" else "Safetymode: ") + label
            if lower == "programstate":
                return ("PLAYING " if running else "STOPPED ") + s.program
            if lower == "polyscopeversion":
                return POLYSCOPE
            if lower == "is in remote control":
                return "true"
            if lower == "get robot model":
                return "UR10"
            if lower == "get serial number":
                return "20205500000"
        if lower == "stop":
            ctrl.stop_program("dashboard stop")
            return "Stopped"
        if lower == "play":
            return "Failed to execute: play" if not self.scripts else "Starting program"
        if lower == "pause":
            return "Pausing program"
        if lower == "unlock protective stop":
            return "Protective stop releasing" if ctrl.unlock_protective_stop() else "Cannot unlock protective stop"
        if lower.startswith("popup") or lower in ("close popup", "close safety popup"):
            return "showing popup" if lower.startswith("popup") else "closing popup"
        if lower in ("power on", "power off", "brake release"):
            return {"power on": "Powering on", "power off": "Powering off", "brake release": "Brake releasing"}[lower]
        if lower == "quit":
            return "Disconnected"
        if self.extra_dashboard is not None and (reply := self.extra_dashboard(lower)) is not None:
            return reply
        if lower.startswith("emulate "):
            return self._emulate(lower.removeprefix("emulate ").strip())
        return f"could not understand: '{command}'"

    def _emulate(self, fault: str) -> str:
        ctrl = self.controller
        if fault == "protective_stop":
            ctrl.protective_stop()
        elif fault == "emergency_stop":
            ctrl.emergency_stop()
        elif fault in ("freeze", "thaw"):
            with ctrl.state.lock:
                ctrl.state.frozen = fault == "freeze"
        elif fault == "drop":
            for session in list(self.sessions):
                session.close()
        elif fault.startswith("speed "):
            try:
                speed = float(fault.removeprefix("speed "))
            except ValueError:
                return f"bad speed: {fault}"
            if not 0.01 <= speed <= 1.0:
                return f"bad speed: {fault} (0.01 to 1)"
            self.speed = speed
        elif fault == "events":
            with ctrl.state.lock:
                return json.dumps(ctrl.state.events)
        elif fault == "state":
            with ctrl.state.lock:
                return json.dumps(
                    {
                        "q": ctrl.actual_q.tolist(),
                        "time_s": ctrl.state.time_s,
                        "tcp_pose": tcp_pose(ctrl.actual_q, ctrl.state.tcp_offset).tolist(),
                    }
                )
        else:
            return f"unknown fault: {fault}"
        return "ok"

    def run_realtime(self, stop: threading.Event | None = None) -> None:
        stop = stop or self._stop
        next_tick = time.monotonic()
        while not stop.is_set():
            self.controller.tick()
            next_tick += CONTROL_PERIOD_S / self.speed
            lag = next_tick - time.monotonic()
            if lag > 0:
                time.sleep(lag)
            elif lag < -0.05:  # far behind (a long IK plan): do not replay the backlog
                next_tick = time.monotonic()


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m v2f.hw.emulators.ur", description=__doc__.split("\n")[0])
    parser.add_argument("--host", default="127.0.0.1", help="address to serve on (any 127.x.y.z works locally)")
    parser.add_argument("--q0", type=float, nargs=6, help="initial joint angles (rad); default the controller's home")
    args = parser.parse_args(argv)
    try:
        emulator = UREmulator(args.host, q0=args.q0)
    except OSError as exc:
        print(f"error: cannot serve on {args.host}: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    print(json.dumps({"ready": True, "host": args.host, "ports": emulator.ports}), flush=True)
    try:
        emulator.run_realtime()
    except KeyboardInterrupt:
        pass
    finally:
        emulator.close()


if __name__ == "__main__":
    main()
