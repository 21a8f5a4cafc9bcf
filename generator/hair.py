"""Hair as geometry: a few styles built on a person's own rest mesh, carried by the head bone.

Every look paints hair on the scalp (generator/looks.py); with ``hcm-generate --hair`` a person also
gets a hair *mesh* over it, so the head's silhouette, its shading and its mask have the volume real hair
has. A style is built once per person in the rest (bind) pose of the body's rig and moves rigidly with
the rig's ``head`` bone, ``v_t = P_head(t) · B_head⁻¹ · v_rest``, which is linear blend skinning with
all the weight on one bone: the same motion as the scalp (whose vertices Anny skins almost entirely to
that bone), and what a UsdSkel mesh bound to the head joint reproduces exactly.

Styles (:data:`HAIR_STYLES`):

- ``none``: the painted hair only (close-cropped);
- ``short``: a shell over the painted hair zone, :data:`SHORT_THICKNESS` above the scalp;
- ``medium``: a fuller shell, thicker over the back and sides of the head than on top;
- ``ponytail``: the short shell and a tapered tube hanging from the back of the head.

The shell is the hair zone's own faces pushed out along the rest mesh's vertex normals, tapering to
nothing over the last :data:`TAPER` metres before the hairline, so it meets the scalp instead of leaving a
slit; its UVs are the zone's, so it shows the look's painted hair colour and grain. The tube's UVs all
point at one texel of that zone. Pure numpy; nothing here knows a renderer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

HAIR_STYLES = ("none", "short", "medium", "ponytail")
#: How often ``--hair`` draws each style (from the look's own seed; generator/looks.py).
HAIR_STYLE_WEIGHTS = (0.15, 0.40, 0.30, 0.15)
HEAD_BONE = "head"
SHORT_THICKNESS = 0.012
MEDIUM_THICKNESS = (0.02, 0.045)  # on top, at the back and sides
TAPER = 0.008
#: The ponytail: length (m), radius at its root and tip, rings and sides.
PONYTAIL = {"length": 0.22, "root_radius": 0.035, "tip_radius": 0.012, "rings": 7, "sides": 8}


@dataclass(frozen=True)
class HairMesh:
    """A hair style on one person, in the rest pose of the body's rig.

    Attributes:
        faces: ``(F, 3)`` triangles into ``rest_vertices``.
        rest_vertices: ``(V, 3)`` in the rig's bind pose.
        uv: ``(F, 3, 2)`` per-corner texture coordinates into the person's body texture.
        bone: index of the head bone in the rig.
    """

    faces: np.ndarray
    rest_vertices: np.ndarray
    uv: np.ndarray
    bone: int


@dataclass(frozen=True)
class PosedHair:
    """A person's hair over a sequence: its ``style``, its ``mesh`` (:class:`HairMesh`: faces, UVs, the
    rest vertices and the bone ``scene.usdc`` binds them to) and its ``vertices (T, V, 3)`` float32 in the
    world."""

    style: str
    mesh: HairMesh
    vertices: np.ndarray


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unit area-weighted vertex normals ``(V, 3)`` of a triangle mesh (zero for unused vertices)."""
    v = np.asarray(vertices, dtype=np.float64)
    tri = v[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])  # length: twice the area
    out = np.zeros_like(v)
    for k in range(3):
        np.add.at(out, faces[:, k], n)
    norm = np.linalg.norm(out, axis=1, keepdims=True)
    return np.divide(out, norm, out=np.zeros_like(out), where=norm > 0)


def _boundary_vertices(faces: np.ndarray) -> np.ndarray:
    """Vertices on edges that belong to one face only (the patch's rim)."""
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    uniq, counts = np.unique(edges, axis=0, return_counts=True)
    return np.unique(uniq[counts == 1])


def _shell(rest: np.ndarray, body_faces: np.ndarray, hair_faces: np.ndarray, thickness) -> tuple[np.ndarray, np.ndarray]:
    """The hair zone's faces lifted off the scalp: ``(faces (F, 3) reindexed, vertices (V, 3))``;
    ``thickness(points (V, 3)) -> (V,)`` in metres before the taper."""
    used = np.unique(hair_faces)
    remap = np.full(len(rest), -1)
    remap[used] = np.arange(len(used))
    faces = remap[hair_faces]
    normals = vertex_normals(rest, body_faces)[used]  # the whole body's: no rim effect at the hairline
    points = rest[used]
    rim = points[np.isin(used, _boundary_vertices(hair_faces))]
    to_rim = np.min(np.linalg.norm(points[:, None] - rim[None], axis=2), axis=1) if len(rim) else np.full(len(used), TAPER)
    s = np.clip(to_rim / TAPER, 0.0, 1.0)
    taper = s * s * (3 - 2 * s)  # smoothstep: 0 at the hairline, 1 a TAPER inside
    return faces, points + normals * (thickness(points) * taper)[:, None]


def _ponytail(root: np.ndarray, down: np.ndarray, back: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A tapered, capped tube from ``root (3,)`` hanging along ``down`` tilted towards ``back`` (unit
    vectors): ``(faces, vertices)``."""
    p = PONYTAIL
    axis = down * math.cos(math.radians(25)) + back * math.sin(math.radians(25))
    axis /= np.linalg.norm(axis)
    side = np.cross(axis, back)
    side /= np.linalg.norm(side)
    up = np.cross(side, axis)
    rings, sides = p["rings"], p["sides"]
    t = np.linspace(0.0, 1.0, rings)
    radius = p["root_radius"] + (p["tip_radius"] - p["root_radius"]) * t
    ang = np.linspace(0.0, 2 * math.pi, sides, endpoint=False)
    ring = np.cos(ang)[:, None] * side + np.sin(ang)[:, None] * up  # (sides, 3)
    verts = (root + t[:, None, None] * p["length"] * axis + radius[:, None, None] * ring[None]).reshape(-1, 3)
    faces = []
    for r in range(rings - 1):
        for k in range(sides):
            a, b = r * sides + k, r * sides + (k + 1) % sides
            faces += [(a, b, b + sides), (a, b + sides, a + sides)]
    tip = len(verts)
    verts = np.vstack([verts, root + p["length"] * axis])
    last = (rings - 1) * sides
    faces += [(last + k, tip, last + (k + 1) % sides) for k in range(sides)]
    return np.asarray(faces), verts


def build_hair(style: str, rig, zone_faces: np.ndarray, body_uv: np.ndarray) -> HairMesh | None:
    """``style``'s mesh on the person whose rig is ``rig`` (``hcm.body.rig.BodyRig``); ``zone_faces``
    are the indices of the body faces painted as hair, ``body_uv (F_body, 3, 2)`` the body's UVs. None
    for ``none``."""
    if style not in HAIR_STYLES:
        raise ValueError(f"hair style: expected one of {HAIR_STYLES}, got {style!r}")
    if style == "none":
        return None
    rest = np.asarray(rig.rest_vertices, dtype=np.float64)
    bone = list(rig.bone_names).index(HEAD_BONE)
    head = rig.bind_poses[bone][:3, 3]
    hair_faces = np.asarray(rig.faces)[zone_faces]
    zone_uv = np.asarray(body_uv)[zone_faces]
    # The rest pose faces -y (docs/body.md): +y is the back of the head.
    if style == "medium":
        lo, hi = MEDIUM_THICKNESS

        def thickness(points):
            back_or_side = np.clip(np.hypot(points[:, 0] - head[0], np.maximum(points[:, 1] - head[1], 0)) / 0.09, 0, 1)
            return lo + (hi - lo) * back_or_side
    else:
        def thickness(points):
            return np.full(len(points), SHORT_THICKNESS)
    faces, verts = _shell(rest, np.asarray(rig.faces), hair_faces, thickness)
    uv = zone_uv
    if style == "ponytail":
        shell = verts
        back = np.array([0.0, 1.0, 0.0])
        # Its root: the shell's point furthest back, a little below the crown's height.
        crown = shell[:, 2].max()
        band = shell[shell[:, 2] < crown - 0.06]
        root = band[np.argmax(band[:, 1])] if len(band) else shell[np.argmax(shell[:, 1])]
        tube_faces, tube_verts = _ponytail(root - 0.01 * back, np.array([0.0, 0.0, -1.0]), back)
        faces = np.vstack([faces, tube_faces + len(verts)])
        verts = np.vstack([verts, tube_verts])
        texel = zone_uv[len(zone_uv) // 2].mean(axis=0)  # a point inside one painted hair face
        uv = np.concatenate([zone_uv, np.broadcast_to(texel, (len(tube_faces), 3, 2))])
    return HairMesh(faces.astype(np.int64), verts, np.ascontiguousarray(uv, dtype=np.float64), bone)


def pose_hair(hair: HairMesh, rig, bone_poses: np.ndarray) -> np.ndarray:
    """Hair vertices ``(T, V, 3)`` for the rig's bone world poses ``bone_poses (T, J, 4, 4)``: rigid
    with the head bone."""
    from hcm.body.rig import invert_poses

    M = np.asarray(bone_poses, dtype=np.float64)[:, hair.bone] @ invert_poses(rig.bind_poses[hair.bone])  # (T, 4, 4)
    return np.einsum("tij,vj->tvi", M[:, :3, :3], hair.rest_vertices) + M[:, None, :3, 3]


def hair_zone_faces(model) -> np.ndarray:
    """Indices of the body faces a look paints as hair (generator/looks.py's zones): where the shell grows."""
    from generator.looks import ZONES, face_zones

    return np.flatnonzero(face_zones(model) == ZONES.index("hair"))


def posed_hair(style: str, model, phenotype, bone_poses: np.ndarray | None) -> PosedHair | None:
    """``style`` on a person of ``model`` (``hcm.body``) with ``phenotype``, posed by the bone world poses of
    its forward pass ``(T, J, 4, 4)``; None for ``none`` and for a model without a rig (SMPL: its people
    keep the painted hair, docs/looks_and_textures.md)."""
    from generator.looks import body_uv

    if style == "none" or bone_poses is None:
        return None
    rig = model.rig(phenotype)
    if rig is None:
        return None
    mesh = build_hair(style, rig, hair_zone_faces(model), body_uv(model))
    return PosedHair(style, mesh, pose_hair(mesh, rig, bone_poses).astype(np.float32))


def hair_style_for(seed: int) -> str:
    """The style ``--hair`` gives a person whose look has ``seed`` (a stream of its own, so no other draw
    of the look or the spec moves)."""
    rng = np.random.default_rng([int(seed), 0x48414952])  # "HAIR"
    return HAIR_STYLES[int(rng.choice(len(HAIR_STYLES), p=np.asarray(HAIR_STYLE_WEIGHTS)))]


__all__ = ["HAIR_STYLES", "HAIR_STYLE_WEIGHTS", "HairMesh", "PosedHair", "build_hair", "hair_style_for",
           "hair_zone_faces", "pose_hair", "posed_hair", "vertex_normals"]
