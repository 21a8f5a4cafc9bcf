"""Simulated 2D keypoints (ViTPose-like): ground truth plus heteroscedastic noise, confidences that
fall as the noise grows, joints dropped where they cannot be seen."""

from __future__ import annotations

import numpy as np

from baselines.perception.noise import NoisePreset


def keypoint_sigma(bbox: np.ndarray, visible_fraction: np.ndarray, joint_visible: np.ndarray,
                   preset: NoisePreset) -> np.ndarray:
    """Per-joint noise std in pixels ``(T, 24)`` from boxes ``(T, 4)``, fractions ``(T,)``, visibility ``(T, 24)``.

    Grows with the box height (a fixed share of it), for small people (a pixel floor that rises as the
    box shrinks below ``kp_ref_box_px``), with the occluded share of the person, and for occluded joints.
    """
    h = np.maximum(bbox[:, 3] - bbox[:, 1], 1.0)
    base = preset.kp_rel * h + preset.kp_floor_px * np.maximum(1.0, preset.kp_ref_box_px / h)
    base = base * (1.0 + preset.kp_vis_gain * (1.0 - np.clip(visible_fraction, 0.0, 1.0)))
    return base[:, None] * np.where(joint_visible, 1.0, preset.kp_occluded_gain)


def simulate_keypoints(rng: np.random.Generator, joints_2d: np.ndarray, joint_visible: np.ndarray,
                       bbox: np.ndarray, visible_fraction: np.ndarray, width: int, height: int,
                       preset: NoisePreset) -> np.ndarray:
    """Noisy keypoints ``(T, 24, 3)`` (x, y, confidence) from ground-truth ``joints_2d (T, 24, 2)``.

    A dropped joint (behind the camera, outside the image, or occluded and lost) has confidence 0 and
    coordinates (0, 0): the observation format holds finite values only.
    """
    T, J = joints_2d.shape[:2]
    sigma = keypoint_sigma(bbox, visible_fraction, joint_visible, preset)
    noise = rng.standard_normal((T, J, 2)) * sigma[..., None]
    box_w = np.maximum(bbox[:, 2] - bbox[:, 0], 1.0)[:, None]
    box_h = np.maximum(bbox[:, 3] - bbox[:, 1], 1.0)[:, None]
    outlier = rng.random((T, J)) < preset.kp_outlier_p
    jump = rng.uniform(-0.5, 0.5, (T, J, 2)) * np.stack([box_w, box_h], axis=-1)
    xy = joints_2d + np.where(outlier[..., None], jump, noise)
    # The detector's belief: lower where the noise is larger (small, occluded people) and where this
    # draw went far (heatmaps spread out when they are wrong), with its own scatter; outliers it half notices.
    rel = sigma / box_h
    z2 = np.sum((noise / np.maximum(sigma, 1e-9)[..., None]) ** 2, axis=-1)
    conf = np.exp(-8.0 * rel - 0.25 * z2) * np.exp(0.15 * rng.standard_normal((T, J)))
    conf = np.where(outlier, conf * rng.uniform(0.2, 0.6, (T, J)), conf)
    conf = np.clip(conf, 0.02, 1.0)
    finite = np.all(np.isfinite(joints_2d), axis=-1)
    inside = finite & (joints_2d[..., 0] >= -0.5) & (joints_2d[..., 0] <= width - 0.5) \
        & (joints_2d[..., 1] >= -0.5) & (joints_2d[..., 1] <= height - 0.5)
    lost = ~joint_visible & (rng.random((T, J)) < preset.kp_drop_occluded_p)
    dropped = ~inside | lost
    out = np.concatenate([np.where(dropped[..., None], 0.0, xy), np.where(dropped, 0.0, conf)[..., None]], axis=-1)
    return out
