"""Each metric: zero when perfect, invariant to exactly what its alignment removes, hand cases,
and equal to an independent reference (evo) where one exists."""

import numpy as np
import pytest
from evo.core import metrics as evo_metrics
from evo.core import trajectory as evo_trajectory
from evo.core.geometry import umeyama_alignment
from hypothesis import given, settings
from hypothesis import strategies as st

from evaluation import metrics as M
from hcm.fixtures import walking_person
from hcm.geometry import apply_similarity, axis_angle_to_matrix, matrix_to_quaternion_wxyz


def person(seed=0, n=60):
    rng = np.random.default_rng(seed)
    return walking_person(rng, n, start=np.zeros(3), heading=0.3, speed=1.2)["joints_world"]


def random_sim3(rng, scale=True):
    s = rng.uniform(0.5, 2.0) if scale else 1.0
    return s, axis_angle_to_matrix(rng.standard_normal(3)), rng.standard_normal(3) * 3


def sim(points, s, R, t):
    return s * points @ R.T + t


def trajectory(rng, n=80):
    t = np.linspace(0, 4, n)
    return np.stack([2 * np.cos(t), 1.5 * np.sin(1.3 * t), 1.5 + 0.2 * np.sin(3 * t)], -1) + 0.01 * rng.standard_normal((n, 3))


def all_human(pred, gt, contacts=None):
    frames = np.arange(len(gt))
    contacts = np.ones(gt.shape[:2], bool) if contacts is None else contacts
    return M.human_metrics(pred, gt, frames, contacts, chunk=20)


def test_every_metric_zero_for_perfect_prediction():
    gt = person()
    contacts = np.ones(gt.shape[:2], bool)
    results = all_human(gt.copy(), gt, contacts)
    for name, err in results.items():
        if name in ("JITTER", "FOOT SLIDING"):
            continue  # properties of the prediction (WHAM's definitions), checked below
        assert err.size > 0 and np.allclose(err, 0, atol=1e-7), name
    # A perfect prediction has exactly the ground truth's own jitter and foot motion.
    jerk = gt[3:] - 3 * gt[2:-1] + 3 * gt[1:-2] - gt[:-3]
    assert np.allclose(results["JITTER"], np.linalg.norm(jerk, axis=-1).mean(-1) * 1000, atol=1e-7)
    feet = list(M.FOOT_JOINTS)
    assert np.allclose(results["FOOT SLIDING"], (np.linalg.norm(np.diff(gt[:, feet], axis=0), axis=-1) * 1000).ravel(),
                       atol=1e-7)
    C = trajectory(np.random.default_rng(1))
    for name, err in M.camera_metrics(C.copy(), C).items():
        assert np.allclose(err, 0, atol=1e-7), name


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_global_similarity_removed_by_world_metrics(seed):
    """W-*, WA-*, PA-, ACCEL, RTE-free: a global Sim(3) of the prediction changes nothing."""
    rng = np.random.default_rng(seed)
    gt = person(seed % 7)
    noisy = gt + 0.02 * rng.standard_normal(gt.shape)
    base = all_human(noisy, gt)
    moved = all_human(sim(noisy, *random_sim3(rng)), gt)
    for name in ("W-MPJPE", "W-RJE", "WA-MPJPE", "PA-MPJPE", "ACCEL", "W-MPJPE100", "WA-MPJPE100", "JITTER",
                 "FOOT SLIDING"):
        assert np.allclose(base[name], moved[name], atol=1e-6), name


def test_rte_removes_rigid_motion_but_not_scale(rng):
    gt = person()
    noisy = gt + 0.02 * rng.standard_normal(gt.shape)
    base = M.rte(noisy, gt)
    assert np.allclose(M.rte(sim(noisy, *random_sim3(rng, scale=False)), gt), base, atol=1e-9)
    assert M.rte(sim(noisy, 1.5, np.eye(3), np.zeros(3)), gt).mean() > base.mean() + 1.0


def test_pa_removes_per_frame_similarity_but_wa_does_not(rng):
    gt = person()
    per_frame = np.stack([sim(f, *random_sim3(rng)) for f in gt])
    assert np.allclose(M.pa_mpjpe(per_frame, gt), 0, atol=1e-7)
    assert M.wa_mpjpe(per_frame, gt).mean() > 100
    assert M.w_mpjpe(per_frame, gt).mean() > 100


def test_wa_removes_global_but_not_drift():
    gt = person()
    drift = gt + np.arange(len(gt))[:, None, None] * np.array([0.01, 0, 0])
    assert M.wa_mpjpe(drift, gt).mean() > 1.0
    assert np.allclose(M.pa_mpjpe(drift, gt), 0, atol=1e-7)  # a per-frame translation is removed by PA


def test_w_mpjpe_hand_case():
    """Exact first two frames fix the alignment to the identity; later frames are off by d."""
    gt = person(n=10)
    d = np.array([0.03, -0.04, 0.0])  # |d| = 50 mm
    pred = gt.copy()
    pred[2:] += d
    expected = np.r_[np.zeros(2), np.full(8, 50.0)]
    assert np.allclose(M.w_mpjpe(pred, gt), expected, atol=1e-6)
    assert np.allclose(M.w_rje(pred, gt), expected, atol=1e-6)
    # Chunks of 5: the second chunk [5, 10) is re-aligned on its first two frames → zero error.
    assert np.allclose(M.w_mpjpe_chunked(pred, gt, chunk=5), np.r_[0, 0, 50, 50, 50, np.zeros(5)], atol=1e-6)


def test_accel_hand_case():
    """A wrist that wobbles ±a on alternate frames has second difference 4a (2a at the ends)."""
    gt = np.zeros((6, 24, 3))
    gt += np.linspace(0, 1, 24)[None, :, None] * np.array([1.0, 0.5, 0.2])  # a non-degenerate skeleton
    gt[:, :, 0] += np.arange(6)[:, None] * 0.05  # constant velocity: zero acceleration
    a = 0.001
    pred = gt.copy()
    wobble = a * (-1.0) ** np.arange(6)
    pred[:, 20, 2] += wobble
    d2 = wobble[2:] - 2 * wobble[1:-1] + wobble[:-2]  # = ±4a
    # Pelvis-centred second differences ignore the alignment's translation; the WA fit of 144 points
    # moves the rest by well under a micrometre.
    assert np.allclose(M.accel_error(pred, gt, np.arange(6)), np.abs(d2) * 1000 / 24, atol=2e-3)
    # A gap in the frames removes the centres next to it.
    frames = np.array([0, 1, 2, 4, 5, 6])
    assert len(M.accel_error(pred, gt, frames)) == 2  # centres 1 and 5 only


def test_second_difference_and_runs():
    x = np.arange(6.0) ** 2
    acc, ok = M.second_difference(x, np.arange(6))
    assert np.allclose(acc, 2.0) and ok.all()
    acc, ok = M.second_difference(x, np.array([0, 1, 2, 5, 6, 7]))
    assert ok.tolist() == [True, False, False, True]


def test_foot_sliding_counts_only_contact_frames():
    gt = person(n=12)
    pred = gt.copy()
    contacts = np.zeros((12, 24), bool)
    contacts[3:6, 7] = True  # left ankle planted for frames 3..5: 2 steps
    assert M.foot_sliding(pred, gt, np.arange(12), contacts).size == 2
    moving = M.foot_sliding(pred, gt, np.arange(12), contacts)
    expected = np.linalg.norm(np.diff(gt[3:6, 7], axis=0), axis=-1) * 1000
    assert np.allclose(moving, expected, atol=1e-6)


def test_jitter_of_smooth_quadratic_is_zero():
    """Third differences vanish on a trajectory quadratic in time (and a Sim(3) keeps it quadratic); a cubic
    term j t³/6 on every joint has third difference j at every frame."""
    t = np.arange(20.0)[:, None, None]
    base = person(n=1)[0]
    quad = base + t * np.array([0.03, 0.01, 0.0]) + t**2 * np.array([0.0, 0.002, 0.001])
    rng = np.random.default_rng(4)
    err = M.jitter(sim(quad, *random_sim3(rng)), quad, np.arange(20))
    assert err.shape == (17,) and np.allclose(err, 0, atol=1e-9)
    j = np.array([3e-4, -2e-4, 6e-4])  # |j| = 0.7 mm/frame³
    cubic = quad + t**3 / 6 * j
    # The WA fit maps the Sim(3) copy back onto the ground truth exactly: JITTER is the truth's own |j|.
    err = M.jitter(sim(cubic, *random_sim3(rng)), cubic, np.arange(20))
    assert np.allclose(err, 0.7, atol=1e-6)


def test_rte_hand_case_and_short_paths():
    gt = np.zeros((5, 24, 3))
    gt[:, :, 0] = np.arange(5)[:, None] * 0.5  # 2 m path
    gt[:, :, 1] = np.linspace(0, 0.1, 24)
    pred = gt.copy()
    pred[:, 0, 1] += np.array([0, 0, 0.1, 0, 0])  # one 10 cm root spike
    # The ground-truth root runs along x, so the SE(3) fit is fixed up to a turn about x, which keeps each
    # point's distance from the line. The predicted root's centroid is 2 cm off it (0.1 m / 5), so after the
    # fit the spike frame is 8 cm off and the other four 2 cm: of the 2 m path, 4% and 1%.
    err = M.rte(pred, gt)
    assert np.allclose(err, [1.0, 1.0, 4.0, 1.0, 1.0], rtol=0, atol=1e-9)
    assert M.rte(gt[:1].repeat(5, 0), gt[:1].repeat(5, 0)).size == 0  # standing still: left out


def test_ate_hand_cases():
    rng = np.random.default_rng(3)
    C = trajectory(rng)
    assert np.allclose(M.ate(C + 5.0, C), 0, atol=1e-7)
    mu = C.mean(0)
    scaled = 2 * (C - mu) + mu
    # The best rigid fit of a 2x-scaled copy leaves |x - μ| at every point; Sim(3) removes it.
    assert np.allclose(M.ate(scaled, C, with_scale=False), np.linalg.norm(C - mu, axis=-1) * 1000, atol=1e-6)
    assert np.allclose(M.ate(scaled, C, with_scale=True), 0, atol=1e-7)
    s, R, t = random_sim3(rng)
    assert np.allclose(M.ate(sim(C, s, R, t), C), 0, atol=1e-6)
    assert M.ate(sim(C, s, R, t), C, with_scale=False).mean() > 10  # ATE-S sees the scale
    assert np.allclose(M.ate(sim(C, 1.0, R, t), C, with_scale=False), 0, atol=1e-6)
    assert np.allclose(M.cam_accel(sim(C, s, R, t), C), 0, atol=1e-6)


def thue_morse(n: int) -> np.ndarray:
    """±1 signs of the Thue–Morse sequence; its first 2^k terms sum to zero against every polynomial in the
    frame index of degree < k (8 terms: up to quadratics, 16: up to cubics)."""
    return np.array([(-1.0) ** bin(i).count("1") for i in range(n)])


def centred_on(body: np.ndarray, path: np.ndarray) -> np.ndarray:
    """Joints ``(T, J, 3)`` moved so that each frame's joint centroid is ``path[t]``."""
    return body - body.mean(axis=1, keepdims=True) + path[:, None]


def wobbled_fit(gt: np.ndarray, h: float, direction: list[float]) -> tuple[np.ndarray, float]:
    """The hand case of the WA-type metrics: ``pred = gt + e`` with ``e_t = h·TM(t)·direction`` the same on
    every point of frame t, where TM is orthogonal to the (polynomial) path of the frames' centroids. Then
    Σe = 0 and Σ (g − ḡ) eᵀ = 0, so the cross-covariance is Σ (g − ḡ)(g − ḡ)ᵀ, symmetric positive: Umeyama
    gives R = I, s = G / (G + Σ|e|²) with G = Σ|g − ḡ|², t = (1 − s) ḡ. Returns e and s."""
    d = np.asarray(direction, float)
    e = np.broadcast_to(h * thue_morse(len(gt)).reshape(-1, *([1] * (gt.ndim - 1))) * d / np.linalg.norm(d),
                        gt.shape)
    G = ((gt - gt.reshape(-1, 3).mean(0)) ** 2).sum()
    return e, G / (G + (e**2).sum())


def test_wa_mpjpe_hand_case():
    """After the fit s(g + e) + (1 − s) ḡ, each joint is off by s e − (1 − s)(g − ḡ)."""
    t = np.arange(16.0)[:, None]
    path = np.array([1.0, 2.0, 0.9]) + t * [0.04, 0.01, 0] + t**2 * [0, 0.002, 0] + t**3 * [0, 0, 1e-4]
    gt = centred_on(person(n=16), path)
    e, s = wobbled_fit(gt, 0.1, [0, 0.6, 0.8])
    expected = np.linalg.norm(s * e - (1 - s) * (gt - gt.reshape(-1, 3).mean(0)), axis=-1).mean(-1) * 1000
    # Not a no-op of the scale: s = 0.979 and the frames' errors span 89.7-105.5 mm about h = 100 mm (measured).
    assert 0.97 < s < 0.99 and np.ptp(expected) > 10
    rng = np.random.default_rng(5)
    pred = sim(gt + e, *random_sim3(rng))
    assert np.allclose(M.wa_mpjpe(pred, gt), expected, rtol=0, atol=1e-6)
    fast = all_human(pred, gt)
    assert np.allclose(fast["WA-MPJPE"], expected, rtol=0, atol=1e-6)


def test_wa_mpjpe100_hand_case():
    """Chunks of 8 on 20 frames: [0, 8) is the wobble case of WA-MPJPE on its own centroid path, [8, 16) and
    the 4-frame tail are each an exact Sim(3) of the truth, a different one each (0 after their own fits)."""
    t = np.arange(20.0)[:, None]
    gt = centred_on(person(n=20), np.array([0.5, -1.0, 0.9]) + t * [0.05, 0.02, 0] + t**2 * [0, 0.003, 0.001])
    e, s = wobbled_fit(gt[:8], 0.05, [1, 0, 0])
    first = np.linalg.norm(s * e - (1 - s) * (gt[:8] - gt[:8].reshape(-1, 3).mean(0)), axis=-1).mean(-1) * 1000
    rng = np.random.default_rng(6)
    pred = np.concatenate([gt[:8] + e, sim(gt[8:16], *random_sim3(rng)), sim(gt[16:], *random_sim3(rng))])
    expected = np.r_[first, np.zeros(12)]
    assert np.allclose(M.wa_mpjpe_chunked(pred, gt, chunk=8), expected, rtol=0, atol=1e-6)
    fast = M.human_metrics(pred, gt, np.arange(20), np.ones((20, 24), bool), chunk=8)
    assert np.allclose(fast["WA-MPJPE100"], expected, rtol=0, atol=1e-6)
    assert M.wa_mpjpe(pred, gt).mean() > 100  # one fit for the whole track cannot undo three


def test_rte_hand_case_of_a_scaled_path():
    """A root path scaled 2× about its centroid: the best rigid fit is the identity (the cross-covariance is
    symmetric positive), leaving |g − ḡ| at each frame, in % of the truth's path length."""
    t = np.linspace(0, 1, 30)[:, None]
    root = np.hstack([2 * t, np.sin(3 * t), 0.3 * t**2])  # not in a line: a unique rotation
    body = person(n=30)
    gt = body - body[:, :1] + root[:, None]  # the pelvis on it
    mu = gt[:, 0].mean(0)
    pred = 2 * (gt - mu) + mu
    length = np.linalg.norm(np.diff(gt[:, 0], axis=0), axis=-1).sum()
    expected = 100 * np.linalg.norm(gt[:, 0] - mu, axis=-1) / length
    rng = np.random.default_rng(7)
    assert np.allclose(M.rte(sim(pred, *random_sim3(rng, scale=False)), gt), expected, rtol=0, atol=1e-9)


def test_cam_accel_hand_cases():
    # Static camera: a translation-only fit leaves second differences as they are; a prediction that
    # accelerates from rest by a has |a| at every frame.
    C = np.tile([1.0, 2.0, 1.6], (12, 1))
    a = np.array([0.002, -0.001, 0.002])  # |a| = 3 mm/frame²
    pred = C + 0.5 * np.arange(12.0)[:, None] ** 2 * a + 0.3
    assert np.allclose(M.cam_accel(pred, C), 3.0, rtol=0, atol=1e-9)
    # A moving camera on a cubic path, wobbled by h·TM(t): after the fit s(g + e) + (1 − s) ḡ the error of the
    # second differences is s Δ²e − (1 − s) Δ²g.
    t = np.arange(16.0)[:, None]
    gt = np.array([0.0, -3.0, 1.5]) + t * [0.05, 0.02, 0] + t**2 * [0, 0.004, 0.001] + t**3 * [1e-4, 0, 0]
    e, s = wobbled_fit(gt, 0.02, [0.3, 0.4, 1.2])
    d2 = lambda x: x[2:] - 2 * x[1:-1] + x[:-2]  # noqa: E731
    expected = np.linalg.norm(s * d2(e) - (1 - s) * d2(gt), axis=-1) * 1000
    # |Δ²e| is 2h or 4h, 40 or 80 mm/frame², times s = 0.9984: 39.93 to 79.88 (measured).
    assert 0.998 < s < 0.999 and 39.9 < expected.min() and expected.max() < 79.9
    rng = np.random.default_rng(8)
    assert np.allclose(M.cam_accel(sim(gt + e, *random_sim3(rng)), gt), expected, rtol=0, atol=1e-6)


def test_static_camera_uses_translation_only():
    C = np.tile([1.0, 2.0, 1.6], (20, 1))
    assert M.camera_is_static(C)
    pred = C + np.array([0.0, 0.1, 0.0]) + 0.005 * np.random.default_rng(0).standard_normal((20, 3))
    al = M.ate_alignment(pred, C, with_scale=True)
    assert al.kind == "translation-static-camera" and al.s == 1.0 and np.allclose(al.R, np.eye(3))
    err = M.ate(pred, C)
    assert np.all(np.isfinite(err)) and 0 < err.mean() < 15


def evo_ate(pred_C, gt_C, *, with_scale):
    def traj(C):
        q = np.tile([1.0, 0, 0, 0], (len(C), 1))
        return evo_trajectory.PoseTrajectory3D(positions_xyz=C, orientations_quat_wxyz=q,
                                               timestamps=np.arange(len(C), dtype=float))
    ref, est = traj(gt_C), traj(pred_C)
    est.align(ref, correct_scale=with_scale)
    ape = evo_metrics.APE(evo_metrics.PoseRelation.translation_part)
    ape.process_data((ref, est))
    return ape.get_statistic(evo_metrics.StatisticsType.mean)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_ate_equals_evo_ape(seed):
    rng = np.random.default_rng(seed)
    gt_C = trajectory(rng, n=int(rng.integers(10, 120)))
    s, R, t = random_sim3(rng)
    pred_C = sim(gt_C + 0.05 * rng.standard_normal(gt_C.shape), s, R, t)
    for with_scale in (True, False):
        ours = M.ate(pred_C, gt_C, with_scale=with_scale).mean() / 1000
        assert abs(ours - evo_ate(pred_C, gt_C, with_scale=with_scale)) < 1e-6


def evo_fit(pred: np.ndarray, gt: np.ndarray, *, with_scale: bool) -> np.ndarray:
    """``pred`` after evo's Umeyama fit of all its points onto ``gt``'s."""
    R, t, c = umeyama_alignment(pred.reshape(-1, 3).T, gt.reshape(-1, 3).T, with_scale=with_scale)
    return c * pred @ R.T + t


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_wa_rte_and_cam_accel_equal_evo(seed):
    """WA-MPJPE, WA-MPJPE100, RTE and CAM ACCEL against evo: its Umeyama fit (all joints of all frames, of
    each chunk, SE(3) of the root path) and its Sim(3) trajectory alignment for the camera, then the
    metric's error written out from docs/metrics.md."""
    rng = np.random.default_rng(seed)
    n, chunk = int(rng.integers(20, 90)), int(rng.integers(5, 40))  # 20 frames walk 0.8 m, over RTE's 0.5 m
    gt = person(seed % 5, n=n)
    pred = sim(gt + 0.03 * rng.standard_normal(gt.shape), *random_sim3(rng))
    mpjpe = lambda p, g: np.linalg.norm(p - g, axis=-1).mean(-1) * 1000  # noqa: E731
    assert np.allclose(M.wa_mpjpe(pred, gt), mpjpe(evo_fit(pred, gt, with_scale=True), gt), rtol=0, atol=1e-6)
    ref100 = np.concatenate([mpjpe(evo_fit(pred[sl], gt[sl], with_scale=True), gt[sl])
                             for sl in M.chunk_slices(n, chunk)])
    assert np.allclose(M.wa_mpjpe_chunked(pred, gt, chunk=chunk), ref100, rtol=0, atol=1e-6)
    root = evo_fit(pred[:, 0], gt[:, 0], with_scale=False)
    length = np.linalg.norm(np.diff(gt[:, 0], axis=0), axis=-1).sum()
    assert np.allclose(M.rte(pred, gt), 100 * np.linalg.norm(root - gt[:, 0], axis=-1) / length, rtol=0, atol=1e-9)
    fast = M.human_metrics(pred, gt, np.arange(n), np.ones((n, 24), bool), chunk=chunk)
    assert np.allclose(fast["WA-MPJPE100"], ref100, rtol=0, atol=1e-6)
    # CAM ACCEL: evo's trajectory alignment with scale, then second differences of the centres.
    gt_C = trajectory(rng, n=n)
    pred_C = sim(gt_C + 0.02 * rng.standard_normal(gt_C.shape), *random_sim3(rng))
    ref, est = (evo_trajectory.PoseTrajectory3D(positions_xyz=C, orientations_quat_wxyz=np.tile([1.0, 0, 0, 0], (n, 1)),
                                                timestamps=np.arange(n, dtype=float)) for C in (gt_C, pred_C))
    est.align(ref, correct_scale=True)
    d2 = lambda x: x[2:] - 2 * x[1:-1] + x[:-2]  # noqa: E731
    expected = np.linalg.norm(d2(est.positions_xyz) - d2(gt_C), axis=-1) * 1000
    assert np.allclose(M.cam_accel(pred_C, gt_C), expected, rtol=0, atol=1e-6)


def test_pa_mpjpe_equals_evo_umeyama_per_frame(rng):
    gt = person(n=15)
    pred = gt + 0.03 * rng.standard_normal(gt.shape)
    ref = []
    for p, g in zip(pred, gt):
        R, t, c = umeyama_alignment(p.T, g.T, with_scale=True)
        ref.append(np.linalg.norm(c * p @ R.T + t - g, axis=-1).mean() * 1000)
    assert np.allclose(M.pa_mpjpe(pred, gt), ref, atol=1e-6)


def test_alignment_object_applies_fit(rng):
    gt = person(n=5)
    s, R, t = random_sim3(rng)
    al = M.wa_alignment(sim(gt, s, R, t), gt)
    assert np.allclose(al.apply(sim(gt, s, R, t)), gt, atol=1e-8)
    assert al.kind == "sim3-all"
    assert np.allclose(apply_similarity(np.asarray(al.s), al.R, al.t, sim(gt, s, R, t)), gt, atol=1e-8)


def test_chunk_slices():
    assert M.chunk_slices(250, 100) == [slice(0, 100), slice(100, 200), slice(200, 250)]
    assert M.chunk_slices(201, 100) == [slice(0, 100), slice(100, 200)]  # a 1-frame tail is dropped
    assert M.chunk_slices(1, 100) == [slice(0, 1)]
    with pytest.raises(ValueError):
        M.chunk_slices(10, 1)


def test_metric_tables_are_complete():
    assert set(M.UNITS) == set(M.ALL_METRICS) == set(M.ALIGNMENT)
    assert len(M.PAPER_METRICS) == 8
    assert matrix_to_quaternion_wxyz(np.eye(3)).tolist() == [1, 0, 0, 0]


@settings(max_examples=80, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(1, 260), st.integers(2, 60))
def test_fast_human_metrics_equal_the_definitions(seed, n, chunk):
    """human_metrics (moments, one batched solve) against the one-metric reference functions."""
    rng = np.random.default_rng(seed)
    gt = person(seed % 5, n=n) + rng.uniform(-20, 20, 3)  # far from the origin: tests conditioning
    pred = sim(gt + 0.03 * rng.standard_normal(gt.shape), *random_sim3(rng))
    frames = np.cumsum(rng.integers(1, 3, n))  # with gaps
    contacts = rng.random((n, 24)) < 0.5
    fast = M.human_metrics(pred, gt, frames, contacts, chunk=chunk)
    ref = {
        "W-MPJPE": M.w_mpjpe(pred, gt), "WA-MPJPE": M.wa_mpjpe(pred, gt), "W-RJE": M.w_rje(pred, gt),
        "PA-MPJPE": M.pa_mpjpe(pred, gt), "ACCEL": M.accel_error(pred, gt, frames),
        "W-MPJPE100": M.w_mpjpe_chunked(pred, gt, chunk=chunk), "WA-MPJPE100": M.wa_mpjpe_chunked(pred, gt, chunk=chunk),
        "RTE": M.rte(pred, gt), "JITTER": M.jitter(pred, gt, frames),
        "FOOT SLIDING": M.foot_sliding(pred, gt, frames, contacts),
    }
    assert set(fast) == set(ref)
    for name in ref:
        assert fast[name].shape == ref[name].shape, name
        assert np.allclose(fast[name], ref[name], rtol=0, atol=1e-6), name  # 1 nm
