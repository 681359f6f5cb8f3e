"""Drivers against the project's own protocol emulators: the Robotiq URCap socket and the serial load cell."""

from __future__ import annotations

import time

import pytest

from v2f.hw.emulators.loadcell import LoadCellEmulator
from v2f.hw.emulators.robotiq_socket import EmulatedGripper, RobotiqSocketEmulator
from v2f.hw.loadcell import LoadCellFault, SerialLoadCell, checksum, parse_line
from v2f.hw.robotiq_socket import GripperFault, SocketGripper
from v2f.hw.safety import SafetyLimits, SafetyStop, safe_robot
from v2f.robot.gripper_2f85 import pos_of_width
from v2f.robot.interfaces import ForceReading, Robot


def _wait(predicate, timeout=2.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.01)
    return False


@pytest.mark.slow  # an emulator on its own thread
def test_socket_gripper_activates_moves_and_reports_contact():
    with RobotiqSocketEmulator(EmulatedGripper(object_width_m=0.03)) as emulator:
        gripper = SocketGripper("127.0.0.1", emulator.port)
        gripper.connect()
        gripper.activate()
        gripper.move(100, 255, 0)
        assert _wait(lambda: gripper.observe().object_status == 3)
        assert abs(gripper.observe().position - 100) <= 1
        gripper.move(255, 255, 0)  # closes onto the 30 mm object
        assert _wait(lambda: gripper.observe().object_status == 2)
        assert abs(gripper.observe().position - pos_of_width(0.03)) <= 1
        gripper.disconnect()


@pytest.mark.slow  # an emulator on its own thread
def test_socket_gripper_reports_faults_and_bad_answers():
    emulated = EmulatedGripper()
    with RobotiqSocketEmulator(emulated) as emulator:
        gripper = SocketGripper("127.0.0.1", emulator.port)
        gripper.connect()
        emulated.registers["FLT"] = 7  # e.g. a communication fault on the gripper side
        with pytest.raises(GripperFault, match="fault 0x07"):
            gripper.activate()
        with pytest.raises(GripperFault, match="answered"):
            gripper.set(bogus=1)
        gripper.disconnect()
    with pytest.raises(GripperFault, match="cannot connect"):
        SocketGripper("127.0.0.1", emulator.port, timeout_s=0.2).connect()


def test_line_protocol_checksums():
    body = "LC,41,523,0"
    line = f"${body}*{checksum(body)}"
    assert parse_line(line).force_n == pytest.approx(0.523) and parse_line(line).seq == 41
    assert parse_line(f"${body}*00" if checksum(body) != "00" else f"${body}*01") is None
    assert parse_line("garbage") is None and parse_line(f"$LC,RESET*{checksum('LC,RESET')}").kind == "reset"


@pytest.mark.slow  # an emulator on its own thread
def test_serial_load_cell_reads_tares_and_drops_bad_lines():
    with LoadCellEmulator(rate_hz=200) as emulator:
        emulator.force_n = 0.42
        emulator.corrupt_every = 5
        cell = SerialLoadCell(emulator.url)
        cell.connect()
        assert _wait(lambda: cell._latest is not None)
        time.sleep(0.3)
        assert cell.observe().force_n == pytest.approx(0.42, abs=1e-3)
        assert cell.bad_lines >= 5  # every fifth line was corrupt, and none of them was believed
        cell.tare()  # on the device: it answers, and reports from the new zero
        assert emulator.offset_n == pytest.approx(0.42)
        assert cell.observe().force_n == pytest.approx(0.0, abs=1e-3)
        cell.disconnect()


@pytest.mark.slow  # an emulator on its own thread
def test_serial_load_cell_sets_the_rate_and_needs_a_tare_answer():
    with LoadCellEmulator(rate_hz=200) as emulator:
        cell = SerialLoadCell(emulator.url, rate_hz=50)
        cell.connect()
        assert _wait(lambda: emulator.rate_hz == 50)
        assert _wait(lambda: cell._latest is not None)
        emulator.silent = True
        with pytest.raises(LoadCellFault, match=r"stale data|tare not acknowledged"):
            time.sleep(0.15)
            cell.tare()
        cell.disconnect()


@pytest.mark.slow  # an emulator on its own thread
def test_serial_load_cell_detects_resets_and_stale_data():
    with LoadCellEmulator(rate_hz=200) as emulator:
        cell = SerialLoadCell(emulator.url, stale_s=0.1)
        cell.connect()
        assert _wait(lambda: cell._latest is not None)
        emulator.reset()
        assert _wait(lambda: cell.resets >= 1)
        emulator.silent = True
        time.sleep(0.3)
        with pytest.raises(LoadCellFault, match=r"stale|no data"):
            cell.observe()
        cell.disconnect()
    with pytest.raises(LoadCellFault, match="cannot open"):
        SerialLoadCell("/dev/does-not-exist").connect()


def test_the_safety_layer_names_a_reset_that_left_no_reading():
    """Right after a $LC,RESET line the driver has counted the reset and holds no reading: the trip names the reset."""

    class JustReset:
        resets = 0

        def tare(self) -> None:
            pass

        def observe(self) -> ForceReading:
            if self.resets:
                raise LoadCellFault("load cell /dev/pts/9: no data")
            return ForceReading(0.0, 0.0)

    class Stub:
        def stop(self) -> bool:
            return True

        def move(self, position: int, speed: int, force: int) -> None:
            pass

    cell = JustReset()
    robot, monitor = safe_robot(Robot(Stub(), Stub(), cell, None, None), SafetyLimits())
    robot.load_cell.tare()
    cell.resets = 1
    with pytest.raises(SafetyStop, match="the amplifier reset since the tare"):
        robot.load_cell.observe()
    assert monitor.records[0].actions == ["arm stop sent", "gripper open sent"]


# --- Modbus RTU, driven by pymodbus ----------------------------------------------------------------------------


@pytest.mark.slow  # an emulator on its own thread
def test_modbus_gripper_activates_moves_and_reports_contact():
    from v2f.hw.emulators.robotiq_modbus import RobotiqModbusEmulator
    from v2f.hw.robotiq_modbus import ModbusGripper

    with RobotiqModbusEmulator(EmulatedGripper(object_width_m=0.03)) as emulator:
        gripper = ModbusGripper(emulator.url)
        gripper.connect()
        gripper.activate()
        gripper.move(100, 255, 0)
        assert _wait(lambda: gripper.observe().object_status == 3)
        assert abs(gripper.observe().position - 100) <= 1
        gripper.move(255, 255, 0)
        assert _wait(lambda: gripper.observe().object_status == 2)
        assert abs(gripper.observe().position - pos_of_width(0.03)) <= 1
        # The request reached the gripper's registers bit for bit: speed, force, GTO.
        assert emulator.gripper.registers["SPE"] == 255 and emulator.gripper.registers["GTO"] == 1
        gripper.disconnect()


@pytest.mark.slow  # an emulator on its own thread
def test_modbus_gripper_fault_codes_bad_crc_and_a_silent_bus():
    from v2f.hw.emulators.robotiq_modbus import RobotiqModbusEmulator, crc16, with_crc
    from v2f.hw.robotiq_modbus import ModbusGripper, decode_status

    # CRC-16/MODBUS check value of the standard test string.
    assert crc16(b"123456789") == 0x4B37
    emulated = EmulatedGripper()
    with RobotiqModbusEmulator(emulated) as emulator:
        gripper = ModbusGripper(emulator.url, timeout_s=0.1)
        gripper.connect()
        gripper.activate()
        emulated.registers["FLT"] = 0x0E
        assert gripper.observe().fault == 0x0E
        emulated.registers["FLT"] = 0
        # A frame with a wrong CRC is dropped, never answered; a good one after it is.
        import os

        request = with_crc(bytes([9, 4, 0x07, 0xD0, 0, 3]))
        os.write(gripper.client.socket.fd, request[:-1] + bytes([request[-1] ^ 0xFF]))
        assert _wait(lambda: emulator.bad_frames == 1)
        registers = gripper.client.read_input_registers(0x07D0, count=3, device_id=9).registers
        assert decode_status(list(registers))["STA"] == 3
        emulator.silent = True
        with pytest.raises(GripperFault, match=r"no answer|refused"):
            gripper.observe()
        gripper.disconnect()
    wrong_slave = ModbusGripper("/dev/null-not-a-port")
    with pytest.raises(GripperFault, match="cannot open"):
        wrong_slave.connect()
