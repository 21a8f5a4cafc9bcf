"""One camera trajectory type: :class:`CameraTrajectory` (numpy) and its torch twin :class:`CameraTrajectoryTorch`.

The project convention (docs/conventions.md): OpenCV cameras, world-to-camera extrinsics per frame,
``X_cam = R_cw @ X_world + t_cw``; the camera centre is ``C = -R_cwᵀ t_cw``, and the camera-to-world
pose is ``R_wc = R_cwᵀ``, ``t_wc = C``. Intrinsics ``K (T, 3, 3)`` are per frame where known.

A trajectory holds ``R_cw (T, 3, 3)``, ``t_cw (T, 3)`` and ``K (T, 3, 3) | None`` as float64 arrays,
checked once when it is made (shapes, finite values, rotations orthonormal with det +1 to
:data:`ROTATION_TOL`); bad input raises :class:`hcm.errors.HCMInputError` with one line. Arrays are
not copied when they are already float64: treat them as read-only once they are in a trajectory.
One made from a camera-to-world pose (:meth:`CameraTrajectory.from_camera_to_world`) also keeps that
pose, so ``R_wc`` and ``t_wc`` give back exactly the arrays it was made from.

The files keep their own keys (``camera.npz`` and predictions store ``R_cw``, ``t_cw``; ``slam.npz``
stores ``R_wc``, ``t_wc``); ``hcm.io`` turns them into trajectories: ``SequenceGT.camera``,
``Slam.trajectory``, ``SequencePrediction.camera``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from hcm.errors import HCMInputError
from hcm.geometry import camera_centers, det3, project_points

if TYPE_CHECKING:  # torch is imported only by the torch twin's methods: numpy users never load it
    import torch

#: Largest ``max |RᵀR - I|`` and ``|det R - 1|`` accepted in a trajectory's rotations (the readers of
#: slam.npz and of predictions accept the same; camera.npz is read at 1e-5).
ROTATION_TOL = 1e-4


def _rotation_error(R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per matrix ``(...)``: ``max |RᵀR - I|`` and ``|det R - 1|``."""
    ortho = np.abs(np.swapaxes(R, -1, -2) @ R - np.eye(3)).max(axis=(-2, -1))
    return ortho, np.abs(det3(R) - 1.0)


def _check_rotations(where: str, name: str, R: np.ndarray, tol: float = ROTATION_TOL) -> None:
    if R.size == 0:
        return
    ortho, det = _rotation_error(R)
    bad = np.flatnonzero((ortho > tol) | (det > tol))
    if len(bad):
        k = int(bad[0])
        frame = f" frame {k}" if R.ndim == 3 else ""
        raise HCMInputError(f"{where}: {name}{frame} is not a rotation (max |RᵀR - I| = {ortho.flat[k]:.3g}, "
                            f"|det - 1| = {det.flat[k]:.3g}; tolerance {tol:g}); {len(bad)} such matrices")


def _as_array(where: str, name: str, value: Any, shape: tuple[int | None, ...]) -> np.ndarray:
    """``value`` as float64 with ``shape`` (``None``: any length), finite; else one clear line."""
    try:
        x = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise HCMInputError(f"{where}: {name} must be an array of numbers ({e})") from None
    if x.ndim != len(shape) or any(s is not None and n != s for n, s in zip(x.shape, shape)):
        want = "(" + ", ".join("T" if s is None else str(s) for s in shape) + ")"
        raise HCMInputError(f"{where}: {name} must have shape {want}, got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise HCMInputError(f"{where}: {name} has {int(np.sum(~np.isfinite(x)))} NaN/inf entries")
    return x


def _similarity(s: Any, R: Any, t: Any, where: str) -> tuple[float, np.ndarray, np.ndarray]:
    s = float(s)
    if not np.isfinite(s) or s <= 0:
        raise HCMInputError(f"{where}: the scale s must be a positive number, got {s}")
    R = _as_array(where, "R", R, (3, 3))
    _check_rotations(where, "R", R)
    return s, R, _as_array(where, "t", t, (3,))


@dataclass(frozen=True, eq=False)
class CameraTrajectory:
    """Per-frame cameras: world-to-camera ``R_cw (T, 3, 3)``, ``t_cw (T, 3)``, intrinsics ``K (T, 3, 3)`` or ``None``.

    ``CameraTrajectory(R_cw=..., t_cw=..., K=...)`` is :meth:`from_world_to_camera`. The dataset's
    camera (``hcm.io.dataset.CameraTrack``, an alias) always has ``K``; a SLAM or a prediction has none.
    """

    R_cw: np.ndarray
    t_cw: np.ndarray
    K: np.ndarray | None = None
    #: the camera-to-world pose it was made from (``from_camera_to_world``), given back as it was
    _wc: tuple[np.ndarray, np.ndarray] | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        where = type(self).__name__
        R = _as_array(where, "R_cw", self.R_cw, (None, 3, 3))
        T = len(R)
        t = _as_array(where, "t_cw", self.t_cw, (T, 3))
        _check_rotations(where, "R_cw", R)
        object.__setattr__(self, "R_cw", R)
        object.__setattr__(self, "t_cw", t)
        if self.K is not None:
            object.__setattr__(self, "K", _as_array(where, "K", self.K, (T, 3, 3)))

    # -- constructors --------------------------------------------------------------------------

    @classmethod
    def from_world_to_camera(cls, R_cw: np.ndarray, t_cw: np.ndarray, K: np.ndarray | None = None) -> CameraTrajectory:
        """Cameras ``X_cam = R_cw X_world + t_cw``: ``R_cw (T, 3, 3)``, ``t_cw (T, 3)``, ``K (T, 3, 3)`` or ``None``."""
        return cls(R_cw=R_cw, t_cw=t_cw, K=K)

    @classmethod
    def from_camera_to_world(cls, R_wc: np.ndarray, t_wc: np.ndarray, K: np.ndarray | None = None) -> CameraTrajectory:
        """Cameras given as camera-to-world poses ``X_world = R_wc X_cam + t_wc`` (``t_wc`` is the centre),
        as ``slam.npz`` stores them. ``R_wc`` and ``t_wc`` of the result are these very arrays."""
        where = cls.__name__
        R_wc = _as_array(where, "R_wc", R_wc, (None, 3, 3))
        t_wc = _as_array(where, "t_wc", t_wc, (len(R_wc), 3))
        _check_rotations(where, "R_wc", R_wc)
        # The inverse pose has the centre's formula: t_cw = -R_wcᵀ t_wc.
        traj = cls(R_cw=np.swapaxes(R_wc, -1, -2), t_cw=camera_centers(R_wc, t_wc), K=K)
        object.__setattr__(traj, "_wc", (R_wc, t_wc))
        return traj

    @classmethod
    def from_centers(cls, R_cw: np.ndarray, centers: np.ndarray, K: np.ndarray | None = None) -> CameraTrajectory:
        """Cameras with world-to-camera rotations ``R_cw (T, 3, 3)`` at centres ``(T, 3)``: ``t_cw = -R_cw C``."""
        where = cls.__name__
        R_cw = _as_array(where, "R_cw", R_cw, (None, 3, 3))
        C = _as_array(where, "centers", centers, (len(R_cw), 3))
        return cls(R_cw=R_cw, t_cw=-np.einsum("tij,tj->ti", R_cw, C), K=K)

    # -- views -----------------------------------------------------------------------------------

    @property
    def n_frames(self) -> int:
        return int(self.R_cw.shape[0])

    @property
    def has_intrinsics(self) -> bool:
        return self.K is not None

    @property
    def R_wc(self) -> np.ndarray:
        """Camera-to-world rotations ``(T, 3, 3)``: ``R_cwᵀ``."""
        return self._wc[0] if self._wc is not None else np.swapaxes(self.R_cw, -1, -2)

    @property
    def t_wc(self) -> np.ndarray:
        """Camera-to-world translations ``(T, 3)``: the camera centres."""
        return self._wc[1] if self._wc is not None else camera_centers(self.R_cw, self.t_cw)

    @property
    def centers(self) -> np.ndarray:
        """Camera centres in the world ``(T, 3)``: ``C = -R_cwᵀ t_cw`` (a property, as ``CameraTrack.centers`` was)."""
        return self.t_wc

    def inverse(self) -> tuple[np.ndarray, np.ndarray]:
        """The camera-to-world poses ``(R_wc (T, 3, 3), t_wc (T, 3))``, the inverse of ``(R_cw, t_cw)``."""
        return self.R_wc, self.t_wc

    def __getitem__(self, frames: Any) -> CameraTrajectory:
        """The trajectory of some frames: a slice, an index array or a boolean mask (an ``int`` gives one frame)."""
        if isinstance(frames, (int, np.integer)):
            frames = [int(frames)]
        if isinstance(frames, tuple):
            raise HCMInputError(f"{type(self).__name__}[...]: index frames with one slice, array or mask, got a tuple")
        out = type(self)(R_cw=self.R_cw[frames], t_cw=self.t_cw[frames],
                         K=None if self.K is None else self.K[frames])
        if self._wc is not None:
            object.__setattr__(out, "_wc", (self._wc[0][frames], self._wc[1][frames]))
        return out

    def with_intrinsics(self, K: np.ndarray | None) -> CameraTrajectory:
        """The same poses with other intrinsics ``K (T, 3, 3)`` (or none)."""
        out = type(self)(R_cw=self.R_cw, t_cw=self.t_cw, K=K)
        object.__setattr__(out, "_wc", self._wc)
        return out

    # -- geometry ------------------------------------------------------------------------------

    def world_to_camera(self, points_world: np.ndarray) -> np.ndarray:
        """Points ``(T, N, 3)`` (or ``(N, 3)``, the same in every frame) in each frame's camera coordinates."""
        return np.einsum("...ij,...nj->...ni", self.R_cw, np.asarray(points_world, dtype=np.float64)) \
            + self.t_cw[..., None, :]

    def project(self, points_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixels and depths of world points ``(T, N, 3)`` (or ``(N, 3)`` seen by every frame):
        ``uv (T, N, 2)`` (pixel (0, 0) the centre of the top-left pixel, NaN behind the camera) and the
        planar depth ``z (T, N)``, as :func:`hcm.geometry.project_points`. Needs ``K``."""
        if self.K is None:
            raise HCMInputError(f"{type(self).__name__}.project: this trajectory has no intrinsics K")
        return project_points(points_world, self.K, self.R_cw, self.t_cw)

    def rays(self, frame: int, uv: np.ndarray) -> np.ndarray:
        """World directions ``(N, 3)`` of the rays from frame ``frame``'s centre through pixels ``uv (N, 2)``,
        scaled so that their camera-frame z is 1 (not unit length). Needs ``K``."""
        if self.K is None:
            raise HCMInputError(f"{type(self).__name__}.rays: this trajectory has no intrinsics K")
        uv = np.asarray(uv, dtype=np.float64)
        uv1 = np.concatenate([uv, np.ones(uv.shape[:-1] + (1,))], axis=-1)
        return (uv1 @ np.linalg.inv(self.K[frame]).T) @ self.R_cw[frame]  # R_wc @ ray, row-wise

    def apply_similarity(self, s: float, R: np.ndarray, t: np.ndarray) -> CameraTrajectory:
        """The same cameras after the world is mapped by ``x ↦ s R x + t`` (``s > 0``, ``R (3, 3)``, ``t (3,)``):
        centres ``s R C + t`` (``centers`` gives them as computed), rotations ``R_cw Rᵀ``, ``K`` kept, so every world point mapped with the
        world projects to the pixel it did (its depth is ``s`` times as large)."""
        s, R, t = _similarity(s, R, t, f"{type(self).__name__}.apply_similarity")
        C2 = s * self.centers @ R.T + t
        R2 = self.R_cw @ R.T
        out = type(self)(R_cw=R2, t_cw=-np.einsum("tij,tj->ti", R2, C2), K=self.K)
        object.__setattr__(out, "_wc", (np.swapaxes(R2, -1, -2), C2))  # the centres exactly as mapped
        return out

    def apply_se3(self, R: np.ndarray, t: np.ndarray) -> CameraTrajectory:
        """The same cameras after the world is moved rigidly by ``x ↦ R x + t``."""
        return self.apply_similarity(1.0, R, t)

    def relative(self, i: Any, j: Any) -> tuple[np.ndarray, np.ndarray]:
        """Pose of frame ``j`` relative to frame ``i``: ``(R, t)`` with ``X_cam_i = R X_cam_j + t``, i.e.
        ``R = R_cw[i] R_cw[j]ᵀ``, ``t = t_cw[i] - R t_cw[j]``. ``i`` and ``j`` are frame indices or equal-length
        index arrays (``relative(np.arange(T - 1), np.arange(1, T))``: each frame relative to the one before)."""
        Ri, ti, Rj, tj = self.R_cw[i], self.t_cw[i], self.R_cw[j], self.t_cw[j]
        R = Ri @ np.swapaxes(Rj, -1, -2)
        return R, ti - np.einsum("...ij,...j->...i", R, tj)

    def relative_to(self, frame: int = 0) -> CameraTrajectory:
        """The trajectory in the coordinates of camera ``frame`` (that camera at the origin, looking down +z):
        the world mapped by ``x ↦ R_cw[frame] x + t_cw[frame]``, as a SLAM's first camera sets its frame."""
        return self.apply_se3(self.R_cw[frame], self.t_cw[frame])

    def to_torch(self, *, dtype: Any = None, device: Any = None) -> CameraTrajectoryTorch:
        """The torch twin of this trajectory (float64 unless ``dtype``)."""
        import torch

        kw = {"dtype": dtype or torch.float64, "device": device}
        return CameraTrajectoryTorch(R_cw=torch.as_tensor(self.R_cw, **kw), t_cw=torch.as_tensor(self.t_cw, **kw),
                                     K=None if self.K is None else torch.as_tensor(self.K, **kw))


@dataclass(frozen=True, eq=False)
class CameraTrajectoryTorch:
    """The differentiable torch twin of :class:`CameraTrajectory`: ``R_cw (T, 3, 3)``, ``t_cw (T, 3)``,
    ``K (T, 3, 3) | None`` tensors, with the same names (``centers``, ``R_wc``, ``t_wc``, ``project``,
    ``apply_similarity``, ``apply_se3``, ``from_camera_to_world``). Only shapes are checked (values may
    carry gradients; a rotation mid-optimisation need not be exact); dtype and device are the inputs'.
    """

    R_cw: torch.Tensor
    t_cw: torch.Tensor
    K: torch.Tensor | None = None

    def __post_init__(self) -> None:
        import torch

        where = type(self).__name__
        for name, shape in (("R_cw", (3, 3)), ("t_cw", (3,)), ("K", (3, 3))):
            x = getattr(self, name)
            if x is None and name == "K":
                continue
            if not isinstance(x, torch.Tensor):
                x = torch.as_tensor(x, dtype=torch.float64)
                object.__setattr__(self, name, x)
            if x.ndim != 1 + len(shape) or tuple(x.shape[1:]) != shape or x.shape[0] != self.R_cw.shape[0]:
                want = "(T, " + ", ".join(map(str, shape)) + ")"
                raise HCMInputError(f"{where}: {name} must have shape {want} with T = len(R_cw), got {tuple(x.shape)}")

    @classmethod
    def from_world_to_camera(cls, R_cw: torch.Tensor, t_cw: torch.Tensor, K: torch.Tensor | None = None) -> CameraTrajectoryTorch:
        return cls(R_cw=R_cw, t_cw=t_cw, K=K)

    @classmethod
    def from_camera_to_world(cls, R_wc: torch.Tensor, t_wc: torch.Tensor, K: torch.Tensor | None = None) -> CameraTrajectoryTorch:
        """From camera-to-world poses: ``R_cw = R_wcᵀ``, ``t_cw = -R_wcᵀ t_wc`` (differentiable)."""
        import torch

        return cls(R_cw=R_wc.transpose(-1, -2), t_cw=-torch.einsum("...ji,...j->...i", R_wc, t_wc), K=K)

    @property
    def n_frames(self) -> int:
        return int(self.R_cw.shape[0])

    @property
    def R_wc(self) -> torch.Tensor:
        return self.R_cw.transpose(-1, -2)

    @property
    def t_wc(self) -> torch.Tensor:
        return self.centers

    @property
    def centers(self) -> torch.Tensor:
        """Camera centres ``(T, 3)``: ``-R_cwᵀ t_cw``."""
        import torch

        return -torch.einsum("...ji,...j->...i", self.R_cw, self.t_cw)

    def world_to_camera(self, points_world: torch.Tensor) -> torch.Tensor:
        import torch

        return torch.einsum("...ij,...nj->...ni", self.R_cw, points_world) + self.t_cw[..., None, :]

    def project(self, points_world: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``uv (T, N, 2)`` and ``z (T, N)`` of points ``(T, N, 3)`` or ``(N, 3)``, as the numpy version:
        NaN pixels where ``z <= 0``, with gradients that stay finite at the other points."""
        import torch

        if self.K is None:
            raise HCMInputError(f"{type(self).__name__}.project: this trajectory has no intrinsics K")
        X = self.world_to_camera(points_world)
        z = X[..., 2]
        front = z > 0
        xy = X[..., :2] / torch.where(front, z, torch.ones_like(z))[..., None]
        K = self.K
        u = K[..., None, 0, 0] * xy[..., 0] + K[..., None, 0, 1] * xy[..., 1] + K[..., None, 0, 2]
        v = K[..., None, 1, 1] * xy[..., 1] + K[..., None, 1, 2]
        uv = torch.stack([u, v], dim=-1)
        return torch.where(front[..., None], uv, torch.full_like(uv, float("nan"))), z

    def apply_similarity(self, s: Any, R: torch.Tensor, t: torch.Tensor) -> CameraTrajectoryTorch:
        """The same cameras after the world is mapped by ``x ↦ s R x + t`` (``s`` a number or a 0-d tensor)."""
        import torch

        C2 = s * self.centers @ R.transpose(-1, -2) + t
        R2 = self.R_cw @ R.transpose(-1, -2)
        return type(self)(R_cw=R2, t_cw=-torch.einsum("tij,tj->ti", R2, C2), K=self.K)

    def apply_se3(self, R: torch.Tensor, t: torch.Tensor) -> CameraTrajectoryTorch:
        return self.apply_similarity(1.0, R, t)

    def to_numpy(self) -> CameraTrajectory:
        """A checked numpy :class:`CameraTrajectory` of the (detached) values."""
        def np_(x):
            return None if x is None else x.detach().cpu().double().numpy()

        return CameraTrajectory(R_cw=np_(self.R_cw), t_cw=np_(self.t_cw), K=np_(self.K))


__all__ = ["ROTATION_TOL", "CameraTrajectory", "CameraTrajectoryTorch"]
