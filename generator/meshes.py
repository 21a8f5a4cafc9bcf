"""Renderable triangle meshes of a :class:`~generator.scenes.Scene` (plain numpy, any renderer).

    meshes = scene_meshes(scene)     # the terrain first, then one MeshData per obstacle

World frame (metres, +Z up). Triangles are wound counter-clockwise seen from outside, so
``cross(b - a, c - a)`` points out of the solid (up for the terrain). UVs are per face corner in
texture repeats, ``metres / material.scale``, so a texture of :func:`generator.textures.paint_material`
repeated by the renderer shows bricks, tiles and planks at their real size; the cylinder's and the
sphere's wrap seam carry their own corners (u runs to the full circumference there).
See ``docs/looks_and_textures.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from generator.scenes.model import Material, Obstacle, Scene
from hcm.errors import HCMInputError


@dataclass
class MeshData:
    """One mesh.

    Attributes:
        name: unique within a scene (``terrain``, ``obstacle_003_bench``).
        vertices: ``(V, 3)`` float64 world positions, metres.
        faces: ``(F, 3)`` int64 vertex indices, counter-clockwise seen from outside.
        uv: ``(F, 3, 2)`` float64 per-corner texture coordinates in repeats (metres / scale).
        material: the surface, None for an untextured mesh.
    """

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    uv: np.ndarray
    material: Material | None

    def face_normals(self) -> np.ndarray:
        """Unit face normals ``(F, 3)`` (outward)."""
        a, b, c = (self.vertices[self.faces[:, k]] for k in range(3))
        n = np.cross(b - a, c - a)
        return n / np.linalg.norm(n, axis=1, keepdims=True)

    def face_centroids(self) -> np.ndarray:
        """``(F, 3)``."""
        return self.vertices[self.faces].mean(axis=1)


def _mesh(name: str, v: np.ndarray, f: np.ndarray, uv_m: np.ndarray, material: Material | None) -> MeshData:
    scale = material.scale if material is not None else 1.0
    return MeshData(name, np.ascontiguousarray(v, dtype=np.float64), np.ascontiguousarray(f, dtype=np.int64),
                    np.ascontiguousarray(uv_m / scale, dtype=np.float64), material)


def _grid_faces(nu: int, nv: int) -> np.ndarray:
    """Two CCW triangles per cell of a ``(nv + 1) × (nu + 1)`` row-major vertex grid ``(2 nu nv, 3)``
    (CCW when u runs along +x and v along +y seen from +z)."""
    i, j = np.meshgrid(np.arange(nv), np.arange(nu), indexing="ij")
    v00 = (i * (nu + 1) + j).ravel()
    v10, v01 = v00 + 1, v00 + nu + 1
    v11 = v01 + 1
    return np.concatenate([np.stack([v00, v10, v11], 1), np.stack([v00, v11, v01], 1)])


# --------------------------------------------------------------------------------------------- terrain
def terrain_mesh(scene: Scene, *, cell: float = 0.5) -> MeshData:
    """The ground over ``scene.extent`` as a height-field grid of about ``cell`` metres.

    Vertices lie exactly on ``scene.terrain_height``; UVs are world ``xy / ground_material.scale``.
    """
    if not (isinstance(cell, (int, float)) and 0.01 <= cell <= 50.0):
        raise HCMInputError(f"cell: expected a terrain cell size in [0.01, 50] m, got {cell!r}")
    x0, y0, x1, y1 = scene.extent
    nu, nv = max(1, math.ceil((x1 - x0) / cell)), max(1, math.ceil((y1 - y0) / cell))
    X, Y = np.meshgrid(np.linspace(x0, x1, nu + 1), np.linspace(y0, y1, nv + 1))
    xy = np.stack([X.ravel(), Y.ravel()], axis=1)
    v = np.concatenate([xy, scene.terrain_height(xy)[:, None]], axis=1)
    f = _grid_faces(nu, nv)
    return _mesh("terrain", v, f, xy[f], scene.ground_material)


# --------------------------------------------------------------------------------------------- primitives
def _box(ob: Obstacle) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    hx, hy, hz = (0.5 * s for s in ob.size)
    # Each face: origin corner, edge along u, edge along v, with u × v outward.
    faces = [
        ((-hx, -hy, -hz), (2 * hx, 0, 0), (0, 0, 2 * hz)),   # -y side
        ((hx, -hy, -hz), (0, 2 * hy, 0), (0, 0, 2 * hz)),    # +x side
        ((hx, hy, -hz), (-2 * hx, 0, 0), (0, 0, 2 * hz)),    # +y side
        ((-hx, hy, -hz), (0, -2 * hy, 0), (0, 0, 2 * hz)),   # -x side
        ((-hx, -hy, hz), (2 * hx, 0, 0), (0, 2 * hy, 0)),    # top
        ((-hx, hy, -hz), (2 * hx, 0, 0), (0, -2 * hy, 0)),   # bottom
    ]
    v, f, uv = [], [], []
    for k, (o, eu, ev) in enumerate(faces):
        o, eu, ev = (np.asarray(a, dtype=np.float64) for a in (o, eu, ev))
        v += [o, o + eu, o + eu + ev, o + ev]
        lu, lv = np.linalg.norm(eu), np.linalg.norm(ev)
        quad_uv = np.array([[0, 0], [lu, 0], [lu, lv], [0, lv]], dtype=np.float64)
        for tri in ((0, 1, 2), (0, 2, 3)):
            f.append([4 * k + t for t in tri])
            uv.append(quad_uv[list(tri)])
    v = np.asarray(v)
    c, s = math.cos(ob.yaw), math.sin(ob.yaw)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return v @ R.T, np.asarray(f), np.asarray(uv)


def _cylinder(ob: Obstacle, segments: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r, hz = 0.5 * ob.size[0], 0.5 * ob.size[2]
    a = 2 * math.pi * np.arange(segments + 1) / segments  # the last column repeats the first (UV seam)
    ring = np.stack([r * np.cos(a), r * np.sin(a)], axis=1)
    side = np.concatenate([np.c_[ring, np.full(segments + 1, -hz)], np.c_[ring, np.full(segments + 1, hz)]])
    side_uv = np.concatenate([np.c_[r * a, np.zeros(segments + 1)], np.c_[r * a, np.full(segments + 1, 2 * hz)]])
    f_side = _grid_faces(segments, 1)  # u = angle (CCW about +z), v = up: outward
    v = [side]
    f = [f_side]
    uv = [side_uv[f_side]]
    n0 = len(side)
    for z, sign in ((hz, 1), (-hz, -1)):  # caps: centre + ring fans
        centre = n0
        rim = np.c_[ring[:-1], np.full(segments, z)]
        v.append(np.vstack([[0.0, 0.0, z], rim]))
        k = np.arange(segments)
        i1, i2 = centre + 1 + k, centre + 1 + (k + 1) % segments
        hub = np.full(segments, centre)
        tri = np.stack([hub, i1, i2], 1) if sign > 0 else np.stack([hub, i2, i1], 1)  # CCW seen from outside
        f.append(tri)
        cap_xy = np.vstack([[0.0, 0.0], ring[:-1]])
        uv.append(cap_xy[tri - centre])
        n0 += segments + 1
    return np.vstack(v), np.vstack(f), np.vstack(uv)


def _sphere(ob: Obstacle, segments: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r = 0.5 * ob.size[0]
    rings = max(2, segments // 2)
    lon = 2 * math.pi * np.arange(segments + 1) / segments
    lat = -0.5 * math.pi + math.pi * np.arange(rings + 1) / rings  # south pole → north pole
    LAT, LON = np.meshgrid(lat, lon, indexing="ij")  # (rings + 1, segments + 1)
    v = r * np.stack([np.cos(LAT) * np.cos(LON), np.cos(LAT) * np.sin(LON), np.sin(LAT)], axis=-1).reshape(-1, 3)
    uv_m = np.stack([r * LON, r * (LAT + 0.5 * math.pi)], axis=-1).reshape(-1, 2)
    f = _grid_faces(segments, rings)  # u = longitude (CCW about +z), v = latitude (up): outward
    # Drop the degenerate triangles at the poles (two corners on the same pole point).
    a, b, c = (v[f[:, k]] for k in range(3))
    keep = np.linalg.norm(np.cross(b - a, c - a), axis=1) > 1e-12 * r * r
    f = f[keep]
    return v, f, uv_m[f]


def tessellation_error(obstacle: Obstacle, *, segments: int = 24) -> float:
    """Bound (metres) on how far the tessellated surface dips inside the exact primitive: 0 for a box;
    ``r (1 - cos(π / segments))`` for the cylinder (a side face spans 2π / segments); for the sphere
    each face lies in the circle through its corners, whose angular radius is at most the half
    diagonal of its cell, ``sqrt((π / segments)² + (π / (2 rings))²)``."""
    r = 0.5 * obstacle.size[0]
    if obstacle.shape == "box":
        return 0.0
    if obstacle.shape == "cylinder":
        return r * (1.0 - math.cos(math.pi / segments))
    rings = max(2, segments // 2)
    return r * (1.0 - math.cos(math.hypot(math.pi / segments, math.pi / (2 * rings))))


def obstacle_mesh(obstacle: Obstacle, *, segments: int = 24, name: str | None = None) -> MeshData:
    """Triangle mesh of one obstacle, in the world frame.

    Box: 6 quads (12 triangles) turned by ``yaw``; cylinder: ``segments`` side quads and two fan caps;
    sphere: a UV sphere of ``segments`` longitudes and ``segments // 2`` latitude bands. Vertices lie
    on the exact primitive (``obstacle.distance(vertices) == 0`` up to rounding); faces cut inside it
    by at most :func:`tessellation_error`. UVs: sides along the surface (arc length, height), caps and
    box faces in their plane, all in metres / ``material.scale``.
    """
    if not isinstance(segments, int) or segments < 3:
        raise HCMInputError(f"segments: expected an integer >= 3, got {segments!r}")
    if obstacle.shape == "box":
        v, f, uv = _box(obstacle)
    elif obstacle.shape == "cylinder":
        v, f, uv = _cylinder(obstacle, segments)
    elif obstacle.shape == "sphere":
        v, f, uv = _sphere(obstacle, segments)
    else:  # Obstacle.__post_init__ already rejects this; kept for objects built around it
        raise HCMInputError(f"obstacle.shape: expected box, cylinder or sphere, got {obstacle.shape!r}")
    v = v + np.asarray(obstacle.center, dtype=np.float64)
    return _mesh(name or obstacle.kind, v, f, uv, obstacle.material)


def scene_meshes(scene: Scene, *, cell: float = 0.5, segments: int = 24) -> list[MeshData]:
    """The terrain (``terrain``) and every obstacle (``obstacle_<index>_<kind>``; a hall's ceiling is
    one of the obstacles), in ``scene.obstacles`` order."""
    out = [terrain_mesh(scene, cell=cell)]
    for i, ob in enumerate(scene.obstacles):
        out.append(obstacle_mesh(ob, segments=segments, name=f"obstacle_{i:03d}_{ob.kind}"))
    return out
