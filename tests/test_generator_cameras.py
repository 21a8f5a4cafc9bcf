"""Camera heuristics (generator/cameras): constraints, dolly zoom, determinism, serialisation, errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from generator.cameras import (
    CAMERA_CHOICES, HEURISTICS, MIN_EXTENT_MARGIN, MIN_OBSTACLE_CLEARANCE, MIN_TERRAIN_CLEARANCE,
    CameraPlacementError, DollyZoomCamera, FlatScene, HandheldCamera, OrbitCamera, SceneQuery, StaticCamera, Subject,
    TrackingCamera, camera_from_dict, camera_to_dict, check_camera, extent_margin, image_height, sample_camera,
    segment_clear,
)
from generator.cameras.common import band_limited_noise, critically_damped, gaussian_smooth
from hcm.errors import HCMInputError

T, FPS, W, H = 90, 30.0, 320, 180
CLIP = dict(n_frames=T, fps=FPS, width=W, height=H)


class BoxScene:
    """Flat ground at z = 0 and axis-aligned boxes over ``extent`` (None: unbounded); written here
    independently of FlatScene."""

    def __init__(self, boxes, ground=0.0, extent=None):
        self.boxes = [(np.asarray(c, float), np.asarray(h, float)) for c, h in boxes]
        self.ground = ground
        self.extent = extent

    def terrain_height(self, xy):
        return np.full(len(xy), self.ground)

    def obstacle_distance(self, points):
        d = np.full(len(points), np.inf)
        for c, h in self.boxes:
            q = np.abs(points - c) - h
            d = np.minimum(d, np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(axis=1), 0))
        return d


# Two boxes beside the walks (the walk_straight subject goes about 4 m from the origin).
SCENE = BoxScene([((2.0, 3.0, 1.5), (1.0, 1.0, 1.5)), ((-3.5, -2.5, 1.0), (0.6, 1.5, 1.0))])


def _walker(family: str, seed: int, offset) -> np.ndarray:
    from hcm.body import MID_PHENOTYPE, get_body_model
    from hcm.motion import procedural

    m = procedural.sample(family, np.random.default_rng(seed), n_frames=T)
    return get_body_model("anny").joints(MID_PHENOTYPE, m.global_orient, m.body_pose, m.transl) + np.asarray(offset)


@pytest.fixture(scope="module")
def walkers() -> list[np.ndarray]:
    return [_walker("walk_straight", 0, (0.0, 0.0, 0.0)), _walker("walk_straight", 1, (0.5, -1.5, 0.0))]


@pytest.fixture(scope="module")
def solo(walkers) -> Subject:
    return Subject((walkers[0],), target=0)


@pytest.fixture(scope="module")
def group(walkers) -> Subject:
    # The second person enters at frame 20 (NaN before), to exercise absent frames.
    p1 = walkers[1].copy()
    p1[:20] = np.nan
    return Subject((walkers[0], p1), target=0)


def _centres(track) -> np.ndarray:
    return -np.einsum("tji,tj->ti", track.R_cw, track.t_cw)


def _in_view_fraction(track, subject: Subject) -> float:
    """Independent of the module: some person has >= 12 joints in front of the camera and in the image."""
    seen = np.zeros(T, bool)
    for J in subject.joints_world:
        Xc = np.einsum("tij,tnj->tni", track.R_cw, J) + track.t_cw[:, None]
        with np.errstate(invalid="ignore", divide="ignore"):
            u = track.K[:, None, 0, 0] * Xc[..., 0] / Xc[..., 2] + track.K[:, None, 0, 2]
            v = track.K[:, None, 1, 1] * Xc[..., 1] / Xc[..., 2] + track.K[:, None, 1, 2]
            ok = (Xc[..., 2] > 0.1) & (u >= -0.5) & (u <= W - 0.5) & (v >= -0.5) & (v <= H - 0.5)
        seen |= ok.sum(axis=1) >= 12
    return float(seen.mean())


# ----------------------------------------------------------------------------- constraints


@pytest.mark.parametrize("kind", list(HEURISTICS))
def test_every_heuristic_meets_the_constraints(kind, solo, group):
    for subject in (solo, group):
        for seed in range(4):
            cam = sample_camera(kind, np.random.default_rng(seed), subject, SCENE, **CLIP)
            assert cam.KIND == kind
            tr = cam.trajectory(subject, **CLIP)
            assert tr.K.shape == (T, 3, 3) and tr.R_cw.shape == (T, 3, 3) and tr.t_cw.shape == (T, 3)
            np.testing.assert_allclose(tr.R_cw @ np.swapaxes(tr.R_cw, 1, 2), np.broadcast_to(np.eye(3), (T, 3, 3)), atol=1e-9)
            np.testing.assert_allclose(np.linalg.det(tr.R_cw), 1.0, atol=1e-9)
            C = _centres(tr)
            assert np.all(C[:, 2] >= SCENE.terrain_height(C[:, :2]) + MIN_TERRAIN_CLEARANCE), (kind, seed)
            assert np.all(SCENE.obstacle_distance(C) >= MIN_OBSTACLE_CLEARANCE), (kind, seed)
            for J in subject.joints_world:
                assert np.nanmin(np.linalg.norm(J - C[:, None], axis=-1)) >= 0.5
            assert _in_view_fraction(tr, subject) >= 0.9, (kind, seed)
            # Intrinsics: square pixels and the unshifted principal point in every frame.
            np.testing.assert_array_equal(tr.K[:, 0, 0], tr.K[:, 1, 1])
            assert np.all(tr.K[:, 0, 2] == W / 2 - 0.5) and np.all(tr.K[:, 1, 2] == H / 2 - 0.5)
            assert np.all(tr.K[:, 0, 1] == 0) and np.all(tr.K[:, 2] == [0, 0, 1])
            # K changes over the clip only for the dolly zoom.
            assert np.ptp(tr.K[:, 0, 0]) > 0 if kind == "dolly_zoom" else np.all(tr.K == tr.K[0])
            # +Z-up roll (camera x axis horizontal) everywhere but the handheld shake.
            roll = np.abs(tr.R_cw[:, 0, 2])
            assert roll.max() > 1e-3 if kind == "handheld" else roll.max() < 1e-9


def _outside(C: np.ndarray, extent, margin: float = 0.0) -> float:
    """Farthest horizontal distance (m) of the centres ``C (T, 3)`` beyond ``extent`` shrunk by
    ``margin`` (0 inside), written here independently of the module."""
    xmin, ymin, xmax, ymax = extent
    dx = np.maximum(np.maximum(xmin + margin - C[:, 0], C[:, 0] - (xmax - margin)), 0.0)
    dy = np.maximum(np.maximum(ymin + margin - C[:, 1], C[:, 1] - (ymax - margin)), 0.0)
    return float(np.hypot(dx, dy).max())


#: Grounds that end a few metres past the walks (they span x -3.8..0.5, y -4.3..0), so that unchecked
#: draws of each heuristic leave them (measured: 2 to 14 in 20 draws) and the check has to redraw them.
#: The dolly zoom travels metres along its axis (a 1.6-2.4x change of distance) and needs more room:
#: 9 of its 20 unchecked draws leave the larger ground.
EXTENTS = {kind: (-8.0, -8.0, 5.0, 4.0) for kind in HEURISTICS} | {"dolly_zoom": (-14.0, -14.0, 10.0, 10.0)}


@pytest.mark.parametrize("kind", list(HEURISTICS))
def test_every_heuristic_keeps_the_camera_over_the_ground(kind, solo, group):
    cls, bounded = HEURISTICS[kind], BoxScene(SCENE.boxes, extent=EXTENTS[kind])
    unchecked = [cls._draw(np.random.default_rng(s), solo, bounded, fps=FPS, width=W, height=H) for s in range(20)]
    left = sum(_outside(c.trajectory(solo, **CLIP).centers, bounded.extent, MIN_EXTENT_MARGIN) > 0 for c in unchecked)
    assert left > 0, kind  # the extent does constrain this heuristic
    for subject in (solo, group):
        for seed in range(10):
            cam = sample_camera(kind, np.random.default_rng(seed), subject, bounded, **CLIP)
            tr = cam.trajectory(subject, **CLIP)
            assert _outside(tr.centers, bounded.extent, MIN_EXTENT_MARGIN) == 0.0, (kind, seed)
            check = check_camera(tr, subject, bounded, width=W, height=H)
            assert check.ok and check.min_extent_margin >= MIN_EXTENT_MARGIN


def test_extent_check_and_its_errors(solo):
    mean = solo.center(0).mean(axis=0)
    cam = StaticCamera(eye=tuple(mean + [0.0, -6.0, 0.5]), target=tuple(mean), hfov_deg=70.0)
    tr = cam.trajectory(solo, **CLIP)
    C = tr.centers[0]
    # The camera 2 m beyond the east side, 0.2 m inside it, and well inside: only the first two fail.
    for east, ok in ((C[0] - 2.0, False), (C[0] + 0.2, False), (C[0] + 5.0, True)):
        extent = (C[0] - 20.0, C[1] - 20.0, east, C[1] + 20.0)
        check = check_camera(tr, solo, FlatScene(extent=extent), width=W, height=H)
        assert check.ok == ok and check.min_extent_margin == pytest.approx(east - C[0])
        assert ok or any("extent" in p for p in check.problems)
    np.testing.assert_allclose(extent_margin((0.0, 0.0, 4.0, 2.0), np.array([[1.0, 0.5], [5.0, 1.0], [7.0, 6.0]])),
                               [0.5, -1.0, -5.0])
    assert check_camera(tr, solo, FlatScene(), width=W, height=H).min_extent_margin == np.inf  # unbounded
    with pytest.raises(HCMInputError, match="extent"):
        FlatScene(extent=(1.0, 0.0, 0.0, 1.0))

    class NoExtent:
        def terrain_height(self, xy):
            return np.zeros(len(xy))

        def obstacle_distance(self, points):
            return np.full(len(points), np.inf)

    with pytest.raises(HCMInputError, match="extent"):
        StaticCamera.sample(np.random.default_rng(0), solo, NoExtent(), **CLIP)


def test_obstacles_and_terrain_force_resampling_or_a_clear_error(solo):
    # The subject walks inside a huge box: no camera can be outside it and still see them.
    boxed = BoxScene([((0.0, 0.0, 2.0), (30.0, 30.0, 10.0))])
    with pytest.raises(CameraPlacementError, match="obstacle"):
        OrbitCamera.sample(np.random.default_rng(0), solo, boxed, max_tries=5, **CLIP)
    # Terrain far above every camera height.
    high = BoxScene([], ground=50.0)
    with pytest.raises(HCMInputError, match="terrain"):
        TrackingCamera.sample(np.random.default_rng(0), solo, high, max_tries=5, **CLIP)
    # A wall ring close around the path: samples that survive keep their clearance.
    # Two walls along the walk: many orbits hit them and are redrawn; those returned keep clear.
    crowded = BoxScene([((-2.0, -5.0, 1.5), (5.0, 0.3, 1.5)), ((-2.0, 4.0, 1.5), (5.0, 0.3, 1.5))])
    unchecked = [OrbitCamera._draw(np.random.default_rng(s), solo, crowded, fps=FPS, width=W, height=H)
                 for s in range(20)]
    assert any(crowded.obstacle_distance(_centres(c.trajectory(solo, **CLIP))).min() < MIN_OBSTACLE_CLEARANCE
               for c in unchecked)  # the scene does constrain the orbit
    for seed in range(3):
        cam = OrbitCamera.sample(np.random.default_rng(seed), solo, crowded, **CLIP)
        assert crowded.obstacle_distance(_centres(cam.trajectory(solo, **CLIP))).min() >= MIN_OBSTACLE_CLEARANCE


def test_occluding_wall_counts_as_not_in_view(solo):
    mean = solo.center(0).mean(axis=0)
    eye = mean + [0.0, -8.0, 0.5]
    cam = StaticCamera(eye=tuple(eye), target=tuple(mean), hfov_deg=70.0)
    tr = cam.trajectory(solo, **CLIP)
    assert check_camera(tr, solo, FlatScene(), width=W, height=H).in_view_fraction > 0.9
    wall = BoxScene([((mean[0], mean[1] - 4.0, 2.0), (20.0, 0.2, 2.0))])
    check = check_camera(tr, solo, wall, width=W, height=H)
    assert check.in_view_fraction == 0.0 and not check.ok


# ----------------------------------------------------------------------------- dolly zoom


def test_dolly_zoom_focal_change_and_constant_image_height(solo, group):
    for subject in (solo, group):
        for seed in range(5):
            cam = DollyZoomCamera.sample(np.random.default_rng(seed), subject, SCENE, **CLIP)
            tr = cam.trajectory(subject, **CLIP)
            f = tr.K[:, 0, 0]
            assert f.max() / f.min() >= 1.5
            np.testing.assert_allclose(f[-1] / f[0], cam.focal_ratio, rtol=1e-12)
            # The image height: vertical extent of the projected joints, within ±5% over the clip.
            J = subject.joints_world[cam.person]
            Xc = np.einsum("tij,tnj->tni", tr.R_cw, J) + tr.t_cw[:, None]
            v = f[:, None] * Xc[..., 1] / Xc[..., 2] + tr.K[:, None, 1, 2]
            h = v.max(axis=1) - v.min(axis=1)
            np.testing.assert_allclose(h, image_height(tr, J))
            assert np.all(np.abs(h / (cam.image_height_frac * H) - 1.0) <= 0.05)
            assert h.max() / h.min() <= 1.05 / 0.95
            # A dolly: one rotation, the centre moves along the optical axis, by metres.
            assert np.all(tr.R_cw == tr.R_cw[0])
            C = _centres(tr)
            step = C - C[0]
            assert np.linalg.norm(np.cross(step, tr.R_cw[0, 2]), axis=-1).max() < 1e-9
            travel = np.linalg.norm(C[-1] - C[0])
            assert travel > 1.0
            # Zooming in means dollying out (the distance to the person grows), and conversely.
            dist = Xc[..., 2].mean(axis=1)
            assert (dist[-1] > dist[0]) == (cam.focal_ratio > 1)


def test_dolly_zoom_rejects_a_small_focal_change(solo):
    good = DollyZoomCamera.sample(np.random.default_rng(0), solo, SCENE, **CLIP).to_dict()
    for bad in (1.2, 0.8, 1.0):
        with pytest.raises(HCMInputError, match="focal_ratio"):
            DollyZoomCamera.from_dict({**good, "focal_ratio": bad})


# ----------------------------------------------------------------------------- determinism, serialisation


@pytest.mark.parametrize("kind", CAMERA_CHOICES)
def test_same_seed_same_camera_and_round_trip(kind, group):
    a = sample_camera(kind, np.random.default_rng(3), group, SCENE, **CLIP)
    b = sample_camera(kind, np.random.default_rng(3), group, SCENE, **CLIP)
    assert camera_to_dict(a) == camera_to_dict(b)
    ta, tb = a.trajectory(group, **CLIP), b.trajectory(group, **CLIP)
    for x, y in zip((ta.K, ta.R_cw, ta.t_cw), (tb.K, tb.R_cw, tb.t_cw)):
        np.testing.assert_array_equal(x, y)
    text = json.dumps(camera_to_dict(a))
    back = camera_from_dict(json.loads(text))
    assert back == a and json.dumps(camera_to_dict(back)) == text
    tc = back.trajectory(group, **CLIP)
    for x, y in zip((ta.K, ta.R_cw, ta.t_cw), (tc.K, tc.R_cw, tc.t_cw)):
        np.testing.assert_array_equal(x, y)

    def plain(v):
        if isinstance(v, list):
            return all(plain(x) for x in v)
        return type(v) in (float, int)
    assert all(plain(v) for v in a.to_dict().values())


def test_different_seeds_differ_and_random_picks_several_kinds(solo):
    d = [camera_to_dict(sample_camera("orbit", np.random.default_rng(s), solo, SCENE, **CLIP)) for s in range(3)]
    assert d[0] != d[1] != d[2]
    kinds = {sample_camera("random", np.random.default_rng(s), solo, SCENE, **CLIP).KIND for s in range(12)}
    assert len(kinds) >= 4 and kinds <= set(HEURISTICS)
    # Where one heuristic cannot work (no room for an orbit in a narrow corridor), random finds another.
    corridor = BoxScene([((-2.0, -3.0, 1.5), (6.0, 0.3, 1.5)), ((-2.0, 1.8, 1.5), (6.0, 0.3, 1.5))])
    with pytest.raises(CameraPlacementError):
        OrbitCamera.sample(np.random.default_rng(0), solo, corridor, max_tries=10, **CLIP)
    got = [sample_camera("random", np.random.default_rng(s), solo, corridor, max_tries=10, **CLIP) for s in range(4)]
    for cam in got:
        tr = cam.trajectory(solo, **CLIP)
        assert check_camera(tr, solo, corridor, width=W, height=H).ok


def test_handheld_shake_is_seeded_and_band_limited(solo):
    cam = HandheldCamera.sample(np.random.default_rng(5), solo, SCENE, **CLIP)
    still = HandheldCamera.from_dict({**cam.to_dict(), "shake_rot_deg": 0.0, "shake_pos_m": 0.0})
    reseeded = HandheldCamera.from_dict({**cam.to_dict(), "shake_seed": cam.shake_seed + 1})
    a, b, c = (x.trajectory(solo, **CLIP) for x in (cam, still, reseeded))
    assert np.abs(a.R_cw - b.R_cw).max() > 1e-3 and np.abs(a.R_cw - c.R_cw).max() > 1e-3
    assert np.abs(b.R_cw[:, 0, 2]).max() < 1e-9  # without shake, no roll
    n = band_limited_noise(7, 3000, 30.0, 2, f_lo=0.5, f_hi=4.0)
    np.testing.assert_allclose(np.sqrt(np.mean(n**2, axis=0)), 1.0, rtol=0.15)
    spec = np.abs(np.fft.rfft(n, axis=0)) ** 2
    freq = np.fft.rfftfreq(3000, 1 / 30.0)
    band = (freq >= 0.45) & (freq <= 4.4)
    assert spec[band].sum() / spec.sum() > 0.95
    np.testing.assert_array_equal(band_limited_noise(7, 100, 30.0, 2, f_lo=0.5, f_hi=4.0), n[:100])


# ----------------------------------------------------------------------------- behaviour of single heuristics


def test_orbit_arc_pan_static_and_tracking_move_as_described(solo):
    c = solo.center(0)
    orbit = OrbitCamera(person=0, radius=4.0, height_dz=0.5, start_azimuth_deg=30.0, rate_deg_s=20.0,
                        follow_omega=50.0 / 3, hfov_deg=60.0)
    C = _centres(orbit.trajectory(solo, **CLIP))
    az = np.unwrap(np.arctan2(C[:, 1] - c[:, 1], C[:, 0] - c[:, 0]))
    assert np.degrees(az[-1] - az[0]) == pytest.approx(20.0 * (T - 1) / FPS, abs=6.0)
    arc = sample_camera("arc", np.random.default_rng(1), solo, SCENE, **CLIP)
    C = _centres(arc.trajectory(solo, **CLIP))
    d = np.linalg.norm(C[:, :2] - c[:, :2], axis=-1)
    assert d[-1] < 0.8 * d[0]
    pan = sample_camera("pan", np.random.default_rng(1), solo, SCENE, **CLIP).trajectory(solo, **CLIP)
    assert np.ptp(_centres(pan), axis=0).max() < 1e-9 and np.abs(pan.R_cw - pan.R_cw[0]).max() > 0.05
    static = sample_camera("static", np.random.default_rng(1), solo, SCENE, **CLIP).trajectory(solo, **CLIP)
    assert np.all(static.R_cw == static.R_cw[0]) and np.all(static.t_cw == static.t_cw[0])
    tracking = TrackingCamera(person=0, distance=3.0, angle_deg=180.0, height_dz=0.5, aim_dz=0.0,
                              position_omega=2.0, heading_omega=1.5, hfov_deg=60.0)
    C = _centres(tracking.trajectory(solo, **CLIP))
    pel = solo.pelvis(0)
    walk = (pel[-1] - pel[0])[:2] / np.linalg.norm((pel[-1] - pel[0])[:2])
    assert np.all(((C - pel)[:, :2] @ walk) < -2.5)  # behind, with the lag adding to the distance
    assert np.linalg.norm(C[-1] - C[0]) > 3.0  # and it follows the walk


def test_critically_damped_and_smoothing():
    dt = 1 / 30.0
    t = np.arange(200) * dt
    g = np.stack([1.5 * t, np.zeros_like(t)], axis=-1)
    x = critically_damped(g, 2.0, dt)
    np.testing.assert_allclose(g[:, 0] - x[:, 0], 2 * 1.5 / 2.0, atol=0.03)  # constant lag 2v/ω
    step = critically_damped(np.r_[np.zeros((5, 1)), np.ones((300, 1))], 3.0, dt)[:, 0]
    assert step.max() <= 1.0 + 1e-12 and step[-1] == pytest.approx(1.0, abs=1e-3)  # no overshoot
    line = np.linspace(0, 5, 50)
    np.testing.assert_allclose(gaussian_smooth(line, 4.0), line, atol=1e-12)


def test_scene_helpers():
    scene = FlatScene(0.0, boxes=(((0.0, 0.0, 1.0), (1.0, 1.0, 1.0)),))
    assert isinstance(scene, SceneQuery) and isinstance(BoxScene([]), SceneQuery)
    d = scene.obstacle_distance(np.array([[0.0, 0.0, 1.0], [3.0, 0.0, 1.0], [2.0, 2.0, 1.0]]))
    np.testing.assert_allclose(d, [-1.0, 2.0, np.sqrt(2.0)])
    clear = segment_clear(scene, np.array([[-5.0, 0, 1], [-5.0, 0, 3]]), np.array([[5.0, 0, 1], [5.0, 0, 3]]))
    assert clear.tolist() == [False, True]


# ----------------------------------------------------------------------------- bad input


def test_bad_input_raises_hcm_input_error(solo):
    with pytest.raises(HCMInputError, match="hfov_deg"):
        StaticCamera(eye=(0, 0, 1.5), target=(3, 0, 1), hfov_deg=0.0)
    with pytest.raises(HCMInputError, match="eye"):
        StaticCamera(eye=(0, 1.5), target=(3, 0, 1), hfov_deg=50.0)
    with pytest.raises(HCMInputError, match="vertical"):
        StaticCamera(eye=(0, 0, 5.0), target=(0, 0, 1), hfov_deg=50.0)
    with pytest.raises(HCMInputError, match="radius"):
        OrbitCamera(person=0, radius=-1.0, height_dz=0.5, start_azimuth_deg=0, rate_deg_s=10, follow_omega=2,
                    hfov_deg=50)
    good = sample_camera("tracking", np.random.default_rng(0), solo, SCENE, **CLIP)
    with pytest.raises(HCMInputError, match="missing"):
        TrackingCamera.from_dict({k: v for k, v in good.to_dict().items() if k != "distance"})
    with pytest.raises(HCMInputError, match="unknown"):
        TrackingCamera.from_dict({**good.to_dict(), "zoom": 2.0})
    with pytest.raises(HCMInputError, match="person"):
        TrackingCamera.from_dict({**good.to_dict(), "person": 3}).trajectory(solo, **CLIP)
    with pytest.raises(HCMInputError, match="heuristic"):
        camera_from_dict({"heuristic": "crane", "params": {}})
    with pytest.raises(HCMInputError, match="--camera"):
        sample_camera("crane", np.random.default_rng(0), solo, SCENE, **CLIP)
    with pytest.raises(HCMInputError, match="n_frames"):
        good.trajectory(solo, n_frames=T + 1, fps=FPS, width=W, height=H)
    with pytest.raises(HCMInputError, match="joints_world"):
        Subject((np.zeros((T, 17, 3)),))
    with pytest.raises(HCMInputError, match="target"):
        Subject((np.full((T, 24, 3), np.nan),), target=0)
    with pytest.raises(HCMInputError, match="rng"):
        StaticCamera.sample(0, solo, SCENE, **CLIP)


class SlopeScene(BoxScene):
    """A gentle slope (8 % along x, 5 % along y) and one box."""

    def terrain_height(self, xy):
        return 0.08 * xy[:, 0] + 0.05 * xy[:, 1]


@pytest.mark.parametrize("kind", list(HEURISTICS))
def test_cameras_stay_above_sloped_terrain(kind, walkers):
    scene = SlopeScene([((3.0, 3.0, 1.5), (1.0, 1.0, 1.5))])
    J = walkers[0]
    # The walker follows the slope: every frame lifted by the terrain under the pelvis.
    lifted = J + scene.terrain_height(J[:, 0, :2])[:, None, None] * np.array([0.0, 0.0, 1.0])
    subject = Subject((lifted,))
    for seed in range(2):
        tr = sample_camera(kind, np.random.default_rng(seed), subject, scene, **CLIP).trajectory(subject, **CLIP)
        C = _centres(tr)
        assert np.all(C[:, 2] - scene.terrain_height(C[:, :2]) >= MIN_TERRAIN_CLEARANCE)
        assert _in_view_fraction(tr, subject) >= 0.9


def test_present_masks_drop_frames_from_the_view_count(walkers):
    far = walkers[0] + np.array([40.0, 0.0, 0.0])  # person 1, far away from person 0
    present = np.zeros(T, bool)
    present[: T // 2] = True
    subject = Subject((walkers[0], far), target=1, present=(np.ones(T, bool), present))
    assert subject.present[1].sum() == T // 2
    mean = far[: T // 2].reshape(-1, 3).mean(axis=0)
    cam = StaticCamera(eye=tuple(mean + [0.0, -6.0, 0.3]), target=tuple(mean), hfov_deg=60.0)
    check = check_camera(cam.trajectory(subject, **CLIP), subject, FlatScene(), width=W, height=H)
    # Person 1 is in front of the camera the whole clip but counts only where present.
    assert check.in_view_fraction == pytest.approx(0.5, abs=0.02)
    with pytest.raises(HCMInputError, match="present"):
        Subject((walkers[0],), present=(np.ones(T + 1, bool),))
