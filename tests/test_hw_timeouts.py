"""Every device connection and first read against a peer that accepts and then stays silent, or sends garbage: a
DeviceFault naming the device, never a hang (issue #16, defect 4)."""

from __future__ import annotations

import contextlib
import socket
import subprocess
import sys
import threading
import time

import pytest
from hw_fixtures import fresh_host

from v2f.robot.faults import DeviceFault

GARBAGE = b"\x00\x05Zgarbage\xff\r\n"
HANG_S = 30.0  # only detects a hang: a fault is expected within a few seconds


@contextlib.contextmanager
def fake_peer(host: str, ports: tuple[int, ...], garbage: bool):
    """Listen on `ports` of `host`; accept every connection, then say nothing (or garbage, repeatedly)."""
    stop = threading.Event()
    servers = [socket.create_server((host, port)) for port in ports]
    held: list[socket.socket] = []

    def accept(server: socket.socket) -> None:
        server.settimeout(0.1)
        while not stop.is_set():
            try:
                conn, _ = server.accept()
            except TimeoutError:
                continue
            held.append(conn)
            if garbage:
                threading.Thread(target=spew, args=(conn,), daemon=True).start()

    def spew(conn: socket.socket) -> None:
        while not stop.is_set():
            try:
                conn.sendall(GARBAGE)
            except OSError:
                return
            time.sleep(0.01)

    threads = [threading.Thread(target=accept, args=(s,), daemon=True) for s in servers]
    for thread in threads:
        thread.start()
    try:
        yield [s.getsockname()[1] for s in servers]
    finally:
        stop.set()
        for thread in threads:
            thread.join()
        for conn in held + servers:
            conn.close()


def faults_in_a_child(imports: str, calls: str, host: str) -> subprocess.CompletedProcess:
    """Run each of `calls` (a tuple expression over `host`) in a child process, printing the DeviceFault each ends in.
    ur_rtde holds the GIL while it waits, so a hang would freeze this process: the child's timeout catches it."""
    code = (
        f"import sys\n{imports}from v2f.robot.faults import DeviceFault\nhost = sys.argv[1]\n"
        f"for call in {calls}:\n    try:\n        call()\n    except DeviceFault as exc:\n        print(exc)\n"
    )
    return subprocess.run([sys.executable, "-c", code, host], capture_output=True, text=True, timeout=HANG_S)


def fault_of(call) -> DeviceFault:
    """The DeviceFault that `call` raises; fails the test when it returns, raises anything else, or hangs."""
    outcome: list[BaseException | None] = []

    def target() -> None:
        try:
            call()
            outcome.append(None)
        except BaseException as exc:  # handed to the test thread
            outcome.append(exc)

    worker = threading.Thread(target=target, daemon=True)
    worker.start()
    worker.join(HANG_S)
    assert not worker.is_alive(), "hung"
    assert isinstance(outcome[0], DeviceFault), outcome[0]
    return outcome[0]


@pytest.mark.parametrize("garbage", [False, True], ids=["silent", "garbage"])
def test_rtde_preflight_refuses_a_host_that_is_not_a_controller(garbage):
    from v2f.hw.preflight import check_controller, dashboard_welcome, rtde_handshake

    host = fresh_host()
    with fake_peer(host, (30004, 29999), garbage):
        assert "30004" in str(fault_of(lambda: rtde_handshake(host, timeout_s=1.0)))
        assert "29999" in str(fault_of(lambda: dashboard_welcome(host, timeout_s=1.0)))
        assert "30004" in str(fault_of(lambda: check_controller(host, timeout_s=1.0)))


def test_rtde_preflight_passes_the_emulated_controller():
    from hw_fixtures import ur_emulator

    from v2f.hw.emulators.ur import CONTROLLER_VERSION
    from v2f.hw.preflight import check_controller, rtde_handshake

    with ur_emulator() as (_, host):
        assert rtde_handshake(host) == CONTROLLER_VERSION
        check_controller(host)


@pytest.mark.parametrize("garbage", [False, True], ids=["silent", "garbage"])
def test_ur_arm_and_arm_probe_end_in_a_fault(garbage):
    pytest.importorskip("rtde_receive")
    host = fresh_host()
    with fake_peer(host, (30004, 29999, 30001, 30002, 30003), garbage):
        done = faults_in_a_child(
            "from v2f.hw.backend import probe_arm\nfrom v2f.hw.ur_arm import URArm\n",
            "(lambda: probe_arm(host), lambda: URArm(host, reconnect_attempts=0).connect())",
            host,
        )
    lines = done.stdout.splitlines()
    assert done.returncode == 0 and len(lines) == 2, done.stderr
    assert all(line.startswith(f"arm at {host}:30004: ") for line in lines), lines


@pytest.mark.parametrize("garbage", [False, True], ids=["silent", "garbage"])
def test_socket_gripper_ends_in_a_fault(garbage):
    from v2f.hw.backend import probe_gripper

    host = fresh_host()
    with fake_peer(host, (0,), garbage) as (port,):
        assert "gripper" in str(fault_of(lambda: probe_gripper(f"socket://{host}:{port}")))


@pytest.mark.parametrize("garbage", [False, True], ids=["silent", "garbage"])
def test_modbus_gripper_ends_in_a_fault(garbage):
    pytest.importorskip("pymodbus")
    from v2f.hw.robotiq_modbus import ModbusGripper

    host = fresh_host()
    with fake_peer(host, (0,), garbage) as (port,):
        gripper = ModbusGripper(f"socket://{host}:{port}")
        gripper.connect()
        try:
            assert "gripper" in str(fault_of(gripper.activate))
        finally:
            gripper.disconnect()


@pytest.mark.parametrize("garbage", [False, True], ids=["silent", "garbage"])
def test_load_cell_ends_in_a_fault(garbage):
    from v2f.hw.backend import probe_load_cell

    host = fresh_host()
    with fake_peer(host, (0,), garbage) as (port,):
        fault = fault_of(lambda: probe_load_cell(f"socket://{host}:{port}"))
    assert "no data" in str(fault)
    assert ("malformed" in str(fault)) == garbage


@pytest.mark.parametrize("garbage", [False, True], ids=["silent", "garbage"])
def test_camera_stream_ends_in_a_fault(garbage, tmp_path):
    pytest.importorskip("cv2")
    from v2f.hw.zed import ZedCamera, write_zed_conf
    from v2f.robot.camera import Intrinsics
    from v2f.vision.measure import stereo_depth

    write_zed_conf(tmp_path / "zed.conf", Intrinsics(500.0, 500.0, 336.0, 188.0, 672, 376, 0.12, None))
    host = fresh_host()
    with fake_peer(host, (0,), garbage) as (port,):
        camera = ZedCamera(f"http://{host}:{port}/zed.mjpg", tmp_path / "zed.conf", stereo_depth, "VGA", timeout_s=1.0)
        assert "camera" in str(fault_of(camera.connect))


def test_an_rtde_constructor_that_waits_on_a_silent_controller_ends_in_a_fault():
    """A controller that passed the pre-flight and then went silent: ur_rtde's constructor would wait forever,
    holding the GIL; `within` ends it at its deadline."""
    pytest.importorskip("rtde_receive")
    host = fresh_host()
    with fake_peer(host, (30004,), garbage=False):
        done = faults_in_a_child(
            "import rtde_receive\nfrom v2f.hw.preflight import within\n",
            "(lambda: within(1.0, 'arm: RTDE', lambda: rtde_receive.RTDEReceiveInterface(host, 125.0)),)",
            host,
        )
    assert done.returncode == 0 and done.stdout.strip() == "arm: RTDE: no answer within 1 s", done.stderr


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (["--gripper", "socket://127.0.0.1:notaport"], "port must be a number"),
        (["--gripper", "socket://127.0.0.1:99999"], "port must be a number"),
        (["--robot-host", "not_a_host.."], "not an IP address or a host name"),
    ],
)
def test_hw_probe_refuses_a_malformed_address_in_one_line(capsys, argv, says):
    from v2f.cli import main

    assert main(["hw", "probe", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and says in err, err
