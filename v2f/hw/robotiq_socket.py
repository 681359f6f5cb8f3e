"""Robotiq 2F-85 through the URCap socket (TCP 63352 on the UR controller): the `Gripper` protocol.

Commands are ASCII lines: `SET POS 255 SPE 255 FOR 50 GTO 1` answers `ack` (3 bytes, no newline); `GET POS`
answers `POS 123`. Activation: `SET ACT 0`, `SET ATR 0`, then `SET ACT 1` and wait for STA = 3. Right after a new
request OBJ may still hold the old value, so `move` waits for PRE (the echo of the request) to match.
"""

from __future__ import annotations

import socket
import time

from v2f.robot.faults import DeviceFault
from v2f.robot.gripper_2f85 import width_of_pos
from v2f.robot.interfaces import GripperState


class GripperFault(DeviceFault):
    """The gripper reported a fault, did not answer, or answered nonsense."""


FAULTS = {
    0x05: "action delayed (activate first)",
    0x07: "activation bit not set",
    0x08: "over temperature",
    0x09: "no communication for 1 s",
    0x0A: "under voltage",
    0x0B: "automatic release in progress",
    0x0C: "internal fault",
    0x0D: "activation fault",
    0x0E: "over current",
    0x0F: "automatic release done",
}


def fault_name(code: int) -> str:
    return f"0x{code:02X} ({FAULTS.get(code, 'unknown')})"


class SocketGripper:
    def __init__(self, host: str, port: int = 63352, timeout_s: float = 1.0) -> None:
        self.address, self.timeout_s = (host, port), timeout_s
        self.sock: socket.socket | None = None

    # --- transport ---------------------------------------------------------------------------------------------

    def connect(self) -> None:
        self.disconnect()
        try:
            self.sock = socket.create_connection(self.address, timeout=self.timeout_s)
        except OSError as exc:
            raise GripperFault(f"gripper at {self.address[0]}:{self.address[1]}: cannot connect ({exc})") from None

    def disconnect(self) -> None:
        if self.sock is not None:
            self.sock.close()
            self.sock = None

    def _exchange(self, line: str) -> str:
        if self.sock is None:
            raise GripperFault("gripper: not connected")
        try:
            self.sock.sendall((line + "\n").encode())
            reply = self.sock.recv(1024).decode(errors="replace").strip()
        except OSError as exc:
            raise GripperFault(f"gripper: connection lost ({exc})") from None
        if not reply:
            raise GripperFault("gripper: connection closed")
        return reply

    def set(self, **registers: int) -> None:
        command = "SET " + " ".join(f"{k.upper()} {int(v)}" for k, v in registers.items())
        reply = self._exchange(command)
        if reply != "ack":
            raise GripperFault(f"gripper: {command!r} answered {reply!r}")

    def get(self, register: str) -> int:
        reply = self._exchange(f"GET {register.upper()}")
        name, _, value = reply.partition(" ")
        if name != register.upper() or not value.strip().lstrip("-").isdigit():
            raise GripperFault(f"gripper: GET {register.upper()} answered {reply!r}")
        return int(value)

    # --- the Gripper protocol ----------------------------------------------------------------------------------

    def activate(self, timeout_s: float = 5.0) -> None:
        self.set(act=0)
        self.set(atr=0)
        self.set(act=1)
        deadline = time.monotonic() + timeout_s
        while self.get("STA") != 3:
            if time.monotonic() > deadline:
                raise GripperFault("gripper: activation did not complete (STA never reached 3)")
            time.sleep(0.01)
        self._check_fault()

    def _check_fault(self) -> None:
        fault = self.get("FLT")
        if fault != 0:
            raise GripperFault(f"gripper: fault {fault_name(fault)}")

    def move(self, position: int, speed: int, force: int, timeout_s: float = 1.0) -> None:
        self.set(pos=position, spe=speed, **{"for": force}, gto=1)
        deadline = time.monotonic() + timeout_s
        while self.get("PRE") != int(position):
            if time.monotonic() > deadline:
                raise GripperFault(f"gripper: request POS {position} not echoed by PRE")
            time.sleep(0.005)

    def observe(self) -> GripperState:
        position, obj, fault = self.get("POS"), self.get("OBJ"), self.get("FLT")
        return GripperState(position, width_of_pos(position), obj, fault, time.monotonic())
