"""Calibration of the simulated perception presets: the direct baseline ("HybrIK + SLAM") on generated
datasets, per noise preset, against the paper's "HybrIK + SLAM" row on all eight columns.

    python benchmarks/calibrate_perception.py DATASET [DATASET ...] [--tolerance 0.15 0.25]
        [--presets paper low high] [--metric-slam] [--colmap] [--seed 0] [--work DIR]

For each dataset and preset: ``hcm-perceive`` (simulated SLAM) → ``hcm-baseline direct`` → ``hcm-eval``,
printed as one markdown table per dataset with the paper's row first; for ``paper``, the ratio of each
column to the paper's figure against that dataset's tolerance (the first dataset is the one the preset was
tuned on, ±15%; a second one, not used for tuning, ±25%), and the spread over the sequences (min, median,
max of each column, and the table of every sequence). ``--metric-slam`` adds the diagnosis row ``paper,
metric SLAM``: the same noise with the SLAM's unit set to one metre (``slam_scale_log_std = 0``), which
shows what the scale gauge alone does to each column (docs/perception.md). ``--colmap`` adds the COLMAP row: the same direct
baseline on ``--slam colmap`` cameras (``paper`` noise on the people), the sequences where COLMAP made no
model counted and named and left out of that row (its per-sequence table printed too). With ``--work`` everything is kept there and a rerun
reuses the observations already written (COLMAP's take minutes a sequence).

Last, the SLAM's rotation drift of every row's observations (:func:`rotation_drift`: the angle between
each registered frame's rotation relative to the first registered frame and the true relative rotation;
per sequence its largest and its last value, then their median over the sequences), which no column of
the paper's table measures: the optimisers keep the SLAM's rotations (PACE in its stages 1-3,
SLAHMR-style throughout), so a drift larger than a real SLAM's moves their people and their scale
(docs/perception.md, "SLAM rotation drift").
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

from evaluation.paper import COLUMNS, paper_row

PAPER_ROW = paper_row("direct")


def _fmt(v) -> str:
    return "—" if v is None else f"{v:.1f}"


def perceive(dataset: Path, obs: Path, *, noise, seed: int, slam: str) -> None:
    """``hcm-perceive`` into ``obs`` (``noise`` a preset name or a NoisePreset), skipping the sequences
    already there; observations of another preset, its parameters included, seed or SLAM are refused."""
    from rich.progress import Progress

    from baselines.perception.noise import get_preset
    from baselines.perception.perceive import perceive_dataset
    from hcm.io.dataset import Dataset

    preset = get_preset(noise)
    names = Dataset(dataset).sequence_names
    record = obs / "observations.json"
    if record.exists():
        r = json.loads(record.read_text())
        if (r.get("noise"), _used_params(r.get("noise_params"), slam), r.get("seed"), r.get("slam")) != \
                (preset.name, _used_params(preset.to_dict(), slam), seed, slam):
            raise SystemExit(f"{obs}: holds observations of another run ({r.get('noise')} with its parameters then, "
                             f"seed {r.get('seed')}, {r.get('slam')}); remove it or use another --work")
    todo = [n for n in names if not (obs / n / "meta.json").exists()]
    if not todo:
        return
    with Progress(*Progress.get_default_columns()) as bar:
        task = bar.add_task(f"perceive {preset.name}/{slam}", total=len(todo))
        perceive_dataset(dataset, obs, noise=preset, seed=seed, slam=slam, sequences=todo,
                         progress=lambda name, _obs: bar.advance(task))


def _used_params(params: dict | None, slam: str) -> dict | None:
    """The preset parameters that made observations of ``slam``: COLMAP's cameras do not use the
    simulated SLAM's (``slam_*``), so a change of those (the rotation drift's recalibration) keeps
    COLMAP observations, which take hours to make again, valid."""
    if params is None or slam != "colmap":
        return params
    return {k: v for k, v in params.items() if not k.startswith("slam_")}


def score(dataset: Path, work: Path, *, preset, seed: int, slam: str = "simulated"):
    """Direct on the preset's observations (a preset name or a NoisePreset); the evaluation report and the
    sequences left out (no SLAM)."""
    from baselines.runner import get_method, run_method
    from evaluation.evaluate import evaluate

    from baselines.perception.noise import get_preset

    name = get_preset(preset).name
    tag = name if slam == "simulated" else f"{name}_{slam}"
    obs, pred = work / f"obs_{tag}", work / f"pred_{tag}"
    perceive(dataset, obs, noise=preset, seed=seed, slam=slam)
    names = sorted(p.name for p in obs.iterdir() if p.is_dir() and p.name.startswith("seq_"))
    with_slam = [n for n in names if (obs / n / "slam.npz").exists()]
    failed = [n for n in names if n not in with_slam]
    run_method(get_method("direct"), obs, pred, options=None, force=True, seed=seed, progress=False,
               sequences=with_slam)
    return evaluate(pred, dataset, n_bootstrap=10, seed=seed, sequences=with_slam), failed


def print_table(title: str, rows: dict[str, dict], tolerance: float | None) -> None:
    print(f"\n{title}\n")
    print("| preset | " + " | ".join(COLUMNS) + " |")
    print("|---|" + "---|" * len(COLUMNS))
    print("| paper's row (HybrIK + SLAM) | " + " | ".join(_fmt(PAPER_ROW[c]) for c in COLUMNS) + " |")
    for name, r in rows.items():
        print(f"| `{name}` | " + " | ".join(_fmt(r.get(c)) for c in COLUMNS) + " |")
    if tolerance is not None and "paper" in rows:
        ratios = {c: rows["paper"][c] / PAPER_ROW[c] if rows["paper"].get(c) is not None else None for c in COLUMNS}
        print("| `paper` / paper's row | " + " | ".join("—" if v is None else f"{v:.3f}" for v in ratios.values())
              + " |")
        print()
        for c, v in ratios.items():
            verdict = "—" if v is None else ("within" if abs(v - 1) <= tolerance else "OUTSIDE")
            print(f"paper preset {c}: {_fmt(rows['paper'].get(c))} against {PAPER_ROW[c]:.1f} "
                  f"({'—' if v is None else f'{v - 1:+.1%}'}; {verdict} ±{tolerance:.0%})")


def print_colmap_units(obs: Path) -> None:
    """How deep COLMAP's own unit made each model's first frames (the inverse of ``meta.json``'s
    ``slam.unit_scale``, the factor :func:`baselines.perception.slam_colmap.monocular_unit` applied)."""
    depths = {}
    for meta_file in sorted(obs.glob("seq_*/meta.json")):
        scale = json.loads(meta_file.read_text())["slam"].get("unit_scale")
        if scale:
            depths[meta_file.parent.name] = 1.0 / scale
    if depths:
        lo, hi = min(depths, key=depths.get), max(depths, key=depths.get)
        print(f"\nCOLMAP's own unit: the first frames {depths[lo]:.1f} ({lo}) to {depths[hi]:.1f} ({hi}) of its "
              f"units deep, over the {len(depths)} models in the monocular unit")


def rotation_drift(R_wc_slam, R_wc_true, registered=None):
    """Degrees ``(n,)``: for each registered frame (all without ``registered``, a ``(T,)`` bool), the angle
    between the SLAM's rotation relative to the first registered frame and the true one, from
    camera-to-world rotations ``(T, 3, 3)`` (in any world frame: only relative rotations are compared)."""
    import numpy as np

    from hcm.geometry import rotation_angle

    frames = np.arange(len(R_wc_true)) if registered is None else np.flatnonzero(registered)
    rel_true = np.einsum("ji,njk->nik", R_wc_true[frames[0]], R_wc_true[frames])
    rel_slam = np.einsum("ji,njk->nik", R_wc_slam[frames[0]], R_wc_slam[frames])
    return np.degrees(rotation_angle(np.einsum("nji,njk->nik", rel_true, rel_slam)))


def print_rotation_drift(dataset: Path, folders: dict[str, Path]) -> None:
    """Per row (``label → observations folder``): the median over the sequences with a SLAM of each
    sequence's largest and last rotation drift (degrees), and the range of the largest."""
    import numpy as np

    from hcm.io.dataset import Dataset
    from hcm.io.observations import read_observations

    ds = Dataset(dataset)
    R_true = {name: np.transpose(ds.sequence(name, person_keys=("frames",)).camera.R_cw, (0, 2, 1))
              for name in ds.sequence_names}  # read once, compared with every row's cameras
    print("\nSLAM rotation drift (degrees; per sequence the largest and the last over its registered frames, "
          "then over the sequences)\n")
    print("| observations | sequences | median largest | median last | largest: min | largest: max |")
    print("|---|---:|---:|---:|---:|---:|")
    for label, obs_dir in folders.items():
        largest, last = [], []
        for name in ds.sequence_names:
            if not (obs_dir / name / "slam.npz").is_file():
                continue
            slam = read_observations(obs_dir / name).slam
            drift = rotation_drift(slam.R_wc, R_true[name], slam.registered)
            largest.append(float(drift.max()))
            last.append(float(drift[-1]))
        if largest:
            print(f"| `{label}` | {len(largest)} | {np.median(largest):.2f} | {np.median(last):.2f} | "
                  f"{min(largest):.2f} | {max(largest):.2f} |")


def print_spread(report) -> None:
    """Every sequence's figures, and the min, median and max of each column over the sequences."""
    from evaluation.evaluate import pooled_means

    per = {r.name: (r.meta.get("camera", {}).get("heuristic", "?"), len(r.people), pooled_means([r]))
           for r in report.sequences}
    print("\n| sequence | camera | people | " + " | ".join(COLUMNS) + " |")
    print("|---|---|---|" + "---|" * len(COLUMNS))
    for name, (cam, n, m) in per.items():
        print(f"| {name} | {cam} | {n} | " + " | ".join(_fmt(m.get(c)) for c in COLUMNS) + " |")
    print("\n| over sequences | " + " | ".join(COLUMNS) + " |")
    print("|---|" + "---|" * len(COLUMNS))
    for label, fn in (("min", min), ("median", statistics.median), ("max", max)):
        cells = []
        for c in COLUMNS:
            vals = [m[c] for _, _, m in per.values() if m.get(c) is not None]
            cells.append(_fmt(fn(vals)) if vals else "—")
        print(f"| {label} | " + " | ".join(cells) + " |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("datasets", type=Path, nargs="+")
    ap.add_argument("--tolerance", type=float, nargs="+", default=[0.15, 0.25],
                    help="the ±tolerance of each dataset, in order (default: 0.15 for the first, 0.25 after)")
    ap.add_argument("--presets", nargs="+", default=["paper", "low", "high"])
    ap.add_argument("--metric-slam", action="store_true",
                    help="add the diagnosis row: paper noise with a metric SLAM (no scale gauge)")
    ap.add_argument("--colmap", action="store_true", help="add the COLMAP row (paper noise, --slam colmap)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--work", type=Path, default=None, help="keep observations and predictions here; a rerun reuses them")
    args = ap.parse_args()
    from hcm.io.dataset import Dataset

    with tempfile.TemporaryDirectory(prefix="hcm-calib-") as tmp:
        for k, dataset in enumerate(args.datasets):
            tol = args.tolerance[min(k, len(args.tolerance) - 1)]
            ds = Dataset(dataset)
            frames = sum(ds.sequence(n, person_keys=("frames",)).n_frames for n in ds.sequence_names)
            work = (args.work or Path(tmp)) / dataset.resolve().name
            rows, reports = {}, {}
            for preset in args.presets:
                t0 = time.perf_counter()
                reports[preset], _ = score(dataset, work, preset=preset, seed=args.seed)
                rows[preset] = reports[preset].overall
                print(f"{dataset}: {preset}: {time.perf_counter() - t0:.0f} s")
            if args.metric_slam:
                from dataclasses import replace

                from baselines.perception.noise import PRESETS

                metric = replace(PRESETS["paper"], name="paper_metric_slam", slam_scale_log_std=0.0)
                t0 = time.perf_counter()
                rows["paper, metric SLAM"] = score(dataset, work, preset=metric, seed=args.seed)[0].overall
                print(f"{dataset}: paper, metric SLAM: {time.perf_counter() - t0:.0f} s")
            failed: list[str] = []
            if args.colmap:
                t0 = time.perf_counter()
                reports["paper, COLMAP"], failed = score(dataset, work, preset="paper", seed=args.seed, slam="colmap")
                rows["paper, COLMAP"] = reports["paper, COLMAP"].overall
                print(f"{dataset}: paper, COLMAP: {time.perf_counter() - t0:.0f} s")
            print_table(f"{dataset}: {len(ds.sequence_names)} sequences, {frames} frames; perception seed {args.seed}; "
                        f"tolerance ±{tol:.0%}", rows, tol)
            if failed:
                print(f"\nCOLMAP made no model of {len(failed)} of {len(ds.sequence_names)} sequences "
                      f"(left out of its row): {', '.join(failed)}")
            elif args.colmap:
                print(f"\nCOLMAP made a model of every sequence ({len(ds.sequence_names)})")
            if args.colmap:
                print_colmap_units(work / "obs_paper_colmap")
            for name in ("paper", "paper, COLMAP"):
                if name in reports:
                    print(f"\nPer sequence, `{name}`:")
                    print_spread(reports[name])
            folders = {p: work / f"obs_{p}" for p in args.presets}
            if args.metric_slam:
                folders["paper, metric SLAM"] = work / "obs_paper_metric_slam"
            if args.colmap:
                folders["paper, COLMAP"] = work / "obs_paper_colmap"
            print_rotation_drift(dataset, folders)


if __name__ == "__main__":
    main()
