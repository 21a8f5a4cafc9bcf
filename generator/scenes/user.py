"""User scenes: a ``.usd`` / ``.usda`` / ``.usdc`` or ``.blend`` file whose meshes are classified by name.

    >>> scene = load_user_scene("plaza.usda")
    >>> scene.terrain_height(xy); scene.obstacle_distance(points); scene.is_navigable(xy)

Naming rule (the nearest prim / object on a mesh's path, itself first, whose name has one of these
prefixes decides; none: obstacle):

    NavArea*           navigable area: walkable surface, not rendered, not an obstacle
    Ground*, Terrain*  ground: rendered, carries people, not an obstacle
    anything else      obstacle: rendered; ``Ceiling*`` also marks the scene indoor

Geometry is converted at the boundary to metres, +Z up (USD ``upAxis`` Y is turned to Z, ``metersPerUnit``
applied; Blender ``unit_settings.scale_length`` applied). ``UserScene`` answers the same queries as
:class:`generator.scenes.Scene`. See ``docs/user_scenes.md``.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import ndimage

from generator.scenes.model import NavGrid
from generator.scenes.navigation import BODY_HEIGHTS, margin_field
from hcm.errors import HCMInputError
from hcm.io.atomic import file_sha256
from hcm.io.scene import ObstacleField, grid_height

USD_SUFFIXES = (".usd", ".usda", ".usdc")
BLEND_SUFFIXES = (".blend",)
#: Name prefixes and the role they give a mesh.
ROLE_PREFIXES = (("NavArea", "navarea"), ("Ground", "ground"), ("Terrain", "ground"))
#: Largest height-map cell, metres (the brief: <= 5 cm); finer when the nav cell asks for it.
HEIGHT_CELL_MAX = 0.05
#: Cap on height-map cells; beyond it the cell grows (a 250 m x 250 m scene still fits at 5 cm).
HEIGHT_MAP_MAX_CELLS = 25_000_000
DEFAULT_COLOR = (0.6, 0.6, 0.6)
_REPO = Path(__file__).resolve().parents[2]


# --------------------------------------------------------------------------------------------- meshes
@dataclass
class UserMesh:
    """One mesh of a user scene, world metres, +Z up.

    Attributes:
        name: the prim path / object name as in the file.
        role: ``navarea``, ``ground`` or ``obstacle`` (see the module's naming rule).
        vertices: ``(V, 3)`` float64.
        faces: ``(F, 3)`` int64 triangles.
        color: linear RGB in [0, 1] (material base colour, else display colour, else grey).
        ceiling: the name marks it as a ceiling (``Ceiling*``).
    """

    name: str
    role: str
    vertices: np.ndarray
    faces: np.ndarray
    color: tuple[float, float, float]
    ceiling: bool = False

    @property
    def triangles(self) -> np.ndarray:
        """``(F, 3, 3)`` corner positions."""
        return self.vertices[self.faces]


def classify(path_names: list[str]) -> tuple[str, bool]:
    """Role of a mesh from the names on its path (root first, the mesh last) and whether it is a ceiling."""
    role, ceiling = "obstacle", False
    for name in reversed(path_names):
        hit = next((r for p, r in ROLE_PREFIXES if name.startswith(p)), None)
        if hit is not None:
            role = hit
            break
        if name.startswith("Ceiling"):
            ceiling = True
            break
    return role, ceiling


def _fan(counts: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """Fan-triangulate polygons given by ``counts (P,)`` and flat ``indices``; returns ``(F, 3)``."""
    counts = counts.astype(np.int64)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    ntri = np.maximum(counts - 2, 0)
    face = np.repeat(np.arange(len(counts)), ntri)
    first = np.concatenate([[0], np.cumsum(ntri)[:-1]])
    k = np.arange(int(ntri.sum())) - np.repeat(first, ntri) + 1
    s = starts[face]
    return np.stack([indices[s], indices[s + k], indices[s + k + 1]], axis=1).astype(np.int64)


def _usd_color(prim, mesh) -> tuple[float, float, float]:
    from pxr import UsdShade

    mat = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()[0]
    if mat:
        src = mat.ComputeSurfaceSource()
        shader = src[0] if isinstance(src, tuple) else src
        if shader:
            inp = shader.GetInput("diffuseColor")
            v = inp.Get() if inp else None
            if v is not None:
                return tuple(float(c) for c in v)[:3]  # type: ignore[return-value]
    dc = mesh.GetDisplayColorPrimvar()
    v = dc.Get() if dc else None
    if v is not None and len(v):
        return tuple(float(c) for c in v[0])[:3]  # type: ignore[return-value]
    return DEFAULT_COLOR


def read_usd(path: Path) -> list[UserMesh]:
    """Every mesh of a USD stage (instances expanded), world metres, +Z up; invisible meshes are
    skipped unless ``NavArea*``. Polygons are fan-triangulated."""
    from pxr import Usd, UsdGeom

    try:
        stage = Usd.Stage.Open(str(path))
    except Exception as e:  # pxr raises Tf.ErrorException on a malformed layer
        raise HCMInputError(f"{path}: expected a USD stage pxr can open, got {str(e).strip()[-300:]}") from e
    if stage is None:
        raise HCMInputError(f"{path}: expected a USD stage pxr can open")
    up = UsdGeom.GetStageUpAxis(stage)
    mpu = float(UsdGeom.GetStageMetersPerUnit(stage))
    cache = UsdGeom.XformCache(Usd.TimeCode.Default())
    out = []
    # Instance proxies too: instanceable references are ordinary meshes for us.
    for prim in Usd.PrimRange.Stage(stage, Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)):
        if not prim.IsA(UsdGeom.Mesh):
            continue
        names = [str(p.name) for p in prim.GetPath().GetPrefixes()]
        role, ceiling = classify(names)
        if role != "navarea" and UsdGeom.Imageable(prim).ComputeVisibility() == UsdGeom.Tokens.invisible:
            continue
        mesh = UsdGeom.Mesh(prim)
        pts, counts, idx = (mesh.GetPointsAttr().Get(), mesh.GetFaceVertexCountsAttr().Get(),
                            mesh.GetFaceVertexIndicesAttr().Get())
        if not pts or not counts or not idx:
            continue
        pts = np.asarray(pts, dtype=np.float64)
        M = np.asarray(cache.GetLocalToWorldTransform(prim), dtype=np.float64)  # row-vector convention
        w = pts @ M[:3, :3] + M[3, :3]
        if up == UsdGeom.Tokens.y:  # +90 deg about X: Y up -> Z up
            w = np.stack([w[:, 0], -w[:, 2], w[:, 1]], axis=1)
        faces = _fan(np.asarray(counts), np.asarray(idx, dtype=np.int64))
        out.append(UserMesh(str(prim.GetPath()), role, w * mpu, faces, _usd_color(prim, mesh), ceiling))
    return out


def read_blend(path: Path) -> list[UserMesh]:
    """Every mesh object of a ``.blend`` (evaluated, world metres), via bpy in a subprocess
    (:mod:`generator.render.blend_import`)."""
    with tempfile.TemporaryDirectory(prefix="hcm_blend_") as tmp:
        npz = Path(tmp) / "meshes.npz"
        env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(_REPO), os.environ.get("PYTHONPATH", "")]))
        run = subprocess.run([sys.executable, "-m", "generator.render.blend_import", str(path), str(npz)],
                             capture_output=True, text=True, timeout=600, env=env, cwd=str(_REPO))
        if run.returncode != 0 or not npz.exists():
            tail = (run.stderr or run.stdout)[-600:].strip().replace("\n", " | ")
            raise HCMInputError(f"{path}: expected a .blend that Blender can open and export ({tail})")
        d = np.load(npz, allow_pickle=False)
        vo, fo = d["vert_offsets"], d["face_offsets"]
        out = []
        for i, (name, parents) in enumerate(zip(d["names"], d["paths"])):
            role, ceiling = classify(str(parents).split("/"))
            if role != "navarea" and bool(d["hide_render"][i]):
                continue
            v = d["vertices"][vo[i]:vo[i + 1]].astype(np.float64)
            f = d["faces"][fo[i]:fo[i + 1]].astype(np.int64)
            if len(f):
                out.append(UserMesh(str(name), role, v, f, tuple(float(c) for c in d["colors"][i]), ceiling))
        return out


# --------------------------------------------------------------------------------------------- height map
def _rasterize(tris: np.ndarray, origin: tuple[float, float], cell: float, shape: tuple[int, int],
               chunk: int = 4_000_000) -> tuple[np.ndarray, np.ndarray]:
    """Highest surface at each cell centre: heights ``(ny, nx)`` (-inf: no triangle) and the index of
    the winning triangle (-1: none), for ``tris (F, 3, 3)``. Vertical triangles are skipped."""
    ny, nx = shape
    H = np.full(ny * nx, -np.inf)
    win = np.full(ny * nx, -1, dtype=np.int64)
    a, b, c = tris[:, 0], tris[:, 1], tris[:, 2]
    det = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    lo, hi = tris[:, :, :2].min(axis=1), tris[:, :, :2].max(axis=1)
    j0 = np.clip(np.ceil((lo[:, 0] - origin[0]) / cell - 0.5), 0, nx).astype(np.int64)
    j1 = np.clip(np.floor((hi[:, 0] - origin[0]) / cell - 0.5), -1, nx - 1).astype(np.int64)
    i0 = np.clip(np.ceil((lo[:, 1] - origin[1]) / cell - 0.5), 0, ny).astype(np.int64)
    i1 = np.clip(np.floor((hi[:, 1] - origin[1]) / cell - 0.5), -1, ny - 1).astype(np.int64)
    w, h = np.maximum(j1 - j0 + 1, 0), np.maximum(i1 - i0 + 1, 0)
    n = np.where(np.abs(det) > 1e-12, w * h, 0)
    ids = np.flatnonzero(n)
    cum = np.cumsum(n[ids])
    start = 0
    while start < len(ids):
        stop = max(int(np.searchsorted(cum, (cum[start - 1] if start else 0) + chunk, side="right")), start + 1)
        t_ids = ids[start:stop]
        cnt = n[t_ids]
        t = np.repeat(t_ids, cnt)
        first = np.concatenate([[0], np.cumsum(cnt)[:-1]])
        local = np.arange(int(cnt.sum())) - np.repeat(first, cnt)
        ii, jj = i0[t] + local // w[t], j0[t] + local % w[t]
        px, py = origin[0] + (jj + 0.5) * cell, origin[1] + (ii + 0.5) * cell
        ax, ay, bx, by, cx, cy = a[t, 0], a[t, 1], b[t, 0], b[t, 1], c[t, 0], c[t, 1]
        l1 = ((px - ax) * (cy - ay) - (py - ay) * (cx - ax)) / det[t]
        l2 = ((bx - ax) * (py - ay) - (by - ay) * (px - ax)) / det[t]
        l0 = 1.0 - l1 - l2
        inside = (l0 >= -1e-9) & (l1 >= -1e-9) & (l2 >= -1e-9)
        z = (l0 * a[t, 2] + l1 * b[t, 2] + l2 * c[t, 2])[inside]
        flat, t = (ii * nx + jj)[inside], t[inside]
        np.maximum.at(H, flat, z)
        top = z >= H[flat]
        win[flat[top]] = t[top]
        start = stop
    return H.reshape(ny, nx), win.reshape(ny, nx)


# --------------------------------------------------------------------------------------------- obstacles
# ObstacleField (the meshes' distance bound) lives in hcm.io.scene, which the sequences' scene_static.npz
# is read with: one implementation, so the dataset's file answers as the scene it was made from.


# --------------------------------------------------------------------------------------------- scene
def _check(a, width: int, name: str) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != width:
        raise HCMInputError(f"{name}: expected an array of shape (N, {width}), got shape {a.shape}")
    return a


class UserScene:
    """A scene read from a user's file; the query protocol of :class:`generator.scenes.Scene`.

    Attributes:
        id: ``user/<file stem>/<first 12 hex of the file's sha256>``; family: ``"user"``.
        path, sha256: the file and its full hash; cell, margin, max_nav_slope_deg: the parameters.
        extent: ``(xmin, ymin, xmax, ymax)`` of the NavArea and ground meshes, metres (their bounding
            rectangle; the cameras' ``SceneQuery`` extent: camera centres stay inside it).
        indoor: a ``Ceiling*`` mesh exists.
        meshes: every mesh (:class:`UserMesh`), navigable areas included.
        navigable: the labelled :class:`NavGrid`.
    """

    family = "user"

    def __init__(self, path: Path, sha256: str, meshes: list[UserMesh], *, cell: float, margin: float,
                 max_nav_slope_deg: float):
        self.path, self.sha256, self.meshes = path, sha256, meshes
        self.cell, self.margin, self.max_nav_slope_deg = float(cell), float(margin), float(max_nav_slope_deg)
        self.id = f"user/{path.stem}/{sha256[:12]}"
        self.indoor = any(m.ceiling for m in meshes)
        nav = [m for m in meshes if m.role == "navarea"]
        if not nav:
            raise HCMInputError(f"{path}: expected at least one mesh named NavArea* (the navigable area), "
                                f"got {[m.name for m in meshes]}")
        ground = [m for m in meshes if m.role in ("navarea", "ground")]
        gv = np.concatenate([m.vertices for m in ground])
        self.extent = (float(gv[:, 0].min()), float(gv[:, 1].min()), float(gv[:, 0].max()), float(gv[:, 1].max()))
        self.obstacles = ObstacleField([m for m in meshes if m.role == "obstacle"])
        self._build_height_map(ground, nav)
        self.navigable = self._label()
        if not self.navigable.cells.any():
            raise HCMInputError(f"{path}: expected navigable cells on the NavArea* meshes (slope <= "
                                f"{max_nav_slope_deg} deg, {margin} m from obstacles), got none")

    # ---- construction
    def _build_height_map(self, ground: list[UserMesh], nav: list[UserMesh]) -> None:
        xmin, ymin, xmax, ymax = self.extent
        # An odd number of height cells per nav cell puts every nav cell centre on a height-cell centre.
        k = math.ceil(self.cell / HEIGHT_CELL_MAX - 1e-9)
        k += 1 - k % 2
        hc = self.cell / k
        if (math.ceil((xmax - xmin) / hc) + 1) * (math.ceil((ymax - ymin) / hc) + 1) > HEIGHT_MAP_MAX_CELLS:
            # Huge scenes: coarser than 5 cm (nav centres then fall within half a height cell of a centre).
            hc = 1.01 * math.sqrt((xmax - xmin + hc) * (ymax - ymin + hc) / HEIGHT_MAP_MAX_CELLS)
        nx, ny = math.ceil((xmax - xmin) / hc) + 1, math.ceil((ymax - ymin) / hc) + 1
        self._hcell, self._horigin = hc, (xmin, ymin)
        tris = np.concatenate([m.triangles for m in ground])
        H, win = _rasterize(tris, self._horigin, hc, (ny, nx))
        covered = win >= 0
        if not covered.any():
            raise HCMInputError(f"{self.path}: expected NavArea*/Ground*/Terrain* meshes with horizontal extent, "
                                f"got only vertical faces")
        # Outside every ground triangle: the height of the nearest covered cell.
        near = ndimage.distance_transform_edt(~covered, return_distances=False, return_indices=True)
        self._H = H[near[0], near[1]]
        n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
        slope = np.degrees(np.arccos(np.clip(np.abs(n[:, 2]) / np.maximum(np.linalg.norm(n, axis=1), 1e-300), 0, 1)))
        self._slope = np.where(covered, slope[np.maximum(win, 0)], 90.0)
        _, nwin = _rasterize(np.concatenate([m.triangles for m in nav]), self._horigin, hc, (ny, nx))
        self._on_nav = nwin >= 0

    def _fine_index(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        ny, nx = self._H.shape
        j = np.clip(np.floor((xy[:, 0] - self._horigin[0]) / self._hcell), 0, nx - 1).astype(np.int64)
        i = np.clip(np.floor((xy[:, 1] - self._horigin[1]) / self._hcell), 0, ny - 1).astype(np.int64)
        return i, j

    def _label(self) -> NavGrid:
        xmin, ymin, xmax, ymax = self.extent
        nx, ny = max(1, math.ceil((xmax - xmin) / self.cell)), max(1, math.ceil((ymax - ymin) / self.cell))
        grid = NavGrid((xmin, ymin), self.cell, np.zeros((ny, nx), dtype=bool))
        xy = grid.centers().reshape(-1, 2)
        i, j = self._fine_index(xy)
        inside = ((xy[:, 0] <= self._horigin[0] + self._H.shape[1] * self._hcell)
                  & (xy[:, 1] <= self._horigin[1] + self._H.shape[0] * self._hcell))
        ok = inside & self._on_nav[i, j] & (self._slope[i, j] <= self.max_nav_slope_deg)
        idx = np.flatnonzero(ok)
        z = self.terrain_height(xy[idx])
        for h in BODY_HEIGHTS:  # the vertical segment 0.05-2 m above the ground, as for procedural scenes
            if len(idx) == 0:
                break
            bad = self.obstacles(np.column_stack([xy[idx], z + h])) < self.margin
            ok[idx[bad]] = False
            idx, z = idx[~bad], z[~bad]
        grid.cells = ok.reshape(ny, nx)
        return grid

    # ---- the query protocol
    def terrain_height(self, xy) -> np.ndarray:
        """Height ``(N,)`` of the highest NavArea/Ground/Terrain surface under ``xy (N, 2)``, bilinear
        in the height map; outside every ground triangle, the nearest ground height."""
        return grid_height(self._horigin, self._hcell, self._H, _check(xy, 2, "xy"))

    def height_map(self) -> tuple[tuple[float, float], float, np.ndarray]:
        """``(origin, cell, heights (ny, nx))`` of the height map :meth:`terrain_height` reads (cell
        centres at ``origin + (j + 0.5, i + 0.5) cell``): what ``scene_static.npz`` stores."""
        return (float(self._horigin[0]), float(self._horigin[1])), float(self._hcell), self._H

    def obstacle_distance(self, points) -> np.ndarray:
        """Lower bound ``(N,)`` of the signed distance from ``points (N, 3)`` to the obstacle surfaces
        (negative inside closed obstacles); ``+inf`` without obstacles."""
        return self.obstacles(_check(points, 3, "points"))

    def is_navigable(self, xy) -> np.ndarray:
        """``(N,)`` bool: ``xy (N, 2)`` lies in a navigable cell."""
        return self.navigable.contains(xy)

    def navigable_margin(self, xy) -> np.ndarray:
        """Signed distance ``(N,)`` to the border of the navigable area (positive inside)."""
        return margin_field(self)(_check(xy, 2, "xy"))

    def render_meshes(self) -> list[UserMesh]:
        """The rendered meshes: everything except ``NavArea*``."""
        return [m for m in self.meshes if m.role != "navarea"]

    def to_dict(self) -> dict:
        # The file by its name and hash, not its place: a spec is read back through a search path
        # (generator/assets.py, docs/user_scenes.md), so a spec cannot make a reader open any file.
        return {"id": self.id, "family": self.family, "path": self.path.name, "sha256": self.sha256,
                "cell": self.cell, "margin": self.margin, "max_nav_slope_deg": self.max_nav_slope_deg}

    @classmethod
    def from_dict(cls, d: dict, *, search: Sequence[str | Path] = (), file: str | Path = "user scene") -> UserScene:
        """Reload the file ``d`` names from the first folder of ``search`` (then ``HCM_ASSET_PATH``) that
        holds it with the recorded sha256 (:func:`generator.assets.find_asset`); ``file`` names the spec."""
        from generator.assets import find_asset

        try:
            name, sha = d["path"], d["sha256"]
            params = dict(cell=float(d["cell"]), margin=float(d["margin"]),
                          max_nav_slope_deg=float(d["max_nav_slope_deg"]))
        except (KeyError, TypeError, ValueError) as e:
            raise HCMInputError(f"{file}: key 'scene': expected a user scene (path, sha256, cell, margin, "
                                f"max_nav_slope_deg), got {type(e).__name__}: {e}") from None
        path = find_asset(name, sha, search, file=file, key="scene.path", what="the user scene file")
        return load_user_scene(path, **params)


def load_user_scene(path, *, cell: float = 0.25, margin: float = 0.4, max_nav_slope_deg: float = 6.0) -> UserScene:
    """Read a ``.usd``/``.usda``/``.usdc`` (pxr) or ``.blend`` (bpy subprocess) scene.

    Args:
        path: the scene file.
        cell: navigable-grid cell size, metres.
        margin: least distance from a navigable cell's vertical line (0.05–2 m above ground) to obstacles.
        max_nav_slope_deg: steepest NavArea surface that is still navigable.

    Raises:
        HCMInputError: missing file, unknown extension, no ``NavArea*`` mesh, no navigable cell.
    """
    path = Path(path).expanduser().resolve()
    if not (0.05 <= cell <= 2.0):
        raise HCMInputError(f"cell: expected a cell size in [0.05, 2] m, got {cell!r}")
    if not (0.0 <= margin <= 5.0):
        raise HCMInputError(f"margin: expected a margin in [0, 5] m, got {margin!r}")
    if not (0.0 <= max_nav_slope_deg < 90.0):
        raise HCMInputError(f"max_nav_slope_deg: expected degrees in [0, 90), got {max_nav_slope_deg!r}")
    if not path.is_file():
        raise HCMInputError(f"{path}: expected an existing scene file, got no such file")
    suffix = path.suffix.lower()
    if suffix in USD_SUFFIXES:
        meshes = read_usd(path)
    elif suffix in BLEND_SUFFIXES:
        meshes = read_blend(path)
    else:
        raise HCMInputError(f"{path}: expected a scene file ending in one of "
                            f"{USD_SUFFIXES + BLEND_SUFFIXES}, got {suffix or 'no extension'!r}")
    return UserScene(path, file_sha256(path), meshes, cell=cell, margin=margin, max_nav_slope_deg=max_nav_slope_deg)


__all__ = ["UserMesh", "UserScene", "ObstacleField", "load_user_scene", "classify", "read_usd", "read_blend",
           "file_sha256"]
