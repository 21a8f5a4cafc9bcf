"""The body model on any device and dtype (hcm.body, docs/body.md "Devices and dtypes").

float64 on the CPU is the default and gives the numbers stored below (computed before the backends
became torch modules); a float32 copy computes in float32 throughout (no float64 tensor is created,
forward or backward); ``validate=False`` does no check, no numpy round trip and no host sync; the
cached shared instance cannot be moved in place. The CUDA test runs only where torch sees a GPU.
"""

from __future__ import annotations

import contextlib
import copy

import numpy as np
import pytest
import torch
from torch.utils._pytree import tree_leaves
from torch.utils._python_dispatch import TorchDispatchMode

from hcm.body import MID_PHENOTYPE, get_body_model, sample_phenotype
from hcm.errors import HCMInputError

# Measured float32 − float64 differences (8 bodies × 40 frames of random poses, ~1 rad per joint):
# rest joints ≤ 2.1e-7 m, fast-path joints and COCO-17 ≤ 7.1e-7 m, full-pass joints, COCO-17 and
# vertices ≤ 2.8e-6 m; gradients ≤ 1.4e-6 (fast paths) and ≤ 1.3e-5 (full pass) of their largest entry.
TOL32_FAST = 2e-6  # m
TOL32_FULL = 1e-5  # m
TOL32_GRAD = 1e-4  # relative to the gradient's largest entry

# HEAD (before this change) outputs for the phenotype and pose of _stored_case(), float64 CPU.
_REST = np.array([
    [0.000000000000, 0.000000000000, 0.000000000000],
    [0.123276238966, 0.008385376693, -0.014491487289],
    [-0.123276238966, 0.008385376693, -0.014491487289],
    [-0.000000000000, 0.039708512301, 0.090778784039],
    [0.123276238966, 0.008385376693, -0.504311043856],
    [-0.123276238966, 0.008385376693, -0.504311043856],
    [-0.000000000000, 0.037947989860, 0.249365806142],
    [0.123276238966, 0.008385376693, -1.010458312031],
    [-0.123276238966, 0.008385376693, -1.010458312031],
    [-0.000000000000, 0.066255739444, 0.394665038298],
    [0.141834670266, -0.157043450881, -1.066893627435],
    [-0.141834670266, -0.157043450881, -1.066893627435],
    [-0.000000000000, 0.029082519768, 0.617667621190],
    [0.025625790667, 0.001795440565, 0.535998155764],
    [-0.025625790667, 0.001795440565, 0.535998155764],
    [0.000005271180, -0.005836565220, 0.723772309857],
    [0.216589480747, 0.009559392454, 0.511704849269],
    [-0.216589480747, 0.009559392454, 0.511704849269],
    [0.522375657903, 0.009559392454, 0.511704849269],
    [-0.522375657903, 0.009559392454, 0.511704849269],
    [0.801547997421, 0.009559392454, 0.511704849269],
    [-0.801547997421, 0.009559392454, 0.511704849269],
    [0.922850713528, 0.009559392454, 0.511704849269],
    [-0.922850713528, 0.009559392454, 0.511704849269],
])
_JOINTS = np.array([
    [0.100000000000, -0.200000000000, 0.900000000000],
    [0.171027711295, -0.113323663077, 0.954033560732],
    [0.025518588745, -0.262861932374, 0.822680884153],
    [0.042132334066, -0.213358497771, 0.979312277469],
    [0.151616214413, -0.072025124076, 0.466344292385],
    [0.037868210997, 0.075480690791, 0.468710611142],
    [-0.099012285940, -0.242451463191, 1.045529636412],
    [0.092284355854, -0.289252833014, 0.013048682312],
    [-0.030771462450, 0.527971620748, 0.252549535514],
    [-0.224525829215, -0.167703198449, 1.021608036879],
    [0.152010493910, -0.233979677684, -0.142751587014],
    [-0.098048404987, 0.567897889281, 0.095146348528],
    [-0.339202225768, -0.024130539768, 0.889895410336],
    [-0.340607623395, -0.097520879692, 0.941693579080],
    [-0.308687813241, -0.107624234350, 0.902889294091],
    [-0.320452537367, 0.054827704698, 0.813138701855],
    [-0.296490675311, -0.071610844467, 1.127435172659],
    [-0.139503595126, -0.092234341123, 0.812018913075],
    [-0.059519232477, 0.001657545077, 1.306268795097],
    [0.102405696537, 0.048855134270, 0.689222982036],
    [0.046559570390, 0.150101689113, 1.517571466249],
    [0.254032298765, 0.013041672285, 0.457568142696],
    [0.055662738830, 0.190122784225, 1.631719585835],
    [0.361309596768, 0.012046701559, 0.400955950534],
])
_COCO17 = np.array([
    [-0.314190995527, 0.067568236973, 0.684428269436],
    [-0.297936388193, 0.112521665220, 0.710830844266],
    [-0.265892545701, 0.055215956268, 0.706717261811],
    [-0.338023243286, 0.139800839631, 0.807274044037],
    [-0.257899179043, -0.003398109860, 0.796958009545],
    [-0.336365578491, -0.049891865312, 1.097450568438],
    [-0.175138311699, -0.093378596684, 0.799040679617],
    [-0.074873189389, -0.006056167132, 1.307739251625],
    [0.096102038597, 0.028941366213, 0.691111092893],
    [0.040192864844, 0.141450497226, 1.519824950427],
    [0.255821600334, 0.006970459013, 0.469529942351],
    [0.188184213592, -0.132759111051, 0.937367002110],
    [0.057456720590, -0.254095427113, 0.802191074558],
    [0.149331160526, -0.074290366996, 0.472174015330],
    [0.028907239864, 0.072725165415, 0.475359173608],
    [0.092493881762, -0.277339582690, 0.025905259916],
    [-0.033396633649, 0.514134984975, 0.257584825975],
])


def _stored_case():
    phen = np.array([0.2, 0.8, 0.3, 0.7, 0.6, 0.1])
    k = np.arange(69, dtype=np.float64)
    go = np.array([[0.3, -0.5, 0.8]])
    bp = (0.6 * np.sin(0.7 * k + 0.3)).reshape(1, 23, 3)
    tr = np.array([[0.1, -0.2, 0.9]])
    return phen, go, bp, tr


@pytest.fixture(scope="module")
def body():
    return get_body_model("anny")


@pytest.fixture(scope="module")
def body32():
    return get_body_model("anny", dtype=torch.float32)


@pytest.fixture(scope="module")
def phenotypes():
    rng = np.random.default_rng(17)
    return np.stack([MID_PHENOTYPE, sample_phenotype(rng), sample_phenotype(rng, population="teen")])


def _pose(rng, shape, scale=0.6):
    return rng.normal(size=shape + (3,)) * 1.2, rng.normal(size=shape + (23, 3)) * scale, rng.normal(size=shape + (3,))


class _Float64Watch(TorchDispatchMode):
    """Records every aten op that returns a float64 tensor (forward and backward)."""

    def __init__(self):
        super().__init__()
        self.ops: set[str] = set()

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        out = func(*args, **(kwargs or {}))
        if any(isinstance(o, torch.Tensor) and o.dtype == torch.float64 for o in tree_leaves(out)):
            self.ops.add(str(func))
        return out


@contextlib.contextmanager
def _no_host_sync(monkeypatch):
    """Tensor → Python conversions (the host syncs of a CUDA tensor) and numpy raise inside."""
    with monkeypatch.context() as m:
        for name in ("__bool__", "__float__", "__int__", "item", "tolist", "numpy"):
            def refuse(*args, _name=name, **kwargs):
                raise AssertionError(f"Tensor.{_name} called on the unchecked path")
            m.setattr(torch.Tensor, name, refuse)
        m.setattr("hcm.body.base.check_pose", lambda *a, **k: (_ for _ in ()).throw(AssertionError("check_pose")))
        yield


# ---- float64: today's numbers ------------------------------------------------------------------
def test_float64_default_gives_the_stored_numbers(body):
    assert body.dtype == torch.float64 and body.device == torch.device("cpu")
    phen, go, bp, tr = _stored_case()
    np.testing.assert_allclose(body.rest_joints(phen), _REST, rtol=0, atol=1e-10)
    np.testing.assert_allclose(body.joints(phen, go, bp, tr)[0], _JOINTS, rtol=0, atol=1e-10)
    np.testing.assert_allclose(body.coco17(phen, go, bp, tr)[0], _COCO17, rtol=0, atol=1e-10)
    full = body.forward(phen, go, bp, tr, vertices=False)
    np.testing.assert_allclose(full.joints[0], _JOINTS, rtol=0, atol=1e-10)
    np.testing.assert_allclose(full.coco17[0], _COCO17, rtol=0, atol=1e-10)
    assert body.joints(phen, go, bp, tr).dtype == np.float64


def test_float64_fast_paths_equal_the_mesh_pass_to_1e10(body, phenotypes):
    rng = np.random.default_rng(21)
    go, bp, tr = _pose(rng, (3, 4))
    full = body.forward_torch(torch.tensor(phenotypes), torch.tensor(go), torch.tensor(bp), torch.tensor(tr),
                              vertices=False)
    fast = body.joints_torch(torch.tensor(phenotypes), torch.tensor(go), torch.tensor(bp), torch.tensor(tr))
    kp = body.coco17_torch(torch.tensor(phenotypes), torch.tensor(go), torch.tensor(bp), torch.tensor(tr))
    assert full["joints"].dtype == fast.dtype == kp.dtype == torch.float64
    assert float((full["joints"] - fast).abs().max()) < 1e-10
    assert float((full["coco17"] - kp).abs().max()) < 1e-10


def test_phenotype_coefficients_equal_annys(body):
    rng = np.random.default_rng(22)
    anchors = [0.0, 1 / 3, 0.5, 2 / 3, 1.0]
    p = np.concatenate([rng.uniform(0, 1, (20, 6)), rng.choice(anchors, (10, 6)), np.stack([MID_PHENOTYPE])])
    a = torch.tensor(p, requires_grad=True)
    b = torch.tensor(p, requires_grad=True)
    ours, annys = body._coeffs(a), body._coeffs_anny(b)
    assert float((ours - annys).detach().abs().max()) == 0.0
    w = torch.tensor(rng.normal(size=ours.shape))
    (ours * w).sum().backward()
    (annys * w).sum().backward()
    assert float((a.grad - b.grad).abs().max()) < 1e-12
    assert float(a.grad[-1].abs().min()) > 0  # MID sits on anchors: the gradient is one-sided, not zero


# ---- float32 -----------------------------------------------------------------------------------
def test_float32_copy_holds_no_float64(body32):
    assert body32.dtype == torch.float32 and body32.device == torch.device("cpu")
    assert [n for n, b in body32.named_buffers() if b.dtype == torch.float64] == []
    assert body32.model.template_vertices.dtype == torch.float32  # the anny submodule moved too
    assert body32.model.anchors["age"].dtype == torch.float32


@pytest.mark.parametrize("path", ["rest", "joints", "joints_rest", "coco", "coco_basis", "basis", "forward"])
def test_float32_computes_in_float32_forward_and_backward(body32, phenotypes, path):
    rng = np.random.default_rng(23)
    f32 = dict(dtype=torch.float32)
    phen = torch.tensor(phenotypes, **f32, requires_grad=True)
    go, bp, tr = (torch.tensor(x, **f32, requires_grad=True) for x in _pose(rng, (3, 2)))
    watch = _Float64Watch()
    with watch:
        if path == "rest":
            outs = [body32.rest_joints_torch(phen)]
        elif path == "joints":
            outs = [body32.joints_torch(phen, go, bp, tr)]
        elif path == "joints_rest":
            outs = [body32.joints_torch(None, go, bp, tr, rest_joints=body32.rest_joints_torch(phen, validate=False),
                                        validate=False)]
        elif path == "coco":
            outs = [body32.coco17_torch(phen, go, bp, tr)]
        elif path == "coco_basis":
            basis = body32.keypoint_basis(phen, validate=False)
            rest = body32.rest_joints_torch(phen, validate=False)
            outs = [body32.coco17_torch(None, go, bp, tr, basis=basis, rest_joints=rest, validate=False)]
        elif path == "basis":
            outs = list(body32.keypoint_basis(phen).values())
        else:
            outs = list(body32.forward_torch(phen, go, bp, tr).values())
        loss = sum(o.square().sum() for o in outs)
        loss.backward()
    assert all(o.dtype == torch.float32 for o in outs)
    assert watch.ops == set(), f"float64 tensors created by {sorted(watch.ops)}"
    assert phen.grad.dtype == torch.float32 and torch.isfinite(phen.grad).all()
    assert float(phen.grad.abs().sum()) > 0
    if path not in ("rest", "basis"):
        for x in (go, bp, tr):
            assert x.grad.dtype == torch.float32 and torch.isfinite(x.grad).all()
        assert float(bp.grad.abs().sum()) > 0


def test_float32_is_close_to_float64(body, body32, phenotypes):
    rng = np.random.default_rng(24)
    go, bp, tr = _pose(rng, (3, 6))
    args64 = [torch.tensor(x, requires_grad=True) for x in (phenotypes, go, bp, tr)]
    args32 = [torch.tensor(x, dtype=torch.float32, requires_grad=True) for x in (phenotypes, go, bp, tr)]
    for fn, tol in ((lambda b, *a: b.rest_joints_torch(a[0]), TOL32_FAST),
                    (lambda b, *a: b.joints_torch(*a), TOL32_FAST),
                    (lambda b, *a: b.coco17_torch(*a), TOL32_FAST),
                    (lambda b, *a: b.forward_torch(*a)["vertices"], TOL32_FULL),
                    (lambda b, *a: b.forward_torch(*a)["joints"], TOL32_FULL)):
        for x in args64 + args32:
            x.grad = None
        out64, out32 = fn(body, *args64), fn(body32, *args32)
        assert out32.dtype == torch.float32
        assert float((out64 - out32.double()).detach().abs().max()) < tol
        w = torch.tensor(rng.normal(size=out64.shape))
        (out64 * w).sum().backward()
        (out32 * w.float()).sum().backward()
        for a64, a32 in zip(args64, args32):
            if a64.grad is not None:
                scale = float(a64.grad.abs().max())
                assert float((a64.grad - a32.grad.double()).abs().max()) <= TOL32_GRAD * scale + 1e-12
    # The numpy API of a float32 model: float32 arrays, validated as usual.
    j = body32.joints(MID_PHENOTYPE, go[0], bp[0], tr[0])
    assert j.dtype == np.float32
    assert np.abs(j - body.joints(MID_PHENOTYPE, go[0], bp[0], tr[0])).max() < TOL32_FAST
    with pytest.raises(HCMInputError, match=r"\[0, 1\]"):
        body32.joints(np.full(6, 1.5), go[0], bp[0], tr[0])


# ---- validation at the boundary ----------------------------------------------------------------
def test_validate_false_does_no_check_and_no_host_sync(body32, monkeypatch):
    f32 = dict(dtype=torch.float32)
    phen = torch.tensor(MID_PHENOTYPE, **f32, requires_grad=True)
    go, bp, tr = (torch.zeros(5, 3, **f32), torch.full((5, 23, 3), 0.1, **f32), torch.zeros(5, 3, **f32))
    rest = body32.rest_joints_torch(phen)
    basis = body32.keypoint_basis(phen)
    with _no_host_sync(monkeypatch):
        j = body32.joints_torch(None, go, bp, tr, rest_joints=rest, validate=False)
        j2 = body32.joints_torch(phen, go, bp, tr, validate=False)
        kp = body32.coco17_torch(None, go, bp, tr, basis=basis, rest_joints=rest, validate=False)
        kp2 = body32.coco17_torch(phen, go, bp, tr, validate=False)
        r = body32.rest_joints_torch(phen, validate=False)
        b = body32.keypoint_basis(phen, validate=False)
        (j.sum() + j2.sum() + kp.sum() + kp2.sum() + r.sum() + b["Q"].sum()).backward()
    assert phen.grad is not None
    # validate=False trusts its input; the default checks it.
    nan = torch.full((5, 3), float("nan"))
    assert torch.isnan(body32.joints_torch(None, nan, bp, tr, rest_joints=rest, validate=False)).any()
    with pytest.raises(HCMInputError, match="global_orient.*NaN"):
        body32.joints_torch(None, nan, bp, tr, rest_joints=rest)
    with pytest.raises(HCMInputError, match=r"\[0, 1\]"):
        body32.rest_joints_torch(torch.full((6,), 1.2))
    with pytest.raises(HCMInputError, match=r"\[0, 1\]"):
        body32.coco17_torch(torch.full((6,), -0.2), go, bp, tr)
    with pytest.raises(HCMInputError, match="body_pose"):
        body32.forward_torch(phen, go, bp[:, :22], tr)


def test_inputs_follow_the_documented_dtype_rules(body, body32):
    go, bp, tr = np.zeros((2, 3)), np.zeros((2, 23, 3)), np.zeros((2, 3))
    # Non-tensor poses: the model's dtype; floating tensors: their own (the fast paths).
    assert body32.joints_torch(MID_PHENOTYPE, go, bp, tr).dtype == torch.float32
    assert body.joints_torch(MID_PHENOTYPE, go, bp, tr).dtype == torch.float64
    t32 = [torch.tensor(x, dtype=torch.float32) for x in (go, bp, tr)]
    assert body.joints_torch(MID_PHENOTYPE, *t32).dtype == torch.float32
    assert body.coco17_torch(MID_PHENOTYPE, *t32).dtype == torch.float32
    # The rest model and the mesh pass: always the model's.
    assert body32.rest_joints_torch(torch.tensor(MID_PHENOTYPE)).dtype == torch.float32
    assert body.forward_torch(MID_PHENOTYPE, *t32, vertices=False)["joints"].dtype == torch.float64


# ---- shared instances --------------------------------------------------------------------------
def test_shared_instances_are_not_moved_in_place(body, body32):
    assert get_body_model("anny") is body
    assert get_body_model("anny", device="cpu", dtype=torch.float64) is body
    assert get_body_model("anny", dtype="float32") is body32 is get_body_model("anny", dtype=torch.float32)
    assert body32 is not body and body32.model is not body.model
    for move in (lambda b: b.to(torch.float32), lambda b: b.float(), lambda b: b.to("cpu"), lambda b: b.double()):
        with pytest.raises(HCMInputError, match="get_body_model"):
            move(body)
        with pytest.raises(HCMInputError, match="to_copy"):
            move(body32)
    assert body.dtype == torch.float64 and body.model.dtype == torch.float64
    assert all(b.dtype != torch.float32 for b in body.buffers())
    # Private copies move freely and leave the shared one alone.
    before = body.rest_joints(MID_PHENOTYPE)
    mine = copy.deepcopy(body).to(torch.float32)
    other = body.to_copy(dtype=torch.float32)
    assert mine.dtype == other.dtype == torch.float32 and other is not body32
    assert body.dtype == torch.float64
    np.testing.assert_array_equal(body.rest_joints(MID_PHENOTYPE), before)
    np.testing.assert_array_equal(body.to_copy().rest_joints(MID_PHENOTYPE), before)
    # Back to float64, a float32 copy keeps its float32-rounded constants.
    assert other.to(torch.float64).dtype == torch.float64
    np.testing.assert_allclose(other.rest_joints(MID_PHENOTYPE), before, rtol=0, atol=TOL32_FAST)


def test_bad_device_and_dtype(body):
    with pytest.raises(HCMInputError, match="dtype"):
        get_body_model("anny", dtype=torch.float16)
    with pytest.raises(HCMInputError, match="dtype"):
        body.to_copy(dtype="int64")
    with pytest.raises(HCMInputError, match="device"):
        get_body_model("anny", device="no-such-device")
    if not torch.cuda.is_available():
        with pytest.raises(HCMInputError, match="device"):
            get_body_model("anny", device="cuda")


# ---- CUDA --------------------------------------------------------------------------------------
@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_cuda(body, phenotypes, dtype):
    gpu = get_body_model("anny", device="cuda", dtype=dtype)
    assert gpu.device.type == "cuda" and gpu.dtype == dtype
    assert all(b.device.type == "cuda" for b in gpu.buffers())
    tol_fast, tol_full = (TOL32_FAST, TOL32_FULL) if dtype == torch.float32 else (1e-9, 1e-9)
    rng = np.random.default_rng(25)
    go, bp, tr = _pose(rng, (3, 4))
    cpu = [torch.tensor(x) for x in (phenotypes, go, bp, tr)]
    dev = [torch.tensor(x, dtype=dtype, device="cuda", requires_grad=True) for x in (phenotypes, go, bp, tr)]
    rest = gpu.rest_joints_torch(dev[0], validate=False)
    basis = gpu.keypoint_basis(dev[0], validate=False)
    j = gpu.joints_torch(None, *dev[1:], rest_joints=rest, validate=False)
    kp = gpu.coco17_torch(None, *dev[1:], basis=basis, rest_joints=rest, validate=False)
    full = gpu.forward_torch(*dev, validate=False)
    for out in (rest, j, kp, full["joints"], full["vertices"]):
        assert out.device.type == "cuda" and out.dtype == dtype
    with torch.no_grad():
        want_j = body.joints_torch(*cpu)
        want_kp = body.coco17_torch(*cpu)
        want_full = body.forward_torch(*cpu)
    assert float((j.cpu().double() - want_j).abs().max()) < tol_fast
    assert float((kp.cpu().double() - want_kp).abs().max()) < tol_fast
    assert float((full["vertices"].detach().cpu().double() - want_full["vertices"]).abs().max()) < tol_full
    (j.square().sum() + kp.square().sum()).backward()
    for x in dev:
        assert x.grad.device.type == "cuda" and x.grad.dtype == dtype and torch.isfinite(x.grad).all()
    # The numpy API of a CUDA model returns host arrays.
    assert isinstance(gpu.joints(MID_PHENOTYPE, go[0], bp[0], tr[0]), np.ndarray)
