"""Pure, batched geometry on numpy arrays (docs/conventions.md).

Every function broadcasts over leading batch dimensions, written ``...`` in the shapes below.
Rotations are matrices inside the code, axis-angle in files and 6D for networks; the 6D
representation is the first two *columns* of the matrix, ``(..., 6) = [R[:, 0], R[:, 1]]``.
Similarity fits follow Umeyama (1991): ``dst ≈ s * R @ src + t``.
"""

from __future__ import annotations

import numpy as np

_EPS = 1e-12


def _check_last(x: np.ndarray, shape: tuple[int, ...], name: str) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64)
    if x.shape[x.ndim - len(shape):] != shape or x.ndim < len(shape):
        raise ValueError(f"Invalid {name} shape {x.shape}: expected (..., {', '.join(map(str, shape))}).")
    return x


def skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrices of vectors ``(..., 3)`` → ``(..., 3, 3)``."""
    v = _check_last(v, (3,), "vector")
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    o = np.zeros_like(x)
    return np.stack([o, -z, y, z, o, -x, -y, x, o], axis=-1).reshape(v.shape[:-1] + (3, 3))


def axis_angle_to_matrix(axis_angle: np.ndarray) -> np.ndarray:
    """Rodrigues' formula: axis-angle ``(..., 3)`` (angle = norm) → rotation matrices ``(..., 3, 3)``."""
    aa = _check_last(axis_angle, (3,), "axis-angle")
    theta = np.linalg.norm(aa, axis=-1)[..., None, None]
    K = skew(aa)
    small = theta < 1e-6
    safe = np.where(small, 1.0, theta)
    # Taylor series below 1e-6 rad keeps full precision where sin(θ)/θ would cancel.
    a = np.where(small, 1.0 - theta**2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - theta**2 / 24.0, (1.0 - np.cos(safe)) / safe**2)
    return np.eye(3) + a * K + b * (K @ K)


def matrix_to_axis_angle(R: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` → axis-angle ``(..., 3)`` with angle in [0, π].

    Goes through the unit quaternion, which is stable at every angle including π.
    """
    q = matrix_to_quaternion_wxyz(R)
    w = q[..., :1]
    xyz = q[..., 1:]
    # q and -q are the same rotation: take w >= 0 so the angle lies in [0, π].
    sign = np.where(w < 0, -1.0, 1.0)
    w, xyz = w * sign, xyz * sign
    s = np.linalg.norm(xyz, axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(s, w)
    small = s < 1e-8
    factor = np.where(small, 2.0 / np.where(small, np.maximum(w, _EPS), 1.0), angle / np.where(small, 1.0, s))
    return xyz * factor


def matrix_to_quaternion_wxyz(R: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` → unit quaternions ``(..., 4)`` ordered (w, x, y, z)."""
    R = _check_last(R, (3, 3), "rotation matrix")
    m = R
    tr = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    # Four candidate solutions; pick per element the one with the largest, best-conditioned divisor.
    cands = np.stack(
        [
            np.stack([1 + tr, m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]], -1),
            np.stack([m[..., 2, 1] - m[..., 1, 2], 1 + m[..., 0, 0] - m[..., 1, 1] - m[..., 2, 2], m[..., 0, 1] + m[..., 1, 0], m[..., 0, 2] + m[..., 2, 0]], -1),
            np.stack([m[..., 0, 2] - m[..., 2, 0], m[..., 0, 1] + m[..., 1, 0], 1 - m[..., 0, 0] + m[..., 1, 1] - m[..., 2, 2], m[..., 1, 2] + m[..., 2, 1]], -1),
            np.stack([m[..., 1, 0] - m[..., 0, 1], m[..., 0, 2] + m[..., 2, 0], m[..., 1, 2] + m[..., 2, 1], 1 - m[..., 0, 0] - m[..., 1, 1] + m[..., 2, 2]], -1),
        ],
        axis=-2,
    )
    diag = np.stack([1 + tr, 1 + m[..., 0, 0] - m[..., 1, 1] - m[..., 2, 2],
                     1 - m[..., 0, 0] + m[..., 1, 1] - m[..., 2, 2], 1 - m[..., 0, 0] - m[..., 1, 1] + m[..., 2, 2]], -1)
    best = np.argmax(diag, axis=-1)
    q = np.take_along_axis(cands, best[..., None, None], axis=-2)[..., 0, :]
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quaternion_wxyz_to_matrix(q: np.ndarray) -> np.ndarray:
    """Quaternions ``(..., 4)`` (w, x, y, z), normalised here → rotation matrices ``(..., 3, 3)``."""
    q = _check_last(q, (4,), "quaternion")
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack(
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
         2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
         2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        axis=-1,
    ).reshape(q.shape[:-1] + (3, 3))


def matrix_to_rot6d(R: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` → 6D ``(..., 6)``: the first two columns, concatenated."""
    R = _check_last(R, (3, 3), "rotation matrix")
    return np.concatenate([R[..., :, 0], R[..., :, 1]], axis=-1)


def rot6d_to_matrix(d6: np.ndarray) -> np.ndarray:
    """6D ``(..., 6)`` → rotation matrices ``(..., 3, 3)`` by Gram-Schmidt (Zhou et al. 2019)."""
    d6 = _check_last(d6, (6,), "6D rotation")
    a1, a2 = d6[..., :3], d6[..., 3:]
    b1 = a1 / np.linalg.norm(a1, axis=-1, keepdims=True)
    b2 = a2 - np.sum(b1 * a2, axis=-1, keepdims=True) * b1
    b2 = b2 / np.linalg.norm(b2, axis=-1, keepdims=True)
    b3 = np.cross(b1, b2)
    return np.stack([b1, b2, b3], axis=-1)


def rotation_angle(R: np.ndarray) -> np.ndarray:
    """Geodesic angle in radians ``(...)`` of rotation matrices ``(..., 3, 3)``."""
    R = _check_last(R, (3, 3), "rotation matrix")
    cos = (np.trace(R, axis1=-2, axis2=-1) - 1.0) / 2.0
    return np.arccos(np.clip(cos, -1.0, 1.0))


def det3(M: np.ndarray) -> np.ndarray:
    """Determinants ``(...)`` of 3×3 matrices ``(..., 3, 3)``, in closed form (no LAPACK loop)."""
    return (M[..., 0, 0] * (M[..., 1, 1] * M[..., 2, 2] - M[..., 1, 2] * M[..., 2, 1])
            - M[..., 0, 1] * (M[..., 1, 0] * M[..., 2, 2] - M[..., 1, 2] * M[..., 2, 0])
            + M[..., 0, 2] * (M[..., 1, 0] * M[..., 2, 1] - M[..., 1, 1] * M[..., 2, 0]))


def _subfactors(a: list[list[np.ndarray]]) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """The 2×2 minors of rows 0–1 (``s``) and rows 2–3 (``c``) of a 4×4 matrix given by entries."""
    s = [a[0][0] * a[1][1] - a[1][0] * a[0][1], a[0][0] * a[1][2] - a[1][0] * a[0][2],
         a[0][0] * a[1][3] - a[1][0] * a[0][3], a[0][1] * a[1][2] - a[1][1] * a[0][2],
         a[0][1] * a[1][3] - a[1][1] * a[0][3], a[0][2] * a[1][3] - a[1][2] * a[0][3]]
    c = [a[2][0] * a[3][1] - a[3][0] * a[2][1], a[2][0] * a[3][2] - a[3][0] * a[2][2],
         a[2][0] * a[3][3] - a[3][0] * a[2][3], a[2][1] * a[3][2] - a[3][1] * a[2][2],
         a[2][1] * a[3][3] - a[3][1] * a[2][3], a[2][2] * a[3][3] - a[3][2] * a[2][3]]
    return s, c


def _det4_entries(a: list[list[np.ndarray]]) -> np.ndarray:
    s, c = _subfactors(a)
    return s[0] * c[5] - s[1] * c[4] + s[2] * c[3] + s[3] * c[2] - s[4] * c[1] + s[5] * c[0]


def _adjugate4_entries(a: list[list[np.ndarray]]) -> list[list[np.ndarray]]:
    """Entries of ``adj(A) = det(A) A⁻¹`` from the entries of a 4×4 matrix (arrays broadcast)."""
    s, c = _subfactors(a)
    return [
        [a[1][1] * c[5] - a[1][2] * c[4] + a[1][3] * c[3], -a[0][1] * c[5] + a[0][2] * c[4] - a[0][3] * c[3],
         a[3][1] * s[5] - a[3][2] * s[4] + a[3][3] * s[3], -a[2][1] * s[5] + a[2][2] * s[4] - a[2][3] * s[3]],
        [-a[1][0] * c[5] + a[1][2] * c[2] - a[1][3] * c[1], a[0][0] * c[5] - a[0][2] * c[2] + a[0][3] * c[1],
         -a[3][0] * s[5] + a[3][2] * s[2] - a[3][3] * s[1], a[2][0] * s[5] - a[2][2] * s[2] + a[2][3] * s[1]],
        [a[1][0] * c[4] - a[1][1] * c[2] + a[1][3] * c[0], -a[0][0] * c[4] + a[0][1] * c[2] - a[0][3] * c[0],
         a[3][0] * s[4] - a[3][1] * s[2] + a[3][3] * s[0], -a[2][0] * s[4] + a[2][1] * s[2] - a[2][3] * s[0]],
        [-a[1][0] * c[3] + a[1][1] * c[1] - a[1][2] * c[0], a[0][0] * c[3] - a[0][1] * c[1] + a[0][2] * c[0],
         -a[3][0] * s[3] + a[3][1] * s[1] - a[3][2] * s[0], a[2][0] * s[3] - a[2][1] * s[1] + a[2][2] * s[0]],
    ]


def _entries(A: np.ndarray) -> list[list[np.ndarray]]:
    """Contiguous ``(...)`` arrays of the entries of ``A (..., m, n)``: elementwise work on them
    is much faster than on strided views."""
    comp = np.ascontiguousarray(np.moveaxis(A, (-2, -1), (0, 1)))
    return [[comp[i, j] for j in range(A.shape[-1])] for i in range(A.shape[-2])]


def adjugate4(A: np.ndarray) -> np.ndarray:
    """Adjugates ``(..., 4, 4)`` of 4×4 matrices (``adj(A) = det(A) A⁻¹``) from 2×2 sub-factors."""
    b = _adjugate4_entries(_entries(np.asarray(A, dtype=np.float64)))
    return np.stack([np.stack(row, axis=-1) for row in b], axis=-2)


def det4(A: np.ndarray) -> np.ndarray:
    """Determinants ``(...)`` of 4×4 matrices, in closed form."""
    return _det4_entries(_entries(np.asarray(A, dtype=np.float64)))


#: Batches smaller than this use the SVD: the closed form pays off only over many matrices.
_HORN_MIN_BATCH = 32
#: Below this relative gap product the quaternion solution is ill-conditioned; SVD takes over.
_HORN_MIN_GAP = 1e-6


def _rotation_svd(cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    U, D, Vt = np.linalg.svd(cov)
    sign = np.where(det3(U) * det3(Vt) < 0, -1.0, 1.0)  # reflection guard: det(R) = +1
    R = U @ (Vt * np.stack([np.ones_like(sign), np.ones_like(sign), sign], axis=-1)[..., :, None])
    return R, D[..., 0] + D[..., 1] + sign * D[..., 2]


def optimal_rotation(cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rotation maximising ``trace(Rᵀ cov)`` over SO(3), and that maximum.

    ``cov (..., 3, 3)`` is ``Σ dst srcᵀ``. Horn's quaternion method in closed form, batched
    without a per-matrix LAPACK call: the largest eigenvalue of Horn's 4×4 matrix by Newton's
    method on its characteristic polynomial (monotone from the upper bound ‖cov‖₁-like start),
    its eigenvector from the adjugate of ``N - λI``. Near-degenerate cases (nearly collinear
    points, where that eigenvector is ill-conditioned) fall back to the SVD solution.

    Returns ``R (..., 3, 3)`` and ``λ_max (...)``; Umeyama's ``trace(D S)`` equals ``λ_max``.
    Small batches go straight to the SVD, which is cheaper there (the two agree to 1e-12).
    """
    cov = np.asarray(cov, dtype=np.float64)
    if cov[..., 0, 0].size < _HORN_MIN_BATCH:
        return _rotation_svd(cov)
    # Horn's S_ab = Σ src_a dst_b = cov_ba; work on contiguous per-entry arrays.
    (xx, yx, zx), (xy, yy, zy), (xz, yz, zz) = _entries(cov)
    N = [[xx + yy + zz, yz - zy, zx - xz, xy - yx],
         [yz - zy, xx - yy - zz, xy + yx, zx + xz],
         [zx - xz, xy + yx, -xx + yy - zz, yz + zy],
         [xy - yx, zx + xz, yz + zy, -xx - yy + zz]]
    # det(N - λI) = λ⁴ + c2 λ² + c1 λ + c0 (trace N = 0), c2 = -2‖S‖², c1 = -8 det S.
    frob2 = xx * xx + xy * xy + xz * xz + yx * yx + yy * yy + yz * yz + zx * zx + zy * zy + zz * zz
    c2 = -2.0 * frob2
    c1 = -8.0 * (xx * (yy * zz - yz * zy) - xy * (yx * zz - yz * zx) + xz * (yx * zy - yy * zx))
    c0 = _det4_entries(N)
    # λ_max ≤ Σ σ_i ≤ √3 ‖S‖_F; P is convex right of λ_max, so Newton descends monotonically.
    lam = np.sqrt(3.0 * frob2) + 1e-300
    for _ in range(60):
        p = ((lam * lam + c2) * lam + c1) * lam + c0
        dp = (4.0 * lam * lam + 2.0 * c2) * lam + c1
        step = np.where(dp > 0, p / np.where(dp > 0, dp, 1.0), 0.0)
        lam = lam - step
        if np.all(np.abs(step) <= 1e-15 * np.abs(lam)):
            break
    # Near a double root (nearly collinear points) Newton stalls where P is lost in rounding:
    # such elements, detected by their residual, take the SVD path.
    residual = np.abs(((lam * lam + c2) * lam + c1) * lam + c0)
    converged = residual <= 1e-12 * lam**4
    shifted = [[N[i][j] - lam if i == j else N[i][j] for j in range(4)] for i in range(4)]
    adj = _adjugate4_entries(shifted)
    # adj(N - λI) = Π(λ_k - λ) q qᵀ: its columns are all q; take the one with the largest diagonal.
    diag = np.stack([adj[i][i] for i in range(4)], axis=-1)
    best = np.argmax(np.abs(diag), axis=-1)
    cols = np.stack([np.stack([adj[i][j] for i in range(4)], axis=-1) for j in range(4)], axis=-2)
    q = np.take_along_axis(cols, best[..., None, None], axis=-2)[..., 0, :]
    norm = np.sqrt(np.sum(q * q, axis=-1))
    scale = np.sqrt(frob2) + 1e-300  # ‖S‖_F, the unit of the eigenvalue gaps
    ok = converged & (np.max(np.abs(diag), axis=-1) > _HORN_MIN_GAP * scale**3)
    R = quaternion_wxyz_to_matrix(np.where(ok[..., None], q, np.array([1.0, 0, 0, 0])) /
                                  np.where(ok, norm, 1.0)[..., None])
    if not np.all(ok):
        R[~ok] = _rotation_svd(cov[~ok])[0]
    # The maximum itself, evaluated at the rotation found: exact to rounding, and consistent with R.
    return R, np.einsum("...ij,...ij->...", R, cov)


def umeyama(
    src: np.ndarray,
    dst: np.ndarray,
    *,
    with_scale: bool = True,
    with_rotation: bool = True,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Least-squares similarity (or rigid, or translation-only) fit ``dst ≈ s R src + t``.

    Args:
        src: points ``(..., N, 3)`` to be moved (the prediction).
        dst: target points ``(..., N, 3)`` (the ground truth).
        with_scale: fit the scale ``s`` (Sim(3)); otherwise ``s = 1`` (SE(3)).
        with_rotation: fit ``R``; otherwise ``R = I`` and ``s = 1`` (translation only).

    Returns:
        ``s (...)``, ``R (..., 3, 3)``, ``t (..., 3)``. Where ``src`` has no spread the scale
        is undetermined and is returned as 1.
    """
    src = _check_last(src, (3,), "src points")
    dst = _check_last(dst, (3,), "dst points")
    if src.shape != dst.shape or src.ndim < 2:
        raise ValueError(f"Invalid point shapes {src.shape} and {dst.shape}: expected equal (..., N, 3).")
    n = src.shape[-2]
    weights = np.full(n, 1.0 / n)
    mu_src = weights @ src  # a BLAS mean: a reduction over a length-3 inner axis is slow
    mu_dst = weights @ dst
    batch = src.shape[:-2]
    if not with_rotation:
        return np.ones(batch), np.broadcast_to(np.eye(3), batch + (3, 3)).copy(), mu_dst - mu_src
    xs = src - mu_src[..., None, :]
    xd = dst - mu_dst[..., None, :]
    cov = np.swapaxes(xd, -1, -2) @ xs / n  # (..., 3, 3), Σ_dst,src
    var_src = np.einsum("...ij,...ij->...", xs, xs) / n
    return similarity_from_moments(mu_src, mu_dst, cov, var_src, with_scale=with_scale)


def similarity_from_moments(
    mu_src: np.ndarray, mu_dst: np.ndarray, cov: np.ndarray, var_src: np.ndarray, *, with_scale: bool = True
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Umeyama's fit from the moments of the two point sets: means ``(..., 3)``, cross-covariance
    ``cov = mean((dst - μ_dst)(src - μ_src)ᵀ) (..., 3, 3)`` and ``var_src = mean(|src - μ_src|²) (...)``.

    Lets a caller fit many subsets (frames, chunks) from moments it combined itself, without
    another pass over the points. Returns ``s (...)``, ``R (..., 3, 3)``, ``t (..., 3)``.
    """
    R, trace_ds = optimal_rotation(cov)
    if with_scale:
        s = np.where(var_src > _EPS, trace_ds / np.where(var_src > _EPS, var_src, 1.0), 1.0)
    else:
        s = np.ones(np.shape(var_src))
    t = mu_dst - s[..., None] * (R @ mu_src[..., None])[..., 0]
    return s, R, t



def norm3(v: np.ndarray) -> np.ndarray:
    """Euclidean norms ``(...)`` of 3-vectors ``(..., 3)``; several times faster than
    ``np.linalg.norm(v, axis=-1)`` on large batches."""
    return np.sqrt(v[..., 0] * v[..., 0] + v[..., 1] * v[..., 1] + v[..., 2] * v[..., 2])


def apply_similarity(s: np.ndarray, R: np.ndarray, t: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``s R x + t`` for points ``(..., N, 3)`` with ``s (...)``, ``R (..., 3, 3)``, ``t (..., 3)``."""
    points = _check_last(points, (3,), "points")
    s = np.asarray(s, dtype=np.float64)
    # Scaling the 3×3 matrices instead of the points saves a pass over the points.
    return rotate_points(s[..., None, None] * np.asarray(R), points) + np.asarray(t)[..., None, :]


def rotate_points(R: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``R @ x`` for points ``(..., N, 3)`` and rotations ``(..., 3, 3)`` (or one ``(3, 3)``).

    One rotation is a single BLAS product over all points; a batch uses numpy's batched matmul
    (measured faster than einsum or writing out the nine products).
    """
    R = np.asarray(R, dtype=np.float64)
    if R.ndim == 2:
        return (points.reshape(-1, 3) @ R.T).reshape(points.shape)
    return points @ np.swapaxes(R, -1, -2)


def procrustes_align(src: np.ndarray, dst: np.ndarray, *, with_scale: bool = True) -> np.ndarray:
    """``src (..., N, 3)`` aligned onto ``dst`` by one similarity per leading index (per frame)."""
    s, R, t = umeyama(src, dst, with_scale=with_scale)
    return apply_similarity(s, R, t, src)


def camera_centers(R_cw: np.ndarray, t_cw: np.ndarray) -> np.ndarray:
    """World positions ``(..., 3)`` of cameras with extrinsics ``R_cw (..., 3, 3)``, ``t_cw (..., 3)``."""
    R_cw = _check_last(R_cw, (3, 3), "R_cw")
    t_cw = _check_last(t_cw, (3,), "t_cw")
    return -np.einsum("...ji,...j->...i", R_cw, t_cw)


def invert_pose(R: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of the rigid transform ``x ↦ R x + t``: world-to-camera ⇄ camera-to-world."""
    R = _check_last(R, (3, 3), "R")
    t = _check_last(t, (3,), "t")
    R_inv = np.swapaxes(R, -1, -2)
    return R_inv, -np.einsum("...ij,...j->...i", R_inv, t)


def world_to_camera(points_world: np.ndarray, R_cw: np.ndarray, t_cw: np.ndarray) -> np.ndarray:
    """Points ``(T, N, 3)`` in the world → camera frame with per-frame ``R_cw (T,3,3)``, ``t_cw (T,3)``."""
    points_world = _check_last(points_world, (3,), "points")
    return np.einsum("...ij,...nj->...ni", R_cw, points_world) + np.asarray(t_cw)[..., None, :]


def project_points(
    points_world: np.ndarray, K: np.ndarray, R_cw: np.ndarray, t_cw: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Pinhole projection with per-frame intrinsics.

    Args:
        points_world: ``(T, N, 3)`` world points.
        K: ``(T, 3, 3)`` intrinsics; ``R_cw (T, 3, 3)``, ``t_cw (T, 3)`` world-to-camera.

    Returns:
        ``uv (T, N, 2)`` pixel coordinates (pixel (0, 0) is the centre of the top-left pixel) and
        ``z (T, N)`` the planar depth in the camera frame. Points with ``z <= 0`` get ``uv = nan``.
    """
    K = _check_last(K, (3, 3), "K")
    X = world_to_camera(points_world, R_cw, t_cw)
    z = X[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        xy = X[..., :2] / np.where(z > 0, z, np.nan)[..., None]
    u = K[..., None, 0, 0] * xy[..., 0] + K[..., None, 0, 1] * xy[..., 1] + K[..., None, 0, 2]
    v = K[..., None, 1, 1] * xy[..., 1] + K[..., None, 1, 2]
    return np.stack([u, v], axis=-1), z


def look_at_R_cw(eye: np.ndarray, target: np.ndarray, up: np.ndarray | None = None) -> np.ndarray:
    """World-to-camera rotations ``(..., 3, 3)`` of OpenCV cameras at ``eye`` looking at ``target``.

    ``up`` (default +Z) fixes the roll: the image's -y axis points as close to ``up`` as possible.
    """
    eye = _check_last(eye, (3,), "eye")
    target = _check_last(target, (3,), "target")
    up = np.array([0.0, 0.0, 1.0]) if up is None else _check_last(up, (3,), "up")
    z = target - eye
    z = z / np.linalg.norm(z, axis=-1, keepdims=True)
    x = np.cross(z, np.broadcast_to(up, z.shape))
    x = x / np.linalg.norm(x, axis=-1, keepdims=True)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=-2)
