"""COLMAP SLAM (``hcm-perceive --slam colmap``) on a rendered dataset: registered frames, Sim(3)-aligned
ATE against the camera path length, the camera orientation error, the frames the jump rule dropped, how
far the kept frames' rotations leave the slerp of their neighbours (the model's and the true camera's at
the same frames), and seconds per stage, per sequence; with ``--repeats N`` each
sequence is mapped N times, since COLMAP's result varies from run to run (the spread is the figure).

    python benchmarks/colmap_slam.py DATASET [--obs OBS] [--repeats N] [--sequences seq_00000 ...]
                                     [--contrast-sigma PX] [--contrast-eps GREY] [--mapper global]
                                     [--detect-watermark]

Without ``--obs`` the observations are made in a temporary folder; with it, run k is written to
``OBS/run{k}`` (or read from there when it exists already). ``--contrast-sigma 0`` gives COLMAP the
frames as rendered (no local contrast normalisation), for comparison; ``--contrast-eps`` changes the
normalisation's floor; ``--mapper global`` maps with COLMAP's global mapper (GLOMAP) instead of its
incremental one, and ``--detect-watermark`` turns COLMAP's watermark test back on (docs/perception.md).
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np

from baselines.perception.slam_colmap import MAPPERS, rotation_offsets_from_path


def ate_share(slam, seq) -> tuple[float, float]:
    """Sim(3)-aligned ATE over the registered frames (m, the evaluator's ``ate``) and the ground-truth
    camera path length (m)."""
    from evaluation.metrics import ate, path_length

    reg = slam.registered
    C_gt = seq.camera.centers
    return float(ate(slam.t_wc[reg], C_gt[reg], with_scale=True).mean()) / 1000.0, path_length(C_gt)


def rotation_error_deg(R_wc: np.ndarray, R_wc_gt: np.ndarray) -> np.ndarray:
    """Per-frame camera orientation error ``(T,)`` in degrees after the one rotation that best maps the
    SLAM's world onto the true one (``argmax_A Σ trace(R_gt_t^T A R_t)``): what a pan or a static camera,
    which has no path for the ATE, is measured by."""
    from hcm.geometry import optimal_rotation, rotation_angle

    A, _ = optimal_rotation(np.einsum("tij,tkj->ik", R_wc_gt, R_wc))
    return np.degrees(rotation_angle(np.einsum("tji,jk,tkl->til", R_wc_gt, A, R_wc)))


def jump_rule(obs, meta: dict):
    """The SLAM with the jump rule of docs/perception.md applied, the number of frames it dropped, whether
    it was applied here (observations written before the rule have no ``jumping_frames``), and the
    largest offset from the path (:func:`offsets_from_path`, a share of the scene depth) of the frames it
    kept and of those it dropped (NaN where it ran in ``hcm-perceive``, which keeps no dropped pose)."""
    from baselines.perception.slam_colmap import ColmapOptions, drop_jumping_frames, offsets_from_path, scene_depth

    depth = scene_depth(obs.slam)
    if "jumping_frames" in meta:
        slam, n_dropped, here, off_dropped = obs.slam, len(meta["jumping_frames"]), False, float("nan")
    else:
        slam, dropped = drop_jumping_frames(obs.slam, max_jump_depth=ColmapOptions().max_jump_depth)
        n_dropped, here = int(dropped.sum()), True
        kept = np.flatnonzero(slam.registered)
        off_dropped = (offsets_from_path(obs.slam.t_wc, kept, np.flatnonzero(dropped)).max() / depth
                       if n_dropped else float("nan"))
    kept = np.flatnonzero(slam.registered)
    off_kept = offsets_from_path(obs.slam.t_wc, kept, kept).max() / depth
    return slam, n_dropped, here, off_kept, off_dropped


#: A camera path shorter than this (m) has no length to share the error by (a pan, a static camera).
MIN_PATH = 0.05


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dataset", type=Path)
    ap.add_argument("--obs", type=Path, default=None)
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--sequences", nargs="*", default=None)
    ap.add_argument("--contrast-sigma", type=float, default=None, help="ColmapOptions.contrast_sigma_px")
    ap.add_argument("--contrast-eps", type=float, default=None, help="ColmapOptions.contrast_eps")
    ap.add_argument("--mapper", choices=MAPPERS, default=None, help="ColmapOptions.mapper")
    ap.add_argument("--detect-watermark", action="store_true", default=None,
                    help="ColmapOptions.detect_watermark on (COLMAP's default; off in hcm-perceive)")
    args = ap.parse_args()
    import pycolmap

    from baselines.perception.perceive import perceive_dataset
    from baselines.perception.slam_colmap import ColmapOptions
    from hcm.io.dataset import Dataset
    from hcm.io.observations import read_observations

    pycolmap.logging.minloglevel = 2
    ds = Dataset(args.dataset)
    names = args.sequences or ds.sequence_names
    with tempfile.TemporaryDirectory(prefix="hcm-colmap-bench-") as tmp:
        obs_root = args.obs or Path(tmp)
        for k in range(args.repeats):
            run = obs_root / f"run{k}"
            todo = [n for n in names if not (run / n / "meta.json").is_file()]
            if todo:
                kw = {k: v for k, v in (("contrast_sigma_px", args.contrast_sigma), ("contrast_eps", args.contrast_eps),
                                        ("mapper", args.mapper), ("detect_watermark", args.detect_watermark))
                      if v is not None}
                perceive_dataset(args.dataset, run, slam="colmap", sequences=todo,
                                 colmap_options=ColmapOptions(seed=k, **kw))
        print(f"{args.repeats} run(s) per sequence, COLMAP seeds 0..{args.repeats - 1}\n")
        print("| sequence | camera | frames | path (m) | runs with a model | registered (fewest) | dropped as jumps (most) "
              "| off the path, kept; dropped (share of the scene depth, largest) "
              "| ATE / path: min, median, max | rotation error (°, mean; median run) "
              "| rotation off the path, kept (°, largest: model; true camera) "
              "| features, matching, mapping (s, median) |")
        print("|---|---|---|---|---|---|---|---|---|---|---|---|")
        medians, applied_here = [], False
        for name in names:
            seq = ds.sequence(name, person_keys=("frames",))
            heuristic = seq.meta["camera"]["heuristic"]
            shares, regs, jumps, rot, secs, offs, path = [], [], [], [], [], [], float("nan")
            rot_offs: list[tuple[float, float]] = []
            for k in range(args.repeats):
                meta = json.loads((obs_root / f"run{k}" / name / "meta.json").read_text())["slam"]
                if "failed" in meta:
                    continue
                obs = read_observations(obs_root / f"run{k}" / name, n_frames=seq.n_frames)
                slam, n_jumps, here, off_kept, off_dropped = jump_rule(obs, meta)
                offs.append((off_kept, off_dropped))
                applied_here |= here
                ate, path = ate_share(slam, seq)
                shares.append(ate / path if path >= MIN_PATH else float("nan"))
                regs.append(int(slam.registered.sum()))
                jumps.append(f"{n_jumps}{'*' if here else ''}")
                rot.append(float(rotation_error_deg(slam.R_wc[slam.registered], seq.camera.R_wc[slam.registered]).mean()))
                kept = np.flatnonzero(slam.registered)
                rot_offs.append(tuple(float(np.degrees(rotation_offsets_from_path(R, kept, kept).max()))
                                      for R in (slam.R_wc, seq.camera.R_wc)))
                secs.append([meta["seconds"][s] for s in ("features", "matching", "mapping")])
            if not shares:
                print(f"| {name} | {heuristic} | {seq.n_frames} | — | 0 of {args.repeats} | — | — | — | — | — | — | — |")
                continue
            sec = np.median(secs, axis=0)
            if path >= MIN_PATH:
                medians.append(float(np.median(shares)))
                err = f"{min(shares):.1%}, {np.median(shares):.1%}, {max(shares):.1%}"
            else:  # a pan or a static camera: no path to divide by, and no spread to fit a scale on
                err = "— (no path)"
            most = max(jumps, key=lambda j: int(j.rstrip("*")))
            dropped_offs = [o[1] for o in offs if not np.isnan(o[1])]
            off = f"{max(o[0] for o in offs):.4f}; " + (f"{max(dropped_offs):.3f}" if dropped_offs else "—")
            print(f"| {name} | {heuristic} | {seq.n_frames} | {path:.2f} | {len(shares)} of {args.repeats} | {min(regs)} "
                  f"| {most} | {off} | {err} | {np.median(rot):.2f} "
                  f"| {max(o[0] for o in rot_offs):.2f}; {max(o[1] for o in rot_offs):.2f} "
                  f"| {sec[0]:.0f}, {sec[1]:.0f}, {sec[2]:.0f} |")
        if applied_here:
            print("\n* observations made before the jump rule (docs/perception.md): the rule is applied here to "
                  "the model they hold, as hcm-perceive now applies it")
        if medians:
            print(f"\nmedian of the per-sequence median ATE / path: {np.median(medians):.1%} over the {len(medians)} of "
                  f"{len(names)} sequences COLMAP built a model of whose camera travels {MIN_PATH} m or more")


if __name__ == "__main__":
    main()
