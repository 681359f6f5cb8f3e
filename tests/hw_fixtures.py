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
from pathlib import Path

_addresses = itertools.count(1)
EXAMPLE = Path(__file__).resolve().parents[1] / "hw" / "example.toml"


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


def hold_the_interpreter(seconds: float) -> None:
    """Keep every other Python thread waiting, as a library loading its native code does."""
    interval = sys.getswitchinterval()
    sys.setswitchinterval(2 * seconds)
    try:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            pass
    finally:
        sys.setswitchinterval(interval)


def _example(overrides: list[str]):
    from v2f.hw.config import load_hw_config

    return load_hw_config(EXAMPLE, overrides)


def _value(setting: str, overrides: list[str]):
    section, name = setting.split(".")
    return getattr(getattr(_example(overrides), section), name)


def loosest(setting: str, toward: float, overrides: tuple[str, ...] = ()) -> float:
    """The accepted value of `setting` nearest `toward` (which the config refuses), by bisection from the example's
    value: the loosest a user can write."""
    overrides = list(overrides)
    accepted = _value(setting, overrides)
    whole = isinstance(accepted, int)

    def accepts(value) -> bool:
        from v2f.errors import InputError

        try:
            _value(setting, [*overrides, f"{setting}={value}"])
        except InputError:
            return False
        return True

    assert not accepts(toward), f"{setting}={toward} is accepted: nothing bounds it"
    refused = toward
    for _ in range(200):
        middle = (accepted + refused) // 2 if whole else (accepted + refused) / 2
        if middle in (accepted, refused):
            break
        accepted, refused = (middle, refused) if accepts(middle) else (accepted, middle)
    return accepted
