"""PACE's camera scale s after each stage against the true scale, per sequence (a diagnosis: it reads the
ground truth, which PACE never does).

    python benchmarks/pace_scale.py DATASET --work DIR [--noise paper]

``DIR`` is a work folder of ``benchmarks/pace.py`` (its ``pace/logs/seq_*.json`` and ``obs_NOISE/``). The
true scale of a sequence is the Sim(3) scale that maps the SLAM camera centres onto the true ones
(:func:`hcm.geometry.umeyama`); a camera that does not move has none (printed "—"). For each finished
sequence: the heuristic, the true camera path, the true scale, PACE's initial scale (the least-squares
placement, docs/pace.md "Initialisation") and s after each stage, and the ratios to the truth; then the
median ratio over the sequences whose camera moves (docs/pace.md, "Where the scale goes").
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

#: A camera path shorter than this (m) has no scale to speak of (pans, static cameras).
MIN_PATH_M = 0.5


def true_scale(slam_centres: np.ndarray, true_centres: np.ndarray) -> float | None:
    """The Sim(3) scale ``(T, 3) → (T, 3)`` of the SLAM centres onto the true ones, None without motion."""
    from hcm.geometry import umeyama

    if np.ptp(true_centres, axis=0).max() < 1e-6:
        return None
    s, _, _ = umeyama(np.asarray(slam_centres, float), np.asarray(true_centres, float))
    return float(s)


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


if __name__ == "__main__":
    main()
