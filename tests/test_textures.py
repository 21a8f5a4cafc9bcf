"""Procedural material textures: shape, determinism, tileability, every family, feature richness."""

from __future__ import annotations

import time

import numpy as np
import pytest

from generator.scenes import MATERIAL_FAMILIES, Material
from generator.scenes.families import material
from generator.textures import PAINTERS, corner_count, linear_to_srgb, noise, paint_material, srgb_to_linear
from hcm.errors import HCMInputError

SIZE = 256


def _mat(family: str, seed: int = 0) -> Material:
    return material(np.random.default_rng(seed), family)


@pytest.fixture(scope="module")
def painted() -> dict[tuple[str, int], np.ndarray]:
    return {(f, s): paint_material(_mat(f, s), size=SIZE) for f in MATERIAL_FAMILIES for s in (0, 1, 2)}


def test_every_family_has_a_painter():
    assert set(PAINTERS) == set(MATERIAL_FAMILIES)


@pytest.mark.parametrize("family", MATERIAL_FAMILIES)
def test_shape_dtype_determinism(painted, family):
    img = painted[(family, 0)]
    assert img.shape == (SIZE, SIZE, 3) and img.dtype == np.uint8
    again = paint_material(_mat(family, 0), size=SIZE)
    assert again.tobytes() == img.tobytes()
    m = _mat(family, 0)
    other = Material(m.family, m.base_color, m.accent_color, m.scale, m.roughness, m.seed + 1)
    assert paint_material(other, size=SIZE).tobytes() != img.tobytes()


def _seam_ratio(g: np.ndarray) -> float:
    """Wrap-around column difference over the 99th percentile of the interior ones."""
    inner = np.abs(np.diff(g, axis=1)).mean(axis=0)
    return float(np.abs(g[:, 0] - g[:, -1]).mean() / max(np.quantile(inner, 0.99), 1e-6))


@pytest.mark.parametrize("family", MATERIAL_FAMILIES)
def test_tileable(painted, family):
    for s in (0, 1, 2):
        g = painted[(family, s)].astype(np.float64).mean(-1)
        assert _seam_ratio(g) < 1.5, (family, s, "left/right seam")
        assert _seam_ratio(g.T) < 1.5, (family, s, "top/bottom seam")


def test_seam_measure_catches_a_non_tileable_image(painted):
    g = painted[("concrete", 0)].astype(np.float64).mean(-1)
    assert _seam_ratio(g[:, :219]) > 1.5  # a crop: the wrap joins unrelated columns
    assert _seam_ratio(g + np.linspace(0, 60, SIZE)[None, :]) > 1.5  # a brightness ramp


@pytest.mark.parametrize("family", MATERIAL_FAMILIES)
def test_feature_rich(painted, family):
    for s in (0, 1, 2):
        img = painted[(family, s)]
        grad = np.abs(np.diff(img.astype(np.float64).mean(-1), axis=1)).mean()
        assert grad > 2.0, (family, s, grad)
        assert corner_count(img) >= 40, (family, s, corner_count(img))


def test_feature_measure_rejects_flat_and_smooth_images():
    flat = np.full((SIZE, SIZE, 3), 128, dtype=np.uint8)
    smooth = np.broadcast_to(np.linspace(0, 255, SIZE)[None, :, None], (SIZE, SIZE, 3)).astype(np.uint8)
    assert corner_count(flat) == 0 and corner_count(smooth) == 0


def test_colours_follow_the_material():
    m = _mat("plaster", 3)
    bright = Material("plaster", (0.8, 0.8, 0.8), (0.6, 0.6, 0.6), m.scale, m.roughness, m.seed)
    dark = Material("plaster", (0.05, 0.05, 0.05), (0.03, 0.03, 0.03), m.scale, m.roughness, m.seed)
    assert paint_material(bright, size=SIZE).mean() > paint_material(dark, size=SIZE).mean() + 100
    red = Material("concrete", (0.6, 0.05, 0.05), (0.4, 0.03, 0.03), 1.0, 0.5, 1)
    mean = paint_material(red, size=SIZE).reshape(-1, 3).mean(0)
    assert mean[0] > 2 * mean[1] and mean[0] > 2 * mean[2]


def test_srgb_round_trip_and_noise_is_periodic(rng):
    c = np.linspace(0, 1, 101)
    assert np.allclose(srgb_to_linear(linear_to_srgb(c)), c, atol=1e-9)
    n = noise(rng, 64, 8.0, octaves=3)
    assert n.shape == (64, 64) and abs(float(n.mean())) < 1e-5 and abs(float(n.std()) - 1) < 1e-4
    # periodic: the Fourier series has no seam, a rolled copy is as smooth across the edge
    assert np.abs(n[:, 0] - n[:, -1]).mean() < 2 * np.abs(np.diff(n, axis=1)).mean()


def test_bad_input():
    with pytest.raises(HCMInputError, match="family"):
        paint_material(Material("velvet", (0.5, 0.5, 0.5), (0.3, 0.3, 0.3), 1.0, 0.5, 0))
    with pytest.raises(HCMInputError, match="size"):
        paint_material(_mat("brick"), size=3)


def test_speed():
    m = _mat("cobblestone", 0)
    paint_material(m)  # warm the filter cache
    t = time.perf_counter()
    paint_material(m)
    assert time.perf_counter() - t < 1.0  # measured ~0.1 s; generous on a loaded 2-core machine
