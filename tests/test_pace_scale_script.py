"""``benchmarks/pace_scale.py`` (docs/pace.md, "Where the scale goes"): the true scale it compares with."""

from __future__ import annotations

import numpy as np
from benchmark_scripts import load_benchmark
from scipy.spatial.transform import Rotation


def _script():
    return load_benchmark("pace_scale")


def test_true_scale_undoes_a_similarity_and_is_none_without_motion():
    script = _script()
    rng = np.random.default_rng(0)
    slam = np.cumsum(rng.normal(0, 0.1, (50, 3)), axis=0)
    R = Rotation.from_rotvec([0.3, -0.2, 1.0]).as_matrix()
    true = 4.2 * slam @ R.T + np.array([1.0, 2.0, 0.5])
    assert abs(script.true_scale(slam, true) - 4.2) < 1e-9
    assert script.true_scale(slam, np.zeros((50, 3))) is None


def _fixture_refit(rng, *, n_frames=60):
    """A fixture sequence (two walkers, an arcing camera) and its cameras in a SLAM frame: the true
    cameras moved by a similarity of scale 1 / 3.5 (true scale 3.5), so the SLAM is exact."""
    from hcm.fixtures import make_sequence

    seq = make_sequence(rng, "seq_00000", n_frames=n_frames, n_people=2, width=320, height=180)
    R = Rotation.from_rotvec([0.2, -0.4, 1.3]).as_matrix()
    slam_R_wc = R @ seq.camera.R_wc
    slam_t_wc = (seq.camera.centers @ R.T + np.array([0.5, -1.0, 2.0])) / 3.5
    rows = (np.concatenate([p.frames for p in seq.people]), np.concatenate([p.joints_2d for p in seq.people]),
            np.concatenate([p.joint_visible for p in seq.people]).astype(float))
    return seq, slam_R_wc, slam_t_wc, rows


def test_refit_scale_finds_the_true_scale_from_the_true_people_and_moves_with_a_short_walk():
    script = _script()
    seq, slam_R_wc, slam_t_wc, (frames, uv, w) = _fixture_refit(np.random.default_rng(5))
    assert abs(script.true_scale(slam_t_wc, seq.camera.centers) - 3.5) < 1e-9
    joints = np.concatenate([p.joints_world for p in seq.people])
    # Started from a reference camera that is off in scale, rotation and place, the fit comes back.
    off = Rotation.from_rotvec([0.0, 0.0, 0.1]).as_matrix()
    s = script.refit_scale(slam_R_wc, slam_t_wc, seq.camera.K, frames, joints, uv, w,
                           off @ seq.camera.R_wc, 0.8 * seq.camera.centers @ off.T + 0.3)
    assert abs(s / 3.5 - 1.0) < 2e-3
    short = np.concatenate([script.shorten_walks(p.joints_world, 0.8) for p in seq.people])
    s_short = script.refit_scale(slam_R_wc, slam_t_wc, seq.camera.K, frames, short, uv, w,
                                 seq.camera.R_wc, seq.camera.centers)
    assert abs(s_short / 3.5 - 1.0) > 0.05  # 1.13 here: the people's walk is what the scale is fitted to


def test_shorten_walks_scales_the_horizontal_path_and_keeps_the_body():
    script = _script()
    J = np.random.default_rng(0).normal(size=(40, 24, 3))
    J[:, :, :2] += np.linspace(0, 4, 40)[:, None, None]
    out = script.shorten_walks(J, 0.5)
    np.testing.assert_allclose(out[0], J[0])
    np.testing.assert_allclose(out[:, 0, :2] - out[0, 0, :2], 0.5 * (J[:, 0, :2] - J[0, 0, :2]))
    np.testing.assert_allclose(out - out[:, :1], J - J[:, :1])  # the body about its pelvis, unchanged
    np.testing.assert_allclose(out[..., 2], J[..., 2])
    assert script.path_length_xy(out[:, 0], every=1) < script.path_length_xy(J[:, 0], every=1)
