"""baselines.prior.translation: features, the network, the cumsum trajectory, loss and metrics."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from baselines.prior.data import (
    WINDOW,
    builtin_motions,
    mid_rest_joints,
    motion_windows,
    rot_z,
)
from baselines.prior.translation import (
    N_FEATURES,
    TranslationNet,
    _targets,
    local_motion_features,
    translate,
    translation_loss,
    translation_metrics,
)


@pytest.fixture(scope="module")
def windows():
    # walk_straight, walk_curved, jog, run, stop_and_go, wave_while_walking: one window each.
    return motion_windows(builtin_motions(6, seed=2, n_frames=WINDOW), rest_joints=mid_rest_joints())


def _small(seed: int = 0) -> TranslationNet:
    return TranslationNet(channels=32, layers=2, kernel=15, generator=torch.Generator().manual_seed(seed))


def test_shapes_and_cumsum_trajectory(windows):
    net = _small()
    f = local_motion_features(windows.root_orient, windows.local_rot, windows.rest_joints)
    assert f.shape == (6, WINDOW, N_FEATURES) and torch.isfinite(f).all()
    v, h, c = net(f)
    assert v.shape == (6, WINDOW, 3) and h.shape == (6, WINDOW) and c.shape == (6, WINDOW, 8)
    start = windows.transl[:, 0] + torch.tensor([1.0, 2.0, 0.0])
    out = translate(net, windows.root_orient, windows.local_rot, windows.rest_joints, start=start)
    assert out["transl"].shape == (6, WINDOW, 3) and out["contacts"].shape == (6, WINDOW, 8)
    assert torch.allclose(out["transl"][:, 0, :2], start[:, :2])
    assert torch.equal(out["transl"][..., 2], out["height"])
    step = out["transl"][:, 1:, :2] - out["transl"][:, :-1, :2]
    assert torch.allclose(step, out["velocity"][:, :-1, :2], atol=1e-5)
    assert ((out["contacts"] >= 0) & (out["contacts"] <= 1)).all()
    default = translate(net, windows.root_orient, windows.local_rot, windows.rest_joints)
    assert torch.allclose(default["transl"][:, 0, :2], -windows.rest_joints[0, :2].expand(6, 2))
    even = TranslationNet(channels=8, layers=1, kernel=4)
    assert even(f)[0].shape == (6, WINDOW, 3)  # 'same' length for an even kernel too
    with pytest.raises(ValueError, match="local_rot"):
        local_motion_features(windows.root_orient, windows.local_rot[:, :, :22], windows.rest_joints)
    with pytest.raises(ValueError, match="features"):
        net(f[..., :10])


def test_same_generator_same_init():
    a, b, c = _small(3), _small(3), _small(4)
    for pa, pb in zip(a.parameters(), b.parameters()):
        assert torch.equal(pa, pb)
    assert any(not torch.equal(pa, pc) for pa, pc in zip(a.parameters(), c.parameters()))
    d, e = TranslationNet(channels=16, layers=1), TranslationNet(channels=16, layers=1)
    assert all(torch.equal(x, y) for x, y in zip(d.parameters(), e.parameters()))  # default: seed 0


def test_equivariant_to_heading_rotation(windows):
    net = _small()
    R = rot_z(torch.tensor(1.1))
    ro2 = R @ windows.root_orient
    f1 = local_motion_features(windows.root_orient, windows.local_rot, windows.rest_joints)
    f2 = local_motion_features(ro2, windows.local_rot, windows.rest_joints)
    assert torch.allclose(f1, f2, atol=2e-5)
    o1 = translate(net, windows.root_orient, windows.local_rot, windows.rest_joints)
    o2 = translate(net, ro2, windows.local_rot, windows.rest_joints)
    assert torch.allclose(o2["velocity"], o1["velocity"] @ R.T, atol=1e-5)
    assert torch.allclose(o2["height"], o1["height"], atol=1e-5)
    assert torch.allclose(o2["contacts"], o1["contacts"], atol=1e-5)


def test_finite_gradients(windows):
    net = _small()
    loss, parts = translation_loss(net, windows)
    loss.backward()
    assert set(parts) == {"velocity", "height", "contact", "traj"} and np.isfinite(list(parts.values())).all()
    grads = [p.grad for p in net.parameters()]
    assert all(g is not None and torch.isfinite(g).all() for g in grads)
    assert sum(float(g.abs().sum()) for g in grads) > 0
    ro = windows.root_orient.clone().requires_grad_(True)
    lr = windows.local_rot.clone().requires_grad_(True)
    out = translate(net, ro, lr, windows.rest_joints)
    (out["transl"].sum() + out["contacts"].sum()).backward()
    assert torch.isfinite(ro.grad).all() and torch.isfinite(lr.grad).all() and float(lr.grad.abs().sum()) > 0


def test_short_training_lowers_the_loss(windows):
    net = TranslationNet(channels=16, layers=1, generator=torch.Generator().manual_seed(1))
    windows = windows.subset(slice(0, 3))
    feats = local_motion_features(windows.root_orient, windows.local_rot, windows.rest_joints)
    opt = torch.optim.Adam(net.parameters(), lr=3e-3)
    first = None
    for _ in range(30):
        loss, _ = translation_loss(net, windows, features=feats)
        first = float(loss.detach()) if first is None else first
        opt.zero_grad()
        loss.backward()
        opt.step()
    final, _ = translation_loss(net, windows)
    assert float(final.detach()) < 0.7 * first


class _Oracle(TranslationNet):
    """Returns the true heading-frame velocity, height and confident contact logits of fixed windows."""

    def __init__(self, windows):
        super().__init__(channels=4, layers=0)
        self.v, self.h = _targets(windows)
        self.c = (windows.contacts * 2 - 1) * 20.0

    def forward(self, features):
        return self.v, self.h, self.c


def test_metrics_of_a_perfect_network_are_perfect(windows):
    m = translation_metrics(_Oracle(windows), windows)
    assert m["n_walking"] == 6  # every family here walks more than 0.5 m in 128 frames
    assert m["root_err_share"] < 1e-4 and m["height_mae_mm"] < 1e-3 and m["contact_f1"] == 1.0
    assert abs(m["walk_ratio"] - 1.0) < 1e-4  # the oracle walks the true path
    # An untrained network is far off: the metric can fail.
    bad = translation_metrics(_small(), windows)
    assert bad["root_err_share"] > 0.3 and bad["height_mae_mm"] > 5.0
