"""Frame-to-frame consistency of the preview renders, per Workbench anti-aliasing mode: what a feature
tracker (COLMAP, DROID-SLAM) sees of the static scene.

    python benchmarks/frame_consistency.py [--frames 12] [--resolution 640x360] [--modes FXAA 8]

One fixed sequence (seed 0, index 0, handheld camera) is rendered once per mode, each in a fresh
process. For every pair of adjacent frames, each static-scene pixel of frame t (no person in either
frame) is moved into frame t+1 with the ground-truth depth and cameras, and the high-pass detail
(image minus its Gaussian blur of σ px) of the two frames is correlated there. A render whose texture
detail shimmers (sampled without mipmaps) scores low at small σ even though its geometry is exact.
Also printed: the RGB pass's seconds per frame and the render.json timings, all from this one run.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.ndimage import gaussian_filter, map_coordinates

SIGMAS = (1.0, 2.0, 4.0)


def pair_consistency(gray_a: np.ndarray, gray_b: np.ndarray, depth_a: np.ndarray, static_a: np.ndarray,
                     static_b: np.ndarray, K_a, R_a, t_a, K_b, R_b, t_b) -> dict[float, float]:
    """Correlation of high-pass detail ``{σ: r}`` between frame a's static pixels and where they land in b.

    ``gray_* (H, W)``, ``depth_a (H, W)`` planar depth (inf = no hit), ``static_* (H, W)`` bool (no person);
    cameras as docs/conventions.md (K, world-to-camera R, t).
    """
    H, W = gray_a.shape
    v, u = np.mgrid[0:H, 0:W]
    ok = np.isfinite(depth_a) & static_a
    z = depth_a[ok]
    X_cam = np.stack([(u[ok] - K_a[0, 2]) / K_a[0, 0] * z, (v[ok] - K_a[1, 2]) / K_a[1, 1] * z, z], -1)
    X_b = (X_cam - t_a) @ R_a @ R_b.T + t_b
    ub = K_b[0, 0] * X_b[:, 0] / X_b[:, 2] + K_b[0, 2]
    vb = K_b[1, 1] * X_b[:, 1] / X_b[:, 2] + K_b[1, 2]
    inside = (X_b[:, 2] > 0) & (ub > 2) & (ub < W - 3) & (vb > 2) & (vb < H - 3)
    inside[inside] &= static_b[np.round(vb[inside]).astype(int), np.round(ub[inside]).astype(int)]
    out = {}
    for s in SIGMAS:
        hp_a = (gray_a - gaussian_filter(gray_a, s))[ok][inside]
        hp_b = map_coordinates(gray_b - gaussian_filter(gray_b, s), [vb[inside], ub[inside]], order=1)
        out[s] = float(np.corrcoef(hp_a, hp_b)[0, 1])
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=12)
    ap.add_argument("--resolution", default="640x360")
    ap.add_argument("--modes", nargs="+", default=["FXAA", "8"])
    args = ap.parse_args()
    from generator.pipeline import body_tracks, build_render_job
    from generator.render.blender import save_job
    from generator.spec import GeneratorConfig, make_spec, realize
    from hcm.io.frames import (
        DEPTH_DIR,
        MASK_DIR,
        RGB_DIR,
        frame_path,
        read_depth_exr,
        read_mask_png,
        read_rgb_png,
    )

    width, height = (int(x) for x in args.resolution.split("x"))
    spec = make_spec(GeneratorConfig(seed=0, n_frames=args.frames, width=width, height=height, camera="handheld"), 0)
    content = realize(spec)
    job = build_render_job(content, body_tracks(content), quality="preview")
    cam = content.camera
    rows = []
    with tempfile.TemporaryDirectory(prefix="hcm-consistency-") as tmp:
        for mode in args.modes:
            out = Path(tmp) / mode
            save_job(replace(job, preview_aa=mode), Path(tmp) / f"{mode}.npz")
            subprocess.run([sys.executable, "-m", "generator.render.blender", str(Path(tmp) / f"{mode}.npz"), str(out),
                            "--no-unoccluded"], check=True, capture_output=True)
            timing = json.loads((out / "render.json").read_text())
            gray = [read_rgb_png(frame_path(out, RGB_DIR, i)).astype(np.float64).mean(-1) for i in range(args.frames)]
            static = [read_mask_png(frame_path(out, MASK_DIR, i)) == 0 for i in range(args.frames)]
            scores = [pair_consistency(gray[i], gray[i + 1], read_depth_exr(frame_path(out, DEPTH_DIR, i)), static[i],
                                       static[i + 1], cam.K[i], cam.R_cw[i], cam.t_cw[i], cam.K[i + 1], cam.R_cw[i + 1],
                                       cam.t_cw[i + 1]) for i in range(args.frames - 1)]
            rows.append((mode, {s: float(np.mean([c[s] for c in scores])) for s in SIGMAS}, timing))
    print(f"sequence {spec.name} (seed 0, handheld), {args.frames} frames at {width}x{height}, preview\n")
    print("| anti-aliasing | " + " | ".join(f"r at σ={s:g} px" for s in SIGMAS) + " | RGB s/frame |")
    print("|---|" + "---|" * (len(SIGMAS) + 1))
    for mode, r, timing in rows:
        rgb = timing.get("rgb_seconds", float("nan")) / args.frames
        print(f"| {mode} | " + " | ".join(f"{r[s]:.3f}" for s in SIGMAS) + f" | {rgb:.2f} |")


if __name__ == "__main__":
    main()
