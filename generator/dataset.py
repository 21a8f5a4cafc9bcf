"""Making a whole dataset: sequences in worker processes, resumable, sharded, with progress.

    generate_dataset(GeneratorConfig(seed=0, n_frames=90), Path("out"), n=25,
                     options=GenerateOptions(workers=2, quality="preview"))

Every sequence is a pure function of ``(config, index)`` (docs/generator.md), so

- ``shard=(K, N)`` makes the sequences whose index is ``K`` modulo ``N`` (several machines, one folder);
- ``only`` makes just the listed indices (the sequences a benchmark's ledger has not scored yet);
- a rerun skips complete sequences, redoes broken ones and removes what a killed run left half done;
- each sequence runs in a fresh worker process (``spawn``; one Blender per sequence, nothing leaks
  between sequences); ``workers`` of them at once, or (``scheduler``) as tasks of a dask.distributed
  cluster (generator/distributed.py, docs/scale.md).

When the run ends, ``index.json`` and ``DATASHEET.md`` are rebuilt from every complete sequence in the folder.
"""

from __future__ import annotations

import multiprocessing as mp
import queue as queue_mod
import shutil
import sys
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path

from generator.pipeline import GENERATOR_VERSION, generate_sequence, has_rgb, is_complete
from generator.render.motion_blur import MAX_SHUTTER
from generator.spec import (CONTENT_FIELDS, GeneratorConfig, make_spec, motion_source, read_spec, sequence_name,
                            spec_assets)
from hcm.errors import FormatError, HCMInputError
from hcm.io.dataset import SCHEMA_VERSION
from hcm.io.validate import check_out_folder, load_json
from hcm.signals import end_pool, sigterm_as_interrupt


@dataclass(frozen=True)
class GenerateOptions:
    """How to render (none of it changes the ground truth)."""

    quality: str = "auto"
    samples: int = 16
    denoise: bool = True
    workers: int = 1
    shard: tuple[int, int] = (0, 1)
    usd: bool = True
    #: False: no RGB frames (ground truth, masks and depth only; the same ground truth bytes)
    rgb: bool = True
    progress: bool = True
    #: only these sequence indices (with ``shard``: those of this shard); ``None``: all of ``0 … n-1``
    only: tuple[int, ...] | None = None
    #: a dask.distributed scheduler's address: sequences become its tasks (generator/distributed.py)
    scheduler: str | None = None
    #: ``final``'s shutter in frame intervals (0: no motion blur; generator/render/motion_blur.py)
    motion_blur: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.workers, int) or not 1 <= self.workers <= 64:
            raise HCMInputError(f"--workers: expected an integer in [1, 64], got {self.workers!r}")
        if self.quality not in ("auto", "final", "preview"):
            raise HCMInputError(f"--quality: expected auto, final or preview, got {self.quality!r}")
        if not (isinstance(self.motion_blur, (int, float)) and 0.0 <= self.motion_blur <= MAX_SHUTTER):
            raise HCMInputError(f"--motion-blur: expected a shutter in [0, {MAX_SHUTTER:g}] frame intervals, got "
                                f"{self.motion_blur!r}")
        if self.motion_blur > 0 and self.quality != "final":
            raise HCMInputError(f"--motion-blur: only --quality final (Cycles) blurs; got --quality {self.quality}")


def anny_cache_ready() -> bool:
    """Whether Anny's cache (``ANNY_CACHE_DIR``, default ``~/.cache/anny``) holds the model data its first
    instantiation builds (the three builders' files of the current data version)."""
    from anny.models.model_data import CURRENT_DATA_VERSION
    from anny.paths import get_anny_cache_path

    folder = Path(get_anny_cache_path()) / f"v{CURRENT_DATA_VERSION}"
    return all(any(folder.glob(f"{builder}_*.safetensors"))
               for builder in ("load_data", "build_model_data", "build_compact_model_data"))


def warm_body_cache(body_model: str, *, say=print, build=None) -> bool:
    """Build Anny's cache once in this process when it is missing, before the workers start: each worker
    would otherwise build it at the same time (about a minute each on a new machine). ``build`` (default:
    instantiate the body model) is for tests. Returns whether it was built here."""
    if body_model != "anny" or anny_cache_ready():
        return False
    from anny.paths import get_anny_cache_path

    say(f"hcm-generate: building Anny's cache in {get_anny_cache_path()} once, before the workers start "
        "(about a minute on a new machine)")
    if build is None:
        from hcm.body import get_body_model

        get_body_model(body_model)
    else:
        build()
    return True


def resolve_quality(quality: str, *, say=print) -> str:
    """``auto`` → ``final`` where Blender (Cycles) finds a GPU, else ``preview``; says which."""
    if quality != "auto":
        return quality
    from generator.render.gpu import detect_gpu_isolated

    gpu = detect_gpu_isolated()  # not here: bpy in this process would break the spawned workers
    chosen = "final" if gpu else "preview"
    say(f"hcm-generate: --quality auto: {'GPU ' + gpu if gpu else 'no GPU'} found by Blender; rendering {chosen}")
    return chosen


# --------------------------------------------------------------------------------------------- worker
def _redirect_output(log: Path) -> None:
    """Point this process's stdout and stderr (file descriptors 1 and 2, which Blender writes to from C)
    at ``log``."""
    import os

    log.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    sys.stdout.flush()
    sys.stderr.flush()
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    os.close(fd)


def _worker(task: dict, events) -> dict:
    """One sequence, in its own process. ``events`` receives ``(name, frame)`` after each frame.
    Blender's own output (one line per saved file) goes to ``OUT/.logs/<name>.log``, not the terminal."""
    _redirect_output(Path(task["out"]) / ".logs" / f"{sequence_name(task['index'])}.log")
    spec = read_spec(task["spec_path"]) if task.get("spec_path") else make_spec(
        GeneratorConfig.from_dict(task["config"]), task["index"])
    name = spec.name

    def on_frame(i: int) -> None:
        if events is not None:  # a cluster's task reports whole sequences only
            events.put((name, i))

    res = generate_sequence(spec, task["out"], quality=task["quality"], samples=task["samples"],
                            denoise=task["denoise"], usd=task["usd"], rgb=task.get("rgb", True),
                            motion_blur=task.get("motion_blur", 0.0), on_frame=on_frame)
    return {"name": name, "timings": res.timings}


def _run(tasks: list[dict], n_frames: int, options: GenerateOptions) -> list[str]:
    """Run ``tasks`` in worker processes with progress bars; returns error lines of failed sequences."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    ctx = mp.get_context("spawn")
    manager = ctx.Manager()
    events = manager.Queue()
    errors: list[str] = []
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
               TextColumn("ETA"), TimeRemainingColumn())
    # SIGTERM as Ctrl-C: the workers are ended below, not left to finish their sequences as orphans.
    try:
        with sigterm_as_interrupt(), Progress(*columns, disable=not options.progress, transient=False) as progress:
            seq_bar = progress.add_task("sequences", total=len(tasks))
            frame_bar = progress.add_task("frames", total=len(tasks) * n_frames)
            pool = ProcessPoolExecutor(max_workers=options.workers, mp_context=ctx, max_tasks_per_child=1)
            try:
                futures = {pool.submit(_worker, t, events): t for t in tasks}
                pending = set(futures)
                while pending:
                    done, pending = wait(pending, timeout=0.25, return_when=FIRST_COMPLETED)
                    while True:
                        try:
                            events.get_nowait()
                        except queue_mod.Empty:
                            break
                        progress.advance(frame_bar)
                    for f in done:
                        t = futures[f]
                        name = sequence_name(t["index"])
                        try:
                            f.result()
                        except Exception as e:  # one broken sequence must not stop the others
                            errors.append(f"{name}: {type(e).__name__}: {e}")
                        progress.advance(seq_bar)
            except KeyboardInterrupt:
                end_pool(pool)  # gone before the main process exits: nothing writes after it
                raise
            pool.shutdown(wait=True)
    finally:
        manager.shutdown()
    return errors


# --------------------------------------------------------------------------------------------- dataset
def _make(tasks: list[dict], n_frames: int, options: GenerateOptions) -> list[str]:
    """The tasks in local worker processes, or on the cluster of ``options.scheduler``."""
    if options.scheduler:
        from generator.distributed import run_on_cluster

        return run_on_cluster(tasks, options)
    return _run(tasks, n_frames, options)


def _check_config(out: Path, config: GeneratorConfig) -> None:
    index = out / "index.json"
    if not index.is_file():
        return
    data = load_json(index)
    before = data.get("generator", {}).get("config") if isinstance(data, dict) else None
    if not isinstance(before, dict):
        raise FormatError(index, "generator.config", "the configuration of the dataset", repr(before)[:80])
    defaults = GeneratorConfig().all_fields()
    if set(before) - set(defaults):
        raise FormatError(index, "generator.config", f"keys among {sorted(defaults)}",
                          repr(sorted(set(before) - set(defaults)))[:80])
    # Compared as recorded, not rebuilt into a GeneratorConfig: that would check the recorded --scenes
    # and --motions paths on the disk (paths from a file; a moved scene file read as a bad --scenes).
    was = {k: before.get(k, defaults[k]) for k in CONTENT_FIELDS}
    now = config.content()
    diff = sorted(k for k in now if was.get(k) != now[k])
    if diff:
        raise HCMInputError(f"{out}: holds a dataset made with other settings ({', '.join(diff)}: "
                            f"{', '.join(f'{was[k]!r} there, {now[k]!r} now' for k in diff)}); "
                            "use another --out or the same settings")


def _complete_metas(out: Path):
    """``(folder, meta.json)`` of each complete sequence already in ``out``, in name order."""
    for seq in sorted(p for p in out.iterdir() if p.is_dir() and p.name.startswith("seq_")):
        if is_complete(seq):
            yield seq, load_json(seq / "meta.json")


def _check_quality(out: Path, quality: str) -> None:
    """A dataset keeps one quality: the complete sequences already in ``out`` must have ``quality``
    (index.json and the datasheet would otherwise call preview frames final, or the other way)."""
    for seq, meta in _complete_metas(out):
        was = meta.get("quality")
        if was is not None and was != quality:
            raise HCMInputError(f"{out}: holds sequences rendered at quality {was} ({seq.name}); rerun with "
                                f"--quality {was} or use another --out")


def _check_rgb(out: Path, rgb: bool) -> None:
    """A dataset has RGB frames in every sequence or in none (``--no-rgb``): the complete sequences already
    in ``out`` must agree."""
    for seq, meta in _complete_metas(out):
        if has_rgb(meta) != rgb:
            raise HCMInputError(f"{out}: holds sequences {'without' if rgb else 'with'} RGB frames ({seq.name}); "
                                f"rerun {'with' if not rgb else 'without'} --no-rgb or use another --out")


def _check_motion_blur(out: Path, shutter: float) -> None:
    """A dataset's RGB is blurred with one shutter or not at all: the complete sequences already in ``out``
    must agree (their ``meta.json`` ``motion_blur``)."""
    for seq, meta in _complete_metas(out):
        blur = meta.get("motion_blur")
        was = float(blur["shutter"]) if isinstance(blur, dict) and "shutter" in blur else 0.0
        if was != shutter:
            raise HCMInputError(f"{out}: holds sequences rendered with motion blur {was:g} ({seq.name}); rerun with "
                                f"--motion-blur {was:g} or use another --out")


def _clean_leftovers(out: Path, names: set[str]) -> None:
    """Remove what killed runs left of ``names`` (temporary and trash folders)."""
    for p in out.iterdir():
        if p.is_dir() and p.name.startswith((".tmp-", ".trash-")):
            seq = p.name.split("-", 2)[1] if p.name.count("-") >= 2 else ""
            if seq in names:
                shutil.rmtree(p, ignore_errors=True)


def generate_dataset(config: GeneratorConfig, out: Path, *, n: int, options: GenerateOptions) -> int:
    """Make sequences ``0 … n-1`` (this shard's, and of those ``options.only``'s) into ``out``; returns the
    exit status."""
    check_out_folder(out, "the dataset")
    if config.motions != "builtin":
        motion_source(config)  # reads the folder: no usable motion, or a broken file, is told before a worker starts
    out.mkdir(parents=True, exist_ok=True)
    _check_config(out, config)
    k, shards = options.shard
    mine = [i for i in range(n) if i % shards == k and (options.only is None or i in options.only)]
    todo = []
    for i in mine:
        seq = out / sequence_name(i)
        if is_complete(seq, config.n_frames):
            continue
        if seq.exists():
            print(f"hcm-generate: {seq.name} is incomplete; making it again", file=sys.stderr)
        todo.append(i)
    quality = resolve_quality(options.quality)
    if todo:
        _check_quality(out, quality)
        _check_rgb(out, options.rgb)
        _check_motion_blur(out, options.motion_blur if options.rgb else 0.0)
        warm_body_cache(config.body_model)
    _clean_leftovers(out, {sequence_name(i) for i in todo})
    done_before = len(mine) - len(todo)
    print(f"hcm-generate: {len(todo)} sequences to make in {out}"
          + (f" ({done_before} already complete)" if done_before else "") + f", quality {quality}, "
          f"{config.width}x{config.height}, {config.n_frames} frames, "
          + (f"on the cluster of {options.scheduler}" if options.scheduler else f"{options.workers} worker(s)"))
    tasks = [{"config": config.to_dict(), "index": i, "out": str(out), "quality": quality,
              "samples": options.samples, "denoise": options.denoise, "usd": options.usd, "rgb": options.rgb,
              "motion_blur": options.motion_blur} for i in todo]
    start = time.perf_counter()
    errors = _make(tasks, config.n_frames, options) if tasks else []
    # What a lost process left of a sequence that another one then finished (a cluster reschedules it).
    _clean_leftovers(out, {sequence_name(i) for i in mine if is_complete(out / sequence_name(i), config.n_frames)})
    write_dataset_files(out, config)
    elapsed = time.perf_counter() - start
    print(f"hcm-generate: {len(todo) - len(errors)} made in {elapsed:.0f} s; dataset index: {out / 'index.json'}")
    for e in errors:
        print(f"hcm-generate: failed: {e}", file=sys.stderr)
    return 1 if errors else 0


def generate_from_spec(spec_path: Path, out: Path, options: GenerateOptions) -> int:
    """Render exactly the sequence ``spec_path`` describes into ``out/<name>``."""
    spec = read_spec(spec_path)
    spec_assets(spec)  # its user files found (or refused, exit 2) before a worker starts
    check_out_folder(out, "the dataset")
    out.mkdir(parents=True, exist_ok=True)
    quality = resolve_quality(options.quality)
    warm_body_cache(spec.body_model)
    task = {"spec_path": str(spec_path.resolve()), "index": spec.index, "out": str(out), "quality": quality,
            "samples": options.samples, "denoise": options.denoise, "usd": options.usd, "rgb": options.rgb,
            "motion_blur": options.motion_blur}
    errors = _make([task], spec.n_frames, options)
    write_dataset_files(out, _config_of_folder(out) or spec_config(spec, quality=quality, options=options))
    for e in errors:
        print(f"hcm-generate: failed: {e}", file=sys.stderr)
    return 1 if errors else 0


def _config_of_folder(out: Path) -> dict | None:
    """The generator config an existing ``index.json`` of ``out`` records (kept as it is), else ``None``."""
    if not (out / "index.json").is_file():
        return None
    data = load_json(out / "index.json")
    config = data.get("generator", {}).get("config") if isinstance(data, dict) else None
    if not isinstance(config, dict):
        raise FormatError(out / "index.json", "generator.config", "the configuration of the dataset", repr(config)[:80])
    return config


def spec_config(spec, *, quality: str, options: GenerateOptions) -> dict:
    """The generator config of a dataset that holds just ``spec``'s sequence, as ``index.json`` records
    one: its seed, size, rate and body model, its camera heuristic, its number of people, its scene
    family (or user scene file), its motions (``builtin``, or ``from spec`` where it names motion files)
    and ``hair`` (``garments``) where a person of it has a hair style (a modelled garment)."""
    scene = spec.scene if isinstance(spec.scene, dict) else {}
    builtin = all(p.motion_source.get("kind") != "file" for p in spec.people)
    hair = any(p.look.hair_style != "none" for p in spec.people)  # a spec of a --hair dataset
    garments = any(p.look.garment for p in spec.people)  # of a --garments dataset
    return GeneratorConfig(seed=spec.dataset_seed, n_frames=spec.n_frames, fps=spec.fps, width=spec.width,
                           height=spec.height, quality=quality, samples=options.samples, denoise=options.denoise,
                           body_model=spec.body_model, hair=hair, garments=garments).to_dict() | {
        "camera": spec.camera.get("heuristic", "random") if isinstance(spec.camera, dict) else "random",
        "people": [len(spec.people), len(spec.people)],
        "scenes": [scene.get("path") or scene.get("family") or "?"],
        "motions": "builtin" if builtin else "from spec",
    }


def write_dataset_files(out: Path, config: GeneratorConfig | dict) -> None:
    """``index.json`` and ``DATASHEET.md`` from every complete sequence in ``out``; ``config`` is the
    dataset's (or, as recorded in an index, its dict)."""
    from generator.datasheet import write_datasheet
    from hcm.io.dataset import write_index

    metas = []
    for seq in sorted(p for p in out.iterdir() if p.is_dir() and p.name.startswith("seq_")):
        if is_complete(seq):
            metas.append(load_json(seq / "meta.json"))
    entries = [{"name": m["name"], "seed": m["seed"], "scene": m["scene"], "scene_family": m["scene_family"],
                "camera": m["camera"]["heuristic"], "n_people": len(m["people"]), "n_frames": m["n_frames"]}
               for m in metas]
    write_index(out, sequences=entries, generator={"name": "hcm-bench", "version": GENERATOR_VERSION,
                                                   "schema": SCHEMA_VERSION,
                                                   "config": config if isinstance(config, dict) else config.to_dict()})
    write_datasheet(out, config, metas)
