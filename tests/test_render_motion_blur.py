"""Motion blur's plain parts: the PC2 point cache Blender's Mesh Cache modifier reads, the angle unwrap of
the camera's keyframes, and the job's validation (``final`` only, a shutter of at most one frame)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from generator.render.blender import RenderJob
from generator.render.motion_blur import unwrap_angle, write_pc2
from hcm.errors import HCMInputError


def test_pc2_header_and_round_trip(tmp_path):
    v = np.random.default_rng(0).normal(size=(5, 7, 3)).astype(np.float32)
    write_pc2(tmp_path / "a.pc2", v)
    raw = (tmp_path / "a.pc2").read_bytes()
    # magic, version 1, 7 points, start frame 0, sample rate 1, 5 samples: 32 bytes, then the floats
    assert raw[:12] == b"POINTCACHE2\0" and len(raw) == 32 + v.size * 4
    assert np.frombuffer(raw[12:20], "<i4").tolist() == [1, 7]
    assert np.frombuffer(raw[20:28], "<f4").tolist() == [0.0, 1.0]
    assert np.frombuffer(raw[28:32], "<i4").tolist() == [5]
    np.testing.assert_array_equal(np.frombuffer(raw[32:], "<f4").reshape(v.shape), v)
    with pytest.raises(ValueError):
        write_pc2(tmp_path / "b.pc2", v[0])


def test_unwrap_angle_turns_the_short_way_and_keeps_bits_otherwise():
    assert unwrap_angle(-3.1, 3.1) == pytest.approx(-3.1 + 2 * math.pi)  # 179.6° -> -177.6°: 4.6°, not 355°
    assert unwrap_angle(3.1, -3.1) == pytest.approx(3.1 - 2 * math.pi)
    assert unwrap_angle(0.1, 4 * math.pi) == pytest.approx(0.1 + 4 * math.pi)
    x = 1.2345678901234567
    assert unwrap_angle(x, 1.0) is x  # no turn needed: the very value


def test_motion_blur_is_final_only_and_at_most_one_frame():
    K = np.eye(3)[None]
    job = RenderJob(16, 16, K, np.eye(3)[None], np.zeros((1, 3)), quality="final", motion_blur=0.5)
    job.validate()
    for bad, quality in ((0.5, "preview"), (1.5, "final"), (-0.1, "final")):
        with pytest.raises(HCMInputError, match="RenderJob.motion_blur"):
            RenderJob(16, 16, K, np.eye(3)[None], np.zeros((1, 3)), quality=quality, motion_blur=bad).validate()
    with pytest.raises(HCMInputError, match="RenderJob.final_lighting"):
        RenderJob(16, 16, K, np.eye(3)[None], np.zeros((1, 3)), final_lighting="studio").validate()
