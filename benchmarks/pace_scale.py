"""PACE's camera scale s after each stage against the true scale, and how far its people walk, per
sequence (a diagnosis: it reads the ground truth, which PACE never does).

    python benchmarks/pace_scale.py DATASET --work DIR [--noise paper]

``DIR`` is a work folder of ``benchmarks/pace.py`` (its ``pace/logs/seq_*.json``, ``obs_NOISE/`` and the
stage folders ``pace/stage1 …``). The true scale of a sequence is the Sim(3) scale that maps the SLAM
camera centres onto the true ones (:func:`hcm.geometry.umeyama`); a camera that does not move has none
(printed "—"). For each finished sequence: the heuristic, the true camera path, the true scale, PACE's
initial scale (the least-squares placement, docs/pace.md "Initialisation") and s after each stage, and
the ratios to the truth; then the median ratio over the sequences whose camera moves. Then, from the
stage folders, the people's walk after each stage as a share of the true people's walk (:func:`walks`:
each matched track's horizontal pelvis path over the frames it shares with its person, sampled every
``WALK_EVERY`` frames), per sequence and pooled, beside s / true s (docs/pace.md, "Where the scale goes").
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

#: A camera path shorter than this (m) has no scale to speak of (pans, static cameras).
MIN_PATH_M = 0.5
#: The people's walk is measured on every WALK_EVERY-th frame (0.2 s at 30 fps): a pelvis swaying a few
#: centimetres a frame is not walking.
WALK_EVERY = 6


def path_length_xy(points: np.ndarray, every: int = WALK_EVERY) -> float:
    """Horizontal path length (m) of ``points (T, 3)`` sampled every ``every`` frames (and the last)."""
    if len(points) < 2:
        return 0.0
    idx = np.unique(np.r_[np.arange(0, len(points), every), len(points) - 1])
    xy = np.asarray(points, float)[idx, :2]
    return float(np.linalg.norm(np.diff(xy, axis=0), axis=1).sum())


def walks(gt, pred, result) -> tuple[float, float]:
    """The predicted and the true walk (m), summed over the matched tracks of ``result`` (``pred``
    evaluated against ``gt`` by :func:`evaluation.evaluate.evaluate_sequence`), each track over the frames
    it shares with its person; joint 0 is the pelvis."""
    from evaluation.matching import shared_frames

    tracks = {t.track_id: t for t in pred.tracks}
    walked = true = 0.0
    for pr in result.people:
        track, person = tracks[pr.track_id], gt.people[pr.person]
        _, it, ip = shared_frames(track.frames, person.frames)
        walked += path_length_xy(track.joints_world[it, 0])
        true += path_length_xy(person.joints_world[ip, 0])
    return walked, true


def true_scale(slam_centres: np.ndarray, true_centres: np.ndarray) -> float | None:
    """The Sim(3) scale ``(T, 3) → (T, 3)`` of the SLAM centres onto the true ones, None without motion."""
    from hcm.geometry import umeyama

    if np.ptp(true_centres, axis=0).max() < 1e-6:
        return None
    s, _, _ = umeyama(np.asarray(slam_centres, float), np.asarray(true_centres, float))
    return float(s)


def walk_table(ds, work: Path, names: list[str], stages: list[str], moving: set[str]) -> None:
    """The people's walk after each stage over the true walk, per sequence and pooled, from the stage
    folders ``WORK/pace/STAGE/`` (a stage whose folder is missing is left out)."""
    from evaluation.evaluate import evaluate_sequence
    from hcm.io.predictions import read_prediction

    folders = {s: work / "pace" / s for s in stages if (work / "pace" / s).is_dir()}
    if not folders:
        print(f"\n{work / 'pace'}: no stage folders (benchmarks/pace.py writes them): no walk table")
        return
    print("\nthe people's walk after each stage over the true people's walk (matched tracks, shared frames, "
          f"every {WALK_EVERY}th frame)\n")
    print("| sequence | camera | true walk (m) | " + " | ".join(folders) + " |")
    print("|---|---|" + "---:|" * (1 + len(folders)))
    sums = {k: {s: [0.0, 0.0] for s in folders} for k in ("all", "moving")}
    for name in names:
        gt = ds.sequence(name)
        cells, true_m = [], None
        for stage, folder in folders.items():
            file = folder / f"{name}.npz"
            if not file.is_file():
                cells.append("—")
                continue
            pred = read_prediction(file, n_frames=gt.n_frames, n_people=len(gt.people))
            walked, true = walks(gt, pred, evaluate_sequence(gt, pred))
            true_m = true
            cells.append("—" if true <= 0 else f"{walked / true:.2f}")
            for k in ("all", "moving") if name in moving else ("all",):
                sums[k][stage][0] += walked
                sums[k][stage][1] += true
        print(f"| {name} | {gt.meta['camera']['heuristic']} | {'—' if true_m is None else f'{true_m:.2f}'} | "
              + " | ".join(cells) + " |")
    for k, label in (("all", "every sequence"), ("moving", f"the cameras that move (path ≥ {MIN_PATH_M} m)")):
        vals = [f"{st} {w / t:.2f}" for st, (w, t) in sums[k].items() if t > 0]
        if vals:
            print(f"\npooled walk / true walk, {label}: " + ", ".join(vals))


def main() -> None:
    from hcm.io.dataset import Dataset
    from hcm.io.observations import read_observations

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dataset", type=Path)
    ap.add_argument("--work", type=Path, required=True, help="a benchmarks/pace.py work folder")
    ap.add_argument("--noise", default="paper")
    args = ap.parse_args()
    ds = Dataset(args.dataset)
    logs = sorted((args.work / "pace" / "logs").glob("seq_*.json"))
    if not logs:
        ap.error(f"{args.work / 'pace' / 'logs'}: no PACE logs (run benchmarks/pace.py first)")
    stages = None
    ratios: dict[str, list[float]] = {}
    moving: set[str] = set()
    for log_path in logs:
        log = json.loads(log_path.read_text())
        name = log_path.stem
        seq = ds.sequence(name, person_keys=("frames",))
        obs = read_observations(args.work / f"obs_{args.noise}" / name)
        centres = seq.camera.centers
        path = float(np.linalg.norm(np.diff(centres, axis=0), axis=1).sum())
        truth = true_scale(obs.slam.t_wc, centres) if path >= MIN_PATH_M else None
        by_stage = {s["name"]: s["camera_transform"]["scale"] for s in log["stages"] if "from" not in s}
        if stages is None:
            stages = list(by_stage)
            print("| sequence | camera | path (m) | true s | initial s | " + " | ".join(f"{s} s" for s in stages)
                  + " | initial / true | " + " | ".join(f"{s} / true" for s in stages) + " |")
            print("|---|---|" + "---:|" * (3 + 2 * len(stages) + 1))
        values = {"initial": log["init"]["scale_init"], **by_stage}
        cells = [f"{v:.2f}" for v in values.values()]
        if truth is None:
            rel = ["—"] * len(values)
        else:
            moving.add(name)
            rel = []
            for k, v in values.items():
                ratios.setdefault(k, []).append(v / truth)
                rel.append(f"{v / truth:.2f}")
        print(f"| {name} | {seq.meta['camera']['heuristic']} | {path:.2f} | "
              f"{'—' if truth is None else f'{truth:.2f}'} | " + " | ".join(cells) + " | " + " | ".join(rel) + " |")
    if ratios:
        n = len(next(iter(ratios.values())))
        print(f"\nmedian ratio to the true scale over the {n} sequences whose camera moves "
              f"(path ≥ {MIN_PATH_M} m): " + ", ".join(f"{k} {np.median(v):.2f}" for k, v in ratios.items()))
    walk_table(ds, args.work, [p.stem for p in logs], stages or [], moving)


if __name__ == "__main__":
    main()
