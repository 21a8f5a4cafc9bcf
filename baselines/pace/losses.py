"""PACE's energy terms as pure functions of tensors (docs/pace.md has the equations and the weights).

Each term is a *sum* over its residuals, as in the paper's equations (its λ weights are tuned for sums);
the optimiser multiplies by the weights of :class:`~baselines.pace.config.PaceConfig`.
"""

from __future__ import annotations

import torch
from torch import Tensor


def geman_mcclure(sq_residual: Tensor, sigma: float) -> Tensor:
    """Geman-McClure ``ρ(r) = σ² r² / (σ² + r²)`` of squared residual norms ``r² (...)`` (same shape).

    Quadratic for ``r ≪ σ``, saturating at ``σ²`` for ``r ≫ σ``; ``r = σ`` gives ``σ² / 2``.
    """
    s2 = sigma * sigma
    return s2 * sq_residual / (s2 + sq_residual)


def project(points_world: Tensor, R_wc: Tensor, t_wc: Tensor, K: Tensor, *, min_depth: float = 1e-3) -> tuple[Tensor, Tensor]:
    """Pinhole projection (OpenCV, docs/conventions.md) of ``points_world (M, P, 3)`` by cameras
    ``R_wc (M, 3, 3)``, ``t_wc (M, 3)`` (camera-to-world) with ``K (M, 3, 3)`` → ``uv (M, P, 2)``, ``z (M, P)``.

    The depth is floored at ``min_depth`` inside the division, so points behind a camera give a large but
    finite residual (the robust loss saturates on it) instead of a sign flip or an infinity; this is why
    the loss does not use ``hcm.camera.CameraTrajectoryTorch.project``, which gives NaN there."""
    x_cam = torch.einsum("mji,mpj->mpi", R_wc, points_world - t_wc[:, None, :])  # R_wc^T (X - t)
    z = x_cam[..., 2]
    xy = x_cam[..., :2] / z.clamp(min=min_depth)[..., None]
    uv = torch.einsum("mij,mpj->mpi", K[:, :2, :2], xy) + K[:, None, :2, 2]
    return uv, z


def reprojection(uv: Tensor, target: Tensor, weight: Tensor, sigma: float) -> Tensor:
    """``Σ weight · ρ(|uv − target|²)`` over ``(..., 2)`` pixel pairs (E_2D, E_PCL)."""
    return (weight * geman_mcclure(((uv - target) ** 2).sum(-1), sigma)).sum()


def shape_prior(beta: Tensor, beta_init: Tensor) -> Tensor:
    """E_β: ``Σ |β − β̂|²`` over tracks, ``β̂`` the median of the detector's per-frame shapes."""
    return ((beta - beta_init) ** 2).sum()


def pose_prior(local_rot: Tensor, local_obs: Tensor, weight: Tensor) -> Tensor:
    """E_pose: ``Σ weight · |R − R̂|²_F`` of local rotations ``(..., 23, 3, 3)`` against the detector's;
    ``weight (...)`` is zero where the person was not observed."""
    return (weight[..., None] * ((local_rot - local_obs) ** 2).sum((-1, -2))).sum()


def second_difference(x: Tensor, dim: int = 0) -> Tensor:
    """Central second difference ``x[t+1] − 2 x[t] + x[t−1]`` along ``dim`` (length − 2)."""
    n = x.shape[dim]
    return x.narrow(dim, 2, n - 2) - 2.0 * x.narrow(dim, 1, n - 2) + x.narrow(dim, 0, n - 2)


def smoothness(x: Tensor, valid: Tensor) -> Tensor:
    """``Σ |x[t+1] − 2x[t] + x[t−1]|²`` over ``x (T, ...)`` where ``valid (T − 2,)`` (the three frames
    belong to one track)."""
    if x.shape[0] < 3:
        return x.new_zeros(())
    acc = second_difference(x, 0)
    return (valid.reshape((-1,) + (1,) * (acc.ndim - 1)) * acc ** 2).sum()


def vae_prior(z: Tensor, mu: Tensor, sigma: Tensor) -> Tensor:
    """E_VAE: ``−log N(z; μ, σ)`` up to its constant, ``½ Σ ((z − μ)/σ)²``."""
    return 0.5 * (((z - mu) / sigma) ** 2).sum()


def consistency(joints_a: Tensor, joints_b: Tensor) -> Tensor:
    """E_consist: ``Σ |J_a − J_b|²`` over the frames two overlapping windows share."""
    return ((joints_a - joints_b) ** 2).sum()


def contact_velocity(joints: Tensor, contacts: Tensor, valid: Tensor) -> Tensor:
    """E_contact: ``Σ κ_t |J_t − J_{t−1}|²`` over windows ``joints (N, W, C, 3)`` of the contact joints,
    ``contacts (N, W, C)`` probabilities, ``valid (N, W)`` (frames inside the span)."""
    step = ((joints[:, 1:] - joints[:, :-1]) ** 2).sum(-1)               # (N, W-1, C)
    both = (valid[:, 1:] & valid[:, :-1]).to(joints.dtype)[..., None]
    return (both * contacts[:, 1:] * step).sum()


def contact_height(joints: Tensor, contacts: Tensor, valid: Tensor, delta: float) -> Tensor:
    """E_height: ``Σ κ_t max(|z| − δ, 0)`` over the contact joints ``(N, W, C, 3)``: an in-contact joint
    stays within ``δ`` of the ground plane z = 0."""
    gap = torch.relu(joints[..., 2].abs() - delta)
    return (valid.to(joints.dtype)[..., None] * contacts * gap).sum()
