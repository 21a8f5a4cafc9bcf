"""Sequences as tasks of a ``dask.distributed`` cluster: ``hcm-generate … --scheduler ADDRESS``
(docs/scale.md).

Each sequence is one task. A task runs the sequence in a fresh Python process on the worker's machine
(``python -m generator.distributed TASK.json``), as a local run does in a fresh ``spawn`` process: Blender
keeps global state, so one process renders one sequence. That process dies with its worker (Linux
``PR_SET_PDEATHSIG``), and it writes into ``DIR/.tmp-<name>-<pid>/``, renamed to ``DIR/<name>`` only when
complete, so a worker lost mid-sequence costs that sequence only: the scheduler gives the task to another
worker, or a rerun makes it. Every sequence is a pure function of ``(config, index)``, so the bytes are a
local run's (tested). The dataset folder must be one the workers and this machine share (the same path
on every machine), and each worker's Python must have this package installed.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from hcm.errors import HCMInputError


def _die_with_parent() -> None:  # pragma: no cover - runs in the child between fork and exec
    """Linux: the sequence's process gets SIGKILL when the worker that started it dies."""
    import ctypes

    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG = 1
    except OSError:
        pass


def run_task(task: dict) -> dict:
    """Make one sequence in a fresh process (on whichever machine calls this: a dask worker). Returns
    the worker's result (``name``, ``timings``); a failure raises ``RuntimeError`` with its one line."""
    with tempfile.TemporaryDirectory(prefix="hcm-task-") as tmp:
        task_file, result_file = Path(tmp) / "task.json", Path(tmp) / "result.json"
        task_file.write_text(json.dumps(task))
        proc = subprocess.run([sys.executable, "-m", "generator.distributed", str(task_file), str(result_file)],
                              stdin=subprocess.DEVNULL, capture_output=True, text=True,
                              preexec_fn=_die_with_parent if sys.platform.startswith("linux") else None)
        if result_file.is_file():
            result = json.loads(result_file.read_text())
            if "error" in result:
                raise RuntimeError(result["error"])
            return result
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or [f"exit status {proc.returncode}"]
        raise RuntimeError(f"the sequence's process ended without a result: {tail[0]}")


def run_on_cluster(tasks: list[dict], options) -> list[str]:
    """Submit ``tasks`` (those of :func:`generator.dataset.generate_dataset`) to the scheduler at
    ``options.scheduler``; a bar with an ETA per finished sequence. Returns the error lines of the
    sequences that failed. Ctrl-C (or SIGTERM) cancels what is left; complete sequences are kept."""
    from distributed import as_completed
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    from generator.spec import sequence_name
    from hcm.cluster import connect
    from hcm.signals import sigterm_as_interrupt

    client = connect(options.scheduler)
    errors: list[str] = []
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
               TextColumn("ETA"), TimeRemainingColumn())
    try:
        workers = len(client.scheduler_info().get("workers", {}))
        print(f"hcm-generate: {len(tasks)} sequences as tasks of {options.scheduler} ({workers} worker(s) now)")
        stamp = f"{os.getpid()}-{time.time_ns()}"
        futures = {client.submit(run_task, t, key=f"hcm-{sequence_name(t['index'])}-{stamp}", pure=False): t
                   for t in tasks}
        with sigterm_as_interrupt(), Progress(*columns, disable=not options.progress, transient=False) as progress:
            bar = progress.add_task("sequences", total=len(tasks))
            try:
                for fut in as_completed(futures):
                    name = sequence_name(futures[fut]["index"])
                    try:
                        fut.result()
                    except Exception as e:  # one broken sequence (or a lost worker) must not stop the others
                        errors.append(f"{name}: {type(e).__name__}: {e}")
                    progress.advance(bar)
            except KeyboardInterrupt:
                client.cancel(list(futures))
                raise
    finally:
        client.close()
    return errors


def main(argv: list[str] | None = None) -> int:  # pragma: no cover - the process run_task starts
    """``python -m generator.distributed TASK.json RESULT.json``: one sequence, its outcome in RESULT."""
    from generator.dataset import _worker
    from hcm.io.atomic import write_json

    task_file, result_file = (argv or sys.argv[1:])[:2]
    try:
        result = _worker(json.loads(Path(task_file).read_text()), None)
    except HCMInputError as e:
        result = {"error": str(e)}
    except Exception as e:
        result = {"error": f"{type(e).__name__}: {e}"}
    write_json(result_file, result)
    return 0 if "error" not in result else 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
