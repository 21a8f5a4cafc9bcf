"""``make demo``: the whole pipeline on the embedded defaults, in a few minutes on 2 cores.

1. ``hcm-generate``: 2 sequences of 90 frames at 320×180, preview quality (Workbench), 2–3 people;
2. ``hcm-perceive``: simulated detectors and SLAM with the ``paper`` noise preset;
3. ``hcm-baseline direct``: the paper's "HybrIK + SLAM" row (per-frame bodies moved into the world
   with the SLAM cameras, as they are);
4. ``hcm-baseline pace``: the PACE optimiser on the same observations, with fewer steps a stage than the
   paper's 500 (said so on screen) so that the demo stays short;
5. ``hcm-eval``: the metrics of both, results.json, results_pace.json and the paper-style tables;
6. ``hcm-leaderboard``: board.md and board.html (both rows, trajectories, bars by camera heuristic).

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
METHOD = "HybrIK + SLAM (direct)"
#: PACE's steps a stage in the demo (the paper: 500; docs/pace.md has the full run's figures).
DEMO_PACE_STEPS = 100


def run(out: Path, *, seed: int = 0, workers: int = 2, pace_steps: int = DEMO_PACE_STEPS) -> dict:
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
    # force: a demo run again over its own output perceives again, so its old predictions are stale
    run_method(get_method("direct"), out / "observations", out / "predictions", options=None, force=True,
               seed=seed, progress=False)
    from baselines.pace.config import PaceConfig
    from baselines.pace.method import PaceOptions

    print(f"PACE: {pace_steps} steps a stage (the paper: 500), to keep the demo short")
    run_method(get_method("pace"), out / "observations", out / "predictions_pace",
               options=PaceOptions(config=PaceConfig().with_steps(pace_steps)), force=True, seed=seed, progress=False)
    results = evaluate(out / "predictions", out / "dataset", seed=seed).to_dict()
    results["method"] = METHOD
    write_json(out / "results.json", results, sort_keys=False)
    pace = evaluate(out / "predictions_pace", out / "dataset", seed=seed).to_dict()
    pace["method"] = f"PACE ({pace_steps} steps a stage)"
    write_json(out / "results_pace.json", pace, sort_keys=False)
    table = markdown_table(results)
    pace_table = markdown_table(pace)
    write_text(out / "results.md", f"{METHOD}\n\n{table}\n\n{pace['method']}\n\n{pace_table}\n")
    entries = load_entries([out / "results.json", out / "results_pace.json"])
    for board in ("board.md", "board.html"):
        write_board(entries, out / board)
    print(f"\n{METHOD}\n")
    print(table)
    for line in summary_lines(results):
        print(line)
    print(f"\n{pace['method']}\n")
    print(pace_table)
    print(f"\nmade in {time.perf_counter() - t0:.0f} s")
    print(f"dataset:      {out / 'dataset'}   (look: {out / 'dataset' / 'contact_sheet.png'})")
    print(f"observations: {out / 'observations'}")
    print(f"predictions:  {out / 'predictions'}  (PACE: {out / 'predictions_pace'})")
    print(f"results:      {out / 'results.json'}, {out / 'results_pace.json'}  (tables: {out / 'results.md'})")
    print(f"leaderboard:  {out / 'board.html'}  (and {out / 'board.md'})")
    print("redo by hand: hcm-generate --n 2 --frames 90 --resolution 320x180 --people 2-3 --quality preview "
          f"--out {out / 'dataset'}; hcm-perceive {out / 'dataset'} --out {out / 'observations'}; "
          f"hcm-baseline direct --obs {out / 'observations'} --out {out / 'predictions'} --force; "
          f"hcm-baseline pace --obs {out / 'observations'} --out {out / 'predictions_pace'} --steps {pace_steps} --force; "
          f"hcm-eval {out / 'predictions'} --out {out / 'results.json'}; "
          f"hcm-eval {out / 'predictions_pace'} --out {out / 'results_pace.json'}; "
          f"hcm-leaderboard {out / 'results.json'} {out / 'results_pace.json'} --out {out / 'board.html'}")
    return results


def main(argv: list[str] | None = None) -> int:
    from hcm.errors import HCMInputError

    ap = argparse.ArgumentParser(prog="python -m hcm_demo", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=Path("demo_out"))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--pace-steps", type=int, default=DEMO_PACE_STEPS, help="PACE's steps a stage (the paper: 500)")
    args = ap.parse_args(argv)
    try:
        run(args.out, seed=args.seed, workers=args.workers, pace_steps=args.pace_steps)
    except HCMInputError as e:
        print(f"demo: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
