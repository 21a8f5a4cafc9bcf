"""The Anny body model (default backend), driven by SMPL-24 poses.

Anny (``anny`` 0.6.2, ``pose_parameterization="local-ref"``) rests in an A-pose. Its reference pose
(identity deltas) puts the root head at the origin and gives each bone a reference orientation
``U_c``; with ``E_c = Rot(W_c) U_c^T`` the world rotation of bone c relative to that reference pose,
local-ref reads ``E_c = E_parent D_c`` and ``head_c = head_parent + E_parent (q_c - q_parent)``
(``q``: reference heads) — SMPL's forward kinematics on world-aligned rest frames. So:

1. The HCM-24 T-pose is the reference pose with fixed per-bone offsets ``ET_c`` (arms turned up
   to horizontal and straightened, legs straightened down, feet turned back flat): the rest-pose
   offset of docs/body.md. Its mapped bone heads are the HCM-24 rest skeleton.
2. An SMPL pose gives world rotations ``S_j`` of the 24 joints; bone c turns with its owner joint,
   ``E_c = S_owner(c) [· twist share] · ET_c``, and ``D_c = E_parent^T E_c``. Hence the mapped bone
   heads equal ``forward_kinematics(rest_joints, ...)`` exactly (tested to 1e-5 m).

Every constant is a buffer of the module (the ``anny.Anny`` model is a submodule), so a copy moved
with ``.to(device, dtype)`` computes there, float32 included; nothing on the torch path builds a
tensor on another device or in another dtype, and the phenotype blendshape coefficients are
computed here without Anny's per-call CPU index tensors (the same values, checked at start-up).
"""

from __future__ import annotations

import contextlib
import logging
import sys

import numpy as np
import torch

from hcm import torch_geometry as tg
from hcm.body import mapping
from hcm.body.base import PART_NAMES, BodyModel
from hcm.body.rig import BodyRig
from hcm.errors import HCMInputError
from hcm.body.phenotype import NUM_PHENOTYPES, check_phenotype
from hcm.conventions import COCO17_KEYPOINT_NAMES, HCM24_JOINT_NAMES, NUM_COCO_KEYPOINTS, NUM_JOINTS
from hcm.torch_index import take

_DTYPE = torch.float64  # of the model as built; .to() may change it


def _normalize(v: torch.Tensor) -> torch.Tensor:
    return v / torch.linalg.norm(v, dim=-1, keepdim=True)


def _align(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Smallest rotation ``(..., 3, 3)`` taking unit vectors ``a`` to ``b`` (not antiparallel)."""
    v = torch.linalg.cross(a, b, dim=-1)
    c = (a * b).sum(-1)[..., None, None]
    K = tg.skew(v)
    eye = torch.eye(3, dtype=a.dtype, device=a.device)
    return eye + K + (K @ K) / torch.clamp(1.0 + c, min=1e-9)


def twist_angle(L: torch.Tensor, axis: torch.Tensor) -> torch.Tensor:
    """Twist angle ``(...)`` in (-π, π] of rotations ``L (..., 3, 3)`` about unit ``axis (..., 3)``.

    Swing-twist split ``L = Swing · Twist(θ · axis)``, the swing's axis perpendicular to ``axis``.
    With L's quaternion (w, v): ``tan(θ/2) = v·axis / w``, and ``L - Lᵀ = 4 w [v]x``,
    ``1 + tr L = 4 w²``, so ``θ = 2 atan2(vec(L - Lᵀ)·axis, 1 + tr L)``: element-wise, no matrix
    products, singular only for a half-turn swing.
    """
    vx = L[..., 2, 1] - L[..., 1, 2]
    vy = L[..., 0, 2] - L[..., 2, 0]
    vz = L[..., 1, 0] - L[..., 0, 1]
    num = vx * axis[..., 0] + vy * axis[..., 1] + vz * axis[..., 2]
    den = 1.0 + L[..., 0, 0] + L[..., 1, 1] + L[..., 2, 2]
    return 2.0 * torch.atan2(num, den)


def _part_of_bone(name: str) -> str:
    if name.startswith(("eye", "orbicularis")):
        return "eyes"
    if name.startswith(("head", "jaw", "tongue", "teeth", "levator", "oris", "risorius", "temporalis",
                        "special", "nose", "cheek", "brow", "ear")):
        return "head"
    if name.startswith("neck"):
        return "neck"
    if name.startswith(("root", "pelvis", "spine05")):
        return "hips"
    if name.startswith(("spine", "clavicle", "shoulder", "breast")):
        return "upper_torso"
    if name.startswith("upperarm"):
        return "upper_arm"
    if name.startswith("lowerarm"):
        return "forearm"
    if name.startswith(("wrist", "finger", "metacarpal")):
        return "hand"
    if name.startswith("upperleg"):
        return "thigh"
    if name.startswith("lowerleg"):
        return "shin"
    if name.startswith(("foot", "toe")):
        return "foot"
    raise ValueError(f"No body part for Anny bone {name!r}")


#: What Warp's C core prints on file descriptor 2 when it finds no CUDA driver: expected on a CPU machine.
WARP_NO_CUDA_DRIVER = "Could not find or load the NVIDIA CUDA driver"


def _start_warp_quietly(warp) -> None:
    """``warp.init()`` without its notice of a missing CUDA driver, which would otherwise stand on stderr
    before every command's own lines (a bad input's message is to be the one line there); whatever else
    Warp prints while starting still goes to stderr."""
    from hcm.io.frames import library_output

    with library_output() as lines:
        warp.init()
    for line in lines:
        if WARP_NO_CUDA_DRIVER not in line:
            print(line, file=sys.stderr)


class AnnyBody(BodyModel):
    """HCM-24 interface over one ``anny.Anny()`` instance (a submodule; float64 on the CPU unless
    a copy is moved with :meth:`to_copy`)."""

    name = "anny"
    shape_dim = NUM_PHENOTYPES

    def __init__(self) -> None:
        super().__init__()
        import anny  # imported here: the first instantiation builds Anny's cache

        # Anny starts NVIDIA Warp, which prints a banner and per-kernel info lines to stdout;
        # keep stdout for our results (the banner goes to stderr, info lines are dropped).
        try:
            import warp  # Anny's dependency, not ours: only its verbosity is set here
        except ImportError:
            warp = None
        if warp is not None and hasattr(warp.config, "log_level"):
            warp.config.log_level = max(warp.config.log_level, logging.WARNING)
        if warp is not None:
            _start_warp_quietly(warp)
        with contextlib.redirect_stdout(sys.stderr):
            # A submodule: it moves with .to(). Built in float64 (Anny's default), whatever it becomes.
            self.model = anny.Anny(pose_parameterization="local-ref").to(_DTYPE)
        m = self.model
        if list(m.phenotype_labels) != ["gender", "age", "muscle", "weight", "height", "proportions"]:
            raise RuntimeError(f"Unexpected Anny phenotype labels {m.phenotype_labels}")

        def buffer(name: str, value: torch.Tensor) -> None:
            self.register_buffer(name, value, persistent=False)

        self.bone_labels: list[str] = list(m.bone_labels)
        self.bone_parents: list[int] = [int(p) for p in m.bone_parents]
        index = {n: i for i, n in enumerate(self.bone_labels)}
        self.bone_of_joint: list[int] = [index[b] for b in mapping.HCM24_TO_ANNY.values()]
        self.owners: list[int] = mapping.bone_owners(self.bone_labels, self.bone_parents)
        mapping.check_owner_tree(self.owners, self.bone_parents, self.bone_of_joint)
        buffer("_parents_t", torch.as_tensor([0] + self.bone_parents[1:]))
        buffer("_owners_t", torch.as_tensor(self.owners))
        buffer("_joints_t", torch.as_tensor(self.bone_of_joint))
        buffer("_U", m.reference_bone_orientations.to(_DTYPE).clone())  # (B, 3, 3)
        buffer("_eye3", torch.eye(3, dtype=_DTYPE))
        rules = list(mapping.tpose_rules())
        # bone → (the bone its segment points to, row of _align_dir: the direction it is turned to)
        self._align = {index[r.bone]: (index[r.towards], k) for k, r in enumerate(rules)}
        buffer("_align_dir", torch.tensor([list(r.direction) for r in rules], dtype=_DTYPE).reshape(len(rules), 3))
        self._reset = {index[b] for b in mapping.TPOSE_RESET_BONES}
        self._twists = [
            (index[t.bone], HCM24_JOINT_NAMES.index(t.joint), index[t.axis_to], t.fraction)
            for t in mapping.twist_bones()
        ]
        buffer("_tw_bones", torch.as_tensor([b for b, *_ in self._twists], dtype=torch.int64))
        buffer("_tw_axis_to", torch.as_tensor([a for _, _, a, _ in self._twists], dtype=torch.int64))
        buffer("_tw_pose_index", torch.as_tensor([j - 1 for _, j, _, _ in self._twists], dtype=torch.int64))
        buffer("_tw_owners", torch.as_tensor([self.owners[b] for b, *_ in self._twists], dtype=torch.int64))
        buffer("_tw_frac", torch.as_tensor([f for *_, f in self._twists], dtype=_DTYPE))
        reg = anny.KeypointsRegressor.coco(m)
        if tuple(reg.labels[:NUM_COCO_KEYPOINTS]) != COCO17_KEYPOINT_NAMES:
            raise RuntimeError(f"Unexpected Anny COCO labels {reg.labels[:NUM_COCO_KEYPOINTS]}")
        buffer("_coco_w", reg.regression_weights[:NUM_COCO_KEYPOINTS].to(_DTYPE).clone())  # (17, V)
        self._init_keypoint_constants()
        self._init_phenotype_coefficients()
        self._faces = m.faces.detach().cpu().numpy().astype(np.int64)
        weights = m.vertex_bone_weights.detach().cpu().numpy()
        bones = m.vertex_bone_indices.detach().cpu().numpy()
        dominant = bones[np.arange(len(bones)), np.argmax(weights, axis=1)]
        part_of = np.array([PART_NAMES.index(_part_of_bone(n)) for n in self.bone_labels])
        self._labels = part_of[dominant].astype(np.int64)
        self._labels.setflags(write=False)
        self._faces.setflags(write=False)

    def _init_keypoint_constants(self) -> None:
        """Constants of the exact COCO-17 fast path (see :meth:`keypoint_basis`)."""
        m, nb = self.model, len(self.bone_labels)
        used = torch.nonzero((self._coco_w != 0).any(0))[:, 0]  # vertices the regressor reads
        kp_r = self._coco_w[:, used]  # (17, n)
        dense = torch.zeros(len(used), nb, dtype=_DTYPE)
        dense.scatter_add_(1, m.vertex_bone_indices[used].long(), m.vertex_bone_weights[used].to(_DTYPE))
        kp_s = kp_r @ dense  # (17, 104): s_kb = sum_v r_kv w_vb
        twist_bones = [b for b, *_ in self._twists]
        own = torch.zeros(nb, NUM_JOINTS, dtype=_DTYPE)
        for b, o in enumerate(self.owners):
            if b not in twist_bones:
                own[b, o] = 1.0
        # Ancestry: anc[b, c] = 1 where bone c (not the root) lies on the path root → b.
        anc = torch.zeros(nb, nb, dtype=_DTYPE)
        for b in range(1, nb):
            c = b
            while c > 0:
                anc[b, c] = 1.0
                c = self.bone_parents[c]
        edge_owner = torch.zeros(nb, NUM_JOINTS, dtype=_DTYPE)
        for c in range(1, nb):
            edge_owner[c, self.owners[self.bone_parents[c]]] = 1.0
        for name, value in (
            ("_kp_vertices", used),
            ("_kp_r", kp_r),
            ("_kp_w", dense),  # (n, 104) skinning weights of those vertices
            ("_kp_s", kp_s),
            ("_kp_s_sum", kp_s.sum(1)),  # (17,)
            ("_kp_template", m.template_vertices[used].to(_DTYPE)),
            ("_kp_blend", m.blendshapes[:, used].to(_DTYPE)),
            ("_kp_own", own),  # non-twist bone → owner joint
            ("_kp_G", kp_s @ anc),  # (17, 104)
            ("_kp_edge_owner", edge_owner),  # bone c's head hangs off its parent's owner joint
        ):
            self.register_buffer(name, value.contiguous(), persistent=False)

    # ---- phenotype → blendshape coefficients --------------------------------------------------
    def _init_phenotype_coefficients(self) -> None:
        """Plan of :meth:`_coeffs`: Anny's ``phenotype_blendshape_weights`` with its per-call CPU
        index tensors (``torch.arange`` in ``linear_interpolation_coefficients``) replaced by
        comparisons, so it runs on any device without a host round trip. The same values as
        Anny's ``_get_phenotype_blendshape_coefficients`` (checked here)."""
        from anny.models.model_data import PHENOTYPE_VARIATIONS
        from anny.utils.interpolation import linear_interpolation_coefficients

        m = self.model
        self._coeffs_native = not (m.facial_action_labels or m.local_change_labels)
        if not self._coeffs_native:
            return
        labels = list(m.phenotype_labels)
        plan: list[tuple[str, object]] = []
        for key, variations in PHENOTYPE_VARIATIONS.items():
            if key == "race":
                if any(r in labels for r in variations):
                    self._coeffs_native = False
                    return
                values = torch.full((1, len(variations)), 0.5, dtype=_DTYPE)
                const = torch.nan_to_num(values / values.sum(1, keepdim=True), 1 / 3, 1 / 3, 1 / 3)
            elif key in labels:
                plan.append(("interp", (labels.index(key), key)))
                continue
            else:
                const = linear_interpolation_coefficients(
                    torch.full((1,), 0.5, dtype=_DTYPE), m.anchors[key], extrapolate=m.extrapolate_phenotypes)
            name = f"_ph_const_{key}"
            self.register_buffer(name, const.reshape(1, len(variations)), persistent=False)
            plan.append(("const", name))
        self._ph_plan = plan
        self.register_buffer("_ph_range", torch.arange(max(len(v) for v in PHENOTYPE_VARIATIONS.values())),
                             persistent=False)
        # Check against Anny's own path: ends, anchors, and values between.
        probe = torch.tensor([[0.0] * 6, [1.0] * 6, [0.5, 2 / 3, 0.5, 0.5, 0.4, 0.5], [1 / 3, 0.1, 0.25, 0.75, 0.9, 0.3],
                              [0.99, 1 / 3, 0.01, 0.5, 0.6, 0.7]], dtype=_DTYPE)
        diff = float((self._coeffs(probe) - self._coeffs_anny(probe)).abs().max())
        if not diff <= 1e-12:
            raise RuntimeError(f"Phenotype blendshape coefficients differ from Anny's by {diff}")

    def _interpolation_weights(self, value: torch.Tensor, anchors: torch.Tensor) -> torch.Tensor:
        """Anny's ``linear_interpolation_coefficients`` ``(B, n)`` of values ``(B,)``, no index tensors."""
        n = anchors.shape[0]
        if not self.model.extrapolate_phenotypes:
            value = torch.where(value < anchors[0], anchors[0], value)
            value = torch.where(value > anchors[-1], anchors[-1], value)
        idx = (anchors < value[:, None]).sum(-1).clamp(1, n - 1)  # torch.searchsorted(side="left")
        lower, upper = anchors[idx - 1], anchors[idx]
        alpha = (value - lower) / (upper - lower)
        r = self._ph_range[:n]
        return (torch.where(r == (idx - 1)[:, None], (1.0 - alpha)[:, None], 0.0)
                + torch.where(r == idx[:, None], alpha[:, None], 0.0))

    def _coeffs_anny(self, phen: torch.Tensor) -> torch.Tensor:
        z = phen.new_zeros((phen.shape[0], 0))
        return self.model._get_phenotype_blendshape_coefficients(phen, z, z)

    def _coeffs(self, phen: torch.Tensor) -> torch.Tensor:
        """Blendshape coefficients ``(B, A)`` of phenotypes ``(B, 6)`` (model dtype and device)."""
        if not self._coeffs_native:
            return self._coeffs_anny(phen)
        m = self.model
        B = phen.shape[0]
        cols = []
        for kind, arg in self._ph_plan:
            if kind == "const":
                cols.append(getattr(self, arg).expand(B, -1))
            else:
                j, key = arg
                cols.append(self._interpolation_weights(phen[:, j], m.anchors[key]))
        phens = torch.cat(cols, dim=1)
        mask = m.stacked_phenotype_blend_shapes_mask.unsqueeze(0)
        wi = torch.prod(phens.unsqueeze(1) * mask + (1 - mask), dim=-1)
        if m.phenotype_blendshape_projection is not None:
            wi = wi @ m.phenotype_blendshape_projection
        return wi

    # ---- interface ----------------------------------------------------------------------------
    def check_shape(self, phenotype) -> np.ndarray:
        if isinstance(phenotype, torch.Tensor):
            phenotype = phenotype.detach().cpu().numpy()
        return check_phenotype(phenotype)

    @property
    def coco_regressor(self) -> torch.Tensor:
        """``(17, V)`` COCO-17 regression weights on the vertices (rows sum to 1)."""
        return self._coco_w

    def rig(self, phenotype) -> BodyRig:
        """Anny's rig for one phenotype ``(6,)``: its A-pose rest mesh and rest bone poses (the bind
        poses), and its 9 bone influences per vertex. Anny skins by exactly this linear blend skinning
        (``get_skinned_vertices`` with ``bone_poses · rest_bone_poses⁻¹``; tested to 1e-9 m)."""
        phen = self._tensor(self.check_shape(phenotype), dtype=torch.float64, device=torch.device("cpu"))
        if phen.shape != (NUM_PHENOTYPES,):
            raise HCMInputError(f"rig: phenotype: expected shape ({NUM_PHENOTYPES},), got {tuple(phen.shape)}")
        model = self if (self.dtype, self.device.type) == (torch.float64, "cpu") else self.to_copy("cpu", torch.float64)
        m = model.model
        with torch.no_grad():
            rest = model._rest_model(model._coeffs(phen[None]))
        parents = np.asarray(self.bone_parents, dtype=np.int64)
        parents[0] = -1
        return BodyRig(
            bone_names=tuple(self.bone_labels), bone_parents=parents,
            bind_poses=self._numpy(rest["rest_bone_poses"][0]).astype(np.float64),
            rest_vertices=self._numpy(rest["rest_vertices"][0]).astype(np.float64),
            skin_indices=self._numpy(m.vertex_bone_indices).astype(np.int64),
            skin_weights=self._numpy(m.vertex_bone_weights).astype(np.float64), faces=self._faces)

    # ---- rest model ---------------------------------------------------------------------------
    def rest_bones(self, phenotype: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Anny's A-pose rest bone heads ``(B, 104, 3)`` and orientations ``(B, 104, 3, 3)`` of
        phenotypes ``(B, 6)``, without the vertices (the cached-orientation rest model)."""
        import roma

        m = self.model
        c = self._coeffs(phenotype.to(dtype=self.dtype, device=self.device))
        heads = m.template_bone_heads[None] + torch.einsum("ba,akd->bkd", c, m.bone_heads_blendshapes)
        M = m.bone_template_orientation_matrices[None] + torch.einsum("ba,akij->bkij", c, m.bone_orientation_blendshapes)
        # roma's default for 3x3 (Horn's closed form, as Anny's get_rest_model) computes in float64
        # whatever the input; in float32 the SVD keeps the dtype (within 1e-6 of it; on CUDA,
        # torch.linalg.svd synchronises with the host).
        return heads, roma.special_procrustes(M, method="auto" if M.dtype == torch.float64 else "svd")

    def _rest_model(self, coeffs: torch.Tensor) -> dict[str, torch.Tensor]:
        """Anny's rest model (``rest_vertices``, ``rest_bone_heads``, ``rest_bone_poses``) of
        blendshape coefficients ``(B, A)``: ``get_rest_model`` itself in float64; in float32 the
        same steps with the SVD (see :meth:`rest_bones`)."""
        m = self.model
        if coeffs.dtype == torch.float64 or m.bone_orientation != "cached":
            return m.get_rest_model(coeffs)
        import roma
        from anny.skinning.skinning import apply_linear_blendshape

        heads = apply_linear_blendshape(m.template_bone_heads, m.bone_heads_blendshapes, coeffs)
        M = m.bone_template_orientation_matrices[None] + torch.einsum("ba,akij->bkij", coeffs, m.bone_orientation_blendshapes)
        R = roma.special_procrustes(M, method="svd")
        if m.rest_orientation_refiner is not None:
            R = m.rest_orientation_refiner(R, heads)
        poses = roma.Rigid(linear=R, translation=heads).to_homogeneous()
        if m.root_identity_orientation:
            poses[:, 0, :3, :3] = self._eye3
        return {"rest_vertices": m.get_rest_vertices(coeffs), "rest_bone_heads": heads, "rest_bone_poses": poses}

    def _reference_heads(self, heads: torch.Tensor, R: torch.Tensor) -> torch.Tensor:
        """Heads ``(B, 104, 3)`` of Anny's reference pose (identity local-ref deltas)."""
        parent = self._parents_t
        # q_c - q_p = A_p (h_c - h_p), A_p = U_p R_p^T (A_root = I): Anny's forward_kinematic.
        A = self._U[None] @ R.transpose(-1, -2)
        A = torch.cat([self._eye3.expand_as(A[:, :1]), A[:, 1:]], dim=1)
        offsets = (take(A, parent, 1) @ (heads - take(heads, parent, 1))[..., None])[..., 0]
        q = [torch.zeros_like(heads[:, 0])]
        for c in range(1, len(self.bone_labels)):
            q.append(q[self.bone_parents[c]] + offsets[:, c])
        return torch.stack(q, dim=1)

    def tpose(self, phenotype: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """The T-pose of phenotypes ``(B, 6)``: reference heads ``q (B, 104, 3)``, T-pose offsets
        ``ET (B, 104, 3, 3)`` (world rotation of each bone relative to the reference pose) and
        T-pose heads ``t (B, 104, 3)``."""
        heads, R = self.rest_bones(phenotype)
        return self._tpose_from_rest(heads, R)

    def _tpose_from_rest(self, heads: torch.Tensor, R: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        q = self._reference_heads(heads, R)
        eye = self._eye3.expand(q.shape[0], 3, 3)
        ET: list[torch.Tensor] = [eye]
        t: list[torch.Tensor] = [q[:, 0]]
        for c in range(1, len(self.bone_labels)):
            p = self.bone_parents[c]
            t.append(t[p] + (ET[p] @ (q[:, c] - q[:, p])[..., None])[..., 0])
            if c in self._align:
                towards, row = self._align[c]
                v = _normalize((ET[p] @ (q[:, towards] - q[:, c])[..., None])[..., 0])
                ET.append(_align(v, self._align_dir[row].expand_as(v)) @ ET[p])
            elif c in self._reset:
                ET.append(eye)
            else:
                ET.append(ET[p])
        return q, torch.stack(ET, dim=1), torch.stack(t, dim=1)

    def rest_joints_torch(self, phenotype: torch.Tensor, *, validate: bool = True) -> torch.Tensor:
        """Differentiable HCM-24 rest skeleton (T-pose) ``(..., 24, 3)`` of phenotypes ``(..., 6)``, in
        the model's dtype on its device; ``validate=False`` skips the phenotype check."""
        phen = self._shape_tensor(phenotype, validate)
        batch = phen.shape[:-1]
        _, _, t = self.tpose(phen.reshape(-1, NUM_PHENOTYPES))
        return take(t, self._joints_t, 1).reshape(batch + (NUM_JOINTS, 3))

    # ---- exact COCO-17 fast path --------------------------------------------------------------
    def keypoint_basis(self, phenotype: torch.Tensor, *, validate: bool = True) -> dict[str, torch.Tensor]:
        """Per-shape constants that make COCO-17 a small linear function of the 24 joint rotations.

        Anny skins by linear blend skinning and the regressor is linear in the vertices, so keypoint
        k is ``sum_b s_kb T_b(c_kb)`` over bones b (T_b: bone b's rigid transform). Every bone turns
        with its owner joint (or, for a twist bone, with it and a twist), and every bone head is the
        pelvis plus rotated rest offsets, which gives, exactly,
        ``kp_k = s_k (rest_0 + transl) + sum_j S_j Q_kj + sum_i S_owner(i) Tw_i TW_ki``
        with ``S_j`` the joints' world rotations and ``Tw_i`` the twist of twist bone i.
        Differentiable in the phenotype ``(..., 6)``; returns ``Q (..., 17, 24, 3)``,
        ``TW (..., 17, 8, 3)``, ``axes (..., 8, 3)`` (twist axes), ``rest0 (..., 3)``, ``s (17,)``,
        in the model's dtype on its device.
        """
        phen = self._shape_tensor(phenotype, validate)
        batch = phen.shape[:-1]
        phen = phen.reshape(-1, NUM_PHENOTYPES)
        c = self._coeffs(phen)
        v = self._kp_template[None] + torch.einsum("ba,and->bnd", c, self._kp_blend)  # (B, n, 3)
        # p_kb = sum_v r_kv w_vb v_v
        p = torch.einsum("kn,bnd,nc->bkcd", self._kp_r, v, self._kp_w)  # (B, 17, 104, 3)
        heads, R = self.rest_bones(phen)
        _, ET, t = self._tpose_from_rest(heads, R)
        M = ET @ self._U[None] @ R.transpose(-1, -2)  # A-pose rest frame → T-pose, per bone
        local = p - self._kp_s[None, :, :, None] * heads[:, None]  # (B, 17, 104, 3)
        sd = torch.einsum("bcij,bkcj->bkci", M, local)
        Q = torch.einsum("bkcd,cj->bkjd", sd, self._kp_own)
        delta = t - t[:, self._parents_t]  # (B, 104, 3), zero at the root
        Q = Q + torch.einsum("kc,bcd,cj->bkjd", self._kp_G, delta, self._kp_edge_owner)
        tb, ta = self._tw_bones, self._tw_axis_to
        out = {
            "Q": Q.reshape(batch + Q.shape[1:]),
            "TW": sd[:, :, tb].reshape(batch + (NUM_COCO_KEYPOINTS, len(tb), 3)),
            "axes": _normalize(t[:, ta] - t[:, tb]).reshape(batch + (len(tb), 3)),
            "rest0": t[:, 0].reshape(batch + (3,)),
            "s": self._kp_s_sum.clone(),
        }
        return out

    def coco17_torch(
        self, phenotype, global_orient, body_pose, transl, *, rotation: str = "axis_angle",
        basis: dict[str, torch.Tensor] | None = None, rest_joints: torch.Tensor | None = None,
        validate: bool = True,
    ) -> torch.Tensor:
        """COCO-17 keypoints ``(..., T, 17, 3)`` without skinning the mesh; equal to the mesh path's
        (tested to 1e-6 m) and differentiable. Pass ``basis`` (:meth:`keypoint_basis`) and
        ``rest_joints`` to reuse them for a fixed shape. Computes in the dtype and on the device of
        ``global_orient`` when it is a floating tensor, in the model's otherwise; ``validate=False``
        skips the checks (see :meth:`joints_torch`)."""
        go, bp, tr = self._pose_tensors(global_orient, body_pose, transl, rotation, validate)
        dtype, device = go.dtype, go.device
        if basis is None or rest_joints is None:
            phen = self._shape_tensor(phenotype, validate)
            basis = self.keypoint_basis(phen, validate=False) if basis is None else basis
            rest_joints = self.rest_joints_torch(phen, validate=False) if rest_joints is None else rest_joints

        def to(x: torch.Tensor) -> torch.Tensor:
            return x.to(dtype=dtype, device=device)  # no-op when the model and the pose agree

        if rotation == "axis_angle":
            go, bp = tg.axis_angle_to_matrix(go), tg.axis_angle_to_matrix(bp)
        Q = to(basis["Q"])[..., None, :, :, :]  # (..., 1, 17, 24, 3): a frame axis
        axes = to(basis["axes"])[..., None, :, :]  # (..., 1, 8, 3)
        TW = to(basis["TW"])[..., None, :, :, :]  # (..., 1, 17, 8, 3)
        _, S = tg.forward_kinematics(to(rest_joints)[..., None, :, :], go, bp, tr)  # (..., T, 24, 3, 3)
        kp = to(basis["s"])[:, None] * (to(basis["rest0"])[..., None, None, :] + tr[..., None, :])
        kp = kp + torch.einsum("...jab,...kjb->...ka", S, Q)
        L = bp[..., self._tw_pose_index.to(device), :, :]  # (..., T, 8, 3, 3)
        ax = axes.expand(L.shape[:-1])
        theta = twist_angle(L, ax)
        tw = tg.axis_angle_to_matrix((to(self._tw_frac) * theta)[..., None] * ax)
        kp = kp + torch.einsum("...iab,...kib->...ka", S[..., self._tw_owners.to(device), :, :] @ tw, TW)
        return kp

    # ---- full forward -------------------------------------------------------------------------
    def pose_parameters(
        self, phenotype: torch.Tensor, global_orient: torch.Tensor, body_pose: torch.Tensor,
        transl: torch.Tensor,
    ) -> torch.Tensor:
        """Anny local-ref pose parameters ``(B, 104, 4, 4)`` for phenotypes ``(B or 1, 6)`` and
        SMPL poses ``global_orient (B, 3, 3)``, ``body_pose (B, 23, 3, 3)``, ``transl (B, 3)``."""
        _, ET, t = self.tpose(phenotype)
        rest = t[:, self._joints_t]
        _, S = tg.forward_kinematics(rest, global_orient, body_pose, transl)  # (B, 24, 3, 3)
        B = S.shape[0]
        Rb = list(S[:, self._owners_t].unbind(1))  # per bone, (B, 3, 3)
        for bone, joint, axis_to, fraction in self._twists:
            axis = _normalize(t[:, axis_to] - t[:, bone]).expand(B, 3)
            theta = twist_angle(body_pose[:, joint - 1], axis)
            Rb[bone] = Rb[bone] @ tg.axis_angle_to_matrix((fraction * theta)[:, None] * axis)
        E = torch.stack(Rb, dim=1) @ ET  # (B, 104, 3, 3)
        D = E[:, self._parents_t].transpose(-1, -2) @ E
        U0 = self._U[0].to(E.dtype)
        D0 = U0 @ E[:, 0]
        d0 = ((t[:, 0] + transl) @ U0.T)
        P = torch.zeros(E.shape[:2] + (4, 4), dtype=E.dtype, device=E.device)
        P[:, :, 3, 3] = 1.0
        P[:, 1:, :3, :3] = D[:, 1:]
        P[:, 0, :3, :3] = D0
        P[:, 0, :3, 3] = d0
        return P

    def forward_torch(
        self, phenotype, global_orient, body_pose, transl, *, rotation: str = "axis_angle",
        vertices: bool = True, validate: bool = True,
    ) -> dict[str, torch.Tensor]:
        """Full Anny forward pass: ``joints (..., T, 24, 3)`` (the mapped bone heads),
        ``coco17 (..., T, 17, 3)``, ``vertices (..., T, V, 3)`` (only when ``vertices``; COCO needs
        the skinned mesh anyway) and ``bone_poses (..., T, 104, 4, 4)``, in the model's dtype on its
        device (inputs are moved there). Anny's own kinematics and skinning of the local-ref pose
        parameters (:meth:`pose_parameters`): the reference the fast paths are tested against."""
        go, bp, tr = self._pose_tensors(global_orient, body_pose, transl, rotation, validate,
                                        dtype=self.dtype, device=self.device)
        phen = self._shape_tensor(phenotype, validate)
        if rotation == "axis_angle":
            go, bp = tg.axis_angle_to_matrix(go), tg.axis_angle_to_matrix(bp)
        batch = torch.broadcast_shapes(go.shape[:-2], bp.shape[:-3], tr.shape[:-1], phen.shape[:-1] + (1,))
        go = go.expand(batch + (3, 3)).reshape(-1, 3, 3)
        bp = bp.expand(batch + bp.shape[-3:]).reshape(-1, NUM_JOINTS - 1, 3, 3)
        tr = tr.expand(batch + (3,)).reshape(-1, 3)
        if phen.ndim == 1:
            phen_b = phen[None]
        else:
            phen_b = phen[..., None, :].expand(batch + (NUM_PHENOTYPES,)).reshape(-1, NUM_PHENOTYPES)
        P = self.pose_parameters(phen_b, go, bp, tr)
        # Anny's forward pass (RiggedModelWithLinearBlendShapes.forward), its rest model in our dtype.
        m = self.model
        rest = self._rest_model(self._coeffs(phen_b))
        transforms, bone_poses = m.get_bone_transforms(P, rest["rest_bone_poses"])
        verts = m.get_skinned_vertices(rest["rest_vertices"].expand(transforms.shape[0], -1, -1), transforms)
        out = {"vertices": verts, "bone_poses": bone_poses}
        res = {
            "joints": out["bone_poses"][:, self._joints_t, :3, 3].reshape(batch + (NUM_JOINTS, 3)),
            "coco17": torch.einsum("kv,bvd->bkd", self._coco_w, verts).reshape(batch + (NUM_COCO_KEYPOINTS, 3)),
            "bone_poses": out["bone_poses"].reshape(batch + out["bone_poses"].shape[-3:]),
        }
        if vertices:
            res["vertices"] = verts.reshape(batch + verts.shape[-2:])
        return res
