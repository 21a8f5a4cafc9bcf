"""The GLAMR-style method (baselines/glamr): its camera from the people, and the method end to end."""

from __future__ import annotations

import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from baselines.glamr.camera import camera_positions, level_rotations
from hcm.errors import HCMInputError


def test_level_rotations_recover_each_frames_tilt_and_fill_frames_without_people():
    """Bodies standing upright (up-axis +Z in the world) seen by cameras that pitch and roll: the
    rotations take every camera's gravity to +Z, including frames nobody is seen in."""
    T = 60
    rng = np.random.default_rng(0)
    pitch = np.full(T, -20.0)
    roll = np.full(T, 5.0)
    yaw = np.linspace(0.0, 30.0, T)  # unobservable from the bodies: only the tilt is checked
    R_wc = Rotation.from_euler("ZXY", np.stack([yaw, pitch - 90.0, roll], 1), degrees=True).as_matrix()
    ups_cam = np.einsum("tji,j->ti", R_wc, [0.0, 0.0, 1.0])            # R_wc^T z: gravity in each camera
    seen = [np.arange(0, 20), np.arange(10, 40)]                         # frames 40-59: nobody
    R = level_rotations(T, seen, [ups_cam[f] for f in seen], [rng.uniform(0.5, 1.0, len(f)) for f in seen])
    assert R.shape == (T, 3, 3)
    np.testing.assert_allclose(np.einsum("tij,tj->ti", R, ups_cam), np.tile([0.0, 0.0, 1.0], (T, 1)), atol=1e-9)
    np.testing.assert_allclose(R @ np.swapaxes(R, 1, 2), np.tile(np.eye(3), (T, 1, 1)), atol=1e-12)


def test_level_rotations_average_the_people_of_a_frame():
    """Two people leaning by ±10° about the camera's optical axis average to the true vertical."""
    up = np.array([0.0, -1.0, 0.0])                                       # an upright camera: gravity is −Y
    lean = Rotation.from_rotvec([0.0, 0.0, np.radians(10.0)]).as_matrix()
    f = np.arange(5)
    R = level_rotations(5, [f, f], [np.tile(lean @ up, (5, 1)), np.tile(lean.T @ up, (5, 1))],
                        [np.ones(5), np.ones(5)])
    np.testing.assert_allclose(R[:, 2] @ np.array([0.0, -1.0, 0.0]), np.ones(5), atol=1e-12)


def test_camera_positions_are_exact_where_people_agree():
    """Two tracks, a camera moving at constant velocity, exact targets: the least squares gives every
    camera centre and the second track's start exactly (the first track's start is the origin)."""
    T = 40
    centres = np.stack([np.linspace(0.0, 2.0, T), np.linspace(1.0, 0.5, T), np.full(T, 1.6)], 1)
    starts = np.array([[0.0, 0.0], [3.0, -1.0]])
    frames = [np.arange(0, 30), np.arange(20, 40)]
    rng = np.random.default_rng(1)
    targets, offsets = [], []
    for k, f in enumerate(frames):
        traj = np.concatenate([np.cumsum(rng.normal(0, 0.02, (len(f), 2)), 0), np.full((len(f), 1), 0.9)], 1)
        pelvis_world = traj + np.r_[starts[k], 0.0]
        targets.append(traj)
        offsets.append(pelvis_world - centres[f])                          # R_wc c_pelvis = p_w − c
    c, s, info = camera_positions(T, frames, targets, offsets)
    np.testing.assert_allclose(c, centres, atol=1e-9)
    np.testing.assert_allclose(s, starts, atol=1e-9)
    assert info["position_residual_median_m"] < 1e-9


def test_camera_positions_carry_the_camera_through_frames_without_anybody():
    """Nobody in frames 15-24: the camera there lies on the line between its neighbours."""
    T = 40
    centres = np.stack([np.linspace(0.0, 3.9, T), np.zeros(T), np.full(T, 1.5)], 1)
    frames = [np.r_[np.arange(0, 15), np.arange(25, 40)]]
    traj = np.zeros((len(frames[0]), 3))
    c, _, _ = camera_positions(T, frames, [traj], [traj - centres[frames[0]]])
    np.testing.assert_allclose(c[15:25, 0], centres[15:25, 0], atol=0.05)
    assert np.all(np.diff(c[:, 0]) > 0)


# ---- the method on a tiny sequence --------------------------------------------------------------------


def _read(root: Path):
    from hcm.io.observations import read_observations

    return read_observations(root / "obs" / "seq_00000")


def test_glamr_lowers_its_loss_beats_direct_and_is_deterministic(tiny_obs, tmp_path):
    from baselines.direct import direct_sequence
    from baselines.glamr.method import GlamrOptions, run_glamr
    from evaluation.evaluate import evaluate
    from hcm.io.predictions import write_prediction

    obs = _read(tiny_obs)
    a = run_glamr(obs, GlamrOptions(steps=40))
    st = a.log["stages"][0]
    assert st["total"][-1] < st["total"][0] and len(st["total"]) == 41
    assert set(st["terms"]) == {"2d", "beta", "pose", "smooth", "vae", "consist", "cam_smooth"}
    b = run_glamr(obs, GlamrOptions(steps=40))
    assert np.array_equal(a.prediction.t_cw, b.prediction.t_cw)
    for ta, tb in zip(a.prediction.tracks, b.prediction.tracks):
        assert np.array_equal(ta.joints_world, tb.joints_world)
    # Each track over its whole span; the camera every frame; the refinement moved the camera.
    for tr, o in zip(a.prediction.tracks, sorted(obs.tracks, key=lambda t: t.track_id)):
        assert tr.frames[0] == o.frames[0] and len(tr.frames) == o.frames[-1] - o.frames[0] + 1
    assert a.prediction.R_cw.shape == (len(obs.K), 3, 3)
    assert not np.array_equal(a.variants["init"].t_cw, a.prediction.t_cw)
    write_prediction(tmp_path / "glamr" / "seq_00000.npz", a.prediction)
    write_prediction(tmp_path / "direct" / "seq_00000.npz", direct_sequence(obs))
    glamr = evaluate(tmp_path / "glamr", tiny_obs / "gt", n_bootstrap=10, workers=1).overall
    direct = evaluate(tmp_path / "direct", tiny_obs / "gt", n_bootstrap=10, workers=1).overall
    assert glamr["W-MPJPE"] < direct["W-MPJPE"], (glamr, direct)


def test_hcm_baseline_glamr_never_opens_slam_or_the_dataset(tiny_obs, tmp_path):
    """The same bytes with slam.npz and the dataset folder gone."""
    from baselines.baseline_cli import main

    with_slam = tmp_path / "obs"
    shutil.copytree(tiny_obs / "obs", with_slam)
    without = tmp_path / "obs_noslam"
    shutil.copytree(tiny_obs / "obs", without)
    (without / "seq_00000" / "slam.npz").unlink()
    assert main(["glamr", "--obs", str(with_slam), "--out", str(tmp_path / "a"), "--steps", "3"]) == 0
    gt = tmp_path / "gt_moved"
    shutil.copytree(tiny_obs / "gt", gt)
    shutil.rmtree(tiny_obs / "gt")
    try:
        assert main(["glamr", "--obs", str(without), "--out", str(tmp_path / "b"), "--steps", "3"]) == 0
    finally:
        shutil.copytree(gt, tiny_obs / "gt")
    for sub in ["", "init"]:
        assert (tmp_path / "a" / sub / "seq_00000.npz").read_bytes() == (tmp_path / "b" / sub / "seq_00000.npz").read_bytes()
    assert (tmp_path / "a" / "logs" / "seq_00000.json").is_file()


def test_glamr_bad_input_is_refused_with_one_line(tiny_obs, tmp_path, capsys):
    from baselines.baseline_cli import main
    from baselines.glamr.method import GlamrOptions, run_glamr

    obs = _read(tiny_obs)
    with pytest.raises(HCMInputError, match="intrinsics"):
        run_glamr(replace(obs, K=None), GlamrOptions(steps=1))
    with pytest.raises(HCMInputError, match="no track"):
        run_glamr(replace(obs, tracks=[]), GlamrOptions(steps=1))
    blind = [replace(t, keypoints_2d=t.keypoints_2d * np.array([1.0, 1.0, 0.0])) for t in obs.tracks]
    with pytest.raises(HCMInputError, match="confidence >= 0.05"):
        run_glamr(replace(obs, tracks=blind), GlamrOptions(steps=1))
    assert main(["glamr", "--obs", str(tiny_obs / "obs"), "--out", str(tmp_path / "p"), "--lr", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--lr" in err[0]
