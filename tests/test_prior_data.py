"""baselines.prior.data: canonical windows, the split guard, procedural and folder motion sources."""

from __future__ import annotations

import shutil
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from baselines.prior.data import (
    CONTACT_JOINTS,
    FPS,
    WINDOW,
    WindowSet,
    builtin_motions,
    canonicalize,
    data_version,
    dropped_short,
    folder_motions,
    heading_yaw,
    mid_rest_joints,
    motion_windows,
    rot_z,
)
from hcm.errors import HCMInputError
from hcm.motion import Motion, save_motion
from hcm.motion.procedural import FAMILIES, sample
from hcm.torch_geometry import axis_angle_to_matrix, forward_kinematics

SHARED_CMU = Path(__file__).resolve().parents[2] / "shared" / "data" / "cmu" / "02"


@pytest.fixture(scope="module")
def rest() -> np.ndarray:
    return mid_rest_joints()


def _random_motion(rng: np.random.Generator, T: int, *, split: str = "train", fps: float = 30.0) -> Motion:
    return Motion(id=f"test/random/{rng.integers(1 << 30)}", source="test", fps=fps, split=split,
                  global_orient=rng.normal(0, 1.0, (T, 3)), body_pose=rng.normal(0, 0.3, (T, 23, 3)),
                  transl=rng.normal(0, 1.0, (T, 3)), contacts=rng.random((T, 24)) < 0.5)


def test_mid_rest_skeleton_faces_minus_y(rest):
    assert rest.shape == (24, 3)
    assert np.allclose(rest[0], 0.0)  # hcm.body rest skeletons put the pelvis at the origin
    assert rest[1, 0] > rest[2, 0]  # left hip on +X: facing (left x up) is -Y
    assert mid_rest_joints() is not mid_rest_joints()  # callers get copies of the cached skeleton


def test_canonical_fk_is_rotated_shifted_fk(rest, rng):
    # A rest pelvis off the origin checks the rest0 terms of the SMPL transform.
    rest_off = rest + np.array([0.3, -0.2, 0.9])
    m = _random_motion(rng, 40)
    go = axis_angle_to_matrix(torch.as_tensor(m.global_orient))
    lr = axis_angle_to_matrix(torch.as_tensor(m.body_pose))
    tr = torch.as_tensor(m.transl)
    rest_t = torch.as_tensor(rest_off)
    go_c, tr_c = canonicalize(go, tr, rest_joints=rest_t)
    J, _ = forward_kinematics(rest_t, go, lr, tr)
    Jc, _ = forward_kinematics(rest_t, go_c, lr, tr_c)
    yaw0 = heading_yaw(go[0])
    R = rot_z(-yaw0)
    expect = J @ R.T
    expect = expect - torch.cat([expect[0, 0, :2], expect.new_zeros(1)])
    assert torch.allclose(Jc, expect, atol=1e-5)
    assert torch.allclose(Jc[0, 0, :2], torch.zeros(2, dtype=Jc.dtype), atol=1e-9)
    assert abs(float(heading_yaw(go_c[0]))) < 1e-9
    assert torch.allclose(Jc[..., 2], J[..., 2])  # heights are kept


def test_canonical_frame_is_invariant_to_heading_and_position(rng):
    m = _random_motion(rng, 20)
    go = axis_angle_to_matrix(torch.as_tensor(m.global_orient))
    tr = torch.as_tensor(m.transl)
    rest = torch.as_tensor(rng.normal(0, 0.3, (24, 3)))
    R = rot_z(torch.tensor(2.1, dtype=torch.float64))
    go2 = R @ go
    tr2 = (rest[0] + tr) @ R.T - rest[0] + torch.tensor([5.0, -3.0, 0.0], dtype=torch.float64)
    a = canonicalize(go, tr, rest_joints=rest)
    b = canonicalize(go2, tr2, rest_joints=rest)
    assert torch.allclose(a[0], b[0], atol=1e-9) and torch.allclose(a[1], b[1], atol=1e-9)


def test_canonicalize_numpy_in_numpy_out_and_bad_shapes(rng):
    go = np.tile(np.eye(3), (5, 1, 1))
    g, t = canonicalize(go, rng.normal(size=(5, 3)))
    assert isinstance(g, np.ndarray) and isinstance(t, np.ndarray) and t.shape == (5, 3)
    assert np.allclose(t[0, :2], 0.0)
    with pytest.raises(HCMInputError, match="canonicalize"):
        canonicalize(go, np.zeros((4, 3)))


def test_forward_walk_goes_along_minus_y(rest):
    m = sample("walk_straight", np.random.default_rng(5), n_frames=WINDOW)
    w = motion_windows([m], rest_joints=rest, split=None)
    d = w.joints[0, -1, 0] - w.joints[0, 0, 0]
    assert d[1] < -2.0  # about 4 s of walking
    assert abs(float(d[0])) < 0.2 * abs(float(d[1]))


def test_windows_shapes_counts_and_contacts(rest):
    ms = builtin_motions(3, seed=1, n_frames=300)
    w = motion_windows(ms, rest_joints=rest)
    # 300 frames, stride 32: first frames 0, 32, ..., 160 -> 6 windows a clip.
    assert len(w) == 18 and w.ids == tuple(m.id for m in ms for _ in range(6))
    assert w.root_orient.shape == (18, WINDOW, 3, 3) and w.local_rot.shape == (18, WINDOW, 23, 3, 3)
    assert w.transl.shape == (18, WINDOW, 3) and w.contacts.shape == (18, WINDOW, 8)
    assert w.joints.shape == (18, WINDOW, 24, 3) and w.rest_joints.shape == (24, 3)
    assert all(t.dtype == torch.float32 for t in (w.root_orient, w.local_rot, w.transl, w.contacts, w.joints))
    # Window 1 of clip 0 starts at frame 32: its contacts and local pose are the clip's.
    np.testing.assert_array_equal(w.contacts[1].numpy(), ms[0].contacts[32:32 + WINDOW][:, list(CONTACT_JOINTS)])
    expect = axis_angle_to_matrix(torch.as_tensor(ms[0].body_pose[32:32 + WINDOW])).float()
    assert torch.allclose(w.local_rot[1], expect, atol=1e-6)
    assert torch.allclose(w.joints[:, 0, 0, :2], torch.zeros(18, 2), atol=1e-5)
    # The joints are FK of the rest skeleton with the canonical root.
    J, _ = forward_kinematics(w.rest_joints, w.root_orient, w.local_rot, w.transl)
    assert torch.allclose(J, w.joints, atol=1e-4)
    sub = w.subset(torch.tensor([0, 7]))
    assert len(sub) == 2 and sub.ids == (w.ids[0], w.ids[7]) and torch.equal(sub.transl[1], w.transl[7])
    assert len(w.subset(slice(2, 5))) == 3


def test_short_clips_dropped_and_other_rates_resampled(rest, rng):
    short = _random_motion(rng, WINDOW - 1)
    at60 = _random_motion(rng, 2 * WINDOW + 10, fps=60.0)  # 138 frames at 30 fps: one window
    w = motion_windows([short, at60], rest_joints=rest)
    assert len(w) == 1 and w.ids == (at60.id,)
    assert dropped_short([short, at60]) == 1
    assert abs(FPS - 30.0) < 1e-12


def test_test_split_refused_unless_split_none(rest, rng):
    tr, te = _random_motion(rng, WINDOW, split="train"), _random_motion(rng, WINDOW, split="test")
    with pytest.raises(HCMInputError, match="test split never enters training"):
        motion_windows([tr, te], rest_joints=rest)
    with pytest.raises(HCMInputError, match="split"):
        motion_windows([tr], rest_joints=rest, split="val")
    assert len(motion_windows([tr, te], rest_joints=rest, split=None)) == 2
    assert len(motion_windows([te], rest_joints=rest, split="test")) == 1


def test_builtin_motions_split_families_determinism(capsys):
    ms = builtin_motions(14, seed=3, n_frames=40)  # also builds the planning skeleton once
    t0 = time.perf_counter()
    long = builtin_motions(12, seed=3, n_frames=300)
    rate = len(long) / (time.perf_counter() - t0)
    with capsys.disabled():
        print(f"\nbuiltin_motions: {rate:.1f} clips/s of 300 frames")
    assert all(m.n_frames == 300 and m.split == "train" for m in long)
    assert len(ms) == 14 and all(m.split == "train" for m in ms)
    assert [m.id.split("/")[1] for m in ms] == [FAMILIES[k % 12] for k in range(14)]
    assert [m.id for m in builtin_motions(14, seed=3, n_frames=40)] == [m.id for m in ms]
    assert [m.id for m in builtin_motions(14, seed=4, n_frames=40)] != [m.id for m in ms]
    test = builtin_motions(4, seed=3, n_frames=40, split="test")
    assert all(m.split == "test" for m in test) and not {m.id for m in test} & {m.id for m in ms}
    assert all(m.fps == FPS and m.n_frames == 40 for m in ms + test)
    with pytest.raises(HCMInputError, match="split"):
        builtin_motions(2, seed=0, split="validation")


def test_data_version_is_a_content_hash(rest):
    w = motion_windows(builtin_motions(2, seed=0, n_frames=WINDOW), rest_joints=rest)
    again = motion_windows(builtin_motions(2, seed=0, n_frames=WINDOW), rest_joints=rest)
    assert data_version(w) == data_version(again) and len(data_version(w)) == 64
    t = w.transl.clone()
    t[0, 5, 2] += 1e-3
    changed = WindowSet(root_orient=w.root_orient, local_rot=w.local_rot, transl=t, contacts=w.contacts,
                        joints=w.joints, rest_joints=w.rest_joints, ids=w.ids)
    assert data_version(changed) != data_version(w)
    renamed = WindowSet(**{**w.__dict__, "ids": tuple(i + "x" for i in w.ids)})
    assert data_version(renamed) != data_version(w)


@pytest.mark.skipif(not SHARED_CMU.is_dir(), reason="shared CMU clips not present")
def test_folder_motions_cmu_and_motion_npz(tmp_path, rest, rng):
    for f in ("02.asf", "02_05.amc"):
        shutil.copy(SHARED_CMU / f, tmp_path / f)
    sub = tmp_path / "more"
    sub.mkdir()
    extra = _random_motion(rng, 50, fps=60.0)
    save_motion(sub / "clip.npz", extra)
    ms = folder_motions(tmp_path)
    assert [m.id for m in ms] == ["cmu/02_05", extra.id]
    assert all(m.fps == FPS for m in ms) and ms[1].n_frames == 25
    assert ms[0].split in ("train", "test") and ms[0].n_frames > WINDOW
    w = motion_windows(ms, rest_joints=rest, split=None)
    assert len(w) >= 1 and set(w.ids) == {"cmu/02_05"}  # the 25-frame clip is too short


def test_folder_motions_bad_input(tmp_path):
    with pytest.raises(HCMInputError, match="not a folder"):
        folder_motions(tmp_path / "missing")
    with pytest.raises(HCMInputError, match="no motion files"):
        folder_motions(tmp_path)
    (tmp_path / "05_01.amc").write_text(":FULLY-SPECIFIED\n")
    with pytest.raises(HCMInputError, match="asf"):
        folder_motions(tmp_path)
