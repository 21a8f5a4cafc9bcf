"""Differentiable torch twins of the numpy geometry in :mod:`hcm.geometry` and :mod:`hcm.kinematics`.

Same conventions as the numpy versions (docs/conventions.md): axis-angle ``(..., 3)`` with the angle as the
norm, 6D = the first two *columns* of the matrix, SMPL forward kinematics with world-aligned rest
frames where the pelvis lands at ``rest_joints[0] + transl``. Every function broadcasts over
leading batch dimensions and keeps the dtype and device of its input; gradients stay finite at
the identity rotation (Taylor series below a small angle).
"""

from __future__ import annotations

import torch

from hcm.conventions import HCM24_PARENTS
from hcm.torch_index import take

_SMALL_ANGLE = 1e-4


def _check_last(x: torch.Tensor, shape: tuple[int, ...], name: str) -> torch.Tensor:
    if not isinstance(x, torch.Tensor):
        x = torch.as_tensor(x, dtype=torch.float64)
    if x.ndim < len(shape) or tuple(x.shape[x.ndim - len(shape):]) != shape:
        raise ValueError(
            f"Invalid {name} shape {tuple(x.shape)}: expected (..., {', '.join(map(str, shape))})."
        )
    return x


def skew(v: torch.Tensor) -> torch.Tensor:
    """Cross-product matrices of vectors ``(..., 3)`` → ``(..., 3, 3)``."""
    v = _check_last(v, (3,), "vector")
    x, y, z = v.unbind(-1)
    o = torch.zeros_like(x)
    return torch.stack([o, -z, y, z, o, -x, -y, x, o], dim=-1).reshape(v.shape[:-1] + (3, 3))


def axis_angle_to_matrix(axis_angle: torch.Tensor) -> torch.Tensor:
    """Rodrigues' formula: axis-angle ``(..., 3)`` → rotation matrices ``(..., 3, 3)``.

    ``R = cos θ I + (sin θ / θ) [a]x + ((1 - cos θ) / θ²) a aᵀ``, element-wise (no batched matmul,
    which is slow on CPU for many 3x3 matrices). Below 1e-4 rad the coefficients come from their
    Taylor series, so value and gradient are exact at and near the identity.
    """
    aa = _check_last(axis_angle, (3,), "axis-angle")
    return _rodrigues_frames_last(aa.unsqueeze(-1)).squeeze(-1)


def matrix_to_rot6d(R: torch.Tensor) -> torch.Tensor:
    """Rotation matrices ``(..., 3, 3)`` → 6D ``(..., 6)``: the first two columns, concatenated."""
    R = _check_last(R, (3, 3), "rotation matrix")
    return torch.cat([R[..., :, 0], R[..., :, 1]], dim=-1)


def rot6d_to_matrix(d6: torch.Tensor) -> torch.Tensor:
    """6D ``(..., 6)`` → rotation matrices ``(..., 3, 3)`` by Gram-Schmidt (Zhou et al. 2019)."""
    d6 = _check_last(d6, (6,), "6D rotation")
    a1, a2 = d6[..., :3], d6[..., 3:]
    b1 = a1 / torch.linalg.norm(a1, dim=-1, keepdim=True)
    b2 = a2 - (b1 * a2).sum(-1, keepdim=True) * b1
    b2 = b2 / torch.linalg.norm(b2, dim=-1, keepdim=True)
    b3 = torch.linalg.cross(b1, b2, dim=-1)
    return torch.stack([b1, b2, b3], dim=-1)


def matrix_to_quaternion_wxyz(R: torch.Tensor) -> torch.Tensor:
    """Rotation matrices ``(..., 3, 3)`` → unit quaternions ``(..., 4)`` (w, x, y, z): of the four
    candidate solutions, per element the one with the largest divisor (stable at every angle)."""
    m = _check_last(R, (3, 3), "rotation matrix")
    tr = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    cands = torch.stack([
        torch.stack([1 + tr, m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]], -1),
        torch.stack([m[..., 2, 1] - m[..., 1, 2], 1 + m[..., 0, 0] - m[..., 1, 1] - m[..., 2, 2], m[..., 0, 1] + m[..., 1, 0],
                     m[..., 0, 2] + m[..., 2, 0]], -1),
        torch.stack([m[..., 0, 2] - m[..., 2, 0], m[..., 0, 1] + m[..., 1, 0], 1 - m[..., 0, 0] + m[..., 1, 1] - m[..., 2, 2],
                     m[..., 1, 2] + m[..., 2, 1]], -1),
        torch.stack([m[..., 1, 0] - m[..., 0, 1], m[..., 0, 2] + m[..., 2, 0], m[..., 1, 2] + m[..., 2, 1],
                     1 - m[..., 0, 0] - m[..., 1, 1] + m[..., 2, 2]], -1),
    ], dim=-2)
    diag = torch.stack([1 + tr, 1 + m[..., 0, 0] - m[..., 1, 1] - m[..., 2, 2], 1 - m[..., 0, 0] + m[..., 1, 1] - m[..., 2, 2],
                        1 - m[..., 0, 0] - m[..., 1, 1] + m[..., 2, 2]], -1)
    best = torch.argmax(diag, dim=-1)
    q = torch.gather(cands, -2, best[..., None, None].expand(best.shape + (1, 4)))[..., 0, :]
    return q / torch.linalg.norm(q, dim=-1, keepdim=True)


def matrix_to_axis_angle(R: torch.Tensor) -> torch.Tensor:
    """Rotation matrices ``(..., 3, 3)`` → axis-angle ``(..., 3)``, angle in [0, π] (through the quaternion,
    as :func:`hcm.geometry.matrix_to_axis_angle`)."""
    q = matrix_to_quaternion_wxyz(R)
    q = torch.where(q[..., :1] < 0, -q, q)  # q and -q are one rotation: w >= 0 puts the angle in [0, π]
    w, xyz = q[..., :1], q[..., 1:]
    s = torch.linalg.norm(xyz, dim=-1, keepdim=True)
    angle = 2.0 * torch.atan2(s, w)
    small = s < 1e-8
    factor = torch.where(small, 2.0 / w.clamp(min=1e-12), angle / torch.where(small, torch.ones_like(s), s))
    return xyz * factor


def rotation_vee(R: torch.Tensor) -> torch.Tensor:
    """``(..., 3)`` axis × sin(angle) of rotations ``(..., 3, 3)``: the vector of their antisymmetric part."""
    R = _check_last(R, (3, 3), "rotation matrix")
    return 0.5 * torch.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], dim=-1)


def geodesic_angle(R_a: torch.Tensor, R_b: torch.Tensor) -> torch.Tensor:
    """Angle (rad) of ``R_aᵀ R_b`` for rotations ``(..., 3, 3)`` → ``(...)``, by atan2 of the sine and
    cosine, so the gradient stays finite at 0."""
    M = R_a.transpose(-1, -2) @ R_b
    cos = (M[..., 0, 0] + M[..., 1, 1] + M[..., 2, 2] - 1.0) * 0.5
    s = torch.stack([M[..., 2, 1] - M[..., 1, 2], M[..., 0, 2] - M[..., 2, 0], M[..., 1, 0] - M[..., 0, 1]], -1)
    sin = torch.sqrt((s * s).sum(-1) * 0.25 + 1e-12)
    return torch.atan2(sin, cos)


def _levels(parents: tuple[int, ...]) -> list[tuple[list[int], list[int]]]:
    """Depth levels of a tree: per level, its joints and each one's parent's position in the level before."""
    depth = [0] * len(parents)
    for j in range(1, len(parents)):
        if not 0 <= parents[j] < j:
            raise ValueError(f"parents must list each parent before its child, got {parents}")
        depth[j] = depth[parents[j]] + 1
    levels: list[list[int]] = [[] for _ in range(max(depth) + 1)]
    for j, d in enumerate(depth):
        levels[d].append(j)
    out = [(levels[0], [])]
    for d in range(1, len(levels)):
        prev = levels[d - 1]
        out.append((levels[d], [prev.index(parents[j]) for j in levels[d]]))
    return out


_LEVEL_CACHE: dict[tuple[int, ...], tuple] = {}


def _selector(local: list[int], prev_size: int):
    """How to pick each joint's parent from the previous level: by broadcasting (one parent),
    a slice (consecutive parents) or an index; the first two avoid a scatter in the backward pass."""
    if prev_size == 1:
        return ("all", None)
    if local == list(range(local[0], local[0] + len(local))):
        return ("slice", (local[0], local[0] + len(local)))
    return ("index", torch.as_tensor(local))


def _pick(x: torch.Tensor, sel) -> torch.Tensor:
    kind, arg = sel
    if kind == "all":
        return x
    if kind == "slice":
        return x[arg[0]:arg[1]]
    return take(x, arg)


def _level_plan(parents: tuple[int, ...], device: torch.device):
    key = tuple(parents)
    if key not in _LEVEL_CACHE:
        levels = _levels(key)
        order = [j for joints, _ in levels for j in joints]
        inverse = None if order == list(range(len(key))) else torch.as_tensor([order.index(j) for j in range(len(key))])
        plan = []
        for d in range(1, len(levels)):
            joints, local = levels[d]
            plan.append((torch.as_tensor(joints), _selector(local, len(levels[d - 1][0])),
                         torch.as_tensor([parents[j] for j in joints]),
                         _selector([j - 1 for j in joints], 0)))
        _LEVEL_CACHE[key] = (plan, inverse)
    plan, inverse = _LEVEL_CACHE[key]
    if device.type != "cpu":
        def mv(sel):
            return (sel[0], sel[1].to(device) if isinstance(sel[1], torch.Tensor) else sel[1])

        plan = [(j.to(device), mv(s), p.to(device), mv(ls)) for j, s, p, ls in plan]
        inverse = None if inverse is None else inverse.to(device)
    return plan, inverse


def _rodrigues_frames_last(aa: torch.Tensor) -> torch.Tensor:
    """Axis-angle ``(K, 3, N)`` → rotation matrices ``(K, 3, 3, N)``, frames in the last axis."""
    x, y, z = aa.unbind(-2)
    theta2 = x * x + y * y + z * z
    small = theta2 < _SMALL_ANGLE**2
    theta = torch.sqrt(torch.where(small, torch.ones_like(theta2), theta2))
    a = torch.where(small, 1.0 - theta2 / 6.0, torch.sin(theta) / theta)
    b = torch.where(small, 0.5 - theta2 / 24.0, (1.0 - torch.cos(theta)) / (theta * theta))
    c = 1.0 - b * theta2  # = cos θ, written so that the Taylor branch stays consistent
    bx, by, bz = b * x, b * y, b * z
    ax, ay, az = a * x, a * y, a * z
    R = torch.stack([c + bx * x, bx * y - az, bx * z + ay,
                     bx * y + az, c + by * y, by * z - ax,
                     bx * z - ay, by * z + ax, c + bz * z], dim=-2)
    return R.reshape(aa.shape[:-2] + (3, 3) + aa.shape[-1:])


def _mm_fl(A: torch.Tensor, B: torch.Tensor) -> torch.Tensor:
    # (K, 3, 3, N) @ (K, 3, 3, N): broadcast multiply + sum, vectorised along the frame axis; on
    # CPU this is several times faster than bmm on many tiny 3x3 matrices.
    return (A[:, :, :, None, :] * B[:, None, :, :, :]).sum(2)


def _fk_frames_last(rest, R0, L, tr, parents):
    """FK with frames last: rest ``(J, 3, N|1)``, R0 ``(3, 3, N)``, L ``(J-1, 3, 3, N)``, tr ``(3, N)``."""
    plan, inverse = _level_plan(parents, rest.device)
    R_prev = R0[None]
    J_prev = (rest[0] + tr)[None]
    Rs, Js = [R_prev], [J_prev]
    for joints, sel, par, lsel in plan:
        Rp = _pick(R_prev, sel)
        bones = take(rest, joints) - take(rest, par)  # (k, 3, N|1)
        J_prev = _pick(J_prev, sel) + (Rp * bones[:, None, :, :]).sum(2)
        R_prev = _mm_fl(Rp, _pick(L, lsel))
        Rs.append(R_prev.expand((len(joints),) + R_prev.shape[1:]))
        Js.append(J_prev.expand((len(joints),) + J_prev.shape[1:]))
    joints_t, R_t = torch.cat(Js, 0), torch.cat(Rs, 0)
    if inverse is not None:
        joints_t, R_t = take(joints_t, inverse), take(R_t, inverse)
    return joints_t, R_t


def _to_frames_last(x: torch.Tensor, batch: tuple[int, ...], tail: tuple[int, ...]) -> torch.Tensor:
    x = x.expand(batch + tail).reshape((-1,) + tail)
    return x.permute(tuple(range(1, len(tail) + 1)) + (0,))


def _from_frames_last(x: torch.Tensor, batch: tuple[int, ...]) -> torch.Tensor:
    x = x.permute((x.ndim - 1,) + tuple(range(x.ndim - 1)))
    return x.reshape(batch + x.shape[1:])


def forward_kinematics(
    rest_joints: torch.Tensor,
    global_orient: torch.Tensor,
    local_rotations: torch.Tensor,
    transl: torch.Tensor,
    parents: tuple[int, ...] = HCM24_PARENTS,
    *,
    axis_angle: bool = False,
) -> tuple[torch.Tensor, torch.Tensor]:
    """World joint positions and orientations, the torch twin of :func:`hcm.kinematics.forward_kinematics`.

    Args:
        rest_joints: ``(..., J, 3)`` rest-pose joints (J = 24 for HCM-24), broadcast over the batch.
        global_orient: ``(..., 3, 3)`` root rotation matrices (``(..., 3)`` with ``axis_angle``).
        local_rotations: ``(..., J-1, 3, 3)`` rotations of joints 1..J-1 relative to their parents,
            in world-aligned rest frames (``(..., J-1, 3)`` with ``axis_angle``).
        transl: ``(..., 3)`` root translation.
        axis_angle: the rotations are axis-angle vectors (converted inside, faster than calling
            :func:`axis_angle_to_matrix` first).

    Returns:
        ``joints (..., J, 3)`` and ``R_world (..., J, 3, 3)``.

    Inside, the batch is flattened and moved to the last axis and the tree is walked one depth
    level at a time (9 levels for HCM-24), so each level is a few large vectorised operations.
    """
    n = len(parents)
    rot = (3,) if axis_angle else (3, 3)
    rest_joints = _check_last(rest_joints, (n, 3), "rest_joints")
    local_rotations = _check_last(local_rotations, (n - 1,) + rot, "local_rotations")
    global_orient = _check_last(global_orient, rot, "global_orient")
    transl = _check_last(transl, (3,), "transl")
    batch = torch.broadcast_shapes(rest_joints.shape[:-2], global_orient.shape[:-len(rot)],
                                   local_rotations.shape[:-len(rot) - 1], transl.shape[:-1])
    _level_plan(parents, rest_joints.device)  # validates the tree
    if rest_joints[..., 0, 0].numel() == 1:
        rest = rest_joints.reshape(n, 3, 1)  # one skeleton for every frame: broadcast, no copy
    else:
        rest = _to_frames_last(rest_joints, batch, (n, 3))
    R0 = _to_frames_last(global_orient, batch, rot)
    L = _to_frames_last(local_rotations, batch, (n - 1,) + rot)
    tr = _to_frames_last(transl, batch, (3,))
    if axis_angle:
        R0 = _rodrigues_frames_last(R0[None])[0]
        L = _rodrigues_frames_last(L)
    joints, R_world = _fk_frames_last(rest, R0, L, tr, parents)
    return _from_frames_last(joints, batch), _from_frames_last(R_world, batch)
