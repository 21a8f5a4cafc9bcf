"""Person placement: clearance between people at every frame, navigable trajectories, feet on the
terrain, consistent yaw transform, determinism, resampling and a clear error when impossible."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from generator.placement import (MotionPool, Placement, PlacementError, ProceduralMotions, place_people,
                                 terrain_lift, transform_motion)
from generator.scenes import Lighting, Material, NavGrid, Obstacle, Scene, Terrain, label_navigable, sample_scene
from hcm.body import MID_PHENOTYPE, get_body_model
from hcm.conventions import FOOT_JOINTS
from hcm.errors import HCMInputError
from hcm.geometry import axis_angle_to_matrix
from hcm.motion.ground import put_on_ground
from hcm.motion.procedural import sample

N_FRAMES = 75
CLEARANCE = 0.6
MAT = Material("stone", (0.5, 0.5, 0.5), (0.3, 0.3, 0.3), 1.0, 0.5, 1)
LIGHT = Lighting((0.0, 0.0, 1.0), 3.0, (1.0, 1.0, 1.0), (0.2, 0.4, 0.9), (0.6, 0.7, 0.9), 1.0, [])


@pytest.fixture(scope="module")
def body():
    return get_body_model("anny")


def _place(family: str, seed: int, n: int):
    scene = sample_scene(family, np.random.default_rng(seed))
    pl = place_people(scene, ProceduralMotions(n_frames=N_FRAMES), np.random.default_rng(seed + 100), n_people=n)
    return scene, pl


@pytest.fixture(scope="module")
def placed(body):
    """Eight people in a plaza (flat or gently sloped) and in a park (rolling terrain), with joints."""
    out = {}
    for family, seed in (("plaza", 1), ("park", 2)):
        scene, pl = _place(family, seed, 8)
        joints = [body.joints(np.asarray(p.phenotype), p.global_orient, p.body_pose, p.transl) for p in pl.people]
        out[family] = (scene, pl, joints)
    return out


FAMILIES = ("plaza", "park")


@pytest.mark.parametrize("family", FAMILIES)
def test_clearance_every_frame_every_pair(placed, family):
    scene, pl, joints = placed[family]
    assert len(pl.people) == 8
    worst = np.inf
    for a in range(len(joints)):
        for b in range(a):
            d = joints[a][:, :, None, :2] - joints[b][:, None, :, :2]
            per_frame = np.sqrt((d ** 2).sum(-1)).min(axis=(1, 2))
            assert per_frame.shape == (N_FRAMES,)
            worst = min(worst, float(per_frame.min()))
    print(f"{family}: least joint-to-joint horizontal distance between people {worst:.3f} m")
    assert worst >= CLEARANCE


@pytest.mark.parametrize("family", FAMILIES)
def test_trajectories_navigable(placed, family):
    scene, pl, joints = placed[family]
    for p, J in zip(pl.people, joints):
        np.testing.assert_allclose(J[:, 0], p.transl, atol=1e-9)  # Anny: transl is the pelvis
        assert scene.is_navigable(p.transl[:, :2]).all()
        assert scene.is_navigable(J[..., :2].reshape(-1, 2)).all()
        assert p.transl.shape == (N_FRAMES, 3) and p.body_pose.shape == (N_FRAMES, 23, 3)


@pytest.mark.parametrize("family", FAMILIES)
def test_feet_on_the_terrain(placed, family, body):
    scene, pl, joints = placed[family]
    for p, J in zip(pl.people, joints):
        feet = J[:, list(FOOT_JOINTS)]
        above = feet[..., 2] - scene.terrain_height(feet[..., :2].reshape(-1, 2)).reshape(feet.shape[:2])
        # The lowest foot joint over the clip stands its rest clearance (2-3 cm) above the ground.
        assert -0.02 <= above.min() <= 0.06, (p.motion_id, above.min())
        # And nobody floats: in every frame some foot joint is within 15 cm of the ground (no jumps here).
        assert (above.min(axis=1) < 0.15).mean() > 0.9


def test_terrain_is_followed(placed):
    scene, pl, joints = placed["park"]
    relief = [np.ptp(scene.terrain_height(p.transl[:, :2])) for p in pl.people]
    assert max(relief) > 0.02  # the park is not flat under these people: the root really moved


@pytest.mark.parametrize("family", FAMILIES)
def test_placed_arrays_are_the_rigid_transform(placed, family, body):
    """Rebuild each motion, transform its joints rigidly by (yaw, pivot, offset) and lift by the terrain:
    the body evaluated on the stored arrays must give the same joints."""
    scene, pl, joints = placed[family]
    for p, J in zip(pl.people, joints):
        phen = np.asarray(p.phenotype)
        rest = body.rest_joints(phen)
        raw = ProceduralMotions.build(p.motion_source, rest)
        assert raw.id == p.motion_id and raw.split == "test"
        m = put_on_ground(raw, rest, floor_z=float(body.rest_sole_z(phen)))
        J0 = body.joints(phen, m.global_orient, m.body_pose, m.transl)
        c, s = math.cos(p.yaw), math.sin(p.yaw)
        R = np.array([[c, -s], [s, c]])
        xy = (J0[..., :2] - np.asarray(p.pivot)) @ R.T + np.asarray(p.pivot) + np.asarray(p.offset)
        feet = list(FOOT_JOINTS)
        lift = terrain_lift(xy[:, feet], J0[:, feet, 2], scene.terrain_height)
        z = J0[..., 2] + lift[:, None]
        np.testing.assert_allclose(J[..., :2], xy, atol=1e-6)
        np.testing.assert_allclose(J[..., 2], z, atol=1e-6)
        np.testing.assert_array_equal(p.body_pose, m.body_pose)


def test_every_attempt_uses_a_test_split_motion(placed):
    for _, pl, _ in placed.values():
        assert [a.outcome for a in pl.attempts if a.outcome == "placed"] == ["placed"] * len(pl.people)
        assert [a.motion_id for a in pl.attempts if a.outcome == "placed"] == [p.motion_id for p in pl.people]
        for a in pl.attempts:
            assert sample(a.motion_source["family"], np.random.default_rng(a.motion_source["seed"]),
                          n_frames=N_FRAMES).split == "test"


def test_round_trip_and_determinism(placed):
    scene, pl, _ = placed["plaza"]
    d = pl.to_dict()
    text = json.dumps(d, allow_nan=False)
    assert Placement.from_dict(json.loads(text)).to_dict() == d
    _, again = _place("plaza", 1, 8)
    assert json.dumps(again.to_dict(), allow_nan=False) == text
    for p, q in zip(pl.people, again.people):
        np.testing.assert_array_equal(p.transl, q.transl)
    _, other = _place("plaza", 3, 8)
    assert other.to_dict() != d


def test_dense_placement_binds_the_clearance(body):
    """Eight people standing or stepping in a 6 m courtyard: clearance is tight but holds at every frame."""
    scene = _walled(6.0)
    src = ProceduralMotions(families=("stand_sway", "turn_in_place", "side_step"), n_frames=60)
    pl = place_people(scene, src, np.random.default_rng(3), n_people=8, max_tries=20)
    J = [body.joints(np.asarray(p.phenotype), p.global_orient, p.body_pose, p.transl) for p in pl.people]
    pair = [float(np.sqrt(((J[a][:, :, None, :2] - J[b][:, None, :, :2]) ** 2).sum(-1)).min())
            for a in range(8) for b in range(a)]
    print(f"dense courtyard: least pair distance {min(pair):.3f} m, attempts {len(pl.attempts)}")
    assert min(pair) >= CLEARANCE
    assert min(pair) < 1.2  # the constraint was active: people stand close
    assert all(scene.is_navigable(j[..., :2].reshape(-1, 2)).all() for j in J)


def test_group_radius(placed):
    for scene, pl, _ in placed.values():
        assert pl.group_radius == 8.0 and scene.is_navigable(np.array([pl.focus])).all()
        for p in pl.people:
            centre = np.asarray(p.pivot) + np.asarray(p.offset)
            assert np.hypot(*(centre - pl.focus)) <= pl.group_radius + 1e-9


@pytest.mark.parametrize("n", [1, 2, 5])
def test_fewer_people(n, body):
    scene, pl = _place("park", 7, n)
    assert len(pl.people) == n
    if n == 1:
        assert math.isinf(pl.attempts[0].min_clearance)


def _walled(size: float) -> Scene:
    """A flat square courtyard ``size`` metres across inside 0.3 m walls."""
    h, t = size / 2, 0.3
    walls = [Obstacle("wall", "box", (x, y, 1.5), (sx, sy, 3.0), 0.0, MAT, i)
             for i, (x, y, sx, sy) in enumerate(((0, -h - t / 2, size + 2 * t, t), (0, h + t / 2, size + 2 * t, t),
                                                 (-h - t / 2, 0, t, size), (h + t / 2, 0, t, size)))]
    ext = (-h - t, -h - t, h + t, h + t)
    nav = label_navigable(ext, Terrain(), walls, cell=0.25, margin=0.4)
    return Scene(f"tiny/{size}", "courtyard", ext, Terrain(), MAT, walls, LIGHT, nav)


def test_impossible_request_raises_with_attempts():
    scene = _walled(4.0)
    with pytest.raises(PlacementError, match="max_tries=3") as info:
        place_people(scene, ProceduralMotions(families=("jog",), n_frames=90), np.random.default_rng(0),
                     n_people=8, max_tries=3, n_candidates=64, n_refine=2)
    err = info.value
    assert isinstance(err, HCMInputError)
    assert len(err.attempts) == 3
    assert all(a.outcome == "infeasible" and a.person == 0 for a in err.attempts)
    assert all(a.outside > 0 for a in err.attempts)
    assert len({a.motion_id for a in err.attempts}) == 3  # a new motion each try


def test_unplaceable_motion_is_resampled():
    """A source that offers a 90-frame run first, then standing: the run cannot fit, standing can."""
    scene = _walled(5.0)
    calls = []

    def source(rng, rest):
        family = "run" if not calls else "stand_sway"
        calls.append(family)
        m = None
        while m is None or m.split != "test":
            seed = int(rng.integers(0, 2**31))
            m = sample(family, np.random.default_rng(seed), n_frames=60, rest_joints=rest)
        return m, {"kind": "procedural", "family": family, "seed": seed, "n_frames": 60, "fps": 30.0}

    pl = place_people(scene, source, np.random.default_rng(1), n_people=1, max_tries=4,
                      phenotypes=np.asarray([MID_PHENOTYPE]))
    assert [a.outcome for a in pl.attempts] == ["infeasible", "placed"]
    assert pl.people[0].motion_source["family"] == "stand_sway"
    assert Placement.from_dict(json.loads(json.dumps(pl.to_dict()))).attempts == pl.attempts


def test_transform_motion_rotates_orientation_and_translation():
    m = sample("walk_straight", np.random.default_rng(4), n_frames=20)
    yaw, pivot, offset = 0.7, (0.3, -0.2), (5.0, 1.0)
    go, bp, tr = transform_motion(m, yaw, pivot, offset)
    Rz = np.array([[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]])
    np.testing.assert_allclose(axis_angle_to_matrix(go), Rz @ axis_angle_to_matrix(m.global_orient), atol=1e-10)
    piv = np.array([*pivot, 0.0])
    np.testing.assert_allclose(tr, (m.transl - piv) @ Rz.T + piv + [*offset, 0.0], atol=1e-12)
    # SMPL semantics with a rest pelvis off the origin: the pelvis (rest_pelvis + transl) is what turns.
    r0 = np.array([0.0, 0.1, 0.9])
    _, _, tr2 = transform_motion(m, yaw, pivot, offset, rest_pelvis=r0)
    np.testing.assert_allclose(tr2 + r0, (m.transl + r0 - piv) @ Rz.T + piv + [*offset, 0.0], atol=1e-12)


def test_bad_input():
    scene = _walled(6.0)
    src = ProceduralMotions(n_frames=30)
    with pytest.raises(HCMInputError, match="n_people"):
        place_people(scene, src, np.random.default_rng(0), n_people=0)
    with pytest.raises(HCMInputError, match=r"phenotypes: expected shape \(2, 6\)"):
        place_people(scene, src, np.random.default_rng(0), n_people=2, phenotypes=np.zeros((3, 6)))
    with pytest.raises(HCMInputError, match="families"):
        ProceduralMotions(families=("moonwalk",))
    train = [m for m in (sample("squat", np.random.default_rng(s), n_frames=10) for s in range(8))
             if m.split == "train"]
    with pytest.raises(HCMInputError, match="'test' split"):
        MotionPool(train)
    with pytest.raises(HCMInputError, match="rng"):
        place_people(scene, src, 0, n_people=1)
    empty = Scene("e/0", "courtyard", scene.extent, Terrain(), MAT, [], LIGHT,
                  NavGrid((0.0, 0.0), 0.5, np.zeros((2, 2), bool)))
    with pytest.raises(HCMInputError, match="no navigable area"):
        place_people(empty, src, np.random.default_rng(0), n_people=1)


def test_motion_pool_draws_test_clips(body):
    motions = [sample("stand_sway", np.random.default_rng(s), n_frames=30) for s in range(12)]
    assert any(m.split == "test" for m in motions)
    pl = place_people(_walled(8.0), motions, np.random.default_rng(0), n_people=2)
    ids = {m.id for m in motions if m.split == "test"}
    assert all(p.motion_id in ids and p.motion_source["kind"] == "pool" for p in pl.people)


def test_terrain_lift_puts_the_stance_foot_on_a_slope():
    slope = 0.12

    def plane(xy):
        return slope * xy[:, 0]

    # Two feet 0.4 m apart in x: the lower one (z = 0) bears the weight.
    xy = np.array([[[0.0, 0.0], [0.4, 0.0]], [[0.0, 0.0], [0.4, 0.0]]])
    z = np.array([[0.0, 0.20], [0.20, 0.0]])
    lift = terrain_lift(xy, z, plane)
    np.testing.assert_allclose(lift, [0.0, slope * 0.4], atol=1e-4)
    # Both feet down: the mean of the heights under them.
    np.testing.assert_allclose(terrain_lift(xy[:1], np.zeros((1, 2)), plane), [slope * 0.2])
