"""Simulated SLAM (DROID-SLAM-like): camera-to-world poses in a frame of their own (the first camera at
the origin; the unit of length set as a monocular SLAM sets it, by the depth of the scene seen in the
first frames), random-walk drift in rotation and position that grows where people cover the image, and
sparse static points on the scene's surfaces with noisy per-frame observations. docs/perception.md,
"SLAM scale"."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from baselines.perception.bodies import ar1_noise
from baselines.perception.noise import NoisePreset
from hcm.geometry import axis_angle_to_matrix
from hcm.camera import CameraTrajectory
from hcm.io.dataset import CameraTrack
from hcm.io.observations import Slam

#: Signed distance (or a lower bound of it) ``(N,)`` to the static scene at ``points (N, 3)``.
SurfaceDistance = Callable[[np.ndarray], np.ndarray]


def ground_plane(points: np.ndarray) -> np.ndarray:
    """The nominal ground z = 0 (docs/conventions.md): the scene of a dataset that ships no spec.json."""
    return points[:, 2]


def scene_distance(scene) -> SurfaceDistance:
    """Terrain and obstacles of a generator scene as one distance bound (the height field's vertical gap,
    scaled down so that sphere tracing over slopes of up to ~45° does not overshoot)."""
    def dist(points: np.ndarray) -> np.ndarray:
        d = 0.7 * (points[:, 2] - scene.terrain_height(points[:, :2]))
        return np.minimum(d, scene.obstacle_distance(points))
    return dist


def cast_rays(origins: np.ndarray, dirs: np.ndarray, surface: SurfaceDistance, *, max_dist: float = 60.0,
              steps: int = 96, eps: float = 2e-3) -> np.ndarray:
    """First hits ``(N, 3)`` of rays ``origins (N, 3) + s dirs (N, 3)`` by sphere tracing; NaN for misses."""
    s = np.zeros(len(origins))
    alive = np.ones(len(origins), dtype=bool)
    hit = np.zeros(len(origins), dtype=bool)
    for _ in range(steps):
        if not alive.any():
            break
        p = origins[alive] + s[alive, None] * dirs[alive]
        d = surface(p)
        idx = np.flatnonzero(alive)
        done = d < eps
        hit[idx[done]] = True
        s[idx] += np.where(done, 0.0, np.maximum(d, eps))
        alive[idx[done | (s[idx] > max_dist)]] = False
    out = origins + s[:, None] * dirs
    out[~hit] = np.nan
    return out


def sample_scene_points(rng: np.random.Generator, camera: CameraTrack, width: int, height: int,
                        surface: SurfaceDistance, n_points: int) -> tuple[np.ndarray, np.ndarray]:
    """Up to ``n_points`` world points ``(N, 3)`` the camera sees, and the keyframe ``(N,)`` each comes
    from: rays through random pixels of keyframes (every 10th frame) to the first surface they hit,
    taken from the keyframes in turn so that the whole sequence has points (as a SLAM's keyframes each
    add their own)."""
    keys = np.arange(0, camera.n_frames, 10)
    per = int(np.ceil(2 * n_points / len(keys)))
    C = camera.centers
    origins, dirs = [], []
    for k in keys:
        uv = np.stack([rng.uniform(-0.5, width - 0.5, per), rng.uniform(-0.5, height - 0.5, per)], -1)
        d = camera.rays(k, uv)
        dirs.append(d / np.linalg.norm(d, axis=1, keepdims=True))
        origins.append(np.broadcast_to(C[k], (per, 3)))
    hits = cast_rays(np.concatenate(origins), np.concatenate(dirs), surface)
    key_of = np.repeat(keys, per)
    ok = np.all(np.isfinite(hits), axis=1)
    # Round robin over the keyframes: the j-th hit of every keyframe before the (j+1)-th of any; kept in
    # keyframe order, then ray order.
    rank = (np.cumsum(ok.reshape(len(keys), per), axis=1) - 1).ravel()
    hit = np.flatnonzero(ok)
    chosen = np.sort(hit[np.lexsort((key_of[hit], rank[hit]))][:n_points])
    return hits[chosen], key_of[chosen]


#: Pixels per frame, along x and y, of the regular grid whose rays measure the first frames' depth.
SCALE_GRID = (32, 18)
#: Sphere-tracing steps of those rays: enough to reach a ground plane 60 m away from 1.5 m up (~1.4°).
DEPTH_STEPS = 512


def first_frames_depth(camera: CameraTrack, width: int, height: int, surface: SurfaceDistance,
                       n_frames: int) -> tuple[float, int]:
    """Median camera-frame depth (z, metres) of the static scene seen in frames ``0 .. n_frames - 1``,
    and the number of depths it is the median of.

    Rays through a regular :data:`SCALE_GRID` of pixel centres per frame go to the first surface they
    hit (:func:`cast_rays`, :data:`DEPTH_STEPS` steps); rays that hit nothing within 60 m (sky) are no
    scene point and are left out. The median depth is the reciprocal of the median inverse depth. ``(nan, 0)`` when no ray hits.
    """
    nx, ny = SCALE_GRID
    u = (np.arange(nx) + 0.5) * width / nx - 0.5
    v = (np.arange(ny) + 0.5) * height / ny - 0.5
    uu, vv = np.meshgrid(u, v)
    uv = np.stack([uu.ravel(), vv.ravel()], axis=-1)
    frames = np.arange(min(int(n_frames), camera.n_frames))
    C = camera.centers
    origins, dirs = [], []
    for k in frames:
        d = camera.rays(k, uv)
        dirs.append(d / np.linalg.norm(d, axis=1, keepdims=True))
        origins.append(np.broadcast_to(C[k], (len(uv), 3)))
    # More steps than for the map points: a ray that grazes the ground 60 m away needs ~300 of them.
    hits = cast_rays(np.concatenate(origins), np.concatenate(dirs), surface, steps=DEPTH_STEPS)
    k = np.repeat(frames, len(uv))
    z = np.einsum("nj,nj->n", camera.R_cw[k, 2], hits) + camera.t_cw[k, 2]
    z = z[np.isfinite(z)]
    return (float(np.median(z)), int(len(z))) if len(z) else (float("nan"), 0)


def slam_scale(preset: NoisePreset, normal: float, camera: CameraTrack, width: int, height: int,
               surface: SurfaceDistance) -> float:
    """The scale ``s`` (SLAM units per metre) from one standard normal draw ``normal``.

    ``slam_scale_log_std`` None (every preset): a monocular SLAM's unit, the median depth ``D`` of the
    scene in the first ``slam_scale_frames`` frames (:func:`first_frames_depth`) times the log-normal
    error ``exp(slam_depth_scale_log_std · normal)`` of that depth estimate: ``s = 1 / (D exp(σ N))``;
    ``s = exp(-σ N)`` (metric but for that error) when no ray hits the scene. ``slam_scale_log_std`` a
    number σ: the earlier model, ``s = exp(σ N)`` around 1 (nearly metric; σ = 0 is metric, for tests
    of a noise-free chain).
    """
    if preset.slam_scale_log_std is not None:
        return float(np.exp(preset.slam_scale_log_std * normal))
    depth, n = first_frames_depth(camera, width, height, surface, preset.slam_scale_frames)
    unit = (depth if n else 1.0) * np.exp(preset.slam_depth_scale_log_std * normal)
    return float(1.0 / unit)


def people_cover(bboxes: list[np.ndarray], frames: list[np.ndarray], n_frames: int, width: int,
                 height: int) -> np.ndarray:
    """Share of the image ``(T,)`` covered by people's visible boxes (summed, capped at 1)."""
    cover = np.zeros(n_frames)
    for b, f in zip(bboxes, frames):
        cover[f] += np.clip(b[:, 2] - b[:, 0], 0, None) * np.clip(b[:, 3] - b[:, 1], 0, None) / (width * height)
    return np.clip(cover, 0.0, 1.0)


def simulate_slam(rng: np.random.Generator, camera: CameraTrack, cover: np.ndarray, width: int, height: int,
                  preset: NoisePreset, *, surface: SurfaceDistance | None = None) -> tuple[Slam, float]:
    """SLAM output and its scale ``s`` (SLAM units per metre, kept for the record, not given to methods).

    The SLAM frame is the first camera's, scaled by ``s``: ``x_slam = s (R_cw[0] x + t_cw[0])``, with
    ``s`` from :func:`slam_scale`: one SLAM unit is the median depth of the scene in the first frames
    (times a small log-normal error), as a monocular SLAM sets it. The depth rays go to ``surface``, or
    to the ground plane z = 0 without one (points are then not simulated).
    Drift (metres, before scaling): a position walk whose per-frame steps (AR(1), coefficient
    ``slam_step_rho``) have std ``slam_trans_step + slam_trans_motion * |ΔC|``, plus per-frame jitter
    ``slam_jitter``, and a rotation walk of std ``slam_rot_step`` per step; all times
    ``1 + slam_cover_gain * cover``. Points and their 3D noise are in the same frame and scale as the
    poses, each placed through the drifted pose of the keyframe whose ray made it (the map drifts with
    the trajectory); their observations are the true cameras' projections plus ``slam_obs_px`` noise.
    """
    T = camera.n_frames
    C = camera.centers
    # The scale's one normal draw comes first, as in the earlier model, so the drift and the points
    # draw the same numbers as before for a given seed.
    scale = slam_scale(preset, float(rng.standard_normal()), camera, width, height,
                       surface if surface is not None else ground_plane)
    R0, t0 = camera.R_cw[0], camera.t_cw[0]
    gain = 1.0 + preset.slam_cover_gain * cover
    step = np.zeros(T)
    step[1:] = np.linalg.norm(np.diff(C, axis=0), axis=1)
    sig_t = (preset.slam_trans_step + preset.slam_trans_motion * step) * gain
    sig_r = preset.slam_rot_step * gain
    # Correlated steps (AR(1)): drift that wanders smoothly, as a tracker's does, plus per-frame jitter.
    dpos = ar1_noise(rng, (T, 3), 1.0, preset.slam_step_rho) * sig_t[:, None]
    drot = ar1_noise(rng, (T, 3), 1.0, preset.slam_step_rho) * sig_r[:, None]
    dpos[0] = 0.0
    drot[0] = 0.0
    jitter = rng.standard_normal((T, 3)) * (preset.slam_jitter * gain)[:, None]
    jitter[0] = 0.0
    drift_t = np.cumsum(dpos, axis=0) + jitter
    drift_R = axis_angle_to_matrix(np.cumsum(drot, axis=0))   # small angles: summed axis-angle is the walk
    R_wc = drift_R @ R0 @ camera.R_wc
    t_wc = scale * (C @ R0.T + t0 + drift_t)
    points = np.zeros((0, 3))
    point_obs = np.zeros((0, 4))
    if surface is not None and preset.slam_points > 0:
        world, keyframe = sample_scene_points(rng, camera, width, height, surface, preset.slam_points)
        if len(world):
            uv, z = camera.project(np.broadcast_to(world, (T, *world.shape)))
            inside = (z > 0.1) & (uv[..., 0] >= -0.5) & (uv[..., 0] <= width - 0.5) \
                & (uv[..., 1] >= -0.5) & (uv[..., 1] <= height - 0.5)
            f, i = np.nonzero(inside)
            noisy_uv = uv[f, i] + preset.slam_obs_px * rng.standard_normal((len(f), 2))
            point_obs = np.concatenate([f[:, None], i[:, None], noisy_uv], axis=1).astype(np.float64)
            X = world @ R0.T + t0 + preset.slam_point_std * rng.standard_normal(world.shape)  # drift-free
            # The map drifts with the poses, as a real SLAM's does: a point belongs to the keyframe whose
            # depth made it (its anchor) and is placed through that keyframe's drifted pose, so it agrees
            # with the poses near its anchor and disagrees with far ones by their relative drift. A
            # drift-free map would make E_PCL an oracle of the true cameras (docs/perception.md, "SLAM").
            centres = (C @ R0.T + t0)[keyframe]                              # true, SLAM frame, metres
            X = np.einsum("nij,nj->ni", drift_R[keyframe], X - centres) + centres + drift_t[keyframe]
            points = scale * X
    slam = Slam.from_trajectory(CameraTrajectory.from_camera_to_world(R_wc, t_wc), points, point_obs,
                                registered=np.ones(T, dtype=bool))
    return slam, scale
