"""What a generated dataset cost and holds, from its own files (docs/generator.md quotes it).

    python benchmarks/dataset_report.py DATASET [--exclude seq_00004 ...]

Prints per sequence the scene family, camera heuristic, people, worker seconds, the CPU cores its worker
kept busy (process CPU seconds over wall seconds, where render_log.json records them) and the size of
``scene.usdc``; then the seconds per stage summed over the sequences (from each ``render_log.json``)
and the share of worker time spent outside Blender's render calls, overall and within the render loop.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

#: Stages of ``generate_sequence`` that together make a sequence's worker time.
STAGES = ("spec_and_bodies", "render_job", "render", "ground_truth", "usd")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dataset", type=Path)
    ap.add_argument("--exclude", nargs="*", default=[],
                    help="sequences left out of the totals (say why where the figure is quoted: a worker "
                         "paused mid-sequence counts the pause as its wall time)")
    args = ap.parse_args()
    totals: dict[str, float] = {}
    size = usd_size = 0
    n_frames = n_people = 0
    seqs = sorted(p for p in args.dataset.glob("seq_*") if (p / "render_log.json").is_file()
                  and p.name not in args.exclude)
    cpu = wall_cpu = 0.0
    per_sequence: list[float] = []
    print("| sequence | scene | camera | people | worker s | in render calls s | CPU cores busy | scene.usdc MB |")
    print("|---|---|---|---|---|---|---|---|")
    for seq in seqs:
        meta = json.loads((seq / "meta.json").read_text())
        log = json.loads((seq / "render_log.json").read_text())
        timings = log["timings_s"]
        cores = "—"  # render logs before the process CPU time was recorded
        if "cpu" in log:
            cpu, wall_cpu = cpu + log["cpu"]["process_s"], wall_cpu + log["cpu"]["wall_s"]
            cores = f"{log['cpu']['process_s'] / log['cpu']['wall_s']:.2f}"
        for k, v in timings.items():
            totals[k] = totals.get(k, 0.0) + v
        usd = (seq / "scene.usdc").stat().st_size if (seq / "scene.usdc").is_file() else 0
        usd_size += usd
        size += sum(f.stat().st_size for f in seq.rglob("*") if f.is_file())
        n_frames += meta["n_frames"]
        n_people += len(meta["people"])
        per_sequence.append(sum(timings.get(k, 0.0) for k in STAGES))
        print(f"| {seq.name} | {meta['scene_family']} | {meta['camera']['heuristic']} | {len(meta['people'])} | "
              f"{per_sequence[-1]:.0f} | {timings['render_calls']:.0f} | {cores} | "
              f"{usd / 1e6:.0f} |")
    if not seqs:
        print("no sequence with a render_log.json")
        return
    wall = sum(totals.get(k, 0.0) for k in STAGES)
    print(f"\n{len(seqs)} sequences, {n_frames} frames, {n_people} people; {size / 1e9:.1f} GB "
          f"(scene.usdc {usd_size / 1e9:.1f} GB)")
    print("worker seconds by stage: " + ", ".join(f"{k} {v:.0f}" for k, v in totals.items()))
    print(f"worker seconds a sequence: {min(per_sequence):.0f} to {max(per_sequence):.0f}, mean "
          f"{wall / len(seqs):.0f}; {n_frames / wall:.2f} frames/s per worker")
    print(f"outside Blender's render calls: {1 - totals['render_calls'] / wall:.1%} of the worker time; "
          f"{totals['render_outside_calls'] / totals['render']:.1%} within the render loop")
    if wall_cpu:
        print(f"CPU cores a worker kept busy: {cpu / wall_cpu:.2f} (process CPU seconds / wall seconds, over the "
              "sequences that record them)")


if __name__ == "__main__":
    main()
