"""Where PACE's camera scale goes, one term and one variable at a time, and how far the people walk after
each stage (a diagnosis of ATE-S's miss: it reads the ground truth, which PACE never does).

    python benchmarks/pace_trace.py DATASET --work DIR [--sequence seq_00003] [--noise paper|zero]
                                    [--exact keypoints,bodies,tracks,slam_rotation,...] [--seed 0] [--steps 500]
                                    [--trace 1,2,3] [--threads N]

The sequence is perceived once into ``DIR/obs_NOISE`` as benchmarks/pace.py perceives it (``zero``: exact
detections and a drift-free SLAM that keeps only its unknown unit, the ground-truth input of the
diagnosis; ``--exact``: the preset with one group of its errors taken away, the others drawn as
before, since every group has its own random stream: ``keypoints`` the 2D detector, ``bodies`` the
per-frame bodies and shapes, ``tracks`` the boxes and identities, ``slam_rotation`` the SLAM's rotation
drift, ``slam_translation`` its position drift and jitter, ``slam_map`` its points' noise; the SLAM's
unknown unit is kept), and PACE is built from those observations alone, with the shipped
prior and the paper's plan (``baselines/pace/config.py``). Printed:

1. **The plan as configured:** after the initial placement and after each stage, the camera scale s,
   its ratio to the true scale (the Sim(3) scale of the SLAM centres onto the true ones,
   benchmarks/pace_scale.py), ATE-S (mm, no scale correction), W-MPJPE (mm), and the people's walk: the
   horizontal path of each matched track's pelvis over the frames it shares with its person, sampled
   every ``pace_scale.WALK_EVERY`` frames so the mocap's sway does not count as walking, summed over
   tracks, in metres and as a share of the true people's walk over the same frames.
2. **One change at a time** (``--trace``, stages 1-4): each traced stage run again from the state the
   plan left before it, once as configured and once per change: each of its terms but E_2D left out
   (λ = 0), then only E_2D and E_β, then each of its variable groups held. The same five figures per
   row; a change that leaves s where "as configured" takes it is not what moves it.

Every row is one Adam run of the stage's steps (``--steps``, the paper's 500), so a one-person sequence
(the default, seq_00003: an arc) takes minutes and one of eight people an hour. The same inputs give the
same digits (fixed thread count; docs/pace.md, "Where the scale goes, traced on the shipped prior").
"""

from __future__ import annotations

import argparse
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))  # benchmarks/pace.py, pace_scale.py


@dataclass(frozen=True)
class Figures:
    """One solution's figures against the ground truth."""

    scale: float
    scale_ratio: float | None
    ate_s: float | None
    w_mpjpe: float | None
    walk_m: float
    walk_ratio: float | None


def figures(model, obs, gt, truth: float | None) -> Figures:
    """The current solution of ``model`` scored against ``gt`` (the sequence's ground truth)."""
    from baselines.pace.optimize import camera_transform_report, snapshot
    from evaluation.evaluate import evaluate_sequence, pooled_from_sums
    from pace_scale import walks

    pred = snapshot(model, obs.tracks)
    result = evaluate_sequence(gt, pred)
    pooled = pooled_from_sums([result.sums_counts()])
    s = camera_transform_report(model)["scale"]
    walked, true = walks(gt, pred, result)
    return Figures(s, None if truth is None else s / truth, pooled["ATE-S"], pooled["W-MPJPE"], walked,
                   walked / true if true > 0 else None)


def changes(stage) -> list[tuple[str, object]]:
    """``(label, stage)`` for the stage as configured and each one-at-a-time change of it."""
    rows = [("as configured", stage)]
    for t in stage.terms:
        if t != "2d":
            rows.append((f"without E_{t}", replace(stage, terms=tuple(x for x in stage.terms if x != t))))
    data_only = tuple(t for t in stage.terms if t in ("2d", "beta"))
    if set(data_only) != set(stage.terms) and len(stage.terms) - len(data_only) > 1:
        rows.append(("E_2D and E_beta only", replace(stage, terms=data_only)))
    for g in stage.variables:
        rest = tuple(v for v in stage.variables if v != g)
        if rest:
            rows.append((f"{g} held", replace(stage, variables=rest)))
    return rows


#: The error magnitudes and probabilities of each group of a noise preset (baselines/perception/noise.py)
#: that ``--exact`` sets to zero. The SLAM's unit is a gauge, not an error, and stays.
EXACT_GROUPS = {
    "keypoints": ("kp_rel", "kp_floor_px", "kp_outlier_p", "kp_drop_occluded_p"),
    "bodies": ("pose_lowpass", "pose_white", "root_lowpass", "root_white", "depth_rel", "shape_std", "shape_white"),
    "tracks": ("box_jitter_rel", "fragment_p", "switch_p"),
    "slam_rotation": ("slam_rot_step",),
    "slam_translation": ("slam_trans_step", "slam_trans_motion", "slam_jitter"),
    "slam_map": ("slam_point_std", "slam_obs_px"),
}


def trace_preset(noise: str, exact: list[str]):
    """The perception preset of ``--noise`` (``zero``: every error away) with the ``exact`` groups' errors
    away; named ``NOISE`` or ``NOISE-exact-GROUP+GROUP`` (its observations' folder)."""
    from pace import noise_preset

    preset = noise_preset(noise)
    if not exact:
        return preset
    return replace(preset, name=f"{preset.name}-exact-{'+'.join(exact)}",
                   **{k: 0.0 for g in exact for k in EXACT_GROUPS[g]})


def _fmt(v: float | None, digits: int = 1) -> str:
    return "—" if v is None else f"{v:.{digits}f}"


def _row(label: str, f: Figures) -> str:
    return (f"| {label} | {f.scale:.3f} | {_fmt(f.scale_ratio, 2)} | {_fmt(f.ate_s)} | {_fmt(f.w_mpjpe)} | "
            f"{f.walk_m:.2f} | {_fmt(f.walk_ratio, 2)} |")


HEADER = ("| {what} | s | s / true s | ATE-S | W-MPJPE | walk (m) | walk / true |\n"
          "|---|---:|---:|---:|---:|---:|---:|")


def print_figures(title: str, what: str, rows: list[tuple[str, Figures]]) -> None:
    """A table of :class:`Figures`, one row per ``(label, figures)``, under ``title``."""
    print(f"{title}\n")
    print(HEADER.format(what=what))
    for label, f in rows:
        print(_row(label, f))
    sys.stdout.flush()  # a long trace's tables show as they are done


def traced_sequence(args: argparse.Namespace, exact: list[str], *, who: str):
    """The sequence ``args.sequence`` of ``args.dataset``, perceived into ``args.work/obs_PRESET`` unless
    it is there (benchmarks/pace.py's folder for the same preset): ``(preset, observations, ground truth,
    the camera's path length (m), the true scale or None)``."""
    from baselines.perception.perceive import perceive_dataset
    from hcm.errors import HCMInputError
    from hcm.io.dataset import Dataset
    from hcm.io.observations import read_observations
    from pace_scale import MIN_PATH_M, true_scale

    ds = Dataset(args.dataset)
    if args.sequence not in ds.sequence_names:
        raise HCMInputError(f"--sequence: {args.dataset} has no sequence {args.sequence!r} "
                            f"(it has {', '.join(ds.sequence_names[:3])}{' …' if len(ds.sequence_names) > 3 else ''})")
    preset = trace_preset(args.noise, exact)
    obs_dir = args.work / f"obs_{preset.name}"
    if not (obs_dir / args.sequence / "tracks.npz").is_file():
        perceive_dataset(args.dataset, obs_dir, noise=preset, seed=args.seed, sequences=[args.sequence])
    obs = read_observations(obs_dir / args.sequence)
    if obs.slam is None:
        raise HCMInputError(f"{obs_dir / args.sequence}: no slam.npz; {who} needs the SLAM cameras")
    gt = ds.sequence(args.sequence)
    centres = gt.camera.centers
    path = float(np.linalg.norm(np.diff(centres, axis=0), axis=1).sum())
    return preset, obs, gt, path, true_scale(obs.slam.t_wc, centres) if path >= MIN_PATH_M else None


def described(args: argparse.Namespace, preset, obs, gt, path: float, truth: float | None) -> str:
    """The traced sequence in words, for the report's first line (:func:`traced_sequence`'s values)."""
    return (f"{args.sequence} of {args.dataset}: camera {gt.meta['camera']['heuristic']}, path {path:.2f} m, "
            f"{len(gt.people)} people, {len(obs.tracks)} tracks; noise {preset.name}, seed {args.seed}; true s "
            f"{_fmt(truth, 3)}")


def trace_parser(doc: str, *, sequence: str) -> argparse.ArgumentParser:
    """The arguments a trace of one sequence shares (the dataset, the work folder, the sequence, the
    perception, the threads); the script adds its own."""
    ap = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dataset", type=Path)
    ap.add_argument("--work", type=Path, required=True, help="observations (a benchmarks/pace.py work folder may be reused)")
    ap.add_argument("--sequence", default=sequence)
    ap.add_argument("--noise", default="paper", help="a perception preset, or 'zero' (exact inputs)")
    ap.add_argument("--exact", default="", help=f"error groups taken away from the preset, among {','.join(EXACT_GROUPS)}")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's)")
    return ap


def comma_list(ap: argparse.ArgumentParser, flag: str, text: str, allowed, what: str = "") -> list[str]:
    """The comma-separated names of ``text`` in ``allowed``'s order; one not in ``allowed`` is a usage
    error (exit 2) naming ``flag``."""
    given = {x.strip() for x in text.split(",") if x.strip()}
    bad = sorted(given - set(allowed))
    if bad:
        ap.error(f"{flag}: expected {what}among {','.join(allowed)}, got {bad[0]!r}")
    return [x for x in allowed if x in given]


@contextmanager
def progress_bar(first: str, total: int):
    """A rich progress bar of ``total`` optimiser steps (the stage, the loss, elapsed time and ETA); yields
    the optimisers' ``progress(name, step, steps, loss)`` callback, which advances it one step."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    columns = (TextColumn("{task.description}"), BarColumn(), TextColumn("loss {task.fields[loss]}"),
               TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn())
    with Progress(*columns, transient=True) as bar:
        task = bar.add_task(first, total=total, loss="—")

        def progress(name: str, step: int, steps: int, loss: float) -> None:
            bar.update(task, advance=1, description=name, loss=f"{loss:.4g}")

        yield progress


def main() -> None:
    ap = trace_parser(__doc__, sequence="seq_00003")
    ap.add_argument("--steps", type=int, default=500, help="Adam steps of every stage and every traced row")
    ap.add_argument("--trace", default="1,2,3", help="the stages run again one change at a time (1-4)")
    args = ap.parse_args()
    try:
        trace = sorted({int(x) for x in args.trace.split(",") if x.strip()})
    except ValueError:
        ap.error(f"--trace: expected stage numbers such as 1,2,3, got {args.trace!r}")
    if any(not 1 <= k <= 4 for k in trace):
        ap.error(f"--trace: expected stage numbers in 1..4, got {args.trace!r}")
    exact = comma_list(ap, "--exact", args.exact, EXACT_GROUPS, "groups ")
    from hcm.errors import HCMInputError

    try:
        run(args, trace, exact)
    except HCMInputError as e:  # a dataset, sequence or observation that is not what it should be
        print(f"pace_trace.py: {e}", file=sys.stderr)
        raise SystemExit(2) from None


def run(args: argparse.Namespace, trace: list[int], exact: list[str]) -> None:
    import torch

    from baselines.pace.config import PaceConfig
    from baselines.pace.method import optimiser_parts
    from baselines.pace.model import PaceModel
    from baselines.pace.optimize import restore, run_stage, state
    from baselines.pace.problem import build_problem

    if args.threads:
        torch.set_num_threads(args.threads)
    preset, obs, gt, path, truth = traced_sequence(args, exact, who="PACE")

    cfg = PaceConfig().with_steps(args.steps)
    stages = cfg.stages
    t0 = time.perf_counter()
    dtype, prior, body = optimiser_parts(obs, prior_weights=None, dtype="float32", device="cpu")
    model = PaceModel(build_problem(obs, prior, body, cfg, dtype=dtype), prior, body, cfg)
    planned = [changes(stages[k - 1]) for k in trace]
    total = args.steps * (len(stages) + sum(len(rows) for rows in planned))
    print(f"{described(args, preset, obs, gt, path, truth)}; {args.steps} steps a stage, "
          f"{torch.get_num_threads()} torch threads\n")

    with progress_bar("stage1", total) as progress:
        plan = [("initial placement", figures(model, obs, gt, truth))]
        before = {1: state(model)}
        for i, stage in enumerate(stages):
            run_stage(model, stage, progress=progress)
            plan.append((stage.name, figures(model, obs, gt, truth)))
            before[i + 2] = state(model)
        traced = {}
        for k, rows in zip(trace, planned):
            out = []
            for label, stage in rows:
                restore(model, before[k])
                run_stage(model, stage, progress=progress)
                out.append((label, figures(model, obs, gt, truth)))
            traced[k] = out

    print_figures("the paper's plan, as configured", "after", plan)
    for k in trace:
        start = plan[k - 1]
        print_figures(f"\nstage {k} again from the state before it ({start[0]}: s {start[1].scale:.3f}, ATE-S "
                      f"{_fmt(start[1].ate_s)}, walk {start[1].walk_m:.2f} m), one change at a time",
                      f"stage {k}", traced[k])
    print(f"\n{time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
