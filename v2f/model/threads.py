"""One torch thread while the small residual networks train or predict."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import torch


@contextmanager
def single_thread() -> Iterator[None]:
    """Run the body on one intra-op thread, then restore the caller's setting.

    The networks are a few thousand weights on a few hundred rows: a second thread only adds synchronisation, which on
    a busy 2-core machine costs 10-30x (400 Adam steps of a 16-unit MLP: 1.8 s on one thread, 60 s on two).
    """
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(previous)
