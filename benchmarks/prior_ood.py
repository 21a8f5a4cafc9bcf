"""Where the motion prior's round trip fails on real motion: per joint, the round-trip error on the CMU
clips of ``shared/data/cmu/02`` against held-out procedural ``test`` clips, with the decoded root and
local rotation errors and how far each joint's true local rotation is from the rest pose (the
training data's range). docs/prior.md quotes its output.

    python benchmarks/prior_ood.py [--weights W] [--test-clips 6] [--seed 2024]
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import torch

CMU_02 = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "cmu" / "02"


def breakdown(prior, windows) -> dict[str, torch.Tensor]:
    """Means over the windows' frames: joint error (mm, per joint), root and local rotation errors and
    the true local rotations' angles (degrees, local per joint)."""
    from baselines.prior.evaluate import frame_times
    from baselines.prior.train import geodesic
    from hcm.torch_geometry import forward_kinematics

    err, root, local, angle = [], [], [], []
    with torch.no_grad():
        for w in windows:
            lat = prior.encode(w.root_orient, w.local_rot)
            dec = prior.decode(lat["mu_root"], lat["mu_local"], frame_times(w.root_orient.shape[1]))
            joints, _ = forward_kinematics(w.rest_joints, dec["root_orient"], dec["local_rot"], w.transl)
            err.append(torch.linalg.norm(joints - w.joints, dim=-1).flatten(0, 1))
            root.append(geodesic(dec["root_orient"], w.root_orient).flatten())
            local.append(geodesic(dec["local_rot"], w.local_rot).flatten(0, 1))
            angle.append(geodesic(w.local_rot, torch.eye(3).expand_as(w.local_rot)).flatten(0, 1))
    deg = 180.0 / math.pi
    return {"joint_mm": torch.cat(err).mean(0) * 1000.0, "root_deg": torch.cat(root).mean() * deg,
            "local_deg": torch.cat(local).mean(0) * deg, "angle_deg": torch.cat(angle).mean(0) * deg}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--weights", type=Path, default=None, help="default: the shipped prior")
    ap.add_argument("--test-clips", type=int, default=6)
    ap.add_argument("--seed", type=int, default=2024)
    args = ap.parse_args()
    from baselines.prior.api import MotionPrior
    from baselines.prior.data import builtin_motions, folder_motions
    from baselines.prior.evaluate import evaluation_windows
    from hcm.conventions import HCM24_JOINT_NAMES

    prior = MotionPrior.load(args.weights) if args.weights else MotionPrior.load()
    rest = prior.rest_joints
    cmu = [m for m in folder_motions(CMU_02) if m.n_frames >= 128]
    test = builtin_motions(args.test_clips, seed=args.seed, n_frames=300, split="test")
    rows = {name: breakdown(prior, [evaluation_windows(m, rest_joints=rest) for m in ms])
            for name, ms in (("CMU 02", cmu), ("procedural test", test))}
    a, b = rows["CMU 02"], rows["procedural test"]
    print(f"{len(cmu)} CMU 02 clips of >= 128 frames; {len(test)} procedural test clips (seed {args.seed})\n")
    print(f"root orientation error (deg): CMU 02 {float(a['root_deg']):.1f}, procedural test {float(b['root_deg']):.1f}\n")
    print("| joint | round trip CMU (mm) | round trip test (mm) | local rot. error CMU / test (deg) "
          "| true local rotation CMU / test (deg) |")
    print("|---|---|---|---|---|")
    for j, name in enumerate(HCM24_JOINT_NAMES):
        rot = "—" if j == 0 else f"{float(a['local_deg'][j - 1]):.0f} / {float(b['local_deg'][j - 1]):.0f}"
        ang = "—" if j == 0 else f"{float(a['angle_deg'][j - 1]):.0f} / {float(b['angle_deg'][j - 1]):.0f}"
        print(f"| {name} | {float(a['joint_mm'][j]):.0f} | {float(b['joint_mm'][j]):.0f} | {rot} | {ang} |")


if __name__ == "__main__":
    main()
