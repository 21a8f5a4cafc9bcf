"""Calibration of the simulated perception presets: the direct baseline ("HybrIK + SLAM") on a dataset,
per noise preset, against the paper's initialisation row (issue 5: ``paper`` within ±15% on PA-MPJPE,
ACCEL and ATE).

    python benchmarks/calibrate_perception.py DATASET [--presets paper low high] [--seed 0] [--work DIR]

For each preset: ``hcm-perceive`` (simulated SLAM) → ``hcm-baseline direct`` → ``hcm-eval``, all from
one run, printed as a markdown table with the paper's row first and, for ``paper``, the ratio to the
paper's figure of each calibrated metric.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

#: The paper's Table (HCM, "HybrIK + DROID-SLAM", initialisation), in the evaluator's units.
PAPER_ROW = {"W-MPJPE": 1116.3, "WA-MPJPE": 650.0, "PA-MPJPE": 67.6, "ACCEL": 54.3, "ATE": 155.8,
             "ATE-S": 1670.7, "CAM ACCEL": 17.1}
CALIBRATED = ("PA-MPJPE", "ACCEL", "ATE")
TOLERANCE = 0.15
COLUMNS = ("W-MPJPE", "WA-MPJPE", "PA-MPJPE", "ACCEL", "ATE", "ATE-S", "CAM ACCEL")


def score(dataset: Path, work: Path, preset: str, seed: int) -> dict:
    from baselines.perception.perceive import perceive_dataset
    from baselines.runner import get_method, run_method
    from evaluation.evaluate import evaluate

    perceive_dataset(dataset, work / f"obs_{preset}", noise=preset, seed=seed)
    run_method(get_method("direct"), work / f"obs_{preset}", work / f"pred_{preset}", options=None, force=True,
               seed=seed, progress=False)
    return evaluate(work / f"pred_{preset}", dataset, n_bootstrap=10, seed=seed).overall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dataset", type=Path)
    ap.add_argument("--presets", nargs="+", default=["paper", "low", "high"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--work", type=Path, default=None, help="keep observations and predictions here")
    args = ap.parse_args()
    from hcm.io.dataset import Dataset

    ds = Dataset(args.dataset)
    frames = sum(ds.sequence(n, person_keys=("frames",)).n_frames for n in ds.sequence_names)
    print(f"dataset {args.dataset}: {len(ds.sequence_names)} sequences, {frames} frames; seed {args.seed}\n")
    with tempfile.TemporaryDirectory(prefix="hcm-calib-") as tmp:
        work = args.work or Path(tmp)
        rows = {}
        for preset in args.presets:
            t0 = time.perf_counter()
            rows[preset] = score(args.dataset, work, preset, args.seed)
            print(f"{preset}: {time.perf_counter() - t0:.0f} s")
    print("\n| preset | " + " | ".join(COLUMNS) + " |")
    print("|---|" + "---|" * len(COLUMNS))
    print("| paper's row (HybrIK + DROID-SLAM, Init.) | " + " | ".join(f"{PAPER_ROW[c]:.1f}" for c in COLUMNS) + " |")
    for preset, r in rows.items():
        print(f"| `{preset}` | " + " | ".join("—" if r.get(c) is None else f"{r[c]:.1f}" for c in COLUMNS) + " |")
    if "paper" in rows:
        print()
        for c in CALIBRATED:
            ratio = rows["paper"][c] / PAPER_ROW[c]
            verdict = "within" if abs(ratio - 1) <= TOLERANCE else "OUTSIDE"
            print(f"paper preset {c}: {rows['paper'][c]:.1f} = {ratio:.3f} × the paper's {PAPER_ROW[c]:.1f} "
                  f"({verdict} ±{TOLERANCE:.0%})")


if __name__ == "__main__":
    main()
