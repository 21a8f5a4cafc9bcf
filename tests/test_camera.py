"""hcm.camera: the one camera trajectory type (numpy) and its torch twin."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from hcm.camera import ROTATION_TOL, CameraTrajectory, CameraTrajectoryTorch
from hcm.errors import HCMInputError
from hcm.fixtures import make_prediction, make_sequence, similarity_camera
from hcm.geometry import axis_angle_to_matrix, camera_centers, invert_pose, look_at_R_cw, project_points
from hcm.io.dataset import CameraTrack
from hcm.io.observations import Slam
from hcm.io.predictions import SequencePrediction

T = 12


def _trajectory(rng: np.random.Generator, n: int = T, *, with_K: bool = True) -> CameraTrajectory:
    """Cameras on a noisy circle looking at points near the origin, with a zoom."""
    a = np.linspace(0, 1.5, n)
    eye = np.stack([6 * np.cos(a), 6 * np.sin(a), 1.5 + 0.1 * rng.standard_normal(n)], -1)
    R_cw = look_at_R_cw(eye, 0.2 * rng.standard_normal((n, 3)))
    K = None
    if with_K:
        K = np.zeros((n, 3, 3))
        f = np.linspace(500, 700, n)
        K[:, 0, 0], K[:, 1, 1], K[:, 0, 1], K[:, 0, 2], K[:, 1, 2], K[:, 2, 2] = f, 1.01 * f, 0.5, 319.5, 239.5, 1.0
    return CameraTrajectory.from_centers(R_cw, eye, K=K)


@pytest.fixture
def traj() -> CameraTrajectory:
    return _trajectory(np.random.default_rng(0))


def _points(rng: np.random.Generator, n: int = 20) -> np.ndarray:
    return rng.uniform(-1.5, 1.5, (n, 3))


def test_round_trip_world_to_camera_and_camera_to_world(traj):
    R_wc, t_wc = traj.inverse()
    assert R_wc is traj.R_wc or np.array_equal(R_wc, traj.R_wc)
    back = CameraTrajectory.from_camera_to_world(R_wc, t_wc, K=traj.K)
    np.testing.assert_allclose(back.R_cw, traj.R_cw, atol=1e-15)
    np.testing.assert_allclose(back.t_cw, traj.t_cw, atol=1e-12)
    # the camera-to-world pose it was made from comes back as it was given
    assert back.R_wc is R_wc and back.t_wc is t_wc
    # against hcm.geometry.invert_pose, both ways
    R_i, t_i = invert_pose(traj.R_cw, traj.t_cw)
    np.testing.assert_allclose(traj.R_wc, R_i, atol=1e-15)
    np.testing.assert_allclose(traj.t_wc, t_i, atol=1e-12)
    # X_world = R_wc X_cam + t_wc undoes X_cam = R_cw X_world + t_cw
    X = _points(np.random.default_rng(1))
    Xc = traj.world_to_camera(X)
    np.testing.assert_allclose(np.einsum("tij,tnj->tni", traj.R_wc, Xc) + traj.t_wc[:, None], np.broadcast_to(X, Xc.shape),
                               atol=1e-12)


def test_centers(traj):
    np.testing.assert_array_equal(traj.centers, camera_centers(traj.R_cw, traj.t_cw))
    np.testing.assert_array_equal(traj.centers, traj.t_wc)
    # the centre is where the camera frame's origin lies
    np.testing.assert_allclose(traj.world_to_camera(traj.centers[:, None])[:, 0], 0.0, atol=1e-12)
    # from_centers puts the cameras where it is told
    again = CameraTrajectory.from_centers(traj.R_cw, traj.centers)
    np.testing.assert_allclose(again.t_cw, traj.t_cw, atol=1e-12)


def test_project_matches_project_points(traj):
    X = np.broadcast_to(_points(np.random.default_rng(2)), (T, 20, 3))
    uv, z = traj.project(X)
    uv2, z2 = project_points(X, traj.K, traj.R_cw, traj.t_cw)
    np.testing.assert_array_equal(uv, uv2)
    np.testing.assert_array_equal(z, z2)
    # (N, 3) points: the same points in every frame
    uv3, z3 = traj.project(X[0])
    np.testing.assert_allclose(uv3, uv, atol=1e-9)
    np.testing.assert_allclose(z3, z, atol=1e-12)
    # behind the camera: NaN pixels
    behind = traj.centers - 1.0 * traj.R_wc[:, :, 2]   # one metre behind each camera
    uvb, zb = traj.project(behind[:, None])
    assert np.all(zb < 0) and np.all(np.isnan(uvb))


def test_rays_go_through_their_pixels(traj):
    uv = np.array([[0.0, 0.0], [320.0, 100.0], [639.0, 479.0]])
    for k in (0, 5, T - 1):
        d = traj.rays(k, uv)
        X = traj.centers[k] + 3.0 * d
        uv_back, z = traj[k].project(X)
        np.testing.assert_allclose(uv_back[0], uv, atol=1e-9)
        np.testing.assert_allclose(z[0], 3.0, atol=1e-12)  # scaled so that the camera-frame z is 1


def test_project_needs_intrinsics():
    traj = _trajectory(np.random.default_rng(3), with_K=False)
    with pytest.raises(HCMInputError, match="has no intrinsics K"):
        traj.project(np.zeros((4, 3)))
    with pytest.raises(HCMInputError, match="has no intrinsics K"):
        traj.rays(0, np.zeros((1, 2)))


@pytest.mark.parametrize("s", [1.0, 0.37, 2.5])
def test_similarity_keeps_every_pixel(traj, s):
    rng = np.random.default_rng(4)
    R, t = axis_angle_to_matrix(rng.standard_normal(3)), rng.standard_normal(3) * 3
    X = _points(rng)
    moved = traj.apply_similarity(s, R, t) if s != 1.0 else traj.apply_se3(R, t)
    X2 = s * X @ R.T + t
    uv, z = traj.project(X)
    uv2, z2 = moved.project(X2)
    np.testing.assert_allclose(uv2, uv, atol=1e-8)
    np.testing.assert_allclose(z2, s * z, atol=1e-10)      # depth scales uniformly
    np.testing.assert_allclose(moved.centers, s * traj.centers @ R.T + t, atol=1e-12)
    assert moved.K is traj.K
    # hcm.fixtures.similarity_camera is this on bare arrays
    R2, t2 = similarity_camera(traj.R_cw, traj.t_cw, s, R, t)
    np.testing.assert_array_equal(R2, moved.R_cw)
    np.testing.assert_array_equal(t2, moved.t_cw)


def test_similarity_refuses_a_bad_transform(traj):
    with pytest.raises(HCMInputError, match="scale s must be a positive number, got -1"):
        traj.apply_similarity(-1.0, np.eye(3), np.zeros(3))
    with pytest.raises(HCMInputError, match=r"apply_similarity: R is not a rotation"):
        traj.apply_similarity(1.0, np.diag([1.0, 1.0, -1.0]), np.zeros(3))
    with pytest.raises(HCMInputError, match=r"t must have shape \(3\), got \(2,\)"):
        traj.apply_se3(np.eye(3), np.zeros(2))


def test_relative_poses(traj):
    R, t = traj.relative(2, 7)
    # a point in camera 7's frame, taken to camera 2's frame
    Xw = _points(np.random.default_rng(5), 5)
    x7 = Xw @ traj.R_cw[7].T + traj.t_cw[7]
    x2 = Xw @ traj.R_cw[2].T + traj.t_cw[2]
    np.testing.assert_allclose(x7 @ R.T + t, x2, atol=1e-12)
    # identity for a frame against itself; vectorised over index arrays
    R0, t0 = traj.relative(4, 4)
    np.testing.assert_allclose(R0, np.eye(3), atol=1e-15)
    np.testing.assert_allclose(t0, 0.0, atol=1e-12)
    Rs, ts = traj.relative(np.arange(T - 1), np.arange(1, T))
    assert Rs.shape == (T - 1, 3, 3) and ts.shape == (T - 1, 3)
    np.testing.assert_allclose(Rs[1], traj.relative(1, 2)[0], atol=1e-15)
    np.testing.assert_allclose(ts[1], traj.relative(1, 2)[1], atol=1e-15)


def test_relative_to_puts_that_camera_at_the_origin(traj):
    rel = traj.relative_to(3)
    np.testing.assert_allclose(rel.R_cw[3], np.eye(3), atol=1e-15)
    np.testing.assert_allclose(rel.centers[3], 0.0, atol=1e-12)
    # the other cameras keep their pose relative to camera 3
    for j in (0, 8):
        R, t = rel.relative(3, j)
        R_ref, t_ref = traj.relative(3, j)
        np.testing.assert_allclose(R, R_ref, atol=1e-14)
        np.testing.assert_allclose(t, t_ref, atol=1e-12)
        np.testing.assert_allclose(rel.R_wc[j], R_ref, atol=1e-14)
        np.testing.assert_allclose(rel.t_wc[j], t_ref, atol=1e-12)


def test_frame_slicing(traj):
    part = traj[2:6]
    assert part.n_frames == 4
    np.testing.assert_array_equal(part.R_cw, traj.R_cw[2:6])
    np.testing.assert_array_equal(part.K, traj.K[2:6])
    one = traj[5]
    assert one.n_frames == 1 and np.array_equal(one.t_cw[0], traj.t_cw[5])
    mask = np.arange(T) % 3 == 0
    np.testing.assert_array_equal(traj[mask].centers, traj.centers[mask])
    wc = CameraTrajectory.from_camera_to_world(traj.R_wc, traj.t_wc)
    np.testing.assert_array_equal(wc[[1, 4]].t_wc, traj.t_wc[[1, 4]])
    with pytest.raises(HCMInputError, match="index frames with one slice"):
        traj[1, 2]


def test_frozen_and_with_intrinsics(traj):
    with pytest.raises(dataclasses.FrozenInstanceError):
        traj.K = None
    bare = traj.with_intrinsics(None)
    assert bare.K is None and bare.R_cw is traj.R_cw
    assert dataclasses.replace(traj, K=None).K is None


def test_float64_and_integer_input():
    traj = CameraTrajectory(R_cw=np.eye(3, dtype=np.float32)[None], t_cw=np.zeros((1, 3), dtype=np.int64))
    assert traj.R_cw.dtype == traj.t_cw.dtype == np.float64


@pytest.mark.parametrize("kwargs, message", [
    ({"R_cw": np.zeros((4, 3)), "t_cw": np.zeros((4, 3))}, r"R_cw must have shape \(T, 3, 3\), got \(4, 3\)"),
    ({"R_cw": np.tile(np.eye(3), (4, 1, 1)), "t_cw": np.zeros((3, 3))}, r"t_cw must have shape \(4, 3\), got \(3, 3\)"),
    ({"R_cw": np.tile(np.eye(3), (4, 1, 1)), "t_cw": np.full((4, 3), np.nan)}, r"t_cw has 12 NaN/inf entries"),
    ({"R_cw": np.tile(np.eye(3), (4, 1, 1)), "t_cw": np.zeros((4, 3)), "K": np.zeros((3, 3))},
     r"K must have shape \(4, 3, 3\), got \(3, 3\)"),
    ({"R_cw": np.tile(np.eye(3), (4, 1, 1)), "t_cw": "nope"}, r"t_cw must be an array of numbers"),
])
def test_bad_input_one_line(kwargs, message):
    with pytest.raises(HCMInputError, match=message) as e:
        CameraTrajectory(**kwargs)
    assert "\n" not in str(e.value) and str(e.value).startswith("CameraTrajectory: ")


def test_rotations_checked_within_a_tolerance():
    R = np.tile(np.eye(3), (5, 1, 1))
    R[3] *= 1.0 + 3 * ROTATION_TOL
    with pytest.raises(HCMInputError, match=r"CameraTrajectory: R_cw frame 3 is not a rotation \(max \|RᵀR - I\| = 0\.0006"):
        CameraTrajectory(R_cw=R, t_cw=np.zeros((5, 3)))
    R[3] = np.diag([1.0, 1.0, -1.0])  # orthonormal but a reflection
    with pytest.raises(HCMInputError, match=r"frame 3 is not a rotation .*\|det - 1\| = 2"):
        CameraTrajectory.from_camera_to_world(R, np.zeros((5, 3)))
    R[3] = np.eye(3) + 0.3 * ROTATION_TOL  # within the tolerance
    CameraTrajectory(R_cw=R, t_cw=np.zeros((5, 3)))


# -- where the project keeps its cameras ------------------------------------------------------------------


def test_camera_track_is_the_trajectory():
    seq = make_sequence(np.random.default_rng(6), "seq_00000", n_frames=10)
    assert CameraTrack is CameraTrajectory and isinstance(seq.camera, CameraTrajectory)
    assert seq.camera.K.shape == (10, 3, 3)
    with pytest.raises(HCMInputError, match="seq_00000: a dataset sequence's camera must be a CameraTrajectory "
                                            "with per-frame intrinsics K, got CameraTrajectory without K"):
        dataclasses.replace(seq, camera=seq.camera.with_intrinsics(None))


def test_slam_trajectory_keeps_the_file_arrays(traj):
    slam = Slam(R_wc=traj.R_wc.copy(), t_wc=traj.t_wc.copy(), points=np.zeros((0, 3)), point_obs=np.zeros((0, 4)))
    cams = slam.trajectory
    assert cams.K is None and cams.R_wc is slam.R_wc and cams.t_wc is slam.t_wc
    np.testing.assert_allclose(cams.R_cw, traj.R_cw, atol=1e-15)
    again = Slam.from_trajectory(cams, slam.points, slam.point_obs)
    assert again.R_wc is slam.R_wc and again.t_wc is slam.t_wc


def test_prediction_camera_property(traj):
    pred = SequencePrediction(name="seq_00000")
    assert pred.camera is None and not pred.has_camera
    pred.camera = traj
    assert pred.has_camera and pred.R_cw is traj.R_cw and pred.t_cw is traj.t_cw
    assert pred.camera.K is None
    np.testing.assert_array_equal(pred.camera.centers, traj.centers)
    pred.camera = None
    assert pred.R_cw is None and pred.t_cw is None
    with pytest.raises(TypeError, match="expected a CameraTrajectory or None"):
        pred.camera = (traj.R_cw, traj.t_cw)


def test_fixture_prediction_camera_is_the_similarity_of_the_truth():
    seq = make_sequence(np.random.default_rng(7), "seq_00000", n_frames=10)
    R, t = axis_angle_to_matrix(np.array([0.2, 0.1, -0.4])), np.array([1.0, -2.0, 0.5])
    pred = make_prediction(seq, np.random.default_rng(8), similarity=(1.5, R, t))
    np.testing.assert_allclose(pred.camera.centers, 1.5 * seq.camera.centers @ R.T + t, atol=1e-12)


# -- the torch twin ------------------------------------------------------------------------------


def _torch(traj: CameraTrajectory) -> CameraTrajectoryTorch:
    return traj.to_torch()


def test_torch_matches_numpy(traj):
    tt = _torch(traj)
    assert tt.n_frames == T and tt.R_cw.dtype == torch.float64
    np.testing.assert_allclose(tt.centers.numpy(), traj.centers, atol=1e-12)
    np.testing.assert_allclose(tt.R_wc.numpy(), traj.R_wc, atol=0)
    np.testing.assert_allclose(tt.t_wc.numpy(), traj.t_wc, atol=1e-12)
    X = _points(np.random.default_rng(9))
    uv, z = tt.project(torch.as_tensor(X))
    uv_np, z_np = traj.project(X)
    np.testing.assert_allclose(uv.numpy(), uv_np, atol=1e-9)
    np.testing.assert_allclose(z.numpy(), z_np, atol=1e-12)
    rng = np.random.default_rng(10)
    R, t = axis_angle_to_matrix(rng.standard_normal(3)), rng.standard_normal(3)
    moved = tt.apply_similarity(0.7, torch.as_tensor(R), torch.as_tensor(t))
    moved_np = traj.apply_similarity(0.7, R, t)
    np.testing.assert_allclose(moved.R_cw.numpy(), moved_np.R_cw, atol=1e-14)
    np.testing.assert_allclose(moved.t_cw.numpy(), moved_np.t_cw, atol=1e-12)
    se3 = tt.apply_se3(torch.as_tensor(R), torch.as_tensor(t)).to_numpy()
    np.testing.assert_allclose(se3.t_cw, traj.apply_se3(R, t).t_cw, atol=1e-12)
    wc = CameraTrajectoryTorch.from_camera_to_world(torch.as_tensor(traj.R_wc), torch.as_tensor(traj.t_wc))
    np.testing.assert_allclose(wc.t_cw.numpy(), traj.t_cw, atol=1e-12)
    back = wc.to_numpy()
    assert isinstance(back, CameraTrajectory) and back.K is None


def test_torch_behind_camera_is_nan_with_finite_gradients(traj):
    tt = _torch(traj[:2])
    behind = torch.as_tensor(traj.centers[:2] - traj.R_wc[:2, :, 2])[:, None]
    front = torch.as_tensor(traj.centers[:2] + 3 * traj.R_wc[:2, :, 2])[:, None]
    X = torch.cat([behind, front], dim=1).requires_grad_(True)
    uv, z = tt.project(X)
    assert torch.isnan(uv[:, 0]).all() and torch.isfinite(uv[:, 1]).all()
    uv[:, 1].sum().backward()
    assert torch.isfinite(X.grad).all() and (X.grad[:, 0] == 0).all()


def test_torch_is_differentiable(traj):
    small = traj[:3]
    X = torch.as_tensor(_points(np.random.default_rng(11), 4), dtype=torch.float64).requires_grad_(True)
    R_wc = torch.as_tensor(small.R_wc).requires_grad_(True)
    t_wc = torch.as_tensor(small.t_wc).requires_grad_(True)
    K = torch.as_tensor(small.K)
    s = torch.tensor(1.3, dtype=torch.float64, requires_grad=True)
    R = torch.as_tensor(axis_angle_to_matrix(np.array([0.1, 0.2, 0.3])))
    t = torch.tensor([0.1, -0.2, 0.3], dtype=torch.float64, requires_grad=True)

    def f(X, R_wc, t_wc, s, t):
        cam = CameraTrajectoryTorch.from_camera_to_world(R_wc, t_wc, K).apply_similarity(s, R, t)
        uv, z = cam.project(s * X @ R.T + t)
        return uv.sum() + z.sum() + cam.centers.sum()

    assert torch.autograd.gradcheck(f, (X, R_wc, t_wc, s, t))


def test_torch_shapes_checked():
    with pytest.raises(HCMInputError, match=r"CameraTrajectoryTorch: t_cw must have shape \(T, 3\) with T = len\(R_cw\), got \(2, 3\)"):
        CameraTrajectoryTorch(R_cw=torch.eye(3).expand(3, 3, 3), t_cw=torch.zeros(2, 3))
    with pytest.raises(HCMInputError, match="has no intrinsics K"):
        CameraTrajectoryTorch(R_cw=torch.eye(3)[None], t_cw=torch.zeros(1, 3)).project(torch.zeros(1, 3))


def test_numpy_users_do_not_load_torch():
    import subprocess
    import sys

    code = "import sys, hcm.camera, hcm.io.dataset, hcm.io.predictions; print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"
