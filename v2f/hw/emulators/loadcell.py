"""A load-cell emulator on a pseudo-terminal: it streams the documented line protocol at a rate, with faults to
inject (bad checksums, a reset, silence) for tests and dry runs."""

from __future__ import annotations

import os
import threading
import time

from v2f.hw.loadcell import checksum, frame


class LoadCellEmulator:
    def __init__(self, rate_hz: float = 200.0) -> None:
        self.rate_hz = rate_hz
        self.force_n = 0.0
        self.corrupt_every = 0  # every k-th line gets a wrong checksum (0: never)
        self.silent = False
        self._seq = 0
        self._count = 0
        self._master, slave = os.openpty()
        self.url = os.ttyname(slave)
        self._slave = slave
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> LoadCellEmulator:
        import tty

        tty.setraw(self._slave)
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join(timeout=1)
        os.close(self._master)
        os.close(self._slave)

    def reset(self) -> None:
        """A watchdog reset: the device announces it and its sequence restarts."""
        os.write(self._master, frame("LC,RESET"))
        self._seq = 0

    def _run(self) -> None:
        period = 1.0 / self.rate_hz
        while not self._stop.is_set():
            if not self.silent:
                body = f"LC,{self._seq},{round(self.force_n * 1000)},0"
                self._count += 1
                if self.corrupt_every and self._count % self.corrupt_every == 0:
                    wrong = "00" if checksum(body) != "00" else "01"
                    data = f"${body}*{wrong}\r\n".encode()
                else:
                    data = frame(body)
                os.write(self._master, data)
                self._seq = (self._seq + 1) % 65536
            time.sleep(period)
