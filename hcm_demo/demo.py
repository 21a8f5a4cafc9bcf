"""``make demo``: the whole pipeline on the embedded defaults, in a few minutes on 2 cores.

1. ``hcm-generate``: 2 sequences of 90 frames at 320×180, preview quality (Workbench), 2–3 people;
2. ``hcm-perceive``: simulated detectors and SLAM with the ``paper`` noise preset;
3. ``hcm-baseline direct``: the paper's "HybrIK + SLAM" row (per-frame bodies moved into the world
   with the SLAM cameras, as they are);
4. ``hcm-baseline glamr``, ``slahmr`` and ``pace``: the GLAMR-style and SLAHMR-style baselines and the PACE
   optimiser on the same observations, each with fewer steps than its full schedule (said so on screen)
   so that the demo stays short;
5. ``hcm-eval``: the metrics of each, results.json, results_glamr.json, results_slahmr.json,
   results_pace.json and the paper-style tables;
6. ``hcm-leaderboard``: board.md and board.html (the four rows beside the paper's, trajectories, bars by
   camera heuristic).

Every step is the library call behind the command named, so the printed commands redo it by hand.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from evaluation.evaluate import evaluate
from evaluation.leaderboard import load_entries, write_board
from evaluation.report import markdown_table, summary_lines
from hcm.io.atomic import write_json, write_text

#: What the demo generates: the issue's "2 short sequences (about 90 frames, 320×180, preview)".
DEMO_SEQUENCES, DEMO_FRAMES, DEMO_SIZE = 2, 90, (320, 180)
#: PACE's steps a stage in the demo (the paper: 500; docs/pace.md has the full run's figures).
DEMO_PACE_STEPS = 100
#: GLAMR-style's refinement steps in the demo (GLAMR: 500; docs/baselines.md).
DEMO_GLAMR_STEPS = 200
#: SLAHMR-style's schedule in the demo, shortened from SLAHMR's (30 and 60 steps, chunks of 20 and 20,
#: 20 inner iterations), which takes about ten minutes a sequence here (docs/baselines.md).
DEMO_SLAHMR = {"root_iters": 10, "smooth_iters": 20, "init_steps": 5, "chunk_steps": 5, "lbfgs_max_iter": 5}


def _rows(pace_steps: int, glamr_steps: int, slahmr: dict) -> list[tuple[str, str, object, str]]:
    """The demo's rows: (method, label on the board, options, what is shortened, said on screen)."""
    from baselines.glamr.method import GlamrOptions
    from baselines.pace.config import PaceConfig
    from baselines.pace.method import PaceOptions
    from baselines.slahmr.method import SlahmrOptions

    short = ", ".join(f"{k.replace('_', '-')} {v}" for k, v in slahmr.items())
    return [
        ("direct", "direct (HybrIK + SLAM)", None, ""),
        ("glamr", f"glamr (GLAMR-style, {glamr_steps} steps)", GlamrOptions(steps=glamr_steps),
         f"GLAMR-style: {glamr_steps} refinement steps (GLAMR: 500)"),
        ("slahmr", "slahmr (SLAHMR-style, a short schedule)", SlahmrOptions(**slahmr),
         f"SLAHMR-style: a short schedule ({short}; SLAHMR: root-iters 30, smooth-iters 60, init-steps 20, "
         "chunk-steps 20, lbfgs-max-iter 20)"),
        ("pace", f"pace ({pace_steps} steps a stage)", PaceOptions(config=PaceConfig().with_steps(pace_steps)),
         f"PACE: {pace_steps} steps a stage (the paper: 500)"),
    ]


def _flags(method: str, options) -> str:
    """The command-line flags that give ``options`` (for the printed commands)."""
    if method == "pace":
        return f" --steps {options.config.stages[0].steps}"
    if method == "glamr":
        return f" --steps {options.steps}"
    if method == "slahmr":
        return "".join(f" --{k.replace('_', '-')} {getattr(options, k)}" for k in DEMO_SLAHMR)
    return ""


def run(out: Path, *, seed: int = 0, workers: int = 2, pace_steps: int = DEMO_PACE_STEPS,
        glamr_steps: int = DEMO_GLAMR_STEPS, slahmr: dict | None = None) -> dict:
    """The demo into ``out``; returns the direct baseline's results (``hcm-eval``'s dictionary)."""
    from baselines.perception.perceive import perceive_dataset
    from baselines.runner import get_method, run_method
    from generator.dataset import GenerateOptions, generate_dataset
    from generator.spec import GeneratorConfig

    out = Path(out)
    t0 = time.perf_counter()
    config = GeneratorConfig(seed=seed, n_frames=DEMO_FRAMES, width=DEMO_SIZE[0], height=DEMO_SIZE[1], people=(2, 3),
                             quality="preview")
    status = generate_dataset(config, out / "dataset", n=DEMO_SEQUENCES,
                              options=GenerateOptions(quality="preview", workers=workers))
    if status != 0:
        raise RuntimeError(f"hcm-generate failed (status {status}); see {out / 'dataset' / '.logs'}")
    perceive_dataset(out / "dataset", out / "observations", noise="paper", seed=seed)
    rows = _rows(pace_steps, glamr_steps, DEMO_SLAHMR if slahmr is None else slahmr)
    results, files, tables = {}, [], []
    for method, label, options, shortened in rows:
        if shortened:
            print(f"{shortened}, to keep the demo short")
        pred = out / ("predictions" if method == "direct" else f"predictions_{method}")
        # force: a demo run again over its own output perceives again, so its old predictions are stale
        run_method(get_method(method), out / "observations", pred, options=options, force=True, seed=seed,
                   progress=False)
        res = evaluate(pred, out / "dataset", seed=seed).to_dict()
        res["method"] = label
        name = "results.json" if method == "direct" else f"results_{method}.json"
        write_json(out / name, res, sort_keys=False)
        results[method] = res
        files.append(out / name)
        tables.append(f"{label}\n\n{markdown_table(res)}")
    write_text(out / "results.md", "\n\n".join(tables) + "\n")
    entries = load_entries(files)
    for board in ("board.md", "board.html"):
        write_board(entries, out / board)
    print(f"\n{tables[0]}")
    for line in summary_lines(results["direct"]):
        print(line)
    for table in tables[1:]:
        print(f"\n{table}")
    print(f"\nmade in {time.perf_counter() - t0:.0f} s")
    print(f"dataset:      {out / 'dataset'}   (look: {out / 'dataset' / 'contact_sheet.png'})")
    print(f"observations: {out / 'observations'}")
    print(f"predictions:  {out / 'predictions'}  (the others: {out / 'predictions_*'})")
    print(f"results:      {', '.join(str(f) for f in files)}  (tables: {out / 'results.md'})")
    print(f"leaderboard:  {out / 'board.html'}  (and {out / 'board.md'})")
    redo = [f"hcm-generate --n 2 --frames 90 --resolution 320x180 --people 2-3 --quality preview --out {out / 'dataset'}",
            f"hcm-perceive {out / 'dataset'} --out {out / 'observations'}"]
    for (method, _, options, _), f in zip(rows, files):
        pred = out / ("predictions" if method == "direct" else f"predictions_{method}")
        redo += [f"hcm-baseline {method} --obs {out / 'observations'} --out {pred}{_flags(method, options)} --force",
                 f"hcm-eval {pred} --out {f}"]
    redo.append(f"hcm-leaderboard {' '.join(str(f) for f in files)} --out {out / 'board.html'}")
    print("redo by hand: " + "; ".join(redo))
    return results["direct"]


def main(argv: list[str] | None = None) -> int:
    from hcm.errors import HCMInputError

    ap = argparse.ArgumentParser(prog="python -m hcm_demo", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=Path("demo_out"))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--pace-steps", type=int, default=DEMO_PACE_STEPS, help="PACE's steps a stage (the paper: 500)")
    ap.add_argument("--glamr-steps", type=int, default=DEMO_GLAMR_STEPS, help="GLAMR-style's steps (GLAMR: 500)")
    args = ap.parse_args(argv)
    try:
        run(args.out, seed=args.seed, workers=args.workers, pace_steps=args.pace_steps, glamr_steps=args.glamr_steps)
    except HCMInputError as e:
        print(f"demo: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
