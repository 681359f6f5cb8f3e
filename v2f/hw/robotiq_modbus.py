"""Robotiq 2F-85 over Modbus RTU (115200 8N1, slave 9) with pymodbus: the `Gripper` protocol.

Robot output (FC16 from register 0x03E8): byte 0 action request (rACT bit 0, rGTO bit 3, rATR bit 4, rARD bit 5),
bytes 1-2 reserved, byte 3 rPR (position request), byte 4 rSP (speed), byte 5 rFR (force).
Gripper input (FC04 from register 0x07D0): byte 0 status (gACT bit 0, gGTO bit 3, gSTA bits 4-5, gOBJ bits 6-7),
byte 1 reserved, byte 2 gFLT (fault, low nibble), byte 3 gPR (echo of the request), byte 4 gPO (position),
byte 5 gCU (current). Registers are big-endian pairs of these bytes.
"""

from __future__ import annotations

import time

from v2f.hw.robotiq_socket import GripperFault, fault_name
from v2f.robot.gripper_2f85 import width_of_pos
from v2f.robot.interfaces import GripperState

COMMAND_REGISTER, STATUS_REGISTER, SLAVE_ID = 0x03E8, 0x07D0, 9


def command_registers(act: int, gto: int, pos: int, speed: int, force: int, atr: int = 0) -> list[int]:
    action = (act & 1) | (gto & 1) << 3 | (atr & 1) << 4
    return [action << 8, pos & 0xFF, (speed & 0xFF) << 8 | (force & 0xFF)]


def decode_status(registers: list[int]) -> dict[str, int]:
    status, fault, echo, position, current = (
        registers[0] >> 8,
        registers[1] >> 8,
        registers[1] & 0xFF,
        registers[2] >> 8,
        registers[2] & 0xFF,
    )
    return {
        "ACT": status & 1,
        "GTO": status >> 3 & 1,
        "STA": status >> 4 & 3,
        "OBJ": status >> 6 & 3,
        "FLT": fault & 0x0F,
        "PRE": echo,
        "POS": position,
        "CU": current,
    }


class ModbusGripper:
    def __init__(self, port: str, slave: int = SLAVE_ID, baudrate: int = 115200, timeout_s: float = 0.2) -> None:
        self.port, self.slave, self.baudrate, self.timeout_s = port, slave, baudrate, timeout_s
        self.client = None

    def connect(self) -> None:
        from pymodbus.client import ModbusSerialClient

        self.disconnect()
        self.client = ModbusSerialClient(
            self.port, baudrate=self.baudrate, bytesize=8, parity="N", stopbits=1, timeout=self.timeout_s, retries=1
        )
        if not self.client.connect():
            self.client = None
            raise GripperFault(f"gripper on {self.port}: cannot open the serial port")

    def disconnect(self) -> None:
        if self.client is not None:
            self.client.close()
            self.client = None

    def _write(self, registers: list[int]) -> None:
        from pymodbus.exceptions import ModbusException

        if self.client is None:
            raise GripperFault("gripper: not connected")
        try:
            reply = self.client.write_registers(COMMAND_REGISTER, registers, device_id=self.slave)
        except ModbusException as exc:
            raise GripperFault(f"gripper on {self.port}: no answer from slave {self.slave} ({exc})") from None
        if reply.isError():
            raise GripperFault(f"gripper on {self.port}: write refused ({reply})")

    def status(self) -> dict[str, int]:
        from pymodbus.exceptions import ModbusException

        if self.client is None:
            raise GripperFault("gripper: not connected")
        try:
            reply = self.client.read_input_registers(STATUS_REGISTER, count=3, device_id=self.slave)
        except ModbusException as exc:
            raise GripperFault(f"gripper on {self.port}: no answer from slave {self.slave} ({exc})") from None
        if reply.isError():
            raise GripperFault(f"gripper on {self.port}: status read refused ({reply})")
        return decode_status(list(reply.registers))

    def activate(self, timeout_s: float = 5.0) -> None:
        self._write(command_registers(0, 0, 0, 0, 0))
        self._write(command_registers(1, 0, 0, 0, 0))
        deadline = time.monotonic() + timeout_s
        while (status := self.status())["STA"] != 3:
            if time.monotonic() > deadline:
                raise GripperFault("gripper: activation did not complete (gSTA never reached 3)")
            time.sleep(0.01)
        if status["FLT"]:
            raise GripperFault(f"gripper: fault {fault_name(status['FLT'])}")

    def move(self, position: int, speed: int, force: int, timeout_s: float = 1.0) -> None:
        self._write(command_registers(1, 1, position, speed, force))
        deadline = time.monotonic() + timeout_s
        while self.status()["PRE"] != int(position):  # OBJ is stale until the echo matches
            if time.monotonic() > deadline:
                raise GripperFault(f"gripper: request POS {position} not echoed by gPR")
            time.sleep(0.005)

    def observe(self) -> GripperState:
        s = self.status()
        return GripperState(s["POS"], width_of_pos(s["POS"]), s["OBJ"], s["FLT"], time.monotonic())
