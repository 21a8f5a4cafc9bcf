"""Training of the motion prior: losses, schedules, a tiny run lowers its loss, resume is exact, no test split."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import pytest
import torch

from baselines.prior import train as T
from baselines.prior.data import builtin_motions, mid_rest_joints, motion_windows
from hcm.errors import HCMInputError
from hcm.io.atomic import file_sha256
from hcm.torch_geometry import axis_angle_to_matrix

TINY = T.TrainConfig(clips=2, size="t", epochs=8, batch=2, lr=3e-3, warmup=2, train_frames=16,
                     trans_channels=16, trans_layers=1, trans_kernel=5, checkpoint_every=4)


@pytest.fixture(scope="module")
def windows():
    return motion_windows(builtin_motions(2, seed=0, n_frames=160), rest_joints=mid_rest_joints(), stride=16)


def test_geodesic_angle_and_gradient_at_identity():
    aa = torch.tensor([[0.0, 0.0, 0.3], [1.0, 0.5, -0.2], [0.0, 3.0, 0.0]])
    R = axis_angle_to_matrix(aa)
    ang = T.geodesic(R, torch.eye(3).expand(3, 3, 3))
    assert torch.allclose(ang, aa.norm(dim=-1), atol=1e-5)
    x = torch.zeros(1, 3, requires_grad=True)
    T.geodesic(axis_angle_to_matrix(x), torch.eye(3)[None]).sum().backward()
    assert torch.isfinite(x.grad).all()


def test_schedules():
    c = replace(TINY, kl_weight=1e-5, kl_cycles=2)
    w = [T.kl_weight_at(s, 100, c) for s in range(100)]
    assert w[0] == 0 and max(w) == pytest.approx(1e-5) and w[49] == pytest.approx(1e-5) and w[50] == 0
    lr = [T.lr_at(s, 100, 1e-3, 1e-5, 10) for s in range(100)]
    assert lr[9] == pytest.approx(1e-3) and lr[-1] < 2e-5 and all(a >= b for a, b in zip(lr[9:], lr[10:]))


def test_config_round_trip_and_validation():
    assert T.TrainConfig.from_dict(TINY.to_dict()) == TINY
    with pytest.raises(HCMInputError, match="size"):
        T.TrainConfig(size="xxl")
    with pytest.raises(HCMInputError, match="epochs"):
        T.TrainConfig(epochs=0)
    with pytest.raises(HCMInputError, match="unknown"):
        T.TrainConfig.from_dict({"bogus": 1})


def test_a_nan_log_variance_and_a_negative_seed_are_refused():
    """Reliability table: ``--logvar-init nan`` trained (NaN losses, 44 minutes of nothing); ``--seed -1`` too."""
    with pytest.raises(HCMInputError, match=r"TrainConfig.logvar_init: expected a finite number, got nan"):
        T.TrainConfig(logvar_init=float("nan"))
    with pytest.raises(HCMInputError, match=r"TrainConfig.seed: expected a finite number >= 0, got -1"):
        T.TrainConfig(seed=-1)
    assert T.TrainConfig(logvar_init=-9.0).logvar_init == -9.0


@pytest.mark.parametrize("content", [b"not a checkpoint", None])
def test_a_broken_checkpoint_is_refused_and_kept(windows, tmp_path: Path, content):
    """Reliability table: a checkpoint that torch cannot read was an UnpicklingError traceback; one of the
    right config whose state is missing a key a KeyError. It is refused, named, and left where it was."""
    ckpt = tmp_path / "p.ckpt"
    if content is None:  # a checkpoint of this very run, with its model state gone
        T.train_prior(TINY, out=tmp_path / "p.pt", progress=False, windows=windows, max_steps=1)
        state = torch.load(ckpt, weights_only=True)
        del state["vae"]
        torch.save(state, ckpt)
    else:
        ckpt.write_bytes(content)
    before = ckpt.read_bytes()
    with pytest.raises(HCMInputError, match=r"p.ckpt: expected a checkpoint of hcm-train-prior to resume \(or "
                                            r"--no-resume to start afresh\), got "):
        T.train_prior(TINY, out=tmp_path / "p.pt", progress=False, windows=windows)
    assert ckpt.read_bytes() == before and not (tmp_path / "p.pt").exists()


def test_tiny_run_lowers_its_loss(windows, tmp_path: Path):
    out = T.train_prior(TINY, out=tmp_path / "p.pt", progress=False, windows=windows)
    assert out == tmp_path / "p.pt" and out.is_file() and not out.with_suffix(".ckpt").exists()
    rec = json.loads(out.with_suffix(".json").read_text())
    assert rec["sha256"] == file_sha256(out) and rec["train_config"] == TINY.to_dict()
    # The loss on the whole training set, before and after (no sampling noise: z = mu, all frames).
    vae0, _ = T.build_models(TINY)
    from baselines.prior.api import MotionPrior

    prior = MotionPrior.load(out)
    with torch.no_grad():
        l0, _ = T.vae_loss(vae0, windows, TINY, kl_w=0.0, generator=None, sample=False)
        l1, _ = T.vae_loss(prior.vae, windows, TINY, kl_w=0.0, generator=None, sample=False)
    assert float(l1) < 0.7 * float(l0), (float(l0), float(l1))


def test_resume_equals_uninterrupted(windows, tmp_path: Path):
    cfg = replace(TINY, epochs=3)  # 3 epochs x 3 steps (6 windows, batch 2)
    full = T.train_prior(cfg, out=tmp_path / "full.pt", progress=False, windows=windows)
    part = tmp_path / "part.pt"
    ck = T.train_prior(cfg, out=part, progress=False, windows=windows, max_steps=5)
    assert ck == part.with_suffix(".ckpt") and not part.exists()
    assert torch.load(ck, weights_only=True)["step"] == 5
    T.train_prior(cfg, out=part, progress=False, windows=windows)
    a = torch.load(full, weights_only=True)
    b = torch.load(part, weights_only=True)
    for key in ("vae", "translation"):
        for k in a[key]:
            assert torch.equal(a[key][k], b[key][k]), (key, k)
    # Another config does not resume from a foreign checkpoint.
    T.train_prior(cfg, out=tmp_path / "x.pt", progress=False, windows=windows, max_steps=3)
    other = replace(cfg, seed=1)
    T.train_prior(other, out=tmp_path / "x.pt", progress=False, windows=windows, max_steps=2)
    assert torch.load(tmp_path / "x.ckpt", weights_only=True)["step"] == 2


def test_test_split_never_trains(windows, tmp_path: Path):
    test_motion = builtin_motions(1, seed=0, n_frames=160, split="test")
    test_ws = motion_windows(test_motion, rest_joints=mid_rest_joints(), split=None)
    with pytest.raises(AssertionError, match="test-split"):
        T.assert_train_only(test_ws)
    with pytest.raises(AssertionError, match="test-split"):
        T.train_prior(TINY, out=tmp_path / "t.pt", progress=False, windows=test_ws)
    T.assert_train_only(windows)


def test_training_windows_cache(tmp_path: Path, monkeypatch):
    monkeypatch.setattr(T, "CACHE_DIR", tmp_path)
    cfg = replace(TINY, clips=1, clip_frames=130)
    a = T.training_windows(cfg)
    assert len(list(tmp_path.glob("windows-*.pt"))) == 1
    b = T.training_windows(cfg)
    assert torch.equal(a.local_rot, b.local_rot) and a.ids == b.ids
    assert all(not math.isnan(float(x)) for x in a.joints.flatten()[:10])


def _user_folder(folder: Path) -> tuple[list[str], list[str]]:
    """Four 140-frame motions of a user's own, three whose ids hash to train and one to test."""
    import numpy as np

    from hcm.motion import Motion, save_motion
    from hcm.motion.core import split_of

    rng = np.random.default_rng(0)
    train_ids, test_ids = [], []
    for k in range(200):
        mid = f"user/clip{k:03d}"
        pool = train_ids if split_of(mid) == "train" else test_ids
        if len(pool) < (3 if pool is train_ids else 1):
            pool.append(mid)
        if len(train_ids) == 3 and len(test_ids) == 1:
            break
    for mid in train_ids + test_ids:
        T_ = 140
        m = Motion(id=mid, source="test", fps=30.0, global_orient=rng.normal(0, 0.2, (T_, 3)),
                   body_pose=rng.normal(0, 0.2, (T_, 23, 3)), transl=rng.normal(0, 0.1, (T_, 3)))
        save_motion(folder / f"{mid.split('/')[1]}.npz", m)
    return train_ids, test_ids


def test_leave_one_clip_out_never_trains_on_the_held_out_clip(tmp_path: Path):
    train_ids, test_ids = _user_folder(tmp_path)
    base = replace(TINY, motions=str(tmp_path), clips=0)
    # The user's folder on its own: only the ids of the train split, as before.
    assert set(T.training_windows(base, cache=False).ids) == set(train_ids)
    ids = train_ids + test_ids
    folds = T.leave_one_clip_out(base, ids)
    assert [h for h, _ in folds] == ids
    for held, config in folds:
        ws = T.training_windows(config, cache=False)
        assert held not in set(ws.ids) and set(ws.ids) == set(ids) - {held}
        with pytest.raises(AssertionError, match="held-out"):
            T.assert_train_only(replace(ws, ids=ws.ids[:-1] + (held,)), config)
    # Procedural test clips stay out even when a user's folder is admitted whole.
    with pytest.raises(AssertionError, match="test-split"):
        bad = builtin_motions(1, seed=0, n_frames=130, split="test")[0].id
        T.assert_train_only(replace(ws, ids=ws.ids[:-1] + (bad,)), folds[0][1])
    twice = T.training_windows(replace(folds[0][1], folder_repeat=2), cache=False)
    assert len(twice) == 2 * len(T.training_windows(folds[0][1], cache=False))
    with pytest.raises(HCMInputError, match="two distinct"):
        T.leave_one_clip_out(base, ids[:1])


def test_a_run_can_start_from_weights(windows, tmp_path: Path):
    first = T.train_prior(replace(TINY, epochs=1), out=tmp_path / "a.pt", progress=False, windows=windows)
    second = T.train_prior(replace(TINY, epochs=1, init=str(first), lr=0.0, lr_final=0.0, trans_lr=0.0, warmup=1), out=tmp_path / "b.pt",
                           progress=False, windows=windows)
    a, b = torch.load(first, weights_only=True), torch.load(second, weights_only=True)
    assert all(torch.equal(a["vae"][k], b["vae"][k]) for k in a["vae"])  # lr 0: the start is the file
    assert json.loads(second.with_suffix(".json").read_text())["init_sha256"] == file_sha256(first)
    with pytest.raises(HCMInputError, match="sizes"):
        T.train_prior(replace(TINY, size="s", epochs=1, init=str(first)), out=tmp_path / "c.pt", progress=False,
                      windows=windows)
