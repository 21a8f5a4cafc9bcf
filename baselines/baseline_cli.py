"""``hcm-baseline direct --data DATASET --obs OBS --out PRED``."""

from __future__ import annotations

import argparse
import sys

from hcm.errors import FormatError, HCMInputError


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="hcm-baseline", description="Run a baseline on observations.")
    sub = ap.add_subparsers(dest="method", required=True)
    d = sub.add_parser("direct", help='the paper\'s "HybrIK + SLAM" row: per-frame bodies through the SLAM cameras')
    d.add_argument("--data", required=True, help="dataset folder (index.json)")
    d.add_argument("--obs", required=True, help="observations folder (hcm-perceive's output)")
    d.add_argument("--out", required=True, help="predictions folder to write")
    args = ap.parse_args(argv)
    from baselines.direct import run_direct

    try:
        names = run_direct(args.data, args.obs, args.out)
    except (FormatError, HCMInputError) as e:
        print(f"hcm-baseline: {e}", file=sys.stderr)
        return 2
    print(f"hcm-baseline direct: {len(names)} sequences → {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
