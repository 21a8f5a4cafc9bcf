"""The translation network on bodies it was not trained on: root error after 128 frames, short to tall.

    .venv/bin/python benchmarks/translation_bodies.py [--weights FILE] [--test-clips 72] [--seed 0]
                                                      [--statures 1.50 1.95]

The network was trained on one skeleton, Anny's mid body (docs/prior.md). For each body (the mid body
and one Anny body of each ``--statures`` entry: the mid phenotype with its ``height`` value found by
bisection so that the procedural planner's stature, estimated from the hip height, is the one asked) the
held-out procedural clips (``split="test"``, the same parameters for every body) are planned on that
body's own skeleton, so a tall body takes the longer steps the gait model gives its stature, and cut into
128-frame windows (stride 86). Three ways to get the root trajectory from the true rotations:

* ``own skeleton``: the network's features computed on the body's own rest joints, output as it is;
* ``PACE's way``: features on the training skeleton, the steps and heights scaled by the body's rest leg
  length (pelvis over the mean ankle) over the training skeleton's, as ``baselines/pace/model.py`` does;
* ``unscaled``: features on the training skeleton, output as it is (what a user gets who ignores the body).

Printed per body and way: the root error after 128 frames as a share of the distance walked (windows
walking at least ``MIN_WALK`` m) and the path walked over the true path.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch


def body_of_stature(stature: float) -> np.ndarray:
    """Anny's mid phenotype with its ``height`` value set so that the planner's stature is ``stature`` (m)."""
    from hcm.body import MID_PHENOTYPE, get_body_model
    from hcm.motion.procedural import skeleton

    model = get_body_model("anny")

    def stature_at(h: float) -> float:
        p = MID_PHENOTYPE.copy()
        p[4] = h
        return skeleton(np.asarray(model.rest_joints(p)).reshape(24, 3)).stature

    lo, hi = 0.0, 1.0
    if not stature_at(lo) <= stature <= stature_at(hi):
        raise SystemExit(f"--statures: {stature} m is outside Anny's adult range "
                         f"[{stature_at(lo):.2f}, {stature_at(hi):.2f}] m at the mid phenotype")
    for _ in range(40):  # the planner's stature grows with the height value
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stature_at(mid) < stature else (lo, mid)
    p = MID_PHENOTYPE.copy()
    p[4] = 0.5 * (lo + hi)
    return p


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--weights", default=None, help="prior weights (default: the shipped ones)")
    ap.add_argument("--test-clips", type=int, default=72)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--statures", type=float, nargs="+", default=[1.50, 1.95])
    args = ap.parse_args()

    from baselines.pace.problem import leg_length
    from baselines.prior.api import MotionPrior
    from baselines.prior.data import builtin_motions, motion_windows
    from baselines.prior.translation import MIN_WALK, root_drift, translate
    from hcm.body import MID_PHENOTYPE, get_body_model
    from hcm.motion.procedural import skeleton

    torch.set_grad_enabled(False)
    prior = MotionPrior.load(args.weights)
    net = prior.translation.eval()
    train_rest = prior.rest_joints.float()  # the skeleton the network was trained on
    model = get_body_model("anny")
    bodies = [("mid (training)", MID_PHENOTYPE.copy())] + [(f"{s:.2f} m", body_of_stature(s)) for s in args.statures]
    print(f"translation network on {args.test_clips} held-out procedural clips per body (128-frame windows, "
          f"walking >= {MIN_WALK} m); root error after 128 frames / distance walked; path / true path\n")
    print("| body | stature (m) | leg (m) | height value | windows | own skeleton | PACE's way (leg ratio) | unscaled |")
    print("|---|---|---|---|---|---|---|---|")
    for label, phen in bodies:
        rest = np.asarray(model.rest_joints(phen), dtype=np.float64).reshape(24, 3)
        motions = builtin_motions(args.test_clips, seed=args.seed, n_frames=300, split="test", rest_joints=rest)
        w = motion_windows(motions, rest_joints=rest, stride=86, split="test")
        start = w.transl[:, 0]
        own = translate(net, w.root_orient, w.local_rot, w.rest_joints, start=start)
        base = translate(net, w.root_orient, w.local_rot, train_rest, start=start)
        ratio = float(leg_length(torch.as_tensor(rest)) / leg_length(train_rest.double()))
        steps = base["velocity"][..., :2]
        scaled = start[:, None, :2] + ratio * (torch.cumsum(steps, 1) - steps)
        cells = []
        for xy in (own["transl"][..., :2], scaled, base["transl"][..., :2]):
            share, ratio = root_drift(xy, w.transl)
            n = len(share)
            cells.append(f"{100 * float(share.mean()):.1f}%; {float(ratio.mean()):.3f}")
        print(f"| {label} | {skeleton(rest).stature:.2f} | {float(leg_length(torch.as_tensor(rest))):.3f} | "
              f"{phen[4]:.3f} | {n} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
