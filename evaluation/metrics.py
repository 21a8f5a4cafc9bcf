"""Alignment-based metrics of human and camera motion (docs/metrics.md), as pure functions.

Every function takes metres and returns *per-item* errors in millimetres (per frame, or per
frame and joint for foot sliding), so that a dataset statistic can pool items over people and
sequences. Alignments fit the prediction onto the ground truth, ``gt ≈ s R pred + t`` (Umeyama).

Shapes: ``pred, gt (T, J, 3)`` joints over the frames both have, with their frame indices
``frames (T,)`` where gaps matter (accelerations use only runs of consecutive frames).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hcm.conventions import FOOT_JOINTS, ROOT_JOINT
from hcm.geometry import apply_similarity, norm3, similarity_from_moments, umeyama

M_TO_MM = 1000.0

#: The paper's eight columns (PACE Table 1), in its order.
PAPER_METRICS = ("W-MPJPE", "WA-MPJPE", "W-RJE", "PA-MPJPE", "ACCEL", "ATE", "ATE-S", "CAM ACCEL")
#: Beyond the paper, as WHAM and GVHMR report.
EXTRA_METRICS = ("W-MPJPE100", "WA-MPJPE100", "RTE", "JITTER", "FOOT SLIDING")
HUMAN_METRICS = ("W-MPJPE", "WA-MPJPE", "W-RJE", "PA-MPJPE", "ACCEL") + EXTRA_METRICS
CAMERA_METRICS = ("ATE", "ATE-S", "CAM ACCEL")
ALL_METRICS = PAPER_METRICS + EXTRA_METRICS

UNITS = {
    "W-MPJPE": "mm", "WA-MPJPE": "mm", "W-RJE": "mm", "PA-MPJPE": "mm", "ACCEL": "mm/frame^2",
    "ATE": "mm", "ATE-S": "mm", "CAM ACCEL": "mm/frame^2", "W-MPJPE100": "mm", "WA-MPJPE100": "mm",
    "RTE": "% of distance travelled", "JITTER": "mm/frame^3", "FOOT SLIDING": "mm/frame",
}

#: The alignment each metric uses (documented in docs/metrics.md).
ALIGNMENT = {
    "W-MPJPE": "Sim(3) on all joints of the first two frames",
    "W-RJE": "Sim(3) on all joints of the first two frames",
    "WA-MPJPE": "Sim(3) on all joints of all frames",
    "PA-MPJPE": "Sim(3) per frame",
    "ACCEL": "WA alignment, then pelvis-centred",
    "ATE": "Sim(3) on camera centres",
    "ATE-S": "SE(3) on camera centres (no scale)",
    "CAM ACCEL": "ATE alignment",
    "W-MPJPE100": "Sim(3) on the first two frames of each chunk",
    "WA-MPJPE100": "Sim(3) on all joints of each chunk",
    "RTE": "SE(3) on the root trajectory; error / ground-truth path length",
    "JITTER": "WA alignment; prediction only",
    "FOOT SLIDING": "WA alignment; prediction during ground-truth contacts",
}

#: A ground-truth camera whose centres stay within this radius (m) counts as static.
STATIC_CAMERA_RADIUS_M = 1e-3
#: Tracks whose ground-truth root travels less than this (m) are left out of RTE.
RTE_MIN_PATH_M = 0.5


@dataclass(frozen=True)
class Alignment:
    """A similarity ``x ↦ s R x + t`` and how it was fitted."""

    s: float
    R: np.ndarray
    t: np.ndarray
    kind: str

    def apply(self, points: np.ndarray) -> np.ndarray:
        return apply_similarity(np.asarray(self.s), self.R, self.t, points)


def fit_alignment(pred_points: np.ndarray, gt_points: np.ndarray, *, with_scale: bool = True,
                  with_rotation: bool = True, kind: str = "") -> Alignment:
    """One similarity fitting ``pred_points (N, 3)`` onto ``gt_points (N, 3)``."""
    s, R, t = umeyama(pred_points.reshape(-1, 3), gt_points.reshape(-1, 3),
                      with_scale=with_scale, with_rotation=with_rotation)
    return Alignment(float(s), R, t, kind)


def joint_errors(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """Euclidean joint errors ``(T, J)`` in mm of joints ``(T, J, 3)`` in metres."""
    return norm3(pred - gt) * M_TO_MM


def first_frames_alignment(pred: np.ndarray, gt: np.ndarray, *, n_frames: int = 2) -> Alignment:
    """The W-MPJPE alignment: Sim(3) on all joints of the first ``n_frames`` frames."""
    n = min(n_frames, len(pred))
    return fit_alignment(pred[:n], gt[:n], kind=f"sim3-first{n}")


def wa_alignment(pred: np.ndarray, gt: np.ndarray) -> Alignment:
    """The WA-MPJPE alignment: Sim(3) on all joints of all frames."""
    return fit_alignment(pred, gt, kind="sim3-all")


def w_mpjpe(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """World MPJPE per frame ``(T,)``: one Sim(3) from the first two frames, applied to all."""
    return joint_errors(first_frames_alignment(pred, gt).apply(pred), gt).mean(axis=-1)


def w_rje(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """World root (pelvis) joint error per frame ``(T,)`` under the W-MPJPE alignment."""
    aligned = first_frames_alignment(pred, gt).apply(pred)
    return joint_errors(aligned[:, ROOT_JOINT], gt[:, ROOT_JOINT])


def wa_mpjpe(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """World-aligned MPJPE per frame ``(T,)``."""
    return joint_errors(wa_alignment(pred, gt).apply(pred), gt).mean(axis=-1)


def pa_mpjpe(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """Procrustes-aligned MPJPE per frame ``(T,)``: one Sim(3) per frame."""
    s, R, t = umeyama(pred, gt, with_scale=True)
    # s R p + t - g with R scaled in place of scaling the points: one pass fewer.
    sR = s[..., None, None] * R
    return joint_errors(pred @ np.swapaxes(sR, -1, -2) + t[..., None, :], gt).mean(axis=-1)


def _runs_mask(frames: np.ndarray, width: int) -> np.ndarray:
    """``(T - width + 1,)`` True where ``frames[i : i + width]`` are consecutive integers."""
    frames = np.asarray(frames)
    if len(frames) < width:
        return np.zeros(0, dtype=bool)
    step = np.diff(frames) == 1
    ok = np.ones(len(frames) - width + 1, dtype=bool)
    for k in range(width - 1):
        ok &= step[k: k + len(ok)]
    return ok


def second_difference(x: np.ndarray, frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Central second differences ``x[t+1] - 2 x[t] + x[t-1]`` over consecutive frames only.

    Returns the differences ``(V, ...)`` and the mask ``(T - 2,)`` of the centres kept.
    """
    ok = _runs_mask(frames, 3)
    acc = x[2:] - 2.0 * x[1:-1] + x[:-2]
    return acc[ok], ok


def _accel_from_residual(residual: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """ACCEL from ``aligned - gt (T, J, 3)``: the second difference is linear, so the difference of
    the pelvis-centred accelerations is the second difference of the pelvis-centred residual."""
    centred = residual - residual[:, ROOT_JOINT: ROOT_JOINT + 1]
    acc, _ = second_difference(centred, frames)
    return norm3(acc).mean(axis=-1) * M_TO_MM


def accel_error(pred: np.ndarray, gt: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """ACCEL per valid frame ``(V,)`` in mm/frame²: WA-aligned, pelvis-centred joints,
    mean over joints of ``‖a_pred − a_gt‖`` with ``a = x[t+1] − 2 x[t] + x[t−1]``."""
    return _accel_from_residual(wa_alignment(pred, gt).apply(pred) - gt, frames)


def chunk_slices(n: int, chunk: int) -> list[slice]:
    """Consecutive chunks of ``chunk`` frames; a last, shorter chunk is kept if it has ≥ 2 frames
    (or if it is the only one)."""
    if chunk < 2:
        raise ValueError(f"chunk must be at least 2 frames, got {chunk}")
    return [slice(a, min(a + chunk, n)) for a in range(0, n, chunk) if min(a + chunk, n) - a >= 2 or a == 0]


def w_mpjpe_chunked(pred: np.ndarray, gt: np.ndarray, *, chunk: int = 100) -> np.ndarray:
    """W-MPJPE100 per frame ``(T',)``: W-MPJPE restarted on every chunk of ``chunk`` frames."""
    return np.concatenate([w_mpjpe(pred[sl], gt[sl]) for sl in chunk_slices(len(pred), chunk)])


def wa_mpjpe_chunked(pred: np.ndarray, gt: np.ndarray, *, chunk: int = 100) -> np.ndarray:
    """WA-MPJPE100 per frame ``(T',)``: WA-MPJPE on every chunk of ``chunk`` frames."""
    return np.concatenate([wa_mpjpe(pred[sl], gt[sl]) for sl in chunk_slices(len(pred), chunk)])


@dataclass(frozen=True)
class FrameMoments:
    """Per-frame moments of a track's joints, prediction against ground truth.

    The Sim(3) fit of any run of frames follows from them exactly (the parallel-axis theorem
    combines per-frame centred moments), so the W, WA and chunk alignments need no pass over
    the joints of their own. Shapes: ``mu_pred, mu_gt (T, 3)``, ``cov (T, 3, 3)`` — per frame
    ``Σ_j (g_j − μ_g)(p_j − μ_p)ᵀ`` —, ``sq_pred (T,)`` — ``Σ_j |p_j − μ_p|²`` —, and the centred
    joints ``pred_c, gt_c (T, J, 3)`` (kept for the per-frame PA residual).
    """

    mu_pred: np.ndarray
    mu_gt: np.ndarray
    cov: np.ndarray
    sq_pred: np.ndarray
    pred_c: np.ndarray
    gt_c: np.ndarray

    @classmethod
    def of(cls, pred: np.ndarray, gt: np.ndarray) -> FrameMoments:
        J = pred.shape[-2]
        w = np.full(J, 1.0 / J)
        mu_p, mu_g = w @ pred, w @ gt
        pred_c, gt_c = pred - mu_p[:, None], gt - mu_g[:, None]
        cov = np.swapaxes(gt_c, -1, -2) @ pred_c
        sq = np.einsum("tij,tij->t", pred_c, pred_c)
        return cls(mu_p, mu_g, cov, sq, pred_c, gt_c)

    @property
    def n_joints(self) -> int:
        return self.pred_c.shape[-2]

    def chunk_fits(self, chunks: list[slice]) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...],
                                                     tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
        """Sim(3) fits ``(s, R, t)`` of: the first two frames (W), all frames (WA), the first two
        frames of each chunk (W100) and each chunk (WA100), for ``chunks`` from :func:`chunk_slices`.

        Run sums come from reshaped full chunks (no loop over frames or runs); the per-frame means
        are taken relative to the first frame's so that combining them loses nothing to rounding.
        """
        J = self.n_joints
        ref_p, ref_g = self.mu_pred[0], self.mu_gt[0]
        mp, mg = self.mu_pred - ref_p, self.mu_gt - ref_g
        per_frame = (np.ones(len(mp)), mp, mg, self.cov, self.sq_pred,
                     mg[:, :, None] * mp[:, None, :], np.einsum("ti,ti->t", mp, mp))
        size = chunks[0].stop - chunks[0].start
        n_full = sum(1 for c in chunks if c.stop - c.start == size)

        def run_sums(head: int | None) -> list[np.ndarray]:
            """Per chunk, sums over its frames (or over its first ``head`` frames)."""
            out = []
            for x in per_frame:
                full = x[: n_full * size].reshape((n_full, size) + x.shape[1:])[:, :head].sum(axis=1)
                tail = [x[c][:head].sum(axis=0)[None] for c in chunks[n_full:]]
                out.append(np.concatenate([full, *tail]))
            return out

        def fits(n, sp, sg, scov, ssq, sgp, spp):
            mu_p, mu_g = sp / n[:, None], sg / n[:, None]
            cov = (scov + J * (sgp - n[:, None, None] * mu_g[:, :, None] * mu_p[:, None, :])) / (J * n[:, None, None])
            var = (ssq + J * (spp - n * np.einsum("ri,ri->r", mu_p, mu_p))) / (J * n)
            s, R, t = similarity_from_moments(mu_p + ref_p, mu_g + ref_g, cov, var)
            return s, R, t

        heads = run_sums(2)
        whole = run_sums(None)
        total = [x.sum(axis=0, keepdims=True) for x in per_frame]  # every frame, dropped tails too
        first2 = [x[:1] for x in heads]
        # One batched solve for every run.
        stacked = [np.concatenate(parts) for parts in zip(first2, total, heads, whole)]
        s, R, t = fits(*stacked)
        n_c = len(chunks)
        pick = lambda a, b: (s[a:b], R[a:b], t[a:b])  # noqa: E731
        return pick(0, 1), pick(1, 2), pick(2, 2 + n_c), pick(2 + n_c, 2 + 2 * n_c)

    def pa_errors(self) -> np.ndarray:
        """PA-MPJPE per frame ``(T,)`` (one Sim(3) per frame) from the centred joints."""
        J = self.n_joints
        s, R, _ = similarity_from_moments(self.mu_pred, self.mu_gt, self.cov / J, self.sq_pred / J)
        sR = s[:, None, None] * R
        return norm3(self.pred_c @ np.swapaxes(sR, -1, -2) - self.gt_c).mean(axis=-1) * M_TO_MM


def _chunk_errors(pred: np.ndarray, gt: np.ndarray, chunks: list[slice],
                  fits: tuple[np.ndarray, np.ndarray, np.ndarray]) -> np.ndarray:
    """Per-frame MPJPE with fit ``i`` applied to the frames of ``chunks[i]`` (from
    :func:`chunk_slices`), concatenated. The full-length chunks go through one batched product."""
    s, R, t = fits
    size = chunks[0].stop - chunks[0].start
    n_full = sum(1 for c in chunks if c.stop - c.start == size)
    out = []
    if n_full:
        J = pred.shape[-2]
        P = pred[: n_full * size].reshape(n_full, size * J, 3)
        G = gt[: n_full * size].reshape(n_full, size * J, 3)
        err = joint_errors(apply_similarity(s[:n_full], R[:n_full], t[:n_full], P), G)
        out.append(err.reshape(n_full * size, J).mean(axis=-1))
    for i in range(n_full, len(chunks)):
        c = chunks[i]
        out.append(joint_errors(apply_similarity(s[i], R[i], t[i], pred[c]), gt[c]).mean(axis=-1))
    return np.concatenate(out)


def path_length(points: np.ndarray) -> float:
    """Length in metres of the polyline ``(T, 3)``."""
    return float(norm3(np.diff(points, axis=0)).sum())


def rte(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """Root translation error per frame ``(T,)`` in % of the ground-truth root path length.

    SE(3) alignment of the predicted root trajectory onto the ground truth (WHAM's RTE).
    Empty when the ground-truth root travels less than :data:`RTE_MIN_PATH_M`.
    """
    root_p, root_g = pred[:, ROOT_JOINT], gt[:, ROOT_JOINT]
    length = path_length(root_g)
    if length < RTE_MIN_PATH_M:
        return np.zeros(0)
    al = fit_alignment(root_p, root_g, with_scale=False, kind="se3-root")
    err = norm3(al.apply(root_p) - root_g)
    return 100.0 * err / length


def _jitter_aligned(aligned: np.ndarray, frames: np.ndarray) -> np.ndarray:
    ok = _runs_mask(frames, 4)
    jerk = aligned[3:] - 3.0 * aligned[2:-1] + 3.0 * aligned[1:-2] - aligned[:-3]
    return norm3(jerk[ok]).mean(axis=-1) * M_TO_MM


def jitter(pred: np.ndarray, gt: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """Jitter per valid frame ``(V,)`` in mm/frame³: mean norm of the third difference of the
    WA-aligned predicted joints (the alignment puts every method in the ground truth's scale)."""
    return _jitter_aligned(wa_alignment(pred, gt).apply(pred), frames)


def _foot_sliding_aligned(aligned: np.ndarray, frames: np.ndarray, contacts: np.ndarray) -> np.ndarray:
    feet = list(FOOT_JOINTS)
    step = _runs_mask(frames, 2)[:, None] & contacts[:-1, feet] & contacts[1:, feet]
    disp = norm3(aligned[1:, feet] - aligned[:-1, feet]) * M_TO_MM
    return disp[step]


def foot_sliding(pred: np.ndarray, gt: np.ndarray, frames: np.ndarray, contacts: np.ndarray) -> np.ndarray:
    """Foot sliding ``(V,)`` in mm/frame: displacement of each WA-aligned predicted ankle and foot
    joint between consecutive frames in which the ground truth has that joint in contact.

    ``contacts (T, 24)`` bool, the ground-truth contacts on the same frames.
    """
    return _foot_sliding_aligned(wa_alignment(pred, gt).apply(pred), frames, contacts)


def camera_is_static(gt_centers: np.ndarray) -> bool:
    """True when every ground-truth camera centre lies within the static radius of their mean."""
    return bool(np.max(norm3(gt_centers - gt_centers.mean(axis=0))) < STATIC_CAMERA_RADIUS_M)


def ate_alignment(pred_centers: np.ndarray, gt_centers: np.ndarray, *, with_scale: bool) -> Alignment:
    """Sim(3) (``with_scale``) or SE(3) fit of camera centres; translation only for a static camera."""
    if camera_is_static(gt_centers):
        return fit_alignment(pred_centers, gt_centers, with_rotation=False, kind="translation-static-camera")
    return fit_alignment(pred_centers, gt_centers, with_scale=with_scale,
                         kind="sim3-centres" if with_scale else "se3-centres")


def ate(pred_centers: np.ndarray, gt_centers: np.ndarray, *, with_scale: bool = True) -> np.ndarray:
    """Absolute trajectory error per frame ``(T,)`` in mm of camera centres ``(T, 3)``."""
    al = ate_alignment(pred_centers, gt_centers, with_scale=with_scale)
    return norm3(al.apply(pred_centers) - gt_centers) * M_TO_MM


def cam_accel(pred_centers: np.ndarray, gt_centers: np.ndarray) -> np.ndarray:
    """CAM ACCEL per frame ``(T-2,)`` in mm/frame² after the ATE (Sim(3)) alignment."""
    aligned = ate_alignment(pred_centers, gt_centers, with_scale=True).apply(pred_centers)
    frames = np.arange(len(gt_centers))
    acc_p, _ = second_difference(aligned, frames)
    acc_g, _ = second_difference(gt_centers, frames)
    return norm3(acc_p - acc_g) * M_TO_MM


def human_metrics(pred: np.ndarray, gt: np.ndarray, frames: np.ndarray, contacts: np.ndarray,
                  *, chunk: int = 100) -> dict[str, np.ndarray]:
    """Every human metric's per-item errors for one matched track over its shared frames.

    The same values as the single-metric functions above (tests hold them equal), computed in
    fewer passes: one pass gathers per-frame moments, from which the per-frame (PA), first-two-frames
    (W), whole-track (WA) and per-chunk Sim(3) fits all follow in one batched solve.
    """
    mom = FrameMoments.of(pred, gt)
    chunks = chunk_slices(len(pred), chunk)
    (w_fit, wa_fit, w100_fits, wa100_fits) = mom.chunk_fits(chunks)
    w_err = joint_errors(apply_similarity(w_fit[0][0], w_fit[1][0], w_fit[2][0], pred), gt)
    wa = apply_similarity(wa_fit[0][0], wa_fit[1][0], wa_fit[2][0], pred)
    wa_residual = wa - gt
    return {
        "W-MPJPE": w_err.mean(axis=-1),
        "WA-MPJPE": norm3(wa_residual).mean(axis=-1) * M_TO_MM,
        "W-RJE": w_err[:, ROOT_JOINT],
        "PA-MPJPE": mom.pa_errors(),
        "ACCEL": _accel_from_residual(wa_residual, frames),
        "W-MPJPE100": _chunk_errors(pred, gt, chunks, w100_fits),
        "WA-MPJPE100": _chunk_errors(pred, gt, chunks, wa100_fits),
        "RTE": rte(pred, gt),
        "JITTER": _jitter_aligned(wa, frames),
        "FOOT SLIDING": _foot_sliding_aligned(wa, frames, contacts),
    }


def camera_metrics(pred_centers: np.ndarray, gt_centers: np.ndarray) -> dict[str, np.ndarray]:
    """Every camera metric's per-frame errors for one sequence."""
    return {
        "ATE": ate(pred_centers, gt_centers, with_scale=True),
        "ATE-S": ate(pred_centers, gt_centers, with_scale=False),
        "CAM ACCEL": cam_accel(pred_centers, gt_centers),
    }
