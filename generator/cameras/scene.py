"""What a camera heuristic needs to know about a scene: the :class:`SceneQuery` protocol.

Scene writers (``generator/scenes``) implement it; :class:`FlatScene` is a minimal implementation
(flat ground plus axis-aligned boxes) for tests and examples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Optional, Protocol, runtime_checkable

import numpy as np

from hcm.errors import HCMInputError


@runtime_checkable
class SceneQuery(Protocol):
    """Ground extent, terrain and obstacles of a scene, as the camera heuristics query them (world,
    metres, +Z up).

    ``extent`` is ``(xmin, ymin, xmax, ymax)`` of the ground (cameras stand over it, see
    ``generator.cameras.common.MIN_EXTENT_MARGIN``), or ``None`` for ground without an edge.
    """

    #: ``(xmin, ymin, xmax, ymax)`` of the ground, metres; ``None``: unbounded.
    extent: Optional[tuple[float, float, float, float]]

    def terrain_height(self, xy: np.ndarray) -> np.ndarray:
        """Ground height ``(N,)`` under the points ``xy (N, 2)``."""
        ...

    def obstacle_distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance ``(N,)`` from ``points (N, 3)`` to the nearest obstacle surface, negative
        inside an obstacle. A lower bound of the true distance is enough (sphere tracing stays safe)."""
        ...


@dataclass(frozen=True)
class FlatScene:
    """Flat ground at ``ground_z`` with axis-aligned box obstacles, over ``extent`` (``None``: unbounded).

    ``boxes`` holds ``(center (3,), half_size (3,))`` pairs. ``obstacle_distance`` is the exact signed
    distance to the union of the boxes (``+inf`` without boxes).
    """

    ground_z: float = 0.0
    boxes: tuple[tuple[tuple[float, float, float], tuple[float, float, float]], ...] = field(default_factory=tuple)
    extent: Optional[tuple[float, float, float, float]] = None

    def __post_init__(self) -> None:
        if self.extent is not None:
            object.__setattr__(self, "extent", check_extent(self.extent, "FlatScene.extent"))
        for i, (c, h) in enumerate(self.boxes):
            if np.shape(c) != (3,) or np.shape(h) != (3,) or np.any(np.asarray(h) <= 0):
                raise HCMInputError(f"FlatScene: boxes[{i}] must be (center (3,), half_size (3,) > 0), got {c!r}, {h!r}")

    def terrain_height(self, xy: np.ndarray) -> np.ndarray:
        xy = np.asarray(xy, dtype=np.float64)
        return np.full(xy.shape[:-1], float(self.ground_z))

    def obstacle_distance(self, points: np.ndarray) -> np.ndarray:
        p = np.asarray(points, dtype=np.float64)
        out = np.full(p.shape[:-1], np.inf)
        for c, h in self.boxes:
            q = np.abs(p - np.asarray(c)) - np.asarray(h)
            outside = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
            inside = np.minimum(np.max(q, axis=-1), 0.0)
            out = np.minimum(out, outside + inside)
        return out


def check_extent(extent: Any, name: str = "scene extent") -> Optional[tuple[float, float, float, float]]:
    """``extent`` as ``(xmin, ymin, xmax, ymax)`` Python floats with ``xmin < xmax`` and ``ymin < ymax``
    (``None`` stays ``None``: unbounded), else :class:`HCMInputError` naming ``name``."""
    if extent is None:
        return None
    try:
        out = tuple(float(v) for v in extent)
    except (TypeError, ValueError):
        out = ()
    if len(out) != 4 or not all(math.isfinite(v) for v in out) or not (out[0] < out[2] and out[1] < out[3]):
        raise HCMInputError(f"{name}: expected (xmin, ymin, xmax, ymax) finite with xmin < xmax and "
                            f"ymin < ymax, or None, got {extent!r}")
    return out  # type: ignore[return-value]


def scene_extent(scene: Any) -> Optional[tuple[float, float, float, float]]:
    """The checked ``extent`` of a :class:`SceneQuery` (``None``: unbounded); a scene without the
    attribute raises :class:`HCMInputError`."""
    if not hasattr(scene, "extent"):
        raise HCMInputError(f"scene: expected a SceneQuery with an 'extent' attribute ((xmin, ymin, xmax, ymax) "
                            f"of the ground, or None), got a {type(scene).__name__} without one")
    return check_extent(scene.extent, f"{type(scene).__name__}.extent")


def extent_margin(extent: Optional[tuple[float, float, float, float]], xy: np.ndarray) -> np.ndarray:
    """Signed horizontal distance ``(N,)`` of ``xy (N, 2)`` to the border of ``extent``: positive inside
    (the distance to the nearest side), negative outside (minus the distance to the rectangle);
    ``+inf`` for an unbounded scene."""
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    if extent is None:
        return np.full(len(xy), np.inf)
    lo, hi = np.array(extent[:2]), np.array(extent[2:])
    inside = np.minimum(xy - lo, hi - xy).min(axis=1)
    outside = np.linalg.norm(xy - np.clip(xy, lo, hi), axis=1)
    return np.where(outside > 0, -outside, inside)


def segment_clear(scene: SceneQuery, a: np.ndarray, b: np.ndarray, *, margin: float = 0.02,
                  max_steps: int = 64) -> np.ndarray:
    """Whether the segments ``a (N, 3) → b (N, 3)`` miss every obstacle, by sphere tracing.

    A segment counts as blocked where the signed distance drops below ``margin`` before ``b``.
    Returns ``(N,)`` bool.
    """
    a = np.asarray(a, dtype=np.float64).reshape(-1, 3)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 3)
    length = np.linalg.norm(b - a, axis=-1)
    direction = (b - a) / np.maximum(length, 1e-12)[:, None]
    s = np.zeros(len(a))
    clear = np.ones(len(a), dtype=bool)
    active = length > 0
    for _ in range(max_steps):
        if not active.any():
            break
        idx = np.nonzero(active)[0]
        d = np.asarray(scene.obstacle_distance(a[idx] + s[idx, None] * direction[idx]), dtype=np.float64)
        hit = d < margin
        clear[idx[hit]] = False
        s[idx] += np.maximum(d, margin)
        done = hit | (s[idx] >= length[idx])
        active[idx[done]] = False
    # Segments still marching after max_steps crept along a surface: call them blocked (conservative).
    clear[active] = False
    return clear
