"""baselines.prior.evaluate: round trip, latent fit, sample and data plausibility, evaluation windows."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from torch import nn

from baselines.prior.data import (
    WINDOW,
    builtin_motions,
    mid_rest_joints,
    motion_windows,
)
from baselines.prior.evaluate import (
    data_stats,
    evaluation_windows,
    frame_times,
    latent_fit_mpjpe,
    roundtrip_mpjpe,
    sample_stats,
)
from baselines.prior.translation import TranslationNet, translate
from hcm.errors import HCMInputError
from hcm.motion import Motion
from hcm.motion.procedural import sample
from hcm.torch_geometry import matrix_to_rot6d, rot6d_to_matrix

vae_mod = pytest.importorskip("baselines.prior.vae")


@pytest.fixture(scope="module")
def rest() -> np.ndarray:
    return mid_rest_joints()


@pytest.fixture(scope="module")
def walks(rest):
    # walk_straight, walk_curved, jog, run: one 128-frame window each.
    return motion_windows(builtin_motions(4, seed=5, n_frames=WINDOW), rest_joints=rest)


class IdentityPrior:
    """A perfect prior: the latent *is* the window's rotations (6D), decoded at the asked frames."""

    def __init__(self, rest_joints):
        self.rest_joints = torch.as_tensor(rest_joints, dtype=torch.float32)
        self.net = TranslationNet(channels=8, layers=1)

    def encode(self, root_orient, local_rot):
        n, w = root_orient.shape[:2]
        return {"mu_root": matrix_to_rot6d(root_orient).reshape(n, -1),
                "mu_local": matrix_to_rot6d(local_rot).reshape(n, -1)}

    def decode(self, z_root, z_local, t):
        n = z_root.shape[0]
        w = z_root.shape[1] // 6
        idx = torch.round(t * (w - 1)).long()
        ro = rot6d_to_matrix(z_root.reshape(n, w, 6)[:, idx])
        lr = rot6d_to_matrix(z_local.reshape(n, w, 23, 6)[:, idx])
        return {"root_orient": ro, "local_rot": lr, "contacts": torch.zeros(n, len(idx), 8)}

    def translate(self, root_orient, local_rot, *, start=None):
        return translate(self.net, root_orient, local_rot, self.rest_joints, start=start)


def _seeded(module: nn.Module, seed: int) -> nn.Module:
    """Re-draw every Linear / Conv1d weight from a seeded generator (PyTorch's default init)."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for m in module.modules():
            if isinstance(m, (nn.Linear, nn.Conv1d)):
                nn.init.kaiming_uniform_(m.weight, a=math.sqrt(5), generator=g)
                if m.bias is not None:
                    fan_in = m.weight[0].numel()
                    nn.init.uniform_(m.bias, -1 / math.sqrt(fan_in), 1 / math.sqrt(fan_in), generator=g)
    return module


@pytest.fixture(scope="module")
def tiny_prior(rest):
    """An untrained, small MotionVAE + TranslationNet behind the MotionPrior interface."""
    vae = _seeded(vae_mod.MotionVAE(latent=16, blocks=2, width=32, freqs=7, enc_channels=16), 0)
    net = TranslationNet(channels=16, layers=1, generator=torch.Generator().manual_seed(0))
    api = pytest.importorskip("baselines.prior.api")
    return api.MotionPrior(vae, net, torch.as_tensor(rest, dtype=torch.float32), config={}, data_version="test")


def test_frame_times_match_the_vae():
    assert torch.equal(frame_times(WINDOW), vae_mod.frame_times(WINDOW))
    assert float(frame_times(5)[1]) == 0.25


def test_identity_prior_round_trip_is_zero(rest, walks):
    prior = IdentityPrior(rest)
    err = roundtrip_mpjpe(prior, walks)
    assert err.shape == (4,) and float(err.max()) < 1e-3
    assert float(latent_fit_mpjpe(prior, walks, steps=0).max()) < 1e-3


def test_untrained_vae_round_trip_errs_and_fitting_lowers_it(tiny_prior, walks):
    rt = roundtrip_mpjpe(tiny_prior, walks)
    assert rt.shape == (4,) and torch.isfinite(rt).all() and float(rt.min()) > 20.0
    params = [p.clone() for p in tiny_prior.vae.parameters()]
    fit = latent_fit_mpjpe(tiny_prior, walks, steps=15, lr=0.05)
    assert fit.shape == (4,) and bool((fit < rt).all()) and float(fit.mean()) < 0.8 * float(rt.mean())
    assert all(torch.equal(a, b) for a, b in zip(params, tiny_prior.vae.parameters()))  # weights unchanged
    assert torch.allclose(latent_fit_mpjpe(tiny_prior, walks, steps=0), rt, atol=1e-4)
    with pytest.raises(HCMInputError, match="steps"):
        latent_fit_mpjpe(tiny_prior, walks, steps=-1)


def test_procedural_walks_barely_slide_and_respect_limits(walks):
    s = data_stats(walks)
    assert set(s) == {"foot_sliding_mm", "contact_share", "limit_violation_frames", "limit_violation_windows"}
    assert s["foot_sliding_mm"] < 1.0  # mm per frame of a joint in contact
    assert 0.05 < s["contact_share"] < 0.6 and s["limit_violation_frames"] == 0.0


def test_data_stats_see_sliding_and_violations(walks, rest):
    # The same walks with a root drifting 2 cm a frame sideways slide 20 mm/frame.
    drift = torch.zeros_like(walks.transl)
    drift[..., 0] = 0.02 * torch.arange(WINDOW)
    moved = type(walks)(**{**walks.__dict__, "transl": walks.transl + drift,
                           "joints": walks.joints + drift[:, :, None]})
    assert abs(data_stats(moved)["foot_sliding_mm"] - 20.0) < 1.5
    # spine1 bent 60 degrees (the limit is 30 degrees a spine joint) breaks a limit in every frame.
    lr = walks.local_rot.clone()
    c, s_ = math.cos(math.pi / 3), math.sin(math.pi / 3)
    lr[:, :, 2] = torch.tensor([[1.0, 0, 0], [0, c, -s_], [0, s_, c]])  # local index 2 = joint 3, spine1
    bent = data_stats(type(walks)(**{**walks.__dict__, "local_rot": lr}))
    assert bent["limit_violation_frames"] == 1.0 and bent["limit_violation_windows"] == 1.0


def test_sample_stats_deterministic_and_finite(tiny_prior):
    a = sample_stats(tiny_prior, 5, generator=torch.Generator().manual_seed(1))
    b = sample_stats(tiny_prior, 5, generator=torch.Generator().manual_seed(1))
    assert a.keys() == b.keys() and all((math.isnan(a[k]) and math.isnan(b[k])) or a[k] == b[k] for k in a)
    assert 0.0 <= a["limit_violation_windows"] <= 1.0 and 0.0 <= a["contact_share"] <= 1.0
    with pytest.raises(HCMInputError, match="n must"):
        sample_stats(tiny_prior, 0, generator=torch.Generator())


def test_evaluation_windows_cover_the_clip(rest):
    m = sample("walk_curved", np.random.default_rng(0), n_frames=300)
    w = evaluation_windows(m, rest_joints=rest)
    assert len(w) == 3 and w.ids == (m.id,) * 3  # frames 0, 128 and 172..299
    from hcm.torch_geometry import axis_angle_to_matrix

    last = axis_angle_to_matrix(torch.as_tensor(m.body_pose[300 - WINDOW:])).float()
    assert torch.allclose(w.local_rot[2], last, atol=1e-6)
    test_clip = Motion(id="x", source="test", fps=30.0, split="test", global_orient=np.zeros((WINDOW, 3)),
                       body_pose=np.zeros((WINDOW, 23, 3)), transl=np.zeros((WINDOW, 3)))
    assert len(evaluation_windows(test_clip, rest_joints=rest)) == 1  # any split
    short = Motion(id="y", source="test", fps=30.0, global_orient=np.zeros((WINDOW - 1, 3)),
                   body_pose=np.zeros((WINDOW - 1, 23, 3)), transl=np.zeros((WINDOW - 1, 3)))
    padded = evaluation_windows(short, rest_joints=rest)  # one window, its last frame held once
    assert len(padded) == 1 and padded.lengths.tolist() == [WINDOW - 1]
