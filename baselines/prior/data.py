"""Training and evaluation data of the motion prior: canonical 128-frame windows at 30 fps (issue 6).

A window is cut from a :class:`~hcm.motion.core.Motion` and canonicalised as NeMF does: the heading
(yaw about +Z) of its first frame is removed and its first pelvis position is moved to x = y = 0,
the height kept. After canonicalisation the body faces the rest skeleton's forward direction in the
first frame, which for the hcm.body skeletons is **−Y** (``hcm.body.BODY_FORWARD``): a forward walk
goes along −Y (checked on a procedural ``walk_straight`` clip in ``tests/test_prior_data.py``).

SMPL semantics (``hcm.torch_geometry.forward_kinematics``): ``transl`` is added to every joint and
the body rotates about the *rest* pelvis ``rest0 = rest_joints[0]``, so rotating a whole motion by
``R`` about the world origin gives ``go' = R go`` and ``transl' = R (rest0 + transl) - rest0``.

The ``test`` split never enters training windows: :func:`motion_windows` refuses a motion of another
split unless ``split=None`` (evaluation only), and :func:`builtin_motions` draws only the asked split.

    >>> rest = mid_rest_joints()
    >>> w = motion_windows(builtin_motions(24, seed=0), rest_joints=rest)   # 24 clips x 6 windows
    >>> w.local_rot.shape                                                  # (144, 128, 23, 3, 3)
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import Tensor

from hcm.body.base import BODY_FORWARD
from hcm.conventions import NUM_BODY_JOINTS, NUM_JOINTS
from hcm.errors import HCMInputError
from hcm.motion.core import MOTION_KEYS, SPLITS, Motion

WINDOW: int = 128
FPS: float = 30.0
#: HCM-24 joints whose contacts the prior models: ankles L/R, feet (balls) L/R, knees L/R, wrists L/R.
CONTACT_JOINTS: tuple[int, ...] = (7, 8, 10, 11, 4, 5, 20, 21)
#: Positions of the ankles and feet in :data:`CONTACT_JOINTS` (the joints procedural motions plant).
FOOT_CONTACTS: tuple[int, ...] = (0, 1, 2, 3)



@dataclass(frozen=True)
class WindowSet:
    """Canonical motion windows (float32 CPU tensors, N windows of W frames).

    Attributes:
        root_orient: ``(N, W, 3, 3)`` root orientation, the first frame's heading removed.
        local_rot: ``(N, W, 23, 3, 3)`` local joint rotations (SMPL semantics).
        transl: ``(N, W, 3)`` root translation, heading removed, first pelvis xy at 0, z kept.
        contacts: ``(N, W, 8)`` 0/1 contact labels of :data:`CONTACT_JOINTS`.
        joints: ``(N, W, 24, 3)`` HCM-24 joints (FK of ``rest_joints``) in the canonical frame.
        rest_joints: ``(24, 3)`` the rest skeleton of ``joints`` (the VAE's loss; the rotations do not
            depend on the body).
        ids: motion id of each window.
        body_rest: ``(N, 24, 3)`` rest skeleton of the body each window's motion was made on, whose
            rest pelvis ``transl`` is relative to (the translation network learns from it); ``None``:
            ``rest_joints`` for every window.
        lengths: ``(N,)`` real frames at the start of each window (int64); the frames after them repeat
            the last real one (a short clip padded to W, as PACE's windows pad a short track);
            ``None``: every frame is real.
    """

    root_orient: Tensor
    local_rot: Tensor
    transl: Tensor
    contacts: Tensor
    joints: Tensor
    rest_joints: Tensor
    ids: tuple[str, ...]
    body_rest: Tensor | None = None
    lengths: Tensor | None = None

    def __len__(self) -> int:
        return int(self.root_orient.shape[0])

    def bodies(self) -> Tensor:
        """``(N, 24, 3)`` each window's own rest skeleton (``body_rest``, else ``rest_joints`` repeated)."""
        if self.body_rest is not None:
            return self.body_rest
        return self.rest_joints.expand(len(self), *self.rest_joints.shape)

    def valid(self) -> Tensor:
        """``(N, W)`` bool: True on real frames, False on padding."""
        W = self.root_orient.shape[1]
        frame = torch.arange(W, device=self.root_orient.device)
        if self.lengths is None:
            return torch.ones((len(self), W), dtype=torch.bool, device=self.root_orient.device)
        return frame[None] < self.lengths.to(frame.device)[:, None]

    def subset(self, index: Tensor | slice) -> WindowSet:
        """The windows ``index`` selects (a slice, an index tensor or a boolean mask over N)."""
        if isinstance(index, slice):
            ids = self.ids[index]
        else:
            idx = torch.as_tensor(index)
            if idx.dtype == torch.bool:
                idx = torch.nonzero(idx, as_tuple=False).flatten()
            index = idx.long()
            ids = tuple(self.ids[i] for i in index.tolist())
        return WindowSet(root_orient=self.root_orient[index], local_rot=self.local_rot[index],
                         transl=self.transl[index], contacts=self.contacts[index], joints=self.joints[index],
                         rest_joints=self.rest_joints, ids=ids,
                         body_rest=None if self.body_rest is None else self.body_rest[index],
                         lengths=None if self.lengths is None else self.lengths[index])

    def to(self, device: str | torch.device) -> WindowSet:
        """The same windows on ``device``."""
        return WindowSet(root_orient=self.root_orient.to(device), local_rot=self.local_rot.to(device),
                         transl=self.transl.to(device), contacts=self.contacts.to(device),
                         joints=self.joints.to(device), rest_joints=self.rest_joints.to(device), ids=self.ids,
                         body_rest=None if self.body_rest is None else self.body_rest.to(device),
                         lengths=None if self.lengths is None else self.lengths.to(device))

    #: The tensor fields, in the order :func:`data_version` hashes them (optional ones when present).
    TENSORS = ("root_orient", "local_rot", "transl", "contacts", "joints", "rest_joints", "body_rest", "lengths")

    def tensors(self) -> dict[str, Tensor]:
        """The tensor fields that are set, by name (what a cache file stores beside ``ids``)."""
        return {k: getattr(self, k) for k in self.TENSORS if getattr(self, k) is not None}


def rest_axes(rest_joints) -> tuple[np.ndarray, np.ndarray]:
    """Rest forward ``(3,)`` (left × up, horizontal, unit) and rest pelvis ``(3,)`` of a skeleton; without
    one, the hcm.body convention (``BODY_FORWARD``, pelvis at the origin)."""
    if rest_joints is None:
        return BODY_FORWARD.copy(), np.zeros(3)
    rest = np.asarray(rest_joints.detach().cpu() if isinstance(rest_joints, Tensor) else rest_joints, dtype=np.float64)
    if rest.shape != (NUM_JOINTS, 3) or not np.all(np.isfinite(rest)):
        raise HCMInputError(f"rest_joints: expected a finite (24, 3) array, got shape {rest.shape}")
    left = rest[1] - rest[2]  # left hip - right hip
    left[2] = 0.0
    if np.linalg.norm(left) < 1e-6:
        raise HCMInputError("rest_joints: left and right hips coincide; cannot tell the body's facing")
    forward = np.cross(left / np.linalg.norm(left), [0.0, 0.0, 1.0])
    return forward, rest[0].copy()


def heading_yaw(root_orient: Tensor, *, rest_forward: Tensor | np.ndarray | None = None) -> Tensor:
    """Heading angle (rad, about +Z) of root orientations ``(..., 3, 3)`` → ``(...)``, relative to the
    rest pose: 0 when the body faces ``rest_forward`` (default −Y, the hcm.body rest facing; ``(3,)`` or
    any shape ``(..., 3)`` that broadcasts against the rotations' batch).

    The heading is the horizontal part of the rotated forward axis plus that of the rotated left axis
    turned by −90° about +Z, so it stays defined when the body lies along its forward axis.
    """
    R = torch.as_tensor(root_orient)
    f = torch.as_tensor(BODY_FORWARD if rest_forward is None else rest_forward, dtype=R.dtype, device=R.device)
    left = torch.stack([-f[..., 1], f[..., 0], torch.zeros_like(f[..., 0])], dim=-1)  # up × forward
    fw = (R @ f[..., None])[..., 0]
    lw = (R @ left[..., None])[..., 0]
    hx = fw[..., 0] + lw[..., 1]
    hy = fw[..., 1] - lw[..., 0]
    return torch.atan2(hy, hx) - torch.atan2(f[..., 1], f[..., 0])


def rot_z(yaw: Tensor) -> Tensor:
    """Rotations about +Z ``(..., 3, 3)`` by ``yaw (...)`` rad."""
    c, s = torch.cos(yaw), torch.sin(yaw)
    o, i = torch.zeros_like(yaw), torch.ones_like(yaw)
    return torch.stack([c, -s, o, s, c, o, o, o, i], dim=-1).reshape(yaw.shape + (3, 3))


def canonicalize(global_orient, transl, *, rest_joints=None):
    """Remove the first frame's heading and put the first pelvis at x = y = 0 (NeMF's canonical frame).

    Args:
        global_orient: ``(T, 3, 3)`` root rotation matrices (numpy or torch; the output matches).
        transl: ``(T, 3)`` root translation.
        rest_joints: ``(24, 3)`` rest skeleton: its facing (left hip − right hip, × up) and rest pelvis;
            default the hcm.body convention (facing −Y, pelvis at the origin).

    Returns:
        ``(global_orient (T, 3, 3), transl (T, 3))`` with ``go' = R go``, ``transl' = R (rest0 + transl)
        - rest0 - (p0x, p0y, 0)``, ``R = R_z(-yaw_0)`` and ``p0`` the rotated first pelvis.
    """
    as_numpy = not isinstance(global_orient, Tensor)
    go = torch.as_tensor(np.asarray(global_orient) if as_numpy else global_orient)
    tr = torch.as_tensor(np.asarray(transl) if as_numpy else transl, dtype=go.dtype, device=go.device)
    if go.ndim != 3 or go.shape[1:] != (3, 3) or tr.shape != (go.shape[0], 3) or go.shape[0] < 1:
        raise HCMInputError(f"canonicalize: expected global_orient (T, 3, 3) and transl (T, 3), "
                            f"got {tuple(go.shape)} and {tuple(tr.shape)}")
    forward, rest0 = rest_axes(rest_joints)
    forward_t = torch.as_tensor(forward, dtype=go.dtype, device=go.device)
    rest0_t = torch.as_tensor(rest0, dtype=go.dtype, device=go.device)
    R = rot_z(-heading_yaw(go[0], rest_forward=forward_t))
    go_c = R @ go
    pelvis = (rest0_t + tr) @ R.T
    shift = torch.cat([pelvis[0, :2], pelvis.new_zeros(1)])
    tr_c = pelvis - rest0_t - shift
    if as_numpy:
        return go_c.numpy(), tr_c.numpy()
    return go_c, tr_c


def _window_starts(n_frames: int, window: int, stride: int) -> list[int]:
    return list(range(0, n_frames - window + 1, stride))


def _motion_tensors(motion: Motion) -> tuple[Tensor, Tensor, Tensor, Tensor]:
    from hcm.torch_geometry import axis_angle_to_matrix

    go = axis_angle_to_matrix(torch.as_tensor(motion.global_orient, dtype=torch.float64))
    lr = axis_angle_to_matrix(torch.as_tensor(motion.body_pose, dtype=torch.float64))
    tr = torch.as_tensor(motion.transl, dtype=torch.float64)
    ct = torch.as_tensor(np.asarray(motion.contacts)[:, list(CONTACT_JOINTS)], dtype=torch.float32)
    return go, lr, tr, ct


def windows_from_starts(motions: Sequence[Motion], starts: Sequence[Sequence[int]], *, rest_joints,
                        window: int = WINDOW, bodies: Sequence | None = None) -> WindowSet:
    """Canonical windows of 30 fps ``motions`` at the given first frames (one list per motion).

    Args:
        rest_joints: ``(24, 3)`` skeleton of the windows' ``joints``.
        bodies: ``(24, 3)`` per motion, the rest skeleton it was made on (its facing and rest pelvis
            canonicalise it, and it becomes the windows' ``body_rest``); ``None``: ``rest_joints``.

    A window running past a motion's last frame (a clip shorter than ``window``) repeats that frame and
    records its real length in ``lengths``.
    """
    from hcm.torch_geometry import forward_kinematics

    rest64 = torch.as_tensor(np.asarray(rest_joints), dtype=torch.float64)
    if rest64.shape != (NUM_JOINTS, 3):
        raise HCMInputError(f"rest_joints: expected a (24, 3) array, got shape {tuple(rest64.shape)}")
    if bodies is not None and len(bodies) != len(motions):
        raise HCMInputError(f"bodies: expected one (24, 3) skeleton per motion ({len(motions)}), got {len(bodies)}")
    go_l, lr_l, tr_l, ct_l, ids, body_l, len_l = [], [], [], [], [], [], []
    for i, (motion, ss) in enumerate(zip(motions, starts)):
        go, lr, tr, ct = _motion_tensors(motion)
        body = rest64 if bodies is None else torch.as_tensor(np.asarray(bodies[i]), dtype=torch.float64)
        if body.shape != (NUM_JOINTS, 3):
            raise HCMInputError(f"bodies[{i}]: expected a (24, 3) array, got shape {tuple(body.shape)}")
        for s in ss:
            frames = torch.arange(s, s + window).clamp(max=motion.n_frames - 1)
            g, t = canonicalize(go[frames], tr[frames], rest_joints=body)
            go_l.append(g)
            tr_l.append(t)
            lr_l.append(lr[frames])
            ct_l.append(ct[frames])
            ids.append(motion.id)
            body_l.append(body)
            len_l.append(min(window, motion.n_frames - s))
    if not ids:
        empty = torch.zeros((0, window))
        return WindowSet(root_orient=empty.new_zeros((0, window, 3, 3)),
                         local_rot=empty.new_zeros((0, window, NUM_BODY_JOINTS, 3, 3)),
                         transl=empty.new_zeros((0, window, 3)), contacts=empty.new_zeros((0, window, len(CONTACT_JOINTS))),
                         joints=empty.new_zeros((0, window, NUM_JOINTS, 3)), rest_joints=rest64.float(), ids=())
    go_all, lr_all, tr_all = torch.stack(go_l), torch.stack(lr_l), torch.stack(tr_l)
    joints, _ = forward_kinematics(rest64, go_all, lr_all, tr_all)
    lengths = torch.as_tensor(len_l, dtype=torch.long)
    return WindowSet(root_orient=go_all.float(), local_rot=lr_all.float(), transl=tr_all.float(),
                     contacts=torch.stack(ct_l), joints=joints.float(), rest_joints=rest64.float(), ids=tuple(ids),
                     body_rest=None if bodies is None else torch.stack(body_l).float(),
                     lengths=None if bool((lengths == window).all()) else lengths)


def concat_windows(sets: Sequence[WindowSet]) -> WindowSet:
    """One :class:`WindowSet` of several with the same ``rest_joints``: ``body_rest`` and ``lengths`` are
    kept where any set has them (the others' filled with ``rest_joints`` and the full window)."""
    sets = [w for w in sets]
    if not sets:
        raise HCMInputError("concat_windows: expected at least one set of windows")
    rest = sets[0].rest_joints
    if any(not torch.equal(w.rest_joints, rest) for w in sets[1:]):
        raise HCMInputError("concat_windows: expected windows on one rest skeleton")
    d = {k: torch.cat([getattr(w, k) for w in sets]) for k in ("root_orient", "local_rot", "transl", "contacts", "joints")}
    if any(w.body_rest is not None for w in sets):
        d["body_rest"] = torch.cat([w.bodies() for w in sets])
    if any(w.lengths is not None for w in sets):
        d["lengths"] = torch.cat([w.lengths if w.lengths is not None else
                                  torch.full((len(w),), w.root_orient.shape[1], dtype=torch.long) for w in sets])
    return WindowSet(**d, rest_joints=rest, ids=tuple(i for w in sets for i in w.ids))


def at_fps(motion: Motion) -> Motion:
    """``motion`` at :data:`FPS` (itself when it already is)."""
    if abs(motion.fps - FPS) < 1e-9:
        return motion
    from hcm.motion.resample import resample

    return resample(motion, fps=FPS)


def motion_windows(motions: Sequence[Motion], *, rest_joints, window: int = WINDOW, stride: int = 32,
                   split: str | None = "train", bodies: Sequence | None = None) -> WindowSet:
    """Canonical windows of ``window`` frames every ``stride`` frames of each motion, at 30 fps.

    Args:
        motions: the clips (resampled to 30 fps here when they are not).
        rest_joints: ``(24, 3)`` rest skeleton for the joints (and the facing / rest pelvis).
        split: every motion must belong to this split (``"train"`` for training data); ``None``
            accepts any split and is for evaluation only.
        bodies: the rest skeleton each motion was made on (see :func:`windows_from_starts`).

    Clips shorter than ``window`` frames (at 30 fps) give no window; :func:`dropped_short` counts them.

    Raises:
        HCMInputError: a motion of another split, a bad split name, or a bad window / stride.
    """
    if split is not None and split not in SPLITS:
        raise HCMInputError(f"split: expected one of {SPLITS} or None, got {split!r}")
    if int(window) != window or window < 2 or int(stride) != stride or stride < 1:
        raise HCMInputError(f"window/stride: expected integers window >= 2, stride >= 1, got {window!r}, {stride!r}")
    motions = list(motions)
    if split is not None:
        wrong = [m.id for m in motions if m.split != split]
        if wrong:
            raise HCMInputError(f"motion_windows(split={split!r}): {len(wrong)} motion(s) of another split, "
                                f"e.g. {wrong[0]!r}; the test split never enters training data")
    motions = [at_fps(m) for m in motions]
    starts = [_window_starts(m.n_frames, int(window), int(stride)) for m in motions]
    return windows_from_starts(motions, starts, rest_joints=rest_joints, window=int(window), bodies=bodies)


def dropped_short(motions: Sequence[Motion], *, window: int = WINDOW) -> int:
    """How many of ``motions`` are shorter than ``window`` frames at 30 fps (no window from them)."""
    return sum(1 for m in motions if at_fps(m).n_frames < window)


def builtin_motions(n_clips: int, *, seed: int, n_frames: int = 300, split: str = "train",
                    rest_joints: np.ndarray | None = None, bodies: Sequence[np.ndarray] | None = None) -> list[Motion]:
    """``n_clips`` procedural clips of ``split`` only, the 12 families in turn (clip k is family k mod 12),
    planned on ``rest_joints (24, 3)`` (default: Anny's mid body): the same parameters on another body give
    that body's steps (the gait scales with its stature). With ``bodies`` (a list of ``(24, 3)``
    skeletons), clip k is planned on ``bodies[k % len(bodies)]`` instead.

    Clip k's parameters come from ``np.random.default_rng([seed, k, a])`` for attempts a = 0, 1, …,
    kept at the first attempt whose clip falls in ``split`` (20 % of parameter sets are ``test``).
    About 30 clips/s of 300 frames on one idle core here, 6/s with the two cores shared by several
    busy processes (``tests/test_prior_data.py`` prints the rate); a rich progress bar shows on stderr above 200 clips.
    """
    from hcm.motion.procedural import FAMILIES, sample

    if split not in SPLITS:
        raise HCMInputError(f"split: expected one of {SPLITS}, got {split!r}")
    if int(n_clips) != n_clips or n_clips < 0:
        raise HCMInputError(f"n_clips: expected an integer >= 0, got {n_clips!r}")
    if int(n_frames) != n_frames or n_frames < 2:
        raise HCMInputError(f"n_frames: expected an integer >= 2, got {n_frames!r}")
    from rich.console import Console
    from rich.progress import Progress

    out: list[Motion] = []
    with Progress(console=Console(stderr=True), transient=True, disable=n_clips <= 200) as bar:
        task = bar.add_task(f"procedural {split} clips", total=int(n_clips))
        for k in range(int(n_clips)):
            family = FAMILIES[k % len(FAMILIES)]
            for a in range(10_000):
                m = sample(family, np.random.default_rng([int(seed), k, a]), n_frames=int(n_frames), fps=FPS,
                           rest_joints=rest_joints if not bodies else bodies[k % len(bodies)])
                if m.split == split:
                    out.append(m)
                    break
            else:  # pragma: no cover - a split share of 0.2 makes this astronomically unlikely
                raise RuntimeError(f"no {split} clip of {family} in 10000 draws")
            bar.advance(task)
    return out


def _load_npz_motion(path: Path) -> Motion:
    """An HCM ``motion.npz`` (its keys) or else an AMASS ``.npz``."""
    with np.load(path, allow_pickle=False) as data:
        keys = set(data.files)
    if set(MOTION_KEYS) <= keys:
        from hcm.motion.core import load_motion

        return load_motion(path)
    from hcm.motion.amass import load_amass

    return load_amass(path)


def folder_motions(path) -> list[Motion]:
    """Every motion under ``path`` (recursively, sorted by path), at 30 fps.

    ``.npz``: an HCM ``motion.npz`` or an AMASS file; ``.amc``: a CMU clip with its subject's ``.asf``
    beside it; ``.bvh``: a BVH clip. Each motion keeps its own split (by id): pass them through
    :func:`motion_windows` with ``split="train"`` only after keeping the train ones.

    Raises:
        HCMInputError: ``path`` is not a folder, holds no motion file, or an ``.amc`` has no ``.asf``.
    """
    from hcm.motion.bvh import load_bvh
    from hcm.motion.cmu import find_asf, load_cmu

    root = Path(path)
    if not root.is_dir():
        raise HCMInputError(f"{root}: not a folder of motions (.npz, .amc + .asf, .bvh)")
    files = sorted(p for p in root.rglob("*") if p.is_file() and p.suffix.lower() in (".npz", ".amc", ".bvh"))
    if not files:
        raise HCMInputError(f"{root}: no motion files (.npz, .amc with its .asf, .bvh) found")
    out = []
    for f in files:
        ext = f.suffix.lower()
        if ext == ".npz":
            m = _load_npz_motion(f)
        elif ext == ".amc":
            asf = find_asf(f)
            if asf is None:
                raise HCMInputError(f"{f}: a CMU .amc clip needs its subject's .asf beside it")
            m = load_cmu(f, asf)
        else:
            m = load_bvh(f)
        out.append(at_fps(m))
    return out


_MID_REST: np.ndarray | None = None


def mid_rest_joints() -> np.ndarray:
    """``(24, 3)`` rest skeleton of Anny at ``hcm.body.MID_PHENOTYPE`` (computed once per process)."""
    global _MID_REST
    if _MID_REST is None:
        from hcm.body import MID_PHENOTYPE, get_body_model

        rest = np.asarray(get_body_model("anny").rest_joints(MID_PHENOTYPE), dtype=np.float64)
        _MID_REST = rest.reshape(NUM_JOINTS, 3).copy()
    return _MID_REST.copy()


def data_version(windows: WindowSet) -> str:
    """``sha256`` (hex) over the tensors' shapes and bytes and the ids: the same windows, the same hash."""
    h = hashlib.sha256()
    # The optional fields enter only when set, so windows without them hash as they always did.
    for name, t in windows.tensors().items():
        t = t.detach().to("cpu", torch.float32).contiguous()
        h.update(f"{name}{tuple(t.shape)}".encode())
        h.update(t.numpy().tobytes())
    h.update("\n".join(windows.ids).encode("utf-8"))
    return h.hexdigest()
