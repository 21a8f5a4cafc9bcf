"""Augmentations of the motion prior's training data (issue 13): coverage the procedural library lacks.

The procedural families keep the spine, neck, collars and wrists nearly still, the root upright, one
body and one speed per parameter set (docs/prior.md, "Missed: CMU 02"). Two kinds of augmentation
widen that, each a named, seeded option of :class:`~baselines.prior.train.TrainConfig`:

- **Physical** (per clip, when the training windows are built; both networks learn from them): the
  clip played faster or slower (:func:`change_speed`), mirrored left-right (:func:`mirror_motion`),
  and the procedural clips planned on bodies of every size (:func:`sample_bodies`, Anny phenotypes from
  ``sample_phenotype``), so the translation network sees each body's own steps and rest skeleton.
  These stay physically consistent: planted feet stay planted.
- **Kinematic** (per training step, the VAE's batch only; :func:`kinematic_augment`): smooth random
  rotations added to the joints the library keeps still and a smooth pitch and roll of the root. They
  move the feet, so the translation network, which learns how feet carry the body, never sees them.

Every random choice comes from the generator or seed passed in; a clip's physical copies depend only on
``(seed, clip index, copy)`` and a step's rotations only on that step's generator, so a resumed training
run draws the same augmentations (``tests/test_prior_augment.py``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace

import numpy as np
import torch
from torch import Tensor

from hcm.conventions import HCM24_JOINT_NAMES, NUM_JOINTS
from hcm.errors import HCMInputError
from hcm.motion.core import Motion

from .data import FPS, WindowSet, at_fps

#: Joints the procedural library keeps nearly still, with the share of ``still_deg`` each may turn.
#: Spine segments and collars get 0.6 (at ``still_deg`` = 25: 15°, inside the spine's 30° limit of
#: ``hcm.motion.procedural.checks.LIMITS_DEG`` with the library's own 0-4°), neck and head 1.0, wrists
#: 1.8 (45°: CMU's wrists reach 36-46°, docs/prior.md).
STILL_JOINTS: dict[str, float] = {
    "spine1": 0.6, "spine2": 0.6, "spine3": 0.6, "neck": 1.0, "head": 1.0,
    "left_collar": 0.6, "right_collar": 0.6, "left_wrist": 1.8, "right_wrist": 1.8,
}

#: HCM-24 joint of the other side for each joint (itself on the midline).
MIRROR_JOINTS: tuple[int, ...] = tuple(
    HCM24_JOINT_NAMES.index(n.replace("left_", "@").replace("right_", "left_").replace("@", "right_"))
    for n in HCM24_JOINT_NAMES)

#: Sines in each smooth rotation curve (besides its constant part).
_N_SINES = 3
#: Lowest frequency (Hz) of those sines.
_F_MIN = 0.05


# ---------------------------------------------------------------- physical: per clip

def mirror_motion(motion: Motion) -> Motion:
    """``motion`` reflected in the plane x = 0 with left and right swapped: the same motion done by the
    other side of the body (the rest facing is −Y and the body's left +X, so x = 0 is its sagittal plane).

    A rotation ``R`` becomes ``M R M`` with ``M = diag(-1, 1, 1)``: an axis-angle ``a`` becomes
    ``(a_x, -a_y, -a_z)``; the root translation's x changes sign (exact for a skeleton symmetric about
    x = 0; Anny's mid rest skeleton is, to 2.3e-6 m at its joints: tested).
    """
    flip = np.array([1.0, -1.0, -1.0])
    perm = list(MIRROR_JOINTS)
    local = np.concatenate([np.zeros((motion.n_frames, 1, 3)), motion.body_pose], axis=1)[:, perm][:, 1:]
    return Motion(id=motion.id, source=motion.source, split=motion.split, fps=motion.fps,
                  global_orient=motion.global_orient * flip, body_pose=local * flip,
                  transl=motion.transl * np.array([-1.0, 1.0, 1.0]), contacts=motion.contacts[:, perm])


def change_speed(motion: Motion, factor: float) -> Motion:
    """``motion`` played ``factor`` times as fast, at :data:`~baselines.prior.data.FPS` (resampled by slerp;
    a clip of T frames becomes about ``T / factor``)."""
    if not (math.isfinite(factor) and factor > 0):
        raise HCMInputError(f"speed factor: expected a positive number, got {factor!r}")
    return at_fps(replace(at_fps(motion), fps=FPS * float(factor)))


def physical_copies(motions: Sequence[Motion], *, copies: int, speed: tuple[float, float], mirror: bool,
                    seed: int, source: int = 0) -> tuple[list[Motion], list[int]]:
    """The clips and ``copies`` augmented copies of each: copy c of clip k is played at a speed drawn
    log-uniformly from ``speed`` and, when ``mirror``, mirrored with probability one half, from
    ``np.random.default_rng([seed, source, k, c, 13])`` (``source``: which of a config's motion sources
    the clips come from, so two sources draw apart).

    Returns:
        ``(motions, origin)``: the originals first, then the copies; ``origin[i]`` is the index of the
        clip motion i was made from (so a caller keeps each copy on its clip's body).
    """
    lo, hi = (float(v) for v in speed)
    if not (0 < lo <= hi) or not (math.isfinite(lo) and math.isfinite(hi)):
        raise HCMInputError(f"speed: expected 0 < min <= max, got {speed!r}")
    out, origin = list(motions), list(range(len(motions)))
    for k, m in enumerate(motions):
        for c in range(int(copies)):
            rng = np.random.default_rng([int(seed), int(source), k, c, 13])
            factor = float(np.exp(rng.uniform(np.log(lo), np.log(hi))))
            flip = bool(rng.random() < 0.5) and mirror
            m2 = change_speed(m, factor) if abs(factor - 1.0) > 1e-9 else m
            out.append(mirror_motion(m2) if flip else m2)
            origin.append(k)
    return out, origin


def sample_bodies(n: int, *, seed: int) -> np.ndarray:
    """``(n, 24, 3)`` Anny rest skeletons of ``n`` adult phenotypes from ``sample_phenotype`` (statures
    about 1.50-1.95 m), drawn from ``np.random.default_rng([seed, 29])``."""
    from hcm.body import get_body_model
    from hcm.body.phenotype import sample_phenotype

    if int(n) != n or n < 1:
        raise HCMInputError(f"bodies: expected an integer >= 1, got {n!r}")
    phen = sample_phenotype(np.random.default_rng([int(seed), 29]), size=int(n))
    model = get_body_model("anny")
    with torch.no_grad():
        rest = model.rest_joints_torch(torch.as_tensor(phen))
    return rest.detach().cpu().double().numpy().reshape(int(n), NUM_JOINTS, 3)


# ---------------------------------------------------------------- kinematic: per training step

def smooth_rotations(n: int, n_frames: int, max_deg: Tensor | float, *, band_hz: float,
                     generator: torch.Generator, fps: float = FPS) -> Tensor:
    """``(n, n_frames, 3)`` smooth axis-angle curves, the largest of each curve's angles ``u * max_deg``
    with ``u ~ U(0.2, 1)``: a constant part plus three sines of 0.05 to ``band_hz`` Hz per axis (so no
    frequency above ``band_hz``: the curves are band-limited). ``max_deg`` is a float or ``(n,)``."""
    g = generator
    t = torch.arange(int(n_frames), dtype=torch.float64) / fps
    const = torch.randn((n, 1, 3), generator=g, dtype=torch.float64)
    freq = _F_MIN + (band_hz - _F_MIN) * torch.rand((n, _N_SINES, 1, 3), generator=g, dtype=torch.float64)
    phase = 2 * math.pi * torch.rand((n, _N_SINES, 1, 3), generator=g, dtype=torch.float64)
    amp = torch.randn((n, _N_SINES, 1, 3), generator=g, dtype=torch.float64)
    curve = const + (amp * torch.sin(2 * math.pi * freq * t[None, None, :, None] + phase)).sum(1)
    peak = torch.linalg.norm(curve, dim=-1).amax(dim=1).clamp_min(1e-9)  # (n,)
    u = 0.2 + 0.8 * torch.rand((n,), generator=g, dtype=torch.float64)
    target = torch.deg2rad(torch.as_tensor(max_deg, dtype=torch.float64)) * u
    return (curve * (target / peak)[:, None, None]).float()


def kinematic_augment(batch: WindowSet, *, still_deg: float, root_tilt_deg: float, share: float, band_hz: float,
                      generator: torch.Generator) -> WindowSet:
    """The batch with smooth rotations added to :data:`STILL_JOINTS` (each joint up to its share of
    ``still_deg``, composed after the joint's own local rotation) and a smooth root pitch and roll up to
    ``root_tilt_deg`` (about the world's horizontal axes, through the pelvis) on a random ``share`` of its
    windows; ``joints`` recomputed by FK. The root translation and the contacts are left as they are
    (the VAE models rotations only). Draws from ``generator`` in a fixed order whatever the options."""
    from hcm.torch_geometry import axis_angle_to_matrix, forward_kinematics

    N, W = batch.root_orient.shape[:2]
    pick = torch.rand((N,), generator=generator) < share
    idx = [HCM24_JOINT_NAMES.index(j) - 1 for j in STILL_JOINTS]  # local rotations skip the pelvis
    scale = torch.as_tensor(list(STILL_JOINTS.values()), dtype=torch.float64)
    local_aa = smooth_rotations(N * len(idx), W, (still_deg * scale).repeat(N), band_hz=band_hz, generator=generator)
    tilt_aa = smooth_rotations(N, W, root_tilt_deg, band_hz=band_hz, generator=generator)
    if not bool(pick.any()):
        return batch
    tilt_aa[..., 2] = 0.0  # pitch and roll only: the heading is the data's
    keep = pick.to(batch.root_orient.dtype)
    local_aa = local_aa.reshape(N, len(idx), W, 3).transpose(1, 2) * keep[:, None, None, None]
    tilt_aa = tilt_aa * keep[:, None, None]
    local = batch.local_rot.clone()
    local[:, :, idx] = local[:, :, idx] @ axis_angle_to_matrix(local_aa)
    root = axis_angle_to_matrix(tilt_aa) @ batch.root_orient
    joints, _ = forward_kinematics(batch.rest_joints, root, local, batch.transl)
    return replace(batch, root_orient=root, local_rot=local, joints=joints)


def shorten_windows(batch: WindowSet, *, share: float, min_frames: int, generator: torch.Generator) -> WindowSet:
    """The batch with a random ``share`` of its windows cut to ``n ~ U{min_frames, …, W-1}`` real frames:
    frames from n on hold frame n-1 (rotations, translation, contacts, joints), and ``lengths`` says n,
    so a loss counts the real frames only. A window already short is never made longer."""
    N, W = batch.root_orient.shape[:2]
    pick = torch.rand((N,), generator=generator) < share
    n = torch.randint(int(min_frames), W, (N,), generator=generator)
    old = torch.full((N,), W, dtype=torch.long) if batch.lengths is None else batch.lengths.cpu()
    lengths = torch.where(pick, torch.minimum(n, old), old)
    if bool((lengths == W).all()):
        return batch
    frame = torch.minimum(torch.arange(W)[None], lengths[:, None] - 1).to(batch.root_orient.device)  # (N, W)

    def hold(x: Tensor) -> Tensor:
        return torch.gather(x, 1, frame.reshape(frame.shape + (1,) * (x.ndim - 2)).expand_as(x))

    return replace(batch, root_orient=hold(batch.root_orient), local_rot=hold(batch.local_rot),
                   transl=hold(batch.transl), contacts=hold(batch.contacts), joints=hold(batch.joints),
                   lengths=lengths.to(batch.root_orient.device))
