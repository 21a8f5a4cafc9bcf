"""COLMAP SLAM (``hcm-perceive --slam colmap``): the pure helpers, and COLMAP on a short generated
sequence (registered frames, Sim(3) ATE against the path length, the pixel convention of the points)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from baselines.perceive_cli import main as perceive_main
from baselines.perception.slam_colmap import (
    fill_unregistered,
    drop_jumping_frames,
    from_colmap_pixels,
    jumping_frames,
    scene_depth,
    local_contrast,
    offsets_from_path,
    person_mask,
    rotation_offsets_from_path,
    to_colmap_pixels,
)
from evaluation.metrics import ate, path_length
from hcm.geometry import axis_angle_to_matrix
from hcm.io.dataset import Dataset
from hcm.io.observations import read_observations


def test_colmap_pixel_convention():
    """A blob centred on the pixel (30, 20) of docs/conventions.md is where COLMAP's SIFT puts (30.5, 20.5)."""
    pycolmap = pytest.importorskip("pycolmap")
    v, u = np.mgrid[0:64, 0:96]
    img = (0.2 + 0.7 * np.exp(-((u - 30) ** 2 + (v - 20) ** 2) / (2 * 2.5**2))).astype(np.float32)
    extractor = pycolmap.FeatureExtractor.create(pycolmap.FeatureExtractionOptions(), device=pycolmap.Device.cpu)
    keypoints, _ = extractor.extract_from_float32_array(img)
    xy = np.array([[k.x, k.y] for k in keypoints])
    assert len(xy) >= 1
    assert np.allclose(from_colmap_pixels(xy), [30.0, 20.0], atol=0.02)
    assert np.allclose(to_colmap_pixels(from_colmap_pixels(xy)), xy)


def test_person_mask_covers_boxes_with_margin():
    m = person_mask(20, 10, np.array([[4.5, 2.5, 8.5, 5.5]]), margin_px=1.0)
    assert m.dtype == np.uint8 and m.shape == (10, 20)
    # Pixel edges 4.5..8.5 are the pixel columns 5..8; one pixel of margin adds columns 4 and 9.
    assert np.all(m[2:7, 4:10] == 0)
    assert np.all(m[:, :4] == 255) and np.all(m[:, 10:] == 255) and np.all(m[7:] == 255) and np.all(m[:2] == 255)
    assert np.all(person_mask(20, 10, np.zeros((0, 4)), margin_px=3.0) == 255)
    assert np.all(person_mask(20, 10, np.array([[-50.0, -50.0, 50.0, 50.0]]), margin_px=0.0) == 0)


def test_local_contrast_brings_a_faint_texture_to_full_contrast():
    """A texture of a few grey levels comes out at several times its contrast, and in the same pattern
    whatever its gain and offset; a flat frame stays flat (no noise made from nothing)."""
    rng = np.random.default_rng(0)
    texture = 40.0 + 3.0 * rng.standard_normal((60, 80))
    out = local_contrast(texture, sigma_px=8.0, eps=4.0)
    assert out.dtype == np.uint8 and out.shape == (60, 80)
    assert 13.0 < out.std() < 21.0  # 40 * 3 / (3 + eps 4) = 17 grey levels, from 3
    brighter = local_contrast(100.0 + 8.0 * (texture - 40.0), sigma_px=8.0, eps=4.0).astype(int)
    assert np.corrcoef(brighter.ravel(), out.ravel())[0, 1] > 0.99 and brighter.std() > out.std()
    assert np.all(local_contrast(np.full((60, 80), 90.0), sigma_px=8.0) == 128)
    with pytest.raises(ValueError, match=r"\(2, 60, 80\)"):
        local_contrast(np.stack([texture, texture]), sigma_px=8.0)


def test_a_model_of_few_frames_is_no_model():
    from baselines.perception.slam_colmap import ColmapFailed, ColmapOptions, check_model_share

    share = ColmapOptions().min_model_share
    check_model_share(20, 40, share, where="seq")  # half the frames: a camera path
    with pytest.raises(ColmapFailed, match=r"no model of the 40 frames in seq: its largest registers 3, under the 50%"):
        check_model_share(3, 40, share, where="seq")  # the 40-frame pan of docs/perception.md
    with pytest.raises(ColmapFailed, match=r"no model of the 40 frames in seq \(no parallax"):
        check_model_share(0, 40, share, where="seq")
    with pytest.raises(ColmapFailed, match=r"its largest registers 19 after dropping 21 frames whose pose jumps"):
        check_model_share(19, 40, share, where="seq", after="dropping 21 frames whose pose jumps off the path")


def test_colmap_options_name_a_known_mapper():
    from baselines.perception.slam_colmap import MAPPERS, ColmapOptions
    from hcm.errors import HCMInputError

    assert ColmapOptions().mapper in MAPPERS and not ColmapOptions().detect_watermark
    with pytest.raises(HCMInputError, match=r"ColmapOptions.mapper: expected one of incremental, global, got 'glomap'"):
        ColmapOptions(mapper="glomap")
    from baselines.perception.perceive import colmap_source

    # meta.json's source line names the mapper that ran (it said "incremental" under GLOMAP before)
    assert "global mapping (GLOMAP)" in colmap_source(ColmapOptions())
    assert "incremental mapping" in colmap_source(ColmapOptions(mapper="incremental", contrast_sigma_px=0))
    assert "contrast-normalised" in colmap_source(ColmapOptions())
    assert "contrast" not in colmap_source(ColmapOptions(contrast_sigma_px=0))


def test_fill_unregistered_interpolates_and_holds():
    T = 7
    R = axis_angle_to_matrix(np.stack([np.zeros(T), np.zeros(T), np.linspace(0, 0.6, T)], -1))
    C = np.stack([np.arange(T, dtype=float), np.zeros(T), np.ones(T)], -1)
    reg = np.array([False, True, True, False, False, True, False])
    garbage_R, garbage_C = R.copy(), C.copy()
    garbage_R[~reg], garbage_C[~reg] = np.eye(3), 99.0
    R_out, C_out = fill_unregistered(garbage_R, garbage_C, reg)
    assert np.allclose(R_out[1:6], R[1:6], atol=1e-12) and np.allclose(C_out[1:6], C[1:6])  # slerp/linear is exact here
    assert np.allclose(R_out[0], R[1]) and np.allclose(C_out[0], C[1])  # held before the first
    assert np.allclose(R_out[6], R[5]) and np.allclose(C_out[6], C[5])  # and after the last
    with pytest.raises(ValueError):
        fill_unregistered(R, C, np.zeros(T, dtype=bool))


def _walk(T: int, step_m: float, rng: np.random.Generator) -> np.ndarray:
    """``(T, 3)`` centres of a camera walking a curve at ``step_m`` a frame, with 1 mm of jitter."""
    a = np.linspace(0.0, 1.5, T)
    C = np.stack([4.0 * np.cos(a), 4.0 * np.sin(a), 1.6 + 0.05 * np.sin(7 * a)], -1)
    C *= step_m / np.linalg.norm(np.diff(C, axis=0), axis=1).mean()
    return C + rng.normal(0.0, 0.001, C.shape)


def test_a_pose_that_jumps_off_the_path_is_dropped():
    """Rule 2 of jumping_frames: one wrong frame (in the middle, at the ends) goes, its neighbours and a
    smooth path stay; the limit is the share of the scene depth."""
    rng = np.random.default_rng(0)
    T, depth, limit = 300, 5.0, 0.05  # 5 m scene; a 2 cm/frame walk is 0.4% of it a frame
    C = _walk(T, 0.02, rng)
    reg = np.ones(T, dtype=bool)
    assert not jumping_frames(C, reg, depth, max_jump_depth=limit).any()
    bad = C.copy()
    bad[[0, 100, 299]] += [[0.0, 0.0, 0.6], [1.5, 0.0, 0.0], [0.0, -0.4, 0.0]]  # 12%, 30% and 8% of the depth
    bad[200] += [0.0, 0.0, 0.2]  # 4% of the depth: under the limit, kept
    assert np.flatnonzero(jumping_frames(bad, reg, depth, max_jump_depth=limit)).tolist() == [0, 100, 299]
    assert np.flatnonzero(jumping_frames(bad, reg, depth, max_jump_depth=0.03)).tolist() == [0, 100, 200, 299]
    unreg = reg.copy()
    unreg[100] = False  # an unregistered frame's centre is not looked at
    assert np.flatnonzero(jumping_frames(bad, unreg, depth, max_jump_depth=limit)).tolist() == [0, 299]
    with pytest.raises(ValueError, match="positive scene depth"):
        jumping_frames(C, reg, 0.0, max_jump_depth=limit)


def test_offsets_from_the_path_of_centres_and_rotations():
    """Zero on a path the interpolation follows (a line; a constant turn, across a gap), the size of a
    displacement or a turn put on one frame, measured against its kept neighbours (the end frames against
    their one neighbour)."""
    T = 40
    C = np.linspace([0.0, 0.0, 0.0], [3.9, 0.0, 0.0], T)
    R = axis_angle_to_matrix(np.outer(np.arange(T) * 0.02, [0.0, 0.0, 1.0]))  # 0.02 rad a frame about z
    kept = np.delete(np.arange(T), [10, 11, 12])  # a gap: 9 and 13 are neighbours
    np.testing.assert_allclose(offsets_from_path(C, kept, kept[1:-1]), 0.0, atol=1e-12)
    np.testing.assert_allclose(rotation_offsets_from_path(R, kept, np.arange(1, T - 1)), 0.0, atol=1e-7)  # arccos near 0
    C2, R2 = C.copy(), R.copy()
    C2[20] += [0.0, 0.3, 0.4]
    R2[20] = R2[20] @ axis_angle_to_matrix(np.array([0.1, 0.0, 0.0]))  # 0.1 rad about the camera's x
    np.testing.assert_allclose(offsets_from_path(C2, kept, [19, 20, 21]), [0.25, 0.5, 0.25], atol=1e-12)
    off = rotation_offsets_from_path(R2, kept, [11, 20, 21])
    assert off[0] < 1e-7 and abs(off[1] - 0.1) < 1e-9 and 0.04 < off[2] < 0.06  # 21: half of it, from 20 and 22
    # the first frame against its one neighbour: the turn of one step
    np.testing.assert_allclose(rotation_offsets_from_path(R, kept, [0]), [0.02], atol=1e-9)


def test_a_fixed_camera_that_the_mapper_moves_is_held():
    """Rule 1: the 300-frame pan of docs/rendering.md, rebuilt: COLMAP's centres agree to 1e-5 of the scene
    depth, but a 40-frame run alternates with a second centre 0.23 scene depths away, which rule 2 alone
    keeps (it takes the run for a move once a few frames at its edges are gone). A camera that stands
    still and then walks away keeps its walk."""
    T, depth, limit = 300, 43.9, 0.05
    C = np.zeros((T, 3))
    C[52] = [911.6, -111.4, -921.6]  # 30 scene depths away
    run = np.setdiff1d(np.arange(171, 212), [178, 179, 188, 204])  # four frames in the run at the right centre
    C[run] = [5.18, 1.04, -8.52]
    reg = np.ones(T, dtype=bool)
    dropped = jumping_frames(C, reg, depth, max_jump_depth=limit)
    assert np.flatnonzero(dropped).tolist() == sorted([52, *run.tolist()])
    # what rule 2 alone does with it: the spike goes, the run's inner frames stay
    at_rest = C.copy()
    at_rest[:150] += np.linspace(0, 1, 150)[:, None] * [0.0, 0.0, 0.3]  # a slow 30 cm rise: not one centre
    left = jumping_frames(at_rest, reg, depth, max_jump_depth=limit)
    assert left[52] and not left[run].all()
    walk = np.zeros((T, 3))
    walk[200:] = _walk(100, 0.02, np.random.default_rng(1)) - _walk(100, 0.02, np.random.default_rng(1))[0]
    assert not jumping_frames(walk, reg, 5.0, max_jump_depth=limit).any()


def test_drop_jumping_frames_unregisters_and_refills():
    """On a Slam: the dropped frame is not registered, its pose is its neighbours' interpolation, its point
    observations are gone, and a dropped first frame moves the frame the SLAM is expressed in."""
    from hcm.camera import CameraTrajectory
    from hcm.io.observations import Slam

    T = 6
    C = np.stack([0.1 * np.arange(T), np.zeros(T), np.zeros(T)], -1)  # walking along +x, looking down +z
    C[0] += [0.0, 3.0, 0.0]
    C[3] += [0.0, 0.0, 4.0]
    R_wc = np.tile(np.eye(3), (T, 1, 1))
    points = np.array([[0.0, 0.0, 10.0], [1.0, 0.0, 10.0]])  # 10 m in front: the scene depth
    point_obs = np.array([[f, p, 0.0, 0.0] for f in range(T) for p in range(2)])
    slam = Slam.from_trajectory(CameraTrajectory.from_camera_to_world(R_wc, C), points, point_obs,
                                registered=np.ones(T, dtype=bool))
    assert scene_depth(slam) == pytest.approx(10.0, abs=0.5)
    out, dropped = drop_jumping_frames(slam, max_jump_depth=0.05)
    assert np.flatnonzero(dropped).tolist() == [0, 3] and out.registered.tolist() == [False, True, True, False, True, True]
    assert sorted(set(out.point_obs[:, 0].astype(int))) == [1, 2, 4, 5]
    centres = out.trajectory.centers
    assert np.allclose(centres[0], 0.0)  # frame 0, held from frame 1, is the new origin
    assert np.allclose(centres[:, 1:], 0.0) and np.allclose(centres[:, 0], [0.0, 0.0, 0.1, 0.2, 0.3, 0.4])
    assert np.allclose(out.points, points - [0.1, 0.0, 0.0])
    same, none = drop_jumping_frames(out, max_jump_depth=0.05)
    assert same is out and not none.any()


def test_monocular_unit_sets_the_first_frames_depth_to_one_and_keeps_every_projection():
    from hcm.camera import CameraTrajectory
    from hcm.geometry import axis_angle_to_matrix
    from hcm.io.observations import Slam

    from baselines.perception.slam_colmap import monocular_unit

    rng = np.random.default_rng(3)
    T = 20
    R_wc = axis_angle_to_matrix(rng.normal(0.0, 0.05, (T, 3)))
    C = np.stack([0.3 * np.arange(T), np.zeros(T), np.zeros(T)], -1)  # 0.3 units a frame
    points = rng.uniform([-5.0, -3.0, 30.0], [5.0, 3.0, 50.0], (40, 3))  # 30-50 units away
    point_obs = np.array([[f, p, 0.0, 0.0] for f in range(T) for p in range(40)])
    registered = np.ones(T, dtype=bool)
    registered[0] = False  # the unit is set by the first 8 *registered* frames: 1-8
    slam = Slam.from_trajectory(CameraTrajectory.from_camera_to_world(R_wc, C), points, point_obs, registered)
    out, k = monocular_unit(slam, frames=8)
    traj, new = slam.trajectory, out.trajectory
    f, p = point_obs[:, 0].astype(int), point_obs[:, 1].astype(int)
    cam_old = np.einsum("nij,nj->ni", traj.R_cw[f], points[p]) + traj.t_cw[f]
    cam_new = np.einsum("nij,nj->ni", new.R_cw[f], out.points[p]) + new.t_cw[f]
    first = (f >= 1) & (f <= 8)
    assert np.median(cam_new[first, 2]) == pytest.approx(1.0) and k == pytest.approx(1 / np.median(cam_old[first, 2]))
    np.testing.assert_allclose(cam_new[:, :2] / cam_new[:, 2:], cam_old[:, :2] / cam_old[:, 2:], atol=1e-12)
    np.testing.assert_allclose(out.R_wc, slam.R_wc) and np.testing.assert_allclose(out.t_wc, k * slam.t_wc)
    assert out.registered is slam.registered and out.point_obs is slam.point_obs
    # no observation: nothing to set the unit by
    bare = Slam.from_trajectory(traj, points, point_obs[:0], registered)
    assert monocular_unit(bare, frames=8) == (bare, 1.0)


# Sequence 2 of the default seed's 6-sequence benchmark dataset (`--shard 2/6` makes it alone): a handheld
# camera walking 1.4 m in a textured street (docs/perception.md: ATE 0.1% of the path in both runs of
# benchmarks/colmap_slam.py). The arc clip this test used before looks at a dark building wall, which
# leaves COLMAP a tilt/height ambiguity (2.0-2.6% of the path with the contrast normalisation, 0.3-18.5%
# without, in 3 runs each): it measured how well-posed that clip is, not this integration.
SEQ = "seq_00002"


@pytest.fixture(scope="module")
def rendered(tmp_path_factory) -> Path:
    """The handheld sequence above, 40 frames at 640×360 (COLMAP needs the resolution for enough features)."""
    out = tmp_path_factory.mktemp("colmap") / "ds"
    r = subprocess.run([sys.executable, "-m", "generator.cli", "--out", str(out), "--n", "6", "--shard", "2/6",
                        "--seed", "0", "--frames", "40", "--resolution", "640x360", "--quality", "preview",
                        "--workers", "1", "--no-usd"], capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    assert Dataset(out).sequence_names == [SEQ]
    return out


@pytest.mark.slow
def test_colmap_registers_and_tracks_the_camera(rendered, tmp_path):
    obs_dir = tmp_path / "obs"
    assert perceive_main([str(rendered), "--out", str(obs_dir), "--slam", "colmap"]) == 0
    seq = Dataset(rendered).sequence(SEQ)
    obs = read_observations(obs_dir / SEQ, n_frames=seq.n_frames)
    slam = obs.slam
    assert obs.meta["slam"]["source"].startswith("COLMAP")
    # 40 of 40 frames registered in each of 3 runs at this commit and the benchmark's 2; bound 38 of 40.
    assert slam.registered.mean() >= 0.95
    # the jump rule ran (docs/perception.md) and found nothing on a good model (the handheld clip's COLMAP
    # paths of benchmarks/colmap_slam.py lie within 0.7% of the scene depth of the rule's line)
    assert obs.meta["slam"]["jumping_frames"] == []
    assert np.allclose(slam.R_wc[0], np.eye(3), atol=1e-9) and np.allclose(slam.t_wc[0], 0.0, atol=1e-9)
    C_gt = seq.camera.centers
    reg = slam.registered
    ate_m = ate(slam.t_wc[reg], C_gt[reg], with_scale=True).mean() / 1000.0  # the evaluator's Sim(3) ATE
    path = path_length(C_gt)
    print(f"\nCOLMAP on {SEQ}: {slam.registered.sum()} of {len(reg)} frames registered, ATE {ate_m * 1000:.1f} mm "
          f"= {100 * ate_m / path:.3f}% of the {path:.2f} m path")
    # Measured 0.045% of the path with the global mapper and no watermark test (3d8eb64; the incremental
    # mapper gave 0.169%, 0.159% and 0.156% in 3 runs; COLMAP is not byte-repeatable). Bound 0.25%: five
    # times the measured, a tenth of the arc clip's 2.5%.
    assert ate_m < 0.0025 * path, (ate_m, path)
    # The points, seen from the SLAM cameras with the dataset's intrinsics, land on their observations
    # (pixel centres at integers: a half-pixel slip of the COLMAP boundary would show here).
    f, i = slam.point_obs[:, 0].astype(int), slam.point_obs[:, 1].astype(int)
    X = np.einsum("nji,nj->ni", slam.R_wc[f], slam.points[i] - slam.t_wc[f])   # camera frame
    K = seq.camera.K[f]
    uv = np.stack([K[:, 0, 0] * X[:, 0] / X[:, 2] + K[:, 0, 2], K[:, 1, 1] * X[:, 1] / X[:, 2] + K[:, 1, 2]], -1)
    err = np.linalg.norm(uv - slam.point_obs[:, 2:], axis=1)
    print(f"reprojection: {len(err)} observations, median {np.median(err):.3f} px, bias "
          f"{np.round(np.median(uv - slam.point_obs[:, 2:], axis=0), 4)} px")
    # Measured 35,190 observations, median 0.277 px, bias under 0.001 px (global mapper, 3d8eb64; the
    # incremental one's 2 runs: 33,625 and 33,626, 0.309 px); bounds 20,000, 0.5 px and 0.02 px
    # (a half-pixel slip of the boundary would be a bias of 0.5 px).
    assert len(err) > 20000 and np.median(err) < 0.5
    assert abs(np.median(uv - slam.point_obs[:, 2:], axis=0)).max() < 0.02
    # No feature of the tracked people: no observation inside a track box.
    for tr in obs.tracks:
        for frame, (x0, y0, x1, y1) in zip(tr.frames, tr.bbox):
            o = slam.point_obs[slam.point_obs[:, 0] == frame]
            inside = (o[:, 2] > x0) & (o[:, 2] < x1) & (o[:, 3] > y0) & (o[:, 3] < y1)
            assert not inside.any()


@pytest.mark.slow
def test_no_parallax_gives_no_slam_and_exit_1(rendered, tmp_path, capsys):
    """Every frame the same picture (a static camera, no parallax): COLMAP builds no model; the sequence
    keeps its tracks, gets no slam.npz, says why in meta.json, and the command exits 1."""
    import json
    import shutil

    ds = tmp_path / "still"
    shutil.copytree(rendered, ds)
    frames = sorted((ds / SEQ / "rgb").glob("*.png"))
    for f in frames[1:]:
        shutil.copyfile(frames[0], f)
    obs_dir = tmp_path / "obs"
    assert perceive_main([str(ds), "--out", str(obs_dir), "--slam", "colmap"]) == 1
    assert "no slam.npz" in capsys.readouterr().err
    assert (obs_dir / SEQ / "tracks.npz").is_file() and not (obs_dir / SEQ / "slam.npz").exists()
    meta = json.loads((obs_dir / SEQ / "meta.json").read_text())
    assert "no model" in meta["slam"]["failed"] and meta["slam"]["source"].startswith("COLMAP")
    assert read_observations(obs_dir / SEQ, n_frames=40).slam is None
    assert not any(p.name.startswith(".colmap") for p in obs_dir.iterdir())  # scratch removed
