"""The optional SMPL backend: clear errors without smplx or files; real checks only with the user's files.

Set HCM_SMPL_MODEL_PATH to an SMPL model file or folder to run the checks that need one.
"""

from __future__ import annotations

import importlib.util
import os

import numpy as np
import pytest

from hcm.body import get_body_model
from hcm.errors import HCMInputError

HAVE_SMPLX = importlib.util.find_spec("smplx") is not None
MODEL_PATH = os.environ.get("HCM_SMPL_MODEL_PATH")


def test_no_model_path_is_a_clear_error():
    with pytest.raises(HCMInputError, match="needs the SMPL model files"):
        get_body_model("smpl")


def test_missing_model_path_is_a_clear_error(tmp_path):
    with pytest.raises(HCMInputError, match="does not exist"):
        get_body_model("smpl", model_path=tmp_path / "nope" / "SMPL_NEUTRAL.pkl")


@pytest.mark.skipif(HAVE_SMPLX, reason="smplx is installed: the missing-package error cannot be shown")
def test_missing_smplx_is_a_clear_error(tmp_path):
    with pytest.raises(HCMInputError, match="smplx"):
        get_body_model("smpl", model_path=tmp_path)


@pytest.mark.skipif(not (HAVE_SMPLX and MODEL_PATH), reason="needs smplx and SMPL model files (set HCM_SMPL_MODEL_PATH)")
def test_smpl_backend_matches_fk_and_is_upright():
    from hcm.geometry import axis_angle_to_matrix
    from hcm.kinematics import forward_kinematics

    body = get_body_model("smpl", model_path=MODEL_PATH)
    betas = np.zeros(body.shape_dim)
    rest = body.rest_joints(betas)
    assert rest[15, 2] > rest[0, 2] > rest[7, 2]  # head above pelvis above ankles: +Z up
    assert rest[1, 0] > 0  # left at +X
    rng = np.random.default_rng(0)
    go, bp, tr = rng.normal(size=(3, 3)), rng.normal(size=(3, 23, 3)) * 0.4, rng.normal(size=(3, 3))
    out = body.forward(betas, go, bp, tr)
    fk, _ = forward_kinematics(rest, axis_angle_to_matrix(go), axis_angle_to_matrix(bp), tr)
    assert np.abs(out.joints - fk).max() < 1e-5
    assert np.abs(body.joints(betas, go, bp, tr) - fk).max() < 1e-5
    assert out.coco17.shape == (3, 17, 3) and out.vertices.shape == (3, 6890, 3)
    assert body.vertex_labels.shape == (6890,)


def test_smpl_backend_plumbing_with_a_stand_in_smplx(monkeypatch, tmp_path):
    """The module plumbing (buffers, dtype, validate) with a tiny stand-in for ``smplx``: not SMPL."""
    import sys
    import types

    import torch

    V = 30

    class StandIn(torch.nn.Module):
        def __init__(self):
            super().__init__()
            g = torch.Generator().manual_seed(0)
            self.register_buffer("v_template", torch.rand(V, 3, generator=g, dtype=torch.float32))
            self.register_buffer("shapedirs", 0.01 * torch.rand(V, 3, 10, generator=g, dtype=torch.float32))
            self.register_buffer("J_regressor", torch.softmax(torch.rand(24, V, generator=g), -1))
            self.register_buffer("lbs_weights", torch.softmax(torch.rand(V, 24, generator=g), -1))
            self.faces = np.array([[0, 1, 2]])

        def forward(self, betas, global_orient, body_pose, transl, return_verts=True):
            v = self.v_template + torch.einsum("bl,vcl->bvc", betas, self.shapedirs) + transl[:, None]
            v = v + (global_orient.sum(-1) + body_pose.sum(-1))[:, None, None]
            joints = torch.einsum("jv,bvc->bjc", self.J_regressor, v)
            return types.SimpleNamespace(joints=torch.cat([joints, v[:, :5]], 1), vertices=v)

    fake = types.SimpleNamespace(create=lambda *a, **k: StandIn())
    monkeypatch.setitem(sys.modules, "smplx", fake)
    from hcm.body.smpl_backend import SMPLBody

    body = SMPLBody(tmp_path)
    assert isinstance(body, torch.nn.Module) and body.dtype == torch.float64
    betas = np.zeros(10)
    go, bp, tr = np.zeros((2, 3)), np.zeros((2, 23, 3)), np.zeros((2, 3))
    out = body.forward(betas, go, bp, tr)
    assert out.joints.shape == (2, 24, 3) and out.coco17.shape == (2, 17, 3) and out.joints.dtype == np.float64
    b32 = body.to_copy(dtype=torch.float32)
    assert b32.model.v_template.dtype == torch.float32 and body.model.v_template.dtype == torch.float64
    t = [torch.tensor(x, dtype=torch.float32) for x in (betas, go, bp, tr)]
    res = b32.forward_torch(*t, validate=False)
    assert all(v.dtype == torch.float32 for v in res.values())
    assert b32.rest_joints_torch(t[0]).dtype == torch.float32
    np.testing.assert_allclose(res["joints"].numpy(), out.joints, atol=1e-5)
    with pytest.raises(HCMInputError, match="betas"):
        b32.rest_joints_torch(torch.zeros(9))
