"""baselines.prior.augment: each augmentation keeps joint limits and bone lengths, is seeded, and short
windows and per-window bodies reach the losses and the evaluation as documented (issue 13)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import torch

from baselines.prior import augment as A
from baselines.prior import train as T
from baselines.prior.data import builtin_motions, mid_rest_joints, motion_windows, windows_from_starts
from baselines.prior.evaluate import evaluation_windows, roundtrip_mpjpe
from baselines.prior.translation import TranslationNet, local_motion_features, translate, translation_loss
from hcm.conventions import HCM24_JOINT_NAMES
from hcm.errors import HCMInputError
from hcm.geometry import axis_angle_to_matrix as aa_to_R_np
from hcm.geometry import matrix_to_axis_angle
from hcm.motion import Motion
from hcm.motion.procedural.checks import LIMITS_DEG, forward, joint_angles, measure, violations
from hcm.motion.procedural.skeleton import make_skeleton
from hcm.torch_geometry import forward_kinematics, geodesic_angle


@pytest.fixture(scope="module")
def rest() -> np.ndarray:
    return mid_rest_joints()


@pytest.fixture(scope="module")
def clips() -> list[Motion]:
    return builtin_motions(12, seed=3, n_frames=200)  # one clip of each family


def _symmetric(rest: np.ndarray) -> np.ndarray:
    """The skeleton made exactly symmetric about x = 0 (mean of each joint and its mirror)."""
    m = rest[list(A.MIRROR_JOINTS)] * np.array([-1.0, 1.0, 1.0])
    return 0.5 * (rest + m)


def _fk(rest, m: Motion) -> np.ndarray:
    go = torch.as_tensor(aa_to_R_np(m.global_orient))
    lr = torch.as_tensor(aa_to_R_np(m.body_pose))
    j, _ = forward_kinematics(torch.as_tensor(rest), go, lr, torch.as_tensor(m.transl))
    return j.numpy()


def test_mirror_joint_table_swaps_sides():
    names = HCM24_JOINT_NAMES
    for i, j in enumerate(A.MIRROR_JOINTS):
        a, b = names[i], names[j]
        assert (a == b) == ("left" not in a and "right" not in a)
        assert a.replace("left", "right") == b or a.replace("right", "left") == b
        assert A.MIRROR_JOINTS[j] == i


def test_mirror_reflects_the_joints_and_is_an_involution(rest, clips):
    sym = _symmetric(rest)
    assert np.abs(sym - rest).max() < 1e-5  # Anny's mid skeleton is symmetric about x = 0 (2.3e-6 m measured)
    m = clips[0]
    mm = A.mirror_motion(m)
    joints, mirrored = _fk(sym, m), _fk(sym, mm)
    expect = joints[:, list(A.MIRROR_JOINTS)] * np.array([-1.0, 1.0, 1.0])
    assert np.abs(mirrored - expect).max() < 1e-9
    assert np.array_equal(mm.contacts, m.contacts[:, list(A.MIRROR_JOINTS)])
    back = A.mirror_motion(mm)
    assert np.allclose(back.global_orient, m.global_orient) and np.allclose(back.body_pose, m.body_pose)
    assert mm.split == m.split and mm.id == m.id


def test_speed_change_scales_the_pelvis_speed(rest, clips):
    walk = next(c for c in clips if "walk_straight" in c.id)
    fast = A.change_speed(walk, 1.25)
    assert fast.fps == pytest.approx(30.0)
    assert abs(fast.n_frames - round(walk.n_frames / 1.25)) <= 1

    def speed(m):
        p = _fk(rest, m)[:, 0, :2]
        return np.linalg.norm(np.diff(p, axis=0), axis=-1).sum() / (m.n_frames - 1)

    assert speed(fast) / speed(walk) == pytest.approx(1.25, rel=0.02)
    with pytest.raises(HCMInputError, match="speed"):
        A.change_speed(walk, 0.0)


def test_physical_copies_are_seeded_and_keep_limits(rest, clips):
    a, src = A.physical_copies(clips, copies=2, speed=(0.8, 1.25), mirror=True, seed=5)
    b, _ = A.physical_copies(clips, copies=2, speed=(0.8, 1.25), mirror=True, seed=5)
    c, _ = A.physical_copies(clips, copies=2, speed=(0.8, 1.25), mirror=True, seed=6)
    assert len(a) == 3 * len(clips) and src[:len(clips)] == list(range(len(clips))) and src[len(clips):len(clips) + 2] == [0, 0]
    assert all(np.array_equal(x.body_pose, y.body_pose) for x, y in zip(a, b))
    assert any(x.n_frames != y.n_frames or not np.array_equal(x.body_pose, y.body_pose) for x, y in zip(a, c))
    lengths = {m.n_frames for m in a[len(clips):]}
    assert len(lengths) > 3  # the speeds differ from copy to copy
    skel = make_skeleton(_symmetric(rest))
    for m in a:  # the procedural library's clips are inside every limit: so are their copies
        assert violations(measure(skel, m)) == [], m.id


def test_smooth_rotations_bounds_and_band():
    g = torch.Generator().manual_seed(0)
    curves = A.smooth_rotations(64, 3000, 20.0, band_hz=1.0, generator=g).double()
    peak = torch.rad2deg(curves.norm(dim=-1).amax(dim=1))
    assert float(peak.max()) <= 20.0 + 1e-4 and float(peak.min()) >= 0.2 * 20.0 - 1e-4
    spec = torch.fft.rfft(curves - curves.mean(dim=1, keepdim=True), dim=1).abs() ** 2
    freq = torch.fft.rfftfreq(3000, d=1 / 30.0)
    assert float(spec[:, freq > 1.5].sum() / spec.sum()) < 1e-3  # nothing above the band but leakage
    again = A.smooth_rotations(64, 3000, 20.0, band_hz=1.0, generator=torch.Generator().manual_seed(0))
    assert torch.equal(again, curves.float())


def test_kinematic_augment_keeps_bones_and_limits(rest, clips):
    ws = motion_windows(clips, rest_joints=rest, stride=64)
    g = torch.Generator().manual_seed(1)
    aug = A.kinematic_augment(ws, still_deg=25.0, root_tilt_deg=10.0, share=1.0, band_hz=1.0, generator=g)
    from test_body_anny import bone_lengths

    assert np.allclose(bone_lengths(aug.joints.double().numpy()), bone_lengths(ws.joints.double().numpy()), atol=1e-5)
    assert torch.equal(aug.transl, ws.transl) and torch.equal(aug.contacts, ws.contacts)
    idx = [HCM24_JOINT_NAMES.index(j) - 1 for j in A.STILL_JOINTS]
    moved = torch.rad2deg(geodesic_angle(aug.local_rot[:, :, idx], ws.local_rot[:, :, idx]))  # (N, W, 9)
    bound = 25.0 * torch.as_tensor(list(A.STILL_JOINTS.values()))
    assert bool((moved <= bound + 1e-3).all()) and float(moved.amax()) > 5.0
    others = [i for i in range(23) if i not in idx]
    assert torch.equal(aug.local_rot[:, :, others], ws.local_rot[:, :, others])
    tilt = torch.rad2deg(geodesic_angle(aug.root_orient, ws.root_orient))
    assert float(tilt.max()) <= 10.0 + 1e-3 and float(tilt.max()) > 1.0
    skel = make_skeleton(_symmetric(rest))
    for n in range(0, len(ws), 7):
        m = Motion(id="t", source="t", fps=30.0, split="train",
                   global_orient=matrix_to_axis_angle(aug.root_orient[n].double().numpy()),
                   body_pose=matrix_to_axis_angle(aug.local_rot[n].double().numpy()), transl=aug.transl[n].double().numpy())
        j2, R = forward(skel, m)
        ang = joint_angles(skel, j2, R, m)
        for key in ("spine_segment", "neck"):
            lo, hi = LIMITS_DEG[key]
            assert ang[key].min() >= lo - 1e-6 and ang[key].max() <= hi + 1e-6, (key, n)
    again = A.kinematic_augment(ws, still_deg=25.0, root_tilt_deg=10.0, share=1.0, band_hz=1.0,
                                generator=torch.Generator().manual_seed(1))
    assert torch.equal(again.local_rot, aug.local_rot)
    half = A.kinematic_augment(ws, still_deg=25.0, root_tilt_deg=10.0, share=0.5, band_hz=1.0,
                               generator=torch.Generator().manual_seed(1))
    same = (half.local_rot == ws.local_rot).flatten(1).all(1)
    assert 0 < int(same.sum()) < len(ws)


def test_shorten_windows_pads_by_holding_and_the_loss_ignores_padding(rest, clips):
    ws = motion_windows(clips[:4], rest_joints=rest, stride=64)
    short = A.shorten_windows(ws, share=1.0, min_frames=30, generator=torch.Generator().manual_seed(2))
    assert short.lengths is not None and bool(((short.lengths >= 30) & (short.lengths < 128)).all())
    for n in range(len(ws)):
        k = int(short.lengths[n])
        assert torch.equal(short.local_rot[n, :k], ws.local_rot[n, :k])
        assert torch.equal(short.local_rot[n, k:], ws.local_rot[n, k - 1].expand(128 - k, 23, 3, 3))
    cfg = replace(T.TrainConfig(), size="t", train_frames=128)
    vae, _ = T.build_models(cfg)
    loss = T.vae_loss(vae, short, cfg, kl_w=0.0, generator=None, sample=False)[0].detach()
    # Targets on padded frames count for nothing: change them and the loss stays.
    junk = replace(short, joints=torch.where(short.valid()[..., None, None], short.joints, short.joints + 5.0))
    loss2 = T.vae_loss(vae, junk, cfg, kl_w=0.0, generator=None, sample=False)[0].detach()
    assert float(loss2) == pytest.approx(float(loss), rel=1e-6)
    full = replace(short, joints=short.joints + 5.0)
    loss3 = T.vae_loss(vae, full, cfg, kl_w=0.0, generator=None, sample=False)[0].detach()
    assert float(loss3) > float(loss) + 1.0


def test_short_clips_are_evaluated_on_their_real_frames(rest, clips):
    m = clips[1]
    short = Motion(id=m.id, source=m.source, fps=30.0, split=m.split, global_orient=m.global_orient[:60],
                   body_pose=m.body_pose[:60], transl=m.transl[:60], contacts=m.contacts[:60])
    ws = evaluation_windows(short, rest_joints=rest)
    assert len(ws) == 1 and ws.lengths.tolist() == [60]
    with pytest.raises(HCMInputError, match="at least 2"):
        evaluation_windows(replace(short, global_orient=short.global_orient[:1], body_pose=short.body_pose[:1],
                                   transl=short.transl[:1], contacts=short.contacts[:1]), rest_joints=rest)

    class Echo:  # a perfect prior on the real frames, wrong by 1 m on the padded ones
        rest_joints = torch.as_tensor(rest, dtype=torch.float32)

        def encode(self, root, local):
            self._last = (root, local)
            return {"mu_root": torch.zeros(root.shape[0], 1), "mu_local": torch.zeros(root.shape[0], 1)}

        def decode(self, zr, zl, t):
            root, local = self._last
            tilt = torch.eye(3).expand_as(root).clone()
            tilt[:, 60:] = torch.tensor([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
            return {"root_orient": torch.where(torch.arange(128)[None, :, None, None] < 60, root, tilt),
                    "local_rot": local}

    assert float(roundtrip_mpjpe(Echo(), ws)[0]) < 1e-3


def test_per_window_bodies_reach_the_translation_network(rest, clips):
    ws = motion_windows(clips[:3], rest_joints=rest, stride=64)
    net = TranslationNet(channels=8, layers=1, kernel=3)
    one = translate(net, ws.root_orient, ws.local_rot, ws.rest_joints, start=ws.transl[:, 0])
    each = translate(net, ws.root_orient, ws.local_rot, ws.rest_joints.expand(len(ws), 24, 3),
                     start=ws.transl[:, 0])
    assert torch.allclose(one["transl"], each["transl"], atol=1e-6)
    tall = ws.rest_joints * 1.15
    body = replace(ws, body_rest=tall.expand(len(ws), 24, 3).contiguous())
    f_mid = local_motion_features(ws.root_orient, ws.local_rot, ws.rest_joints)
    f_tall = local_motion_features(body.root_orient, body.local_rot, body.bodies())
    assert not torch.allclose(f_mid, f_tall)
    l_mid = translation_loss(net, ws)[0].detach()
    l_tall = translation_loss(net, body)[0].detach()
    assert float(l_mid) != float(l_tall)


def test_windows_of_clips_on_their_own_bodies(rest):
    bodies = [rest, rest * 0.9]
    clips = builtin_motions(2, seed=0, n_frames=160, bodies=bodies)
    assert clips[0].id != builtin_motions(2, seed=0, n_frames=160)[0].id or np.allclose(bodies[0], rest)
    ws = windows_from_starts(clips, [[0], [0]], rest_joints=rest, bodies=bodies)
    assert ws.body_rest.shape == (2, 24, 3)
    assert torch.allclose(ws.body_rest[1], torch.as_tensor(rest * 0.9, dtype=torch.float32))
    with pytest.raises(HCMInputError, match="bodies"):
        windows_from_starts(clips, [[0], [0]], rest_joints=rest, bodies=bodies[:1])


@pytest.mark.slow
def test_sampled_bodies_span_the_adult_statures():
    bodies = A.sample_bodies(16, seed=0)
    assert bodies.shape == (16, 24, 3)
    height = bodies[:, 15, 2] - bodies[:, 7:9, 2].min(axis=1)  # head joint over the ankles
    assert height.max() / height.min() > 1.12  # 1.50-1.95 m statures differ by about a quarter
    assert np.array_equal(bodies, A.sample_bodies(16, seed=0))


def test_config_validates_the_augmentation_options():
    assert T.TrainConfig().physical_augmentation() == {} and not T.TrainConfig().kinematic_augmentation()
    on = T.TrainConfig(aug_copies=1, aug_speed_min=0.8, aug_speed_max=1.25, aug_mirror=True)
    assert on.physical_augmentation()["aug_copies"] == 1
    assert T.TrainConfig.from_dict(on.to_dict()) == on
    for bad in ({"aug_copies": -1}, {"aug_speed_min": 2.0, "aug_speed_max": 1.0}, {"aug_share": 1.5},
                {"aug_mirror": 1}, {"short_min": 200}, {"short_share": -0.1}, {"aug_still_deg": math.nan}):
        with pytest.raises(HCMInputError, match=next(iter(bad)).split("_min")[0].split("_max")[0]):
            T.TrainConfig(**bad)


def test_augment_batch_is_the_batch_when_off_and_seeded_when_on(rest, clips):
    ws = motion_windows(clips[:2], rest_joints=rest, stride=64)
    assert T.augment_batch(ws, T.TrainConfig(), 3) is ws
    cfg = T.TrainConfig(aug_still_deg=20.0, aug_root_tilt_deg=8.0, short_share=0.5)
    a, b = T.augment_batch(ws, cfg, 3), T.augment_batch(ws, cfg, 3)
    c = T.augment_batch(ws, cfg, 4)
    assert torch.equal(a.local_rot, b.local_rot) and not torch.equal(a.local_rot, c.local_rot)


def test_weights_from_before_the_augmentations_load_as_unaugmented():
    """Records written before the augmentation options lack their keys, which read as "off" (the documented
    migration: no body conditioning, the leg-ratio scaling in PACE)."""
    from baselines.prior.api import MotionPrior

    new = {"aug_copies", "aug_speed_min", "aug_speed_max", "aug_mirror", "aug_bodies", "aug_still_deg",
           "aug_root_tilt_deg", "aug_share", "aug_band_hz", "short_share", "short_min", "folders_all", "hold_out",
           "folder_repeat", "init"}
    old = {k: v for k, v in T.TrainConfig().to_dict().items() if k not in new}
    assert set(T.TrainConfig().to_dict()) - set(old) == new
    prior = MotionPrior.load()
    prior.config = old
    assert not prior.body_conditioned
    assert T.TrainConfig.from_dict(old) == T.TrainConfig()
