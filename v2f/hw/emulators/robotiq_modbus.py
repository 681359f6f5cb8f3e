"""A Robotiq 2F-85 Modbus RTU slave on a pseudo-terminal: FC16 to the command registers (0x03E8), FC04 and FC03
from the status registers (0x07D0), CRC-16/MODBUS framing; frames for another slave or with a bad CRC are ignored,
as on a shared RS-485 bus. The gripper model is any `RegisterGripper` (kinematic or the twin's firmware)."""

from __future__ import annotations

import os
import struct

from v2f.hw.emulators.pty import PtyDevice
from v2f.hw.emulators.robotiq_socket import EmulatedGripper, RegisterGripper
from v2f.hw.robotiq_modbus import COMMAND_REGISTER, SLAVE_ID, STATUS_REGISTER


def crc16(data: bytes) -> int:
    crc = 0xFFFF
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = (crc >> 1) ^ 0xA001 if crc & 1 else crc >> 1
    return crc


def with_crc(frame: bytes) -> bytes:
    return frame + struct.pack("<H", crc16(frame))


def status_registers(status: dict[str, int], current: int = 0) -> list[int]:
    byte0 = status["ACT"] | status["GTO"] << 3 | (status["STA"] & 3) << 4 | (status["OBJ"] & 3) << 6
    return [byte0 << 8, (status["FLT"] & 0x0F) << 8 | status["PRE"], (status["POS"] & 0xFF) << 8 | current]


class RobotiqModbusEmulator(PtyDevice):
    def __init__(self, gripper: RegisterGripper | None = None, slave: int = SLAVE_ID) -> None:
        super().__init__()
        self.gripper, self.slave = gripper or EmulatedGripper(), slave
        self.bad_frames = 0
        self.silent = False  # a dead bus: nothing answers

    def _run(self) -> None:
        import select

        buffer = b""
        while not self._stop.is_set():
            ready, _, _ = select.select([self._master], [], [], 0.05)
            if not ready:
                buffer = b""  # an inter-frame silence ends any partial frame
                continue
            buffer += os.read(self._master, 512)
            while (length := self._frame_length(buffer)) and len(buffer) >= length:
                frame, buffer = buffer[:length], buffer[length:]
                reply = self._answer(frame)
                if reply and not self.silent:
                    os.write(self._master, reply)

    @staticmethod
    def _frame_length(buffer: bytes) -> int:
        if len(buffer) < 2:
            return 0
        if buffer[1] == 0x10:  # address, function, start, count, byte count, data, CRC
            return 9 + buffer[6] if len(buffer) >= 7 else 0
        return 8  # FC03 / FC04 and anything else of fixed size

    def _answer(self, frame: bytes) -> bytes | None:
        if crc16(frame[:-2]) != struct.unpack("<H", frame[-2:])[0]:
            self.bad_frames += 1
            return None
        address, function = frame[0], frame[1]
        if address != self.slave:
            return None
        start, count = struct.unpack(">HH", frame[2:6])
        if function == 0x10 and start == COMMAND_REGISTER and 1 <= count <= 3:
            values = list(struct.unpack(f">{count}H", frame[7 : 7 + 2 * count])) + [0] * (3 - count)
            action, pos, speed, force = values[0] >> 8, values[1] & 0xFF, values[2] >> 8, values[2] & 0xFF
            g = self.gripper
            g.set("ACT", action & 1)
            g.set("ATR", action >> 4 & 1)
            g.set("SPE", speed)
            g.set("FOR", force)
            g.set("POS", pos)
            g.set("GTO", action >> 3 & 1)
            return with_crc(frame[:6])
        if function in (0x03, 0x04) and start == STATUS_REGISTER and 1 <= count <= 3:
            registers = status_registers(self.gripper.status())[:count]
            return with_crc(bytes([address, function, 2 * count]) + struct.pack(f">{count}H", *registers))
        return with_crc(bytes([address, function | 0x80, 0x02]))  # illegal data address
