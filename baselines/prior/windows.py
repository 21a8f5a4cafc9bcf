"""Cut tracks of any length into the prior's overlapping windows and stitch them back (tensors, batched).

PACE (docs/pace.md) decodes every person's motion as 128-frame windows with 16 frames of overlap, all
windows of all tracks of a sequence in one batch. A track covers the *span* of frames from its first to
its last observation; frames inside the span where the person was not observed (occluded, missed) are
gaps: they are cut and stitched like any other frame, and the optimiser leaves them out of its data terms.

Windows start every ``window - overlap`` frames (112), so consecutive windows always share exactly
``overlap`` frames; the last window runs past the span's end and its frames there are *padding* (the
edge frame repeated by :func:`cut`, dropped by :func:`stitch`). A span shorter than one window is one
padded window. Stitching cross-fades the overlaps with weights ``(j + 0.5) / overlap`` and their
complements, which sum to one, so ``stitch(cut(x)) == x`` exactly for any ``x``.

All of a sequence's tracks are handled at once through a :class:`WindowLayout`: their spans laid end to
end on one flat frame axis (``offsets``), and for every window frame its flat index, its weight and
whether it is padding.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch
from torch import Tensor

from baselines.prior.data import WINDOW
from hcm.torch_index import take

#: Frames shared by consecutive windows (PACE §3.3: 16).
OVERLAP: int = 16


def window_starts(span: int, *, window: int = WINDOW, overlap: int = OVERLAP) -> list[int]:
    """Start frames (within the span) of the windows covering ``span`` frames."""
    if span < 1:
        raise ValueError(f"span: expected at least one frame, got {span}")
    if not 0 <= overlap < window:
        raise ValueError(f"overlap: expected 0 <= overlap < window ({window}), got {overlap}")
    stride = window - overlap
    n = 1 if span <= window else 1 + -(-(span - window) // stride)
    return [i * stride for i in range(n)]


def _weights(n_windows: int, window: int, overlap: int, dtype: torch.dtype) -> Tensor:
    """``(n_windows, window)`` cross-fade weights: ramps over the shared frames, 1 elsewhere."""
    w = torch.ones(n_windows, window, dtype=dtype)
    if overlap and n_windows > 1:
        ramp = (torch.arange(overlap, dtype=dtype) + 0.5) / overlap
        w[1:, :overlap] = ramp
        w[:-1, window - overlap:] = 1.0 - ramp
    return w


@dataclass(frozen=True)
class WindowLayout:
    """The windows of several tracks, laid out on one flat frame axis (all spans end to end).

    Attributes:
        spans: ``(K,)`` frames in each track's span.
        offsets: ``(K,)`` where each span starts on the flat axis (``sum(spans)`` frames in all).
        track: ``(N,)`` the track of each window.
        start: ``(N,)`` each window's first frame within its track's span.
        index: ``(N, W)`` flat frame of each window frame (padding clamped to the span's last frame).
        weight: ``(N, W)`` cross-fade weight of each window frame (0 on padding).
        valid: ``(N, W)`` bool, False on padding.
    """

    spans: Tensor
    offsets: Tensor
    track: Tensor
    start: Tensor
    index: Tensor
    weight: Tensor
    valid: Tensor
    window: int
    overlap: int

    @property
    def n_windows(self) -> int:
        return int(self.track.shape[0])

    @property
    def n_frames(self) -> int:
        """Frames on the flat axis (all spans)."""
        return int(self.spans.sum())

    def flat_track(self) -> Tensor:
        """``(n_frames,)`` the track of each flat frame."""
        return torch.repeat_interleave(torch.arange(len(self.spans)), self.spans)

    def to(self, device: str | torch.device, dtype: torch.dtype | None = None) -> WindowLayout:
        """The same layout with its tensors on ``device`` (weights in ``dtype`` when given)."""
        weight = self.weight.to(device=device, dtype=dtype or self.weight.dtype)
        return WindowLayout(self.spans.to(device), self.offsets.to(device), self.track.to(device),
                            self.start.to(device), self.index.to(device), weight, self.valid.to(device),
                            self.window, self.overlap)


def layout(spans: Sequence[int], *, window: int = WINDOW, overlap: int = OVERLAP,
           dtype: torch.dtype = torch.float64) -> WindowLayout:
    """The windows of tracks whose spans have ``spans`` frames."""
    spans_t = torch.as_tensor([int(s) for s in spans], dtype=torch.long)
    if spans_t.ndim != 1 or len(spans_t) == 0 or bool((spans_t < 1).any()):
        raise ValueError(f"spans: expected one positive frame count per track, got {list(spans)}")
    offsets = torch.cumsum(spans_t, 0) - spans_t
    tracks, starts, index, weight, valid = [], [], [], [], []
    j = torch.arange(window)
    for k, span in enumerate(spans_t.tolist()):
        st = window_starts(span, window=window, overlap=overlap)
        frame = torch.as_tensor(st)[:, None] + j[None]                     # (n, W) within the span
        ok = frame < span
        # Shared frames always lie inside the span (a next window exists only where the span runs
        # past this one's end), so the ramps meet and the weights of every real frame sum to one.
        w = _weights(len(st), window, overlap, dtype) * ok
        tracks += [k] * len(st)
        starts += st
        index.append(offsets[k] + frame.clamp(max=span - 1))
        weight.append(w)
        valid.append(ok)
    return WindowLayout(spans_t, offsets, torch.as_tensor(tracks), torch.as_tensor(starts),
                        torch.cat(index), torch.cat(weight), torch.cat(valid), window, overlap)


def cut(x: Tensor, lay: WindowLayout) -> Tensor:
    """Flat per-frame values ``x (n_frames, ...)`` → windows ``(N, W, ...)`` (padding repeats the span's
    last frame)."""
    if x.shape[0] != lay.n_frames:
        raise ValueError(f"cut: expected {lay.n_frames} frames on axis 0, got {tuple(x.shape)}")
    return take(x, lay.index.to(x.device))


def stitch(xw: Tensor, lay: WindowLayout) -> Tensor:
    """Windows ``xw (N, W, ...)`` → flat per-frame values ``(n_frames, ...)``: overlaps cross-faded,
    padding dropped. Differentiable; ``stitch(cut(x)) == x``."""
    if tuple(xw.shape[:2]) != tuple(lay.index.shape):
        raise ValueError(f"stitch: expected windows of shape {tuple(lay.index.shape)} + (...), got {tuple(xw.shape)}")
    w = lay.weight.to(device=xw.device, dtype=xw.dtype)
    w = w.reshape(w.shape + (1,) * (xw.ndim - 2))
    out = xw.new_zeros((lay.n_frames,) + tuple(xw.shape[2:]))
    return out.index_add(0, lay.index.reshape(-1).to(xw.device), (w * xw).reshape((-1,) + tuple(xw.shape[2:])))


def overlap_pairs(lay: WindowLayout) -> tuple[Tensor, Tensor, Tensor, Tensor]:
    """The frames two consecutive windows of a track share: ``(win_a, frame_a, win_b, frame_b)``, each
    ``(P,)``, with window a's frame ``frame_a`` the same video frame as window b's ``frame_b`` (only
    frames inside the span). PACE's E_consist compares the two windows' joints there."""
    wa, fa, wb, fb = [], [], [], []
    ov = lay.overlap
    stride = lay.window - ov
    for n in range(lay.n_windows - 1):
        if int(lay.track[n]) != int(lay.track[n + 1]):
            continue
        for j in range(ov):
            if bool(lay.valid[n + 1, j]):
                wa.append(n)
                fa.append(stride + j)
                wb.append(n + 1)
                fb.append(j)
    t = lambda v: torch.as_tensor(v, dtype=torch.long)  # noqa: E731
    return t(wa), t(fa), t(wb), t(fb)
