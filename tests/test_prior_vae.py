"""The motion VAE and the MotionPrior handle: shapes, determinism, gradients, weights files, shipped weights."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from baselines.prior.api import SHIPPED, MotionPrior, read_weights
from baselines.prior.vae import (
    SIZES,
    MotionVAE,
    frame_times,
    positional_encoding,
    size_config,
)
from hcm.errors import FormatError, HCMInputError
from hcm.torch_geometry import axis_angle_to_matrix

# Round-trip MPJPE (mm) of the shipped weights on one held-out procedural test clip: measured 5.7 mm with the
# weights of issue 13 (CPU; 6.2 mm with the weights before them), held to 5.0-6.4 mm (about ±12%), so that a
# change of the weights, the windows or the decoding moves it out. The target is 25 mm; docs/prior.md reports
# benchmarks/prior.py: 9.7 mm mean over the test windows; the 2100-step weights shipped first were at 60 mm,
# an untrained decoder ~400 mm.
SHIPPED_ROUNDTRIP_MM = (5.0, 6.4)


def _windows(n: int = 3, w: int = 128, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    root = axis_angle_to_matrix(0.5 * torch.randn(n, w, 3, generator=g))
    local = axis_angle_to_matrix(0.3 * torch.randn(n, w, 23, 3, generator=g))
    return root, local


def _tiny(seed: int = 0) -> MotionVAE:
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return MotionVAE(latent=8, blocks=2, width=32)


def test_shapes_and_any_frames_in_one_call():
    vae = _tiny()
    root, local = _windows()
    lat = vae.encode(root, local)
    assert set(lat) == {"mu_root", "logvar_root", "mu_local", "logvar_local"}
    assert all(v.shape == (3, 8) for v in lat.values())
    t = frame_times(128)
    dec = vae.decode(lat["mu_root"], lat["mu_local"], t)
    assert dec["root_orient"].shape == (3, 128, 3, 3)
    assert dec["local_rot"].shape == (3, 128, 23, 3, 3)
    assert dec["contacts"].shape == (3, 128, 8)
    assert ((dec["contacts"] >= 0) & (dec["contacts"] <= 1)).all()
    eye = torch.eye(3)
    assert torch.allclose(dec["local_rot"].transpose(-1, -2) @ dec["local_rot"], eye.expand(3, 128, 23, 3, 3), atol=1e-4)
    # Frames are independent given z: a subset (or per-window times) decodes to the same rows.
    idx = torch.tensor([0, 17, 64, 127])
    sub = vae.decode(lat["mu_root"], lat["mu_local"], t[idx])
    assert torch.allclose(sub["local_rot"], dec["local_rot"][:, idx], atol=1e-5)
    per = vae.decode(lat["mu_root"], lat["mu_local"], t[idx].expand(3, 4))
    assert torch.allclose(per["root_orient"], dec["root_orient"][:, idx], atol=1e-5)


def test_split_block_equals_one_linear_on_the_concatenation():
    vae = _tiny()
    blk = vae.blocks[1]
    g = torch.Generator().manual_seed(1)
    h, pe, z = torch.randn(2, 5, 32, generator=g), torch.randn(2, 5, 15, generator=g), torch.randn(2, 16, generator=g)
    W = torch.cat([blk.lin_h.weight, blk.lin_pe.weight, blk.lin_z.weight], dim=1)
    x = torch.cat([h, pe, z[:, None].expand(2, 5, 16)], dim=-1)
    ref = torch.relu(blk.norm(x @ W.T + blk.lin_z.bias))
    assert torch.allclose(blk(h, pe, z), ref, atol=1e-5)


def test_positional_encoding_frequencies():
    pe = positional_encoding(torch.tensor([0.0, 0.25, 1.0]), 7)
    assert pe.shape == (3, 15)
    assert torch.allclose(pe[:, 0], torch.tensor([0.0, 0.25, 1.0]))
    assert torch.allclose(pe[1, 1:8], torch.sin(torch.pi * 0.25 * 2.0 ** torch.arange(7.0)), atol=1e-6)


def test_determinism_and_seed_dependence():
    root, local = _windows()
    a, b, c = _tiny(0), _tiny(0), _tiny(1)
    g1, g2 = torch.Generator().manual_seed(5), torch.Generator().manual_seed(5)
    _, da = a(root, local, generator=g1)
    _, db = b(root, local, generator=g2)
    assert torch.equal(da["local_rot"], db["local_rot"])
    _, dc = c(root, local, generator=torch.Generator().manual_seed(5))
    assert not torch.allclose(da["local_rot"], dc["local_rot"])


def test_bad_shapes_are_refused():
    vae = _tiny()
    root, local = _windows()
    with pytest.raises(HCMInputError, match="local_rot"):
        vae.encode(root, local[:, :, :22])
    with pytest.raises(HCMInputError, match="z_root"):
        vae.decode(torch.zeros(2, 7), torch.zeros(2, 7), frame_times(8))
    with pytest.raises(HCMInputError, match="t"):
        vae.decode(torch.zeros(2, 8), torch.zeros(2, 8), torch.zeros(3, 4))
    with pytest.raises(HCMInputError, match="size"):
        size_config("xl")
    assert set(SIZES) >= {"s", "m", "l"}


# ---------------------------------------------------------------- weights files and the shipped prior

@pytest.fixture(scope="module")
def shipped() -> MotionPrior:
    return MotionPrior.load()


def test_shipped_weights_record_and_size(shipped):
    rec = json.loads(SHIPPED.with_suffix(".json").read_text())
    assert rec["data_version"] == shipped.data_version and len(rec["sha256"]) == 64
    assert 1e6 < SHIPPED.stat().st_size < 100e6
    assert shipped.rest_joints.shape == (24, 3)
    assert all(not p.requires_grad for p in shipped.vae.parameters())


def test_finite_gradients_through_decode_and_translate(shipped):
    root, local = _windows(2)
    lat = shipped.encode(root, local)
    z_root = lat["mu_root"].detach().requires_grad_(True)
    z_local = lat["mu_local"].detach().requires_grad_(True)
    dec = shipped.decode(z_root, z_local)
    tr = shipped.translate(dec["root_orient"], dec["local_rot"])
    assert tr["transl"].shape == (2, 128, 3) and tr["contacts"].shape == (2, 128, 8)
    loss = tr["transl"].square().sum() + dec["contacts"].sum() + dec["local_rot"].sum()
    loss.backward()
    for z in (z_root, z_local):
        assert z.grad is not None and torch.isfinite(z.grad).all() and z.grad.abs().sum() > 0


def test_shipped_weights_reconstruct_a_held_out_test_clip(shipped):
    from baselines.prior.data import builtin_motions
    from baselines.prior.evaluate import evaluation_windows, roundtrip_mpjpe

    (motion,) = builtin_motions(1, seed=12345, n_frames=256, split="test")
    assert motion.split == "test"
    ws = evaluation_windows(motion, rest_joints=shipped.rest_joints)
    err = roundtrip_mpjpe(shipped, ws)
    assert torch.isfinite(err).all()
    print(f"shipped round trip on {motion.id}: {float(err.mean()):.1f} mm")
    lo, hi = SHIPPED_ROUNDTRIP_MM
    assert lo < float(err.mean()) < hi, float(err.mean())


def test_bad_weights_files_are_refused(tmp_path: Path):
    good = SHIPPED.read_bytes()
    # Truncated, without a record: torch cannot read it.
    trunc = tmp_path / "trunc.pt"
    trunc.write_bytes(good[: len(good) // 2])
    with pytest.raises(FormatError, match="trunc.pt"):
        MotionPrior.load(trunc)
    # One byte changed, with the shipped record beside it: the sha256 differs.
    bad = bytearray(good)
    bad[len(bad) // 2] ^= 0xFF
    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes(bytes(bad))
    corrupt.with_suffix(".json").write_text(SHIPPED.with_suffix(".json").read_text())
    with pytest.raises(FormatError, match="sha256"):
        MotionPrior.load(corrupt)
    # Another file: a text file, and a torch file of other content.
    (tmp_path / "text.pt").write_text("not weights\n")
    with pytest.raises(FormatError):
        MotionPrior.load(tmp_path / "text.pt")
    torch.save({"foo": torch.zeros(2)}, tmp_path / "other.pt")
    with pytest.raises(FormatError, match="key 'format'"):
        MotionPrior.load(tmp_path / "other.pt")
    # The right keys, but a state dict that does not fit its config.
    d = torch.load(SHIPPED, weights_only=True)
    d["vae"] = {k: v for k, v in list(d["vae"].items())[1:]}
    torch.save(d, tmp_path / "wrong.pt")
    with pytest.raises(FormatError, match="key 'vae'"):
        MotionPrior.load(tmp_path / "wrong.pt")
    with pytest.raises(HCMInputError, match="no such"):
        read_weights(tmp_path / "missing.pt")
