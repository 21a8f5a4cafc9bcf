"""Scene data types: terrain, materials, obstacles, lighting, the navigable grid and ``Scene``.

Everything is plain data (dataclasses of floats, ints, strings and lists) with ``to_dict`` /
``from_dict`` that round-trip exactly through JSON. Geometry queries are numpy-only:

    scene.extent                                     (xmin, ymin, xmax, ymax) of the ground, metres
    scene.terrain_height(xy (N, 2)) -> (N,)          height of the ground, metres
    scene.obstacle_distance(points (N, 3)) -> (N,)   signed distance to the nearest obstacle
                                                      (negative inside), metres
    scene.is_navigable(xy (N, 2)) -> (N,) bool       inside a labelled navigable cell

World: metres, +Z up (docs/conventions.md). See ``docs/scenes.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hcm.errors import HCMInputError
from hcm.io.scene import check_points, check_xy

OBSTACLE_SHAPES = ("box", "cylinder", "sphere")


def _f(x) -> float:
    return float(x)


def _fl(xs) -> list[float]:
    return [float(v) for v in xs]


# --------------------------------------------------------------------------------------------- terrain
@dataclass
class Wave:
    """One sinusoid of the height field: ``amplitude * sin(kx * x + ky * y + phase)``."""

    amplitude: float
    kx: float
    ky: float
    phase: float

    def to_dict(self) -> dict:
        return {"amplitude": _f(self.amplitude), "kx": _f(self.kx), "ky": _f(self.ky), "phase": _f(self.phase)}

    @classmethod
    def from_dict(cls, d: dict) -> Wave:
        return cls(d["amplitude"], d["kx"], d["ky"], d["phase"])


@dataclass
class Terrain:
    """Smooth analytic height field ``z = base + gx x + gy y + sum_k a_k sin(kx_k x + ky_k y + phi_k)``.

    Its gradient norm is bounded by ``|g| + sum_k |a_k| |k_k|`` everywhere (:meth:`slope_bound_deg`),
    which the samplers keep at or below their slope limit (8 degrees by default).
    """

    base: float = 0.0
    grade: tuple[float, float] = (0.0, 0.0)
    waves: list[Wave] = field(default_factory=list)

    def height(self, xy) -> np.ndarray:
        """Heights ``(N,)`` at ``xy (N, 2)``."""
        xy = check_xy(xy)
        z = self.base + self.grade[0] * xy[:, 0] + self.grade[1] * xy[:, 1]
        for w in self.waves:
            z = z + w.amplitude * np.sin(w.kx * xy[:, 0] + w.ky * xy[:, 1] + w.phase)
        return z

    def gradient(self, xy) -> np.ndarray:
        """Gradient ``(N, 2)`` (dz/dx, dz/dy) at ``xy (N, 2)``."""
        xy = check_xy(xy)
        g = np.tile(np.asarray(self.grade, dtype=np.float64), (len(xy), 1))
        for w in self.waves:
            c = w.amplitude * np.cos(w.kx * xy[:, 0] + w.ky * xy[:, 1] + w.phase)
            g[:, 0] += c * w.kx
            g[:, 1] += c * w.ky
        return g

    def slope_deg(self, xy) -> np.ndarray:
        """Slope angle ``(N,)`` in degrees at ``xy (N, 2)``."""
        return np.degrees(np.arctan(np.linalg.norm(self.gradient(xy), axis=1)))

    def slope_bound_deg(self) -> float:
        """An upper bound of the slope anywhere, degrees."""
        s = math.hypot(*self.grade) + sum(abs(w.amplitude) * math.hypot(w.kx, w.ky) for w in self.waves)
        return math.degrees(math.atan(s))

    @property
    def is_flat(self) -> bool:
        return not self.waves and self.grade == (0.0, 0.0)

    def to_dict(self) -> dict:
        return {"base": _f(self.base), "grade": _fl(self.grade), "waves": [w.to_dict() for w in self.waves]}

    @classmethod
    def from_dict(cls, d: dict) -> Terrain:
        return cls(d["base"], tuple(d["grade"]), [Wave.from_dict(w) for w in d["waves"]])


# --------------------------------------------------------------------------------------------- materials
@dataclass
class Material:
    """What a renderer needs to paint a procedural image texture.

    Attributes:
        family: texture family (``asphalt``, ``tiles``, ``grass``, ``brick``, ``concrete``, ...).
        base_color, accent_color: linear RGB in [0, 1].
        scale: size of one texture repeat on the surface, metres.
        roughness: in [0, 1].
        seed: seed of the texture's own noise (the painter draws from ``default_rng(seed)``).
    """

    family: str
    base_color: tuple[float, float, float]
    accent_color: tuple[float, float, float]
    scale: float
    roughness: float
    seed: int

    def to_dict(self) -> dict:
        return {"family": self.family, "base_color": _fl(self.base_color), "accent_color": _fl(self.accent_color),
                "scale": _f(self.scale), "roughness": _f(self.roughness), "seed": int(self.seed)}

    @classmethod
    def from_dict(cls, d: dict) -> Material:
        return cls(d["family"], tuple(d["base_color"]), tuple(d["accent_color"]), d["scale"], d["roughness"],
                   int(d["seed"]))


# --------------------------------------------------------------------------------------------- obstacles
@dataclass
class Obstacle:
    """A solid primitive.

    Attributes:
        kind: what it is (``building``, ``tree_trunk``, ``tree_crown``, ``bench``, ``car``, ``pillar``,
            ``wall``, ``lamp_post``, ``fountain``, ``planter``, ``kiosk``, ``ceiling``, ...).
        shape: ``box`` (``size`` = full extents along its local x, y, z, rotated by ``yaw`` about +Z),
            ``cylinder`` (vertical; ``size`` = (2r, 2r, height)) or ``sphere`` (``size`` = (2r, 2r, 2r)).
        center: ``(x, y, z)`` centre of the primitive, metres.
        yaw: rotation about +Z, radians (boxes only; 0 for the others).
        material: its surface.
        group: obstacles that form one object share a group id (a tree's trunk and crown).
    """

    kind: str
    shape: str
    center: tuple[float, float, float]
    size: tuple[float, float, float]
    yaw: float
    material: Material
    group: int = 0

    def __post_init__(self) -> None:
        if self.shape not in OBSTACLE_SHAPES:
            raise HCMInputError(f"obstacle shape: expected one of {OBSTACLE_SHAPES}, got {self.shape!r}")

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance ``(N,)`` of ``points (N, 3)`` to this primitive (negative inside), exact."""
        p = points - np.asarray(self.center, dtype=np.float64)
        half = 0.5 * np.asarray(self.size, dtype=np.float64)
        if self.shape == "sphere":
            return np.linalg.norm(p, axis=1) - half[0]
        if self.shape == "cylinder":
            q = np.stack([np.linalg.norm(p[:, :2], axis=1) - half[0], np.abs(p[:, 2]) - half[2]], axis=1)
        else:
            c, s = math.cos(self.yaw), math.sin(self.yaw)
            local = np.stack([c * p[:, 0] + s * p[:, 1], -s * p[:, 0] + c * p[:, 1], p[:, 2]], axis=1)
            q = np.abs(local) - half
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
        inside = np.minimum(q.max(axis=1), 0.0)
        return outside + inside

    def footprint_radius(self) -> float:
        """Radius of a vertical cylinder about the centre that holds the primitive's footprint."""
        if self.shape == "box":
            return 0.5 * math.hypot(self.size[0], self.size[1])
        return 0.5 * self.size[0]

    def to_dict(self) -> dict:
        return {"kind": self.kind, "shape": self.shape, "center": _fl(self.center), "size": _fl(self.size),
                "yaw": _f(self.yaw), "material": self.material.to_dict(), "group": int(self.group)}

    @classmethod
    def from_dict(cls, d: dict) -> Obstacle:
        return cls(d["kind"], d["shape"], tuple(d["center"]), tuple(d["size"]), d["yaw"],
                   Material.from_dict(d["material"]), int(d["group"]))


# --------------------------------------------------------------------------------------------- lighting
@dataclass
class PointLight:
    position: tuple[float, float, float]
    intensity: float  # watts (Blender point light power)
    color: tuple[float, float, float]

    def to_dict(self) -> dict:
        return {"position": _fl(self.position), "intensity": _f(self.intensity), "color": _fl(self.color)}

    @classmethod
    def from_dict(cls, d: dict) -> PointLight:
        return cls(tuple(d["position"]), d["intensity"], tuple(d["color"]))


@dataclass
class Lighting:
    """Sun and sky.

    Attributes:
        sun_direction: unit vector from the scene towards the sun (+Z up).
        sun_intensity: irradiance of the sun, W/m^2 (Blender sun "strength"); 0 indoors without windows.
        sun_color: linear RGB.
        sky_zenith_color, sky_horizon_color: linear RGB of a vertical sky gradient.
        sky_intensity: strength of the sky (world) light.
        point_lights: extra lights (the ceiling lamps of a hall).
    """

    sun_direction: tuple[float, float, float]
    sun_intensity: float
    sun_color: tuple[float, float, float]
    sky_zenith_color: tuple[float, float, float]
    sky_horizon_color: tuple[float, float, float]
    sky_intensity: float
    point_lights: list[PointLight] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"sun_direction": _fl(self.sun_direction), "sun_intensity": _f(self.sun_intensity),
                "sun_color": _fl(self.sun_color), "sky_zenith_color": _fl(self.sky_zenith_color),
                "sky_horizon_color": _fl(self.sky_horizon_color), "sky_intensity": _f(self.sky_intensity),
                "point_lights": [p.to_dict() for p in self.point_lights]}

    @classmethod
    def from_dict(cls, d: dict) -> Lighting:
        return cls(tuple(d["sun_direction"]), d["sun_intensity"], tuple(d["sun_color"]),
                   tuple(d["sky_zenith_color"]), tuple(d["sky_horizon_color"]), d["sky_intensity"],
                   [PointLight.from_dict(p) for p in d["point_lights"]])


# --------------------------------------------------------------------------------------------- navigation
@dataclass
class NavGrid:
    """Boolean occupancy grid of the navigable area.

    Cell ``(i, j)`` (row ``i`` along y, column ``j`` along x) covers
    ``[x0 + j c, x0 + (j+1) c) x [y0 + i c, y0 + (i+1) c)``; points outside the grid are not navigable.
    Serialised as ``np.packbits`` of the row-major cells in hex (exact, compact).
    """

    origin: tuple[float, float]
    cell: float
    cells: np.ndarray  # (ny, nx) bool

    def __post_init__(self) -> None:
        self.cells = np.asarray(self.cells, dtype=bool)
        if self.cells.ndim != 2:
            raise HCMInputError(f"NavGrid.cells: expected a 2-D bool array, got shape {self.cells.shape}")
        if not self.cell > 0:
            raise HCMInputError(f"NavGrid.cell: expected a positive cell size, got {self.cell!r}")

    @property
    def shape(self) -> tuple[int, int]:
        return tuple(int(s) for s in self.cells.shape)  # type: ignore[return-value]

    def centers(self) -> np.ndarray:
        """Cell centres ``(ny, nx, 2)``."""
        ny, nx = self.shape
        xs = self.origin[0] + (np.arange(nx) + 0.5) * self.cell
        ys = self.origin[1] + (np.arange(ny) + 0.5) * self.cell
        X, Y = np.meshgrid(xs, ys)
        return np.stack([X, Y], axis=-1)

    def index(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Row, column and an inside-the-grid mask for ``xy (N, 2)``."""
        finite = np.isfinite(xy).all(axis=1)
        safe = np.where(finite[:, None], xy, np.asarray(self.origin) - self.cell)
        j = np.floor((safe[:, 0] - self.origin[0]) / self.cell).astype(np.int64)
        i = np.floor((safe[:, 1] - self.origin[1]) / self.cell).astype(np.int64)
        ny, nx = self.shape
        ok = (i >= 0) & (i < ny) & (j >= 0) & (j < nx) & finite
        return np.clip(i, 0, ny - 1), np.clip(j, 0, nx - 1), ok

    def contains(self, xy) -> np.ndarray:
        xy = check_xy(xy)
        i, j, ok = self.index(xy)
        return ok & self.cells[i, j]

    def share(self) -> float:
        return float(self.cells.mean())

    def to_dict(self) -> dict:
        return {"origin": _fl(self.origin), "cell": _f(self.cell), "shape": list(self.shape),
                "bits_hex": np.packbits(self.cells.ravel()).tobytes().hex()}

    @classmethod
    def from_dict(cls, d: dict) -> NavGrid:
        ny, nx = (int(s) for s in d["shape"])
        bits = np.unpackbits(np.frombuffer(bytes.fromhex(d["bits_hex"]), dtype=np.uint8))[: ny * nx]
        return cls(tuple(d["origin"]), d["cell"], bits.astype(bool).reshape(ny, nx))


# --------------------------------------------------------------------------------------------- scene
@dataclass
class Scene:
    """One procedural scene.

    Attributes:
        id: stable identifier (``<family>/<seed>``).
        family: the scene family.
        extent: ``(xmin, ymin, xmax, ymax)`` of the ground, metres (the ground slab's rectangle; part of
            the cameras' ``SceneQuery``: camera centres stay inside it).
        terrain: the height field.
        ground_material: the ground surface.
        obstacles: solid primitives.
        lighting: sun, sky, lamps.
        navigable: where people may walk.
        indoor: True for halls (a ceiling closes the scene).
    """

    id: str
    family: str
    extent: tuple[float, float, float, float]
    terrain: Terrain
    ground_material: Material
    obstacles: list[Obstacle]
    lighting: Lighting
    navigable: NavGrid
    indoor: bool = False

    # ---- the query protocol
    def terrain_height(self, xy) -> np.ndarray:
        """Ground height ``(N,)`` at ``xy (N, 2)``."""
        return self.terrain.height(xy)

    def obstacle_distance(self, points) -> np.ndarray:
        """Signed distance ``(N,)`` from ``points (N, 3)`` to the nearest obstacle (negative inside);
        ``+inf`` when the scene has no obstacles. The terrain is not an obstacle."""
        p = check_points(points)
        d = np.full(len(p), np.inf)
        for ob in self.obstacles:
            d = np.minimum(d, ob.distance(p))
        return d

    def is_navigable(self, xy) -> np.ndarray:
        """``(N,)`` bool: ``xy (N, 2)`` lies in a navigable cell."""
        return self.navigable.contains(xy)

    def navigable_margin(self, xy) -> np.ndarray:
        """Smooth-ish signed distance ``(N,)`` to the border of the navigable area (positive inside),
        bilinear in the cell-centre distance transform; used as a penalty by placement."""
        from generator.scenes.navigation import margin_field

        return margin_field(self)(check_xy(xy))

    def to_dict(self) -> dict:
        return {"id": self.id, "family": self.family, "extent": _fl(self.extent), "terrain": self.terrain.to_dict(),
                "ground_material": self.ground_material.to_dict(),
                "obstacles": [o.to_dict() for o in self.obstacles], "lighting": self.lighting.to_dict(),
                "navigable": self.navigable.to_dict(), "indoor": bool(self.indoor)}

    @classmethod
    def from_dict(cls, d: dict) -> Scene:
        try:
            return cls(d["id"], d["family"], tuple(d["extent"]), Terrain.from_dict(d["terrain"]),
                       Material.from_dict(d["ground_material"]), [Obstacle.from_dict(o) for o in d["obstacles"]],
                       Lighting.from_dict(d["lighting"]), NavGrid.from_dict(d["navigable"]), bool(d["indoor"]))
        except (KeyError, TypeError, ValueError) as e:
            raise HCMInputError(f"scene dict: malformed ({type(e).__name__}: {e})") from e
