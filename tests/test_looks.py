"""People's looks: sampling, JSON round trip, Anny UVs, regions of the painted body texture."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
from PIL import Image

from generator.looks import (LOWER_KINDS, SHIRT_PATTERNS, ZONES, Look, _face_zones, body_uv, paint_body_texture,
                             sample_look)
from generator.textures import linear_to_srgb
from hcm.body import get_body_model
from hcm.errors import HCMInputError

SIZE = 512
SKIN, HAIR, SHIRT = (0.45, 0.25, 0.15), (0.6, 0.5, 0.02), (0.03, 0.08, 0.8)
LOWER, SHOES = (0.05, 0.6, 0.05), (0.8, 0.02, 0.02)


def _look(*, sleeve: str = "short", lower_kind: str = "shorts") -> Look:
    return Look(SKIN, HAIR, SHIRT, SHIRT, "plain", sleeve, lower_kind, LOWER, LOWER, "plain", SHOES, 5)


@pytest.fixture(scope="module")
def body():
    return get_body_model("anny")


@pytest.fixture(scope="module")
def zones(body):
    return _face_zones(body)


def test_sample_round_trip_and_range():
    rng = np.random.default_rng(3)
    looks = [sample_look(rng) for _ in range(200)]
    for lk in looks[:20]:
        assert Look.from_dict(json.loads(json.dumps(lk.to_dict()))) == lk
    skin_lum = np.array([np.dot(lk.skin, (0.2126, 0.7152, 0.0722)) for lk in looks])
    assert skin_lum.min() < 0.05 and skin_lum.max() > 0.5  # dark to light skin tones
    skin = np.array([lk.skin for lk in looks])
    assert (skin[:, 0] >= skin[:, 2]).all()  # skin is warm: more red than blue
    assert {lk.shirt_pattern for lk in looks} == set(SHIRT_PATTERNS)
    assert {lk.lower_kind for lk in looks} == set(LOWER_KINDS)
    assert {lk.sleeve for lk in looks} == {"short", "long"}
    assert sample_look(np.random.default_rng(3)) == looks[0]


def test_look_validation():
    d = _look().to_dict()
    with pytest.raises(HCMInputError, match="shirt_pattern"):
        Look.from_dict({**d, "shirt_pattern": "polka"})
    with pytest.raises(HCMInputError, match="skin"):
        Look.from_dict({**d, "skin": [1.5, 0.2, 0.1]})
    with pytest.raises(HCMInputError, match="shoes"):
        Look.from_dict({k: v for k, v in d.items() if k != "shoes"})
    with pytest.raises(HCMInputError, match="seed"):
        Look.from_dict({**d, "seed": "7"})
    with pytest.raises(HCMInputError, match="rng"):
        sample_look(3)


def test_body_uv_matches_anny_convention(body, zones):
    uv = body_uv(body)
    assert uv.shape == (len(body.faces), 3, 2) and (uv >= 0).all() and (uv <= 1).all()
    # Anny's own part segmentation image, read with our convention (row = (1 - v) * H), agrees.
    from anny.paths import get_anny_root_dir

    seg = np.asarray(Image.open(get_anny_root_dir() / "data/segmentation/body_parts_segmentation.png").convert("RGB"))
    h, w = seg.shape[:2]
    c = uv.mean(axis=1)

    def share(faces: np.ndarray, colors: list[tuple[int, int, int]], flip: bool) -> float:
        row = ((1 - c[faces, 1]) if flip else c[faces, 1]) * h
        px = seg[np.clip(row.astype(int), 0, h - 1), np.clip((c[faces, 0] * w).astype(int), 0, w - 1)]
        return float(np.mean([any((p == col).all() for col in colors) for p in px]))

    zone, _ = zones
    feet = np.flatnonzero(zone == ZONES.index("foot"))
    assert share(feet, [(254, 251, 251), (255, 0, 245)], True) > 0.9
    assert share(feet, [(254, 251, 251), (255, 0, 245)], False) < 0.2
    hair = np.flatnonzero(zone == ZONES.index("hair"))
    assert share(hair, [(90, 86, 255)], True) > 0.9


def _texel_labels(tex: np.ndarray, uv_points: np.ndarray) -> np.ndarray:
    """Nearest palette entry (0 skin, 1 hair, 2 shirt, 3 lower, 4 shoes) of the texels at ``uv_points``."""
    n = tex.shape[0]
    r = np.clip(((1 - uv_points[:, 1]) * n).astype(int), 0, n - 1)
    c = np.clip((uv_points[:, 0] * n).astype(int), 0, n - 1)
    px = tex[r, c].astype(np.float64)
    pal = linear_to_srgb(np.array([SKIN, HAIR, SHIRT, LOWER, SHOES])) * 255
    return np.argmin(((px[:, None] - pal[None]) ** 2).sum(-1), axis=1)


def _interior_faces(body, zone, names):
    """Faces of zones ``names`` whose three vertices touch only faces of those zones."""
    ids = [ZONES.index(n) for n in names]
    inside = np.isin(zone, ids)
    bad = np.zeros(body.num_vertices, dtype=bool)
    bad[body.faces[~inside].ravel()] = True
    return np.flatnonzero(inside & ~bad[body.faces].any(axis=1))


def _region_share(body, zone, tex, names, label) -> float:
    f = _interior_faces(body, zone, names)
    assert len(f) > 20
    return float(np.mean(_texel_labels(tex, body_uv(body)[f].mean(axis=1)) == label))


def test_regions(body, zones):
    zone, rest = zones
    short = paint_body_texture(_look(), body, size=SIZE)
    long_ = paint_body_texture(_look(sleeve="long", lower_kind="trousers"), body, size=SIZE)
    assert _region_share(body, zone, short, ["foot"], 4) > 0.95
    assert _region_share(body, zone, short, ["torso"], 2) > 0.95
    assert _region_share(body, zone, short, ["hips", "thigh_top"], 3) > 0.95
    assert _region_share(body, zone, short, ["hair"], 1) > 0.95
    assert _region_share(body, zone, short, ["forearm"], 0) > 0.95  # short sleeves: bare forearm
    assert _region_share(body, zone, long_, ["forearm"], 2) > 0.95  # long sleeves
    assert _region_share(body, zone, short, ["shin"], 0) > 0.95  # shorts: bare shins
    assert _region_share(body, zone, long_, ["shin"], 3) > 0.95  # trousers
    # The face (around the nose tip, the most forward head vertex) is skin, the crown is hair.
    head = np.flatnonzero(body.vertex_labels == 0)
    for point, label in ((rest[head[np.argmin(rest[head, 1])]], 0), (rest[head[np.argmax(rest[head, 2])]], 1)):
        faces = np.flatnonzero(np.linalg.norm(rest[body.faces].mean(axis=1) - point, axis=1) < 0.03)
        assert len(faces) > 5
        got = _texel_labels(short, body_uv(body)[faces].mean(axis=1))
        assert np.mean(got == label) > 0.9, (label, np.bincount(got))
    # Texels outside every UV island take a neighbouring region's colour, never a background.
    assert len(np.unique(short.reshape(-1, 3), axis=0)) < 600


def test_determinism_and_variety(body):
    rng = np.random.default_rng(11)
    a, b = sample_look(rng), sample_look(rng)
    ta = paint_body_texture(a, body, size=SIZE)
    assert ta.shape == (SIZE, SIZE, 3) and ta.dtype == np.uint8
    assert paint_body_texture(a, body, size=SIZE).tobytes() == ta.tobytes()
    assert np.abs(paint_body_texture(b, body, size=SIZE).astype(int) - ta).mean() > 5


def test_patterns_show(body, zones):
    zone, _ = zones
    plain = paint_body_texture(_look(), body, size=SIZE)
    torso = _interior_faces(body, zone, ["torso"])
    uvc = body_uv(body)[torso].mean(axis=1)
    for pattern in ("stripes", "checks", "print"):
        lk = Look(SKIN, HAIR, SHIRT, LOWER, pattern, "short", "shorts", LOWER, LOWER, "plain", SHOES, 5)
        got = _texel_labels(paint_body_texture(lk, body, size=SIZE), uvc)
        share = np.mean(got == 3)  # accent colour on the shirt
        assert 0.1 < share < 0.9, (pattern, share)
    assert np.mean(_texel_labels(plain, uvc) == 2) > 0.95


def test_speed_and_bad_input(body):
    paint_body_texture(_look(), body)  # builds the 1024 layout cache
    t = time.perf_counter()
    for s in range(4):
        paint_body_texture(sample_look(np.random.default_rng(s)), body)
    assert (time.perf_counter() - t) / 4 < 0.5  # measured ~0.09 s at 1024^2
    with pytest.raises(HCMInputError, match="size"):
        paint_body_texture(_look(), body, size=10)
    with pytest.raises(HCMInputError, match="look"):
        paint_body_texture({"skin": SKIN}, body)
    with pytest.raises(HCMInputError, match="model"):
        body_uv(object())


def test_garments_stand_out_from_the_skin():
    from generator.looks import MIN_SKIN_CONTRAST
    from generator.textures import linear_to_srgb

    rng = np.random.default_rng(7)
    looks = [sample_look(rng) for _ in range(300)]

    def far(a, b):
        return np.linalg.norm(linear_to_srgb(np.asarray(a)) - linear_to_srgb(np.asarray(b))) >= MIN_SKIN_CONTRAST

    assert np.mean([far(lk.lower_color, lk.skin) for lk in looks]) >= 0.99
    assert np.mean([far(lk.shirt_color, lk.skin) for lk in looks]) >= 0.99
