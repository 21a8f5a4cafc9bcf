"""Auto exposure: the pure metering functions on hand cases, and the people of a rendered sequence of
every scene family inside the band (preview)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from generator.render.blender import probe_frames
from generator.render.exposure import (EXPOSURE_BAND, EXPOSURE_RANGE, EXPOSURE_TARGET, MIN_PEOPLE_PIXELS,
                                       display_luma, next_exposure, people_luma, srgb_to_linear)
from generator.scenes import SCENE_FAMILIES
from hcm.io.frames import frame_path, read_mask_png, read_rgb_png


def _encode(linear: np.ndarray) -> np.ndarray:
    """The sRGB curve, written out here (Blender's "Standard" view) to 8 bits."""
    x = np.clip(linear, 0.0, 1.0)
    v = np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055)
    return np.round(v * 255).astype(np.uint8)


def test_srgb_and_luma_hand_values():
    np.testing.assert_allclose(srgb_to_linear(np.array([0.0, 0.04045, 0.5, 1.0])),
                               [0.0, 0.04045 / 12.92, 0.21404114, 1.0], rtol=1e-6)
    grey = np.full((2, 3, 3), 128, dtype=np.uint8)
    np.testing.assert_allclose(display_luma(grey), 128 / 255)
    red = np.zeros((1, 1, 3), dtype=np.uint8)
    red[..., 0] = 255
    assert display_luma(red)[0, 0] == pytest.approx(0.2126)


def test_people_luma_reads_the_people_or_the_picture():
    rgb = np.zeros((10, 10, 3), dtype=np.uint8)
    rgb[:, :5] = 200  # the person's half
    mask = np.zeros((10, 10), dtype=np.uint16)
    mask[:, :5] = 1
    assert people_luma([rgb], [mask]) == (pytest.approx(200 / 255), 50)
    few = np.zeros_like(mask)
    few[0, :MIN_PEOPLE_PIXELS // 2] = 2
    value, count = people_luma([rgb], [few])  # too few people pixels: the whole picture's median
    assert count == 0 and value == pytest.approx(np.median(display_luma(rgb)))


def test_one_step_lands_on_the_target_under_the_standard_view():
    rng = np.random.default_rng(0)
    albedo = rng.uniform(0.01, 0.06, size=(40, 40, 1)) * np.ones(3)  # a dark person: linear light
    mask = np.ones((40, 40), dtype=np.uint16)
    measured, _ = people_luma([_encode(albedo)], [mask])
    ev = next_exposure(0.0, measured)
    after, _ = people_luma([_encode(albedo * 2 ** ev)], [mask])
    assert ev > 0 and after == pytest.approx(EXPOSURE_TARGET, abs=0.01)
    assert next_exposure(0.0, 0.0) <= EXPOSURE_RANGE[1] and next_exposure(0.0, 1.0) < 0
    assert next_exposure(7.5, 0.0) == EXPOSURE_RANGE[1]


def test_probe_frames_spread_over_the_sequence():
    assert probe_frames(300) == [0, 150, 299] and probe_frames(2) == [0, 1] and probe_frames(1) == [0]


GENERATE = """
import sys
from pathlib import Path
from generator.pipeline import generate_sequence
from generator.spec import GeneratorConfig, make_spec
spec = make_spec(GeneratorConfig(seed=2, n_frames=8, width=160, height=90, people=(2, 2), scenes=(sys.argv[1],)), 0)
print(generate_sequence(spec, Path(sys.argv[2]), quality="preview", usd=False).path)
"""


@pytest.mark.slow
@pytest.mark.parametrize("family", SCENE_FAMILIES)
def test_people_land_in_the_exposure_band(family, tmp_path):
    """Every scene family, preview: the people's median display luma over all frames, read from the
    written PNGs and masks, lies in the band; meta.json and render_log.json say the exposure."""
    r = subprocess.run([sys.executable, "-c", GENERATE, family, str(tmp_path)], capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    seq = tmp_path / "seq_00000"
    frames = range(8)
    value, count = people_luma([read_rgb_png(frame_path(seq, "rgb", f)) for f in frames],
                               [read_mask_png(frame_path(seq, "masks", f)) for f in frames])
    assert count >= MIN_PEOPLE_PIXELS and EXPOSURE_BAND[0] <= value <= EXPOSURE_BAND[1], (family, value)
    meta, log = (json.loads((seq / f).read_text()) for f in ("meta.json", "render_log.json"))
    assert meta["exposure"] == log["exposure"] and EXPOSURE_RANGE[0] <= meta["exposure"] <= EXPOSURE_RANGE[1]
    assert log["metered_luma"] == pytest.approx(EXPOSURE_TARGET, abs=0.03)
