"""Garment meshes (generator/garments.py): a skirt round the hips and thighs, shorts as a shell off the skin,
both skinned to the body's rig; they follow a walking clip; ``--garments`` marks the looks that wear one
without moving any draw, and leaves a dataset without it as it was."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial import cKDTree

from generator.garments import (MODELLED_KINDS, SHORTS_THICKNESS, SKIRT_EASE, SKIRT_RINGS, SKIRT_SIDES, build_garment,
                                garment_zone_faces, pose_garment, posed_garment)
from generator.hair import vertex_normals
from generator.looks import Look, body_uv, sample_look
from generator.spec import GeneratorConfig, make_spec
from hcm.body import MID_PHENOTYPE, get_body_model
from hcm.errors import FormatError
from hcm.motion.procedural import sample


@pytest.fixture(scope="module")
def anny():
    model = get_body_model("anny")
    return model, model.rig(MID_PHENOTYPE)


def _outside(points: np.ndarray, mesh_vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Signed distance ``(N,)`` of ``points`` along the outward normal of the nearest mesh vertex: > 0 outside."""
    normals = vertex_normals(mesh_vertices, faces)
    _, i = cKDTree(mesh_vertices).query(points)
    return np.einsum("ij,ij->i", points - mesh_vertices[i], normals[i])


@pytest.mark.parametrize("kind", MODELLED_KINDS)
def test_each_garment_is_a_skinned_mesh_over_its_painting(anny, kind):
    model, rig = anny
    zone = garment_zone_faces(model, kind)
    g = build_garment(kind, rig, zone, body_uv(model))
    V = len(g.rest_vertices)
    assert g.kind == kind and g.faces.min() >= 0 and g.faces.max() < V
    assert g.uv.shape == (len(g.faces), 3, 2) and np.all((g.uv >= 0) & (g.uv <= 1))
    assert g.skin_indices.shape == g.skin_weights.shape and g.skin_indices.shape[0] == V
    assert g.skin_indices.min() >= 0 and g.skin_indices.max() < len(rig.bone_names)
    np.testing.assert_allclose(g.skin_weights.sum(axis=1), 1.0, atol=1e-12)
    # In the bind pose the rig's own skinning gives the rest mesh back.
    np.testing.assert_allclose(pose_garment(g, rig, rig.bind_poses[None])[0], g.rest_vertices, atol=1e-12)
    body = rig.rest_vertices[np.unique(rig.faces[zone])]
    if kind == "shorts":  # one vertex per painted vertex, the thickness out along the body's normal
        np.testing.assert_allclose(np.linalg.norm(g.rest_vertices - body, axis=1), SHORTS_THICKNESS, atol=1e-12)
        # Outside the body everywhere; by less than half the thickness only where the two thighs meet
        # (2.0% of the vertices, down to 0.5 mm: measured).
        side = _outside(g.rest_vertices, rig.rest_vertices, rig.faces)
        print(f"\nshorts at rest: {100 * np.mean(side <= 0.5 * SHORTS_THICKNESS):.1f}% of the vertices under half the "
              f"thickness out, the least {1000 * side.min():.1f} mm")
        assert np.all(side > 0) and np.mean(side > 0.5 * SHORTS_THICKNESS) > 0.97
    else:  # every painted vertex inside the skirt, the skirt at least its ease off the body, and the
        # cloth bridging the legs at most 13.0 cm from them (measured; bound 15 cm)
        assert np.all(_outside(body, g.rest_vertices, g.faces) < 0)
        gap, _ = cKDTree(body).query(g.rest_vertices)
        print(f"\nskirt at rest: {1000 * gap.min():.1f} mm to {100 * gap.max():.1f} cm off the painted body")
        assert gap.min() >= SKIRT_EASE - 1e-9 and gap.max() < 0.15
        # An A-line: no ring narrower than the one above it.
        rings = g.rest_vertices.reshape(SKIRT_RINGS, SKIRT_SIDES, 3)
        centre = rings[0, :, :2].mean(axis=0)
        radius = np.linalg.norm(rings[..., :2] - centre, axis=2)
        assert np.all(np.diff(radius, axis=0) >= -1e-9) and np.all(np.diff(rings[:, 0, 2]) < 0)
    with pytest.raises(ValueError, match="garment kind"):
        build_garment("trousers", rig, zone, body_uv(model))


def test_garments_follow_a_walking_clip(anny):
    """Shorts stay their thickness off the skin (within 4 mm: skinning a normal offset is not exact); the
    skirt stays round the legs: every vertex within 12 cm of the body, and the body's painted skirt out of
    it on 4.3% of its vertices on average over the clip (11.0% at the worst frame, a long stride: measured;
    bounds 6% and 15%) where a thigh swings through the cloth between the legs, the same colour painted."""
    model, rig = anny
    motion = sample("walk_straight", np.random.default_rng(3), n_frames=60)
    out = model.forward(MID_PHENOTYPE, motion.global_orient, motion.body_pose, motion.transl)
    assert np.ptp(out.joints[:, 0, 1]) > 1.0  # it does walk
    uv = body_uv(model)
    for kind in MODELLED_KINDS:
        zone_vertices = np.unique(rig.faces[garment_zone_faces(model, kind)])
        g = build_garment(kind, rig, garment_zone_faces(model, kind), uv)
        posed = pose_garment(g, rig, out.bone_poses)
        if kind == "shorts":
            lift = np.linalg.norm(posed - out.vertices[:, zone_vertices], axis=2)
            assert np.abs(lift - SHORTS_THICKNESS).max() < 0.004
            continue
        share = []
        for t in range(len(posed)):
            gap, _ = cKDTree(out.vertices[t]).query(posed[t])
            assert gap.max() < 0.12, (t, gap.max())
            share.append(np.mean(_outside(out.vertices[t, zone_vertices], posed[t], g.faces) > 0))
        print(f"\nskirt on walk_straight: body out of it on {100 * np.mean(share):.1f}% of its vertices on average, "
              f"{100 * np.max(share):.1f}% at worst")
        assert np.mean(share) < 0.06 and np.max(share) < 0.15


def test_posed_garment_needs_the_flag_a_modelled_kind_and_a_rig(anny):
    model, _ = anny
    motion = sample("walk_straight", np.random.default_rng(3), n_frames=4)
    poses = model.forward(MID_PHENOTYPE, motion.global_orient, motion.body_pose, motion.transl).bone_poses
    look = replace(sample_look(np.random.default_rng(0)), lower_kind="skirt")
    assert posed_garment(look, model, MID_PHENOTYPE, poses) is None  # painted only without the flag
    worn = posed_garment(replace(look, garment=True), model, MID_PHENOTYPE, poses)
    assert worn.kind == "skirt" and worn.vertices.shape == (4, len(worn.mesh.rest_vertices), 3)
    assert worn.vertices.dtype == np.float32
    assert posed_garment(replace(look, lower_kind="trousers", garment=True), model, MID_PHENOTYPE, poses) is None
    assert posed_garment(replace(look, garment=True), model, MID_PHENOTYPE, None) is None  # no rig (SMPL)


def test_garments_mark_the_looks_that_wear_one_and_move_no_draw():
    plain = make_spec(GeneratorConfig(seed=0, n_frames=8, width=160, height=90), 0)
    worn = make_spec(GeneratorConfig(seed=0, n_frames=8, width=160, height=90, garments=True), 0)
    kinds = {p.look.lower_kind for p in worn.people if p.look.garment}
    assert kinds == set(MODELLED_KINDS)  # seed 0, sequence 0: a skirt and shorts among its 8 people
    for a, b in zip(plain.people, worn.people):
        assert b.look.garment == (a.look.lower_kind in MODELLED_KINDS) and not a.look.garment
        assert replace(b.look, garment=False) == a.look
        assert (a.motion_id, a.yaw, a.pivot, a.phenotype) == (b.motion_id, b.yaw, b.pivot, b.phenotype)
    assert plain.camera == worn.camera and plain.scene == worn.scene


def test_garments_are_recorded_only_where_they_are_on():
    assert "garments" not in GeneratorConfig().to_dict()
    assert GeneratorConfig(garments=True).to_dict()["garments"] is True
    assert GeneratorConfig().content()["garments"] is False
    look = sample_look(np.random.default_rng(0))
    assert "garment" not in look.to_dict()
    worn = replace(look, lower_kind="skirt", garment=True)
    assert worn.to_dict()["garment"] is True
    assert Look.from_dict(worn.to_dict()) == worn and Look.from_dict(look.to_dict()) == look
    with pytest.raises(FormatError, match="garment"):
        Look.from_dict(look.to_dict() | {"garment": "yes"})
