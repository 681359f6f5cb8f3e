"""A serial device emulated on a pseudo-terminal: the driver opens `url` (the slave side) like a real port, the
emulator's thread reads and writes the master side."""

from __future__ import annotations

import os
import threading
from abc import ABC, abstractmethod


class PtyDevice(ABC):
    def __init__(self) -> None:
        import tty

        self._master, self._slave_fd = os.openpty()
        tty.setraw(self._slave_fd)  # no echo, no line discipline: bytes as a UART delivers them
        self.url = os.ttyname(self._slave_fd)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    @abstractmethod
    def _run(self) -> None:
        """The device's loop, on its own thread, until `_stop` is set."""

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join(timeout=1)
        os.close(self._master)
        os.close(self._slave_fd)
