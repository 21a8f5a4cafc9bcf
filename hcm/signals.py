"""Interrupting the long commands (``hcm-generate``, ``hcm-baseline``): SIGTERM handled as Ctrl-C, and a
process pool's workers ended for good.

A batch system or ``kill`` sends SIGTERM; Python's default then ends the main process at once, and
worker processes it started live on (an orphaned generator worker went on writing its sequence into the
dataset). Raised as :class:`KeyboardInterrupt` in the main thread instead, it reaches the code that
already ends the workers and keeps only complete sequences on Ctrl-C.
"""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor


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


def end_pool(pool: ProcessPoolExecutor, *, timeout: float = 10.0) -> None:
    """Stop a pool now: queued tasks are cancelled and running workers terminated, then killed if still
    alive after ``timeout`` seconds, so that none outlives the command or writes after it."""
    processes = list(getattr(pool, "_processes", {}).values())
    for p in processes:
        with contextlib.suppress(Exception):
            p.terminate()
    pool.shutdown(wait=False, cancel_futures=True)
    for p in processes:
        with contextlib.suppress(Exception):
            p.join(timeout=timeout)
            if p.is_alive():
                p.kill()
