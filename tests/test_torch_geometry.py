"""The torch geometry twins agree with the numpy originals and have finite gradients."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from hcm import geometry as g
from hcm import kinematics
from hcm import torch_geometry as tg


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)


def test_axis_angle_to_matrix_matches_numpy(rng):
    aa = rng.normal(size=(50, 3)) * rng.uniform(0, 3, size=(50, 1))
    aa[:3] = [[0, 0, 0], [1e-7, 0, 0], [0, 2e-5, -1e-5]]  # the Taylor branch
    got = tg.axis_angle_to_matrix(torch.tensor(aa)).numpy()
    np.testing.assert_allclose(got, g.axis_angle_to_matrix(aa), atol=1e-12)


def test_axis_angle_gradient_finite_at_zero():
    aa = torch.zeros(4, 3, dtype=torch.float64, requires_grad=True)
    tg.axis_angle_to_matrix(aa).sum().backward()
    assert torch.isfinite(aa.grad).all()
    # d R / d a at 0 is the skew generator: the gradient of sum(R) is zero by symmetry.
    assert torch.allclose(aa.grad, torch.zeros_like(aa.grad))
    assert torch.autograd.gradcheck(tg.axis_angle_to_matrix, (torch.full((2, 3), 1e-6, dtype=torch.float64, requires_grad=True),))
    assert torch.autograd.gradcheck(tg.axis_angle_to_matrix, (torch.tensor([[0.3, -1.2, 0.5]], dtype=torch.float64, requires_grad=True),))


def test_rot6d_round_trip_matches_numpy(rng):
    R = g.axis_angle_to_matrix(rng.normal(size=(20, 3)))
    d6 = tg.matrix_to_rot6d(torch.tensor(R))
    np.testing.assert_allclose(d6.numpy(), g.matrix_to_rot6d(R), atol=1e-12)
    noisy = d6 + 0.05 * torch.tensor(rng.normal(size=(20, 6)))
    np.testing.assert_allclose(tg.rot6d_to_matrix(noisy).numpy(), g.rot6d_to_matrix(noisy.numpy()), atol=1e-12)
    np.testing.assert_allclose(tg.rot6d_to_matrix(d6).numpy(), R, atol=1e-12)


@pytest.mark.parametrize("axis_angle", [False, True])
def test_forward_kinematics_matches_numpy(rng, axis_angle):
    T = 7
    rest = rng.normal(size=(24, 3))
    go = rng.normal(size=(T, 3))
    bp = rng.normal(size=(T, 23, 3))
    tr = rng.normal(size=(T, 3))
    want_j, want_R = kinematics.forward_kinematics(rest, g.axis_angle_to_matrix(go), g.axis_angle_to_matrix(bp), tr)
    if axis_angle:
        args = (torch.tensor(go), torch.tensor(bp))
    else:
        args = (torch.tensor(g.axis_angle_to_matrix(go)), torch.tensor(g.axis_angle_to_matrix(bp)))
    j, R = tg.forward_kinematics(torch.tensor(rest), *args, torch.tensor(tr), axis_angle=axis_angle)
    np.testing.assert_allclose(j.numpy(), want_j, atol=1e-12)
    np.testing.assert_allclose(R.numpy(), want_R, atol=1e-12)


def test_forward_kinematics_broadcasts_people_and_frames(rng):
    P, T = 3, 5
    rest = rng.normal(size=(P, 1, 24, 3))
    go = g.axis_angle_to_matrix(rng.normal(size=(P, T, 3)))
    bp = g.axis_angle_to_matrix(rng.normal(size=(P, T, 23, 3)))
    tr = rng.normal(size=(T, 3))  # shared by the people
    want, _ = kinematics.forward_kinematics(rest, go, bp, tr)
    got, _ = tg.forward_kinematics(*(torch.tensor(x) for x in (rest, go, bp, tr)))
    assert got.shape == (P, T, 24, 3)
    np.testing.assert_allclose(got.numpy(), want, atol=1e-12)


def test_forward_kinematics_gradients_finite(rng):
    rest = torch.tensor(rng.normal(size=(24, 3)), requires_grad=True)
    go = torch.zeros(4, 3, dtype=torch.float64, requires_grad=True)
    bp = torch.zeros(4, 23, 3, dtype=torch.float64, requires_grad=True)
    tr = torch.zeros(4, 3, dtype=torch.float64, requires_grad=True)
    j, _ = tg.forward_kinematics(rest, go, bp, tr, axis_angle=True)
    j.square().sum().backward()
    for x in (rest, go, bp, tr):
        assert torch.isfinite(x.grad).all()
    assert float(go.grad.abs().sum()) > 0  # the root rotation moves the joints


def test_forward_kinematics_gradcheck(rng):
    rest = torch.tensor(rng.normal(size=(24, 3)))
    tr = torch.zeros(2, 3, dtype=torch.float64)
    go = torch.tensor(rng.normal(size=(2, 3)) * 0.5, requires_grad=True)
    bp = torch.tensor(rng.normal(size=(2, 23, 3)) * 0.5, requires_grad=True)
    assert torch.autograd.gradcheck(lambda a, b: tg.forward_kinematics(rest, a, b, tr, axis_angle=True)[0], (go, bp))


def test_bad_shapes_raise_with_shape():
    with pytest.raises(ValueError, match=r"\(4, 22, 3, 3\)"):
        tg.forward_kinematics(torch.zeros(24, 3), torch.eye(3).expand(4, 3, 3), torch.eye(3).expand(4, 22, 3, 3), torch.zeros(4, 3))
    with pytest.raises(ValueError, match=r"\(5, 4\)"):
        tg.axis_angle_to_matrix(torch.zeros(5, 4))


def test_matrix_to_axis_angle_matches_numpy_at_every_angle():
    from hcm.geometry import matrix_to_axis_angle as np_matrix_to_axis_angle
    from hcm.torch_geometry import axis_angle_to_matrix, matrix_to_axis_angle

    rng = np.random.default_rng(3)
    aa = rng.normal(size=(500, 3)) * 1.5
    aa[0] = 0.0
    aa[1] = [np.pi, 0.0, 0.0]          # the half turn, where w = 0
    aa[2] = [1e-9, 0.0, 0.0]           # the small-angle branch
    R = axis_angle_to_matrix(torch.tensor(aa))
    got = matrix_to_axis_angle(R)
    np.testing.assert_allclose(got.numpy(), np_matrix_to_axis_angle(R.numpy()), atol=1e-12)
    np.testing.assert_allclose(axis_angle_to_matrix(got).numpy(), R.numpy(), atol=1e-12)


def test_geodesic_angle_and_rotation_vee():
    from hcm.torch_geometry import axis_angle_to_matrix, geodesic_angle, rotation_vee

    aa = torch.tensor([[0.3, -0.2, 0.5], [0.0, 0.0, 0.0], [2.0, 0.0, 0.0]], dtype=torch.float64)
    R = axis_angle_to_matrix(aa)
    eye = torch.eye(3, dtype=torch.float64).expand_as(R)
    # 1e-6 rad at the identity: the epsilon under the square root that keeps the gradient finite there
    np.testing.assert_allclose(geodesic_angle(eye, R).numpy(), torch.linalg.norm(aa, dim=-1).numpy(), atol=2e-6)
    theta = torch.linalg.norm(aa, dim=-1, keepdim=True)
    axis = torch.where(theta > 0, aa / theta.clamp(min=1e-12), torch.zeros_like(aa))
    np.testing.assert_allclose(rotation_vee(R).numpy(), (axis * torch.sin(theta)).numpy(), atol=1e-12)
    x = aa.clone().requires_grad_(True)
    geodesic_angle(eye, axis_angle_to_matrix(x)).sum().backward()
    assert bool(torch.isfinite(x.grad).all())
