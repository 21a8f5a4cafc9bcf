"""Figures and figures-of-merit for docs/looks_and_textures.md.

    python -m generator.looks_figure docs/img   # writes textures.png and looks.png, prints timings and mesh sizes

``textures.png``: one material per family (seed 0), each tiled 2 × 2 to show the seamless wrap.
``looks.png``: eight sampled looks on the mid-phenotype Anny in its T-pose, front and back, drawn by
a tiny numpy point-splat renderer (texture looked up per sample, Lambert shading), so the figure
does not depend on Blender.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np


def _timing(fn, repeats: int = 3) -> float:
    fn()
    best = np.inf
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def textures_figure(path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from generator.scenes import MATERIAL_FAMILIES
    from generator.scenes.families import material
    from generator.textures import corner_count, paint_material

    cols = 6
    rows = -(-len(MATERIAL_FAMILIES) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(2.2 * cols, 2.4 * rows))
    print("family         ms/512^2  corners(256^2, seeds 0-2: min)")
    for ax, fam in zip(axes.ravel(), MATERIAL_FAMILIES):
        m = material(np.random.default_rng(0), fam)
        img = paint_material(m, size=256)
        ms = _timing(lambda: paint_material(m, size=512)) * 1e3
        corners = min(corner_count(paint_material(material(np.random.default_rng(s), fam), size=256)) for s in range(3))
        print(f"{fam:14s} {ms:8.0f}  {corners:6d}")
        ax.imshow(np.tile(img, (2, 2, 1)))
        ax.set_title(f"{fam} ({m.scale:.2f} m)", fontsize=8)
    for ax in axes.ravel():
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=72)
    plt.close(fig)


def _splat(vertices: np.ndarray, faces: np.ndarray, uv: np.ndarray, tex: np.ndarray, *, back: bool,
           px_per_m: float = 170.0, samples: int = 24, seed: int = 0) -> np.ndarray:
    """Orthographic view along +y (front; the body faces -y) or -y (back), RGB uint8 with white
    background: random barycentric samples per face, nearest sample per pixel wins."""
    rng = np.random.default_rng(seed)
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1, keepdims=True) + 1e-12
    view = np.array([0.0, 1.0, 0.0]) if back else np.array([0.0, -1.0, 0.0])  # towards the viewer
    light = view + np.array([0.3, 0.0, 0.5])
    shade = np.clip(0.35 + 0.75 * (n @ (light / np.linalg.norm(light))), 0.2, 1.0)
    front = n @ view > 0  # back-face culling: holes in the splat must not show the far side
    a, b, c, uv, shade = a[front], b[front], c[front], uv[front], shade[front]
    w = rng.dirichlet([1, 1, 1], size=(len(a), samples))  # (F, S, 3)
    p = np.einsum("fsk,fkd->fsd", w, np.stack([a, b, c], 1)).reshape(-1, 3)
    t = np.einsum("fsk,fkd->fsd", w, uv).reshape(-1, 2)
    s = np.repeat(shade, samples)
    x = -p[:, 0] if back else p[:, 0]
    depth = p[:, 1] * (-1 if back else 1)  # smaller = closer to the viewer
    H, W = int(1.9 * px_per_m), int(1.9 * px_per_m)
    col = np.clip((x * px_per_m + W / 2).astype(int), 0, W - 1)
    row = np.clip((H / 2 - p[:, 2] * px_per_m).astype(int), 0, H - 1)
    order = np.argsort(depth)
    key = row[order] * W + col[order]
    _, first = np.unique(key, return_index=True)  # the closest sample per pixel
    pick = order[first]
    n_tex = tex.shape[0]
    tr = np.clip(((1 - t[pick, 1]) * n_tex).astype(int), 0, n_tex - 1)
    tc = np.clip((t[pick, 0] * n_tex).astype(int), 0, n_tex - 1)
    img = np.full((H * W, 3), 255.0)
    img[row[pick] * W + col[pick]] = tex[tr, tc] * s[pick, None]
    return img.reshape(H, W, 3).astype(np.uint8)


def looks_figure(path: Path, n: int = 8) -> None:
    from PIL import Image

    from generator.looks import body_uv, paint_body_texture, sample_look
    from hcm.body import MID_PHENOTYPE, get_body_model

    body = get_body_model("anny")
    rest = body.forward(MID_PHENOTYPE, np.zeros((1, 3)), np.zeros((1, 23, 3)), np.zeros((1, 3))).vertices[0]
    uv = body_uv(body)
    t0 = time.perf_counter()
    paint_body_texture(sample_look(np.random.default_rng(0)), body)
    print(f"first body texture (builds the cached 1024^2 UV layout): {time.perf_counter() - t0:.2f} s")
    looks = [sample_look(np.random.default_rng(s)) for s in range(n)]
    t0 = time.perf_counter()
    texs = [paint_body_texture(lk, body) for lk in looks]
    print(f"body texture 1024^2, mean over {n} looks: {(time.perf_counter() - t0) / n * 1e3:.0f} ms")
    tiles = []
    for lk, tex in zip(looks, texs):
        front = _splat(rest, body.faces, uv, tex, back=False)
        back = _splat(rest, body.faces, uv, tex, back=True)
        tiles.append(np.concatenate([front, back], axis=0))
        print(f"  {lk.shirt_pattern:7s} {lk.sleeve:5s} sleeves, {lk.lower_kind}")
    Image.fromarray(np.concatenate(tiles, axis=1)).save(path)


def mesh_summary() -> None:
    from generator.meshes import scene_meshes
    from generator.scenes import SCENE_FAMILIES, sample_scene

    print("scene (seed 0)   meshes  triangles  ms")
    for fam in SCENE_FAMILIES:
        scene = sample_scene(fam, np.random.default_rng(0))
        t = time.perf_counter()
        meshes = scene_meshes(scene)
        ms = (time.perf_counter() - t) * 1e3
        print(f"{fam:16s} {len(meshes):6d} {sum(len(m.faces) for m in meshes):10d} {ms:4.0f}")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out_dir", type=Path)
    args = ap.parse_args(argv)
    args.out_dir.mkdir(parents=True, exist_ok=True)
    textures_figure(args.out_dir / "textures.png")
    looks_figure(args.out_dir / "looks.png")
    mesh_summary()


if __name__ == "__main__":
    main()
