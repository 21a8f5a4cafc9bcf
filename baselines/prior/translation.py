"""The global-translation network of the motion prior: local motion → root velocity, height, contacts.

PACE (§3.1) initialises the root trajectory from the local motion with a network like NeMF's: here a
1D convolution over time (kernel 15, replicate padding, residual LayerNorm + ReLU blocks) from
per-frame features of the local motion to the root velocity, the root height and contact logits of
:data:`~baselines.prior.data.CONTACT_JOINTS`. Every feature is expressed in the frame's *heading
frame* (the world rotated by the root's yaw about +Z) and the velocity is predicted there and rotated
back by that yaw in :func:`translate`, so the trajectory turns exactly with the body: the network is
equivariant to a rotation about +Z by construction. The trajectory is ``start + cumsum(velocity)``
(an exclusive sum: frame 0 is ``start``), never a Python loop over frames.

Recommended training (found with short scratch runs on the windows of 300 builtin ``train`` clips,
held-out ``test``-split windows; the figures themselves are printed by ``benchmarks/prior.py``):
``channels=64, layers=4, kernel=15``, Adam lr 2e-3 with a cosine decay to 0, batch 32 windows,
2000 steps or more. The number of steps matters more than the
width: 800 steps leave side steps and jumps badly under-fitted while walks are already fine.
Cache :func:`local_motion_features` of the training windows (``features=``): they cost as much as the
network's forward pass.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from baselines.prior.data import (
    CONTACT_JOINTS,
    FOOT_CONTACTS,
    FPS,
    WindowSet,
    heading_yaw,
    rot_z,
)
from hcm.conventions import NUM_BODY_JOINTS, NUM_JOINTS
from hcm.torch_geometry import forward_kinematics, matrix_to_rot6d, rotation_vee
from hcm.torch_index import take

#: Features per frame: root tilt (6D, heading removed), local rotations (23 x 6D), root angular
#: velocity (3), local angular velocities (23 x 3), root-relative joints 1..23 (23 x 3) and their
#: velocities (23 x 3), and the "planted foot" velocity (3, see :func:`local_motion_features`).
N_FEATURES: int = 6 + NUM_BODY_JOINTS * 6 + 3 + NUM_BODY_JOINTS * 3 + 2 * (NUM_JOINTS - 1) * 3 + 3
#: HCM-24 ankles and feet (balls): the joints a body usually stands on.
_FOOT_JOINTS = (7, 8, 10, 11)
#: Softness (m) of the choice of the lowest foot joint.
_PLANT_SOFTNESS = 0.01
# Fixed feature scales so that every group is of order one (m/s and rad/s otherwise dominate).
_LIN_VEL_SCALE = 0.2
_ANG_VEL_SCALE = 0.1
#: Windows that walk less than this (m, pelvis path in xy) are left out of ``root_err_share``.
MIN_WALK = 0.5


def _next(x: Tensor) -> Tensor:
    """``x`` shifted one frame back along dim 1 (the last frame repeated): ``x[:, t + 1]``."""
    return torch.cat([x[:, 1:], x[:, -1:]], dim=1)


def _repeat_last_diff(d: Tensor) -> Tensor:
    """Forward differences ``d (N, W, ...)`` with the (undefined) last one replaced by the one before."""
    return torch.cat([d[:, :-1], d[:, -2:-1]], dim=1)


def _forward_diff(x: Tensor) -> Tensor:
    """Forward difference along dim 1, the last difference repeated so the length stays W."""
    d = x[:, 1:] - x[:, :-1]
    return torch.cat([d, d[:, -1:]], dim=1)


def _per_window(rest_joints, like: Tensor) -> Tensor:
    """Rest skeletons ``(N, 24, 3)`` on ``like``'s device and dtype from one ``(24, 3)`` or ``(N, 24, 3)``."""
    rest = torch.as_tensor(rest_joints, dtype=like.dtype, device=like.device)
    n = like.shape[0]
    if rest.shape == (NUM_JOINTS, 3):
        return rest.expand(n, NUM_JOINTS, 3)
    if rest.shape != (n, NUM_JOINTS, 3):
        raise ValueError(f"rest_joints: expected (24, 3) or ({n}, 24, 3), got {tuple(rest.shape)}")
    return rest


def _heading(root_orient: Tensor, rest_joints: Tensor) -> tuple[Tensor, Tensor]:
    """Yaw ``(N, W)`` and heading rotations ``(N, W, 3, 3)`` of the root, relative to each window's rest
    facing (left hip − right hip, × up: as ``data.rest_axes``, computed on the tensors' device);
    ``rest_joints`` ``(24, 3)`` or one per window ``(N, 24, 3)``."""
    rest = _per_window(rest_joints, root_orient)
    left = rest[:, 1, :2] - rest[:, 2, :2]
    left = left / torch.linalg.norm(left, dim=-1, keepdim=True)
    forward = torch.stack([left[:, 1], -left[:, 0], torch.zeros_like(left[:, 0])], dim=-1)  # left × up
    yaw = heading_yaw(root_orient, rest_forward=forward[:, None])
    return yaw, rot_z(yaw)


def _check(root_orient: Tensor, local_rot: Tensor) -> None:
    if root_orient.ndim != 4 or root_orient.shape[2:] != (3, 3):
        raise ValueError(f"root_orient: expected (N, W, 3, 3), got {tuple(root_orient.shape)}")
    if local_rot.shape != root_orient.shape[:2] + (NUM_BODY_JOINTS, 3, 3):
        raise ValueError(f"local_rot: expected {tuple(root_orient.shape[:2]) + (NUM_BODY_JOINTS, 3, 3)}, "
                         f"got {tuple(local_rot.shape)}")
    if root_orient.shape[1] < 2:
        raise ValueError(f"windows need at least 2 frames, got {root_orient.shape[1]}")


def local_motion_features(root_orient: Tensor, local_rot: Tensor, rest_joints: Tensor, *,
                          fps: float = FPS) -> Tensor:
    """Per-frame features ``(N, W, N_FEATURES)`` of the local motion, each in its frame's heading frame.

    Args:
        root_orient: ``(N, W, 3, 3)`` root orientations (any heading; the features do not depend on it).
        local_rot: ``(N, W, 23, 3, 3)`` local joint rotations.
        rest_joints: ``(24, 3)`` rest skeleton for the joint positions, or one per window ``(N, 24, 3)``
            (each body's own: the network then reads its size from the joints).
        fps: frame rate, for velocities in m/s and rad/s.

    Invariant to a rotation of the whole motion about +Z (all features are in the heading frame).
    """
    _check(root_orient, local_rot)
    rest = _per_window(rest_joints, root_orient)
    N, W = root_orient.shape[:2]
    yaw, H = _heading(root_orient, rest)
    Ht = H.transpose(-1, -2)
    tilt = Ht @ root_orient  # (N, W, 3, 3): the root with its heading removed
    # Root angular velocity (world) expressed in the heading frame; local ones in the parent frame.
    w_root = rotation_vee(_next(root_orient) @ root_orient.transpose(-1, -2))
    w_root = (Ht @ w_root[..., None])[..., 0] * fps
    w_local = rotation_vee(local_rot.transpose(-1, -2) @ _next(local_rot)) * fps
    # Joints relative to the pelvis in the heading frame (pelvis at the origin).
    joints, _ = forward_kinematics(rest[:, None], tilt, local_rot, -rest[:, None, 0].expand(N, W, 3))
    rel = joints[:, :, 1:]
    # Velocity of those joints relative to the pelvis, in the heading frame of frame t:
    # H_t^T (H_{t+1} rel_{t+1} - H_t rel_t) = R_z(yaw_{t+1} - yaw_t) rel_{t+1} - rel_t.
    dyaw = _next(yaw) - yaw
    rel_vel = (rot_z(dyaw)[:, :, None] @ _next(rel)[..., None])[..., 0] - rel
    # Forward differences: the last frame has none of its own and repeats the one before.
    rel_vel, w_root, w_local = (_repeat_last_diff(x) for x in (rel_vel, w_root, w_local))
    # A planted foot stands still, so the pelvis moves at minus its pelvis-relative velocity: that
    # velocity of the lowest foot joint (a soft minimum over height) is a feature the convolutions
    # could only build from a product of contact and velocity otherwise.
    feet = torch.as_tensor([j - 1 for j in _FOOT_JOINTS], device=rel.device)
    weight = torch.softmax(-take(rel, feet, 2)[..., 2] / _PLANT_SOFTNESS, dim=-1)
    plant = -(weight[..., None] * take(rel_vel, feet, 2)).sum(-2)
    feats = [matrix_to_rot6d(tilt), matrix_to_rot6d(local_rot).reshape(N, W, -1),
             w_root * _ANG_VEL_SCALE, w_local.reshape(N, W, -1) * _ANG_VEL_SCALE,
             rel.reshape(N, W, -1), rel_vel.reshape(N, W, -1) * (fps * _LIN_VEL_SCALE),
             plant * (fps * _LIN_VEL_SCALE)]
    return torch.cat(feats, dim=-1)


class _Block(nn.Module):
    """Conv1d (same length, replicate padding) → LayerNorm over channels → ReLU, plus the input."""

    def __init__(self, channels: int, kernel: int):
        super().__init__()
        self.pad = (kernel // 2, kernel - 1 - kernel // 2)  # keeps the length for odd and even kernels
        self.conv = nn.Conv1d(channels, channels, kernel)
        self.norm = nn.LayerNorm(channels)

    def forward(self, x: Tensor) -> Tensor:  # x (N, C, W)
        y = self.conv(F.pad(x, self.pad, mode="replicate"))
        y = self.norm(y.transpose(1, 2)).transpose(1, 2)
        return x + F.relu(y)


class TranslationNet(nn.Module):
    """Fully convolutional (over time) map from local-motion features to root motion and contacts.

    ``forward(features (N, W, F))`` → ``(velocity (N, W, 3), height (N, W), contact_logits (N, W, 8))``;
    ``velocity`` is in each frame's heading frame, m/frame (:func:`translate` rotates it to the world);
    ``height`` is the root translation's z (m). Works for any window length W ≥ 2.

    Args:
        channels, layers, kernel: width, number of residual blocks and temporal kernel size.
        generator: source of the initial weights (default: a generator seeded with 0), so the same
            generator state gives the same network and nothing reads torch's global RNG.
    """

    def __init__(self, *, channels: int = 256, layers: int = 4, kernel: int = 15,
                 generator: torch.Generator | None = None):
        super().__init__()
        if channels < 1 or layers < 0 or kernel < 1:
            raise ValueError(f"TranslationNet: channels >= 1, layers >= 0, kernel >= 1; got {channels}, {layers}, {kernel}")
        self.config = {"channels": int(channels), "layers": int(layers), "kernel": int(kernel)}
        self.inp = nn.Conv1d(N_FEATURES, channels, 1)
        self.blocks = nn.ModuleList(_Block(channels, kernel) for _ in range(layers))
        self.head = nn.Conv1d(channels, 3 + 1 + len(CONTACT_JOINTS), 1)
        self.reset_parameters(generator if generator is not None else torch.Generator().manual_seed(0))

    @torch.no_grad()
    def reset_parameters(self, generator: torch.Generator) -> None:
        """PyTorch's default Conv1d init (Kaiming uniform, a = sqrt(5)), drawn from ``generator``."""
        for m in self.modules():
            if isinstance(m, nn.Conv1d):
                nn.init.kaiming_uniform_(m.weight, a=math.sqrt(5), generator=generator)
                bound = 1.0 / math.sqrt(m.weight.shape[1] * m.weight.shape[2])
                nn.init.uniform_(m.bias, -bound, bound, generator=generator)
            elif isinstance(m, nn.LayerNorm):
                nn.init.ones_(m.weight)
                nn.init.zeros_(m.bias)
        # Start near a standing body: zero velocity, a typical pelvis height, no contact bias.
        self.head.weight.mul_(0.1)
        self.head.bias.zero_()
        self.head.bias[3] = 0.9

    def forward(self, features: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        if features.ndim != 3 or features.shape[-1] != N_FEATURES:
            raise ValueError(f"features: expected (N, W, {N_FEATURES}), got {tuple(features.shape)}")
        x = self.inp(features.transpose(1, 2))
        for block in self.blocks:
            x = block(x)
        out = self.head(x).transpose(1, 2)  # (N, W, 12)
        return out[..., :3] / FPS, out[..., 3], out[..., 4:]


def _exclusive_cumsum(v: Tensor) -> Tensor:
    """``out[:, t] = sum_{s < t} v[:, s]`` along dim 1."""
    return torch.cat([torch.zeros_like(v[:, :1]), torch.cumsum(v[:, :-1], dim=1)], dim=1)


def translate(net: TranslationNet, root_orient: Tensor, local_rot: Tensor, rest_joints: Tensor, *,
              start: Tensor | None = None, features: Tensor | None = None) -> dict[str, Tensor]:
    """The root trajectory the network gives the local motion (batched, differentiable).

    Args:
        root_orient: ``(N, W, 3, 3)``; local_rot: ``(N, W, 23, 3, 3)``; rest_joints: ``(24, 3)``, or
            ``(N, 24, 3)``: each window's body.
        start: ``(N, 3)`` root translation of frame 0; default ``(-rest0_x, -rest0_y, height[0])``,
            i.e. the first pelvis at x = y = 0 as in the canonical windows.
        features: :func:`local_motion_features` of this motion when already computed (a trainer
            caches them: they cost as much as the network's forward pass).

    Returns:
        ``velocity (N, W, 3)`` world (z-up) m/frame, ``height (N, W)``, ``contacts (N, W, 8)``
        probabilities and ``transl (N, W, 3)``: xy = start + exclusive cumsum of the velocity, z = height.
    """
    rest = _per_window(rest_joints, root_orient)
    feats = local_motion_features(root_orient, local_rot, rest) if features is None else features
    v_head, height, logits = net(feats)
    _, H = _heading(root_orient, rest)
    velocity = (H @ v_head[..., None])[..., 0]
    if start is None:
        start_xy = -rest[:, 0, :2]
    else:
        if start.shape != (root_orient.shape[0], 3):
            raise ValueError(f"start: expected ({root_orient.shape[0]}, 3), got {tuple(start.shape)}")
        start_xy = start[:, :2]
    xy = start_xy[:, None] + _exclusive_cumsum(velocity[..., :2])
    return {"velocity": velocity, "height": height, "contacts": torch.sigmoid(logits),
            "logits": logits, "transl": torch.cat([xy, height[..., None]], dim=-1)}


def _targets(windows: WindowSet) -> tuple[Tensor, Tensor]:
    """Ground-truth velocity in each frame's heading frame ``(N, W, 3)`` (m/frame) and height ``(N, W)``."""
    _, H = _heading(windows.root_orient, windows.bodies())
    v = _forward_diff(windows.transl)
    return (H.transpose(-1, -2) @ v[..., None])[..., 0], windows.transl[..., 2]


def translation_loss(net: TranslationNet, windows: WindowSet, *,
                     features: Tensor | None = None) -> tuple[Tensor, dict[str, float]]:
    """Training loss: L1 on the heading-frame velocity (m/s) and the height (m), BCE on the contacts,
    and L1 on the accumulated xy trajectory (m, from the true start), which is what drift measures.

    ``features``: the windows' :func:`local_motion_features`, when cached. Returns the scalar loss and
    its parts as floats (``velocity``, ``height``, ``contact``, ``traj``).
    """
    out = translate(net, windows.root_orient, windows.local_rot, windows.bodies(), start=windows.transl[:, 0],
                    features=features)
    v_gt, h_gt = _targets(windows)
    _, H = _heading(windows.root_orient, windows.bodies())
    v_head = (H.transpose(-1, -2) @ out["velocity"][..., None])[..., 0]
    parts = {
        "velocity": (v_head - v_gt).abs().mean() * FPS,
        "height": (out["height"] - h_gt).abs().mean(),
        "contact": F.binary_cross_entropy_with_logits(out["logits"], windows.contacts),
        "traj": (out["transl"][..., :2] - windows.transl[..., :2]).abs().mean(),
    }
    loss = parts["velocity"] + parts["height"] + parts["contact"] + parts["traj"]
    return loss, {k: float(v.detach()) for k, v in parts.items()}


@torch.no_grad()
def root_drift(xy_pred: Tensor, transl: Tensor, *, min_walk: float = MIN_WALK) -> tuple[Tensor, Tensor]:
    """Per window walking at least ``min_walk`` m: |predicted − true root xy at the last frame| / distance
    walked, and the predicted path length / the true one. ``xy_pred (N, W, 2)``, ``transl (N, W, 3)`` →
    two ``(n_walking,)`` tensors."""
    walked = torch.linalg.norm(transl[:, 1:, :2] - transl[:, :-1, :2], dim=-1).sum(1)
    keep = walked >= min_walk
    end_err = torch.linalg.norm(xy_pred[:, -1] - transl[:, -1, :2], dim=-1)
    path = torch.linalg.norm(xy_pred[:, 1:] - xy_pred[:, :-1], dim=-1).sum(1)
    return end_err[keep] / walked[keep], path[keep] / walked[keep]


def translation_metrics(net: TranslationNet, windows: WindowSet, *, batch: int = 256) -> dict[str, float]:
    """Held-out figures of the network on ``windows``.

    Returns:
        ``root_err_share``: mean over windows walking ≥ :data:`MIN_WALK` m (pelvis xy path) of
        |predicted − true root xy at the last frame| / distance walked (NaN when none walks that far);
        ``n_walking``: how many windows that mean covers; ``contact_f1``: F1 of p > 0.5 against the
        labels on the ankles and feet (all frames pooled); ``height_mae_mm``: mean |height error|;
        ``walk_ratio``: mean over the same windows of the predicted pelvis xy path length over the true one
        (below 1: the network walks short).
    """
    was_training = net.training
    net.eval()
    shares, ratios, tp, fp, fn, h_err, n_h = [], [], 0.0, 0.0, 0.0, 0.0, 0
    try:
        with torch.no_grad():  # evaluation: no graph, and no float() of a tensor that requires grad
            for i in range(0, len(windows), batch):
                w = windows.subset(slice(i, i + batch))
                out = translate(net, w.root_orient, w.local_rot, w.bodies(), start=w.transl[:, 0])
                share, ratio = root_drift(out["transl"][..., :2], w.transl)
                shares.append(share)
                ratios.append(ratio)
                pred = out["contacts"][..., list(FOOT_CONTACTS)] > 0.5
                gt = w.contacts[..., list(FOOT_CONTACTS)] > 0.5
                tp += float((pred & gt).sum())
                fp += float((pred & ~gt).sum())
                fn += float((~pred & gt).sum())
                h_err += float((out["height"] - w.transl[..., 2]).abs().sum())
                n_h += out["height"].numel()
    finally:
        net.train(was_training)
    share = torch.cat(shares) if shares else torch.zeros(0)
    ratio = torch.cat(ratios) if ratios else torch.zeros(0)
    denom = 2 * tp + fp + fn
    return {
        "root_err_share": float(share.mean()) if share.numel() else float("nan"),
        "n_walking": int(share.numel()),
        "contact_f1": 2 * tp / denom if denom > 0 else float("nan"),
        "height_mae_mm": 1000.0 * h_err / max(n_h, 1),
        "walk_ratio": float(ratio.mean()) if ratio.numel() else float("nan"),
    }
