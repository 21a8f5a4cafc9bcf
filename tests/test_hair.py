"""Hair meshes (generator/hair.py): each style grows off the painted hair zone and stays on the scalp;
the hair follows the head over a turning clip; ``--hair`` draws styles from the looks' own seeds without
moving any other draw, and leaves a dataset without it as it was."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from generator.hair import (HAIR_STYLES, SHORT_THICKNESS, build_hair, hair_style_for, hair_zone_faces, posed_hair,
                            vertex_normals)
from generator.looks import Look, body_uv, sample_look
from generator.spec import GeneratorConfig, make_spec
from hcm.body import MID_PHENOTYPE, get_body_model
from hcm.conventions import HCM24_JOINT_NAMES
from hcm.errors import FormatError
from hcm.motion.procedural import sample


@pytest.fixture(scope="module")
def anny():
    model = get_body_model("anny")
    return model, model.rig(MID_PHENOTYPE)


def test_vertex_normals_of_a_tetrahedron_point_outwards():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    f = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])  # counter-clockwise seen from outside
    n = vertex_normals(v, f)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0)
    assert np.all(np.einsum("ij,ij->i", n, v - v.mean(axis=0)) > 0)


@pytest.mark.parametrize("style", [s for s in HAIR_STYLES if s != "none"])
def test_each_style_grows_off_the_scalp(anny, style):
    model, rig = anny
    zone = hair_zone_faces(model)
    hair = build_hair(style, rig, zone, body_uv(model))
    assert hair.faces.min() >= 0 and hair.faces.max() < len(hair.rest_vertices)
    assert hair.uv.shape == (len(hair.faces), 3, 2)
    scalp = rig.rest_vertices[np.unique(rig.faces[zone])]
    shell = hair.rest_vertices[: len(scalp)]  # the shell first, one vertex per scalp vertex
    lift = np.linalg.norm(shell - scalp, axis=1)
    assert lift.max() <= (0.046 if style == "medium" else SHORT_THICKNESS + 1e-9)
    assert np.median(lift) > 0.5 * SHORT_THICKNESS  # off the skin, not on it
    # Outside the head: on the outer side of the scalp point nearest to each shell vertex (all of the
    # short shells; 12 of the medium's 772, lifted 4 cm over the concave temples, up to 7 mm inside a
    # neighbour's tangent plane, measured).
    normals = vertex_normals(rig.rest_vertices, rig.faces)[np.unique(rig.faces[zone])]
    near = np.argmin(np.linalg.norm(shell[:, None] - scalp[None], axis=2), axis=1)
    side = np.einsum("ij,ij->i", shell - scalp[near], normals[near])
    assert side.min() >= (-0.01 if style == "medium" else -1e-9) and np.mean(side >= 0) >= 0.98
    if style == "ponytail":  # a tube hanging behind the head, below the crown
        tube = hair.rest_vertices[len(scalp):]
        assert tube[:, 1].max() > scalp[:, 1].max() and tube[:, 2].min() < scalp[:, 2].min()
    assert build_hair("none", rig, zone, body_uv(model)) is None
    with pytest.raises(ValueError, match="hair style"):
        build_hair("mohawk", rig, zone, body_uv(model))


def test_hair_follows_the_head_over_a_turning_clip(anny):
    model, _ = anny
    motion = sample("turn_in_place", np.random.default_rng(3), n_frames=90)
    out = model.forward(MID_PHENOTYPE, motion.global_orient, motion.body_pose, motion.transl)
    hair = posed_hair("ponytail", model, MID_PHENOTYPE, out.bone_poses)
    head = out.joints[:, HCM24_JOINT_NAMES.index("head")]  # (T, 3)
    yaw = np.unwrap(np.arctan2(*(out.joints[:, HCM24_JOINT_NAMES.index("left_hip")]
                                 - out.joints[:, HCM24_JOINT_NAMES.index("right_hip")])[:, [1, 0]].T))
    assert np.ptp(yaw) > np.radians(45)  # the clip does turn
    distance = np.linalg.norm(hair.vertices - head[:, None], axis=2)  # (T, V)
    assert np.abs(distance - distance[0]).max() < 1e-4  # rigid with the head: within float32 of frame 0
    # ... and on the scalp in every frame: each shell vertex within its lift (+ 5 mm) of the posed body.
    zone = hair_zone_faces(model)
    scalp = np.unique(model.faces[zone])
    for t in (0, 45, 89):
        gap = np.linalg.norm(hair.vertices[t, : len(scalp)] - out.vertices[t, scalp], axis=1)
        assert gap.max() < SHORT_THICKNESS + 0.005


def test_hair_styles_come_from_the_look_seed_and_move_no_other_draw():
    styles = [hair_style_for(s) for s in range(400)]
    assert set(styles) == set(HAIR_STYLES) and styles == [hair_style_for(s) for s in range(400)]
    plain = make_spec(GeneratorConfig(seed=3, n_frames=8, width=160, height=90, people=(3, 3)), 0)
    hair = make_spec(GeneratorConfig(seed=3, n_frames=8, width=160, height=90, people=(3, 3), hair=True), 0)
    for a, b in zip(plain.people, hair.people):
        assert b.look.hair_style == hair_style_for(a.look.seed) and a.look.hair_style == "none"
        assert replace(b.look, hair_style="none") == a.look
        assert (a.motion_id, a.yaw, a.pivot, a.phenotype) == (b.motion_id, b.yaw, b.pivot, b.phenotype)
    assert plain.camera == hair.camera and plain.scene == hair.scene


def test_hair_is_recorded_only_where_it_is_on():
    assert "hair" not in GeneratorConfig().to_dict() and GeneratorConfig(hair=True).to_dict()["hair"] is True
    assert GeneratorConfig().content()["hair"] is False
    look = sample_look(np.random.default_rng(0))
    assert "hair_style" not in look.to_dict()
    curly = replace(look, hair_style="medium")
    assert Look.from_dict(curly.to_dict()) == curly and Look.from_dict(look.to_dict()) == look
    with pytest.raises(FormatError, match="hair_style"):
        Look.from_dict(look.to_dict() | {"hair_style": "mohawk"})
