"""A load-cell emulator on a pseudo-terminal: it streams the documented line protocol at a rate, answers the host's
commands (T: tare, R<hz>: rate), and takes faults to inject (bad checksums, a reset, silence) for tests and dry
runs. `force_n` is the true force; the device reports it less its tare offset."""

from __future__ import annotations

import os
import threading
import time
from collections import deque

from v2f.hw.emulators.pty import PtyDevice
from v2f.hw.loadcell import checksum, frame


class LoadCellEmulator(PtyDevice):
    def __init__(self, rate_hz: float = 200.0) -> None:
        super().__init__()
        self.rate_hz = rate_hz
        self.force_n = 0.0
        self.offset_n = 0.0  # the device's tare
        self._recent: deque[float] = deque(maxlen=16)  # the tare averages these, as the firmware does
        self.corrupt_every = 0  # every k-th line gets a wrong checksum (0: never)
        self.silent = False
        self._seq = 0
        self._count = 0
        self._emit = threading.Lock()  # reset() runs on the caller's thread: no line may straddle it

    def reset(self) -> None:
        """A watchdog reset: the device announces it and its sequence restarts."""
        with self._emit:
            os.write(self._master, frame("LC,RESET"))
            self._seq, self.offset_n = 0, 0.0

    def _commands(self, buffer: bytes) -> bytes:
        import select

        while select.select([self._master], [], [], 0)[0]:
            buffer += os.read(self._master, 256)
        while b"\n" in buffer:
            line, buffer = buffer.split(b"\n", 1)
            command = line.decode(errors="replace").strip()
            if command == "T":
                self.offset_n = sum(self._recent) / len(self._recent) if self._recent else self.force_n
                os.write(self._master, frame("LC,TARE"))
            elif command[:1] == "R" and command[1:].isdigit() and 1 <= int(command[1:]) <= 1000:
                self.rate_hz = float(command[1:])
        return buffer

    def _run(self) -> None:
        buffer = b""
        while not self._stop.is_set():
            buffer = self._commands(buffer)
            period = 1.0 / self.rate_hz
            self._recent.append(self.force_n)
            if not self.silent:
                with self._emit:
                    self._write_line()
            time.sleep(period)

    def _write_line(self) -> None:
        """One force line (the true force less the tare); every `corrupt_every`-th with a wrong checksum."""
        body = f"LC,{self._seq},{round((self.force_n - self.offset_n) * 1000)},0"
        self._count += 1
        if self.corrupt_every and self._count % self.corrupt_every == 0:
            wrong = "00" if checksum(body) != "00" else "01"
            data = f"${body}*{wrong}\r\n".encode()
        else:
            data = frame(body)
        os.write(self._master, data)
        self._seq = (self._seq + 1) % 65536
