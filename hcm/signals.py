"""SIGTERM handled as Ctrl-C, for the long commands (``hcm-generate``, ``hcm-baseline``).

A batch system or ``kill`` sends SIGTERM; Python's default then ends the main process at once, and
worker processes it started live on (an orphaned generator worker went on writing its sequence into the
dataset). Raised as :class:`KeyboardInterrupt` in the main thread instead, it reaches the code that
already ends the workers and keeps only complete sequences on Ctrl-C.
"""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Iterator


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Inside the block, SIGTERM raises :class:`KeyboardInterrupt` (main thread only; elsewhere the
    handlers stay as they are, since Python lets only the main thread set them)."""
    def stop(signum, frame):
        raise KeyboardInterrupt

    try:
        previous = signal.signal(signal.SIGTERM, stop)
    except ValueError:
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
