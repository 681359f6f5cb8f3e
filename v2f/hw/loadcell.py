"""The load cell between the pads: an HX711 on a microcontroller streaming a checksummed ASCII line protocol over
serial (any pyserial URL: a port, `socket://host:port`, `loop://`, a pty).

Device to host, at the configured rate:   $LC,<seq>,<force_mN>,<flags>*<XX>\\r\\n
    seq counts 0..65535 and wraps; force in millinewtons (signed integer); flags bit 0 = amplifier saturated;
    XX is the XOR of the characters between '$' and '*', as two hex digits (NMEA style).
After a power-on or watchdog reset:        $LC,RESET*<XX>\\r\\n   (seq restarts at 0)
Host to device:   T\\n  tare (answered $LC,TARE*XX)     R<hz>\\n  set the rate (1-1000 Hz)
Lines with a bad checksum or format are dropped and counted; the driver flags resets and stale data.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import serial

from v2f.robot.faults import DeviceFault
from v2f.robot.interfaces import ForceReading


class LoadCellFault(DeviceFault):
    """Stale or missing data, a reset, or a saturated amplifier: the caller must stop."""


def checksum(body: str) -> str:
    value = 0
    for char in body:
        value ^= ord(char)
    return f"{value:02X}"


def frame(body: str) -> bytes:
    return f"${body}*{checksum(body)}\r\n".encode()


@dataclass
class Parsed:
    kind: str  # "force", "reset", "tare"
    seq: int = -1
    force_n: float = 0.0
    flags: int = 0


def parse_line(line: str) -> Parsed | None:
    """One line of the protocol, or None when its checksum or format is wrong."""
    line = line.strip()
    if not line.startswith("$") or "*" not in line:
        return None
    body, _, given = line[1:].partition("*")
    if given.upper() != checksum(body):
        return None
    fields = body.split(",")
    if fields[:1] != ["LC"]:
        return None
    if fields[1:] == ["RESET"]:
        return Parsed("reset")
    if fields[1:] == ["TARE"]:
        return Parsed("tare")
    if len(fields) != 4:
        return None
    try:
        seq, millinewtons, flags = (int(f) for f in fields[1:])
    except ValueError:
        return None
    return Parsed("force", seq, millinewtons / 1000.0, flags)


class SerialLoadCell:
    """The `LoadCell` protocol on a serial URL, read by a background thread."""

    def __init__(
        self, url: str, stale_s: float = 0.1, baudrate: int = 115200, scale: float = 1.0, rate_hz: int = 200
    ) -> None:
        self.url, self.stale_s, self.baudrate, self.rate_hz = url, stale_s, baudrate, rate_hz
        self.scale = scale  # calibration against a reference weight, on top of the firmware's own
        self.port = None
        self.bad_lines = 0
        self.resets = 0
        self.gaps = 0
        self._latest: tuple[float, float] | None = None  # (monotonic time, force)
        self._seq = -1
        self._tared = threading.Event()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def connect(self) -> None:
        if self.port is not None:
            return
        try:
            self.port = serial.serial_for_url(self.url, baudrate=self.baudrate, timeout=0.02)
        except (serial.SerialException, ValueError) as exc:
            raise LoadCellFault(f"load cell {self.url}: cannot open ({exc})") from None
        self._stop.clear()
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()
        self._send(f"R{self.rate_hz}")

    def _send(self, command: str) -> None:
        try:
            self.port.write(command.encode() + b"\n")
        except Exception as exc:  # pyserial raises several types for a port that went away
            raise LoadCellFault(f"load cell {self.url}: cannot write ({exc})") from None

    def disconnect(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1)
        if self.port is not None:
            self.port.close()
            self.port = None

    def _read(self) -> None:
        buffer = b""
        while not self._stop.is_set():
            try:
                chunk = self.port.read(256)
            except Exception:  # the port went away: readings go stale, observe() reports it
                return
            buffer += chunk
            while b"\n" in buffer:
                raw, buffer = buffer.split(b"\n", 1)
                self._handle(raw.decode(errors="replace"))

    def _handle(self, line: str) -> None:
        parsed = parse_line(line)
        with self._lock:
            if parsed is None:
                self.bad_lines += 1
            elif parsed.kind == "reset":
                self.resets += 1
                self._seq = -1
                self._latest = None  # a reset device has lost its tare: nothing is trusted until a new reading
            elif parsed.kind == "tare":
                self._latest = None  # only lines after the answer carry the new zero
                self._tared.set()
            elif parsed.kind == "force":
                if self._seq >= 0 and parsed.seq != (self._seq + 1) % 65536:
                    if parsed.seq == 0:
                        self.resets += 1
                    else:
                        self.gaps += 1
                self._seq = parsed.seq
                if parsed.flags & 1:
                    self._latest = (time.monotonic(), float("nan"))
                else:
                    self._latest = (time.monotonic(), parsed.force_n * self.scale)

    def tare(self, timeout_s: float = 0.5) -> None:
        """Zero the amplifier (on the device, so that a reset visibly loses it) and wait for its answer."""
        self.observe()  # only a live, fresh cell is tared
        self._tared.clear()
        self._send("T")
        deadline = time.monotonic() + timeout_s
        if not self._tared.wait(timeout_s):
            raise LoadCellFault(f"load cell {self.url}: tare not acknowledged within {timeout_s * 1e3:.0f} ms")
        while self._latest is None:
            if time.monotonic() > deadline:
                raise LoadCellFault(f"load cell {self.url}: no reading after the tare")
            time.sleep(0.002)

    def observe(self) -> ForceReading:
        with self._lock:
            latest = self._latest
        if latest is None:
            malformed = f" ({self.bad_lines} malformed lines)" if self.bad_lines else ""
            raise LoadCellFault(f"load cell {self.url}: no data{malformed}")
        when, force = latest
        age = time.monotonic() - when
        if age > self.stale_s:
            raise LoadCellFault(f"load cell {self.url}: stale data ({age * 1e3:.0f} ms old)")
        if force != force:
            raise LoadCellFault(f"load cell {self.url}: amplifier saturated")
        return ForceReading(force, when)
