"""A person's look (skin, hair, clothes) painted as an image texture on Anny's UV layout (no renderer).

    look = sample_look(rng)                        # plain data, JSON round trip
    uv = body_uv(body)                             # (F, 3, 2) per face corner, origin bottom-left
    tex = paint_body_texture(look, body)           # (1024, 1024, 3) uint8 sRGB

Regions come from each vertex's dominant skinning bone (``body.vertex_labels``, docs/body.md) refined by
the T-pose position (how far down the thigh, along the upper arm, where on the head): skin by
default, shirt on the torso and the upper arms (+ forearms with long sleeves), the lower garment on
the hips and thighs (+ shins for trousers), shoes on the feet, hair on the top and back of the head.
Every texel takes the region of the UV triangle it lies in, texels outside all triangles the nearest
triangle's (so bilinear lookups at UV seams do not bleed skin). Patterns (stripes, checks) are laid
out on the T-pose body, not in texture space, so stripes run round the torso and the sleeves.
See ``docs/looks_and_textures.md``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from generator.textures import linear_to_srgb, noise, srgb_to_linear, to_uint8_srgb
from hcm.errors import FormatError, HCMInputError

SHIRT_PATTERNS: tuple[str, ...] = ("plain", "stripes", "checks", "print")
SLEEVES: tuple[str, ...] = ("short", "long")
LOWER_KINDS: tuple[str, ...] = ("trousers", "shorts", "skirt")
LOWER_PATTERNS: tuple[str, ...] = ("plain", "stripes", "checks")

#: Least sRGB distance (0-1 per channel) between a garment's colour and the skin it covers.
MIN_SKIN_CONTRAST = 0.25
MAX_GARMENT_DRAWS = 8

#: Monk Skin Tone scale (10 swatches, light to dark), sRGB hex: the range skin tones are drawn from.
MONK_SKIN_TONES: tuple[str, ...] = ("f6ede4", "f3e7db", "f7ead0", "eadaba", "d7bd96",
                                    "a07e56", "825c43", "604134", "3a312a", "292420")
#: Hair colours (sRGB) and how often they are drawn.
_HAIR = {"black": ((0.08, 0.06, 0.05), 0.35), "dark_brown": ((0.22, 0.15, 0.10), 0.25),
         "brown": ((0.40, 0.27, 0.16), 0.14), "blonde": ((0.78, 0.66, 0.44), 0.10),
         "auburn": ((0.52, 0.24, 0.12), 0.07), "grey": ((0.62, 0.61, 0.59), 0.09)}
#: Clothing colours (sRGB); neutrals first and drawn more often.
_CLOTH = {"black": (0.08, 0.08, 0.09), "white": (0.92, 0.92, 0.90), "grey": (0.50, 0.50, 0.52),
          "navy": (0.12, 0.16, 0.32), "beige": (0.80, 0.72, 0.58), "denim": (0.25, 0.36, 0.55),
          "olive": (0.38, 0.40, 0.20), "burgundy": (0.45, 0.10, 0.16), "red": (0.78, 0.15, 0.15),
          "forest": (0.13, 0.35, 0.20), "sky": (0.50, 0.68, 0.85), "yellow": (0.92, 0.78, 0.22),
          "brown": (0.42, 0.28, 0.18), "pink": (0.90, 0.60, 0.70), "orange": (0.92, 0.50, 0.18),
          "purple": (0.40, 0.25, 0.55)}
_CLOTH_W = np.array([3, 2.5, 2.5, 2.5, 1.5, 2.5, 1, 1, 1, 1, 1, 0.7, 1, 0.7, 0.7, 0.7])
_LOWER = ("black", "grey", "navy", "beige", "denim", "olive", "brown", "burgundy", "white")
_SHOES = {"black": (0.06, 0.06, 0.06), "white": (0.90, 0.90, 0.88), "brown": (0.30, 0.18, 0.10),
          "grey": (0.45, 0.45, 0.47), "navy": (0.12, 0.15, 0.30), "red": (0.65, 0.12, 0.12)}

Color = tuple[float, float, float]


def _hex_linear(h: str) -> np.ndarray:
    return srgb_to_linear(np.array([int(h[i:i + 2], 16) for i in (0, 2, 4)]) / 255.0)


def _linear(c) -> np.ndarray:
    return srgb_to_linear(np.asarray(c, dtype=np.float64))


def _col(c) -> Color:
    return tuple(float(v) for v in np.clip(c, 0.0, 1.0))  # type: ignore[return-value]


@dataclass
class Look:
    """What a person wears. Colours are linear RGB in [0, 1].

    Attributes:
        skin, hair: skin tone and hair colour.
        shirt_color, shirt_accent: the shirt and its pattern's second colour.
        shirt_pattern: one of :data:`SHIRT_PATTERNS`; sleeve: ``short`` or ``long``.
        lower_kind: ``trousers``, ``shorts`` or ``skirt``; lower_color, lower_accent, lower_pattern
            (one of :data:`LOWER_PATTERNS`) as for the shirt.
        shoes: shoe colour.
        seed: seed of the printed pattern's noise.
        hair_style: one of :data:`generator.hair.HAIR_STYLES`: the hair mesh over the painted hair
            (``none``: painted only; only ``hcm-generate --hair`` gives others, generator/hair.py).
        garment: the lower garment is also a mesh over its painting (a skirt or shorts; only
            ``hcm-generate --garments`` sets it, generator/garments.py).
    """

    skin: Color
    hair: Color
    shirt_color: Color
    shirt_accent: Color
    shirt_pattern: str
    sleeve: str
    lower_kind: str
    lower_color: Color
    lower_accent: Color
    lower_pattern: str
    shoes: Color
    seed: int
    hair_style: str = "none"
    garment: bool = False

    def __post_init__(self) -> None:
        from generator.hair import HAIR_STYLES

        for key, allowed in (("shirt_pattern", SHIRT_PATTERNS), ("sleeve", SLEEVES), ("lower_kind", LOWER_KINDS),
                             ("lower_pattern", LOWER_PATTERNS), ("hair_style", HAIR_STYLES)):
            if getattr(self, key) not in allowed:
                raise FormatError("look", key, f"one of {allowed}", repr(getattr(self, key)))
        if not isinstance(self.garment, bool):
            raise FormatError("look", "garment", "true or false", repr(self.garment))
        for key in ("skin", "hair", "shirt_color", "shirt_accent", "lower_color", "lower_accent", "shoes"):
            c = getattr(self, key)
            try:
                ok = len(c) == 3 and all(0.0 <= float(v) <= 1.0 for v in c)
            except (TypeError, ValueError, OverflowError):  # OverflowError: an int too large for a float
                ok = False
            if not ok:
                raise FormatError("look", key, "3 linear RGB values in [0, 1]", repr(c))
            setattr(self, key, _col(c))

    def to_dict(self) -> dict:
        return {"skin": list(self.skin), "hair": list(self.hair), "shirt_color": list(self.shirt_color),
                "shirt_accent": list(self.shirt_accent), "shirt_pattern": self.shirt_pattern,
                "sleeve": self.sleeve, "lower_kind": self.lower_kind, "lower_color": list(self.lower_color),
                "lower_accent": list(self.lower_accent), "lower_pattern": self.lower_pattern,
                "shoes": list(self.shoes), "seed": int(self.seed)} | (
                    {} if self.hair_style == "none" else {"hair_style": self.hair_style}) | (
                    {"garment": True} if self.garment else {})

    @classmethod
    def from_dict(cls, d: dict) -> Look:
        keys = ("skin", "hair", "shirt_color", "shirt_accent", "shirt_pattern", "sleeve", "lower_kind",
                "lower_color", "lower_accent", "lower_pattern", "shoes", "seed")
        if not isinstance(d, dict):
            raise FormatError("look", None, "a JSON object", type(d).__name__)
        for k in keys:
            if k not in d:
                raise FormatError("look", k, "a value (key missing)")
        if isinstance(d["seed"], bool) or not isinstance(d["seed"], int):
            raise FormatError("look", "seed", "an integer", repr(d["seed"]))
        return cls(*(tuple(d[k]) if isinstance(d[k], list) else d[k] for k in keys[:-1]), int(d["seed"]),
                   d.get("hair_style", "none"), d.get("garment", False))


def sample_look(rng: np.random.Generator) -> Look:
    """Draw a look from ``rng`` (the only source of randomness)."""
    if not isinstance(rng, np.random.Generator):
        raise HCMInputError(f"rng: expected a numpy.random.Generator, got {type(rng).__name__}")
    tones = np.array([_hex_linear(h) for h in MONK_SKIN_TONES])
    t = rng.uniform(0.0, len(tones) - 1)
    i = min(int(t), len(tones) - 2)
    skin = (tones[i] * (1 - (t - i)) + tones[i + 1] * (t - i)) * rng.uniform(0.93, 1.05, 3)
    names = list(_HAIR)
    w = np.array([_HAIR[n][1] for n in names])
    hair = _linear(_HAIR[names[rng.choice(len(names), p=w / w.sum())]][0]) * rng.uniform(0.85, 1.15)
    cloth = list(_CLOTH)

    def garment(choices: list[str], weights: np.ndarray | None = None) -> np.ndarray:
        p = None if weights is None else weights / weights.sum()
        return _linear(_CLOTH[choices[rng.choice(len(choices), p=p)]]) * rng.uniform(0.8, 1.15, 3)

    def distinct(choices: list[str], weights: np.ndarray | None = None) -> np.ndarray:
        # Garments too close to the skin read as bare skin in a render (beige shorts on light skin):
        # redraw them, a bounded number of times so the stream stays short.
        for _ in range(MAX_GARMENT_DRAWS):
            c = garment(choices, weights)
            if np.linalg.norm(linear_to_srgb(c) - linear_to_srgb(skin)) >= MIN_SKIN_CONTRAST:
                return c
        return c

    shirt = distinct(cloth, _CLOTH_W)
    shirt_accent = garment(cloth, _CLOTH_W)
    pattern = SHIRT_PATTERNS[rng.choice(4, p=[0.5, 0.2, 0.15, 0.15])]
    sleeve = SLEEVES[int(rng.random() < 0.45)]
    lower_kind = LOWER_KINDS[rng.choice(3, p=[0.6, 0.25, 0.15])]
    lower = distinct(list(_LOWER))
    lower_accent = garment(list(_LOWER))
    lower_pattern = LOWER_PATTERNS[rng.choice(3, p=[0.8, 0.08, 0.12])]
    shoe_names = list(_SHOES)
    shoes = _linear(_SHOES[shoe_names[rng.choice(len(shoe_names), p=[0.35, 0.25, 0.2, 0.1, 0.05, 0.05])]])
    return Look(_col(skin), _col(hair), _col(shirt), _col(shirt_accent), pattern, sleeve, lower_kind, _col(lower),
                _col(lower_accent), lower_pattern, _col(shoes), int(rng.integers(0, 2**31 - 1)))


# --------------------------------------------------------------------------------------------- UV layout
def _anny(model):
    m = getattr(model, "model", None)
    if m is None or any(getattr(m, a, None) is None for a in ("texture_coordinates", "face_texture_coordinate_indices")):
        raise HCMInputError(f"model: expected the Anny body model (get_body_model('anny')), got {type(model).__name__} "
                            "without texture coordinates")
    return m


@functools.lru_cache(maxsize=4)
def body_uv(model) -> np.ndarray:
    """Per face-corner UVs ``(F, 3, 2)`` of ``model.faces`` (Anny's own UV layout), in [0, 1].

    Origin at the image's **bottom-left** (OpenGL/Blender/OBJ convention): texel row ``r`` of a
    ``size``-pixel image holds ``v = 1 - (r + 0.5) / size``. Anny's ``faces`` are triangles already,
    and ``face_texture_coordinate_indices`` indexes the UVs of the same faces in the same order.
    """
    m = _anny(model)
    tc = m.texture_coordinates.detach().cpu().numpy().astype(np.float64)
    fi = m.face_texture_coordinate_indices.detach().cpu().numpy()
    if fi.shape != model.faces.shape:
        raise HCMInputError(f"model: face UV indices {fi.shape} do not match faces {model.faces.shape}")
    uv = tc[fi]
    uv.setflags(write=False)
    return uv


#: Zones: finer than body parts, independent of the look. Garments cover sets of zones.
ZONES: tuple[str, ...] = ("skin", "hair", "eyes", "torso", "hips", "upper_arm_top", "upper_arm_low", "forearm",
                          "thigh_top", "thigh_mid", "thigh_low", "shin", "foot")


def face_zones(model) -> np.ndarray:
    """The zone (an index into :data:`ZONES`) of every face ``(F,)`` of ``model``'s mesh."""
    return _face_zones(model)[0]


@functools.lru_cache(maxsize=4)
def _face_zones(model) -> tuple[np.ndarray, np.ndarray]:
    """Zone of every face ``(F,)`` and the T-pose vertices ``(V, 3)`` (mid phenotype)."""
    from hcm.body import MID_PHENOTYPE, PART_NAMES
    from hcm.conventions import HCM24_JOINT_NAMES

    rest = model.forward(MID_PHENOTYPE, np.zeros((1, 3)), np.zeros((1, 23, 3)), np.zeros((1, 3))).vertices[0]
    joints = model.rest_joints(MID_PHENOTYPE)
    J = {n: joints[i] for i, n in enumerate(HCM24_JOINT_NAMES)}
    faces = model.faces
    lab = model.vertex_labels[faces]  # (F, 3)
    # The majority label of the corners (the first corner's when all three differ).
    part = np.where(lab[:, 1] == lab[:, 2], lab[:, 1], lab[:, 0])
    c = rest[faces].mean(axis=1)  # face centres, T-pose: facing -y, arms along ±x
    name = np.array(PART_NAMES)[part]
    zone = np.full(len(faces), ZONES.index("skin"))
    for p, z in (("eyes", "eyes"), ("upper_torso", "torso"), ("hips", "hips"), ("forearm", "forearm"),
                 ("shin", "shin"), ("foot", "foot")):
        zone[name == p] = ZONES.index(z)
    # Upper arm: the sleeve of a short shirt ends 60 % of the way from the shoulder to the elbow.
    sh, el = abs(J["left_shoulder"][0]), abs(J["left_elbow"][0])
    s = (np.abs(c[:, 0]) - sh) / (el - sh)
    arm = name == "upper_arm"
    zone[arm] = np.where(s[arm] < 0.6, ZONES.index("upper_arm_top"), ZONES.index("upper_arm_low"))
    # Thigh: shorts end 45 %, a skirt 75 % of the way from the hip to the knee.
    hz, kz = J["left_hip"][2], J["left_knee"][2]
    t = (hz - c[:, 2]) / (hz - kz)
    th = name == "thigh"
    zone[th] = np.select([t[th] < 0.45, t[th] < 0.75], [ZONES.index("thigh_top"), ZONES.index("thigh_mid")],
                         ZONES.index("thigh_low"))
    # Hair: the top of the skull and the back of the head, above the nape.
    head = name == "head"
    hv = rest[np.unique(faces[head])]
    zlo, zhi = hv[:, 2].min(), hv[:, 2].max()
    ylo, yhi = hv[:, 1].min(), hv[:, 1].max()
    zr, yr = (c[:, 2] - zlo) / (zhi - zlo), (c[:, 1] - ylo) / (yhi - ylo)  # yr: 0 at the nose, 1 at the back
    hair = head & ((zr > 0.80) | ((yr > 0.55) & (zr > 0.35)) | ((yr > 0.40) & (zr > 0.62)))
    zone[hair] = ZONES.index("hair")
    zone.setflags(write=False)
    return zone, rest


@functools.lru_cache(maxsize=4)
def _texel_layout(model, size: int) -> tuple[np.ndarray, np.ndarray]:
    """Face index ``(size, size)`` of every texel (nearest triangle outside the UV islands) and the
    T-pose position ``(size, size, 3)`` float32 of the texel on that face (barycentric, clamped)."""
    from PIL import Image, ImageDraw
    import scipy.ndimage as ndi

    uv = body_uv(model)
    px = np.empty_like(uv)
    px[..., 0] = uv[..., 0] * size - 0.5  # PIL: integer coordinates are pixel centres
    px[..., 1] = (1.0 - uv[..., 1]) * size - 0.5
    img = Image.new("I", (size, size), 0)
    draw = ImageDraw.Draw(img)
    for f, tri in enumerate(px.tolist()):
        draw.polygon([tuple(p) for p in tri], fill=f + 1)
    fid = np.asarray(img, dtype=np.int64) - 1
    empty = fid < 0
    idx = ndi.distance_transform_edt(empty, return_distances=False, return_indices=True)
    fid = fid[idx[0], idx[1]]
    # Barycentric coordinates of the texel centre in its face's UV triangle, clamped into it.
    rows, cols = np.mgrid[0:size, 0:size]
    p = np.stack([cols, rows], axis=-1).astype(np.float64)
    a, b, c = (px[fid, k] for k in range(3))
    v0, v1, v2 = b - a, c - a, p - a
    d00, d01, d11 = (v0 * v0).sum(-1), (v0 * v1).sum(-1), (v1 * v1).sum(-1)
    d20, d21 = (v2 * v0).sum(-1), (v2 * v1).sum(-1)
    den = d00 * d11 - d01 * d01
    den = np.where(np.abs(den) < 1e-12, 1.0, den)
    w1 = np.clip((d11 * d20 - d01 * d21) / den, 0.0, 1.0)
    w2 = np.clip((d00 * d21 - d01 * d20) / den, 0.0, 1.0)
    s = np.maximum(w1 + w2, 1.0)
    w1, w2 = w1 / s, w2 / s
    _, rest = _face_zones(model)
    tri = rest[model.faces[fid]]  # (size, size, 3, 3)
    pos = (1 - w1 - w2)[..., None] * tri[..., 0, :] + w1[..., None] * tri[..., 1, :] + w2[..., None] * tri[..., 2, :]
    fid = fid.astype(np.int32)
    pos = pos.astype(np.float32)
    fid.setflags(write=False)
    pos.setflags(write=False)
    return fid, pos


_GAINS = np.linspace(0.7, 1.3, 64)  # quantised brightness gains of the fabric / hair grain


@functools.lru_cache(maxsize=4)
def _zone_layout(model, size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Look-independent texel data: zone ``(size, size)`` uint8, T-pose position ``(size, size, 3)``,
    and quantised grain indices into ``_GAINS`` for fabric and for hair ``(size, size)`` uint8 (a
    fixed local generator: the same weave on every person, so painting needs no per-look noise)."""
    zone_of_face, _ = _face_zones(model)
    fid, pos = _texel_layout(model, size)
    zone = zone_of_face[fid].astype(np.uint8)
    rng = np.random.default_rng(0)
    q = lambda g: np.clip(np.round((g - _GAINS[0]) / (_GAINS[1] - _GAINS[0])), 0, len(_GAINS) - 1).astype(np.uint8)
    fabric = q(1.0 + 0.05 * noise(rng, size, 2.0))
    hair = q(1.0 + 0.12 * np.clip(noise(rng, size, 2.0, stretch=(1.0, 6.0)), -2.5, 2.5))
    for a in (zone, fabric, hair):
        a.setflags(write=False)
    return zone, pos, fabric, hair


def lower_garment_zones(lower_kind: str) -> set[str]:
    """The zones (:data:`ZONES`) a lower garment of ``lower_kind`` (:data:`LOWER_KINDS`) covers."""
    return {"hips", "thigh_top"} | {"shorts": set(), "skirt": {"thigh_mid"},
                                    "trousers": {"thigh_mid", "thigh_low", "shin"}}[lower_kind]


def _covered_zones(look: Look) -> tuple[set[str], set[str]]:
    shirt = {"torso", "upper_arm_top"} | ({"upper_arm_low", "forearm"} if look.sleeve == "long" else set())
    return shirt, lower_garment_zones(look.lower_kind)


_ARM_ZONES = tuple(ZONES.index(z) for z in ("upper_arm_top", "upper_arm_low", "forearm"))


def _pattern(kind: str, pos: np.ndarray, arm: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Accent mask ``(N,)`` bool of the garment texels at T-pose positions ``pos (N, 3)`` (``arm``:
    texels on a sleeve); stripes and checks are laid out on the body, round the torso and limbs."""
    h = np.where(arm, np.abs(pos[:, 0]), pos[:, 2])  # along the limb / up the body
    if kind == "plain":
        return np.zeros(len(pos), dtype=bool)
    if kind == "stripes":
        period = rng.uniform(0.03, 0.08)
        return np.sin(2 * np.pi * h / period) > rng.uniform(-0.3, 0.5)
    p = rng.uniform(0.03, 0.07)
    if kind == "checks":
        a = np.floor(h / p) + np.floor(pos[:, 1] / p) + np.floor(np.where(arm, pos[:, 2], pos[:, 0]) / p)
        return (a % 2).astype(bool)
    # print: blobs on the body, from two incommensurate waves per axis (cheap, no texture-space noise)
    ph = rng.uniform(0, 2 * np.pi, 6)
    k = 2 * np.pi / p
    f = (np.sin(k * pos[:, 0] + ph[0]) * np.sin(k * 1.3 * pos[:, 1] + ph[1]) * np.sin(k * 0.9 * pos[:, 2] + ph[2])
         + 0.6 * np.sin(k * 2.1 * pos[:, 0] + ph[3]) * np.sin(k * 1.7 * pos[:, 2] + ph[4]))
    return f > 0.35


def paint_body_texture(look: Look, model, *, size: int = 1024) -> np.ndarray:
    """The texture ``(size, size, 3)`` uint8 sRGB of ``look`` on ``model``'s UV layout
    (:func:`body_uv`; row 0 is the top, ``v = 1``). Deterministic from ``look`` (``look.seed``
    drives the pattern's randomness); the look-independent layout is cached per ``(model, size)``."""
    if not isinstance(look, Look):
        raise HCMInputError(f"look: expected a Look, got {type(look).__name__}")
    if not isinstance(size, (int, np.integer)) or not 64 <= size <= 8192:
        raise HCMInputError(f"size: expected an integer texture size in [64, 8192], got {size!r}")
    size = int(size)
    zone, pos, fabric, hair_grain = _zone_layout(model, size)
    shirt_z, lower_z = _covered_zones(look)
    SKIN, HAIR, EYES, SHIRT, LOWER, SHOES = range(6)
    slot_of_zone = np.full(len(ZONES), SKIN, dtype=np.uint8)
    slot_of_zone[[ZONES.index("hair"), ZONES.index("eyes"), ZONES.index("foot")]] = HAIR, EYES, SHOES
    slot_of_zone[[ZONES.index(z) for z in shirt_z]] = SHIRT
    slot_of_zone[[ZONES.index(z) for z in lower_z]] = LOWER
    slot = slot_of_zone[zone]
    # Palette index 2 * slot + accent bit; grain index per texel.
    k = (2 * slot).astype(np.uint8)
    rng = np.random.default_rng(look.seed)
    arm_of_zone = np.zeros(len(ZONES), dtype=bool)
    arm_of_zone[list(_ARM_ZONES)] = True
    for sl, kind in ((SHIRT, look.shirt_pattern), (LOWER, look.lower_pattern)):
        idx = np.flatnonzero(slot == sl)
        on = _pattern(kind, pos.reshape(-1, 3)[idx], arm_of_zone[zone.ravel()[idx]], rng)
        k.ravel()[idx[on]] += 1
    mid = np.uint8(np.argmin(np.abs(_GAINS - 1.0)))
    g = np.where(slot == HAIR, hair_grain, np.where((slot == SHIRT) | (slot == LOWER), fabric, mid))
    eyes = (0.03, 0.025, 0.02)
    palette = np.array([look.skin, look.skin, look.hair, look.hair, eyes, eyes, look.shirt_color, look.shirt_accent,
                        look.lower_color, look.lower_accent, look.shoes, look.shoes])  # (12, 3) linear
    table = to_uint8_srgb(palette[:, None, :] * _GAINS[None, :, None])  # (12, 64, 3)
    return table[k, g]
