"""A URCap socket emulator: a TCP server speaking the Robotiq gripper's SET/GET protocol, with a gripper model
(position ramp at the SPE rate, contact detection against an optional object width, fault injection)."""

from __future__ import annotations

import socket
import threading
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass, field

from v2f.robot.gripper_2f85 import POS_CLOSED, POS_OPEN, STROKE_PER_COUNT_M, pos_of_width, speed_of_spe

WRITABLE = ("ACT", "GTO", "ATR", "ARD", "POS", "SPE", "FOR")


class RegisterGripper(ABC):
    """The URCap socket's text protocol over any gripper model with `set(key, value)` and `status()`."""

    @abstractmethod
    def set(self, key: str, value: int) -> None:
        """Write one request register (ACT GTO ATR ARD POS SPE FOR)."""

    @abstractmethod
    def status(self) -> dict[str, int]:
        """Every register by name, POS being the actual position."""

    def handle(self, line: str) -> str:
        words = line.split()
        if not words:
            return "?"
        if words[0] == "GET" and len(words) == 2:
            value = self.status().get(words[1])
            return "?" if value is None else f"{words[1]} {value}\n"
        if words[0] == "SET" and len(words) >= 3 and len(words) % 2 == 1:
            pairs = list(zip(words[1::2], words[2::2], strict=True))
            if not all(k in WRITABLE and v.isdigit() for k, v in pairs):
                return "?"
            for key, value in pairs:
                self.set(key, int(value))
            return "ack"
        return "?"


@dataclass
class EmulatedGripper(RegisterGripper):
    object_width_m: float | None = None  # an object between the pads stops the fingers here
    activation_s: float = 0.05
    registers: dict[str, int] = field(
        default_factory=lambda: {
            "ACT": 0,
            "GTO": 0,
            "ATR": 0,
            "ARD": 0,
            "POS": 0,
            "SPE": 255,
            "FOR": 0,
            "STA": 0,
            "PRE": 0,
            "OBJ": 0,
            "FLT": 0,
        }
    )
    position: float = POS_OPEN
    _last: float = field(default_factory=time.monotonic)
    _activated_at: float | None = None

    def update(self) -> None:
        now = time.monotonic()
        dt, self._last = now - self._last, now
        r = self.registers
        if r["ACT"] and r["STA"] == 1 and self._activated_at and now - self._activated_at > self.activation_s:
            r["STA"] = 3
        if r["STA"] != 3 or not r["GTO"] or r["FLT"]:
            return
        goal = min(max(float(r["PRE"]), POS_OPEN), POS_CLOSED)
        # An object between the pads stops a closing move where they touch it.
        blocked = self.object_width_m is not None and goal > pos_of_width(self.object_width_m)
        reachable = pos_of_width(self.object_width_m) if blocked else goal
        step = speed_of_spe(r["SPE"]) / STROKE_PER_COUNT_M * dt
        self.position += max(min(reachable - self.position, step), -step)
        r["OBJ"] = 0 if abs(self.position - reachable) > 1e-6 else (2 if blocked else 3)

    def set(self, key: str, value: int) -> None:
        """Write one request register, as the gripper's firmware takes it."""
        r = self.registers
        value = min(value, 255)
        if key == "ACT" and value != r["ACT"]:
            r["STA"], self._activated_at = (1, time.monotonic()) if value else (0, None)
        r[key] = value
        if key == "POS":
            r["PRE"] = value

    def status(self) -> dict[str, int]:
        self.update()
        return self.registers | {"POS": round(self.position)}


class RobotiqSocketEmulator:
    """Serve an `EmulatedGripper` on localhost; use as a context manager, `port` is chosen free."""

    def __init__(self, gripper: RegisterGripper | None = None, port: int = 0, host: str = "127.0.0.1") -> None:
        self.gripper = gripper or EmulatedGripper()
        self.server = socket.create_server((host, port))
        self.port = self.server.getsockname()[1]
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, daemon=True)

    def __enter__(self) -> RobotiqSocketEmulator:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self.server.close()
        self._thread.join(timeout=2)

    def _serve(self) -> None:
        self.server.settimeout(0.1)
        while not self._stop.is_set():
            try:
                conn, _ = self.server.accept()
            except OSError:
                continue
            threading.Thread(target=self._client, args=(conn,), daemon=True).start()

    def _client(self, conn: socket.socket) -> None:
        with conn:
            buffer = b""
            while not self._stop.is_set():
                try:
                    chunk = conn.recv(1024)
                except OSError:
                    return
                if not chunk:
                    return
                buffer += chunk
                while b"\n" in buffer:
                    line, buffer = buffer.split(b"\n", 1)
                    conn.sendall(self.gripper.handle(line.decode(errors="replace").strip()).encode())
