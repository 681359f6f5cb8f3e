"""Bounded first contact with a UR controller, before ur_rtde is handed the address.

ur_rtde's constructors hold the GIL while they wait for the controller and have no timeout of their own: a host that
accepts the connection and then says nothing, or says something that is not RTDE, blocks the whole interpreter for
good. These checks speak the first steps of each protocol over a plain socket with a deadline (RTDE on 30004: the
protocol version, the controller version, an output recipe, the first data package; the dashboard on 29999: its
welcome line), so that only a controller known to answer is given to ur_rtde.
"""

from __future__ import annotations

import ipaddress
import re
import signal
import socket
import struct
import threading
import time
from collections.abc import Callable
from typing import TypeVar

from v2f.errors import InputError
from v2f.robot.faults import DeviceFault

T = TypeVar("T")

RTDE_PORT, DASHBOARD_PORT = 30004, 29999
DASHBOARD_WELCOME = "Connected: Universal Robots Dashboard Server"
_PROTOCOL_VERSION, _VERSION, _TEXT, _DATA, _SETUP_OUT, _START, _PAUSE = b"V", b"v", b"M", b"U", b"O", b"S", b"P"


class _Link:
    """RTDE packages (big-endian size including the 3-byte header, one type byte, the payload) under one deadline."""

    def __init__(self, conn: socket.socket, deadline: float, where: str) -> None:
        self.conn, self.deadline, self.where = conn, deadline, where

    def _recv_exact(self, n: int) -> bytes:
        data = b""
        while len(data) < n:
            left = self.deadline - time.monotonic()
            if left <= 0:
                raise DeviceFault(f"{self.where}: no RTDE answer in time (the host is silent or not a UR controller)")
            self.conn.settimeout(left)
            try:
                chunk = self.conn.recv(n - len(data))
            except TimeoutError:
                continue
            if not chunk:
                raise DeviceFault(f"{self.where}: the connection closed during the RTDE handshake")
            data += chunk
        return data

    def send(self, kind: bytes, payload: bytes = b"") -> None:
        self.conn.sendall(struct.pack(">H", len(payload) + 3) + kind + payload)

    def receive(self, kind: bytes) -> bytes:
        """The payload of the next package of `kind`, skipping the controller's text messages."""
        while True:
            size, got = struct.unpack(">Hc", self._recv_exact(3))
            if size < 3:
                raise DeviceFault(f"{self.where}: not an RTDE server (a package of size {size})")
            payload = self._recv_exact(size - 3)
            if got == kind:
                return payload
            if got != _TEXT:
                raise DeviceFault(f"{self.where}: not an RTDE server (expected a {kind!r} package, got {got!r})")


def rtde_handshake(host: str, port: int = RTDE_PORT, timeout_s: float = 3.0) -> tuple[int, int, int, int]:
    """Negotiate RTDE protocol 2, read the controller version and wait for one data package (the timestamp);
    returns the controller version. DeviceFault, within `timeout_s`, for a host that does not do all of that."""
    where = f"arm at {host}:{port}"
    deadline = time.monotonic() + timeout_s
    try:
        with socket.create_connection((host, port), timeout=timeout_s) as conn:
            link = _Link(conn, deadline, where)
            link.send(_PROTOCOL_VERSION, struct.pack(">H", 2))
            if link.receive(_PROTOCOL_VERSION)[:1] != b"\x01":
                raise DeviceFault(f"{where}: the controller refused RTDE protocol version 2")
            link.send(_VERSION)
            reply = link.receive(_VERSION)
            if len(reply) < 16:
                raise DeviceFault(f"{where}: not an RTDE server (a controller version of {len(reply)} bytes)")
            version = struct.unpack(">4I", reply[:16])
            link.send(_SETUP_OUT, struct.pack(">d", 10.0) + b"timestamp")
            recipe = link.receive(_SETUP_OUT)
            if not recipe or recipe[0] == 0 or recipe[1:] != b"DOUBLE":
                raise DeviceFault(f"{where}: the controller refused an output recipe of its timestamp")
            link.send(_START)
            if link.receive(_START)[:1] != b"\x01":
                raise DeviceFault(f"{where}: the controller refused to start RTDE output")
            data = link.receive(_DATA)
            if len(data) != 9 or data[0] != recipe[0]:
                raise DeviceFault(f"{where}: not an RTDE server (a data package of {len(data)} bytes)")
            link.send(_PAUSE)
    except OSError as exc:
        raise DeviceFault(f"{where}: cannot connect ({exc.strerror or exc})") from None
    return version


def dashboard_welcome(host: str, port: int = DASHBOARD_PORT, timeout_s: float = 3.0) -> None:
    """The dashboard server's welcome line within `timeout_s`, or DeviceFault."""
    where = f"arm at {host}:{port}"
    try:
        with socket.create_connection((host, port), timeout=timeout_s) as conn:
            line = _read_line(conn, time.monotonic() + timeout_s)
    except TimeoutError:
        raise DeviceFault(f"{where}: the dashboard server sent no welcome line in time") from None
    except OSError as exc:
        raise DeviceFault(f"{where}: no dashboard server ({exc.strerror or exc})") from None
    if not line.startswith(DASHBOARD_WELCOME):
        raise DeviceFault(f"{where}: not a UR dashboard server (it said {line[:60]!r})")


def _read_line(conn: socket.socket, deadline: float, limit: int = 256) -> str:
    data = b""
    while b"\n" not in data and len(data) < limit:
        left = deadline - time.monotonic()
        if left <= 0:
            raise TimeoutError
        conn.settimeout(left)
        chunk = conn.recv(limit - len(data))
        if not chunk:
            break
        data += chunk
    return data.split(b"\n", 1)[0].decode(errors="replace").strip()


# ur_rtde's constructors connect, then wait for the controller's first data (and RTDEControlInterface for its
# script to start, ~1-3 s on a real controller) with no time limit of their own.
RTDE_CONNECT_TIMEOUT_S = 10.0
HOST_NAME = re.compile(
    r"(?=.{1,253}$)([A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?)(\.[A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?)*"
)


def check_host(host: str, what: str = "--robot-host") -> str:
    """An IP address or a host name by RFC 1123, else InputError (socket would raise a UnicodeError for `a..b`)."""
    try:
        ipaddress.ip_address(host)
        return host
    except ValueError:
        if HOST_NAME.fullmatch(host):
            return host
    raise InputError(f"{what} {host!r}: not an IP address or a host name")


def within(timeout_s: float, where: str, call: Callable[[], T]) -> T:
    """`call()`, or DeviceFault when it is still blocked after `timeout_s`. ur_rtde's constructors hold the GIL
    while they wait, so no thread can time them out: SIGALRM interrupts their blocking read (ur_rtde then raises
    "Interrupted system call"), every half second from `timeout_s` on. Off the main thread, where Python has no
    signal handlers, `call()` runs without a limit."""
    if threading.current_thread() is not threading.main_thread():
        return call()
    start = time.monotonic()
    previous = signal.signal(signal.SIGALRM, lambda *_: None)  # only to interrupt: the deadline decides
    signal.setitimer(signal.ITIMER_REAL, timeout_s, 0.5)
    try:
        return call()
    except RuntimeError:
        if time.monotonic() - start >= timeout_s:
            raise DeviceFault(f"{where}: no answer within {timeout_s:g} s") from None
        raise
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def check_controller(host: str, timeout_s: float = 3.0) -> None:
    """Both ports ur_rtde opens first answer like a UR controller; DeviceFault naming the one that does not."""
    rtde_handshake(host, timeout_s=timeout_s)
    dashboard_welcome(host, timeout_s=timeout_s)
