"""``hcm-eval PRED [--gt DATASET]``: score predictions and print the paper-style table.

Without ``--gt`` the dataset is the one ``PRED/method.json`` (hcm-baseline's run record) names.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence

from evaluation.evaluate import DEFAULT_BREAKDOWNS, EvaluationInputError, available_cpus, evaluate, method_label, recorded_dataset
from evaluation.report import csv_table, markdown_table, summary_lines
from hcm.cli import ArgumentParser
from hcm.errors import HCMInputError
from hcm.io.atomic import write_json
from hcm.io.validate import check_out_file


def build_parser() -> argparse.ArgumentParser:
    p = ArgumentParser(prog="hcm-eval",
                                description="Score HCM predictions against a dataset (docs/metrics.md).")
    p.add_argument("pred", help="folder of seq_XXXXX.npz prediction files")
    p.add_argument("--gt", help="dataset folder (with index.json); default: the dataset PRED/method.json names "
                   "(hcm-baseline records it from the observations)")
    p.add_argument("--out", help="write the full results (JSON) here")
    p.add_argument("--format", choices=("md", "json", "csv"), default="md", help="what to print (default: md)")
    p.add_argument("--chunk", type=int, default=100, help="chunk length in frames for W-MPJPE100/WA-MPJPE100")
    p.add_argument("--min-iou", type=float, default=0.3, help="minimum mean box IoU to match a track")
    p.add_argument("--strict", action=argparse.BooleanOptionalAction, default=True,
                   help="stop on any bad input (default); --no-strict scores the rest and lists what was skipped")
    p.add_argument("--breakdown", nargs="*", default=list(DEFAULT_BREAKDOWNS),
                   help="meta.json fields (dotted) to break results down by; also n_people, occlusion")
    p.add_argument("--bootstrap", type=int, default=1000, help="bootstrap resamples for the 95%% CIs")
    p.add_argument("--seed", type=int, default=0, help="seed of the bootstrap")
    p.add_argument("--workers", type=int, default=available_cpus(),
                   help="processes scoring sequences in parallel (default: the CPUs available)")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.out:
            check_out_file(args.out, "the results JSON")
        gt = args.gt
        if gt is None:
            gt = recorded_dataset(args.pred)
            print(f"hcm-eval: scoring against {gt} (the dataset {args.pred}/method.json names; --gt to choose another)",
                  file=sys.stderr)
        report = evaluate(args.pred, gt, chunk=args.chunk, min_iou=args.min_iou, strict=args.strict,
                          breakdown_fields=args.breakdown, n_bootstrap=args.bootstrap, seed=args.seed,
                          workers=args.workers)
        # The run record's method (and variant, as the stage) name the row on a leaderboard.
        results = {**method_label(args.pred), **report.to_dict()}
        if args.out:
            write_json(args.out, results, sort_keys=False)
    except EvaluationInputError as exc:
        for line in exc.problems:
            print(f"hcm-eval: error: {line}", file=sys.stderr)
        return 2
    except HCMInputError as exc:
        print(f"hcm-eval: error: {exc}", file=sys.stderr)
        return 2
    if args.format == "json":
        print(json.dumps(results, indent=2))
    else:
        print(markdown_table(results) if args.format == "md" else csv_table(results), end="\n" if args.format == "md" else "")
        for line in summary_lines(results):
            print(line, file=sys.stderr)
    if args.out:
        print(f"results written to {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
