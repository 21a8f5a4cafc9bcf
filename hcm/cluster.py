"""The one way the commands reach a ``dask.distributed`` cluster (``--scheduler ADDRESS`` of
``hcm-generate`` and ``hcm-baseline``; docs/scale.md).

``dask`` and ``distributed`` are imported only when a command is given ``--scheduler``.
"""

from __future__ import annotations

import os
from typing import Any

from hcm.errors import HCMInputError


def connect(address: str) -> Any:
    """A ``distributed.Client`` of the scheduler at ``address``; :class:`HCMInputError` (one line naming
    the flag and what was expected) when no scheduler answers there within 20 s."""
    from distributed import Client

    try:
        return Client(address, timeout="20s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise HCMInputError(f"--scheduler: expected the address of a running dask scheduler (e.g. "
                            f"tcp://host:8786), got {address!r}: {type(exc).__name__}: {exc}") from None


def threads_by_host(client: Any) -> dict[str, int]:
    """Host → the number of task threads of all the cluster's workers on that host, now."""
    threads: dict[str, int] = {}
    for info in client.scheduler_info().get("workers", {}).values():
        threads[info["host"]] = threads.get(info["host"], 0) + int(info.get("nthreads", 1))
    return threads


def cores_per_task(threads_on_host: dict[str, int]) -> int:
    """In a task on a dask worker: the cores of this machine over the task threads that share it (from
    :func:`threads_by_host` at submission; this worker's own threads for a host that joined later), at
    least 1. Workers started ``--nworkers N --nthreads 1`` on a machine of C cores give C // N each."""
    from distributed import get_worker
    from distributed.comm import get_address_host

    worker = get_worker()
    own = int(getattr(getattr(worker, "state", worker), "nthreads", 1))
    sharing = threads_on_host.get(get_address_host(worker.address), own)
    return max(1, (os.cpu_count() or 1) // max(sharing, own, 1))
