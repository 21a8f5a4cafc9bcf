"""The Anny body model behind the HCM-24 interface (hcm.body, docs/body.md).

One Anny instance per test session: ``get_body_model`` caches it per process.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from hcm.body import MID_PHENOTYPE, PART_NAMES, get_body_model, mapping, sample_phenotype
from hcm.body.anny_backend import twist_angle
from hcm.conventions import COCO17_KEYPOINT_NAMES, HCM24_JOINT_NAMES, HCM24_PARENTS
from hcm.errors import HCMInputError
from hcm.geometry import axis_angle_to_matrix, rotation_angle
from hcm.kinematics import forward_kinematics

J = {n: i for i, n in enumerate(HCM24_JOINT_NAMES)}


@pytest.fixture(scope="module")
def body():
    return get_body_model("anny")


@pytest.fixture(scope="module")
def phenotypes():
    rng = np.random.default_rng(7)
    return [MID_PHENOTYPE, sample_phenotype(rng), sample_phenotype(rng, population="teen")]


def random_pose(rng: np.random.Generator, T: int, scale: float = 0.6):
    return rng.normal(size=(T, 3)) * 1.5, rng.normal(size=(T, 23, 3)) * scale, rng.normal(size=(T, 3))


def bone_lengths(joints: np.ndarray) -> np.ndarray:
    par = np.array(HCM24_PARENTS[1:])
    return np.linalg.norm(joints[..., 1:, :] - joints[..., par, :], axis=-1)


def test_cached_per_process(body):
    assert get_body_model("anny") is body
    assert get_body_model() is body


def test_mapping_round_trips(body):
    names = list(mapping.HCM24_TO_ANNY.values())
    assert tuple(mapping.HCM24_TO_ANNY) == HCM24_JOINT_NAMES
    assert len(names) == 24 and len(set(names)) == 24
    assert all(n in body.bone_labels for n in names)
    inverse = {v: k for k, v in mapping.HCM24_TO_ANNY.items()}
    assert tuple(inverse[body.bone_labels[b]] for b in body.bone_of_joint) == HCM24_JOINT_NAMES
    # Each mapped bone is owned by its own joint, and its parent bone by the HCM-24 parent joint.
    for j, b in enumerate(body.bone_of_joint):
        assert body.owners[b] == j
        if j:
            assert body.owners[body.bone_parents[b]] == HCM24_PARENTS[j]
    for rule in mapping.twist_bones() + tuple(mapping.tpose_rules()):
        assert rule.bone in body.bone_labels


def test_rest_model_matches_anny(body, phenotypes):
    p = torch.tensor(np.stack(phenotypes))
    with torch.no_grad():
        heads, R = body.rest_bones(p)
        ref = body.model.get_rest_model(body._coeffs(p))
        np.testing.assert_allclose(heads.numpy(), ref["rest_bone_heads"].numpy(), atol=1e-12)
        np.testing.assert_allclose(R.numpy(), ref["rest_bone_poses"][..., :3, :3].numpy(), atol=1e-12)
        q, _, _ = body.tpose(p)
        identity = body.model(phenotype_kwargs=p)  # identity local-ref deltas: the reference pose
        np.testing.assert_allclose(q.numpy(), identity["bone_poses"][..., :3, 3].numpy(), atol=1e-12)


def test_rest_joints_shapes_and_symmetry(body, phenotypes):
    rest = body.rest_joints(MID_PHENOTYPE)
    assert rest.shape == (24, 3)
    np.testing.assert_allclose(rest[0], 0.0, atol=1e-12)  # pelvis at the origin
    many = body.rest_joints(np.stack(phenotypes))
    assert many.shape == (3, 24, 3)
    np.testing.assert_allclose(many[0], rest, atol=1e-12)
    for name in HCM24_JOINT_NAMES:
        if name.startswith("left_"):
            l, r = rest[J[name]], rest[J["right_" + name[5:]]]
            np.testing.assert_allclose(l * [-1, 1, 1], r, atol=2e-3)
            assert l[0] > 0  # left is +X
    assert rest[J["head"], 2] > rest[J["neck"], 2] > rest[J["spine3"], 2] > rest[J["spine2"], 2] > rest[J["spine1"], 2] > 0
    assert rest[J["left_foot"], 1] < rest[J["left_ankle"], 1] - 0.08  # toes forward: the body faces -Y


def _elevation_deg(v: np.ndarray) -> np.ndarray:
    return np.degrees(np.arcsin(v[..., 2] / np.linalg.norm(v, axis=-1)))


@pytest.mark.parametrize("which", range(3))
def test_zero_pose_is_tpose(body, phenotypes, which):
    phen = phenotypes[which]
    zero = (np.zeros((1, 3)), np.zeros((1, 23, 3)), np.zeros((1, 3)))
    out = body.forward(phen, *zero)
    j = out.joints[0]
    np.testing.assert_allclose(j, body.rest_joints(phen), atol=1e-9)
    for side, sign in (("left", 1.0), ("right", -1.0)):
        for a, b in (("shoulder", "elbow"), ("elbow", "wrist"), ("wrist", "hand")):
            v = j[J[f"{side}_{b}"]] - j[J[f"{side}_{a}"]]
            assert abs(_elevation_deg(v)) < 2.0, (side, a, b)
            assert v[0] * sign > 0.95 * np.linalg.norm(v)  # sideways
        for a, b in (("hip", "knee"), ("knee", "ankle")):
            v = j[J[f"{side}_{b}"]] - j[J[f"{side}_{a}"]]
            assert _elevation_deg(v) < -88.0, (side, a, b)
    # The mesh follows: hand vertices at shoulder height, far out sideways; feet at the bottom.
    verts, labels = out.vertices[0], body.vertex_labels
    hands = verts[labels == PART_NAMES.index("hand")]
    assert abs(hands[:, 2].mean() - j[J["left_shoulder"], 2]) < 0.05
    assert np.abs(hands[:, 0]).min() > abs(j[J["left_elbow"], 0])
    feet = verts[labels == PART_NAMES.index("foot")]
    assert feet[:, 2].max() < j[J["left_knee"], 2]


def test_full_forward_equals_24_joint_fk(body, phenotypes):
    rng = np.random.default_rng(3)
    for phen in phenotypes:
        go, bp, tr = random_pose(rng, 6, scale=0.8)
        full = body.forward(phen, go, bp, tr, vertices=False).joints
        fk, _ = forward_kinematics(body.rest_joints(phen), axis_angle_to_matrix(go), axis_angle_to_matrix(bp), tr)
        assert np.abs(full - fk).max() < 1e-5


def test_bone_lengths_constant_over_a_clip(body, phenotypes):
    rng = np.random.default_rng(4)
    T = 40
    # A smooth random clip: cumulative small steps.
    go = np.cumsum(rng.normal(size=(T, 3)) * 0.1, axis=0)
    bp = np.cumsum(rng.normal(size=(T, 23, 3)) * 0.05, axis=0)
    tr = np.cumsum(rng.normal(size=(T, 3)) * 0.05, axis=0)
    for phen in phenotypes:
        rest_len = bone_lengths(body.rest_joints(phen))
        fast = bone_lengths(body.joints(phen, go, bp, tr))
        assert np.abs(fast - rest_len).max() < 1e-6
    full = bone_lengths(body.forward(MID_PHENOTYPE, go[::8], bp[::8], tr[::8], vertices=False).joints)
    assert np.abs(full - bone_lengths(body.rest_joints(MID_PHENOTYPE))).max() < 1e-6


def test_transl_has_smpl_semantics(body):
    rng = np.random.default_rng(5)
    go, bp, tr = random_pose(rng, 5)
    rest = body.rest_joints(MID_PHENOTYPE)
    np.testing.assert_allclose(body.joints(MID_PHENOTYPE, go, bp, tr)[:, 0], rest[0] + tr, atol=1e-12)
    full = body.forward(MID_PHENOTYPE, go[:2], bp[:2], tr[:2], vertices=False).joints
    np.testing.assert_allclose(full[:, 0], rest[0] + tr[:2], atol=1e-9)


def test_torch_and_numpy_paths_agree(body, phenotypes):
    rng = np.random.default_rng(6)
    go, bp, tr = random_pose(rng, 10)
    for phen in phenotypes:
        want, _ = forward_kinematics(body.rest_joints(phen), axis_angle_to_matrix(go), axis_angle_to_matrix(bp), tr)
        got_np = body.joints(phen, go, bp, tr)
        got_t = body.joints_torch(torch.tensor(phen), torch.tensor(go), torch.tensor(bp), torch.tensor(tr))
        got_m = body.joints_torch(torch.tensor(phen), torch.tensor(axis_angle_to_matrix(go)),
                                  torch.tensor(axis_angle_to_matrix(bp)), torch.tensor(tr), rotation="matrix")
        got_32 = body.joints_torch(torch.tensor(phen), torch.tensor(go, dtype=torch.float32),
                                   torch.tensor(bp, dtype=torch.float32), torch.tensor(tr, dtype=torch.float32))
        assert got_32.dtype == torch.float32
        for got in (got_np, got_t.numpy(), got_m.numpy(), got_32.numpy()):
            assert np.abs(got - want).max() < 1e-5


def test_people_batching(body, phenotypes):
    rng = np.random.default_rng(8)
    P, T = 3, 4
    phen = np.stack(phenotypes)
    go, bp, tr = rng.normal(size=(P, T, 3)), rng.normal(size=(P, T, 23, 3)) * 0.5, rng.normal(size=(P, T, 3))
    got = body.joints(phen, go, bp, tr)
    assert got.shape == (P, T, 24, 3)
    for p in range(P):
        np.testing.assert_allclose(got[p], body.joints(phen[p], go[p], bp[p], tr[p]), atol=1e-12)
    with torch.no_grad():
        full = body.forward_torch(torch.tensor(phen), torch.tensor(go[:, :2]), torch.tensor(bp[:, :2]),
                                  torch.tensor(tr[:, :2]), vertices=True)
    assert full["vertices"].shape == (P, 2, body.num_vertices, 3)
    assert full["coco17"].shape == (P, 2, 17, 3)
    assert np.abs(full["joints"].numpy() - got[:, :2]).max() < 1e-5


def test_gradients_finite(body):
    rng = np.random.default_rng(9)
    phen = torch.tensor(MID_PHENOTYPE, requires_grad=True)
    go = torch.zeros(3, 3, dtype=torch.float64, requires_grad=True)  # the zero pose is the hard case
    bp = torch.tensor(rng.normal(size=(3, 23, 3)) * 0.3)
    bp[0] = 0.0
    bp.requires_grad_()
    tr = torch.zeros(3, 3, dtype=torch.float64, requires_grad=True)
    j = body.joints_torch(phen, go, bp, tr)
    j.square().sum().backward()
    for x in (phen, go, bp, tr):
        assert torch.isfinite(x.grad).all()
    assert float(phen.grad.abs().sum()) > 0  # the skeleton depends on the body shape
    # The full (mesh) path is differentiable too.
    bp2 = bp.detach()[:2].clone().requires_grad_()
    out = body.forward_torch(torch.tensor(MID_PHENOTYPE), torch.zeros(2, 3, dtype=torch.float64), bp2,
                             torch.zeros(2, 3, dtype=torch.float64))
    (out["vertices"].square().sum() + out["coco17"].sum()).backward()
    assert torch.isfinite(bp2.grad).all() and float(bp2.grad.abs().sum()) > 0


def test_coco17_near_the_joints(body):
    rng = np.random.default_rng(10)
    go, bp, tr = random_pose(rng, 4, scale=0.4)
    out = body.forward(MID_PHENOTYPE, go, bp, tr, vertices=False)
    assert out.coco17.shape == (4, 17, 3)
    limits = {"shoulder": 0.07, "hip": 0.07, "elbow": 0.04, "wrist": 0.03, "knee": 0.04, "ankle": 0.04}
    for k, name in enumerate(COCO17_KEYPOINT_NAMES[5:], start=5):
        d = np.linalg.norm(out.coco17[:, k] - out.joints[:, J[name]], axis=-1)
        assert d.max() < limits[name.split("_")[1]], (name, d)
    # Face keypoints sit in front of the head joint (the body faces -Y at zero pose).
    zero = body.forward(MID_PHENOTYPE, np.zeros((1, 3)), np.zeros((1, 23, 3)), np.zeros((1, 3)), vertices=False)
    nose, head = zero.coco17[0, 0], zero.joints[0, J["head"]]
    assert nose[1] < head[1] - 0.05 and abs(nose[0]) < 1e-3
    assert zero.coco17[0, 1, 0] > 0 > zero.coco17[0, 2, 0]  # left eye at +X


def test_vertex_labels_and_faces(body):
    labels, faces = body.vertex_labels, body.faces
    assert labels.shape == (body.num_vertices,) == (13718,)
    assert labels.min() >= 0 and labels.max() < len(PART_NAMES)
    assert set(np.unique(labels)) == set(range(len(PART_NAMES)))  # every part present
    assert faces.ndim == 2 and faces.shape[1] == 3 and faces.min() >= 0 and faces.max() < body.num_vertices
    assert len(np.unique(faces)) == body.num_vertices  # every vertex on some face
    out = body.forward(MID_PHENOTYPE, np.zeros((1, 3)), np.zeros((1, 23, 3)), np.zeros((1, 3)))
    v, j = out.vertices[0], out.joints[0]
    head = v[labels == PART_NAMES.index("head")]
    assert head[:, 2].min() > j[J["spine3"], 2]
    thigh = v[labels == PART_NAMES.index("thigh")]
    assert j[J["left_knee"], 2] - 0.1 < thigh[:, 2].mean() < j[J["pelvis"], 2]


def test_twist_bones_share_the_twist(body):
    # A pure twist of the left wrist about the forearm axis (+X in the T-pose).
    angle = 0.8
    bp = np.zeros((1, 23, 3))
    bp[0, J["left_wrist"] - 1] = [angle, 0.0, 0.0]
    bp[0, J["left_shoulder"] - 1] = [-angle, 0.0, 0.0]
    with torch.no_grad():
        out = body.forward_torch(torch.tensor(MID_PHENOTYPE), torch.zeros(1, 3, dtype=torch.float64),
                                 torch.tensor(bp), torch.zeros(1, 3, dtype=torch.float64), vertices=False)
    W = out["bone_poses"][0, :, :3, :3].numpy()
    idx = body.bone_labels.index

    def rel(a, b):  # rotation angle between two bones' world orientations
        return float(rotation_angle(W[idx(a)].T @ W[idx(b)]))

    # Forearm: lowerarm02 carries about half the wrist twist relative to lowerarm01, the hand all of it.
    assert abs(rel("lowerarm01.L", "lowerarm02.L") - angle / 2) < 0.1
    # Upper arm: upperarm02 carries the full shoulder twist, upperarm01 about half.
    assert abs(rel("upperarm01.L", "upperarm02.L") - angle / 2) < 0.1
    # The joints did not move off the 24-joint FK.
    fk = body.joints(MID_PHENOTYPE, np.zeros((1, 3)), bp, np.zeros((1, 3)))
    assert np.abs(out["joints"].numpy() - fk).max() < 1e-5


def test_twist_angle_recovers_a_twist():
    rng = np.random.default_rng(11)
    for _ in range(20):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        theta = rng.uniform(-3.0, 3.0)
        # A swing about an axis perpendicular to `axis`, of up to 150 degrees.
        perp = np.cross(axis, rng.normal(size=3))
        perp *= rng.uniform(0.0, 2.6) / np.linalg.norm(perp)
        L = axis_angle_to_matrix(perp) @ axis_angle_to_matrix(theta * axis)
        got = float(twist_angle(torch.tensor(L), torch.tensor(axis)))
        assert abs(got - theta) < 1e-9
    # Differentiable at the identity.
    L = torch.eye(3, dtype=torch.float64, requires_grad=True)
    twist_angle(L, torch.tensor([1.0, 0.0, 0.0], dtype=torch.float64)).backward()
    assert torch.isfinite(L.grad).all()


@pytest.mark.parametrize(
    "args, match",
    [
        ((np.zeros(5), np.zeros((2, 3)), np.zeros((2, 23, 3)), np.zeros((2, 3))), r"phenotype.*\(5,\)"),
        ((MID_PHENOTYPE, np.zeros((2, 4)), np.zeros((2, 23, 3)), np.zeros((2, 3))), r"global_orient.*\(2, 4\)"),
        ((MID_PHENOTYPE, np.zeros((2, 3)), np.zeros((2, 22, 3)), np.zeros((2, 3))), r"body_pose.*\(2, 22, 3\)"),
        ((MID_PHENOTYPE, np.zeros((2, 3)), np.zeros((2, 23, 3)), np.zeros((2,))), r"transl.*\(2,\)"),
        ((MID_PHENOTYPE, np.zeros((2, 3)), np.zeros((3, 23, 3)), np.zeros((2, 3))), r"do not broadcast"),
        ((MID_PHENOTYPE, np.full((2, 3), np.nan), np.zeros((2, 23, 3)), np.zeros((2, 3))), r"NaN.*\(2, 3\)"),
        ((np.full(6, 1.2), np.zeros((2, 3)), np.zeros((2, 23, 3)), np.zeros((2, 3))), r"\[0, 1\].*\(6,\)"),
        ((np.full(6, np.nan), np.zeros((2, 3)), np.zeros((2, 23, 3)), np.zeros((2, 3))), r"NaN.*\(6,\)"),
    ],
)
def test_bad_inputs_raise_clear_errors(body, args, match):
    with pytest.raises(HCMInputError, match=match):
        body.joints(*args)
    with pytest.raises(HCMInputError, match=match):
        body.forward(*args)


def test_bad_phenotype_in_rest_joints_and_torch(body):
    with pytest.raises(HCMInputError, match=r"\(3, 7\)"):
        body.rest_joints(np.zeros((3, 7)))
    with pytest.raises(HCMInputError, match=r"\[0, 1\]"):
        body.joints_torch(torch.full((6,), -0.1, dtype=torch.float64), torch.zeros(1, 3), torch.zeros(1, 23, 3), torch.zeros(1, 3))
    with pytest.raises(HCMInputError, match="rotation"):
        body.joints(MID_PHENOTYPE, np.zeros((1, 3)), np.zeros((1, 23, 3)), np.zeros((1, 3)), rotation="quat")
    with pytest.raises(HCMInputError, match="body model"):
        get_body_model("smpl-x")


def test_coco17_fast_path_equals_mesh_regression(body, phenotypes):
    rng = np.random.default_rng(12)
    go, bp, tr = random_pose(rng, 5, scale=0.7)
    for phen in phenotypes:
        mesh = body.forward(phen, go, bp, tr, vertices=False).coco17
        fast = body.coco17(phen, go, bp, tr)
        assert fast.shape == (5, 17, 3)
        assert np.abs(fast - mesh).max() < 1e-6
    # People batching and a precomputed basis.
    P = np.stack(phenotypes)
    gop, bpp, trp = rng.normal(size=(3, 2, 3)), rng.normal(size=(3, 2, 23, 3)) * 0.5, rng.normal(size=(3, 2, 3))
    basis = body.keypoint_basis(torch.tensor(P))
    rest = body.rest_joints_torch(torch.tensor(P))
    got = body.coco17_torch(None, torch.tensor(gop), torch.tensor(bpp), torch.tensor(trp), basis=basis, rest_joints=rest)
    assert got.shape == (3, 2, 17, 3)
    for p in range(3):
        want = body.forward(P[p], gop[p], bpp[p], trp[p], vertices=False).coco17
        assert np.abs(got[p].detach().numpy() - want).max() < 1e-6


def test_coco17_fast_path_gradients(body):
    phen = torch.tensor(MID_PHENOTYPE, requires_grad=True)
    bp = torch.zeros(2, 23, 3, dtype=torch.float64, requires_grad=True)
    go = torch.zeros(2, 3, dtype=torch.float64, requires_grad=True)
    kp = body.coco17_torch(phen, go, bp, torch.zeros(2, 3, dtype=torch.float64))
    kp.square().sum().backward()
    for x in (phen, go, bp):
        assert torch.isfinite(x.grad).all()
    assert float(phen.grad.abs().sum()) > 0 and float(bp.grad.abs().sum()) > 0


def test_benchmark_script_runs(body, monkeypatch, capsys):
    import runpy
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "benchmarks" / "body_joints.py"
    monkeypatch.setattr(sys, "argv", [str(script), "--frames", "8", "--runs", "1", "--threads", "1", "--full-chunk", "8"])
    threads = torch.get_num_threads()
    try:
        runpy.run_path(str(script), run_name="__main__")
    finally:
        torch.set_num_threads(threads)
    out = capsys.readouterr().out
    assert "fast path fwd+bwd" in out and "full / fast" in out
    diff = float(out.split("max |joints_full - joints_fast|")[1].split(":")[1].split()[0])
    assert diff < 1e-5


def test_warps_missing_cuda_driver_notice_is_kept_off_stderr(capfd):
    """Reliability table: on a machine without a CUDA driver, Warp's C core printed ``Warp CUDA warning: Could
    not find or load the NVIDIA CUDA driver …`` on stderr before every command's own one-line error; other
    lines Warp prints while starting still reach stderr."""
    import os

    from hcm.body.anny_backend import WARP_NO_CUDA_DRIVER, _start_warp_quietly

    class FakeWarp:
        @staticmethod
        def init() -> None:  # as warp.init does: from C, on file descriptor 2
            os.write(2, f"Warp CUDA warning: {WARP_NO_CUDA_DRIVER}. GPU execution will not be available.\n".encode())
            os.write(2, b"Warp 9.9 initialized\n")

    _start_warp_quietly(FakeWarp)
    err = capfd.readouterr().err
    assert WARP_NO_CUDA_DRIVER not in err and err.strip() == "Warp 9.9 initialized"
