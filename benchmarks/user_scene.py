"""Load and query times of a user scene, as quoted in docs/user_scenes.md.

    python benchmarks/user_scene.py

A 100 m x 100 m USD stage (a 200 x 200 quad terrain, a NavArea, 60 boxes) written to a temporary
folder with the test suite's USD helpers, then loaded and queried at 100k random points.
"""
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the tests' USD helpers
from tests.test_user_scene import _usda, _box, _quad
from generator.scenes.user import load_user_scene

rng = np.random.default_rng(0)
n = 200  # terrain grid: n x n quads over 100 m x 100 m
xs = np.linspace(-50, 50, n + 1)
X, Y = np.meshgrid(xs, xs)
Z = 0.3 * np.sin(0.15 * X) * np.cos(0.1 * Y)
pts = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])
idx = []
for i in range(n):
    for j in range(n):
        a = i * (n + 1) + j
        idx += [a, a + 1, a + n + 2, a + n + 1]
meshes = [("Terrain", "Grid", pts, [4] * (n * n), idx, (0.3, 0.5, 0.2), (0, 0, 0)),
          ("NavArea", "Plane", *_quad(-40, -40, 40, 40, -1.0), (1, 1, 1), (0, 0, 0))]
for k in range(60):
    half = rng.uniform(0.5, 2.0, 3)
    c = (rng.uniform(-40, 40), rng.uniform(-40, 40), half[2])
    meshes.append((f"Box{k}", "Mesh", *_box(half), (0.5, 0.5, 0.5), c))
tmp = Path(tempfile.mkdtemp(prefix="hcm-user-scene-")) / "big.usda"
tmp.write_text(_usda(meshes))
t = time.perf_counter()
s = load_user_scene(tmp)
t_load = time.perf_counter() - t
print(f"scene 100 m x 100 m, {2*n*n} terrain triangles, 60 boxes: load {t_load:.2f} s, "
      f"height map {s._H.shape} cells of {s._hcell*100:.1f} cm, {s.obstacles.n_samples} obstacle samples "
      f"(spacing {s.obstacles.spacing*100:.1f} cm, h {s.obstacles.h*100:.2f} cm), "
      f"navigable share {s.navigable.share():.3f} of {s.navigable.shape}")
p = np.column_stack([rng.uniform(-50, 50, (100000, 2)), rng.uniform(0, 4, 100000)])
t = time.perf_counter(); s.obstacle_distance(p); t_d = time.perf_counter() - t
t = time.perf_counter(); s.terrain_height(p[:, :2]); t_h = time.perf_counter() - t
print(f"100k points: obstacle_distance {t_d*1000:.0f} ms, terrain_height {t_h*1000:.1f} ms")
zt = 0.3 * np.sin(0.15 * p[:, 0]) * np.cos(0.1 * p[:, 1])
inside_nav = np.all(np.abs(p[:, :2]) < 40, axis=1)
print(f"terrain_height max error vs analytic surface (outside NavArea, which lies below): "
      f"{np.abs(s.terrain_height(p[~inside_nav, :2]) - zt[~inside_nav]).max()*1000:.1f} mm")
