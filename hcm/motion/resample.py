"""Resampling a motion to another frame rate (30 fps by default).

Rotations are interpolated by spherical linear interpolation (scipy's ``Slerp``), translation
linearly, contacts take the nearest source frame. The new frames are ``k / fps`` for every ``k``
inside the clip's duration ``(T - 1) / fps_src``, so frames that fall on a source frame (every 4th
one for 120 -> 30 fps) reproduce it exactly.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from hcm.conventions import FPS
from hcm.motion.core import Motion


#: Relative difference below which two frame rates are the same (no resampling, frames kept as they are).
SAME_RATE_TOLERANCE = 1e-6


def resample_times(n_frames: int, fps_src: float, fps: float) -> np.ndarray:
    """Times ``(T_new,)`` in seconds of the resampled frames of a clip of ``n_frames``."""
    duration = (n_frames - 1) / fps_src
    n_new = int(np.floor(duration * fps + 1e-6)) + 1
    return np.minimum(np.arange(n_new) / fps, duration)


def slerp_rotvecs(times_src: np.ndarray, rotvecs: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Slerp of axis-angle rotations ``(T, K, 3)`` given at ``times_src (T,)`` to ``times (T_new,)``."""
    T, K, _ = rotvecs.shape
    out = np.empty((len(times), K, 3))
    for k in range(K):
        out[:, k] = Slerp(times_src, Rotation.from_rotvec(rotvecs[:, k]))(times).as_rotvec()
    return out


def resample(motion: Motion, fps: float = FPS) -> Motion:
    """The motion at ``fps`` frames per second (a new :class:`Motion`; the input is not changed)."""
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be positive, got {fps!r}")
    T = motion.n_frames
    # Rates equal to 1e-6 (relative) are the same rate: file formats round the frame time (BVH files
    # written with 9 decimals read as 30.0000003 fps), and resampling would drop the last frame.
    if abs(motion.fps - fps) <= SAME_RATE_TOLERANCE * fps or T == 1:
        return Motion(id=motion.id, source=motion.source, split=motion.split, fps=fps,
                      global_orient=motion.global_orient.copy(), body_pose=motion.body_pose.copy(),
                      transl=motion.transl.copy(), contacts=motion.contacts.copy())
    t_src = np.arange(T) / motion.fps
    t_new = resample_times(T, motion.fps, fps)
    rot = np.concatenate([motion.global_orient[:, None], motion.body_pose], axis=1)
    rot_new = slerp_rotvecs(t_src, rot, t_new)
    transl = np.stack([np.interp(t_new, t_src, motion.transl[:, a]) for a in range(3)], axis=-1)
    nearest = np.clip(np.rint(t_new * motion.fps).astype(int), 0, T - 1)
    return Motion(id=motion.id, source=motion.source, split=motion.split, fps=fps,
                  global_orient=rot_new[:, 0], body_pose=rot_new[:, 1:], transl=transl,
                  contacts=motion.contacts[nearest])
