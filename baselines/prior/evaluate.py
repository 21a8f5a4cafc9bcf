"""Measurements of a motion prior (issue 6): round trip, latent fitting, samples against the data.

``prior`` is anything with the methods of :class:`baselines.prior.api.MotionPrior`:
``encode(root_orient, local_rot)`` → ``mu_root``/``mu_local`` ``(N, L)``, ``decode(z_root, z_local, t)``
→ ``root_orient``, ``local_rot``, ``contacts`` for frame times ``t`` in [0, 1] (frame i of a W-frame
window at ``i / (W - 1)``), ``translate(root_orient, local_rot)`` → ``transl``, and ``rest_joints``
``(24, 3)``. Every error is in millimetres over the 24 HCM-24 joints, with the *ground-truth* root
translation, on the windows' own rest skeleton (the prior models rotations; translation is the
translation network's job and is measured by ``translation.translation_metrics``).
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor

from baselines.prior.data import (
    CONTACT_JOINTS,
    WINDOW,
    WindowSet,
    at_fps,
    windows_from_starts,
)
from hcm.errors import HCMInputError
from hcm.motion.core import Motion
from hcm.torch_geometry import forward_kinematics

from .vae import frame_times

#: Windows per batch in the functions below (bounds memory; results do not depend on it).
BATCH = 64


def _device(prior) -> torch.device:
    return torch.as_tensor(prior.rest_joints).device


def _decode_joints(prior, z_root: Tensor, z_local: Tensor, w: WindowSet) -> Tensor:
    """Joints ``(n, W, 24, 3)`` of the decoded rotations with the windows' true root translation."""
    W = w.root_orient.shape[1]
    dec = prior.decode(z_root, z_local, frame_times(W, device=z_root.device, dtype=z_root.dtype))
    joints, _ = forward_kinematics(w.rest_joints, dec["root_orient"], dec["local_rot"], w.transl)
    return joints


def _mpjpe_mm(joints: Tensor, target: Tensor, real: Tensor | None = None) -> Tensor:
    """``(n,)`` mean joint error (mm) of each window over its real frames ``real (n, W)`` (all if None)."""
    err = torch.linalg.norm(joints - target, dim=-1).mean(dim=2)  # (n, W)
    if real is None:
        return err.mean(dim=1) * 1000.0
    m = real.to(err.dtype)
    return (err * m).sum(dim=1) / m.sum(dim=1) * 1000.0


def _real(w: WindowSet) -> Tensor | None:
    return None if w.lengths is None else w.valid()


def roundtrip_mpjpe(prior, windows: WindowSet) -> Tensor:
    """``(N,)`` MPJPE (mm) of encode (the mean latents) → decode of all frames → FK against ``windows.joints``,
    over each window's real frames (a short clip's window is padded by holding its last frame)."""
    out = []
    dev = _device(prior)
    with torch.no_grad():
        for i in range(0, len(windows), BATCH):
            w = windows.subset(slice(i, i + BATCH)).to(dev)
            lat = prior.encode(w.root_orient, w.local_rot)
            out.append(_mpjpe_mm(_decode_joints(prior, lat["mu_root"], lat["mu_local"], w), w.joints, _real(w)).cpu())
    return torch.cat(out) if out else torch.zeros(0)


def latent_fit_mpjpe(prior, windows: WindowSet, *, steps: int = 300, lr: float = 0.05) -> Tensor:
    """``(N,)`` MPJPE (mm) after fitting the latents to each window's joints, from the encoder's mean.

    Adam on ``(z_root, z_local)`` for ``steps`` steps minimising the MPJPE (each window's own term;
    Adam is element-wise, so the windows of a batch are fitted independently). The prior's weights
    are not changed. Returns the error at the last step. The default ``lr`` suits latents of about
    unit spread (a KL-regularised encoder); of 0.02, 0.05 and 0.1 tried on an early trained prior,
    the larger two fitted better in 300 steps.
    """
    if int(steps) != steps or steps < 0:
        raise HCMInputError(f"latent_fit_mpjpe: steps must be an integer >= 0, got {steps!r}")
    out = []
    dev = _device(prior)
    for i in range(0, len(windows), BATCH):
        w = windows.subset(slice(i, i + BATCH)).to(dev)
        with torch.no_grad():
            lat = prior.encode(w.root_orient, w.local_rot)
        z = [lat["mu_root"].detach().clone().requires_grad_(True), lat["mu_local"].detach().clone().requires_grad_(True)]
        opt = torch.optim.Adam(z, lr=lr)
        for _ in range(int(steps)):
            loss = _mpjpe_mm(_decode_joints(prior, z[0], z[1], w), w.joints, _real(w)).sum() / 1000.0
            grads = torch.autograd.grad(loss, z)  # leaves the prior's .grad untouched
            for zi, g in zip(z, grads):
                zi.grad = g
            opt.step()
        with torch.no_grad():
            out.append(_mpjpe_mm(_decode_joints(prior, z[0], z[1], w), w.joints, _real(w)).cpu())
    return torch.cat(out) if out else torch.zeros(0)


def _sliding_mm(joints: Tensor, contacts: Tensor) -> tuple[float, int]:
    """Summed horizontal motion (mm) of contact joints between consecutive frames both in contact,
    and how many such (joint, frame) pairs; ``joints (N, W, 24, 3)``, ``contacts (N, W, 8)`` bool."""
    xy = joints[:, :, list(CONTACT_JOINTS), :2]
    step = torch.linalg.norm(xy[:, 1:] - xy[:, :-1], dim=-1)  # (N, W-1, 8)
    both = contacts[:, 1:] & contacts[:, :-1]
    return float(step[both].sum()) * 1000.0, int(both.sum())


def _limit_violations(root_orient: Tensor, local_rot: Tensor, transl: Tensor, rest_joints: Tensor) -> tuple[int, int, int]:
    """Frames and windows breaking a joint-angle limit of ``hcm.motion.procedural.checks.LIMITS_DEG``:
    ``(bad frames, bad windows, frames)``."""
    from hcm.geometry import matrix_to_axis_angle
    from hcm.motion.procedural.checks import LIMITS_DEG, forward, joint_angles
    from hcm.motion.procedural.skeleton import make_skeleton

    skel = make_skeleton(rest_joints.detach().cpu().double().numpy())
    go = matrix_to_axis_angle(root_orient.detach().cpu().double().numpy())
    bp = matrix_to_axis_angle(local_rot.detach().cpu().double().numpy())
    tr = transl.detach().cpu().double().numpy()
    bad_frames = bad_windows = frames = 0
    for n in range(go.shape[0]):
        m = Motion(id="prior/evaluate", source="prior", fps=30.0, split="test", global_orient=go[n],
                   body_pose=bp[n], transl=tr[n])
        joints, R = forward(skel, m)
        ang = joint_angles(skel, joints, R, m)
        bad = np.zeros(go.shape[1], dtype=bool)
        for k, (lo, hi) in LIMITS_DEG.items():
            bad |= np.any((ang[k] < lo) | (ang[k] > hi), axis=-1)
        bad_frames += int(bad.sum())
        bad_windows += int(bad.any())
        frames += go.shape[1]
    return bad_frames, bad_windows, frames


def _stats(root_orient, local_rot, transl, contacts, rest_joints) -> dict[str, float]:
    joints, _ = forward_kinematics(rest_joints, root_orient, local_rot, transl)
    slide, pairs = _sliding_mm(joints, contacts)
    bad_f, bad_w, frames = _limit_violations(root_orient, local_rot, transl, rest_joints)
    return {"slide_sum_mm": slide, "pairs": pairs, "contacts": int(contacts.sum()), "cells": contacts.numel(),
            "bad_frames": bad_f, "bad_windows": bad_w, "frames": frames, "windows": root_orient.shape[0]}


def _merge(parts: list[dict[str, float]]) -> dict[str, float]:
    tot = {k: sum(p[k] for p in parts) for k in parts[0]} if parts else {}
    if not tot or tot["windows"] == 0:
        return {"foot_sliding_mm": float("nan"), "contact_share": float("nan"),
                "limit_violation_frames": float("nan"), "limit_violation_windows": float("nan")}
    return {
        "foot_sliding_mm": tot["slide_sum_mm"] / tot["pairs"] if tot["pairs"] else float("nan"),
        "contact_share": tot["contacts"] / tot["cells"],
        "limit_violation_frames": tot["bad_frames"] / tot["frames"],
        "limit_violation_windows": tot["bad_windows"] / tot["windows"],
    }


STATS_DOC = """Figures of :func:`sample_stats` and :func:`data_stats`:
``foot_sliding_mm``: mean horizontal motion (mm/frame) of the 8 contact joints between consecutive
frames both in contact; ``contact_share``: share of (frame, contact joint) cells in contact;
``limit_violation_frames`` / ``_windows``: share of frames / windows with any joint angle outside
``hcm.motion.procedural.checks.LIMITS_DEG`` (normal human ranges of motion)."""


def sample_stats(prior, n: int, *, generator: torch.Generator) -> dict[str, float]:
    """Plausibility of ``n`` windows decoded from ``z ~ N(0, I)`` (both latents, noise from ``generator``).

    Contacts are the decoder's (p > 0.5); the root trajectory is ``prior.translate``'s. See
    :data:`STATS_DOC` for the figures.
    """
    if int(n) != n or n < 1:
        raise HCMInputError(f"sample_stats: n must be an integer >= 1, got {n!r}")
    dev = _device(prior)
    rest = torch.as_tensor(prior.rest_joints)
    with torch.no_grad():
        eye = torch.eye(3, device=dev)
        probe = prior.encode(eye.expand(1, WINDOW, 3, 3), eye.expand(1, WINDOW, 23, 3, 3))
        L = probe["mu_root"].shape[-1], probe["mu_local"].shape[-1]
        z_root = torch.randn((int(n), L[0]), generator=generator).to(dev)
        z_local = torch.randn((int(n), L[1]), generator=generator).to(dev)
        parts = []
        t = frame_times(WINDOW, device=dev)
        for i in range(0, int(n), BATCH):
            dec = prior.decode(z_root[i:i + BATCH], z_local[i:i + BATCH], t)
            tr = prior.translate(dec["root_orient"], dec["local_rot"])["transl"]
            parts.append(_stats(dec["root_orient"], dec["local_rot"], tr, dec["contacts"] > 0.5, rest))
    return _merge(parts)


def data_stats(windows: WindowSet) -> dict[str, float]:
    """The figures of :func:`sample_stats` on the windows themselves (their labels and translation)."""
    parts = []
    for i in range(0, len(windows), BATCH):
        w = windows.subset(slice(i, i + BATCH))
        parts.append(_stats(w.root_orient, w.local_rot, w.transl, w.contacts > 0.5, w.rest_joints))
    return _merge(parts)


def evaluation_windows(motion: Motion, *, rest_joints) -> WindowSet:
    """Windows covering a whole clip of any split, at 30 fps: frames 0, W, 2W, … and a last window
    ending at the clip's last frame (overlapping the one before it unless the length is a multiple of W).
    A clip shorter than one window (128 frames) is one window of its frames, padded by holding its last
    frame (``lengths`` says how many are real), as PACE pads a short track.

    Raises:
        HCMInputError: the clip has fewer than 2 frames at 30 fps.
    """
    m = at_fps(motion)
    if m.n_frames < 2:
        raise HCMInputError(f"motion {motion.id}: {m.n_frames} frame(s) at 30 fps; the prior needs at least 2")
    if m.n_frames < WINDOW:
        return windows_from_starts([m], [[0]], rest_joints=rest_joints)
    starts = list(range(0, m.n_frames - WINDOW + 1, WINDOW))
    if starts[-1] != m.n_frames - WINDOW:
        starts.append(m.n_frames - WINDOW)
    return windows_from_starts([m], [starts], rest_joints=rest_joints)
