"""The paper's Table 1 on our data: direct, GLAMR-style, SLAHMR-style and PACE on the same observations,
and their runtime curve.

    python benchmarks/methods.py DATASET --work DIR [--ledger FILE.json] [--methods direct,glamr,slahmr,pace]
                                 [--sequences N] [--only I,LO-HI] [--workers N] [--noise paper] [--seed 0]
    python benchmarks/methods.py --runtime [--methods pace,glamr,slahmr] [--frames 250 500 1000 2000]
                                 [--people 4] [--plot docs/img/runtime.png]

With a DATASET: the observations of ``benchmarks/pace.py`` (``WORK/obs_NOISE``, perceived once and
shared, so a work folder of that benchmark is reused as it is: its ``direct`` and ``pace`` folders are
the rows here), each method run by the runner with its defaults into ``WORK/METHOD`` (a rerun resumes),
each sequence scored into the ledger as it finishes (``--ledger``: benchmarks/ledger.py, shared with
benchmarks/pace.py; a sequence another machine scored counts without being here), and printed: our table, the paper's rows for the same methods, and the paper's
order checked (W-MPJPE and ATE-S: PACE best, SLAHMR second; GLAMR worst on ATE).

With ``--runtime``: each method's wall time on fixture sequences (hcm.fixtures, simulated perception, no
rendering) of each ``--frames`` length with ``--people`` people, one process, the fitted power-law
exponent per method, and a log-log plot. The methods run at their defaults, which for SLAHMR-style is
SLAHMR's schedule: hours at 2000 frames on two CPU cores (docs/baselines.md).
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from pace import add_selection, pace_options, parse_selection, perceived  # noqa: E402  (benchmarks/pace.py: the shared observations and PACE run)

from evaluation.paper import COLUMNS, HCM_TABLE, LABELS, row_for  # noqa: E402

METHODS = ("direct", "glamr", "slahmr", "pace")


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


def runtime(args: argparse.Namespace) -> None:
    import torch

    from baselines.perception.perceive import perceive_dataset
    from baselines.runner import RunContext, get_method
    from hcm.fixtures import make_dataset
    from hcm.io.observations import read_observations

    print(f"runtime, {args.people} people, one process, {torch.get_num_threads()} torch threads, "
          f"each method at its defaults\n")
    print("| method | " + " | ".join(f"{n} frames (s)" for n in args.frames) + " | exponent |")
    print("|---|" + "---|" * (len(args.frames) + 1))
    curves = {}
    with tempfile.TemporaryDirectory(prefix="hcm-methods-rt-") as tmp:
        obs = {}
        for n in args.frames:
            root = Path(tmp) / f"f{n}"
            make_dataset(root / "gt", np.random.default_rng(n), n_sequences=1, n_frames=n, n_people=args.people,
                         width=640, height=360, heuristics=("arc",))
            perceive_dataset(root / "gt", root / "obs", noise="paper", seed=0)
            obs[n] = read_observations(root / "obs" / "seq_00000")
        for m in args.methods:
            method = get_method(m)
            times = []
            for n in args.frames:
                t0 = time.perf_counter()
                method.run(obs[n], _options(m, variants=False), RunContext(device=args.device, seed=0, threads=torch.get_num_threads()))
                times.append(time.perf_counter() - t0)
            slope = float(np.polyfit(np.log(args.frames), np.log(times), 1)[0]) if len(times) > 1 else math.nan
            curves[m] = (times, slope)
            exponent = "—" if math.isnan(slope) else f"{slope:.2f}"  # one length has no exponent
            print(f"| {m} | " + " | ".join(f"{t:.1f}" for t in times) + f" | {exponent} |")
    if args.plot:
        plot_runtime(args.frames, curves, args.plot)
        print(f"\nplot → {args.plot}")


def plot_runtime(frames: list[int], curves: dict[str, tuple[list[float], float]], out: Path) -> None:
    """Wall time against frames, log-log, one line per method with its fitted exponent."""
    from evaluation.plots import new_figure
    from hcm.io.atomic import atomic_open

    fig = new_figure(figsize=(5.5, 4.0))
    ax = fig.add_subplot()
    for m, (times, slope) in curves.items():
        ax.loglog(frames, times, marker="o", label=f"{m} (exponent {slope:.2f})")
    ax.set_xlabel("frames")
    ax.set_ylabel("wall time (s)")
    ax.set_xticks(frames, [str(f) for f in frames])
    ax.legend()
    ax.grid(True, which="both", alpha=0.3)
    with atomic_open(out, "wb") as f:
        fig.savefig(f, format="png", dpi=120, bbox_inches="tight")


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
    ap.add_argument("--runtime", action="store_true", help="the runtime curve instead of the table")
    ap.add_argument("--frames", type=int, nargs="+", default=[250, 500, 1000, 2000])
    ap.add_argument("--people", type=int, default=4)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--plot", type=Path, default=None, metavar="PNG", help="the runtime curve's log-log plot")
    args = ap.parse_args()
    parse_selection(ap, args)
    default = ("pace", "glamr", "slahmr") if args.runtime else METHODS
    args.methods = tuple(m.strip() for m in args.methods.split(",")) if args.methods else default
    bad = [m for m in args.methods if m not in METHODS]
    if bad:
        ap.error(f"--methods: unknown method {bad[0]!r}; expected among {', '.join(METHODS)}")
    if args.runtime:
        runtime(args)
    elif args.dataset is None or args.work is None:
        ap.error("a DATASET and --work are needed (or --runtime)")
    else:
        table(args)


if __name__ == "__main__":
    main()
