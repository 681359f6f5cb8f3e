"""Helpers for the hardware tests: the UR emulator in its own process (ur_rtde's constructors hold the GIL), on a
loopback address of its own so that tests never share ports."""

from __future__ import annotations

import contextlib
import itertools
import json
import os
import subprocess
import sys
import time

_addresses = itertools.count(1)


def fresh_host() -> str:
    n = next(_addresses)
    return f"127.{os.getpid() % 200 + 20}.{n // 250}.{n % 250 + 1}"


@contextlib.contextmanager
def ur_emulator(host: str | None = None):
    host = host or fresh_host()
    process = subprocess.Popen(
        [sys.executable, "-m", "v2f.hw.emulators.ur", "--host", host], stdout=subprocess.PIPE, text=True
    )
    try:
        ready = json.loads(process.stdout.readline())
        assert ready["ready"], ready
        yield process, host
    finally:
        process.kill()
        process.wait()


def check_contract(config, check) -> None:
    """One backend-contract check on a fresh hardware backend; no safety trip may happen."""
    from v2f.hw.backend import hw_robot
    from v2f.vision.measure import stereo_depth

    robot, monitor = hw_robot(config, stereo_depth)
    try:
        robot.connect()
        check(robot)
    finally:
        robot.disconnect()
    assert monitor.records == []


def dashboard(host: str, command: str) -> str:
    from v2f.hw.backend import dashboard_query

    return dashboard_query(host, [command])[command]


def wait_until(predicate, timeout_s: float = 3.0, period_s: float = 0.01) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(period_s)
    return False
