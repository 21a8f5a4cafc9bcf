"""The static scene of a sequence, self-contained: ``seq_XXXXX/scene_static.npz``.

    scene = read_static_scene(seq_dir / STATIC_SCENE_FILE)
    scene.extent                                    (xmin, ymin, xmax, ymax) of the ground, metres
    scene.terrain_height(xy (N, 2)) -> (N,)         height of the ground, metres
    scene.obstacle_distance(points (N, 3)) -> (N,)  signed distance (or its lower bound) to the nearest
                                                    obstacle, negative inside; +inf without obstacles
    scene.is_navigable(xy (N, 2)) -> (N,) bool      inside a navigable cell

``hcm-generate`` writes it from the scene a sequence was filmed in, so that perception and ``hcm-check``
answer scene queries from the dataset alone: no renderer, no ``generator`` import, and for a user scene
no need of the user's original file. The queries give the generator's own answers, bit for bit:

- a procedural scene's terrain is its analytic height field (``terrain_kind = "waves"``: base, grade,
  sinusoids), its obstacles the same primitives (boxes, vertical cylinders, spheres), evaluated with the
  same arithmetic as :class:`generator.scenes.Scene`;
- a user scene's terrain is its height map (``terrain_kind = "grid"``: cell-centred heights, bilinear,
  clamped at the border) and its obstacles the obstacle meshes, whose distance bound
  :class:`ObstacleField` (shared with :mod:`generator.scenes.user`) rebuilds from the stored triangles
  and sample spacing.

The keys are listed in ``docs/formats.md`` (dataset section). Numpy and scipy (the k-d tree of the
mesh distance bound) only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from hcm.errors import FormatError, HCMInputError
from hcm.io.atomic import write_npz
from hcm.io.validate import check_array, load_npz, require

STATIC_SCENE_FILE = "scene_static.npz"
STATIC_SCENE_SCHEMA = "hcm-static-scene/1"
PRIMITIVE_SHAPES = ("box", "cylinder", "sphere")
TERRAIN_KINDS = ("waves", "grid")
#: Spacing of the surface samples of obstacle meshes, metres, and the cap on their number.
SAMPLE_SPACING = 0.05
MAX_SAMPLES = 3_000_000
#: The most fine surface samples a read ``scene_static.npz`` may ask for (its meshes at its spacing):
#: the cap above bounds them by the area, but a sliver triangle (one vertex far off) still takes about
#: (edge / spacing)² samples on its barycentric grid, terabytes for a vertex a million kilometres out.
MAX_READ_SAMPLES = 10 * MAX_SAMPLES


def check_xy(xy, name: str = "xy") -> np.ndarray:
    """Query positions on the ground as a float64 ``(N, 2)`` array, or one line saying what was wrong."""
    a = np.asarray(xy, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 2:
        raise HCMInputError(f"{name}: expected an array of shape (N, 2), got shape {a.shape}")
    return a


def check_points(p, name: str = "points") -> np.ndarray:
    """Query points as a float64 ``(N, 3)`` array, or one line saying what was wrong."""
    a = np.asarray(p, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 3:
        raise HCMInputError(f"{name}: expected an array of shape (N, 3), got shape {a.shape}")
    return a


# --------------------------------------------------------------------------------------------- terrain
@dataclass
class WaveTerrain:
    """``z = base + gx x + gy y + sum_k a_k sin(kx_k x + ky_k y + phi_k)``; ``waves (K, 4)`` rows are
    ``(a, kx, ky, phi)`` (the procedural families' :class:`generator.scenes.Terrain`)."""

    base: float
    grade: np.ndarray  # (2,)
    waves: np.ndarray  # (K, 4)

    def __post_init__(self) -> None:
        self.base = float(self.base)
        self.grade = np.asarray(self.grade, dtype=np.float64).reshape(2)
        self.waves = np.asarray(self.waves, dtype=np.float64).reshape(-1, 4)

    def height(self, xy: np.ndarray) -> np.ndarray:
        # The same operations, in the same order, as generator.scenes.Terrain.height: equal bits.
        g0, g1 = float(self.grade[0]), float(self.grade[1])
        z = self.base + g0 * xy[:, 0] + g1 * xy[:, 1]
        for a, kx, ky, phase in self.waves.tolist():
            z = z + a * np.sin(kx * xy[:, 0] + ky * xy[:, 1] + phase)
        return z


def grid_height(origin, cell: float, H: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Bilinear height ``(N,)`` at ``xy (N, 2)`` in the cell-centred map ``H (ny, nx)`` whose cell
    ``(i, j)`` covers ``[x0 + j c, x0 + (j+1) c) x [y0 + i c, y0 + (i+1) c)``; clamped to the border
    cells' centres outside (NaN coordinates read cell 0)."""
    ny, nx = H.shape
    u = np.clip((xy[:, 0] - origin[0]) / cell - 0.5, 0.0, nx - 1.0)
    v = np.clip((xy[:, 1] - origin[1]) / cell - 0.5, 0.0, ny - 1.0)
    u = np.nan_to_num(u, nan=0.0)
    v = np.nan_to_num(v, nan=0.0)
    j = np.minimum(np.floor(u).astype(np.int64), max(nx - 2, 0))
    i = np.minimum(np.floor(v).astype(np.int64), max(ny - 2, 0))
    j1, i1 = np.minimum(j + 1, nx - 1), np.minimum(i + 1, ny - 1)
    a, b = u - j, v - i
    return ((1 - a) * (1 - b) * H[i, j] + a * (1 - b) * H[i, j1] + (1 - a) * b * H[i1, j]
            + a * b * H[i1, j1])


@dataclass
class GridTerrain:
    """A height map: ``heights (ny, nx)`` at the centres of square cells of ``cell`` metres from
    ``origin (2,)`` (a user scene's rasterised NavArea/Ground/Terrain meshes), read by :func:`grid_height`."""

    origin: tuple[float, float]
    cell: float
    heights: np.ndarray  # (ny, nx)

    def __post_init__(self) -> None:
        self.origin = (float(self.origin[0]), float(self.origin[1]))
        self.cell = float(self.cell)
        self.heights = np.asarray(self.heights, dtype=np.float64)

    def height(self, xy: np.ndarray) -> np.ndarray:
        return grid_height(self.origin, self.cell, self.heights, xy)


# --------------------------------------------------------------------------------------------- primitives
@dataclass
class Primitives:
    """Solid primitives, exact signed distances: ``shape`` one of :data:`PRIMITIVE_SHAPES` per row;
    ``center (P, 3)``; ``size (P, 3)`` full extents along the local axes (box: rotated by ``yaw``
    about +Z; cylinder: vertical, ``(2r, 2r, height)``; sphere ``(2r, 2r, 2r)``); ``yaw (P,)`` radians."""

    shape: list[str] = field(default_factory=list)
    center: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    size: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    yaw: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        self.shape = [str(s) for s in self.shape]
        self.center = np.asarray(self.center, dtype=np.float64).reshape(-1, 3)
        self.size = np.asarray(self.size, dtype=np.float64).reshape(-1, 3)
        self.yaw = np.asarray(self.yaw, dtype=np.float64).reshape(-1)
        n = len(self.shape)
        if not (len(self.center) == len(self.size) == len(self.yaw) == n):
            raise HCMInputError(f"primitives: expected as many centres, sizes and yaws as shapes ({n}), got "
                                f"{len(self.center)}, {len(self.size)}, {len(self.yaw)}")
        bad = [s for s in self.shape if s not in PRIMITIVE_SHAPES]
        if bad:
            raise HCMInputError(f"primitive shape: expected one of {PRIMITIVE_SHAPES}, got {bad[0]!r}")

    def __len__(self) -> int:
        return len(self.shape)

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Least signed distance ``(N,)`` over the primitives (``+inf`` without any)."""
        d = np.full(len(points), np.inf)
        for k, shape in enumerate(self.shape):
            # generator.scenes.model.Obstacle.distance, operation for operation: equal bits.
            p = points - self.center[k]
            half = 0.5 * self.size[k]
            if shape == "sphere":
                dk = np.linalg.norm(p, axis=1) - half[0]
            else:
                if shape == "cylinder":
                    q = np.stack([np.linalg.norm(p[:, :2], axis=1) - half[0], np.abs(p[:, 2]) - half[2]], axis=1)
                else:
                    yaw = float(self.yaw[k])
                    c, s = math.cos(yaw), math.sin(yaw)
                    local = np.stack([c * p[:, 0] + s * p[:, 1], -s * p[:, 0] + c * p[:, 1], p[:, 2]], axis=1)
                    q = np.abs(local) - half
                outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
                inside = np.minimum(q.max(axis=1), 0.0)
                dk = outside + inside
            d = np.minimum(d, dk)
        return d


# --------------------------------------------------------------------------------------------- meshes
@dataclass
class Mesh:
    """A triangle mesh: ``vertices (V, 3)`` float64 metres, ``faces (F, 3)`` int64 indices into them."""

    vertices: np.ndarray
    faces: np.ndarray

    def __post_init__(self) -> None:
        self.vertices = np.asarray(self.vertices, dtype=np.float64).reshape(-1, 3)
        self.faces = np.asarray(self.faces, dtype=np.int64).reshape(-1, 3)

    @property
    def triangles(self) -> np.ndarray:
        """``(F, 3, 3)`` corner positions."""
        return self.vertices[self.faces]


def _subdivisions(tris: np.ndarray, spacing: float) -> np.ndarray:
    """``(F,)`` float: how many sub-edges each triangle's longest edge is cut into at ``spacing``."""
    L = np.max(np.linalg.norm(tris - np.roll(tris, 1, axis=1), axis=2), axis=1)
    return np.maximum(np.ceil(L / spacing), 1)


def surface_sample_count(meshes, spacing: float = SAMPLE_SPACING) -> float:
    """How many fine surface samples :class:`ObstacleField` would put on ``meshes`` (without making them)."""
    allt = _triangles(meshes)
    if not len(allt):
        return 0.0
    n = _subdivisions(allt, _field_spacing(allt, spacing))
    return float(np.sum((n + 1) * (n + 2) / 2))


def _triangles(meshes) -> np.ndarray:
    tris = [np.asarray(m.vertices)[np.asarray(m.faces)] for m in meshes]
    return np.concatenate(tris) if tris else np.zeros((0, 3, 3))


def _field_spacing(allt: np.ndarray, spacing: float) -> float:
    """The fine spacing asked for, grown so that about 2 samples per spacing² of area stay within MAX_SAMPLES."""
    if not len(allt):
        return float(spacing)
    area = 0.5 * np.linalg.norm(np.cross(allt[:, 1] - allt[:, 0], allt[:, 2] - allt[:, 0]), axis=1).sum()
    return float(max(spacing, math.sqrt(2.0 * area / MAX_SAMPLES)))


def _surface_samples(tris: np.ndarray, spacing: float) -> np.ndarray:
    """Points ``(P, 3)`` on a barycentric grid of every triangle, sub-edges at most ``spacing`` long, so
    every surface point lies within ``spacing / sqrt(3)`` of a sample."""
    n = _subdivisions(tris, spacing).astype(np.int64)
    out = []
    for k in np.unique(n):
        i, j = np.meshgrid(np.arange(k + 1), np.arange(k + 1), indexing="ij")
        keep = (i + j) <= k
        bary = np.stack([k - i[keep] - j[keep], i[keep], j[keep]], axis=1) / k  # (P, 3)
        out.append(np.einsum("pc,fcd->fpd", bary, tris[n == k]).reshape(-1, 3))
    return np.concatenate(out) if out else np.zeros((0, 3))


def _is_closed(vertices: np.ndarray, faces: np.ndarray) -> bool:
    """Every edge (vertices welded at 1 µm) is shared by exactly two triangles."""
    _, weld = np.unique(np.round(vertices / 1e-6).astype(np.int64), axis=0, return_inverse=True)
    f = weld.reshape(-1)[faces]
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    e = e[e[:, 0] != e[:, 1]]
    if len(e) == 0:
        return False
    _, counts = np.unique(e, axis=0, return_counts=True)
    return bool(np.all(counts == 2))


def _winding(points: np.ndarray, tris: np.ndarray, chunk: int = 2_000_000) -> np.ndarray:
    """Generalised winding number ``(N,)`` of ``tris (F, 3, 3)`` at ``points (N, 3)`` (±1 inside a
    closed mesh, 0 outside), by the Van Oosterom–Strackee solid angle."""
    out = np.zeros(len(points))
    step = max(1, chunk // max(len(tris), 1))
    for s in range(0, len(points), step):
        d = tris[None] - points[s:s + step, None, None, :]  # (n, F, 3, 3)
        a, b, c = d[..., 0, :], d[..., 1, :], d[..., 2, :]
        la, lb, lc = (np.linalg.norm(x, axis=-1) for x in (a, b, c))
        num = np.einsum("nfi,nfi->nf", a, np.cross(b, c))
        den = (la * lb * lc + np.einsum("nfi,nfi->nf", a, b) * lc + np.einsum("nfi,nfi->nf", b, c) * la
               + np.einsum("nfi,nfi->nf", c, a) * lb)
        out[s:s + step] = np.arctan2(num, den).sum(axis=1) / (2.0 * np.pi)
    return out


class ObstacleField:
    """Lower bound of the signed distance to a set of obstacle meshes (anything with ``vertices (V, 3)``
    and ``faces (F, 3)``: :class:`Mesh`, :class:`generator.scenes.user.UserMesh`).

    Surface samples at spacings ``s_k = s, 4 s, ..., 256 s`` (every surface point within ``h_k =
    s_k / sqrt(3)`` of a sample of level k). A point takes the distance to the nearest fine sample minus
    ``h_0`` when one lies within :attr:`REACH` ``[0]``; else the next level (a nearest-neighbour search
    bounded by its reach stays fast, where an unbounded one over dense flat samples is slow), never less
    than what the level before ruled out. Inside a closed mesh (winding number): minus the distance to
    the nearest sample that search found (a surface point, so at least the true distance).

    ``spacing`` is the fine spacing asked for; it grows to ``sqrt(2 area / MAX_SAMPLES)`` when that is
    larger, and :attr:`spacing` is what was used (passing it back builds the same field).
    """

    #: Sample spacing of each level, in units of the fine spacing, and its search radius in the same
    #: units (the last is unbounded): beyond level k's reach the bound is off by at most h_{k+1} /
    #: (reach_k - h_k) = 12 % of the distance.
    LEVEL_SCALE = (1.0, 4.0, 16.0, 64.0, 256.0)
    REACH = (20.0, 80.0, 320.0, 1280.0, math.inf)

    def __init__(self, meshes, *, spacing: float = SAMPLE_SPACING):
        tris = [np.asarray(m.vertices)[np.asarray(m.faces)] for m in meshes]
        allt = np.concatenate(tris) if tris else np.zeros((0, 3, 3))
        self.spacing = _field_spacing(allt, spacing)  # about 2 samples per spacing^2 of area, fewer past the cap
        self.h = self.spacing / math.sqrt(3.0) * (1.0 + 1e-9)  # the fine level's bound
        self.levels: list[tuple[cKDTree, float, float]] = []  # (tree, h, reach)
        if len(allt):
            for scale, reach in zip(self.LEVEL_SCALE, self.REACH):
                samples = _surface_samples(allt, self.spacing * scale)
                # Sliding-midpoint trees: several times faster than balanced ones on flat, grid-like samples.
                tree = cKDTree(samples, balanced_tree=False, compact_nodes=False)
                self.levels.append((tree, self.h * scale, reach * self.spacing))
        self.n_samples = int(self.levels[0][0].n) if self.levels else 0
        self.closed = [(t, t.reshape(-1, 3).min(axis=0), t.reshape(-1, 3).max(axis=0))
                       for m, t in zip(meshes, tris) if _is_closed(np.asarray(m.vertices), np.asarray(m.faces))]

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """``(N,)`` lower bound of the signed distance at ``points (N, 3)``; ``+inf`` without obstacles."""
        if not self.levels:
            return np.full(len(points), np.inf)
        lower = np.full(len(points), -np.inf)  # outside: true distance >= lower
        upper = np.full(len(points), np.inf)  # true distance <= upper (a sample distance)
        todo = np.arange(len(points))
        floor = -np.inf
        for tree, h, reach in self.levels:
            d, _ = tree.query(points[todo], distance_upper_bound=reach, workers=-1)
            hit = np.isfinite(d)
            lower[todo[hit]] = np.maximum(d[hit] - h, floor)
            upper[todo[hit]] = d[hit]
            todo = todo[~hit]
            floor = reach - h
            if len(todo) == 0:
                break
        inside = np.zeros(len(points), dtype=bool)
        for t, lo, hi in self.closed:
            box = np.all((points >= lo - 1e-9) & (points <= hi + 1e-9), axis=1) & ~inside
            if box.any():
                idx = np.flatnonzero(box)
                inside[idx] = np.abs(_winding(points[idx], t)) > 0.5
        return np.where(inside, -upper, lower)


# --------------------------------------------------------------------------------------------- scene
@dataclass
class NavCells:
    """The navigable grid: cell ``(i, j)`` (row along y) covers ``[x0 + j c, x0 + (j+1) c) x
    [y0 + i c, y0 + (i+1) c)``; outside the grid nothing is navigable."""

    origin: tuple[float, float]
    cell: float
    cells: np.ndarray  # (ny, nx) bool

    def __post_init__(self) -> None:
        self.origin = (float(self.origin[0]), float(self.origin[1]))
        self.cell = float(self.cell)
        self.cells = np.asarray(self.cells, dtype=bool)

    def contains(self, xy: np.ndarray) -> np.ndarray:
        finite = np.isfinite(xy).all(axis=1)
        safe = np.where(finite[:, None], xy, np.asarray(self.origin) - self.cell)
        j = np.floor((safe[:, 0] - self.origin[0]) / self.cell).astype(np.int64)
        i = np.floor((safe[:, 1] - self.origin[1]) / self.cell).astype(np.int64)
        ny, nx = self.cells.shape
        ok = (i >= 0) & (i < ny) & (j >= 0) & (j < nx) & finite
        return ok & self.cells[np.clip(i, 0, ny - 1), np.clip(j, 0, nx - 1)]


class StaticScene:
    """The static scene of one sequence: terrain, obstacles, extent, navigable cells.

    Attributes:
        id, family: the scene's id and family, as in ``meta.json`` (``scene``, ``scene_family``).
        extent: ``(xmin, ymin, xmax, ymax)`` of the ground, metres.
        indoor: the scene has a ceiling.
        terrain: :class:`WaveTerrain` or :class:`GridTerrain`.
        primitives: :class:`Primitives` (procedural obstacles; may be empty).
        meshes: obstacle :class:`Mesh` es (user-scene obstacles; may be empty).
        mesh_spacing: the sample spacing of the meshes' :class:`ObstacleField`, metres.
        navigable: :class:`NavCells`.
    """

    def __init__(self, *, id: str, family: str, extent, indoor: bool, terrain: WaveTerrain | GridTerrain,
                 primitives: Primitives | None = None, meshes: list[Mesh] | None = None,
                 mesh_spacing: float = SAMPLE_SPACING, navigable: NavCells):
        self.id, self.family, self.indoor = str(id), str(family), bool(indoor)
        self.extent = tuple(float(v) for v in extent)
        self.terrain = terrain
        self.primitives = primitives if primitives is not None else Primitives()
        self.meshes = list(meshes or [])
        self.mesh_spacing = float(mesh_spacing)
        self.navigable = navigable
        self._field: ObstacleField | None = None

    @property
    def obstacles(self) -> ObstacleField:
        """The meshes' distance bound, built on first use (a k-d tree over their surface samples)."""
        if self._field is None:
            self._field = ObstacleField(self.meshes, spacing=self.mesh_spacing)
        return self._field

    def terrain_height(self, xy) -> np.ndarray:
        """Ground height ``(N,)`` at ``xy (N, 2)``."""
        return self.terrain.height(check_xy(xy))

    def obstacle_distance(self, points) -> np.ndarray:
        """Signed distance ``(N,)`` from ``points (N, 3)`` to the nearest obstacle (exact for primitives,
        a lower bound for meshes; negative inside); ``+inf`` without obstacles."""
        p = check_points(points)
        d = self.primitives.distance(p)
        if self.meshes:
            d = np.minimum(d, self.obstacles(p))
        return d

    def is_navigable(self, xy) -> np.ndarray:
        """``(N,)`` bool: ``xy (N, 2)`` lies in a navigable cell."""
        return self.navigable.contains(check_xy(xy))

    def __repr__(self) -> str:
        return (f"StaticScene({self.id!r}, terrain={type(self.terrain).__name__}, {len(self.primitives)} primitives, "
                f"{len(self.meshes)} meshes)")


# --------------------------------------------------------------------------------------------- file
def write_static_scene(path: str | Path, scene: StaticScene) -> None:
    """Write ``scene`` to ``path`` (a compressed, pickle-free ``.npz``), atomically."""
    t = scene.terrain
    arrays: dict[str, np.ndarray] = {
        "schema": np.asarray(STATIC_SCENE_SCHEMA), "scene_id": np.asarray(scene.id),
        "family": np.asarray(scene.family), "extent": np.asarray(scene.extent, dtype=np.float64),
        "indoor": np.asarray(scene.indoor, dtype=bool),
    }
    if isinstance(t, WaveTerrain):
        arrays.update(terrain_kind=np.asarray("waves"), terrain_base=np.asarray(t.base, dtype=np.float64),
                      terrain_grade=t.grade, terrain_waves=t.waves)
    elif isinstance(t, GridTerrain):
        arrays.update(terrain_kind=np.asarray("grid"), terrain_origin=np.asarray(t.origin, dtype=np.float64),
                      terrain_cell=np.asarray(t.cell, dtype=np.float64), terrain_heights=t.heights)
    else:
        raise TypeError(f"write_static_scene({path}): unknown terrain {type(t).__name__}")
    pr = scene.primitives
    arrays.update(primitive_shape=np.array(pr.shape, dtype=str).reshape(-1), primitive_center=pr.center,
                  primitive_size=pr.size, primitive_yaw=pr.yaw)
    vo = np.cumsum([0] + [len(m.vertices) for m in scene.meshes]).astype(np.int64)
    fo = np.cumsum([0] + [len(m.faces) for m in scene.meshes]).astype(np.int64)
    arrays.update(
        mesh_vertices=(np.concatenate([m.vertices for m in scene.meshes]) if scene.meshes else np.zeros((0, 3))),
        mesh_faces=(np.concatenate([m.faces + o for m, o in zip(scene.meshes, vo)]) if scene.meshes
                    else np.zeros((0, 3), dtype=np.int64)),
        mesh_vertex_offsets=vo, mesh_face_offsets=fo,
        mesh_sample_spacing=np.asarray(scene.mesh_spacing, dtype=np.float64))
    nav = scene.navigable
    arrays.update(navigable_origin=np.asarray(nav.origin, dtype=np.float64),
                  navigable_cell=np.asarray(nav.cell, dtype=np.float64), navigable_cells=nav.cells)
    write_npz(path, arrays, compress=True)


_COMMON = ("schema", "scene_id", "family", "extent", "indoor", "terrain_kind", "primitive_shape", "primitive_center",
           "primitive_size", "primitive_yaw", "mesh_vertices", "mesh_faces", "mesh_vertex_offsets",
           "mesh_face_offsets", "mesh_sample_spacing", "navigable_origin", "navigable_cell", "navigable_cells")
_TERRAIN_KEYS = {"waves": ("terrain_base", "terrain_grade", "terrain_waves"),
                 "grid": ("terrain_origin", "terrain_cell", "terrain_heights")}


def _string(path: Path, z, key: str) -> str:
    return str(check_array(path, key, require(z, key, path), (), kind="U", dims={}))


def _positive(path: Path, z, key: str) -> float:
    v = float(check_array(path, key, require(z, key, path), (), kind="f", dims={}))
    if not v > 0:
        raise FormatError(path, key, "a positive size in metres", repr(v))
    return v


def _offsets(path: Path, key: str, off: np.ndarray, total: int) -> np.ndarray:
    if len(off) == 0 or off[0] != 0 or off[-1] != total or np.any(np.diff(off) < 0):
        raise FormatError(path, key, f"non-decreasing offsets from 0 to {total}", str(off.tolist())[:80])
    return off.astype(np.int64)


def read_static_scene(path: str | Path) -> StaticScene:
    """Read and validate ``scene_static.npz``. Raises :class:`FormatError` (naming the file and the key)
    on a missing or unreadable file, a wrong schema, a missing or unknown key, a wrong shape or dtype,
    non-finite values, inverted extent, non-positive cells, unknown shapes or out-of-range faces."""
    path = Path(path)
    z = load_npz(path)
    schema = _string(path, z, "schema")
    if schema != STATIC_SCENE_SCHEMA:
        raise FormatError(path, "schema", f"{STATIC_SCENE_SCHEMA!r}", repr(schema))
    kind = _string(path, z, "terrain_kind")
    if kind not in TERRAIN_KINDS:
        raise FormatError(path, "terrain_kind", f"one of {TERRAIN_KINDS}", repr(kind))
    known = set(_COMMON) | set(_TERRAIN_KEYS[kind])
    unknown = sorted(set(z.all_keys) - known)
    if unknown:
        raise FormatError(path, unknown[0], f"only the keys of {STATIC_SCENE_SCHEMA} (docs/formats.md)", "unknown key")
    dims: dict[str, int] = {}

    def arr(key: str, shape, k: str = "f") -> np.ndarray:
        return check_array(path, key, require(z, key, path), shape, kind=k, dims=dims)

    extent = arr("extent", (4,))
    if not (extent[0] <= extent[2] and extent[1] <= extent[3]):
        raise FormatError(path, "extent", "(xmin, ymin, xmax, ymax) with xmin <= xmax and ymin <= ymax",
                          str(extent.tolist()))
    indoor = bool(arr("indoor", (), "b"))
    if kind == "waves":
        terrain: WaveTerrain | GridTerrain = WaveTerrain(float(arr("terrain_base", ())), arr("terrain_grade", (2,)),
                                                         arr("terrain_waves", ("K", 4)))
    else:
        heights = arr("terrain_heights", ("ny", "nx"))
        if heights.size == 0:
            raise FormatError(path, "terrain_heights", "a non-empty height map", str(heights.shape))
        terrain = GridTerrain(tuple(arr("terrain_origin", (2,))), _positive(path, z, "terrain_cell"), heights)
    shapes = arr("primitive_shape", ("P",), "U")
    bad = [s for s in shapes.tolist() if s not in PRIMITIVE_SHAPES]
    if bad:
        raise FormatError(path, "primitive_shape", f"shapes among {PRIMITIVE_SHAPES}", repr(bad[0]))
    prims = Primitives(shapes.tolist(), arr("primitive_center", ("P", 3)), arr("primitive_size", ("P", 3)),
                       arr("primitive_yaw", ("P",)))
    if np.any(prims.size < 0):
        raise FormatError(path, "primitive_size", "sizes >= 0", "a negative size")
    V = arr("mesh_vertices", ("V", 3))
    F = arr("mesh_faces", ("F", 3), "i")
    vo = _offsets(path, "mesh_vertex_offsets", arr("mesh_vertex_offsets", ("M1",), "i"), len(V))
    fo = _offsets(path, "mesh_face_offsets", arr("mesh_face_offsets", ("M1",), "i"), len(F))
    meshes = []
    for k in range(len(vo) - 1):
        f = F[fo[k]:fo[k + 1]].astype(np.int64)
        if f.size and (f.min() < vo[k] or f.max() >= vo[k + 1]):
            raise FormatError(path, "mesh_faces", f"mesh {k}'s faces indexing its own vertices [{vo[k]}, {vo[k + 1]})",
                              f"indices in [{int(f.min())}, {int(f.max())}]")
        meshes.append(Mesh(V[vo[k]:vo[k + 1]], f - vo[k]))
    spacing = _positive(path, z, "mesh_sample_spacing")
    samples = surface_sample_count(meshes, spacing)
    if samples > MAX_READ_SAMPLES:
        raise FormatError(path, "mesh_vertices", f"meshes that at {spacing:g} m take at most {MAX_READ_SAMPLES:,} "
                          "surface samples", f"{samples:.3g} (a triangle far longer than the scene?)")
    cells = arr("navigable_cells", ("nav_ny", "nav_nx"), "b")
    if cells.size == 0:
        raise FormatError(path, "navigable_cells", "a non-empty grid", str(cells.shape))
    nav = NavCells(tuple(arr("navigable_origin", (2,))), _positive(path, z, "navigable_cell"), cells)
    return StaticScene(id=_string(path, z, "scene_id"), family=_string(path, z, "family"), extent=tuple(extent),
                       indoor=indoor, terrain=terrain, primitives=prims, meshes=meshes, mesh_spacing=spacing,
                       navigable=nav)


__all__ = ["STATIC_SCENE_FILE", "STATIC_SCENE_SCHEMA", "PRIMITIVE_SHAPES", "GridTerrain", "Mesh", "NavCells",
           "ObstacleField", "Primitives", "StaticScene", "WaveTerrain", "grid_height", "read_static_scene",
           "write_static_scene"]
