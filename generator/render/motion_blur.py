"""Motion blur in ``final`` (an option, off by default): what Cycles needs to see the motion *between*
frames, in plain numpy.

Cycles blurs by evaluating the scene at sub-frame times across the shutter (centred on the frame, so the
frame's ground truth is the middle of its exposure). Two things move in a sequence:

- the camera, keyframed per frame: its curves must interpolate linearly (they are constant otherwise,
  so that nothing drifts), with Euler angles unwrapped so that a yaw crossing ±180° between two frames
  turns the short way (:func:`unwrap_angle`; an angle that needs no turn keeps its bits, so the camera
  at the frame itself is the one rendered without blur);
- the bodies, whose vertices the renderer sets frame by frame: Cycles cannot see where they were at a
  sub-frame, so with motion blur each animated mesh reads its vertices from a point cache (PC2, the
  format of Blender's Mesh Cache modifier, :func:`write_pc2`), which the modifier interpolates linearly
  between frames. At whole frames the modifier gives the stored vertices exactly, so the id pass (masks,
  depth, unoccluded counts), rendered by Workbench at the frame itself, is the same as without blur.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

#: The shutter may stay open for up to one frame interval.
MAX_SHUTTER = 1.0
_PC2_MAGIC = b"POINTCACHE2\0"


def write_pc2(path: str | Path, vertices: np.ndarray, *, start_frame: float = 0.0) -> None:
    """Write ``vertices (T, V, 3)`` as a PC2 point cache: a 32-byte header (magic, version 1, point count,
    start frame, sample rate 1, sample count) and the samples as little-endian float32."""
    v = np.asarray(vertices)
    if v.ndim != 3 or v.shape[2] != 3:
        raise ValueError(f"vertices: expected (T, V, 3), got {v.shape}")
    header = (_PC2_MAGIC + np.array([1, v.shape[1]], "<i4").tobytes() + np.array([start_frame, 1.0], "<f4").tobytes()
              + np.array([v.shape[0]], "<i4").tobytes())
    with open(path, "wb") as f:
        f.write(header)
        f.write(np.ascontiguousarray(v, dtype="<f4").tobytes())


def unwrap_angle(angle: float, previous: float) -> float:
    """``angle`` (radians) plus the multiple of 2π that brings it within π of ``previous``; ``angle``
    itself, bit for bit, when it already is."""
    turns = round((previous - angle) / (2 * math.pi))
    return angle + turns * 2 * math.pi if turns else angle


__all__ = ["MAX_SHUTTER", "unwrap_angle", "write_pc2"]
