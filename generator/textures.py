"""Tileable procedural image textures for scene materials (numpy only, no renderer).

    img = paint_material(material, size=512)   # (size, size, 3) uint8 sRGB, wraps at every edge

One image covers ``material.scale`` metres of surface; mesh UVs are in units of that repeat
(:mod:`generator.meshes`) and the renderer repeats the image. Every painter works in linear RGB from
``material.base_color``/``accent_color`` and draws only from ``np.random.default_rng(material.seed)``.
Tileability comes for free from the building blocks: noise is white noise filtered in the Fourier
domain (periodic by construction) and every cell pattern (tiles, bricks, planks, stones) has a whole
number of cells per image, its lines centred on the image border so the seam is an ordinary line.
See ``docs/looks_and_textures.md``.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import numpy as np
import scipy.fft

from generator.scenes.families import MATERIAL_FAMILIES
from generator.scenes.model import Material
from hcm.errors import HCMInputError

Image = np.ndarray  # (n, n, 3) float linear RGB


# ----------------------------------------------------------------------------------- colour helpers
def linear_to_srgb(c: np.ndarray) -> np.ndarray:
    """sRGB transfer function on linear values in [0, 1] (any shape)."""
    c = np.clip(c, 0.0, 1.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1.0 / 2.4) - 0.055)


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    """Inverse of :func:`linear_to_srgb` (any shape, values in [0, 1])."""
    c = np.clip(np.asarray(c, dtype=np.float64), 0.0, 1.0)
    return np.where(c <= 0.04045, c / 12.92, np.power((c + 0.055) / 1.055, 2.4))


@functools.lru_cache(maxsize=1)
def _srgb_lut() -> np.ndarray:
    return np.round(linear_to_srgb(np.arange(65536) / 65535.0) * 255.0).astype(np.uint8)


def to_uint8_srgb(img: Image) -> np.ndarray:
    """Linear float image → uint8 sRGB (a 16-bit lookup table: finer than one sRGB level everywhere)."""
    q = (np.clip(img, 0.0, 1.0) * 65535.0 + 0.5).astype(np.uint16)
    return _srgb_lut()[q]


# ----------------------------------------------------------------------------------- building blocks
def noise(rng: np.random.Generator, n: int, wavelength: float, *, octaves: int = 1,
          stretch: tuple[float, float] = (1.0, 1.0)) -> np.ndarray:
    """Periodic band-limited noise ``(n, n)`` float32, zero mean, unit std.

    Complex white noise shaped in the Fourier domain by a Gaussian band around ``1 / wavelength``
    (pixels) per octave, octaves at halving wavelengths with halving weight (fBm). ``stretch =
    (sx, sy)`` elongates features along x/y (grain, blades). Periodic because it is a Fourier series.
    """
    spec = _band(n, float(wavelength), int(octaves), (float(stretch[0]), float(stretch[1])))
    white = rng.standard_normal((2,) + spec.shape, dtype=np.float32)
    out = scipy.fft.irfft2((white[0] + 1j * white[1]) * spec, s=(n, n)).astype(np.float32)
    out -= out.mean()
    return out / (out.std() + 1e-12)


@functools.lru_cache(maxsize=256)
def _band(n: int, wavelength: float, octaves: int, stretch: tuple[float, float]) -> np.ndarray:
    """The (cached) filter of :func:`noise`, ``(n, n // 2 + 1)`` float32."""
    fy = np.fft.fftfreq(n)[:, None] / stretch[1]
    fx = np.fft.rfftfreq(n)[None, :] / stretch[0]
    f = np.sqrt(fx * fx + fy * fy)
    spec = np.zeros(f.shape)
    for o in range(octaves):
        f0 = 2.0**o / wavelength
        spec += 0.5**o * np.exp(-0.5 * ((f - f0) / (0.5 * f0)) ** 2)
    spec = spec.astype(np.float32)
    spec.setflags(write=False)
    return spec


def _coords(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Pixel-centre coordinates in [0, 1): ``x (1, n)`` along columns, ``y (n, 1)`` along rows."""
    c = ((np.arange(n) + 0.5) / n).astype(np.float32)
    return c[None, :], c[:, None]


def _line_mask(t: np.ndarray, count: int, width: float) -> np.ndarray:
    """Soft lines at ``t = k / count`` (period 1 in t): 1 on a line of half-width ``width`` (in cell
    units), 0 away from it; symmetric about every line, including t = 0, so the image seam is a line."""
    d = np.abs((t * count + 0.5) % 1.0 - 0.5)
    return np.clip(1.5 - d / max(width, 1e-6), 0.0, 1.0) if width > 0 else np.zeros_like(d)


def _mix(a: np.ndarray, b: np.ndarray, w: np.ndarray) -> Image:
    """Per-pixel blend of colours/images ``a`` and ``b`` by weight ``w (n, n)`` (0 → a)."""
    a, b = np.asarray(a, dtype=np.float32), np.asarray(b, dtype=np.float32)
    w = np.asarray(w, dtype=np.float32)[..., None]
    return a + (b - a) * w


def _shade(img: Image, s: np.ndarray) -> Image:
    return img * np.clip(np.asarray(s, dtype=np.float32), 0.0, None)[..., None]


def _cells(rng: np.random.Generator, n: int, k: int, *, jitter: float = 0.8) -> tuple[np.ndarray, np.ndarray]:
    """Periodic Voronoi on a ``k × k`` jittered grid: cell id ``(n, n)`` and the gap ``F2 - F1``
    (in cell units) to the nearest border. Wraps because neighbour cells are taken modulo k."""
    jit = jitter * (rng.random((k, k, 2)) - 0.5)  # per cell (dx, dy) offset of its seed point
    px = ((np.arange(n) + 0.5) / n * k).astype(np.float32)
    X, Y = px[None, :], px[:, None]  # in cell units
    ci, cj = np.floor(Y).astype(np.int64), np.floor(X).astype(np.int64)
    jx, jy = jit[..., 0].astype(np.float32), jit[..., 1].astype(np.float32)
    f1 = np.full((n, n), np.inf, dtype=np.float32)  # nearest and second-nearest seed distance
    f2 = f1.copy()
    nearest = np.zeros((n, n), dtype=np.int64)
    for q, (di, dj) in enumerate((a, b) for a in (-1, 0, 1) for b in (-1, 0, 1)):
        ri, rj = ((ci + di) % k)[:, 0], ((cj + dj) % k)[0]  # the neighbour cell, wrapped
        cx = (cj + dj + 0.5).astype(np.float32) + jx[ri][:, rj]
        cy = (ci + di + 0.5).astype(np.float32) + jy[ri][:, rj]
        d = np.hypot(X - cx, Y - cy)
        f2 = np.minimum(f2, np.maximum(f1, d))
        nearest[d < f1] = q
        f1 = np.minimum(f1, d)
    ids = ((ci + nearest // 3 - 1) % k) * k + (cj + nearest % 3 - 1) % k
    return ids, f2 - f1


def _per_cell(rng: np.random.Generator, ids: np.ndarray, count: int, lo: float, hi: float) -> np.ndarray:
    return rng.uniform(lo, hi, count).astype(np.float32)[ids]


def _colors(m: Material) -> tuple[np.ndarray, np.ndarray]:
    return np.asarray(m.base_color, dtype=np.float32), np.asarray(m.accent_color, dtype=np.float32)


def _n_along(scale: float, size_m: float, *, lo: int = 1, even: bool = False) -> int:
    """How many cells of about ``size_m`` metres fit in one repeat of ``scale`` metres."""
    k = max(lo, int(round(scale / size_m)))
    return k + (k % 2) if even else k


# ----------------------------------------------------------------------------------- painters
def _asphalt(m: Material, rng: np.random.Generator, n: int) -> Image:
    base, acc = _colors(m)
    img = base * (1.0 + 0.12 * noise(rng, n, n / 6, octaves=3))[..., None]
    grit = noise(rng, n, 2.5)
    img = _shade(img, 1.0 + 0.35 * np.clip(grit, -2, 2))
    stones = noise(rng, n, 3.5) > 1.6  # light aggregate
    img = np.where(stones[..., None], np.minimum(base * 2.5 + 0.04, 1.0), img)
    stain = np.clip(noise(rng, n, n / 4, octaves=2) - 0.8, 0.0, 1.0)
    return _mix(img, acc * 0.7, 0.6 * stain)


def _tiles(m: Material, rng: np.random.Generator, n: int) -> Image:
    base, acc = _colors(m)
    k = int(rng.integers(2, 5))
    x, y = _coords(n)
    tile = (np.floor(y * k) * k + np.floor(x * k)).astype(int) % (k * k)
    tile = np.broadcast_to(tile, (n, n))
    img = _mix(base, base * 0.8 + acc * 0.2, _per_cell(rng, tile, k * k, 0.0, 1.0))
    img = _shade(img, 1.0 + 0.08 * noise(rng, n, 6, octaves=3) + 0.05 * noise(rng, n, n / 3))
    grout = np.maximum(_line_mask(x, k, 0.02), _line_mask(y, k, 0.02))
    img = _mix(img, acc * 0.5 + 0.08, grout)
    dirt = np.clip(noise(rng, n, n / 5, octaves=2) - 1.0, 0.0, 1.0)
    return _shade(img, 1.0 - 0.3 * dirt)


def _stones(m: Material, rng: np.random.Generator, n: int, k: int, gap: float) -> Image:
    base, acc = _colors(m)
    ids, border = _cells(rng, n, k)
    img = _mix(base, acc, _per_cell(rng, ids, k * k, 0.0, 0.8))
    rounded = np.clip(border / (3 * gap), 0.6, 1.0) ** 0.5  # stones darken towards their edges
    img = _shade(img, (1.0 + 0.1 * noise(rng, n, max(3.0, n / k / 6), octaves=3)) * rounded)
    joint = np.clip(1.5 - border / gap, 0.0, 1.0)
    return _mix(img, acc * 0.35, joint)


def _cobblestone(m: Material, rng: np.random.Generator, n: int) -> Image:
    return _stones(m, rng, n, _n_along(m.scale, 0.1, lo=3), 0.08)


def _gravel(m: Material, rng: np.random.Generator, n: int) -> Image:
    img = _stones(m, rng, n, _n_along(m.scale, 0.025, lo=12), 0.12)
    return _shade(img, 1.0 + 0.25 * np.clip(noise(rng, n, 2.0), -2, 2))


def _grass(m: Material, rng: np.random.Generator, n: int) -> Image:
    base, acc = _colors(m)
    blades = noise(rng, n, 4.0, stretch=(0.25, 1.0)) + 0.7 * noise(rng, n, 4.0, stretch=(1.0, 0.25))
    img = base * (1.0 + 0.35 * np.clip(blades, -2.5, 2.5))[..., None]
    dry = np.clip(0.5 + 0.6 * noise(rng, n, n / 4, octaves=2), 0.0, 1.0)
    img = _mix(img, acc * np.array([1.6, 1.3, 0.7]), 0.45 * dry)
    tips = noise(rng, n, 2.0) > 1.8
    img = np.where(tips[..., None], np.minimum(base * 1.9, 1.0), img)
    soil = noise(rng, n, n / 10, octaves=2) > 1.7
    return np.where(soil[..., None], acc * np.array([0.9, 0.6, 0.4]) + 0.02, img)


def _concrete(m: Material, rng: np.random.Generator, n: int) -> Image:
    base, acc = _colors(m)
    img = base * (1.0 + 0.08 * noise(rng, n, n / 5, octaves=4))[..., None]
    img = _shade(img, 1.0 + 0.12 * np.clip(noise(rng, n, 2.5), -2, 2))
    pores = noise(rng, n, 3.0) > 2.0
    img = np.where(pores[..., None], img * 0.45, img)
    stain = np.clip(noise(rng, n, n / 3, octaves=2) - 0.6, 0.0, 1.0)
    img = _mix(img, acc * 0.8, 0.5 * stain)
    x, y = _coords(n)
    joints = np.maximum(_line_mask(x, 1, 0.004), _line_mask(y, 1, 0.004))
    return _shade(img, 1.0 - 0.55 * joints)


def _marble(m: Material, rng: np.random.Generator, n: int) -> Image:
    base, acc = _colors(m)
    x, y = _coords(n)
    a = int(rng.integers(1, 4)) * 2 * np.pi
    b = int(rng.integers(0, 3)) * 2 * np.pi
    warp = noise(rng, n, n / 4, octaves=4)
    veins = np.abs(np.sin(a * x + b * y + 1.8 * warp))
    v = np.clip(1.0 - veins / 0.12, 0.0, 1.0)
    img = _mix(base * (1.0 + 0.05 * noise(rng, n, n / 8, octaves=3))[..., None], acc * 0.6, 0.8 * v)
    fine = np.clip(noise(rng, n, 3.0, octaves=2) - 1.6, 0.0, 1.0)
    img = _mix(img, acc * 0.7, 0.6 * fine)
    slabs = np.maximum(_line_mask(x, 2, 0.006), _line_mask(y, 2, 0.006))
    return _shade(img, 1.0 - 0.5 * slabs)


def _planks(m: Material, rng: np.random.Generator, n: int, rows: int, joints_per_row: int) -> Image:
    base, acc = _colors(m)
    x, y = _coords(n)
    row = np.broadcast_to(np.floor(y * rows).astype(int), (n, n))
    cuts = np.sort(rng.random((rows, joints_per_row)), axis=1)  # joint positions along x per row
    xx = np.broadcast_to(x, (n, n))
    c = cuts[row]  # (n, n, j)
    plank = (xx[..., None] >= c).sum(-1) % joints_per_row
    plank_id = row * joints_per_row + plank
    d_joint = np.min(np.abs(((xx[..., None] - c) + 0.5) % 1.0 - 0.5), axis=-1)
    tone = _per_cell(rng, plank_id, rows * joints_per_row, 0.0, 1.0)
    grain = noise(rng, n, 5.0, octaves=2, stretch=(12.0, 1.0))
    rings = np.sin(2 * np.pi * (y * rows * 6 + 0.8 * noise(rng, n, n / 3, stretch=(4.0, 1.0)))) * 0.5 + 0.5
    img = _mix(base, acc, np.clip(0.6 * tone + 0.35 * rings + 0.15 * grain, 0.0, 1.0))
    img = _shade(img, 1.0 + 0.1 * grain)
    seam = np.maximum(_line_mask(y, rows, 0.03), np.clip(1.5 - d_joint * n / 1.2, 0.0, 1.0))
    return _shade(img, 1.0 - 0.7 * seam)


def _wood_floor(m: Material, rng: np.random.Generator, n: int) -> Image:
    return _planks(m, rng, n, _n_along(m.scale, 0.14, lo=4), 2)


def _wood(m: Material, rng: np.random.Generator, n: int) -> Image:
    img = _planks(m, rng, n, _n_along(m.scale, 0.1, lo=3), 1)
    knots = np.clip(noise(rng, n, 8.0) - 2.2, 0.0, 1.0)
    return _shade(img, 1.0 - 0.6 * knots)


def _brick(m: Material, rng: np.random.Generator, n: int) -> Image:
    base, acc = _colors(m)
    rows = _n_along(m.scale, 0.075, lo=4, even=True)  # 65 mm brick + 10 mm joint; even rows tile
    cols = _n_along(m.scale, 0.225, lo=2)
    x, y = _coords(n)
    r = np.floor(y * rows).astype(int)
    xs = (x + 0.5 * (r % 2) / cols) % 1.0  # running bond: odd rows shifted half a brick
    brick = (r * cols + np.floor(xs * cols).astype(int)) % (rows * cols)
    brick = np.broadcast_to(brick, (n, n))
    img = _mix(base, acc, _per_cell(rng, brick, rows * cols, 0.0, 0.9))
    img = _shade(img, 1.0 + 0.12 * noise(rng, n, 3.0, octaves=3) + 0.08 * noise(rng, n, n / 4))
    mortar = np.maximum(_line_mask(np.broadcast_to(y, (n, n)), rows, 0.07), _line_mask(xs, cols, 0.025))
    mortar_col = np.array([0.45, 0.43, 0.40]) * (1.0 + 0.1 * noise(rng, n, 2.5))[..., None]
    img = _mix(img, mortar_col, mortar)
    soot = np.clip(noise(rng, n, n / 3, octaves=2) - 0.9, 0.0, 1.0)
    return _shade(img, 1.0 - 0.4 * soot)


def _plaster(m: Material, rng: np.random.Generator, n: int) -> Image:
    base, acc = _colors(m)
    img = base * (1.0 + 0.06 * noise(rng, n, n / 6, octaves=4))[..., None]
    img = _shade(img, 1.0 + 0.1 * np.clip(noise(rng, n, 2.0, octaves=2), -2.5, 2.5))
    streaks = np.clip(noise(rng, n, 10.0, octaves=2, stretch=(1.0, 10.0)) - 0.5, 0.0, 1.0)
    img = _mix(img, acc * 0.8, 0.35 * streaks)
    blot = np.clip(noise(rng, n, n / 3, octaves=2) - 1.0, 0.0, 1.0)
    return _mix(img, acc * 0.6, 0.5 * blot)


def _glass_facade(m: Material, rng: np.random.Generator, n: int) -> Image:
    base, acc = _colors(m)
    cols = _n_along(m.scale, 1.5, lo=2)
    rows = _n_along(m.scale, 1.2, lo=2)
    x, y = _coords(n)
    pane = np.broadcast_to((np.floor(y * rows) * cols + np.floor(x * cols)).astype(int), (n, n))
    v = (y * rows) % 1.0  # height inside a pane
    sky = np.broadcast_to(0.6 + 0.8 * (1.0 - v), (n, n))
    refl = noise(rng, n, n / 3, octaves=3, stretch=(1.0, 3.0))
    img = base * (sky * (1.0 + 0.25 * refl) * _per_cell(rng, pane, rows * cols, 0.7, 1.3))[..., None]
    blinds = _per_cell(rng, pane, rows * cols, 0.0, 1.0) > 0.6
    slats = np.broadcast_to(_line_mask(y, rows * 12, 0.2), (n, n))
    img = np.where((blinds & (v < 0.45))[..., None], _mix(base * 1.6, acc, slats), img)
    frame = np.maximum(_line_mask(x, cols, 0.05), _line_mask(y, rows, 0.06))
    frame_col = np.clip(acc * 1.6 + 0.05, 0.0, 1.0)
    return _mix(img, frame_col * (1.0 + 0.05 * noise(rng, n, 3.0))[..., None], frame)


def _bark(m: Material, rng: np.random.Generator, n: int) -> Image:
    base, acc = _colors(m)
    ridges = noise(rng, n, 10.0, octaves=3, stretch=(1.0, 8.0))
    img = _mix(base, acc * 0.5, np.clip(-ridges * 0.6 + 0.3, 0.0, 1.0))
    img = _shade(img, 1.0 + 0.2 * noise(rng, n, 2.5))
    cracks = np.clip(1.5 - np.abs(noise(rng, n, 14.0, stretch=(1.0, 6.0))) / 0.08, 0.0, 1.0)
    img = _shade(img, 1.0 - 0.7 * cracks)
    moss = np.clip(noise(rng, n, n / 4, octaves=2) - 1.2, 0.0, 1.0)
    return _mix(img, np.array([0.08, 0.14, 0.04]), 0.7 * moss)


def _leaves(m: Material, rng: np.random.Generator, n: int) -> Image:
    base, acc = _colors(m)
    img = np.broadcast_to(acc * 0.3, (n, n, 3)).copy()  # shadow between leaves
    for wl in (14.0, 9.0, 6.0):
        blob = noise(rng, n, wl)
        shade = 0.7 + 0.6 * rng.random()
        leaf = blob > 0.4
        img = np.where(leaf[..., None], _mix(base * shade, acc, np.clip(0.5 - 0.5 * blob, 0.0, 1.0)), img)
    img = _shade(img, 1.0 + 0.15 * noise(rng, n, 2.0))
    sun = np.clip(noise(rng, n, n / 4, octaves=2), -1.0, 1.0)
    return _shade(img, 1.0 + 0.25 * sun)


def _metal(m: Material, rng: np.random.Generator, n: int) -> Image:
    base, acc = _colors(m)
    brushed = noise(rng, n, 3.0, octaves=2, stretch=(30.0, 1.0))
    img = base * (1.0 + 0.15 * brushed + 0.06 * noise(rng, n, n / 4, octaves=2))[..., None]
    k = _n_along(m.scale, 0.5, lo=1)
    x, y = _coords(n)
    seams = np.maximum(_line_mask(x, k, 0.006), _line_mask(y, k, 0.006))
    img = _shade(img, 1.0 - 0.6 * seams)
    # rivets in a row just below every horizontal seam
    rv = 8 * k
    dx = ((x * rv) % 1.0 - 0.5) / rv
    dy = ((y * k - 0.04 + 0.5) % 1.0 - 0.5) / k
    rivet = np.clip(1.5 - np.hypot(dx, dy) * n / 2.0, 0.0, 1.0)
    img = _mix(img, np.minimum(base * 1.8 + 0.05, 1.0), rivet)
    scratches = noise(rng, n, 2.0, stretch=(20.0, 1.0)) > 2.0
    img = np.where(scratches[..., None], np.minimum(img * 1.6, 1.0), img)
    rust = np.clip(noise(rng, n, n / 5, octaves=3) - 1.3, 0.0, 1.0)
    return _mix(img, acc * np.array([1.4, 0.8, 0.5]), 0.7 * rust)


def _car_paint(m: Material, rng: np.random.Generator, n: int) -> Image:
    base, acc = _colors(m)
    img = base * (1.0 + 0.05 * noise(rng, n, n / 4, octaves=2))[..., None]
    flakes = noise(rng, n, 2.0)
    img = _shade(img, 1.0 + 0.08 * flakes)
    x, y = _coords(n)
    seams = np.maximum(_line_mask(x, 2, 0.004), _line_mask(y, 1, 0.006))
    img = _mix(img, np.array([0.01, 0.01, 0.01]), 0.9 * seams)
    dirt = np.clip(noise(rng, n, n / 5, octaves=3) - 0.7, 0.0, 1.0)
    speck = noise(rng, n, 2.5) > 1.9
    img = _mix(img, np.array([0.18, 0.15, 0.11]), 0.6 * dirt)
    return np.where(speck[..., None], img * 0.5 + 0.05, img)


def _stone(m: Material, rng: np.random.Generator, n: int) -> Image:
    base, acc = _colors(m)
    rows = _n_along(m.scale, 0.3, lo=2, even=True)
    cols = _n_along(m.scale, 0.5, lo=2)
    x, y = _coords(n)
    r = np.floor(y * rows).astype(int)
    xs = (x + 0.5 * (r % 2) / cols) % 1.0
    block = np.broadcast_to((r * cols + np.floor(xs * cols).astype(int)) % (rows * cols), (n, n))
    img = _mix(base, acc, _per_cell(rng, block, rows * cols, 0.0, 0.7))
    img = _shade(img, 1.0 + 0.1 * noise(rng, n, n / 8, octaves=4) + 0.15 * np.clip(noise(rng, n, 2.0), -2, 2))
    speck = noise(rng, n, 2.5) > 1.8
    img = np.where(speck[..., None], img * 0.55, img)
    joint = np.maximum(_line_mask(np.broadcast_to(y, (n, n)), rows, 0.03), _line_mask(xs, cols, 0.018))
    return _mix(img, acc * 0.4, joint)


PAINTERS: dict[str, Callable[[Material, np.random.Generator, int], Image]] = {
    "asphalt": _asphalt, "tiles": _tiles, "cobblestone": _cobblestone, "grass": _grass, "gravel": _gravel,
    "concrete": _concrete, "marble": _marble, "wood_floor": _wood_floor, "brick": _brick, "plaster": _plaster,
    "glass_facade": _glass_facade, "bark": _bark, "leaves": _leaves, "wood": _wood, "metal": _metal,
    "car_paint": _car_paint, "stone": _stone,
}
#: Strength of the fine grain and speckle added on top of every painter (wear, dust, pores): the
#: detail a feature tracker needs on otherwise smooth surfaces (glass, paint, planks, tiles).
GRAIN: dict[str, float] = {"tiles": 0.14, "cobblestone": 0.18, "glass_facade": 0.10, "car_paint": 0.08,
                           "wood": 0.14, "wood_floor": 0.14, "brick": 0.14, "plaster": 0.12, "marble": 0.08}


def _grain(img: Image, rng: np.random.Generator, amount: float, n: int) -> Image:
    img = _shade(img, 1.0 + amount * np.clip(noise(rng, n, 2.5, octaves=2), -2.5, 2.5))
    speck = noise(rng, n, 3.0)
    img = np.where((speck > 2.0)[..., None], img * (1.0 - 2.5 * amount), img)
    return np.where((speck < -2.2)[..., None], np.minimum(img * (1.0 + 2.5 * amount), 1.0), img)


if set(PAINTERS) != set(MATERIAL_FAMILIES):  # a new family in generator.scenes needs a painter here
    raise RuntimeError(f"texture painters {sorted(PAINTERS)} do not match "
                       f"MATERIAL_FAMILIES {sorted(MATERIAL_FAMILIES)}")


def paint_material(material: Material, *, size: int = 512) -> np.ndarray:
    """Paint ``material`` as a tileable texture.

    Args:
        material: its ``family`` picks the painter; colours are linear RGB; ``seed`` seeds the noise.
        size: image side in pixels (16–8192); one image covers ``material.scale`` metres.

    Returns:
        ``(size, size, 3)`` uint8 sRGB, row 0 at the top; wraps at every edge.
    """
    if material.family not in PAINTERS:
        raise HCMInputError(f"material.family: expected one of {MATERIAL_FAMILIES}, got {material.family!r}")
    if not isinstance(size, (int, np.integer)) or not 16 <= size <= 8192:
        raise HCMInputError(f"size: expected an integer texture size in [16, 8192], got {size!r}")
    rng = np.random.default_rng(int(material.seed))
    img = PAINTERS[material.family](material, rng, int(size))
    img = _grain(np.broadcast_to(img, (size, size, 3)), rng, GRAIN.get(material.family, 0.05), int(size))
    return to_uint8_srgb(np.broadcast_to(img, (size, size, 3)))


def corner_count(img: np.ndarray, *, threshold: float = 1e-6, window: int = 5) -> int:
    """Number of Harris corners of ``img`` ``(H, W, 3)`` uint8 (a feature-richness measure).

    Grey in [0, 1], periodic central differences, structure tensor summed over a ``window`` box,
    response ``det - 0.04 tr^2``; counts local maxima (``window`` neighbourhood) above ``threshold``.
    An absolute threshold on purpose: it measures contrast a feature tracker can use.
    """
    import scipy.ndimage as ndi

    g = np.asarray(img, dtype=np.float32).mean(-1) / 255.0
    gx = 0.5 * (np.roll(g, -1, 1) - np.roll(g, 1, 1))
    gy = 0.5 * (np.roll(g, -1, 0) - np.roll(g, 1, 0))
    sxx, syy, sxy = (ndi.uniform_filter(a, window, mode="wrap") for a in (gx * gx, gy * gy, gx * gy))
    r = sxx * syy - sxy * sxy - 0.04 * (sxx + syy) ** 2
    peak = (r == ndi.maximum_filter(r, window, mode="wrap")) & (r > threshold)
    return int(peak.sum())
