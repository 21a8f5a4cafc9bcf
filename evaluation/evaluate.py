"""Scoring predictions against a dataset: per person, per sequence, pooled, with CIs and breakdowns.

Per-item errors (mostly per frame) are pooled over all matched people and sequences, then
averaged, so long sequences weigh more (docs/metrics.md). For each sequence and metric the sum and
count of its items are kept, which makes the pooled mean of any subset of sequences (a
breakdown, a bootstrap resample) exact and cheap.
"""

from __future__ import annotations

import multiprocessing as mp
import os
from collections.abc import Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from evaluation.matching import DEFAULT_MIN_IOU, match_tracks, shared_frames
from evaluation.metrics import (
    ALIGNMENT,
    ALL_METRICS,
    CAMERA_METRICS,
    HUMAN_METRICS,
    UNITS,
    camera_is_static,
    camera_metrics,
    human_metrics,
)
from hcm.errors import FormatError, HCMInputError, seed_problem
from hcm.io.dataset import Dataset, SequenceGT, read_sequence
from hcm.io.predictions import SequencePrediction, read_prediction
from hcm.io.validate import missing_file, missing_folder

DEFAULT_BREAKDOWNS = ("camera.heuristic", "n_people", "occlusion")
#: The people.npz arrays the evaluator needs (the rest is hcm-check's business).
EVAL_PERSON_KEYS = ("frames", "bbox", "joints_world", "contacts", "visible_fraction")
#: Occlusion levels from the mean occluded share (1 - visible fraction) of a sequence's people.
OCCLUSION_LEVELS = ((0.1, "low"), (0.3, "medium"), (float("inf"), "high"))


@dataclass
class PersonResult:
    sequence: str
    person: int
    track_id: int
    iou: float
    n_frames: int
    coverage: float
    errors: dict[str, np.ndarray]


@dataclass
class SequenceResult:
    name: str
    meta: dict[str, Any]
    people: list[PersonResult] = field(default_factory=list)
    camera_errors: dict[str, np.ndarray] | None = None
    camera_static: bool = False
    matched: int = 0
    missed: list[int] = field(default_factory=list)
    spurious: list[int] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    #: breakdown field → this sequence's value (computed where the ground truth is at hand)
    breakdown: dict[str, str] = field(default_factory=dict)

    def sums_counts(self) -> dict[str, tuple[float, int]]:
        """Per metric, the sum and number of its pooled items in this sequence."""
        out: dict[str, tuple[float, int]] = {}
        for m in HUMAN_METRICS:
            vals = [p.errors[m] for p in self.people]
            out[m] = (float(sum(v.sum() for v in vals)), int(sum(v.size for v in vals)))
        for m in CAMERA_METRICS:
            v = self.camera_errors[m] if self.camera_errors is not None else np.zeros(0)
            out[m] = (float(v.sum()), int(v.size))
        return out


def occlusion_level(seq: SequenceGT) -> str:
    """``low``/``medium``/``high`` from ``meta['occlusion']`` or from the people's visible fractions."""
    if isinstance(seq.meta.get("occlusion"), str):
        return seq.meta["occlusion"]
    vf = np.concatenate([p.visible_fraction for p in seq.people]) if seq.people else np.ones(1)
    occluded = float(np.mean(1.0 - vf))
    return next(name for limit, name in OCCLUSION_LEVELS if occluded < limit)


def breakdown_value(seq: SequenceGT, field_name: str) -> str:
    """The value of a breakdown field for a sequence: ``n_people``, ``occlusion`` or a dotted
    path into ``meta.json`` (``camera.heuristic``)."""
    if field_name == "n_people":
        return str(len(seq.people))
    if field_name == "occlusion":
        return occlusion_level(seq)
    value: Any = seq.meta
    for part in field_name.split("."):
        if not isinstance(value, dict) or part not in value:
            return "n/a"
        value = value[part]
    return str(value)


def evaluate_sequence(gt: SequenceGT, pred: SequencePrediction, *, chunk: int = 100,
                      min_iou: float = DEFAULT_MIN_IOU,
                      breakdown_fields: Iterable[str] = DEFAULT_BREAKDOWNS) -> SequenceResult:
    """Match tracks, then compute every metric of docs/metrics.md for one sequence."""
    result = SequenceResult(name=gt.name, meta=gt.meta,
                            breakdown={f: breakdown_value(gt, f) for f in breakdown_fields})
    matching = match_tracks(
        [t.frames for t in pred.tracks], [t.bbox for t in pred.tracks],
        [p.frames for p in gt.people], [p.bbox for p in gt.people],
        gt_person=[t.gt_person for t in pred.tracks], min_iou=min_iou,
    )
    result.matched, result.missed, result.spurious = len(matching.pairs), matching.missed, matching.spurious
    for k, p, iou in matching.pairs:
        track, person = pred.tracks[k], gt.people[p]
        frames, it, ip = shared_frames(track.frames, person.frames)
        if len(frames) == 0:
            result.notes.append(f"track {track.track_id} names person {p} but shares no frame with it")
            continue
        errors = human_metrics(track.joints_world[it], person.joints_world[ip], frames,
                               person.contacts[ip], chunk=chunk)
        result.people.append(PersonResult(gt.name, p, track.track_id, iou, len(frames),
                                          len(frames) / len(person.frames), errors))
    if pred.has_camera:
        gt_c = gt.camera.centers
        result.camera_static = camera_is_static(gt_c)
        result.camera_errors = camera_metrics(pred.camera.centers, gt_c)
        if result.camera_static:
            result.notes.append("static ground-truth camera: ATE and ATE-S use a translation-only alignment")
    else:
        result.notes.append("prediction has no camera: scored for humans only")
    return result


def pooled_from_sums(sums_counts: Iterable[dict[str, tuple[float, int]]]) -> dict[str, float | None]:
    """Pooled mean of every metric from per-sequence ``(sum, count)`` pairs (:meth:`SequenceResult.sums_counts`,
    or a benchmark ledger's copy of them); ``None`` where no item exists."""
    totals = {m: [0.0, 0] for m in ALL_METRICS}
    for sc in sums_counts:
        for m, (s, n) in sc.items():
            totals[m][0] += s
            totals[m][1] += n
    return {m: (s / n if n else None) for m, (s, n) in totals.items()}


def pooled_means(results: Sequence[SequenceResult]) -> dict[str, float | None]:
    """Pooled mean of every metric over sequences; ``None`` where no item exists."""
    return pooled_from_sums(r.sums_counts() for r in results)


def bootstrap_ci(results: Sequence[SequenceResult], *, rng: np.random.Generator, n_resamples: int = 1000,
                 level: float = 0.95) -> dict[str, list[float] | None]:
    """Percentile bootstrap CI of each pooled metric, resampling sequences with replacement."""
    S = len(results)
    if S == 0:
        return {m: None for m in ALL_METRICS}
    sc = [r.sums_counts() for r in results]
    weights = rng.multinomial(S, np.full(S, 1.0 / S), size=n_resamples).astype(np.float64)  # (B, S)
    out: dict[str, list[float] | None] = {}
    lo, hi = 100 * (1 - level) / 2, 100 * (1 + level) / 2
    for m in ALL_METRICS:
        sums = np.array([c[m][0] for c in sc])
        counts = np.array([c[m][1] for c in sc], dtype=np.float64)
        if counts.sum() == 0:
            out[m] = None
            continue
        num, den = weights @ sums, weights @ counts
        est = num[den > 0] / den[den > 0]
        out[m] = [float(np.percentile(est, lo)), float(np.percentile(est, hi))]
    return out


@dataclass
class EvaluationReport:
    """Everything ``hcm-eval`` reports; :meth:`to_dict` is the results.json content."""

    sequences: list[SequenceResult]
    breakdown_fields: tuple[str, ...]
    config: dict[str, Any]
    skipped: list[str] = field(default_factory=list)
    ci: dict[str, list[float] | None] = field(default_factory=dict)

    @property
    def overall(self) -> dict[str, float | None]:
        return pooled_means(self.sequences)

    def breakdowns(self) -> dict[str, dict[str, dict[str, Any]]]:
        out: dict[str, dict[str, dict[str, Any]]] = {}
        for f in self.breakdown_fields:
            groups: dict[str, list[SequenceResult]] = {}
            for r in self.sequences:
                groups.setdefault(r.breakdown[f], []).append(r)
            out[f] = {v: {"n_sequences": len(rs), "metrics": pooled_means(rs)} for v, rs in sorted(groups.items())}
        return out

    def to_dict(self) -> dict[str, Any]:
        def mean(v: np.ndarray) -> float | None:
            return float(v.mean()) if v.size else None

        per_sequence = {}
        for r in self.sequences:
            per_sequence[r.name] = {
                "metrics": pooled_means([r]),
                "matched": r.matched,
                "missed_people": r.missed,
                "spurious_tracks": r.spurious,
                "camera_static": r.camera_static,
                "has_camera": r.camera_errors is not None,
                "notes": r.notes,
            }
        per_person = [
            {"sequence": p.sequence, "person": p.person, "track_id": p.track_id, "iou": p.iou,
             "n_frames": p.n_frames, "coverage": p.coverage,
             "metrics": {m: mean(p.errors[m]) for m in HUMAN_METRICS}}
            for r in self.sequences for p in r.people
        ]
        return {
            "overall": self.overall,
            "overall_ci95": self.ci,
            "units": UNITS,
            "alignment": ALIGNMENT,
            "counts": {
                "sequences": len(self.sequences),
                "matched_tracks": sum(r.matched for r in self.sequences),
                "missed_people": sum(len(r.missed) for r in self.sequences),
                "spurious_tracks": sum(len(r.spurious) for r in self.sequences),
                "sequences_without_camera": sum(r.camera_errors is None for r in self.sequences),
                "static_camera_sequences": sum(r.camera_static for r in self.sequences),
            },
            "per_sequence": per_sequence,
            "per_person": per_person,
            "breakdowns": self.breakdowns(),
            "skipped": self.skipped,
            "config": self.config,
        }


class EvaluationInputError(HCMInputError):
    """One or more problems with the inputs; ``problems`` holds one line each."""

    def __init__(self, problems: list[str]):
        self.problems = problems
        super().__init__("\n".join(problems))

    def __reduce__(self):  # pickled with its list of problems, not the joined message
        return (type(self), (list(self.problems),))


def _prediction_files(pred_dir: Path) -> dict[str, Path]:
    """The ``*.npz`` of the folder itself: a run's ``method.json``, ``logs/`` and variant sub-folders
    (``stage1/``, scored on their own) are not predictions of this folder."""
    if not pred_dir.is_dir():
        raise EvaluationInputError([f"{pred_dir}: expected a folder of seq_XXXXX.npz predictions, got {missing_folder(pred_dir)}"])
    return {p.stem: p for p in sorted(pred_dir.glob("*.npz")) if p.is_file()}


def method_label(pred_dir: str | Path) -> dict[str, str]:
    """``method`` and, for a variant folder (``PRED/stage2``), ``stage`` from ``PRED/method.json``, for the
    results and the leaderboard's rows; empty without a readable record (a method's own folder)."""
    import json

    path = Path(pred_dir) / "method.json"
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    if not isinstance(record, dict):
        return {}
    out = {}
    if isinstance(record.get("method"), str):
        out["method"] = record["method"]
    if isinstance(record.get("variant"), str):
        out["stage"] = record["variant"]
    return out


def recorded_dataset(pred_dir: str | Path) -> Path:
    """The dataset a predictions folder was made from: ``PRED/method.json``'s ``dataset`` (written by
    ``hcm-baseline`` from ``OBS/observations.json``). A missing or bad record is a :class:`FormatError`."""
    from hcm.io.validate import load_json

    pred_dir = Path(pred_dir)
    if not pred_dir.is_dir():
        raise FormatError(pred_dir, None, "a folder of seq_XXXXX.npz predictions", missing_folder(pred_dir))
    path = pred_dir / "method.json"
    if not path.is_file():
        raise FormatError(path, None, "the run record hcm-baseline writes (or pass --gt DATASET)", missing_file(path))
    record = load_json(path)
    if not isinstance(record, dict):
        raise FormatError(path, None, "a JSON object", type(record).__name__)
    if "dataset" not in record:
        raise FormatError(path, "dataset", "the dataset the observations came from (or pass --gt DATASET)", "missing")
    dataset = record["dataset"]
    if not isinstance(dataset, str) or not dataset:
        raise FormatError(path, "dataset", "the dataset folder the observations came from (or pass --gt DATASET)",
                          f"{dataset!r} (observations without hcm-perceive's observations.json)")
    if not (Path(dataset) / "index.json").is_file():
        raise FormatError(path, "dataset", "an existing dataset folder with index.json (or pass --gt DATASET)",
                          f"{dataset}: no such dataset")
    return Path(dataset)


def _score_sequence(job: tuple[str, Path, Path, int, float, tuple[str, ...]]) -> SequenceResult | str:
    """Read, validate and score one sequence; a problem comes back as its one-line message."""
    name, seq_dir, pred_path, chunk, min_iou, breakdown_fields = job
    try:
        gt = read_sequence(seq_dir, person_keys=EVAL_PERSON_KEYS)
        pred = read_prediction(pred_path, n_frames=gt.n_frames, n_people=len(gt.people))
    except FormatError as exc:
        return str(exc)
    return evaluate_sequence(gt, pred, chunk=chunk, min_iou=min_iou, breakdown_fields=breakdown_fields)


def available_cpus() -> int:
    """CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def evaluate(
    pred_dir: str | Path,
    gt_root: str | Path,
    *,
    chunk: int = 100,
    min_iou: float = DEFAULT_MIN_IOU,
    strict: bool = True,
    breakdown_fields: Iterable[str] = DEFAULT_BREAKDOWNS,
    n_bootstrap: int = 1000,
    seed: int = 0,
    sequences: Iterable[str] | None = None,
    workers: int = 1,
) -> EvaluationReport:
    """Score the predictions folder ``pred_dir`` against the dataset ``gt_root``.

    Every problem with the inputs is collected; with ``strict`` any problem raises
    :class:`EvaluationInputError` listing them all, otherwise the affected sequences are skipped
    and listed in ``report.skipped`` (unless every one is: then it raises, as nothing was scored). ``workers > 1`` scores sequences in that many forked
    processes (the results do not depend on it); keep 1 in a process that has started
    threads of its own (e.g. torch), which do not survive a fork.
    """
    if chunk < 2:
        raise EvaluationInputError([f"--chunk: expected at least 2 frames, got {chunk}"])
    if workers < 1:
        raise EvaluationInputError([f"--workers: expected at least 1, got {workers}"])
    if n_bootstrap < 1:
        raise EvaluationInputError([f"--bootstrap: expected at least 1 resample, got {n_bootstrap}"])
    if not 0.0 < min_iou <= 1.0:  # NaN fails too: no track could ever match
        raise EvaluationInputError([f"--min-iou: expected a box IoU in (0, 1], got {min_iou}"])
    if (bad := seed_problem(seed)) is not None:
        raise EvaluationInputError([bad])
    pred_dir = Path(pred_dir)
    try:
        dataset = Dataset(gt_root)
    except FormatError as exc:
        raise EvaluationInputError([str(exc)]) from None
    files = _prediction_files(pred_dir)
    names = list(sequences) if sequences is not None else dataset.sequence_names
    breakdown_fields = tuple(breakdown_fields)
    problems: list[str] = []
    index_path = dataset.root / "index.json"
    for stem in sorted(set(files) - set(dataset.sequence_names)):
        if (dataset.root / stem / "meta.json").is_file():  # the dataset has it; its index does not list it
            problems.append(f"{index_path}: key 'sequences': expected every sequence folder of the dataset, "
                            f"got none for {stem!r} (its folder exists)")
        else:
            problems.append(f"{files[stem]}: expected a sequence of the ground truth {dataset.root}, got unknown sequence {stem!r}")
    jobs = []
    for name in names:
        if name not in dataset.sequence_names:
            problems.append(f"{index_path}: expected a sequence named {name!r}, got none")
        elif not (dataset.root / name).is_dir():
            # A broken index is the dataset's fault, not the predictions': name the index, not PRED.
            problems.append(f"{index_path}: key 'sequences': expected a folder for every sequence listed, "
                            f"got {missing_folder(dataset.root / name)} for {name!r}")
        elif name not in files:
            problems.append(f"{pred_dir / (name + '.npz')}: expected a prediction for sequence {name!r}, got no such file")
        else:
            jobs.append((name, dataset.root / name, files[name], chunk, min_iou, breakdown_fields))
    if workers > 1 and len(jobs) > 1:
        with ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=mp.get_context("fork")) as pool:
            outcomes = list(pool.map(_score_sequence, jobs))
    else:
        outcomes = [_score_sequence(job) for job in jobs]
    results = [o for o in outcomes if isinstance(o, SequenceResult)]
    problems += [o for o in outcomes if isinstance(o, str)]
    if problems and (strict or not results):  # --no-strict with every sequence skipped: nothing was scored
        raise EvaluationInputError(problems)
    config = {"chunk": chunk, "min_iou": min_iou, "strict": strict, "n_bootstrap": n_bootstrap, "seed": seed,
              # Absolute: a board reads these folders from wherever it is built (docs/leaderboard.md).
              "gt": str(dataset.root.resolve()), "predictions": str(pred_dir.resolve())}
    report = EvaluationReport(results, breakdown_fields, config, skipped=problems)
    report.ci = bootstrap_ci(results, rng=np.random.default_rng(seed), n_resamples=n_bootstrap)
    return report
