"""The GLAMR-style camera: every frame's camera from the people it sees, without SLAM (pure numpy).

GLAMR (Yuan et al., CVPR 2022) has no camera input: it predicts each person's world trajectory from
the local body motion and obtains the camera of a frame by composing the person-to-camera transform
(the detector's camera-frame body) with the inverse of the person-to-world one. Ours, in two steps:

* **Rotation** (:func:`level_rotations`): gravity in each camera is the mean up-axis of the bodies it
  sees (people stand upright on average), smoothed in time; the camera-to-world rotation is the least
  rotation taking it to +Z. The camera's turn about the vertical (its yaw) is unobservable from one
  frame's bodies: it is taken as constant, and what the camera turns is seen as the people turning
  (GLAMR's trajectory network takes the heading from the body motion; ours has no such network, see
  docs/baselines.md).
* **Position** (:func:`camera_positions`): one linear least-squares problem over every frame's camera
  centre and every track's start on the ground, in which each observed person frame says "the
  camera-frame pelvis carried into the world by the camera lands on the translation network's
  trajectory". People who share frames must agree on the camera there; a weak constant-velocity
  prior carries the camera through frames without anybody.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.ndimage import gaussian_filter1d
from scipy.sparse.linalg import spsolve

from baselines.pace.problem import align_to_up


def level_rotations(n_frames: int, frames: list[np.ndarray], ups: list[np.ndarray], weights: list[np.ndarray], *,
                    sigma_frames: float = 15.0) -> np.ndarray:
    """Camera-to-world rotations ``(T, 3, 3)`` with the world's +Z along gravity, the camera's yaw held.

    ``frames[k] (Tk,)``, ``ups[k] (Tk, 3)`` (track k's body up-axis in the camera frame) and
    ``weights[k] (Tk,)`` (its detection confidence) per track. The weighted mean up-axis of each frame is
    smoothed by a Gaussian of ``sigma_frames`` (normalised, so frames without anybody take their
    neighbours'); frames farther than the Gaussian reaches from anybody take the nearest frame's."""
    num = np.zeros((n_frames, 3))
    den = np.zeros(n_frames)
    for f, u, w in zip(frames, ups, weights):
        np.add.at(num, f, w[:, None] * u)
        np.add.at(den, f, w)
    if not (den > 0).any():
        raise ValueError("level_rotations: no weighted up-axis in any frame")
    num_s = gaussian_filter1d(num, sigma_frames, axis=0, mode="nearest")
    den_s = gaussian_filter1d(den, sigma_frames, axis=0, mode="nearest")
    ok = den_s > 1e-6 * den_s.max()
    idx = np.where(ok)[0]
    near = idx[np.clip(np.searchsorted(idx, np.arange(n_frames)), 0, len(idx) - 1)]
    left = idx[np.clip(np.searchsorted(idx, np.arange(n_frames)) - 1, 0, len(idx) - 1)]
    t = np.arange(n_frames)
    near = np.where(np.abs(left - t) <= np.abs(near - t), left, near)
    u = np.where(ok[:, None], num_s, num_s[near])
    u = u / np.linalg.norm(u, axis=1, keepdims=True)
    return np.stack([align_to_up(x) for x in u])


def camera_positions(n_frames: int, frames: list[np.ndarray], targets: list[np.ndarray],
                     pelvis_world_offset: list[np.ndarray], *, accel_weight: float = 0.1,
                     velocity_weight: float = 0.01, huber_m: float = 0.5, iterations: int = 5) -> tuple[np.ndarray, np.ndarray, dict]:
    """Camera centres ``c (T, 3)`` and track starts ``(K, 2)`` by least squares.

    For track ``k`` at its observed frames ``frames[k] (Tk,)``: ``targets[k] (Tk, 3)`` is the trajectory's
    pelvis relative to the track's start ``(Q_x, Q_y, Z)`` and ``pelvis_world_offset[k] (Tk, 3)`` the
    camera-frame pelvis turned into the world, ``R_wc c_pelvis``. Each gives the rows
    ``c_t − (start_k, 0) = target − offset``. Rows ``accel_weight (c_{t+1} − 2c_t + c_{t−1}) = 0`` (every
    frame) and ``velocity_weight (c_{t+1} − c_t) = 0`` (where frame t or t+1 shows nobody) carry the camera
    through frames nobody is seen in and link tracks that never share a frame; the first track's start is
    the world's origin. Huber reweighting (``huber_m``) on the person rows."""
    K = len(frames)
    n = 3 * n_frames + 2 * K
    rows, cols, vals, rhs, is_data = [], [], [], [], []
    r = 0
    for k, (f, tgt, off) in enumerate(zip(frames, targets, pelvis_world_offset)):
        b = tgt - off                                                      # (Tk, 3)
        for axis in range(3):
            idx = np.arange(len(f))
            rows.append(r + idx)
            cols.append(3 * f + axis)
            vals.append(np.ones(len(f)))
            if axis < 2:
                rows.append(r + idx)
                cols.append(np.full(len(f), 3 * n_frames + 2 * k + axis))
                vals.append(-np.ones(len(f)))
            rhs.append(b[:, axis])
            is_data.append(np.ones(len(f), dtype=bool))
            r += len(f)
    seen = np.zeros(n_frames, dtype=bool)
    for f in frames:
        seen[f] = True
    # Second differences everywhere; first differences only where a frame without anybody is involved,
    # so a camera seen throughout is not pulled towards standing still.
    blind = ~(seen[1:] & seen[:-1])
    for weight, stencil, at in ((accel_weight, (1.0, -2.0, 1.0), np.arange(max(n_frames - 2, 0))),
                                (velocity_weight, (-1.0, 1.0), np.where(blind)[0])):
        if weight <= 0 or len(at) == 0:
            continue
        for axis in range(3):
            for j, coef in enumerate(stencil):
                rows.append(r + np.arange(len(at)))
                cols.append(3 * (at + j) + axis)
                vals.append(np.full(len(at), weight * coef))
            rhs.append(np.zeros(len(at)))
            is_data.append(np.zeros(len(at), dtype=bool))
            r += len(at)
    for axis in range(2):  # the gauge: the first track starts at the origin
        rows.append(np.array([r]))
        cols.append(np.array([3 * n_frames + axis]))
        vals.append(np.array([1.0]))
        rhs.append(np.zeros(1))
        is_data.append(np.zeros(1, dtype=bool))
        r += 1
    A = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(r, n))
    b = np.concatenate(rhs)
    data = np.concatenate(is_data)
    w = np.ones(r)
    for _ in range(max(1, iterations)):
        Aw = sp.diags(w) @ A
        x = spsolve((Aw.T @ Aw).tocsc(), Aw.T @ (w * b))
        res = np.abs(A @ x - b)
        w = np.where(data & (res > huber_m), np.sqrt(huber_m / np.maximum(res, 1e-12)), 1.0)
    resid = (A @ x - b)[data]
    info = {"position_rows": int(data.sum()), "position_residual_median_m": float(np.median(np.abs(resid)))}
    return x[:3 * n_frames].reshape(n_frames, 3), x[3 * n_frames:].reshape(K, 2), info
