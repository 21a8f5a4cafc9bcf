"""Procedural scene families: sampling, exact JSON round trip, slope bound, navigable area, distances."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from generator.scenes import (MAX_TERRAIN_SLOPE_DEG, SCENE_FAMILIES, BODY_HEIGHTS, Material, NavGrid, Obstacle,
                              Scene, Terrain, Wave, sample_scene)
from hcm.errors import HCMInputError

SEEDS = (0, 1, 2)
MAT = Material("concrete", (0.5, 0.5, 0.5), (0.3, 0.3, 0.3), 1.0, 0.5, 7)


@pytest.fixture(scope="module")
def scenes() -> dict[tuple[str, int], Scene]:
    return {(f, s): sample_scene(f, np.random.default_rng(s)) for f in SCENE_FAMILIES for s in SEEDS}


def test_at_least_six_families():
    assert {"plaza", "street", "park", "courtyard", "parking_lot", "indoor_hall"} <= set(SCENE_FAMILIES)


@pytest.mark.parametrize("family", SCENE_FAMILIES)
def test_round_trip_exact(scenes, family):
    for s in SEEDS:
        sc = scenes[(family, s)]
        d = sc.to_dict()
        text = json.dumps(d, allow_nan=False)
        back = Scene.from_dict(json.loads(text))
        assert back.to_dict() == d
        assert json.dumps(back.to_dict(), allow_nan=False) == text
        rng = np.random.default_rng(5)
        lo, hi = np.array(sc.extent[:2]), np.array(sc.extent[2:])
        xy = rng.uniform(lo, hi, (500, 2))
        pts = np.column_stack([xy, rng.uniform(-1, 6, 500)])
        np.testing.assert_array_equal(back.terrain_height(xy), sc.terrain_height(xy))
        np.testing.assert_array_equal(back.obstacle_distance(pts), sc.obstacle_distance(pts))
        np.testing.assert_array_equal(back.is_navigable(xy), sc.is_navigable(xy))


def _floats_are_python(x) -> bool:
    if isinstance(x, dict):
        return all(_floats_are_python(v) for v in x.values())
    if isinstance(x, list):
        return all(_floats_are_python(v) for v in x)
    return type(x) in (float, int, str, bool)


def test_dict_holds_plain_python_types(scenes):
    for sc in scenes.values():
        assert _floats_are_python(sc.to_dict())


@pytest.mark.parametrize("family", SCENE_FAMILIES)
def test_family_contents(scenes, family):
    for s in SEEDS:
        sc = scenes[(family, s)]
        assert sc.family == family and sc.id.startswith(family + "/")
        assert len(sc.obstacles) >= 3
        share = sc.navigable.share()
        assert share >= 0.25, f"{sc.id}: navigable share {share:.2f}"
        assert sc.ground_material.family and all(0 <= c <= 1 for c in sc.ground_material.base_color)
        assert abs(np.linalg.norm(sc.lighting.sun_direction) - 1.0) < 1e-9 and sc.lighting.sun_direction[2] > 0
        assert sc.indoor == (family == "indoor_hall")
        if sc.indoor:
            assert sc.lighting.point_lights and any(o.kind == "ceiling" for o in sc.obstacles)


def test_families_differ_and_are_deterministic():
    a = sample_scene("park", np.random.default_rng(11)).to_dict()
    b = sample_scene("park", np.random.default_rng(11)).to_dict()
    c = sample_scene("park", np.random.default_rng(12)).to_dict()
    assert a == b and a != c


def test_max_slope_bounded(scenes):
    """Numerical slope on a 0.25 m grid (central differences) of every sampled scene, against 8 deg."""
    worst = 0.0
    for sc in scenes.values():
        xmin, ymin, xmax, ymax = sc.extent
        X, Y = np.meshgrid(np.arange(xmin, xmax, 0.25), np.arange(ymin, ymax, 0.25))
        xy = np.column_stack([X.ravel(), Y.ravel()])
        h = 1e-3
        gx = (sc.terrain_height(xy + [h, 0]) - sc.terrain_height(xy - [h, 0])) / (2 * h)
        gy = (sc.terrain_height(xy + [0, h]) - sc.terrain_height(xy - [0, h])) / (2 * h)
        slope = float(np.degrees(np.arctan(np.hypot(gx, gy))).max())
        assert slope <= sc.terrain.slope_bound_deg() + 1e-6
        np.testing.assert_allclose(sc.terrain.gradient(xy), np.column_stack([gx, gy]), atol=1e-6)
        worst = max(worst, slope)
    print(f"max terrain slope over {len(scenes)} scenes: {worst:.2f} deg")
    assert worst <= MAX_TERRAIN_SLOPE_DEG
    assert worst > 1.0  # some family is not flat


def test_navigable_cells_obey_the_rules(scenes):
    for sc in scenes.values():
        g = sc.navigable
        xy = g.centers()[g.cells]
        assert sc.is_navigable(xy).all()
        assert (sc.terrain.slope_deg(xy) <= 6.0 + 1e-9).all()
        z = sc.terrain_height(xy)
        for hgt in BODY_HEIGHTS:
            d = sc.obstacle_distance(np.column_stack([xy, z + hgt]))
            assert d.min() >= 0.4 - 1e-9, sc.id
        # Cells inside obstacles are never navigable.
        blocked = g.centers()[~g.cells]
        zb = sc.terrain_height(blocked)
        inside = sc.obstacle_distance(np.column_stack([blocked, zb + 1.0])) < 0
        assert not sc.is_navigable(blocked[inside]).any()


def test_outside_the_grid_is_not_navigable(scenes):
    sc = scenes[("plaza", 0)]
    xmin, ymin, xmax, ymax = sc.extent
    far = np.array([[xmin - 1, 0], [xmax + 1, 0], [0, ymin - 5], [0, ymax + 0.01], [np.nan, 0]])
    assert not sc.is_navigable(far).any()


def test_box_distance_hand_cases():
    box = Obstacle("wall", "box", (0.0, 0.0, 1.0), (2.0, 4.0, 2.0), 0.0, MAT)
    pts = np.array([[0, 0, 1], [1.5, 0, 1], [0, 3, 1], [3, 0, 1], [2, 3, 3], [0.5, 0, 1]], dtype=float)
    np.testing.assert_allclose(box.distance(pts), [-1.0, 0.5, 1.0, 2.0, math.sqrt(3.0), -0.5])
    turned = Obstacle("wall", "box", (0.0, 0.0, 1.0), (2.0, 4.0, 2.0), math.pi / 2, MAT)
    # Turned 90 degrees: 4 m along world x, 2 m along world y.
    np.testing.assert_allclose(turned.distance(np.array([[1.5, 0, 1], [0, 1.5, 1], [3, 0, 1]])), [-0.5, 0.5, 1.0],
                               atol=1e-12)


def test_cylinder_and_sphere_distance_hand_cases():
    cyl = Obstacle("pillar", "cylinder", (1.0, 1.0, 1.0), (1.0, 1.0, 2.0), 0.0, MAT)
    pts = np.array([[1, 1, 1], [3, 1, 1], [1, 1, 3], [2.5, 1, 3], [1.25, 1, 1.9]], dtype=float)
    np.testing.assert_allclose(cyl.distance(pts), [-0.5, 1.5, 1.0, math.sqrt(2.0), -0.1])
    sph = Obstacle("tree_crown", "sphere", (0.0, 0.0, 4.0), (2.0, 2.0, 2.0), 0.0, MAT)
    np.testing.assert_allclose(sph.distance(np.array([[0, 0, 4], [0, 0, 0], [3, 4, 4]], float)), [-1, 3, 4])


def test_scene_distance_signs(scenes):
    for sc in scenes.values():
        assert (sc.obstacle_distance(np.array([[0.0, 0.0, 1e4]])) > 0).all()
        for ob in sc.obstacles:
            assert sc.obstacle_distance(np.array([ob.center]))[0] < 0, (sc.id, ob.kind)
    empty = Scene("x/0", "x", (0, 0, 1, 1), Terrain(), MAT, [], scenes[("plaza", 0)].lighting,
                  NavGrid((0.0, 0.0), 0.5, np.ones((2, 2), bool)))
    assert np.isinf(empty.obstacle_distance(np.zeros((3, 3)))).all()


def test_obstacles_stand_on_the_terrain(scenes):
    for sc in scenes.values():
        for ob in sc.obstacles:
            if ob.kind in ("tree_crown", "ceiling"):
                continue
            bottom = ob.center[2] - ob.size[2] / 2
            ground = sc.terrain_height(np.array([ob.center[:2]]))[0]
            assert bottom <= ground + 1e-9 and ground - bottom < 1.0, (sc.id, ob.kind)


def test_navgrid_round_trip_odd_shape():
    cells = np.random.default_rng(0).random((7, 13)) < 0.5
    g = NavGrid((-1.5, 2.25), 0.3, cells)
    back = NavGrid.from_dict(json.loads(json.dumps(g.to_dict())))
    np.testing.assert_array_equal(back.cells, cells)
    assert back.origin == g.origin and back.cell == g.cell
    # Cell (i, j) covers [x0 + j c, x0 + (j + 1) c) x [y0 + i c, ...).
    assert g.contains(np.array([[-1.5 + 0.3 * 4 + 0.01, 2.25 + 0.3 * 2 + 0.29]]))[0] == cells[2, 4]


def test_margin_field_sign(scenes):
    sc = scenes[("courtyard", 0)]
    g = sc.navigable
    m_in = sc.navigable_margin(g.centers()[g.cells])
    m_out = sc.navigable_margin(g.centers()[~g.cells])
    assert (m_in > 0).all() and (m_out < 0).all()
    far = sc.navigable_margin(np.array([[sc.extent[2] + 10.0, 0.0]]))
    assert far[0] < -9.0


def test_terrain_bound_is_an_upper_bound():
    t = Terrain(0.0, (0.05, 0.0), [Wave(0.3, 0.2, 0.1, 1.0), Wave(0.1, -0.3, 0.4, 0.0)])
    xy = np.random.default_rng(0).uniform(-100, 100, (20000, 2))
    assert t.slope_deg(xy).max() <= t.slope_bound_deg() + 1e-12


def test_bad_input():
    with pytest.raises(HCMInputError, match="scene family"):
        sample_scene("moon", np.random.default_rng(0))
    with pytest.raises(HCMInputError, match="rng"):
        sample_scene("park", 0)
    sc = sample_scene("courtyard", np.random.default_rng(0))
    with pytest.raises(HCMInputError, match=r"xy: expected an array of shape \(N, 2\)"):
        sc.terrain_height(np.zeros((3, 3)))
    with pytest.raises(HCMInputError, match=r"points: expected an array of shape \(N, 3\)"):
        sc.obstacle_distance(np.zeros((3, 2)))
    with pytest.raises(HCMInputError, match="obstacle shape"):
        Obstacle("x", "cone", (0, 0, 0), (1, 1, 1), 0.0, MAT)
    with pytest.raises(HCMInputError, match="scene dict"):
        Scene.from_dict({"id": "x"})


@pytest.mark.slow
def test_cameras_stay_over_the_ground_of_every_family(scenes):
    """Every camera heuristic, on one scene of each family with two placed people, over several seeds:
    each camera it finds keeps its centre at least MIN_EXTENT_MARGIN inside the scene's extent (a
    heuristic may find none in a small scene: CameraPlacementError, never a camera outside)."""
    from generator.cameras import HEURISTICS, MIN_EXTENT_MARGIN, CameraPlacementError, SceneQuery, Subject, sample_camera
    from generator.placement import ProceduralMotions, place_people
    from hcm.body import get_body_model

    body = get_body_model("anny")
    clip = dict(n_frames=60, fps=30.0, width=320, height=180)
    found = tried = 0
    for family in SCENE_FAMILIES:
        sc = scenes[(family, 0)]
        assert isinstance(sc, SceneQuery) and sc.extent == tuple(sc.extent)
        pl = place_people(sc, ProceduralMotions(n_frames=60), np.random.default_rng(1), n_people=2)
        subject = Subject(tuple(body.joints(np.asarray(p.phenotype), p.global_orient, p.body_pose, p.transl)
                                for p in pl.people))
        xmin, ymin, xmax, ymax = sc.extent
        for kind in HEURISTICS:
            for seed in range(2):
                tried += 1
                try:
                    cam = sample_camera(kind, np.random.default_rng(seed), subject, sc, **clip)
                except CameraPlacementError:
                    continue
                found += 1
                C = cam.trajectory(subject, **clip).centers
                inside = np.minimum.reduce([C[:, 0] - xmin, xmax - C[:, 0], C[:, 1] - ymin, ymax - C[:, 1]])
                assert inside.min() >= MIN_EXTENT_MARGIN, (family, kind, seed, inside.min())
    assert found >= 0.9 * tried, (found, tried)
