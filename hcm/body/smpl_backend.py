"""Optional SMPL backend through the ``smplx`` package and the user's own model files.

Never required and never downloaded: ``get_body_model("smpl", model_path=...)`` needs ``smplx``
installed (``pip install smplx``) and an SMPL model file (``SMPL_NEUTRAL.pkl``/``.npz`` or a folder
holding ``smpl/SMPL_{GENDER}.pkl``). The shape vector is SMPL's ``betas`` (10 values).

SMPL is y-up and faces +z; HCM is +Z up (docs/conventions.md). Everything is turned by ``C = Rx(+90°)``
(y → z, z → -y), as AMASS does, so the zero pose faces -Y with its left towards +X, like Anny's:
a world rotation ``G`` in HCM is ``C^T G C`` for SMPL, an axis-angle vector ``a`` is ``C^T a``
and a translation ``t`` is ``C^T t``.

COCO-17: nose, eyes and ears are smplx's vertex keypoints; shoulders, elbows, wrists, hips, knees
and ankles are the SMPL joints themselves (an approximation: SMPL has no COCO regressor).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from hcm.body.base import PART_NAMES, BodyModel
from hcm.conventions import NUM_JOINTS
from hcm.errors import HCMInputError

#: HCM world from SMPL's model frame: +90° about x.
C_SMPL_TO_HCM = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])

# smplx's output.joints: 24 SMPL joints, then nose, right eye, left eye, right ear, left ear, ...
_COCO_FROM_SMPLX = [24, 26, 25, 28, 27, 16, 17, 18, 19, 20, 21, 1, 2, 4, 5, 7, 8]

# Dominant SMPL skinning joint → body part (indices into PART_NAMES).
_SMPL_JOINT_PART = {
    0: "hips", 1: "thigh", 2: "thigh", 3: "hips", 4: "shin", 5: "shin", 6: "upper_torso",
    7: "foot", 8: "foot", 9: "upper_torso", 10: "foot", 11: "foot", 12: "neck", 13: "upper_torso",
    14: "upper_torso", 15: "head", 16: "upper_arm", 17: "upper_arm", 18: "forearm", 19: "forearm",
    20: "hand", 21: "hand", 22: "hand", 23: "hand",
}


class SMPLBody(BodyModel):
    """SMPL (24 joints, 6,890 vertices) through ``smplx.SMPL``; shape = ``betas (..., 10)``."""

    name = "smpl"

    def __init__(self, model_path: str | Path | None, *, gender: str = "neutral", num_betas: int = 10) -> None:
        if model_path is None:
            raise HCMInputError(
                "body model 'smpl': needs the SMPL model files (--body-model-path / model_path=); "
                "none given, and nothing is downloaded. Use the default 'anny' body model instead."
            )
        path = Path(model_path).expanduser()
        if not path.exists():
            raise HCMInputError(f"body model 'smpl': model path {path} does not exist")
        if gender not in ("neutral", "male", "female"):
            raise HCMInputError(f"body model 'smpl': gender must be neutral, male or female, got {gender!r}")
        try:
            import smplx
        except ImportError as e:
            raise HCMInputError(
                "body model 'smpl': the optional 'smplx' package is not installed (pip install smplx)"
            ) from e
        super().__init__()
        try:
            self.model = smplx.create(str(path), model_type="smpl", gender=gender, num_betas=num_betas).to(torch.float64)
        except Exception as e:  # smplx raises assorted errors for a bad file
            raise HCMInputError(f"body model 'smpl': could not load SMPL from {path}: {e}") from e
        self.shape_dim = num_betas
        self.register_buffer("_C", torch.as_tensor(C_SMPL_TO_HCM), persistent=False)  # float64, moves with .to()
        self._faces = np.asarray(self.model.faces, dtype=np.int64)
        weights = self.model.lbs_weights.detach().cpu().numpy()
        part = np.array([PART_NAMES.index(_SMPL_JOINT_PART[j]) for j in range(NUM_JOINTS)])
        self._labels = part[np.argmax(weights, axis=1)].astype(np.int64)

    def check_shape(self, phenotype) -> np.ndarray:
        if isinstance(phenotype, torch.Tensor):
            phenotype = phenotype.detach().cpu().numpy()
        b = np.array(phenotype, dtype=np.float64)
        if b.ndim < 1 or b.shape[-1] != self.shape_dim:
            raise HCMInputError(f"betas: expected shape (..., {self.shape_dim}), got shape {b.shape}")
        if not np.all(np.isfinite(b)):
            raise HCMInputError(f"betas: expected finite values, got NaN or inf in an array of shape {b.shape}")
        return b

    def rest_joints_torch(self, phenotype: torch.Tensor, *, validate: bool = True) -> torch.Tensor:
        betas = self._shape_tensor(phenotype, validate)
        m = self.model
        v = m.v_template + torch.einsum("...l,vcl->...vc", betas, m.shapedirs[..., : self.shape_dim])
        J = torch.einsum("jv,...vc->...jc", m.J_regressor, v)
        return J @ self._C.T

    def forward_torch(
        self, phenotype, global_orient, body_pose, transl, *, rotation: str = "axis_angle",
        vertices: bool = True, validate: bool = True,
    ) -> dict[str, torch.Tensor]:
        if rotation == "matrix":
            raise HCMInputError("body model 'smpl': forward_torch takes axis-angle rotations")
        go, bp, tr = self._pose_tensors(global_orient, body_pose, transl, rotation, validate,
                                        dtype=self.dtype, device=self.device)
        betas = self._shape_tensor(phenotype, validate)
        batch = torch.broadcast_shapes(go.shape[:-1], bp.shape[:-2], tr.shape[:-1], betas.shape[:-1] + (1,))
        Ct = self._C.T  # HCM → SMPL for row vectors: x_smpl = x_hcm @ C
        go_s = (go.expand(batch + (3,)).reshape(-1, 3)) @ self._C
        bp_s = (bp.expand(batch + bp.shape[-2:]).reshape(-1, 23, 3)) @ self._C
        tr_s = (tr.expand(batch + (3,)).reshape(-1, 3)) @ self._C
        b = betas[..., None, :].expand(batch + (self.shape_dim,)).reshape(-1, self.shape_dim)
        out = self.model(betas=b, global_orient=go_s, body_pose=bp_s.reshape(-1, 69), transl=tr_s, return_verts=True)
        joints = out.joints @ Ct
        res = {
            "joints": joints[:, :NUM_JOINTS].reshape(batch + (NUM_JOINTS, 3)),
            "coco17": joints[:, _COCO_FROM_SMPLX].reshape(batch + (17, 3)),
        }
        if vertices:
            res["vertices"] = (out.vertices @ Ct).reshape(batch + out.vertices.shape[-2:])
        return res


__all__ = ["C_SMPL_TO_HCM", "SMPLBody"]
