"""Simulated tracks (ByteTrack-like): ground-truth identities, frames dropped where little of the person
is visible, optional fragmentation and identity switches between overlapping people."""

from __future__ import annotations

import numpy as np

from baselines.perception.noise import NoisePreset


def box_iou(a: np.ndarray, b: np.ndarray) -> float:
    """IoU of two xyxy boxes ``(4,)``."""
    w = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    h = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = w * h
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0


def assign_tracks(rng: np.random.Generator, frames: list[np.ndarray], bbox: list[np.ndarray],
                  visible_fraction: list[np.ndarray], n_frames: int,
                  preset: NoisePreset) -> list[tuple[int, list[tuple[int, int]]]]:
    """Tracks as ``(track_id, [(person, row), ...])`` in frame order; ``row`` indexes the person's arrays.

    Per person ``frames (Ti,)``, ``bbox (Ti, 4)``, ``visible_fraction (Ti,)``. A person's frames with a
    visible fraction under ``min_visible_fraction`` (or an empty box) are not detected. Track ids start
    at 0 in order of first appearance.
    """
    P = len(frames)
    label = np.full((P, n_frames), -1, dtype=np.int64)   # provisional track label per person and frame
    row = np.full((P, n_frames), -1, dtype=np.int64)
    for p in range(P):
        b = bbox[p]
        ok = (visible_fraction[p] >= preset.min_visible_fraction) & (b[:, 2] > b[:, 0]) & (b[:, 3] > b[:, 1])
        label[p, frames[p][ok]] = p
        row[p, frames[p]] = np.arange(len(frames[p]))
    next_label = P
    for f in range(1, n_frames):
        # Fragmentation: the track of person p continues under a fresh label from frame f on.
        for p in range(P):
            if label[p, f] >= 0 and rng.random() < preset.fragment_p:
                tail = label[p, f:] == label[p, f]
                label[p, f:][tail] = next_label
                next_label += 1
        # Identity switch: two detected people whose boxes overlap swap their labels from f on.
        for p in range(P):
            for q in range(p + 1, P):
                if label[p, f] < 0 or label[q, f] < 0:
                    continue
                if box_iou(bbox[p][row[p, f]], bbox[q][row[q, f]]) < 0.1 or rng.random() >= preset.switch_p:
                    continue
                lp, lq = label[p, f], label[q, f]
                tp, tq = label[p, f:] == lp, label[q, f:] == lq
                label[p, f:][tp], label[q, f:][tq] = lq, lp
    tracks: dict[int, list[tuple[int, int, int]]] = {}
    for p in range(P):
        for f in np.flatnonzero(label[p] >= 0):
            tracks.setdefault(int(label[p, f]), []).append((int(f), p, int(row[p, f])))
    # A label held by two people in one frame cannot happen (swaps exchange whole tails), but keep one.
    ordered = sorted(tracks.values(), key=lambda items: min(items)[0])
    out = []
    for tid, items in enumerate(ordered):
        items.sort()
        seen: set[int] = set()
        rows = [(p, r) for f, p, r in items if not (f in seen or seen.add(f))]
        out.append((tid, rows))
    return out
