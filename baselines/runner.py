"""The method runner: one method over every sequence of an observations folder (docs/runner.md).

A method is a :class:`Method`: a name, a help line, ``run(observations, options, context)`` and, for
its command-line flags, ``add_arguments`` / ``options_from_args`` / ``options_to_dict``. The registry
:data:`METHODS` names each one's ``module:ATTRIBUTE``, imported only when asked for
(:func:`get_method`); ``hcm-baseline METHOD`` is built from it. :func:`run_method` gives the method
each ``OBS/seq_XXXXX/`` as a :class:`~hcm.io.observations.SequenceObservations` (with the
intrinsics), never a dataset, and writes

    OUT/seq_XXXXX.npz              the prediction (written last: its existence marks the sequence done)
    OUT/<variant>/seq_XXXXX.npz    each variant of a :class:`MethodOutput` (e.g. ``stage1``)
    OUT/logs/seq_XXXXX.json        a :class:`MethodOutput`'s log
    OUT/method.json                the run's record (and ``OUT/<variant>/method.json``)

Sequences run in ``workers`` spawned processes, or as tasks of a ``dask.distributed`` cluster
(``scheduler``), which compute; the parent process writes every file (atomically), so an interrupted run
(Ctrl-C, SIGTERM) keeps the sequences it finished and leaves nothing of the one it was on, and a cluster
worker lost mid-sequence leaves nothing at all (the scheduler runs the task again elsewhere). A rerun
skips the sequences already done.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import importlib
import math
import multiprocessing as mp
import os
import re
import signal
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from hcm.errors import FormatError, HCMInputError, seed_problem
from hcm.io.atomic import write_json
from hcm.io.observations import SequenceObservations, read_observations, read_observations_record
from hcm.io.predictions import SequencePrediction, write_prediction
from hcm.io.validate import check_out_folder, missing_folder
from hcm.signals import end_pool, sigterm_as_interrupt

#: name → "module:ATTRIBUTE" of its :class:`Method`, imported lazily by :func:`get_method`.
METHODS: dict[str, str] = {
    "direct": "baselines.direct:METHOD",
    "pace": "baselines.pace.method:METHOD",
    "glamr": "baselines.glamr.method:METHOD",
    "slahmr": "baselines.slahmr.method:METHOD",
}

#: Methods from outside the tree: ``NAME=module:ATTRIBUTE[,NAME=module:ATTRIBUTE…]`` (the module on
#: ``sys.path``/``PYTHONPATH``) extends :data:`METHODS` for :func:`registry` and ``hcm-baseline``.
METHODS_ENV = "HCM_BASELINE_METHODS"

#: The run record written as ``OUT/method.json``.
RUN_FORMAT = "hcm-method-run"
RUN_VERSION = 1
RUN_FILE = "method.json"
LOGS_DIR = "logs"
_VARIANT_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")


@dataclass
class RunContext:
    """What a method may use besides its observations and options."""

    device: str          # "cpu" or "cuda"
    seed: int            # the run's --seed (torch is seeded with it before each sequence)
    threads: int         # torch threads this worker may use
    #: ``progress(part, step, steps, value)``: a method's inner progress (an optimiser's stage, its step and
    #: its current loss), shown as a second bar under the sequences'; None in worker processes.
    progress: Callable[[str, int, int, float], None] | None = None


@dataclass
class MethodOutput:
    """A prediction with extras: variants (sub-folder name → prediction) and a JSON-able log."""

    prediction: SequencePrediction
    variants: dict[str, SequencePrediction] = field(default_factory=dict)
    log: dict[str, Any] = field(default_factory=dict)


def no_arguments(parser: argparse.ArgumentParser) -> None:
    """The default ``add_arguments``: a method without flags of its own."""


def no_options(args: argparse.Namespace) -> None:
    """The default ``options_from_args``: no options (``None``)."""
    return None


def options_dict(options: Any) -> dict:
    """The default ``options_to_dict``: ``{}`` for ``None``, the fields of a dataclass, ``to_dict()``
    where the object has one, a dict as it is."""
    if options is None:
        return {}
    if dataclasses.is_dataclass(options) and not isinstance(options, type):
        return dataclasses.asdict(options)
    if hasattr(options, "to_dict"):
        return dict(options.to_dict())
    if isinstance(options, dict):
        return dict(options)
    raise TypeError(f"options_to_dict: cannot turn a {type(options).__name__} into a dict; give the Method one")


@dataclass(frozen=True)
class Method:
    """A method the runner can run. ``run`` and the options must be picklable (module-level functions,
    dataclasses) for ``--workers`` > 1."""

    name: str
    help: str
    run: Callable[[SequenceObservations, Any, RunContext], SequencePrediction | MethodOutput]
    add_arguments: Callable[[argparse.ArgumentParser], None] = no_arguments
    options_from_args: Callable[[argparse.Namespace], Any] = no_options
    options_to_dict: Callable[[Any], dict] = options_dict


class MethodUnavailable(HCMInputError):
    """A registered method whose module cannot be imported (or has no such attribute)."""


class RunInterrupted(KeyboardInterrupt):
    """Ctrl-C or SIGTERM during :func:`run_method`: ``done`` sequences are complete in ``out`` (of ``total``)."""

    def __init__(self, out: Path, done: int, total: int):
        super().__init__(f"{done} of {total} sequences done")
        self.out, self.done, self.total = out, done, total


class SequencesLost(RuntimeError):
    """Sequences of a ``--scheduler`` run whose task killed every worker that took it (dask's
    ``KilledWorker``, after its ``allowed-failures`` retries); the other sequences are written."""

    def __init__(self, names: list[str]):
        super().__init__(f"{len(names)} sequence(s) lost with the workers that ran them: {', '.join(names)}")
        self.names = names


def registry() -> dict[str, str]:
    """:data:`METHODS` with those of the environment variable :data:`METHODS_ENV` added."""
    methods = dict(METHODS)
    for item in filter(None, (s.strip() for s in os.environ.get(METHODS_ENV, "").split(","))):
        name, sep, spec = item.partition("=")
        if not sep or ":" not in spec or not name.strip():
            raise HCMInputError(f"${METHODS_ENV}: expected NAME=module:ATTRIBUTE items separated by commas, "
                                f"got {item!r}")
        methods[name.strip()] = spec.strip()
    return methods


def get_method(name: str) -> Method:
    """Import the method registered as ``name``; :class:`MethodUnavailable` when its module fails to import."""
    methods = registry()
    if name not in methods:
        raise HCMInputError(f"unknown method {name!r}; registered: {', '.join(sorted(methods))}")
    module_name, _, attr = methods[name].partition(":")
    try:
        method = getattr(importlib.import_module(module_name), attr)
    except Exception as exc:  # noqa: BLE001 — a broken method must not take the others down
        raise MethodUnavailable(f"method {name!r} is unavailable: {type(exc).__name__}: {exc}") from exc
    if not isinstance(method, Method):
        raise MethodUnavailable(f"method {name!r} is unavailable: {methods[name]} is a "
                                f"{type(method).__name__}, not a baselines.runner.Method")
    return method


# -- running ---------------------------------------------------------------------------------------------


def _hcm_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("hcm-bench")
    except PackageNotFoundError:
        return "unknown"


def jsonable(value: Any) -> Any:
    """``value`` with numpy scalars and arrays made plain, tuples made lists, NaN and inf made ``None``."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, np.generic):
        return jsonable(value.item())
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _set_threads(threads: int) -> int | None:
    """``torch.set_num_threads(threads)``; the previous number (``None`` without torch)."""
    try:
        import torch
    except ImportError:
        return None
    previous = torch.get_num_threads()
    torch.set_num_threads(threads)
    return previous


def _init_worker(threads: int) -> None:
    # Ctrl-C reaches the whole process group: the parent stops the run and ends the workers itself.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _set_threads(threads)


def _compute(job: tuple[Method, Any, str, RunContext]) -> tuple[SequencePrediction, dict[str, SequencePrediction],
                                                                    dict[str, Any] | None]:
    """Read one observation folder and run the method on it (in a worker or in the parent)."""
    method, options, seq_dir, ctx = job
    seq_dir = Path(seq_dir)
    obs = read_observations(seq_dir)
    if obs.K is None:
        raise FormatError(seq_dir / "intrinsics.npz", None,
                          "an existing .npz file (hcm-perceive writes it; perceive older observations again)",
                          "no such file")
    with contextlib.suppress(ImportError):
        import torch

        torch.manual_seed(ctx.seed)
    try:
        out = method.run(obs, options, ctx)
    except FormatError:
        raise
    except HCMInputError as exc:  # name the observations it is about (once: a method may name the sequence)
        msg = str(exc)
        msg = msg[len(obs.name) + 2:] if msg.startswith(f"{obs.name}: ") else msg
        raise HCMInputError(f"{seq_dir}: {msg}") from None
    if isinstance(out, SequencePrediction):
        return out, {}, None
    if not isinstance(out, MethodOutput):
        raise TypeError(f"method {method.name!r} returned a {type(out).__name__} for {seq_dir.name}; "
                        "expected a SequencePrediction or a MethodOutput")
    for name in out.variants:
        if not _VARIANT_NAME.fullmatch(name) or name == LOGS_DIR or name.startswith("seq_"):
            raise ValueError(f"method {method.name!r}: variant name {name!r} is not a plain folder name "
                             f"(letters, digits, _.-; not {LOGS_DIR!r}, not seq_*)")
    return out.prediction, dict(out.variants), (jsonable(out.log) if out.log else None)


def _compute_on_worker(job: tuple[Method, Any, str, RunContext], threads_on_host: dict[str, int]):
    """:func:`_compute` as a task of a dask worker: torch gets the cores of the worker's machine over the
    task threads sharing it (:func:`hcm.cluster.cores_per_task`), and they are given back after."""
    from hcm.cluster import cores_per_task

    threads = cores_per_task(threads_on_host)
    previous = _set_threads(threads)
    try:
        return _compute(job[:3] + (replace(job[3], threads=threads),))
    finally:
        if previous is not None:
            _set_threads(previous)


def _check_cluster_device(client: Any, device: str) -> None:
    """``--device cuda`` on a cluster: every worker must see a GPU (asked of the workers, not of this machine)."""
    if device != "cuda":
        return

    def cuda_here() -> bool:
        try:
            import torch
        except ImportError:
            return False
        return bool(torch.cuda.is_available())

    lacking = sorted(addr for addr, ok in client.run(cuda_here).items() if not ok)
    if lacking:
        raise HCMInputError(f"--device cuda: torch.cuda.is_available() is False on {len(lacking)} worker(s) of "
                            f"the cluster ({lacking[0]}…); start GPU workers or use --device cpu")


def _run_on_cluster(client: Any, jobs: dict[str, tuple], finished: Callable[[str, Any], None]) -> None:
    """Each job a task of ``client``'s cluster; ``finished(name, result)`` here as each comes back. Task
    keys carry this run's pid and time so that two runs never share a result. The first failure (after the
    sequences finished with it are written) cancels what is left and is raised, as with local workers; a
    task dask gave up on because its workers died (``KilledWorker``) is not a failure of the method: the
    others go on, and :class:`SequencesLost` names it at the end."""
    import time

    from distributed import KilledWorker, as_completed

    from hcm.cluster import threads_by_host

    threads_on_host = threads_by_host(client)
    stamp = f"{os.getpid()}-{time.time_ns()}"
    futures = {client.submit(_compute_on_worker, job, threads_on_host, key=f"hcm-baseline-{name}-{stamp}",
                             pure=False): name for name, job in jobs.items()}
    lost: list[str] = []
    try:
        for batch in as_completed(futures).batches():
            for fut in sorted(batch, key=lambda f: (f.status == "error", futures[f])):
                try:
                    result = fut.result()
                except KilledWorker:  # its workers died under it, again and again: the others go on
                    lost.append(futures[fut])
                    continue
                finished(futures[fut], result)
    except BaseException:
        client.cancel(list(futures))
        raise
    if lost:
        raise SequencesLost(sorted(lost))


def find_sequences(obs_dir: Path) -> list[str]:
    """The ``seq_*`` sub-folders of an observations folder, sorted."""
    if not obs_dir.is_dir():
        raise FormatError(obs_dir, None, "an observations folder (hcm-perceive's output)", missing_folder(obs_dir))
    names = sorted(p.name for p in obs_dir.iterdir() if p.is_dir() and p.name.startswith("seq_"))
    if not names:
        raise FormatError(obs_dir, None, "seq_XXXXX/ observation folders", "none")
    return names


def _check_resume(path: Path, record: dict[str, Any]) -> None:
    """A rerun into ``OUT`` must be the same run (method, options, seed, observations), or ``--force``."""
    if not path.exists():
        return
    from hcm.io.validate import load_json

    old = load_json(path)
    if not isinstance(old, dict):
        raise FormatError(path, None, "a JSON object (the record of an earlier run)", type(old).__name__)
    for key in ("method", "options", "seed", "observations"):
        if old.get(key) != record[key]:
            raise FormatError(path, key, f"{record[key]!r} to go on with this earlier run (or --force to redo it, "
                              "or another --out)", repr(old.get(key)))


class _Outputs:
    """The files of ``OUT``: written in the parent, atomically, the main prediction last."""

    def __init__(self, out: Path, record: dict[str, Any]):
        self.out = out
        self.record = record
        self.variants: set[str] = {p.parent.name for p in out.glob(f"*/{RUN_FILE}")} - {LOGS_DIR}

    def done(self, folder: Path) -> list[str]:
        return sorted(p.stem for p in folder.glob("seq_*.npz"))

    def write_records(self) -> None:
        write_json(self.out / RUN_FILE, {**self.record, "sequences": self.done(self.out)})
        for v in sorted(self.variants):
            write_json(self.out / v / RUN_FILE, {**self.record, "variant": v, "sequences": self.done(self.out / v)})

    def write(self, name: str, pred: SequencePrediction, variants: dict[str, SequencePrediction],
              log: dict[str, Any] | None) -> None:
        written: list[Path] = []
        try:
            for v, vpred in variants.items():
                path = self.out / v / f"{name}.npz"
                written.append(path)
                write_prediction(path, vpred)
                self.variants.add(v)
            if log is not None:
                path = self.out / LOGS_DIR / f"{name}.json"
                written.append(path)
                write_json(path, log)
            write_prediction(self.out / f"{name}.npz", pred)
        except BaseException:  # the sequence is not done: none of its files stays
            for path in written:
                path.unlink(missing_ok=True)
            raise
        self.write_records()


def _progress(enabled: bool):
    """A rich progress bar over sequences (on stdout, as hcm-perceive's: stderr keeps to problems); ``None``
    when off."""
    if not enabled:
        return contextlib.nullcontext(None)
    from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn,
                               TimeRemainingColumn)

    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
               TextColumn("ETA"), TimeRemainingColumn())
    return Progress(*columns, transient=False)


def run_method(method: Method, obs_dir: str | Path, out_dir: str | Path, *, options: Any, workers: int = 1,
               device: str = "cpu", force: bool = False, seed: int = 0, progress: bool = True,
               sequences: list[str] | None = None, scheduler: str | None = None,
               on_written: Callable[[str], None] | None = None) -> list[str]:
    """Run ``method`` on every ``OBS/seq_*/`` (or only on ``sequences``, names of it) and write ``OUT``
    (module docstring); return the names of the sequences written by this call (those already done are
    skipped unless ``force``). ``on_written(name)`` is called in this process as each sequence's files
    are in place (a benchmark scores it there, so a long run keeps what it has finished). ``scheduler``
    (a dask scheduler's address) runs each sequence as a task of that cluster instead of ``workers``
    local processes; its workers must read ``obs_dir`` at the same path (docs/scale.md).

    Bad input raises :class:`~hcm.errors.HCMInputError` (a :class:`~hcm.errors.FormatError` naming the
    file and key where there is one); Ctrl-C or SIGTERM raises :class:`RunInterrupted`.
    """
    obs_dir, out = Path(obs_dir), Path(out_dir)
    if workers < 1:
        raise HCMInputError(f"--workers: expected at least 1, got {workers}")
    if device not in ("cpu", "cuda"):
        raise HCMInputError(f"--device: expected cpu or cuda, got {device!r}")
    if (bad := seed_problem(seed)) is not None:
        raise HCMInputError(bad)
    if device == "cuda" and scheduler is None:
        import torch

        if not torch.cuda.is_available():
            raise HCMInputError("--device cuda: torch.cuda.is_available() is False here (a CPU build of torch, "
                                "or no GPU); use --device cpu")
    check_out_folder(out, "the predictions")
    names = find_sequences(obs_dir)
    if sequences is not None:
        unknown = sorted(set(sequences) - set(names))
        if unknown:
            raise HCMInputError(f"{obs_dir}: no observations of sequence {unknown[0]!r}; it has {', '.join(names)}")
        wanted = set(sequences)
        names = [n for n in names if n in wanted]
    obs_record = read_observations_record(obs_dir)
    record = {"format": RUN_FORMAT, "version": RUN_VERSION, "method": method.name,
              "options": jsonable(method.options_to_dict(options)), "seed": int(seed), "device": device,
              "workers": int(workers), "scheduler": scheduler, "hcm_bench_version": _hcm_version(),
              "observations": str(obs_dir.resolve()),
              "dataset": None if obs_record is None else obs_record.get("dataset")}
    if not force:
        _check_resume(out / RUN_FILE, record)
    todo = [n for n in names if force or not (out / f"{n}.npz").exists()]
    client = None
    if scheduler is not None and todo:  # before anything is written: a wrong address leaves no OUT behind
        from hcm.cluster import connect

        client = connect(scheduler)
    try:
        if client is not None:
            _check_cluster_device(client, device)
        out.mkdir(parents=True, exist_ok=True)
        for stale in [*out.glob(".seq_*.tmp"), *out.glob("*/.seq_*.tmp")]:  # temporaries of a killed run (SIGKILL)
            stale.unlink(missing_ok=True)
        outputs = _Outputs(out, record)
        skipped = len(names) - len(todo)
        if skipped:
            print(f"hcm-baseline {method.name}: {skipped} of {len(names)} sequences already in {out}, skipped "
                  "(--force redoes them)")
        outputs.write_records()
        threads = max(1, (os.cpu_count() or 1) // workers)
        ctx = RunContext(device=device, seed=int(seed), threads=threads)
        # absolute: a cluster's workers do not share this process's working directory
        jobs = {n: (method, options, str(obs_dir.resolve() / n), ctx) for n in todo}
        written: list[str] = []
        with sigterm_as_interrupt(), _progress(progress and bool(todo)) as bar:
            task = bar.add_task(method.name, total=len(todo)) if bar is not None else None

            def finished(name: str, result) -> None:
                outputs.write(name, *result)
                written.append(name)
                if on_written is not None:
                    on_written(name)
                if bar is not None:
                    bar.console.log(name)
                    bar.advance(task)

            try:
                if client is not None:
                    _run_on_cluster(client, jobs, finished)
                elif workers == 1 or len(todo) <= 1:
                    _run_here(jobs, finished, bar, threads)
                else:
                    _run_in_pool(jobs, finished, workers, threads)
            except KeyboardInterrupt:
                done = sum((out / f"{n}.npz").exists() for n in names)  # the files say, whenever it struck
                with contextlib.suppress(Exception):
                    outputs.write_records()
                raise RunInterrupted(out, done, len(names)) from None
    finally:
        if client is not None:
            client.close()
    return written


def _run_here(jobs: dict[str, tuple], finished: Callable[[str, Any], None], bar, threads: int) -> None:
    """The jobs one after another in this process, where the method may report its inner progress on
    the bar (not through a pool)."""
    previous = _set_threads(threads)
    inner = bar.add_task("", total=1, visible=False) if bar is not None else None
    current = [""]

    def report(part: str, step: int, steps: int, value: float) -> None:
        bar.update(inner, description=f"  {current[0]} {part} loss {value:.4g}", completed=step,
                   total=steps, visible=True)

    try:
        for name, job in jobs.items():
            current[0] = name
            ctx = replace(job[3], progress=report) if bar is not None else job[3]
            finished(name, _compute(job[:3] + (ctx,)))
        if bar is not None:
            bar.update(inner, visible=False)
    finally:
        if previous is not None:
            _set_threads(previous)


def _run_in_pool(jobs: dict[str, tuple], finished: Callable[[str, Any], None], workers: int, threads: int) -> None:
    """The jobs in ``workers`` spawned processes; any exception (Ctrl-C included) ends them for good."""
    pool = ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=mp.get_context("spawn"),
                               initializer=_init_worker, initargs=(threads,))
    try:
        pending: dict[Future, str] = {pool.submit(_compute, job): name for name, job in jobs.items()}
        while pending:
            ready, _ = wait(pending, return_when=FIRST_COMPLETED)
            # the finished ones first: a failure next to them must not lose them
            for fut in sorted(ready, key=lambda f: (f.exception() is not None, pending[f])):
                finished(pending.pop(fut), fut.result())
    except BaseException:
        end_pool(pool)
        raise
    pool.shutdown(wait=True)
