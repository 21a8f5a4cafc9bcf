"""``hcm-perceive DATASET --out OBS [--slam simulated|colmap] [--noise paper|low|high] [--seed S]``."""

from __future__ import annotations

import argparse
import sys

from hcm.errors import FormatError, HCMInputError


def main(argv: list[str] | None = None) -> int:
    from baselines.perception.noise import PRESETS

    ap = argparse.ArgumentParser(prog="hcm-perceive", description="Write simulated observations (DESIGN §6).")
    ap.add_argument("dataset", help="dataset folder (index.json)")
    ap.add_argument("--out", required=True, help="observations folder to write")
    ap.add_argument("--slam", default="simulated", help="simulated (default) or colmap (not available yet)")
    ap.add_argument("--noise", default="paper", choices=sorted(PRESETS))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--sequences", nargs="*", default=None, help="only these sequences")
    args = ap.parse_args(argv)
    from baselines.perception.perceive import perceive_dataset

    try:
        names = perceive_dataset(args.dataset, args.out, noise=args.noise, seed=args.seed, slam=args.slam,
                                 sequences=args.sequences)
    except (FormatError, HCMInputError) as e:
        print(f"hcm-perceive: {e}", file=sys.stderr)
        return 2
    print(f"hcm-perceive: {len(names)} sequences → {args.out} (noise {args.noise}, seed {args.seed}, "
          f"slam {args.slam})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
