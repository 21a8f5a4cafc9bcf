"""Simulated perception (hcm-perceive): determinism, the detectors' error models, tracks, SLAM, presets."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import spearmanr

from baselines.perceive_cli import main as perceive_main
from baselines.perception.bodies import simulate_bodies, to_camera_frame
from baselines.perception.keypoints import keypoint_sigma, simulate_keypoints
from baselines.perception.noise import PRESETS, NoisePreset, get_preset
from baselines.perception.perceive import perceive_dataset, perceive_sequence
from baselines.perception.slam_sim import cast_rays, ground_plane, simulate_slam
from baselines.perception.tracks import assign_tracks
from hcm.errors import HCMInputError
from hcm.errors import FormatError
from hcm.fixtures import make_dataset
from hcm.geometry import axis_angle_to_matrix, camera_centers, rotation_angle, umeyama
from hcm.io.dataset import read_sequence
from hcm.io.observations import read_observations, read_observations_record


@pytest.fixture(scope="module")
def fixture_data(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("perc") / "gt"
    make_dataset(root, np.random.default_rng(11), n_sequences=2, n_frames=40, n_people=2, width=320, height=180)
    return root


@pytest.fixture(scope="module")
def seq(fixture_data):
    return read_sequence(fixture_data / "seq_00000")


def test_same_seed_same_bytes_other_seed_differs(fixture_data, tmp_path):
    for name, seed in (("a", 3), ("b", 3), ("c", 4)):
        perceive_dataset(fixture_data, tmp_path / name, noise="paper", seed=seed)
    files = sorted(p.relative_to(tmp_path / "a") for p in (tmp_path / "a").rglob("*") if p.is_file())
    assert {f.name for f in files} == {"observations.json", "intrinsics.npz", "tracks.npz", "slam.npz", "meta.json"}
    assert len(files) == 9
    for f in files:
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f
    assert (tmp_path / "a" / files[-1]).read_bytes() != (tmp_path / "c" / files[-1]).read_bytes()
    obs = read_observations(tmp_path / "a" / "seq_00000", n_frames=40)
    assert obs.meta["noise"] == "paper" and obs.meta["seed"] == 3
    assert NoisePreset.from_dict(obs.meta["noise_params"]) == PRESETS["paper"]


def test_a_sequence_gets_its_own_noise_whatever_else_the_folder_holds(fixture_data, tmp_path):
    """A dataset made in parts (``hcm-generate --only``) lists seq_00001 first: its observations must
    still be those of the whole dataset's seq_00001 (its own index's noise streams, not its place)."""
    import json
    import shutil

    part = tmp_path / "part"
    shutil.copytree(fixture_data, part)
    shutil.rmtree(part / "seq_00000")
    index = json.loads((part / "index.json").read_text())
    index["sequences"] = [e for e in index["sequences"] if e["name"] != "seq_00000"]
    (part / "index.json").write_text(json.dumps(index))
    perceive_dataset(fixture_data, tmp_path / "whole", noise="paper", seed=0)
    perceive_dataset(part, tmp_path / "parted", noise="paper", seed=0)
    for f in ("tracks.npz", "slam.npz", "meta.json"):
        assert (tmp_path / "whole" / "seq_00001" / f).read_bytes() == (tmp_path / "parted" / "seq_00001" / f).read_bytes()
    assert json.loads((tmp_path / "parted" / "seq_00001" / "meta.json").read_text())["sequence_index"] == 1
    # the index comes from meta.json where the sequence says it; a broken one is named, not guessed
    meta = json.loads((part / "seq_00001" / "meta.json").read_text())
    (part / "seq_00001" / "meta.json").write_text(json.dumps({**meta, "index": "one"}))
    with pytest.raises(FormatError, match=r"meta.json: key 'index'"):
        perceive_dataset(part, tmp_path / "broken", noise="paper", seed=0)


def test_preset_round_trip_and_bad_names():
    for p in PRESETS.values():
        assert NoisePreset.from_dict(p.to_dict()) == p
    with pytest.raises(HCMInputError, match="--noise"):
        get_preset("medium")
    with pytest.raises(HCMInputError, match="unknown key"):
        NoisePreset.from_dict({"name": "x", "kp_sigma": 1.0})


def test_camera_frame_conversion_matches_anny():
    """cam_global_orient = R_cw R_world and cam_transl put Anny's joints at R_cw X_world + t_cw."""
    from hcm.body import get_body_model

    body = get_body_model("anny")
    rng = np.random.default_rng(0)
    T = 5
    go, bp = rng.normal(0, 0.5, (T, 3)), rng.normal(0, 0.2, (T, 23, 3))
    tr, phen = rng.normal(0, 2, (T, 3)), rng.uniform(0.2, 0.8, 6)
    R_cw, t_cw = axis_angle_to_matrix(rng.normal(0, 1, (T, 3))), rng.normal(0, 3, (T, 3))
    world = body.joints(phen, go, bp, tr)
    rest_pelvis = body.rest_joints(phen)[0]
    cam_go, cam_tr = to_camera_frame(go, tr, rest_pelvis, R_cw, t_cw)
    cam = body.joints(phen, cam_go, bp, cam_tr)
    assert np.allclose(cam, np.einsum("tij,tnj->tni", R_cw, world) + t_cw[:, None], atol=1e-6)
    # The same with a rest pelvis off the origin (another body model): the formula keeps the pivot.
    off = np.array([0.1, -0.2, 0.9])
    cam_go2, cam_tr2 = to_camera_frame(go, tr, off, R_cw, t_cw)
    assert np.allclose(cam_go2, cam_go) and np.allclose(cam_tr2 + off, np.einsum("tij,tj->ti", R_cw, off + tr) + t_cw)


def test_keypoint_confidence_tracks_error_and_drops(seq):
    p = seq.people[0]
    W, H = seq.meta["width"], seq.meta["height"]
    kp = simulate_keypoints(np.random.default_rng(1), p.joints_2d, p.joint_visible, p.bbox, p.visible_fraction,
                            W, H, PRESETS["paper"])
    reported = kp[..., 2] > 0
    err = np.linalg.norm(kp[..., :2] - p.joints_2d, axis=-1)
    rho = spearmanr(kp[..., 2][reported], err[reported]).statistic
    assert rho < -0.2, rho
    inside = np.isfinite(p.joints_2d).all(-1) & (p.joints_2d[..., 0] >= -0.5) & (p.joints_2d[..., 0] <= W - 0.5) \
        & (p.joints_2d[..., 1] >= -0.5) & (p.joints_2d[..., 1] <= H - 0.5)
    assert np.all(kp[~inside] == 0.0)
    assert np.all(np.isfinite(kp))


def test_keypoint_noise_grows_for_small_and_occluded_people():
    pr = PRESETS["paper"]
    big, small = np.array([[0, 0, 50, 400.0]]), np.array([[0, 0, 5, 20.0]])
    vis = np.ones((1, 24), bool)
    s_big = keypoint_sigma(big, np.ones(1), vis, pr)[0, 0] / 400
    s_small = keypoint_sigma(small, np.ones(1), vis, pr)[0, 0] / 20
    assert s_small > 2 * s_big  # relative to the box
    half = keypoint_sigma(big, np.array([0.5]), vis, pr)[0, 0]
    occl = keypoint_sigma(big, np.ones(1), ~vis, pr)[0, 0]
    assert half > keypoint_sigma(big, np.ones(1), vis, pr)[0, 0] * 1.5 and occl > 2 * s_big * 400
    # Measured, not only the std: a small person's keypoints are worse relative to its box.
    rng = np.random.default_rng(2)
    pts = np.zeros((2000, 24, 2)) + 10
    e_small = np.abs(simulate_keypoints(rng, pts, np.ones((2000, 24), bool), np.repeat(small, 2000, 0),
                                        np.ones(2000), 1000, 1000, pr)[..., 0] - 10).mean() / 20
    e_big = np.abs(simulate_keypoints(rng, pts, np.ones((2000, 24), bool), np.repeat(big, 2000, 0),
                                      np.ones(2000), 1000, 1000, pr)[..., 0] - 10).mean() / 400
    assert e_small > 2 * e_big


def _body_errors(seq, preset) -> tuple[float, float, float]:
    """Mean local-pose angle (rad), root angle (rad) and relative depth error of person 0."""
    from hcm.body import get_body_model

    p, c = seq.people[0], seq.camera
    rest = get_body_model("anny").rest_joints(p.phenotype)[0]
    out = simulate_bodies(np.random.default_rng(4), global_orient=p.global_orient, body_pose=p.body_pose,
                          transl=p.transl, phenotype=p.phenotype, rest_pelvis=rest, R_cw=c.R_cw[p.frames],
                          t_cw=c.t_cw[p.frames], visible_fraction=p.visible_fraction, preset=preset)
    go, tr = to_camera_frame(p.global_orient, p.transl, rest, c.R_cw[p.frames], c.t_cw[p.frames])
    pose = rotation_angle(np.swapaxes(axis_angle_to_matrix(out["body_pose"]), -1, -2) @ axis_angle_to_matrix(p.body_pose))
    root = rotation_angle(np.swapaxes(axis_angle_to_matrix(out["cam_global_orient"]), -1, -2) @ axis_angle_to_matrix(go))
    depth = np.abs(out["cam_transl"][:, 2] - tr[:, 2]) / tr[:, 2]
    return float(pose.mean()), float(root.mean()), float(depth.mean())


def test_presets_ordered_in_the_errors_they_cause(seq):
    W, H = seq.meta["width"], seq.meta["height"]
    p = seq.people[0]
    kp_err, body_err, ate = [], [], []
    for name in ("low", "paper", "high"):
        pr = PRESETS[name]
        kp = simulate_keypoints(np.random.default_rng(1), p.joints_2d, p.joint_visible, p.bbox, p.visible_fraction,
                                W, H, pr)
        ok = kp[..., 2] > 0
        kp_err.append(np.linalg.norm(kp[..., :2] - p.joints_2d, axis=-1)[ok].mean())
        body_err.append(_body_errors(seq, pr))
        slam, _ = simulate_slam(np.random.default_rng(2), seq.camera, np.zeros(seq.n_frames), W, H, pr)
        pred, gt = camera_centers(np.swapaxes(slam.R_wc, -1, -2), -np.einsum("tji,tj->ti", slam.R_wc, slam.t_wc)), \
            seq.camera.centers
        s, R, t = umeyama(pred, gt)
        ate.append(np.linalg.norm(s * pred @ R.T + t - gt, axis=1).mean())
    assert kp_err[0] < kp_err[1] < kp_err[2], kp_err
    for k in range(3):
        assert body_err[0][k] < body_err[1][k] < body_err[2][k], body_err
    assert ate[0] < ate[1] < ate[2], ate


def test_tracks_follow_identities_drop_small_and_switch():
    n = 30
    frames = [np.arange(n), np.arange(5, n)]
    boxes = [np.tile([10, 10, 50, 100.0], (n, 1)), np.tile([30, 10, 70, 100.0], (n - 5, 1))]
    vf = [np.ones(n), np.ones(n - 5)]
    vf[0][10:14] = 0.05
    clean = assign_tracks(np.random.default_rng(0), frames, boxes, vf, n, PRESETS["paper"])
    assert [(tid, {p for p, _ in rows}) for tid, rows in clean] == [(0, {0}), (1, {1})]
    assert [r for _, r in clean[0][1]] == [r for r in range(n) if not 10 <= r < 14]
    swapped = assign_tracks(np.random.default_rng(0), frames, boxes, vf, n, replace(PRESETS["paper"], switch_p=1.0))
    assert any(len({p for p, _ in rows}) == 2 for _, rows in swapped)  # a track that changes person
    frag = assign_tracks(np.random.default_rng(0), frames, boxes, vf, n, replace(PRESETS["paper"], fragment_p=0.2))
    assert len(frag) > 2 and sum(len(r) for _, r in frag) == sum(len(r) for _, r in clean)


def test_slam_frame_scale_drift_and_points(seq):
    W, H = seq.meta["width"], seq.meta["height"]
    pr = PRESETS["paper"]
    slam, scale = simulate_slam(np.random.default_rng(3), seq.camera, np.zeros(seq.n_frames), W, H, pr,
                                surface=ground_plane)
    assert np.allclose(slam.R_wc[0], np.eye(3)) and np.allclose(slam.t_wc[0], 0)
    assert len(slam.points) > 50 and len(slam.point_obs) > 10 * len(slam.points)
    # Without drift the points lie on the ground (z = 0) in the world: map them back with the exact SLAM
    # frame. With the paper's drift the map drifts with the poses (each point placed through its
    # keyframe's pose, tests/test_slam_sim.py), so only the points of the first keyframe stay on it.
    R0, t0 = seq.camera.R_cw[0], seq.camera.t_cw[0]
    still = replace(pr, slam_trans_step=0.0, slam_trans_motion=0.0, slam_rot_step=0.0, slam_jitter=0.0)
    flat, s_flat = simulate_slam(np.random.default_rng(3), seq.camera, np.zeros(seq.n_frames), W, H, still,
                                 surface=ground_plane)
    world = (flat.points / s_flat - t0) @ R0
    assert abs(np.median(world[:, 2])) < 0.01 and np.abs(world[:, 2]).max() < 0.2
    drifted = (slam.points / scale - t0) @ R0
    assert np.abs(drifted[:, 2]).max() > np.abs(world[:, 2]).max()
    f, i = slam.point_obs[:, 0].astype(int), slam.point_obs[:, 1].astype(int)
    assert np.all((slam.point_obs[:, 2] > -5) & (slam.point_obs[:, 2] < W + 5))
    assert f.max() < seq.n_frames and i.max() < len(slam.points)
    # People covering the image make the drift larger.
    drift = []
    for cover in (0.0, 0.8):
        s2, sc = simulate_slam(np.random.default_rng(3), seq.camera, np.full(seq.n_frames, cover), W, H, pr)
        C = camera_centers(np.swapaxes(s2.R_wc, -1, -2), -np.einsum("tji,tj->ti", s2.R_wc, s2.t_wc)) / sc
        exact = (seq.camera.centers @ R0.T + t0)
        drift.append(np.linalg.norm(C - exact, axis=1).mean())
    assert drift[1] > 2 * drift[0]


def test_ray_casting_hits_spheres_and_planes():
    origins = np.array([[0, 0, 5.0], [0, 0, 5.0], [0, 0, 5.0]])
    dirs = np.array([[0, 0, -1.0], [1, 0, 0.0], [0.6, 0, -0.8]])
    def surface(p):
        return np.minimum(p[:, 2], np.linalg.norm(p - [0, 0, 2.0], axis=1) - 1.0)
    hits = cast_rays(origins, dirs, surface)
    assert np.allclose(hits[0], [0, 0, 3.0], atol=5e-3)          # sphere top
    assert np.all(np.isnan(hits[1]))                              # parallel to the ground: no hit
    assert abs(hits[2, 2]) < 5e-3 and hits[2, 0] > 3.0            # misses the sphere, lands on the ground


def test_rays_land_on_a_generator_scene():
    """SLAM points of a generated sequence come from its scene (spec.json): terrain and obstacles."""
    from generator.scenes import sample_scene
    from generator.spec import scene_from_dict
    from baselines.perception.slam_sim import scene_distance

    scene = scene_from_dict(sample_scene("plaza", np.random.default_rng(0)).to_dict())
    rng = np.random.default_rng(1)
    dirs = rng.normal(size=(300, 3))
    dirs[:, 2] = -0.3 * np.abs(dirs[:, 2])
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    hits = cast_rays(np.tile([0.0, 0.0, 1.6], (300, 1)), dirs, scene_distance(scene))
    ok = np.isfinite(hits[:, 0])
    assert ok.mean() > 0.8
    gap_ground = np.abs(hits[ok, 2] - scene.terrain_height(hits[ok, :2]))
    gap_obstacle = np.abs(scene.obstacle_distance(hits[ok]))
    assert np.all(np.minimum(gap_ground, gap_obstacle) < 5e-3)
    assert np.any(gap_obstacle < 5e-3) and np.any(gap_ground < 5e-3)  # both kinds of surface are seen


def test_cli_colmap_refuses_a_dataset_without_frames_and_runs(fixture_data, tmp_path, capsys):
    # The fixture dataset has ground truth but no rendered frames: COLMAP has nothing to run on.
    assert perceive_main([str(fixture_data), "--out", str(tmp_path / "o"), "--slam", "colmap"]) == 2
    err = capsys.readouterr().err
    assert "rgb" in err and "000000.png" in err and "Traceback" not in err
    assert perceive_main([str(fixture_data), "--out", str(tmp_path / "o"), "--noise", "low", "--seed", "2"]) == 0
    obs = read_observations(tmp_path / "o" / "seq_00001", n_frames=40)
    assert obs.meta["noise"] == "low" and len(obs.tracks) >= 1 and obs.slam is not None


def test_cli_out_naming_a_file_exits_2_with_one_line_before_anything(fixture_data, tmp_path, capsys):
    (tmp_path / "afile").write_text("keep me")
    assert perceive_main([str(fixture_data), "--out", str(tmp_path / "afile")]) == 2
    captured = capsys.readouterr()
    assert captured.err.strip().splitlines() == [
        f"hcm-perceive: {tmp_path / 'afile'}: expected a folder for the observations (--out), got an existing file"]
    assert "sequences" not in captured.out and (tmp_path / "afile").read_text() == "keep me"


def test_cli_bad_sequences_or_seed_leave_earlier_observations_as_they_were(fixture_data, tmp_path, capsys):
    """Reliability table: an unknown ``--sequences`` name rewrote observations.json (with the new run's noise
    over the old run's files) before it was refused; ``--seed -1`` was a traceback from numpy."""
    obs = tmp_path / "o"
    perceive_dataset(fixture_data, obs, noise="paper", seed=0)
    before = {p.name: p.read_bytes() for p in obs.rglob("*") if p.is_file()}
    capsys.readouterr()
    assert perceive_main([str(fixture_data), "--out", str(obs), "--noise", "low", "--sequences", "seq_00009"]) == 2
    assert perceive_main([str(fixture_data), "--out", str(obs), "--seed", "-1"]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        f"hcm-perceive: {fixture_data / 'index.json'}: key 'sequences': expected a sequence named 'seq_00009', got none",
        "hcm-perceive: --seed: expected an integer in [0, 2**64), got -1"]
    assert {p.name: p.read_bytes() for p in obs.rglob("*") if p.is_file()} == before


def test_cli_out_under_a_file_exits_2_before_anything(fixture_data, tmp_path, capsys):
    """Reliability table: ``--out FILE/obs`` was a NotADirectoryError traceback."""
    (tmp_path / "afile").write_text("keep me")
    assert perceive_main([str(fixture_data), "--out", str(tmp_path / "afile" / "obs")]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        f"hcm-perceive: {tmp_path / 'afile' / 'obs'}: expected a folder for the observations (--out), got a path "
        f"under the file {tmp_path / 'afile'}"]
    assert (tmp_path / "afile").read_text() == "keep me"


def test_perceive_sequence_tracks_carry_ground_truth_frames(seq):
    obs = perceive_sequence(seq, 0, noise="paper", seed=0)
    assert len(obs.tracks) == len(seq.people)
    keeps = [p.frames[p.visible_fraction >= PRESETS["paper"].min_visible_fraction] for p in seq.people]
    order = np.argsort([k[0] for k in keeps], kind="stable")  # track ids follow first appearance
    for t, i in zip(obs.tracks, order):
        keep = keeps[i]
        assert np.array_equal(t.frames, keep)
        assert t.keypoints_2d.shape == (len(keep), 24, 3) and np.all((t.phenotype >= 0) & (t.phenotype <= 1))


def test_observations_carry_intrinsics_body_model_and_a_record(fixture_data, tmp_path):
    """A method needs neither camera.npz (the true poses) nor the dataset's meta.json: the intrinsics, the
    image size and the body model come with the observations; observations.json names the dataset."""
    perceive_dataset(fixture_data, tmp_path / "o", noise="low", seed=5)
    for name in ("seq_00000", "seq_00001"):
        gt = read_sequence(fixture_data / name)
        obs = read_observations(tmp_path / "o" / name)  # no n_frames: T comes from intrinsics.npz
        assert obs.n_frames == gt.n_frames == 40
        assert obs.K.dtype == np.float64 and np.array_equal(obs.K, gt.camera.K)
        assert obs.image_size == (gt.meta["width"], gt.meta["height"]) == (320, 180)
        assert obs.meta["body_model"] == gt.meta.get("body_model", "anny")
        assert len(obs.slam.R_wc) == 40
    record = read_observations_record(tmp_path / "o")
    assert record["format"] == "hcm-observations" and record["version"] == 1
    assert record["dataset"] == str(fixture_data.resolve()) and Path(record["dataset"]).is_absolute()
    assert record["dataset_sequences"] == ["seq_00000", "seq_00001"]
    assert record["noise"] == "low" and record["seed"] == 5 and record["slam"] == "simulated"
