"""Leave-one-clip-out on real motion (issue 13): the prior's round trip on each CMU clip of
``shared/data/cmu/02`` by a model that never saw it.

    python benchmarks/prior_loco.py --base BASE.pt --work DIR [--folder PATH] [--epochs 1] [--clips 200]
                                    [--folder-repeat 8] [--lr 3e-4] [--threads 2]

For each clip of the folder: ``BASE`` (weights trained on procedural motion, with its own training
config and augmentations) is trained further on the same procedural recipe (``--clips`` clips,
``--epochs``) plus every *other* clip of the folder (each window ``--folder-repeat`` times an epoch), and
the result is scored on the held-out clip (round trip, encode → decode with the true translation, mm over
its windows; a clip under 128 frames is one padded window). The split is
``baselines.prior.train.leave_one_clip_out``; the held-out clip never enters the training windows
(``assert_train_only`` checks it again). Each fold's weights go to ``DIR/loco-<clip>.pt`` and a rerun skips
folds already written by the same config. Prints one row per clip, the base's round trip beside it, and
the mean over the clips: the issue's target is that mean ≤ 50 mm.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

import torch

CMU_02 = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "cmu" / "02"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--base", type=Path, required=True, help="weights trained on procedural motion")
    ap.add_argument("--work", type=Path, required=True)
    ap.add_argument("--folder", type=Path, default=CMU_02)
    ap.add_argument("--epochs", type=int, default=1)
    ap.add_argument("--clips", type=int, default=200)
    ap.add_argument("--folder-repeat", type=int, default=8)
    ap.add_argument("--lr", type=float, default=3e-4)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)

    from baselines.prior.api import MotionPrior
    from baselines.prior.data import folder_motions
    from baselines.prior.evaluate import evaluation_windows, roundtrip_mpjpe
    from baselines.prior.train import TrainConfig, leave_one_clip_out, train_prior

    base = MotionPrior.load(args.base)
    motions = folder_motions(args.folder)
    recipe = TrainConfig.from_dict(base.config)
    recipe = replace(recipe, motions=f"builtin,{args.folder.resolve()}", clips=args.clips, epochs=args.epochs,
                     folder_repeat=args.folder_repeat, lr=args.lr, warmup=min(recipe.warmup, 50),
                     init=str(args.base.resolve()))
    args.work.mkdir(parents=True, exist_ok=True)
    rows = []
    for held, config in leave_one_clip_out(recipe, [m.id for m in motions]):
        out = args.work / f"loco-{held.replace('/', '_')}.pt"
        rec = out.with_suffix(".json")
        if not (out.is_file() and rec.is_file() and json.loads(rec.read_text()).get("train_config") == config.to_dict()):
            train_prior(config, out=out, progress=True)
        fold = MotionPrior.load(out)
        m = next(x for x in motions if x.id == held)
        ws = evaluation_windows(m, rest_joints=base.rest_joints)
        with torch.no_grad():
            rows.append((held, m.n_frames, float(roundtrip_mpjpe(base, ws).mean()), float(roundtrip_mpjpe(fold, ws).mean())))
        print(f"{held}: base {rows[-1][2]:.1f} mm, held out {rows[-1][3]:.1f} mm", flush=True)
    print(f"\nbase: {args.base} (sha256 {base.record.get('sha256', '?')[:12]}); each fold +{args.epochs} epoch(s) on "
          f"{args.clips} procedural clips and the other {len(motions) - 1} clips x {args.folder_repeat}\n")
    print("| clip | frames | base round trip (mm) | leave-one-clip-out round trip (mm) |")
    print("|---|---|---|---|")
    for held, n, b, f in rows:
        print(f"| {held} | {n} | {b:.1f} | {f:.1f} |")
    mb = sum(r[2] for r in rows) / len(rows)
    mf = sum(r[3] for r in rows) / len(rows)
    print(f"| mean over {len(rows)} clips | | {mb:.1f} | {mf:.1f} (target <= 50) |")


if __name__ == "__main__":
    main()
