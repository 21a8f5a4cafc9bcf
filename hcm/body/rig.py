"""A body's linear-blend-skinning rig, and the pure functions that pose it (numpy, float64).

A model whose mesh is exactly ``v = Σ_k w_vk · (P_b · B_b⁻¹) · v_rest`` over bones ``b = i_vk`` (bone
world poses ``P``, their rest (bind) poses ``B``) can hand its rig to a writer that stores a skeleton and
its animation instead of every vertex of every frame (``scene.usdc``'s UsdSkel bodies, docs/usd.md).
Anny skins exactly so; SMPL adds pose-corrective blendshapes, which no rig of this kind can hold, so
its backend has no rig (``BodyModel.rig`` returns None) and writers fall back to vertex caches.

Matrices are column-vector transforms, ``p_world = M[:3, :3] @ p + M[:3, 3]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class BodyRig:
    """The rest shape of one person and how its mesh follows its bones.

    Attributes:
        bone_names: ``J`` names, in the model's bone order.
        bone_parents: ``(J,)`` parent index of each bone, ``-1`` at the root; a parent comes before
            its children.
        bind_poses: ``(J, 4, 4)`` world pose of each bone in the rest mesh's pose.
        rest_vertices: ``(V, 3)`` the mesh in that pose.
        skin_indices: ``(V, K)`` the bones each vertex follows.
        skin_weights: ``(V, K)`` their weights (each row sums to 1).
        faces: ``(F, 3)`` triangle vertex indices.
    """

    bone_names: tuple[str, ...]
    bone_parents: np.ndarray
    bind_poses: np.ndarray
    rest_vertices: np.ndarray
    skin_indices: np.ndarray
    skin_weights: np.ndarray
    faces: np.ndarray

    def __post_init__(self) -> None:
        J, V = len(self.bone_names), len(self.rest_vertices)
        shapes = {"bone_parents": (J,), "bind_poses": (J, 4, 4), "rest_vertices": (V, 3),
                  "skin_weights": self.skin_indices.shape}
        for name, shape in shapes.items():
            if np.shape(getattr(self, name)) != shape:
                raise ValueError(f"BodyRig.{name}: expected shape {shape}, got {np.shape(getattr(self, name))}")
        parents = np.asarray(self.bone_parents)
        if J and (parents[0] != -1 or np.any(parents[1:] < 0) or np.any(parents[1:] >= np.arange(1, J))):
            raise ValueError("BodyRig.bone_parents: expected -1 at the root and each parent before its child")


def invert_poses(M: np.ndarray) -> np.ndarray:
    """Inverses ``(..., 4, 4)`` of transforms ``M (..., 4, 4)``: ``[Rᵀ, -Rᵀ t]`` where every rotation
    block is orthonormal (rigid bones, Anny's: a fifth of ``np.linalg.inv``'s time), ``np.linalg.inv``
    otherwise."""
    M = np.asarray(M, dtype=np.float64)
    R, t = M[..., :3, :3], M[..., :3, 3]
    Rt = np.swapaxes(R, -1, -2)
    rigid = np.allclose(Rt @ R, np.eye(3), atol=1e-9) and np.allclose(M[..., 3, :], [0.0, 0.0, 0.0, 1.0])
    if not rigid:
        return np.linalg.inv(M)
    out = np.zeros_like(M)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, t)
    out[..., 3, 3] = 1.0
    return out


def local_poses(world_poses: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """Each bone's pose in its parent's frame, ``(..., J, 4, 4)``, from world poses ``(..., J, 4, 4)``;
    the root's is its world pose."""
    world_poses = np.asarray(world_poses, dtype=np.float64)
    parents = np.asarray(parents)
    parent = world_poses[..., np.maximum(parents, 0), :, :]
    local = invert_poses(parent) @ world_poses
    local[..., parents < 0, :, :] = world_poses[..., parents < 0, :, :]
    return local


def skinning_transforms(rig: BodyRig, bone_poses: np.ndarray) -> np.ndarray:
    """``(..., J, 4, 4)`` transforms ``P_b · B_b⁻¹`` that take the rest mesh to bone poses ``(..., J, 4, 4)``."""
    return np.asarray(bone_poses, dtype=np.float64) @ invert_poses(rig.bind_poses)


def skin_vertices(rig: BodyRig, bone_poses: np.ndarray) -> np.ndarray:
    """Vertices ``(..., V, 3)`` of the rig posed by bone world poses ``(..., J, 4, 4)`` (linear blend
    skinning; one influence at a time, so memory grows as ``(..., V, 3, 3)``)."""
    A = skinning_transforms(rig, bone_poses)
    out = 0.0
    for k in range(rig.skin_indices.shape[1]):
        Ak = A[..., rig.skin_indices[:, k], :, :]  # (..., V, 4, 4)
        moved = np.einsum("...vij,vj->...vi", Ak[..., :3, :3], rig.rest_vertices) + Ak[..., :3, 3]
        out = out + rig.skin_weights[:, k, None] * moved
    return out


__all__ = ["BodyRig", "invert_poses", "local_poses", "skin_vertices", "skinning_transforms"]
