"""Frames per second of ``hcm-generate`` for preview and final quality, and the share of wall time spent
outside Blender's render call (issue 4 target: at most 10%).

    python benchmarks/render_speed.py [--frames 60] [--final-frames 8] [--resolution 640x360] [--people 3]

One sequence per quality, drawn from a fixed spec, written to a temporary folder through the real
pipeline (``generate_sequence``: bodies, textures, render, ground truth, USD). The figures all come from
one run on this machine and are printed as a table:

- ``fps``: frames / wall time of the whole sequence;
- ``render calls``: time inside ``bpy.ops.render.render`` (RGB, id and solo passes);
- ``outside``: 1 - render calls / wall time, overall and without the USD export;
- ``device``: what rendered it: ``CPU``, or for ``final`` the Cycles GPU backend Blender found (OptiX
  first, then CUDA, HIP, Metal; generator/render/gpu.py).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from generator.pipeline import generate_sequence
from generator.spec import GeneratorConfig, make_spec


def run(quality: str, frames: int, width: int, height: int, people: int, *, usd: bool) -> dict:
    spec = make_spec(GeneratorConfig(seed=11, n_frames=frames, width=width, height=height, people=(people, people),
                                     camera="orbit"), 0)
    with tempfile.TemporaryDirectory(prefix="hcm-render-speed-") as tmp:
        t0 = time.perf_counter()
        res = generate_sequence(spec, Path(tmp), quality=quality, samples=16, denoise=True, usd=usd)
        wall = time.perf_counter() - t0
    t = res.timings
    return {"quality": quality, "frames": frames, "wall": wall, "fps": frames / wall, "render_calls": t["render_calls"],
            "usd": t.get("usd", 0.0), "timings": t, "device": res.device}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--final-frames", type=int, default=8)
    ap.add_argument("--resolution", default="640x360")
    ap.add_argument("--people", type=int, default=3)
    ap.add_argument("--no-final", action="store_true")
    args = ap.parse_args()
    w, h = (int(v) for v in args.resolution.split("x"))
    rows = [run("preview", args.frames, w, h, args.people, usd=True)]
    if not args.no_final:
        rows.append(run("final", args.final_frames, w, h, args.people, usd=True))
    print(f"\n{w}x{h}, {args.people} people, Anny bodies, textured procedural scene\n")
    print("| quality | device | frames | wall s | fps | in render calls s | outside render calls | outside, without USD |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        out = 1 - r["render_calls"] / r["wall"]
        out_no_usd = 1 - r["render_calls"] / (r["wall"] - r["usd"])
        print(f"| {r['quality']} | {r['device']} | {r['frames']} | {r['wall']:.1f} | {r['fps']:.2f} | {r['render_calls']:.1f} | "
              f"{out:.1%} | {out_no_usd:.1%} |")
    print("\nstage timings (s):")
    for r in rows:
        print(f"  {r['quality']}: " + ", ".join(f"{k} {v:.2f}" for k, v in r["timings"].items()))


if __name__ == "__main__":
    main()
