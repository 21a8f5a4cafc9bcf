"""Scene meshes: vertices on the primitives, outward winding, terrain on the height field, UV scale."""

from __future__ import annotations

import math

import numpy as np
import pytest

from generator.meshes import MeshData, obstacle_mesh, scene_meshes, terrain_mesh, tessellation_error
from generator.scenes import SCENE_FAMILIES, Material, Obstacle, sample_scene
from hcm.errors import HCMInputError

MAT = Material("brick", (0.5, 0.2, 0.1), (0.3, 0.1, 0.05), 0.8, 0.5, 3)
OBSTACLES = [
    Obstacle("building", "box", (3.0, -2.0, 4.0), (6.0, 2.5, 8.0), 0.7, MAT),
    Obstacle("pillar", "cylinder", (-1.0, 2.0, 2.0), (0.8, 0.8, 4.0), 0.0, MAT),
    Obstacle("tree_crown", "sphere", (0.5, 0.5, 5.0), (3.0, 3.0, 3.0), 0.0, MAT),
]


@pytest.fixture(scope="module")
def scenes():
    return [sample_scene(f, np.random.default_rng(0)) for f in SCENE_FAMILIES]


def _check_mesh(m: MeshData):
    assert m.vertices.dtype == np.float64 and m.vertices.shape[1] == 3
    assert m.faces.dtype == np.int64 and m.faces.shape[1] == 3
    assert m.uv.shape == (len(m.faces), 3, 2) and np.isfinite(m.uv).all()
    assert m.faces.min() >= 0 and m.faces.max() < len(m.vertices)
    a, b, c = (m.vertices[m.faces[:, k]] for k in range(3))
    assert (np.linalg.norm(np.cross(b - a, c - a), axis=1) > 1e-12).all()  # no degenerate triangles


@pytest.mark.parametrize("ob", OBSTACLES, ids=lambda o: o.shape)
def test_primitive_surface_and_winding(ob):
    m = obstacle_mesh(ob)
    _check_mesh(m)
    assert np.abs(ob.distance(m.vertices)).max() < 1e-9
    out = ((m.face_centroids() - np.asarray(ob.center)) * m.face_normals()).sum(1)
    assert (out > 0).all()
    # points inside the faces dip into the primitive by at most the bound, and the bound is tight-ish
    w = np.random.default_rng(0).dirichlet([1, 1, 1], size=(len(m.faces), 20))
    p = np.einsum("fsk,fkd->fsd", w, m.vertices[m.faces]).reshape(-1, 3)
    d = ob.distance(p)
    bound = tessellation_error(ob)
    assert d.min() >= -bound - 1e-9 and d.max() < 1e-9
    if ob.shape != "box":
        assert d.min() < -0.3 * bound
    # closed surface: every edge is shared by exactly two faces, in opposite directions (positions
    # rounded, since the UV seam duplicates vertices)
    key = {tuple(v): i for i, v in enumerate(np.round(m.vertices, 9).tolist())}
    vid = np.array([key[tuple(v)] for v in np.round(m.vertices, 9).tolist()])
    f = vid[m.faces]
    edges = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    directed = {tuple(e) for e in edges.tolist()}
    assert len(directed) == len(edges)  # no edge used twice in the same direction
    assert all((b, a) in directed for a, b in directed)


def test_finer_tessellation_is_closer():
    ob = OBSTACLES[1]
    assert tessellation_error(ob, segments=48) < tessellation_error(ob, segments=24) / 3.5
    assert len(obstacle_mesh(ob, segments=48).faces) > len(obstacle_mesh(ob).faces)


def test_box_uv_is_metres_over_scale():
    ob = OBSTACLES[0]
    m = obstacle_mesh(ob)
    for fi in range(len(m.faces)):
        p = m.vertices[m.faces[fi]]
        uv = m.uv[fi]
        for i, j in ((0, 1), (1, 2), (0, 2)):
            assert math.isclose(np.linalg.norm(uv[i] - uv[j]) * MAT.scale, np.linalg.norm(p[i] - p[j]), rel_tol=1e-9)


def test_curved_uv_follows_the_surface():
    cyl, sph = OBSTACLES[1], OBSTACLES[2]
    m = obstacle_mesh(cyl)
    side = np.abs(m.face_normals()[:, 2]) < 1e-9
    u = m.uv[side][..., 0]
    assert math.isclose(u.max() * MAT.scale, math.pi * cyl.size[0], rel_tol=1e-9)  # circumference
    v = m.uv[side][..., 1]
    assert math.isclose(v.max() * MAT.scale, cyl.size[2], rel_tol=1e-9)
    ms = obstacle_mesh(sph)
    assert math.isclose(ms.uv[..., 1].max() * MAT.scale, math.pi * 0.5 * sph.size[0], rel_tol=1e-9)  # pole to pole


def test_terrain_on_height_field(scenes):
    for sc in scenes:
        m = terrain_mesh(sc, cell=1.0)
        _check_mesh(m)
        assert np.allclose(m.vertices[:, 2], sc.terrain_height(m.vertices[:, :2]), atol=1e-12)
        x0, y0, x1, y1 = sc.extent
        assert np.allclose(m.vertices[:, :2].min(0), (x0, y0)) and np.allclose(m.vertices[:, :2].max(0), (x1, y1))
        assert (m.face_normals()[:, 2] > 0.9).all()  # up, slopes <= 8 degrees
        xy = m.vertices[m.faces][..., :2]
        assert np.allclose(m.uv * sc.ground_material.scale, xy)
        area = 0.5 * np.abs(np.cross(xy[:, 1] - xy[:, 0], xy[:, 2] - xy[:, 0])).sum()
        assert math.isclose(area, (x1 - x0) * (y1 - y0), rel_tol=1e-9)  # covers the extent once


def test_scene_meshes(scenes):
    for sc in scenes:
        ms = scene_meshes(sc)
        assert len(ms) == 1 + len(sc.obstacles) and ms[0].name == "terrain"
        assert len({m.name for m in ms}) == len(ms)
        for m, ob in zip(ms[1:], sc.obstacles):
            assert m.material is ob.material
            assert np.abs(ob.distance(m.vertices)).max() < 1e-9
        if sc.indoor:
            assert any(m.name.endswith("ceiling") for m in ms)


def test_bad_input(scenes):
    with pytest.raises(HCMInputError, match="cell"):
        terrain_mesh(scenes[0], cell=0.0)
    with pytest.raises(HCMInputError, match="segments"):
        obstacle_mesh(OBSTACLES[1], segments=2)
