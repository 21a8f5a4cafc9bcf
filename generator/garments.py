"""Garments as geometry: a skirt that hangs, shorts that stand off the skin, skinned to the body's rig.

Every look paints its garments on the skin (generator/looks.py). With ``hcm-generate --garments`` a person
whose lower garment is a skirt or shorts also gets it as a *mesh* over the painting, so the silhouette
has the volume a real garment has (a painted skirt reads as long shorts). The mesh is built once per
person in the rest (bind) pose of the body's rig and follows the rig by linear blend skinning, the same
function as the body (``hcm.body.rig.skin_vertices``), so ``scene.usdc`` binds it to the same skeleton
with its own joint indices and weights and poses it exactly.

- ``skirt``: a tube from the waist to the painted skirt's hem (75 % of the way from hip to knee). Each of
  its rings is the support function of the body's cross-section at its height (the largest extent of
  the garment's own vertices in each direction, so the ring goes round both thighs and bridges the gap
  between them), plus an ease growing from :data:`SKIRT_EASE` at the waist to that plus
  :data:`SKIRT_FLARE` at the hem; a ring is never narrower than the one above it (an A-line). Each
  vertex takes the inverse-distance blend of the skin weights of its :data:`SKIRT_NEIGHBOURS` nearest
  garment vertices of the body, so the hem follows the thighs and the cloth between them stretches.
- ``shorts``: the painted shorts' faces pushed :data:`SHORTS_THICKNESS` out along the body's vertex
  normals, each vertex with its body vertex's own skin weights: a shell that moves exactly with the skin
  and ends in a hem.
- Trousers stay painted: they follow the legs closely, which the painting already shows.

The garment's faces take their colour from the painted garment under them: each face's three corners
point at the UV centre of the nearest painted garment face, so the look's colour and pattern carry over
(coarsely: one texel per face). It is not cloth: no simulation, no collision, so a long stride can push
a thigh through the skirt's front (the masks stay exact either way: the skirt and the body are one
person). Pure numpy; nothing here knows a renderer.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

#: Lower garments ``--garments`` models (the rest stay painted).
MODELLED_KINDS = ("shorts", "skirt")
#: Rings from the waist to the hem, and points per ring, of a skirt.
SKIRT_RINGS, SKIRT_SIDES = 9, 40
#: Ease (m) over the body at the waist, and the flare added to it by the hem.
SKIRT_EASE, SKIRT_FLARE = 0.006, 0.05
#: Body vertices whose skin weights a skirt vertex blends, and the bones it keeps (largest weights).
SKIRT_NEIGHBOURS, SKIRT_INFLUENCES = 16, 4
SHORTS_THICKNESS = 0.008


@dataclass(frozen=True)
class GarmentMesh:
    """A modelled garment on one person, in the rest pose of the body's rig.

    Attributes:
        kind: one of :data:`MODELLED_KINDS`.
        faces: ``(F, 3)`` triangles into ``rest_vertices``.
        rest_vertices: ``(V, 3)`` in the rig's bind pose.
        uv: ``(F, 3, 2)`` per-corner texture coordinates into the person's body texture.
        skin_indices, skin_weights: ``(V, K)`` the rig's bones each vertex follows and their weights
            (rows sum to 1).
    """

    kind: str
    faces: np.ndarray
    rest_vertices: np.ndarray
    uv: np.ndarray
    skin_indices: np.ndarray
    skin_weights: np.ndarray


@dataclass(frozen=True)
class PosedGarment:
    """A person's modelled garment over a sequence: its ``kind``, its ``mesh`` (:class:`GarmentMesh`) and
    its ``vertices (T, V, 3)`` float32 in the world."""

    kind: str
    mesh: GarmentMesh
    vertices: np.ndarray


def garment_zone_faces(model, lower_kind: str) -> np.ndarray:
    """Indices of the body faces a look paints with its lower garment of ``lower_kind``."""
    from generator.looks import ZONES, face_zones, lower_garment_zones

    zones = [ZONES.index(z) for z in lower_garment_zones(lower_kind)]
    return np.flatnonzero(np.isin(face_zones(model), zones))


def _nearest_face_uv(points: np.ndarray, centres: np.ndarray, face_uv: np.ndarray) -> np.ndarray:
    """``(N, 3, 2)``: for each point ``(N, 3)``, the UV centre of the face whose centre ``(F, 3)`` is nearest,
    on all three corners; ``face_uv (F, 3, 2)``."""
    from scipy.spatial import cKDTree

    _, idx = cKDTree(centres).query(points)
    return np.repeat(face_uv[idx].mean(axis=1)[:, None, :], 3, axis=1)


def _skirt(rig, zone_faces: np.ndarray, body_uv: np.ndarray) -> GarmentMesh:
    from scipy.spatial import cKDTree

    rest = np.asarray(rig.rest_vertices, dtype=np.float64)
    faces_body = np.asarray(rig.faces)[zone_faces]
    used = np.unique(faces_body)
    pts = rest[used]
    # The hem: the lowest garment vertex. The waist: the top of the garment on the torso's axis.
    z_top, z_hem = float(pts[:, 2].max()), float(pts[:, 2].min())
    centre = pts[:, :2].mean(axis=0)
    ang = np.linspace(0.0, 2 * np.pi, SKIRT_SIDES, endpoint=False)
    u = np.stack([np.cos(ang), np.sin(ang)], axis=1)  # (S, 2)
    heights = np.linspace(z_top, z_hem, SKIRT_RINGS)
    half = 0.5 * (z_top - z_hem) / (SKIRT_RINGS - 1)
    rings, prev = [], None
    for k, z in enumerate(heights):
        band = pts[np.abs(pts[:, 2] - z) <= half + 1e-9]
        if len(band) == 0:  # cannot happen for a band centred on garment vertices' heights; keep the last
            band = pts[np.argsort(np.abs(pts[:, 2] - z))[:8]]
        support = ((band[:, :2] - centre) @ u.T).max(axis=0)  # (S,) the cross-section's extent per direction
        frac = k / (SKIRT_RINGS - 1)
        r = support + SKIRT_EASE + SKIRT_FLARE * frac ** 1.5
        if prev is not None:
            r = np.maximum(r, prev)
        prev = r
        rings.append(np.column_stack([centre + r[:, None] * u, np.full(SKIRT_SIDES, z)]))
    verts = np.concatenate(rings)
    S = SKIRT_SIDES
    faces = []
    for k in range(SKIRT_RINGS - 1):
        for s in range(S):
            a, b = k * S + s, k * S + (s + 1) % S
            faces += [(a, b + S, b), (a, a + S, b + S)]  # outward normals (counter-clockwise seen from outside)
    faces = np.asarray(faces, dtype=np.int64)
    # Skin weights: inverse-distance blend of the nearest garment vertices' weights, largest kept.
    d, nn = cKDTree(pts).query(verts, k=SKIRT_NEIGHBOURS)
    w_nb = 1.0 / np.maximum(d, 1e-4) ** 2
    w_nb /= w_nb.sum(axis=1, keepdims=True)
    J = len(rig.bone_names)
    dense = np.zeros((len(verts), J))
    body_idx, body_w = np.asarray(rig.skin_indices)[used], np.asarray(rig.skin_weights)[used]
    rows = np.repeat(np.arange(len(verts)), body_idx.shape[1])
    for j in range(SKIRT_NEIGHBOURS):
        np.add.at(dense, (rows, body_idx[nn[:, j]].reshape(-1)), (w_nb[:, j, None] * body_w[nn[:, j]]).reshape(-1))
    idx = np.argsort(-dense, axis=1)[:, :SKIRT_INFLUENCES]
    w = np.take_along_axis(dense, idx, axis=1)
    w /= w.sum(axis=1, keepdims=True)
    centres = rest[faces_body].mean(axis=1)
    uv = _nearest_face_uv(verts[faces].mean(axis=1), centres, np.asarray(body_uv)[zone_faces])
    return GarmentMesh("skirt", faces, verts, uv, idx.astype(np.int64), w)


def _shorts(rig, zone_faces: np.ndarray, body_uv: np.ndarray) -> GarmentMesh:
    from generator.hair import vertex_normals

    rest = np.asarray(rig.rest_vertices, dtype=np.float64)
    body_faces = np.asarray(rig.faces)
    zf = body_faces[zone_faces]
    used = np.unique(zf)
    remap = np.full(len(rest), -1)
    remap[used] = np.arange(len(used))
    normals = vertex_normals(rest, body_faces)[used]  # the whole body's: no rim effect at the hem
    verts = rest[used] + SHORTS_THICKNESS * normals
    return GarmentMesh("shorts", remap[zf].astype(np.int64), verts,
                       np.ascontiguousarray(np.asarray(body_uv)[zone_faces], dtype=np.float64),
                       np.asarray(rig.skin_indices)[used].astype(np.int64),
                       np.asarray(rig.skin_weights, dtype=np.float64)[used])


def build_garment(kind: str, rig, zone_faces: np.ndarray, body_uv: np.ndarray) -> GarmentMesh:
    """The ``kind`` garment (:data:`MODELLED_KINDS`) on the person whose rig is ``rig``
    (``hcm.body.rig.BodyRig``); ``zone_faces`` the body faces painted with it, ``body_uv (F_body, 3, 2)``."""
    if kind not in MODELLED_KINDS:
        raise ValueError(f"garment kind: expected one of {MODELLED_KINDS}, got {kind!r}")
    return (_skirt if kind == "skirt" else _shorts)(rig, np.asarray(zone_faces), body_uv)


def pose_garment(garment: GarmentMesh, rig, bone_poses: np.ndarray) -> np.ndarray:
    """Garment vertices ``(T, V, 3)`` for the rig's bone world poses ``(T, J, 4, 4)``: the body's own linear
    blend skinning with the garment's weights."""
    from hcm.body.rig import skin_vertices

    as_rig = replace(rig, rest_vertices=garment.rest_vertices, skin_indices=garment.skin_indices,
                     skin_weights=garment.skin_weights, faces=garment.faces)
    return skin_vertices(as_rig, bone_poses)


def posed_garment(look, model, phenotype, bone_poses: np.ndarray | None) -> PosedGarment | None:
    """The modelled lower garment of a person wearing ``look`` (``look.garment``; generator/looks.py) on
    ``model`` with ``phenotype``, posed by its forward pass's bone world poses ``(T, J, 4, 4)``; None where
    the look has none, and for a model without a rig (SMPL: painted only)."""
    from generator.looks import body_uv

    if not look.garment or look.lower_kind not in MODELLED_KINDS or bone_poses is None:
        return None
    rig = model.rig(phenotype)
    if rig is None:
        return None
    mesh = build_garment(look.lower_kind, rig, garment_zone_faces(model, look.lower_kind), body_uv(model))
    return PosedGarment(mesh.kind, mesh, pose_garment(mesh, rig, bone_poses).astype(np.float32))


__all__ = ["MODELLED_KINDS", "GarmentMesh", "PosedGarment", "build_garment", "garment_zone_faces", "pose_garment",
           "posed_garment"]
