"""Frames per second of ``hcm-generate`` for preview and final quality, and the share of wall time spent
outside Blender's render call (issue 4 target: at most 10%).

    python benchmarks/render_speed.py [--frames 60] [--final-frames 8] [--resolution 640x360] [--people 3]
        [--final-lighting physical simple] [--motion-blur 0 0.5]

One sequence per quality, drawn from a fixed spec, written to a temporary folder through the real
pipeline (``generate_sequence``: bodies, textures, render, ground truth, USD). The figures all come from
one run on this machine and are printed as a table:

- ``fps``: frames / wall time of the whole sequence;
- ``render calls``: time inside ``bpy.ops.render.render`` (RGB, id and solo passes);
- ``outside``: 1 - render calls / wall time, overall and without the USD export;
- ``device``: what rendered it: ``CPU``, or for ``final`` the Cycles GPU backend Blender found (OptiX
  first, then CUDA, HIP, Metal; generator/render/gpu.py);
- ``frame s``: the median seconds of a frame's render loop (RGB, id and solo passes; metering and the
  physical sky's probes are once a sequence, outside it), and for each ``final`` row its ratio to the first
  ``final`` row of the same run: ``--final-lighting simple physical`` measures what the physical sky and the
  area lamps cost a frame (issue 15: at most 1.5x), ``--motion-blur 0 0.5`` what blur costs.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

from generator.pipeline import generate_sequence
from generator.render.sky import FINAL_LIGHTINGS
from generator.spec import GeneratorConfig, make_spec


def run(quality: str, frames: int, width: int, height: int, people: int, *, usd: bool,
        final_lighting: str = "physical", motion_blur: float = 0.0) -> dict:
    spec = make_spec(GeneratorConfig(seed=11, n_frames=frames, width=width, height=height, people=(people, people),
                                     camera="orbit"), 0)
    with tempfile.TemporaryDirectory(prefix="hcm-render-speed-") as tmp:
        t0 = time.perf_counter()
        res = generate_sequence(spec, Path(tmp), quality=quality, samples=16, denoise=True, usd=usd,
                                final_lighting=final_lighting, motion_blur=motion_blur)
        wall = time.perf_counter() - t0
        log = json.loads((res.path / "render_log.json").read_text())
    t = res.timings
    label = quality if quality == "preview" else f"final {final_lighting}" + (f", blur {motion_blur:g}" if motion_blur else "")
    return {"quality": label, "frames": frames, "wall": wall, "fps": frames / wall, "render_calls": t["render_calls"],
            "usd": t.get("usd", 0.0), "timings": t, "device": res.device,
            "frame_s": float(statistics.median(log["per_frame_s"]))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--final-frames", type=int, default=8)
    ap.add_argument("--resolution", default="640x360")
    ap.add_argument("--people", type=int, default=3)
    ap.add_argument("--no-final", action="store_true")
    ap.add_argument("--final-lighting", nargs="+", default=["physical"], choices=FINAL_LIGHTINGS,
                    help="final rows, one per lighting (default physical)")
    ap.add_argument("--motion-blur", nargs="+", type=float, default=[0.0], metavar="SHUTTER",
                    help="final rows, one per shutter (default 0: none)")
    ap.add_argument("--no-preview", action="store_true")
    args = ap.parse_args()
    w, h = (int(v) for v in args.resolution.split("x"))
    rows = [] if args.no_preview else [run("preview", args.frames, w, h, args.people, usd=True)]
    if not args.no_final:
        for lighting in args.final_lighting:
            for shutter in args.motion_blur:
                rows.append(run("final", args.final_frames, w, h, args.people, usd=True, final_lighting=lighting,
                                motion_blur=shutter))
    print(f"\n{w}x{h}, {args.people} people, Anny bodies, textured procedural scene\n")
    print("| quality | device | frames | wall s | fps | frame s | vs first final | in render calls s | outside render calls "
          "| outside, without USD |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    first_final = next((r["frame_s"] for r in rows if r["quality"] != "preview"), None)
    for r in rows:
        out = 1 - r["render_calls"] / r["wall"]
        out_no_usd = 1 - r["render_calls"] / (r["wall"] - r["usd"])
        ratio = "" if r["quality"] == "preview" else f"{r['frame_s'] / first_final:.2f}x"
        print(f"| {r['quality']} | {r['device']} | {r['frames']} | {r['wall']:.1f} | {r['fps']:.2f} | {r['frame_s']:.2f} | "
              f"{ratio} | {r['render_calls']:.1f} | {out:.1%} | {out_no_usd:.1%} |")
    print("\nstage timings (s):")
    for r in rows:
        print(f"  {r['quality']}: " + ", ".join(f"{k} {v:.2f}" for k, v in r["timings"].items()))


if __name__ == "__main__":
    main()
