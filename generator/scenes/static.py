"""The self-contained static scene of a sequence (:class:`hcm.io.scene.StaticScene`) from the generator's
scene, for ``seq_XXXXX/scene_static.npz``.

    write_static_scene(seq_dir / STATIC_SCENE_FILE, static_scene(content.scene))

A procedural :class:`~generator.scenes.Scene` keeps its analytic terrain and its primitives; a
:class:`~generator.scenes.user.UserScene` gives its height map and its obstacle meshes (with the sample
spacing its distance bound used). Either way the file's queries answer bit for bit as the scene
(``tests/test_static_scene.py``), without the generator and without the user's file.
"""

from __future__ import annotations

import numpy as np

from hcm.io.scene import GridTerrain, Mesh, NavCells, Primitives, StaticScene, WaveTerrain


def static_scene(scene) -> StaticScene:
    """The :class:`StaticScene` of a procedural ``Scene`` or a ``UserScene``."""
    nav = NavCells(scene.navigable.origin, scene.navigable.cell, scene.navigable.cells)
    common = dict(id=scene.id, family=scene.family, extent=scene.extent, indoor=scene.indoor, navigable=nav)
    if scene.family == "user":
        origin, cell, heights = scene.height_map()
        meshes = [Mesh(m.vertices, m.faces) for m in scene.meshes if m.role == "obstacle"]
        return StaticScene(terrain=GridTerrain(origin, cell, heights), meshes=meshes,
                           mesh_spacing=scene.obstacles.spacing, **common)
    t = scene.terrain
    terrain = WaveTerrain(t.base, t.grade, [[w.amplitude, w.kx, w.ky, w.phase] for w in t.waves])
    obs = scene.obstacles
    prims = Primitives([o.shape for o in obs], np.array([o.center for o in obs], dtype=np.float64).reshape(-1, 3),
                       np.array([o.size for o in obs], dtype=np.float64).reshape(-1, 3),
                       np.array([o.yaw for o in obs], dtype=np.float64))
    return StaticScene(terrain=terrain, primitives=prims, **common)


__all__ = ["static_scene"]
