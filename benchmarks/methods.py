"""The paper's Table 1 on our data: direct, GLAMR-style, SLAHMR-style and PACE on the same observations.

    python benchmarks/methods.py DATASET --work DIR [--ledger FILE.json] [--methods direct,glamr,slahmr,pace]
                                 [--sequences N] [--only I,LO-HI] [--workers N] [--noise paper] [--seed 0]

With a DATASET: the observations of ``benchmarks/pace.py`` (``WORK/obs_NOISE``, perceived once and
shared, so a work folder of that benchmark is reused as it is: its ``direct`` and ``pace`` folders are
the rows here), each method run by the runner with its defaults into ``WORK/METHOD`` (a rerun resumes),
each sequence scored into the ledger as it finishes (``--ledger``: benchmarks/ledger.py, shared with
benchmarks/pace.py; a sequence another machine scored counts without being here), and printed: our table, the paper's rows for the same methods, and the paper's
order checked (W-MPJPE and ATE-S: PACE best, SLAHMR second; GLAMR worst on ATE).

Their runtime curve is ``benchmarks/runtime.py``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from pace import add_selection, pace_options, parse_selection, perceived  # noqa: E402  (benchmarks/pace.py: the shared observations and PACE run)

from runtime import METHODS, parse_methods  # noqa: E402  (benchmarks/runtime.py: the same four methods)

from evaluation.paper import COLUMNS, HCM_TABLE, LABELS, row_for  # noqa: E402


def _fmt(v) -> str:
    return "—" if v is None else f"{v:.1f}"


def _options(name: str, *, variants: bool = True):
    """Each method's defaults; PACE's as benchmarks/pace.py runs it (500 steps a stage, the stage and
    ablation folders written), so the two benchmarks share one ``WORK/pace`` (its main prediction, stage 4,
    is this table's row)."""
    return pace_options(500, None, variants=variants) if name == "pace" else None


def table(args: argparse.Namespace) -> None:
    from ledger import Ledger, pooled, run_scored
    from pace import ROWS, about, say_missing, say_other_ground_truth, scored_names

    local, sub = perceived(args.dataset, args.work, noise=args.noise, seed=args.seed, sequences=args.sequences,
                           only=args.only)
    ledger = Ledger.open(args.ledger, args.dataset)
    keys, seconds = {}, {}
    for m in args.methods:
        t0 = time.perf_counter()
        # PACE's stage and ablation rows are scored too, so its records serve benchmarks/pace.py's table
        rows = ({r: args.work / m if r == "stage4" else args.work / m / r for r in ROWS if r != "direct"}
                if m == "pace" else {m: args.work / m})
        keys[m] = run_scored(ledger, m, _options(m), row_folders=rows, names=local, dataset=args.dataset, obs=sub,
                             work=args.work, noise=args.noise, seed=args.seed, workers=args.workers,
                             about=about(args.dataset))
        seconds[m] = time.perf_counter() - t0
    names = scored_names(ledger, list(keys.values()), args.sequences, args.only)
    other = say_other_ground_truth(ledger, list(keys.values()), names, args.sequences, args.only)
    if not names:
        raise SystemExit("methods.py: no sequence scored by every method on the same ground truth")
    say_missing(args, names + other)
    info = {n: ledger.record(keys[args.methods[0]], n)["about"] for n in names}
    overall = {m: pooled(ledger, keys[m], "stage4" if m == "pace" else m, names) for m in args.methods}
    print(f"\ndataset {args.dataset}: {len(names)} sequences ({len(set(names) & set(local))} of them on this "
          f"machine, the rest from the ledger {args.ledger}); noise {args.noise}, seed {args.seed}; each method "
          "at its defaults (docs/baselines.md, docs/pace.md)")
    print("sequences: " + ", ".join(f"{n.removeprefix('seq_')} ({info[n]['camera']}, {info[n]['n_people']} people)"
                                    for n in names) + "\n")
    head = "| method | " + " | ".join(COLUMNS) + " |\n|---|" + "---|" * len(COLUMNS)
    print("ours:\n\n" + head)
    for m in args.methods:
        print(f"| {m} | " + " | ".join(_fmt(overall[m].get(c)) for c in COLUMNS) + " |")
    print("\nthe paper's (its HCM table):\n\n" + head)
    for m in args.methods:
        print(f"| {LABELS[row_for(m)]} | " + " | ".join(f"{v:.1f}" for v in HCM_TABLE[row_for(m)]) + " |")
    print("\nthe paper's order:\n")
    for text, ok in order_checks(overall):
        print(f"- {text}: {ok}")
    print("\nwall time of this run (only what the ledger and the work folder lacked): "
          + ", ".join(f"{m} {seconds[m]:.0f} s" for m in args.methods))


def order_checks(overall: dict[str, dict[str, float | None]]) -> list[tuple[str, str]]:
    """The paper's order of its Table 1, checked on ``overall`` (method → column → value): "yes", "NO",
    or "not measured" where a method is missing."""
    def rank(col: str, first: str, second: str) -> str:
        if not all(m in overall and overall[m].get(col) is not None for m in (first, second)):
            return "not measured"
        others = [m for m in overall if m not in (first, second) and overall[m].get(col) is not None]
        a, b = overall[first][col], overall[second][col]
        return "yes" if a < b and all(b < overall[o][col] for o in others) else "NO"

    def worst(col: str, who: str) -> str:
        if who not in overall or overall[who].get(col) is None or len(overall) < 2:
            return "not measured"
        return "yes" if all(overall[who][col] >= overall[o][col] for o in overall if overall[o].get(col) is not None) else "NO"

    return [("W-MPJPE: PACE best, SLAHMR-style second", rank("W-MPJPE", "pace", "slahmr")),
            ("ATE-S: PACE best, SLAHMR-style second", rank("ATE-S", "pace", "slahmr")),
            ("ATE: GLAMR-style worst", worst("ATE", "glamr"))]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dataset", type=Path, nargs="?")
    ap.add_argument("--work", type=Path, help="observations and predictions (kept; a rerun resumes)")
    ap.add_argument("--ledger", type=Path, default=None, metavar="FILE.json",
                    help="per-sequence scores kept across runs and machines (benchmarks/ledger.py)")
    ap.add_argument("--methods", default=None, help=f"comma-separated, among {','.join(METHODS)}")
    ap.add_argument("--noise", default="paper")
    ap.add_argument("--seed", type=int, default=0)
    add_selection(ap)
    ap.add_argument("--workers", type=int, default=1)
    args = ap.parse_args()
    parse_selection(ap, args)
    args.methods = parse_methods(ap, args.methods)
    if args.dataset is None or args.work is None:
        ap.error("a DATASET and --work are needed")
    table(args)


if __name__ == "__main__":
    main()
