"""The prior's second phase (baselines/prior/finetune.py): detector-like noise, the fine-tune run, its file."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from baselines.prior.api import SHIPPED, MotionPrior
from baselines.prior.finetune import (
    DetectorNoise,
    FinetuneConfig,
    add_detector_noise,
    ar1,
    finetune_translation,
    write_finetuned,
)
from hcm.errors import HCMInputError
from hcm.torch_geometry import geodesic_angle


@pytest.fixture(scope="module")
def shipped() -> MotionPrior:
    return MotionPrior.load()


@pytest.fixture(scope="module")
def windows():
    from baselines.prior.data import builtin_motions, mid_rest_joints, motion_windows

    motions = builtin_motions(2, seed=0, n_frames=200, split="train")
    return motion_windows(motions, rest_joints=mid_rest_joints(), stride=32, split="train")


def test_ar1_has_its_std_and_correlation():
    x = ar1((4000, 64), 0.1, 0.95, torch.Generator().manual_seed(0))
    assert float(x.std()) == pytest.approx(0.1, rel=0.03)
    lag1 = float((x[:, 1:] * x[:, :-1]).mean() / x.var())
    assert lag1 == pytest.approx(0.95, abs=0.01)
    assert float(x[:, 0].std()) == pytest.approx(0.1, rel=0.05)  # stationary from the first frame


def test_detector_noise_sizes_and_zero_noise_is_exact(windows):
    root, local = windows.root_orient[:3], windows.local_rot[:3]
    zero = DetectorNoise(0.0, 0.0, 0.0, 0.0, 0.5)
    r0, l0 = add_detector_noise(root, local, zero, torch.Generator().manual_seed(0))
    assert torch.allclose(r0, root, atol=1e-6) and torch.allclose(l0, local, atol=1e-6)
    r, l = add_detector_noise(root, local, DetectorNoise(), torch.Generator().manual_seed(0))
    assert r.shape == root.shape and l.shape == local.shape
    # The rotation error's rms angle: sqrt(3) per-axis std of the slow and white parts together.
    want_local = np.sqrt(3 * (0.10 ** 2 + 0.025 ** 2))
    ang = geodesic_angle(l, local)
    assert float(ang.square().mean().sqrt()) == pytest.approx(want_local, rel=0.1)
    r2, l2 = add_detector_noise(root, local, DetectorNoise(), torch.Generator().manual_seed(0))
    assert torch.equal(r, r2) and torch.equal(l, l2)  # the generator decides everything


@pytest.mark.parametrize("kw", [{"rho": 1.0}, {"local_lowpass": -0.1}, {"root_white": float("nan")}])
def test_bad_noise_and_config_are_refused(kw):
    with pytest.raises(HCMInputError, match=next(iter(kw))):
        DetectorNoise(**kw)


@pytest.mark.parametrize("kw", [{"steps": -1}, {"batch": 0}, {"raw_share": 1.5}, {"lr": float("inf")}])
def test_bad_finetune_config_is_refused(kw):
    with pytest.raises(HCMInputError, match=next(iter(kw))):
        FinetuneConfig(**kw)


def test_finetune_is_deterministic_resumable_and_leaves_the_prior_alone(shipped, windows, tmp_path, monkeypatch):
    import baselines.prior.translation as translation

    before = {k: v.clone() for k, v in shipped.translation.state_dict().items()}
    vae_before = {k: v.clone() for k, v in shipped.vae.state_dict().items()}
    cfg = FinetuneConfig(steps=4, batch=3, checkpoint_every=2)
    state, record = finetune_translation(shipped, windows, cfg)
    again, _ = finetune_translation(shipped, windows, cfg)
    assert all(torch.equal(state[k], again[k]) for k in state)
    assert any(not torch.equal(state[k], before[k]) for k in state)
    assert record["steps"] == 4 and record["config"]["noise"]["rho"] == 0.95
    # The prior given is not changed: its networks stay frozen and as they were.
    assert all(torch.equal(shipped.translation.state_dict()[k], before[k]) for k in before)
    assert all(torch.equal(shipped.vae.state_dict()[k], vae_before[k]) for k in vae_before)
    assert all(not p.requires_grad for p in shipped.translation.parameters())

    # Interrupted at the third step (after the step-2 checkpoint), then resumed: the same weights.
    real = translation.translation_loss
    calls = {"n": 0}

    def interrupting(*a, **k):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return real(*a, **k)

    ckpt = tmp_path / "ft.ckpt"
    monkeypatch.setattr(translation, "translation_loss", interrupting)
    with pytest.raises(KeyboardInterrupt):
        finetune_translation(shipped, windows, cfg, checkpoint=ckpt)
    monkeypatch.setattr(translation, "translation_loss", real)
    assert ckpt.is_file() and torch.load(ckpt, weights_only=True)["step"] == 2
    resumed, _ = finetune_translation(shipped, windows, cfg, checkpoint=ckpt)
    assert all(torch.equal(state[k], resumed[k]) for k in state)
    assert not ckpt.exists()


def test_written_file_keeps_the_vae_and_records_its_base(shipped, windows, tmp_path):
    state, record = finetune_translation(shipped, windows, FinetuneConfig(steps=1, batch=2))
    out = tmp_path / "prior.pt"
    write_finetuned(SHIPPED, out, state, record)
    loaded = MotionPrior.load(out)  # the record's sha256 is checked on load
    assert all(torch.equal(loaded.translation.state_dict()[k], state[k]) for k in state)
    assert all(torch.equal(loaded.vae.state_dict()[k], shipped.vae.state_dict()[k]) for k in shipped.vae.state_dict())
    rec = json.loads(out.with_suffix(".json").read_text())
    from hcm.io.atomic import file_sha256

    assert rec["translation_finetune"]["base_sha256"] == file_sha256(SHIPPED)
    assert rec["weights"] == "prior.pt" and rec["sha256"] == file_sha256(out)
    assert out.stat().st_mode & 0o777 == 0o644


def test_cli_refuses_bad_outputs(tmp_path, capsys):
    from baselines.prior.cli import main

    assert main(["--finetune-translation", "--out", str(tmp_path / "prior.txt")]) == 2
    assert "--out" in capsys.readouterr().err
    assert main(["--finetune-translation", "--out", str(SHIPPED)]) == 2
    assert "base weights" in capsys.readouterr().err
    assert main(["--finetune-translation", "--steps", "-3", "--out", str(tmp_path / "p.pt")]) == 2
    assert "steps" in capsys.readouterr().err
    assert not Path(tmp_path / "p.pt").exists()


def test_shipped_translation_walks_on_detected_motion(shipped):
    """The shipped network after its second phase, on 18 windows of 6 held-out procedural clips: on the
    VAE's decoding of them with a detector's errors it walks 0.987 of the true path (the first phase's
    network: 0.768, the shortfall PACE inherited), and on the clean windows it stays right (root error
    1.5% of the distance walked, path 1.013; first phase 0.6%, 1.001). Measured at this commit."""
    from baselines.prior.data import builtin_motions, motion_windows
    from baselines.prior.finetune import decoded_batch
    from baselines.prior.translation import translation_metrics

    motions = builtin_motions(6, seed=2024, n_frames=300, split="test")
    ws = motion_windows(motions, rest_joints=shipped.rest_joints, stride=86, split="test")
    noisy = translation_metrics(shipped.translation,
                                decoded_batch(shipped, ws, DetectorNoise(), torch.Generator().manual_seed(0)))
    raw = translation_metrics(shipped.translation, ws)
    assert noisy["n_walking"] == 18
    assert 0.92 < noisy["walk_ratio"] < 1.05, noisy
    assert raw["root_err_share"] < 0.03 and 0.97 < raw["walk_ratio"] < 1.05, raw
