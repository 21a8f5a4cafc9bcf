"""Forward kinematics on the HCM-24 (SMPL-24) tree, numpy.

Semantics are SMPL's (docs/conventions.md): local rotations are expressed in world-aligned rest frames,
the root rotation turns the body about the rest pelvis, and ``transl`` is added to every joint,
so the pelvis lands at ``rest_joints[0] + transl``.
"""

from __future__ import annotations

import numpy as np

from hcm.conventions import HCM24_PARENTS


def forward_kinematics(
    rest_joints: np.ndarray,
    global_orient: np.ndarray,
    local_rotations: np.ndarray,
    transl: np.ndarray,
    parents: tuple[int, ...] = HCM24_PARENTS,
) -> tuple[np.ndarray, np.ndarray]:
    """World joint positions and orientations.

    Args:
        rest_joints: ``(..., J, 3)`` rest-pose joint positions (J = 24 for HCM-24); broadcast
            against the batch of poses.
        global_orient: ``(..., 3, 3)`` root rotation matrices.
        local_rotations: ``(..., J-1, 3, 3)`` rotations of joints 1..J-1 relative to their parents.
        transl: ``(..., 3)`` root translation.

    Returns:
        ``joints (..., J, 3)`` world positions and ``R_world (..., J, 3, 3)`` world orientations.
    """
    rest_joints = np.asarray(rest_joints, dtype=np.float64)
    n = len(parents)
    if rest_joints.shape[-2:] != (n, 3):
        raise ValueError(f"Invalid rest_joints shape {rest_joints.shape}: expected (..., {n}, 3).")
    local_rotations = np.asarray(local_rotations, dtype=np.float64)
    if local_rotations.shape[-3:] != (n - 1, 3, 3):
        raise ValueError(f"Invalid local_rotations shape {local_rotations.shape}: expected (..., {n - 1}, 3, 3).")
    global_orient = np.asarray(global_orient, dtype=np.float64)
    transl = np.asarray(transl, dtype=np.float64)
    batch = np.broadcast_shapes(rest_joints.shape[:-2], global_orient.shape[:-2],
                                local_rotations.shape[:-3], transl.shape[:-1])
    R_world = np.empty(batch + (n, 3, 3))
    joints = np.empty(batch + (n, 3))
    R_world[..., 0, :, :] = global_orient
    joints[..., 0, :] = rest_joints[..., 0, :] + transl
    for j in range(1, n):
        p = parents[j]
        R_world[..., j, :, :] = R_world[..., p, :, :] @ local_rotations[..., j - 1, :, :]
        bone = rest_joints[..., j, :] - rest_joints[..., p, :]
        joints[..., j, :] = joints[..., p, :] + np.einsum("...ij,...j->...i", R_world[..., p, :, :], bone)
    return joints, R_world


