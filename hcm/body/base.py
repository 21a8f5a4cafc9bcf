"""The one body-model interface (docs/body.md), shared by the generator, the evaluator and the optimiser.

A body model maps a *shape* vector and an SMPL-24 pose to HCM-24 joints, COCO-17 keypoints and mesh
vertices. Poses follow the motion interchange (SMPL semantics, docs/conventions.md): ``global_orient (T, 3)``
root rotation, ``body_pose (T, 23, 3)`` local rotations of joints 1..23 in world-aligned rest frames,
axis-angle, and ``transl (T, 3)``, with the pelvis landing at ``rest_joints[0] + transl``. The zero
pose is a T-pose standing upright (+Z up), facing -Y, its left side towards +X.

Two entry points per quantity: numpy (``joints``, ``forward``) for the generator and the evaluator,
and torch (``rest_joints_torch``, ``joints_torch``, ``forward_torch``), differentiable and batched,
for the optimiser. ``joints``/``joints_torch`` are the fast path: a 24-joint forward kinematics of
the rest skeleton, which equals the joints of the full mesh forward pass.

A body model is a ``torch.nn.Module``: its constants are buffers, so ``to_copy(device, dtype)`` (or
``get_body_model(name, device=..., dtype=...)``) gives a model that computes on that device in that
dtype (float64 on the CPU by default). The numpy API validates its input; the torch API validates
too unless called with ``validate=False`` (an optimiser's inner loop: no numpy round trip, no host
synchronisation).

Batching: the shape ``(..., S)`` broadcasts against the pose batch after a frame axis is added, so
``(S,)`` with poses ``(T, ...)`` is one person over T frames, and ``(P, S)`` with poses ``(P, T, ...)``
is P people.
"""

from __future__ import annotations

import copy
from abc import ABCMeta, abstractmethod
from dataclasses import dataclass

import numpy as np
import torch

from hcm import torch_geometry as tg
from hcm.conventions import NUM_BODY_JOINTS
from hcm.body.rig import BodyRig
from hcm.errors import HCMInputError

#: Body-part labels of mesh vertices (for clothing materials), indexed by ``vertex_labels``.
PART_NAMES: tuple[str, ...] = (
    "head",        # skin (face, scalp)
    "eyes",
    "neck",        # skin
    "upper_torso",  # shirt
    "hips",        # trousers (pelvis, buttocks, lower belly)
    "upper_arm",   # sleeve or skin
    "forearm",     # long sleeve or skin
    "hand",        # skin
    "thigh",       # trousers
    "shin",        # trousers or skin
    "foot",        # shoes
)

#: Unit vectors of the body's zero pose in the world frame.
BODY_FORWARD = np.array([0.0, -1.0, 0.0])
BODY_LEFT = np.array([1.0, 0.0, 0.0])


@dataclass
class BodyOutput:
    """Numpy output of :meth:`BodyModel.forward`.

    Attributes:
        joints: ``(..., T, 24, 3)`` HCM-24 world joints.
        coco17: ``(..., T, 17, 3)`` COCO-17 keypoints (3D, world).
        vertices: ``(..., T, V, 3)`` mesh vertices, or None when not asked for.
        bone_poses: ``(..., T, J, 4, 4)`` world pose of each bone of the model's rig (what
            :meth:`BodyModel.rig` skins), or None for a model without one.
    """

    joints: np.ndarray
    coco17: np.ndarray
    vertices: np.ndarray | None
    bone_poses: np.ndarray | None = None


def _as_array(x, name: str) -> np.ndarray:
    if isinstance(x, torch.Tensor):
        x = x.detach().cpu().numpy()
    try:
        return np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise HCMInputError(f"{name}: expected a numeric array, got {type(x).__name__}") from e


def check_pose(
    global_orient, body_pose, transl, *, rotation: str = "axis_angle", lib: str = "numpy"
) -> tuple:
    """Validate the pose arrays (numpy or torch) and return them, numpy as float64.

    Shapes: ``global_orient (..., T, 3)``, ``body_pose (..., T, 23, 3)``, ``transl (..., T, 3)``
    for axis-angle; ``(..., T, 3, 3)`` and ``(..., T, 23, 3, 3)`` for ``rotation="matrix"``.
    """
    if rotation not in ("axis_angle", "matrix"):
        raise HCMInputError(f"rotation: expected 'axis_angle' or 'matrix', got {rotation!r}")
    rot = (3,) if rotation == "axis_angle" else (3, 3)
    specs = (("global_orient", global_orient, rot), ("body_pose", body_pose, (NUM_BODY_JOINTS,) + rot),
             ("transl", transl, (3,)))
    out = []
    batches = []
    for name, x, tail in specs:
        if lib == "numpy":
            x = _as_array(x, name)
        elif not isinstance(x, torch.Tensor):
            x = torch.tensor(np.asarray(x, dtype=np.float64))
        shape = tuple(x.shape)
        if len(shape) < len(tail) + 1 or shape[len(shape) - len(tail):] != tail:
            want = "(..., T, " + ", ".join(map(str, tail)) + ")"
            raise HCMInputError(f"{name}: expected shape {want}, got shape {shape}")
        finite = bool(torch.isfinite(x).all()) if isinstance(x, torch.Tensor) else bool(np.isfinite(x).all())
        if not finite:
            raise HCMInputError(f"{name}: expected finite values, got NaN or inf in an array of shape {shape}")
        batches.append(shape[: len(shape) - len(tail)])
        out.append(x)
    try:
        np.broadcast_shapes(*batches)
    except ValueError:
        raise HCMInputError(
            f"pose: the frame batches of global_orient {batches[0]}, body_pose {batches[1]} and "
            f"transl {batches[2]} do not broadcast"
        ) from None
    return tuple(out)


#: The floating dtypes a body model computes in.
DTYPES: tuple[torch.dtype, ...] = (torch.float64, torch.float32)


def as_dtype(dtype) -> torch.dtype:
    """``torch.float64``/``torch.float32`` (or their names ``"float64"``, ``"float32"``) as a torch dtype."""
    if isinstance(dtype, str):
        dtype = {"float64": torch.float64, "float32": torch.float32}.get(dtype.removeprefix("torch."), dtype)
    if dtype not in DTYPES:
        raise HCMInputError(f"dtype: expected torch.float64 or torch.float32, got {dtype!r}")
    return dtype


class BodyModel(torch.nn.Module, metaclass=ABCMeta):
    """A body model: shape ``(..., S)`` + SMPL-24 pose → HCM-24 joints, COCO-17, vertices.

    A ``torch.nn.Module`` whose constants are buffers: ``dtype`` and ``device`` say where it
    computes. :func:`hcm.body.get_body_model` caches shared instances, which refuse to be moved in
    place (``.to()``, ``.float()``, ``.cuda()``…); take a private copy with :meth:`to_copy`.

    Calling the module (``body(...)``) is :meth:`forward`, the numpy full forward pass.
    """

    #: Backend name, as passed to :func:`hcm.body.get_body_model`.
    name: str
    #: Length S of the shape vector (6 Anny phenotype values, or the number of SMPL betas).
    shape_dim: int

    def __init__(self) -> None:
        super().__init__()
        # Where the model computes: follows .to() like every other buffer.
        self.register_buffer("_anchor", torch.zeros((), dtype=torch.float64), persistent=False)
        #: Set by get_body_model on its cached instances (which must not move in place).
        self._shared_key = None

    # ---- device and dtype ---------------------------------------------------------------------
    @property
    def dtype(self) -> torch.dtype:
        """The floating dtype the model computes in (float64 unless moved)."""
        return self._anchor.dtype

    @property
    def device(self) -> torch.device:
        """The device of the model's constants (the CPU unless moved)."""
        return self._anchor.device

    def to_copy(self, device: torch.device | str | None = None, dtype: torch.dtype | str | None = None) -> "BodyModel":
        """A private deep copy of this model on ``device`` in ``dtype`` (default: this model's);
        this model, maybe a cached shared instance, is left as it is."""
        dtype = self.dtype if dtype is None else as_dtype(dtype)
        device = self.device if device is None else torch.device(device)
        new = copy.deepcopy(self)
        try:
            return new.to(device=device, dtype=dtype)
        except (RuntimeError, AssertionError) as e:  # e.g. torch built without CUDA
            raise HCMInputError(f"device: cannot move the body model to {device}: {e}") from e

    def _apply(self, fn, *args, **kwargs):
        # Every in-place move (.to, .float, .cuda, .half, .type, ...) goes through _apply.
        if self._shared_key is not None:
            raise HCMInputError(
                f"body model: {self._shared_key} is a cached instance shared with other code (the "
                "generator, the evaluator) and is not moved in place; use "
                "get_body_model(name, device=..., dtype=...) or body.to_copy(device, dtype) instead"
            )
        return super()._apply(fn, *args, **kwargs)

    def __getstate__(self):
        state = super().__getstate__()
        state["_shared_key"] = None  # a copy (copy.deepcopy, pickle) is private
        return state

    def _floating(self, x) -> tuple[torch.dtype, torch.device]:
        """The dtype and device a torch call computes in: those of ``x`` when it is a floating
        tensor, the model's otherwise."""
        if isinstance(x, torch.Tensor) and x.is_floating_point():
            return x.dtype, x.device
        if isinstance(x, torch.Tensor):
            return self.dtype, x.device
        return self.dtype, self.device

    def _tensor(self, x, dtype: torch.dtype | None = None, device: torch.device | None = None) -> torch.Tensor:
        """``x`` as a tensor in ``dtype`` on ``device`` (default: the model's); a tensor already
        there is returned as it is (with its graph), anything else is copied."""
        dtype = self.dtype if dtype is None else dtype
        device = self.device if device is None else device
        if isinstance(x, torch.Tensor):
            return x.to(dtype=dtype, device=device)
        return torch.tensor(np.asarray(x, dtype=np.float64), dtype=dtype, device=device)

    def _shape_tensor(self, phenotype, validate: bool) -> torch.Tensor:
        """The shape ``(..., S)`` as a tensor in the model's dtype on its device, validated first
        (a numpy round trip) when ``validate``."""
        if validate:
            checked = self.check_shape(phenotype)
            if not isinstance(phenotype, torch.Tensor):
                phenotype = checked
        return self._tensor(phenotype)

    def _pose_tensors(self, global_orient, body_pose, transl, rotation: str, validate: bool, *,
                      dtype: torch.dtype | None = None, device: torch.device | None = None) -> tuple:
        """The pose as tensors, checked first when ``validate``, in ``dtype`` on ``device`` (by
        default those of ``global_orient`` when it is a floating tensor, the model's otherwise)."""
        if dtype is None or device is None:
            d, dev = self._floating(global_orient)
            dtype, device = dtype or d, device or dev
        xs = []
        for name, x in (("global_orient", global_orient), ("body_pose", body_pose), ("transl", transl)):
            if not isinstance(x, torch.Tensor):
                x = torch.tensor(_as_array(x, name), dtype=dtype, device=device)
            xs.append(x)
        if validate:
            check_pose(*xs, rotation=rotation, lib="torch")
        return tuple(x.to(dtype=dtype, device=device) for x in xs)

    # ---- to implement -------------------------------------------------------------------------
    @abstractmethod
    def check_shape(self, phenotype) -> np.ndarray:
        """Validate a shape array ``(..., S)``; return it as float64 or raise HCMInputError."""

    @abstractmethod
    def rest_joints_torch(self, phenotype: torch.Tensor, *, validate: bool = True) -> torch.Tensor:
        """Differentiable HCM-24 rest skeleton (T-pose) ``(..., 24, 3)`` of shapes ``(..., S)``, in
        the model's dtype on its device."""

    @abstractmethod
    def forward_torch(
        self, phenotype, global_orient, body_pose, transl, *, rotation: str = "axis_angle",
        vertices: bool = True, validate: bool = True,
    ) -> dict[str, torch.Tensor]:
        """Full forward pass (the mesh): ``joints (..., T, 24, 3)``, ``coco17 (..., T, 17, 3)`` and,
        when asked, ``vertices (..., T, V, 3)``; differentiable, in the model's dtype on its device."""

    #: Set by each backend: ``(F, 3)`` int64 triangles and ``(V,)`` int64 part labels.
    _faces: np.ndarray
    _labels: np.ndarray

    @property
    def faces(self) -> np.ndarray:
        """``(F, 3)`` int64 triangle vertex indices."""
        return self._faces

    @property
    def vertex_labels(self) -> np.ndarray:
        """``(V,)`` int64 body-part label of each vertex, an index into :data:`PART_NAMES`."""
        return self._labels

    def rig(self, phenotype) -> BodyRig | None:
        """The linear-blend-skinning rig (:class:`hcm.body.rig.BodyRig`) of one shape ``(S,)``, whose
        :func:`~hcm.body.rig.skin_vertices` under :meth:`forward`'s ``bone_poses`` are its vertices;
        None for a model whose mesh is not pure linear blend skinning (SMPL's pose correctives)."""
        return None

    # ---- shared -------------------------------------------------------------------------------
    @property
    def num_vertices(self) -> int:
        return int(self.vertex_labels.shape[0])

    @staticmethod
    def _numpy(x: torch.Tensor) -> np.ndarray:
        return x.detach().cpu().numpy()

    def rest_joints(self, phenotype) -> np.ndarray:
        """HCM-24 rest skeleton (T-pose) ``(..., 24, 3)`` of shapes ``(..., S)``, numpy."""
        p = self.check_shape(phenotype)
        with torch.no_grad():
            return self._numpy(self.rest_joints_torch(self._tensor(p), validate=False))

    def joints_torch(
        self, phenotype, global_orient, body_pose, transl, *, rotation: str = "axis_angle",
        rest_joints: torch.Tensor | None = None, validate: bool = True,
    ) -> torch.Tensor:
        """Fast path: HCM-24 world joints ``(..., T, 24, 3)`` by 24-joint forward kinematics.

        Differentiable in the pose and (through the rest skeleton) in the shape. Pass
        ``rest_joints (..., 24, 3)`` (from :meth:`rest_joints_torch`) to skip recomputing the
        skeleton when the shape is fixed; ``phenotype`` is then ignored. Computes in the dtype and
        on the device of ``global_orient`` when it is a floating tensor, in the model's otherwise.
        ``validate=False`` skips the checks of the shape and the pose (no numpy round trip, no host
        synchronisation): for an optimiser's inner loop, on inputs it has checked once.
        """
        go, bp, tr = self._pose_tensors(global_orient, body_pose, transl, rotation, validate)
        if rest_joints is None:
            rest_joints = self.rest_joints_torch(self._shape_tensor(phenotype, validate), validate=False)
        rest = rest_joints.to(dtype=go.dtype, device=go.device)[..., None, :, :]  # frame axis
        joints, _ = tg.forward_kinematics(rest, go, bp, tr, axis_angle=rotation == "axis_angle")
        return joints

    def joints(self, phenotype, global_orient, body_pose, transl, *, rotation: str = "axis_angle") -> np.ndarray:
        """HCM-24 world joints ``(..., T, 24, 3)``, numpy (the fast path), in the model's dtype."""
        p = self.check_shape(phenotype)
        go, bp, tr = check_pose(global_orient, body_pose, transl, rotation=rotation)
        with torch.no_grad():
            # _tensor copies: the caller's arrays may be read-only views.
            return self._numpy(self.joints_torch(
                self._tensor(p), self._tensor(go), self._tensor(bp), self._tensor(tr), rotation=rotation,
                validate=False,
            ))

    def forward(
        self, phenotype, global_orient, body_pose, transl, *, rotation: str = "axis_angle",
        vertices: bool = True, chunk: int = 256,
    ) -> BodyOutput:
        """Full forward pass, numpy, in chunks of ``chunk`` frames to bound memory.

        Shapes as in :meth:`forward_torch`; a ``(S,)`` shape with a ``(T, ...)`` pose.
        """
        p = self.check_shape(phenotype)
        go, bp, tr = check_pose(global_orient, body_pose, transl, rotation=rotation)
        t = self._tensor
        if p.ndim != 1 or go.ndim != (2 if rotation == "axis_angle" else 3):
            # Several people: fall back to one call (no chunking over the person axis).
            with torch.no_grad():
                out = self.forward_torch(t(p), t(go), t(bp), t(tr), rotation=rotation, vertices=vertices,
                                         validate=False)
            return BodyOutput(self._numpy(out["joints"]), self._numpy(out["coco17"]),
                              self._numpy(out["vertices"]) if vertices else None,
                              self._numpy(out["bone_poses"]) if "bone_poses" in out else None)
        T = int(np.broadcast_shapes(go.shape[:1], bp.shape[:1], tr.shape[:1])[0])
        go = np.broadcast_to(go, (T,) + go.shape[1:])
        bp = np.broadcast_to(bp, (T,) + bp.shape[1:])
        tr = np.broadcast_to(tr, (T, 3))
        parts: dict[str, list[np.ndarray]] = {"joints": [], "coco17": [], "vertices": [], "bone_poses": []}
        with torch.no_grad():
            for s in range(0, T, chunk):
                sl = slice(s, s + chunk)
                out = self.forward_torch(t(p), t(go[sl]), t(bp[sl]), t(tr[sl]), rotation=rotation,
                                         vertices=vertices, validate=False)
                for k in parts:
                    if k in out:
                        parts[k].append(self._numpy(out[k]))
        return BodyOutput(
            np.concatenate(parts["joints"]), np.concatenate(parts["coco17"]),
            np.concatenate(parts["vertices"]) if vertices else None,
            np.concatenate(parts["bone_poses"]) if parts["bone_poses"] else None,
        )

    def rest_sole_z(self, phenotype) -> np.ndarray:
        """Height ``(...)`` of the lowest mesh vertex in the zero pose (T-pose) with ``transl = 0``,
        for shapes ``(..., S)``: with ``transl`` moved up by ``-rest_sole_z`` the soles touch z = 0.
        The rest pelvis is at ``rest_joints[0]`` (the origin for Anny)."""
        p = self.check_shape(phenotype)
        flat = p.reshape(-1, p.shape[-1])
        out = []
        with torch.no_grad():
            z = torch.zeros(1, 3, dtype=self.dtype, device=self.device)
            zb = torch.zeros(1, 23, 3, dtype=self.dtype, device=self.device)
            for row in flat:
                v = self.forward_torch(self._tensor(row), z, zb, z, validate=False)["vertices"]
                out.append(float(v[..., 2].min()))
        return np.asarray(out).reshape(p.shape[:-1])

    def vertices(self, phenotype, global_orient, body_pose, transl, *, rotation: str = "axis_angle") -> np.ndarray:
        """Mesh vertices ``(T, V, 3)``, numpy."""
        return self.forward(phenotype, global_orient, body_pose, transl, rotation=rotation).vertices

    def coco17_torch(self, phenotype, global_orient, body_pose, transl, *, rotation: str = "axis_angle",
                     validate: bool = True, **kwargs) -> torch.Tensor:
        """COCO-17 keypoints ``(..., T, 17, 3)``, differentiable. Backends may override this with a
        path that skips the mesh (Anny does, exactly); this default runs the full forward pass."""
        return self.forward_torch(phenotype, global_orient, body_pose, transl, rotation=rotation, vertices=False,
                                  validate=validate)["coco17"]

    def coco17(self, phenotype, global_orient, body_pose, transl, *, rotation: str = "axis_angle") -> np.ndarray:
        """COCO-17 keypoints ``(..., T, 17, 3)``, numpy (equal to the mesh regression)."""
        p = self.check_shape(phenotype)
        go, bp, tr = check_pose(global_orient, body_pose, transl, rotation=rotation)
        t = self._tensor
        with torch.no_grad():
            return self._numpy(self.coco17_torch(t(p), t(go), t(bp), t(tr), rotation=rotation, validate=False))
