"""The simulated SLAM's scale (baselines/perception/slam_sim.py): one SLAM unit is the median depth of the
scene seen in the first frames, as a monocular SLAM (DROID-SLAM, DPVO) sets it; points and observations
in the same frame and scale; determinism."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from baselines.perception.noise import PRESETS
from baselines.perception.slam_sim import SCALE_GRID, first_frames_depth, ground_plane, simulate_slam
from hcm.geometry import look_at_R_cw, project_points
from hcm.io.dataset import CameraTrack

T, W, H, F = 40, 320, 180, 300.0
PAPER = PRESETS["paper"]
#: Every error magnitude 0 and an exact depth: the SLAM is the true trajectory over the median depth.
EXACT = replace(PAPER.scaled("exact", 0.0), slam_depth_scale_log_std=0.0)
#: No drift, but the paper's point and observation noise.
NO_DRIFT = replace(PAPER, slam_trans_step=0.0, slam_trans_motion=0.0, slam_rot_step=0.0, slam_jitter=0.0)


def _track(height: float = 1.6, pitch_deg: float = -15.0) -> CameraTrack:
    """A camera walking 2 m along +x at ``height`` above the ground z = 0, turning slowly to the left,
    looking ahead and down by ``pitch_deg``."""
    t = np.linspace(0.0, 1.0, T)
    eye = np.stack([2.0 * t, 0.3 * t**2, np.full(T, height)], axis=-1)
    yaw = np.radians(20.0) * t
    p = np.radians(pitch_deg)
    ahead = np.stack([np.cos(p) * np.cos(yaw), np.cos(p) * np.sin(yaw), np.full(T, np.sin(p))], axis=-1)
    R = look_at_R_cw(eye, eye + ahead)
    K = np.repeat(np.array([[[F, 0.0, W / 2 - 0.5], [0.0, F, H / 2 - 0.5], [0.0, 0.0, 1.0]]]), T, axis=0)
    return CameraTrack(K=K, R_cw=R, t_cw=-np.einsum("tij,tj->ti", R, eye))


def _dense_ground_depth(cam: CameraTrack, n_frames: int = 8, max_dist: float = 60.0) -> float:
    """Median depth of the ground z = 0 through a dense pixel grid (64 × 36 per frame) of the first
    frames, by ray-plane intersection: independent of the module's grid and sphere tracing."""
    u, v = np.meshgrid((np.arange(64) + 0.5) * W / 64 - 0.5, (np.arange(36) + 0.5) * H / 36 - 0.5)
    rays = np.stack([(u.ravel() - (W / 2 - 0.5)) / F, (v.ravel() - (H / 2 - 0.5)) / F, np.ones(u.size)], axis=-1)
    depths = []
    for k in range(n_frames):
        d = rays @ cam.R_cw[k]  # world directions (not unit): a camera-frame z of 1 per unit of d
        C = -cam.R_cw[k].T @ cam.t_cw[k]
        with np.errstate(divide="ignore"):
            s = -C[2] / d[:, 2]  # C + s d on z = 0; s is then the camera-frame depth
        ok = (d[:, 2] < 0) & (s * np.linalg.norm(d, axis=1) <= max_dist)
        depths.append(s[ok])
    return float(np.median(np.concatenate(depths)))


def _relative(cam: CameraTrack) -> np.ndarray:
    """True camera centres in the first camera's frame, metres."""
    return cam.centers @ cam.R_cw[0].T + cam.t_cw[0]


def test_exact_slam_is_the_true_trajectory_over_the_first_frames_median_depth():
    cam = _track()
    slam, scale = simulate_slam(np.random.default_rng(0), cam, np.zeros(T), W, H, EXACT, surface=ground_plane)
    depth, n = first_frames_depth(cam, W, H, ground_plane, 8)
    assert 0.5 * 8 * SCALE_GRID[0] * SCALE_GRID[1] < n < 8 * SCALE_GRID[0] * SCALE_GRID[1]  # the top rows see sky
    assert scale == pytest.approx(1.0 / depth, rel=1e-12)
    # The module's 32 × 18 grid and sphere tracing against an independent dense ray-plane intersection.
    dense = _dense_ground_depth(cam)
    assert depth == pytest.approx(dense, rel=0.03)
    assert 3.0 < dense < 12.0  # a camera 1.6 m up looking 15° down: metres, so the SLAM is far from metric
    np.testing.assert_allclose(slam.t_wc, _relative(cam) / depth, atol=1e-9)
    np.testing.assert_allclose(slam.R_wc, cam.R_cw[0] @ np.swapaxes(cam.R_cw, 1, 2), atol=1e-12)
    # A camera twice as high sees the ground about twice as deep (less: the rays beyond 60 m drop out),
    # so the same path is about half as long in SLAM units.
    high = _track(height=3.2, pitch_deg=-15.0)
    slam2, scale2 = simulate_slam(np.random.default_rng(0), high, np.zeros(T), W, H, EXACT, surface=ground_plane)
    assert 1.0 / scale2 == pytest.approx(_dense_ground_depth(high), rel=0.03) and 1.6 < scale / scale2 <= 2.0
    # Only the first frames count: a later frame that changes nothing before frame 8 keeps the scale.
    moved = CameraTrack(K=cam.K, R_cw=cam.R_cw.copy(), t_cw=cam.t_cw.copy())
    moved.t_cw[20:] += [0.0, 0.0, 5.0]
    assert simulate_slam(np.random.default_rng(0), moved, np.zeros(T), W, H, EXACT, surface=ground_plane)[1] == scale


def test_noisy_slam_is_the_true_trajectory_over_the_depth_within_the_noise():
    cam = _track()
    depth = _dense_ground_depth(cam)
    sigma = PAPER.slam_depth_scale_log_std
    logs, errors = [], []
    for seed in range(100):
        slam, scale = simulate_slam(np.random.default_rng(seed), cam, np.zeros(T), W, H, PAPER, surface=ground_plane)
        logs.append(np.log(scale * depth))
        # Back in metres with the recorded scale, the SLAM path is the true one plus drift
        # (centimetres to decimetres).
        errors.append(np.linalg.norm(slam.t_wc / scale - _relative(cam), axis=1).mean())
    logs = np.array(logs)
    assert abs(logs.mean()) < 0.05 and logs.std() == pytest.approx(sigma, rel=0.2)
    assert np.all(np.abs(logs) < 4 * sigma + 0.03)
    assert np.median(errors) < 0.15 and max(errors) < 0.5
    # The drift is what the seed drew before the scale model: the earlier model's, given the same seed.
    legacy = replace(PAPER, slam_scale_log_std=0.25)
    a, sa = simulate_slam(np.random.default_rng(5), cam, np.zeros(T), W, H, PAPER, surface=ground_plane)
    b, sb = simulate_slam(np.random.default_rng(5), cam, np.zeros(T), W, H, legacy, surface=ground_plane)
    np.testing.assert_allclose(a.t_wc / sa, b.t_wc / sb, atol=1e-9)
    np.testing.assert_array_equal(a.R_wc, b.R_wc)
    np.testing.assert_allclose(a.points / sa, b.points / sb, atol=1e-9)


def _reprojection_px(slam, K: np.ndarray) -> np.ndarray:
    """``(N, 2)`` residuals of the SLAM points through the SLAM cameras against their observations."""
    R_cw = np.swapaxes(slam.R_wc, 1, 2)
    t_cw = -np.einsum("tji,tj->ti", slam.R_wc, slam.t_wc)
    f, i = slam.point_obs[:, 0].astype(int), slam.point_obs[:, 1].astype(int)
    uv, z = project_points(slam.points[i][:, None], K[f], R_cw[f], t_cw[f])
    assert np.all(z > 0)
    return uv[:, 0] - slam.point_obs[:, 2:]


def test_points_reproject_onto_their_observations_in_the_slam_frame():
    cam = _track()
    slam, scale = simulate_slam(np.random.default_rng(1), cam, np.zeros(T), W, H, EXACT, surface=ground_plane)
    assert len(slam.points) > 100 and len(slam.point_obs) > 10 * len(slam.points)
    assert np.abs(_reprojection_px(slam, cam.K)).max() < 1e-6  # scaled points, scaled cameras: exact
    # The points lie on the ground: back to the world with the recorded scale and the first camera.
    world = (slam.points / scale - cam.t_cw[0]) @ cam.R_cw[0]
    assert np.abs(world[:, 2]).max() < 5e-3
    # With the paper's 1 px observation and 2 cm point noise (no drift): about a pixel, unbiased.
    slam, _ = simulate_slam(np.random.default_rng(1), cam, np.zeros(T), W, H, NO_DRIFT, surface=ground_plane)
    res = _reprojection_px(slam, cam.K)
    assert np.median(np.linalg.norm(res, axis=1)) < 2.0 and np.abs(res.mean(axis=0)).max() < 0.2


def test_same_seed_same_slam_other_seed_differs():
    cam = _track()
    runs = [simulate_slam(np.random.default_rng(s), cam, np.full(T, 0.2), W, H, PAPER, surface=ground_plane)
            for s in (7, 7, 8)]
    (a, sa), (b, sb), (c, sc) = runs
    assert sa == sb and sa != sc
    for key in ("R_wc", "t_wc", "points", "point_obs", "registered"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key))
    assert not np.array_equal(a.t_wc, c.t_wc)


def test_legacy_and_degenerate_scales():
    cam = _track()
    # A number in slam_scale_log_std selects the earlier model; 0 is metric (the noise-free chain's test).
    metric = replace(EXACT, slam_scale_log_std=0.0)
    slam, scale = simulate_slam(np.random.default_rng(0), cam, np.zeros(T), W, H, metric, surface=ground_plane)
    assert scale == 1.0
    np.testing.assert_allclose(slam.t_wc, _relative(cam), atol=1e-9)
    # Without a surface the depth comes from the ground plane z = 0 (and no points are simulated).
    bare, s_bare = simulate_slam(np.random.default_rng(0), cam, np.zeros(T), W, H, EXACT)
    assert s_bare == pytest.approx(1.0 / first_frames_depth(cam, W, H, ground_plane, 8)[0]) and len(bare.points) == 0
    # Looking up at the sky, no ray hits the scene: the unit falls back to a metre.
    sky = _track(pitch_deg=20.0)
    assert first_frames_depth(sky, W, H, ground_plane, 8)[1] == 0
    assert simulate_slam(np.random.default_rng(0), sky, np.zeros(T), W, H, EXACT, surface=ground_plane)[1] == 1.0


def test_presets_share_the_scale_and_order_the_drift():
    """The scale is a gauge, not an error: low, paper and high get the same scale from the same seed,
    and differ in drift (Sim(3)-aligned ATE, as test_perception checks on fixtures)."""
    from hcm.geometry import umeyama

    cam = _track()
    scales, ate = [], []
    for name in ("low", "paper", "high"):
        slam, scale = simulate_slam(np.random.default_rng(4), cam, np.zeros(T), W, H, PRESETS[name],
                                    surface=ground_plane)
        scales.append(scale)
        s, R, t = umeyama(slam.t_wc, cam.centers)
        ate.append(np.linalg.norm(s * slam.t_wc @ R.T + t - cam.centers, axis=1).mean())
    assert scales[0] == scales[1] == scales[2]
    assert ate[0] < ate[1] < ate[2], ate


def test_the_map_drifts_with_the_poses():
    """Each point is placed through the drifted pose of the keyframe (every 10th frame) whose ray made it:
    exact there (no point or observation noise), off by the relative drift elsewhere, growing with the
    distance in frames; without drift the map is the true scene (test above). Keyframes all over the
    sequence give points."""
    cam = _track()
    drift_only = replace(EXACT, slam_rot_step=0.002, slam_trans_step=0.01)
    slam, _ = simulate_slam(np.random.default_rng(3), cam, np.zeros(T), W, H, drift_only, surface=ground_plane)
    res = np.linalg.norm(_reprojection_px(slam, cam.K), axis=1)
    f, i = slam.point_obs[:, 0].astype(int), slam.point_obs[:, 1].astype(int)
    anchor = np.full(len(slam.points), -1)
    for n in range(len(slam.points)):
        mine = i == n
        if mine.any():
            k = np.argmin(res[mine])
            assert res[mine][k] < 1e-6, (n, res[mine][k])
            anchor[n] = f[mine][k]
    seen = anchor >= 0
    assert seen.mean() > 0.9 and np.all(anchor[seen] % 10 == 0)
    assert len(np.unique(anchor[seen])) >= 0.8 * len(range(0, T, 10))
    gap = np.abs(f - anchor[i])
    near, far = res[(gap > 0) & (gap <= 5)], res[gap >= 30]
    assert len(near) and len(far) and 0 < np.median(near) < np.median(far), (np.median(near), np.median(far))
