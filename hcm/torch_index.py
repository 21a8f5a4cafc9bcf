"""Gathers whose backward pass adds in a fixed order.

The backward of advanced indexing (``x[index]``) is an accumulating ``index_put_``, which on the CPU adds
the gradients of repeated indices from several threads in whatever order they run, so two runs of the same
optimisation differ in their last bits unless ``torch.use_deterministic_algorithms(True)`` is on, and that
switch makes every gather several times slower. :func:`take` gathers by ``index_select``, whose backward
(``index_add_``) walks the index in order: the same bytes from run to run at any fixed thread count,
without the global switch.
"""

from __future__ import annotations

import torch
from torch import Tensor


def take(x: Tensor, index: Tensor, dim: int = 0) -> Tensor:
    """``x`` at the integer ``index`` (any shape) along ``dim``: the same values as ``x[..., index, ...]``.

    Shapes: ``x (..., D, ...)`` with ``D`` at ``dim``, ``index (I1, ..., Ik)`` → ``(..., I1, ..., Ik, ...)``.
    """
    dim = dim % x.ndim
    picked = torch.index_select(x, dim, index.reshape(-1))
    return picked.reshape(x.shape[:dim] + index.shape + x.shape[dim + 1:])


def take_pairs(x: Tensor, first: Tensor, second: Tensor) -> Tensor:
    """``x[first, second]`` for ``x (A, B, ...)`` and integer ``first``, ``second`` of one shape ``(P, ...)``
    → ``(P, ..., ...)``, by one :func:`take` on the flattened first two axes."""
    flat = x.reshape((x.shape[0] * x.shape[1],) + x.shape[2:])
    return take(flat, first * x.shape[1] + second)
