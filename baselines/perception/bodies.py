"""Simulated per-frame 3D bodies (HybrIK-like) in the camera frame."""

from __future__ import annotations

import numpy as np

from baselines.perception.noise import NoisePreset
from hcm.geometry import axis_angle_to_matrix, matrix_to_axis_angle


def ar1_noise(rng: np.random.Generator, shape: tuple[int, ...], std: float, rho: float) -> np.ndarray:
    """Temporally correlated noise ``(T, ...)`` along axis 0: stationary AR(1) with std ``std``."""
    e = rng.standard_normal(shape)
    out = np.empty(shape)
    if shape[0] == 0:
        return out
    out[0] = e[0]
    a = np.sqrt(max(0.0, 1.0 - rho * rho))
    for t in range(1, shape[0]):
        out[t] = rho * out[t - 1] + a * e[t]
    return std * out


def to_camera_frame(global_orient: np.ndarray, transl: np.ndarray, rest_pelvis: np.ndarray,
                    R_cw: np.ndarray, t_cw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World body root ``global_orient (T, 3)``, ``transl (T, 3)`` → camera frame (axis-angle, translation).

    The pelvis lands at ``rest_pelvis (3,) + transl`` (hcm.body), so the camera-frame translation is
    ``R_cw @ (rest_pelvis + transl) + t_cw - rest_pelvis``; the orientation is ``R_cw @ R_world``.
    """
    R = R_cw @ axis_angle_to_matrix(global_orient)
    pelvis = np.einsum("tij,tj->ti", R_cw, rest_pelvis + transl) + t_cw
    return matrix_to_axis_angle(R), pelvis - rest_pelvis


def simulate_bodies(rng: np.random.Generator, *, global_orient: np.ndarray, body_pose: np.ndarray,
                    transl: np.ndarray, phenotype: np.ndarray, rest_pelvis: np.ndarray, R_cw: np.ndarray,
                    t_cw: np.ndarray, visible_fraction: np.ndarray, preset: NoisePreset) -> dict[str, np.ndarray]:
    """Camera-frame estimates over one person's frames (T): ``cam_global_orient (T, 3)``,
    ``body_pose (T, 23, 3)``, ``cam_transl (T, 3)``, ``phenotype (T, 6)``.

    Errors: local pose and root orientation, each low-pass (AR(1)) plus per-frame, larger when the
    person is occluded; depth scaled along the viewing ray (the 2D position stays), with a std
    proportional to the depth; a per-track shape offset plus per-frame jitter.
    """
    T = len(transl)
    gain = (1.0 + preset.body_occlusion_gain * (1.0 - np.clip(visible_fraction, 0.0, 1.0)))[:, None, None]
    pose_err = ar1_noise(rng, (T, 23, 3), preset.pose_lowpass, preset.pose_rho) \
        + preset.pose_white * rng.standard_normal((T, 23, 3))
    pose = matrix_to_axis_angle(axis_angle_to_matrix(body_pose) @ axis_angle_to_matrix(gain * pose_err))
    cam_go, cam_tr = to_camera_frame(global_orient, transl, rest_pelvis, R_cw, t_cw)
    root_err = ar1_noise(rng, (T, 3), preset.root_lowpass, preset.pose_rho) \
        + preset.root_white * rng.standard_normal((T, 3))
    cam_go = matrix_to_axis_angle(axis_angle_to_matrix(gain[:, 0] * root_err) @ axis_angle_to_matrix(cam_go))
    pelvis = cam_tr + rest_pelvis
    depth_err = ar1_noise(rng, (T,), preset.depth_rel, preset.depth_rho)
    pelvis = pelvis * np.clip(1.0 + depth_err, 0.2, None)[:, None]
    shape = phenotype[None] + preset.shape_std * rng.standard_normal(6) \
        + preset.shape_white * rng.standard_normal((T, 6))
    return {"cam_global_orient": cam_go, "body_pose": pose, "cam_transl": pelvis - rest_pelvis,
            "phenotype": np.clip(shape, 0.0, 1.0)}
