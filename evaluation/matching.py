"""Matching predicted tracks to ground-truth people (docs/metrics.md, "Track matching").

A track and a person are compared by their mean box IoU over the frames both have; the
Hungarian algorithm (scipy's ``linear_sum_assignment``) maximises the total IoU and pairs
under ``min_iou`` are dropped. A track that names its ``gt_person`` is paired directly.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

DEFAULT_MIN_IOU = 0.3


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU ``(...)`` of xyxy boxes ``a, b (..., 4)``; 0 where the union is empty."""
    ix = np.clip(np.minimum(a[..., 2], b[..., 2]) - np.maximum(a[..., 0], b[..., 0]), 0, None)
    iy = np.clip(np.minimum(a[..., 3], b[..., 3]) - np.maximum(a[..., 1], b[..., 1]), 0, None)
    inter = ix * iy
    area_a = (a[..., 2] - a[..., 0]) * (a[..., 3] - a[..., 1])
    area_b = (b[..., 2] - b[..., 0]) * (b[..., 3] - b[..., 1])
    union = area_a + area_b - inter
    return np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0)


def shared_frames(frames_a: np.ndarray, frames_b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Frames both sorted index arrays hold, and their positions in each: ``(frames, ia, ib)``."""
    return np.intersect1d(frames_a, frames_b, assume_unique=True, return_indices=True)


def mean_track_iou(frames_a: np.ndarray, boxes_a: np.ndarray, frames_b: np.ndarray, boxes_b: np.ndarray) -> float:
    """Mean box IoU over shared frames; 0 when the tracks share no frame."""
    _, ia, ib = shared_frames(frames_a, frames_b)
    if len(ia) == 0:
        return 0.0
    return float(box_iou(boxes_a[ia], boxes_b[ib]).mean())


def _dense(frames: Sequence[np.ndarray], boxes: Sequence[np.ndarray], T: int) -> tuple[np.ndarray, np.ndarray]:
    """Boxes on a common frame axis: ``(N, T, 4)`` and a presence mask ``(N, T)``."""
    dense = np.zeros((len(frames), T, 4))
    present = np.zeros((len(frames), T), dtype=bool)
    for i, (f, b) in enumerate(zip(frames, boxes)):
        dense[i, f] = b
        present[i, f] = True
    return dense, present


def pairwise_mean_iou(track_frames: Sequence[np.ndarray], track_boxes: Sequence[np.ndarray],
                      person_frames: Sequence[np.ndarray], person_boxes: Sequence[np.ndarray]) -> np.ndarray:
    """``(K, P)`` mean box IoU of every track with every person over their shared frames (0 if none);
    the same as :func:`mean_track_iou` per pair, computed at once on a common frame axis."""
    K, P = len(track_frames), len(person_frames)
    if K == 0 or P == 0:
        return np.zeros((K, P))
    T = max((int(f[-1]) + 1 for f in (*track_frames, *person_frames) if len(f)), default=1)
    tb, tp = _dense(track_frames, track_boxes, T)
    pb, pp = _dense(person_frames, person_boxes, T)
    shared = tp[:, None, :] & pp[None, :, :]  # (K, P, T)
    iou = np.where(shared, box_iou(tb[:, None], pb[None, :]), 0.0)
    n = shared.sum(axis=-1)
    return np.where(n > 0, iou.sum(axis=-1) / np.maximum(n, 1), 0.0)


@dataclass
class Matching:
    """``pairs`` of (track position, person index, mean IoU); the rest ``missed``/``spurious``."""

    pairs: list[tuple[int, int, float]] = field(default_factory=list)
    missed: list[int] = field(default_factory=list)
    spurious: list[int] = field(default_factory=list)


def match_tracks(
    track_frames: Sequence[np.ndarray],
    track_boxes: Sequence[np.ndarray],
    person_frames: Sequence[np.ndarray],
    person_boxes: Sequence[np.ndarray],
    *,
    gt_person: Sequence[int | None] | None = None,
    min_iou: float = DEFAULT_MIN_IOU,
) -> Matching:
    """Match K tracks to P people (boxes xyxy per frame) by mean IoU and Hungarian assignment."""
    K, P = len(track_frames), len(person_frames)
    gt_person = list(gt_person) if gt_person is not None else [None] * K
    iou = pairwise_mean_iou(track_frames, track_boxes, person_frames, person_boxes)
    result = Matching()
    fixed_tracks = {k for k in range(K) if gt_person[k] is not None}
    fixed_people = {gt_person[k] for k in fixed_tracks}
    for k in sorted(fixed_tracks):
        result.pairs.append((k, int(gt_person[k]), float(iou[k, gt_person[k]])))
    free_t = [k for k in range(K) if k not in fixed_tracks]
    free_p = [p for p in range(P) if p not in fixed_people]
    if free_t and free_p:
        sub = iou[np.ix_(free_t, free_p)]
        rows, cols = linear_sum_assignment(sub, maximize=True)
        for r, c in zip(rows, cols):
            if sub[r, c] >= min_iou:
                result.pairs.append((free_t[r], free_p[c], float(sub[r, c])))
    result.pairs.sort()
    matched_t = {k for k, _, _ in result.pairs}
    matched_p = {p for _, p, _ in result.pairs}
    result.missed = [p for p in range(P) if p not in matched_p]
    result.spurious = [k for k in range(K) if k not in matched_t]
    return result
