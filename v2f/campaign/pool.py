"""Campaign workers that never outlive the campaign.

A scheduler or a container runtime stops a job with SIGTERM to its main process, or SIGKILL after a grace period;
neither reaches the pool's workers, which would run on re-parented to PID 1 (and hold the resource tracker's pipe
open, so that it stays too). So the main process turns SIGTERM into the same interrupt as Ctrl-C and terminates its
workers on the way out, and each worker dies with its parent: the kernel's parent-death signal on Linux, and a
thread that watches the parent's pid everywhere (it also covers a parent thread that exits before the process).
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor

PR_SET_PDEATHSIG = 1  # linux/prctl.h
WATCH_PERIOD_S = 0.5


def bind_to_parent(parent_pid: int) -> None:
    """Pool initializer: end this worker as soon as `parent_pid` is no longer its parent."""
    if sys.platform.startswith("linux"):
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != parent_pid:  # the parent died before the signal was armed
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True, name="parent watch").start()


def _watch_parent(parent_pid: int) -> None:
    while os.getppid() == parent_pid:
        time.sleep(WATCH_PERIOD_S)
    os._exit(1)


class Terminated(KeyboardInterrupt):
    """SIGTERM, handled as Ctrl-C: finished rollouts are on disk, the rest is dropped."""


@contextlib.contextmanager
def sigterm_interrupts() -> Iterator[None]:
    """Within the block, SIGTERM raises Terminated in the main thread (elsewhere signals cannot be handled)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum: int, frame: object) -> None:
        raise Terminated("terminated (SIGTERM)")

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def terminate_workers(pool: ProcessPoolExecutor) -> None:
    """Stop the running rollouts now; shutdown() alone would wait for them to finish."""
    for process in list((pool._processes or {}).values()):  # no public API before Python 3.14
        process.terminate()
