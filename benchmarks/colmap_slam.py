"""COLMAP SLAM (``hcm-perceive --slam colmap``) on a rendered dataset: registered frames, Sim(3)-aligned
ATE against the camera path length, and seconds per stage, per sequence, from one run.

    python benchmarks/colmap_slam.py DATASET [--obs OBS] [--sequences seq_00000 ...]

Without ``--obs`` the observations are made in a temporary folder; with it, they are written there (or
read from there when they exist already).
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dataset", type=Path)
    ap.add_argument("--obs", type=Path, default=None)
    ap.add_argument("--sequences", nargs="*", default=None)
    args = ap.parse_args()
    import pycolmap

    from baselines.perception.perceive import perceive_dataset
    from hcm.geometry import camera_centers, umeyama
    from hcm.io.dataset import Dataset
    from hcm.io.observations import read_observations

    pycolmap.logging.minloglevel = 2
    ds = Dataset(args.dataset)
    names = args.sequences or ds.sequence_names
    with tempfile.TemporaryDirectory(prefix="hcm-colmap-bench-") as tmp:
        obs_root = args.obs or Path(tmp)
        todo = [n for n in names if not (obs_root / n / "meta.json").is_file()]
        if todo:
            perceive_dataset(args.dataset, obs_root, slam="colmap", sequences=todo)
        print("| sequence | camera | frames | registered | path (m) | ATE (mm) | ATE / path | features, matching, mapping (s) |")
        print("|---|---|---|---|---|---|---|---|")
        shares = []
        for name in names:
            seq = ds.sequence(name, person_keys=("frames",))
            heuristic = seq.meta["camera"]["heuristic"]
            meta = json.loads((obs_root / name / "meta.json").read_text())["slam"]
            if "failed" in meta:
                print(f"| {name} | {heuristic} | {seq.n_frames} | no model | — | — | — | — |")
                continue
            obs = read_observations(obs_root / name, n_frames=seq.n_frames)
            C_gt = camera_centers(seq.camera.R_cw, seq.camera.t_cw)
            reg = obs.slam.registered
            s, R, t = umeyama(obs.slam.t_wc[reg], C_gt[reg], with_scale=True)
            ate = float(np.linalg.norm(s * obs.slam.t_wc[reg] @ R.T + t - C_gt[reg], axis=1).mean())
            path = float(np.linalg.norm(np.diff(C_gt, axis=0), axis=1).sum())
            shares.append(ate / path)
            sec = meta["seconds"]
            print(f"| {name} | {heuristic} | {seq.n_frames} | {int(reg.sum())} | {path:.2f} | {ate * 1000:.1f} | {ate / path:.1%} "
                  f"| {sec['features']:.0f}, {sec['matching']:.0f}, {sec['mapping']:.0f} |")
        print(f"\nmedian ATE / path {np.median(shares):.1%} over the {len(shares)} of {len(names)} sequences "
              "COLMAP built a model of")


if __name__ == "__main__":
    main()
