"""``hcm-leaderboard RESULTS.json… --out board.md|board.tex|board.html``: compare methods."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from evaluation.leaderboard import DEFAULT_MAX_PLOT_SEQUENCES, load_entries, write_board
from hcm.cli import ArgumentParser
from hcm.errors import HCMInputError
from hcm.io.validate import check_out_file


def build_parser() -> argparse.ArgumentParser:
    p = ArgumentParser(prog="hcm-leaderboard",
                                description="Tabulate hcm-eval results of several methods (Markdown, LaTeX or HTML).")
    p.add_argument("results", nargs="+", help="results JSON files written by hcm-eval --out, one per method")
    p.add_argument("--out", required=True, help="board.md, board.tex or board.html (the suffix picks the format)")
    p.add_argument("--names", help="comma-separated method names, one per results file (default: the results' "
                                   "method/name field, else the file name)")
    p.add_argument("--gt", help="dataset folder for the HTML trajectory plots (default: the one in the results)")
    p.add_argument("--max-plot-sequences", type=int, default=DEFAULT_MAX_PLOT_SEQUENCES,
                   help="HTML: trajectory plots for at most this many sequences (default: %(default)s)")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.max_plot_sequences < 0:
            raise HCMInputError(f"--max-plot-sequences: expected 0 or more, got {args.max_plot_sequences}")
        check_out_file(args.out, "the board")
        names = [n.strip() for n in args.names.split(",")] if args.names is not None else None
        entries = load_entries(args.results, names=names)
        fmt = write_board(entries, args.out, gt_root=args.gt, max_sequences=args.max_plot_sequences)
    except HCMInputError as exc:
        print(f"hcm-leaderboard: error: {str(exc).splitlines()[0]}", file=sys.stderr)
        return 2
    except OSError as exc:  # e.g. an --out folder that cannot be written
        print(f"hcm-leaderboard: error: {exc}", file=sys.stderr)
        return 2
    print(f"{fmt} leaderboard of {len(entries)} methods written to {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
