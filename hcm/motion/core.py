"""The ``Motion`` type: an SMPL-24 motion clip, and its file format ``motion.npz``.

A motion is what AMASS stores: root orientation, 23 local joint rotations (axis-angle,
world-aligned rest frames, SMPL semantics), root translation and a frame rate, plus per-joint
ground contacts. It carries no body shape: the same motion drives any body.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hcm.conventions import NUM_BODY_JOINTS, NUM_JOINTS
from hcm.errors import FormatError
from hcm.io.atomic import write_npz
from hcm.io.validate import load_npz

SPLITS = ("train", "test")
#: Share of motion ids that fall in the ``test`` split.
TEST_FRACTION = 0.2

MOTION_KEYS = ("id", "source", "split", "fps", "global_orient", "body_pose", "transl", "contacts")


def split_of(motion_id: str, *, test_fraction: float = TEST_FRACTION) -> str:
    """``train`` or ``test``, from a stable hash of the id (the same on every machine and run)."""
    digest = hashlib.sha256(motion_id.encode("utf-8")).digest()
    u = int.from_bytes(digest[:8], "big") / 2**64
    return "test" if u < test_fraction else "train"


@dataclass
class Motion:
    """One motion clip.

    Attributes:
        id: unique, stable identifier (e.g. ``cmu/02_01`` or ``builtin/walk_straight/17``).
        source: where it came from (``builtin``, ``cmu``, ``amass``, ``bvh``).
        split: ``train`` or ``test`` (defaults to :func:`split_of` of the id).
        fps: frames per second.
        global_orient: ``(T, 3)`` root orientation, axis-angle, world frame (+Z up).
        body_pose: ``(T, 23, 3)`` local rotations of joints 1..23, axis-angle.
        transl: ``(T, 3)`` root translation, metres (SMPL semantics: added to every joint).
        contacts: ``(T, 24)`` bool ground contacts per HCM-24 joint.
    """

    id: str
    source: str
    fps: float
    global_orient: np.ndarray
    body_pose: np.ndarray
    transl: np.ndarray
    contacts: np.ndarray | None = None
    split: str = field(default="")

    def __post_init__(self) -> None:
        if not self.split:
            self.split = split_of(self.id)
        self.global_orient = np.asarray(self.global_orient, dtype=np.float64)
        self.body_pose = np.asarray(self.body_pose, dtype=np.float64)
        self.transl = np.asarray(self.transl, dtype=np.float64)
        if self.contacts is None:
            self.contacts = np.zeros((len(self.global_orient), NUM_JOINTS), dtype=bool)
        self.contacts = np.asarray(self.contacts, dtype=bool)
        self.validate(f"<motion {self.id}>")

    @property
    def n_frames(self) -> int:
        return int(self.global_orient.shape[0])

    def validate(self, file: str | Path) -> None:
        """Raise :class:`FormatError` naming ``file`` and the key when anything is off."""
        T = self.global_orient.shape[0] if self.global_orient.ndim == 2 else -1
        expected = {
            "global_orient": (T, 3),
            "body_pose": (T, NUM_BODY_JOINTS, 3),
            "transl": (T, 3),
            "contacts": (T, NUM_JOINTS),
        }
        if T < 1:
            raise FormatError(file, "global_orient", "shape (T, 3) with T >= 1", str(self.global_orient.shape))
        for key, shape in expected.items():
            value = getattr(self, key)
            if value.shape != shape:
                raise FormatError(file, key, f"shape {shape}", str(value.shape))
            if value.dtype != bool and not np.all(np.isfinite(value)):
                raise FormatError(file, key, "finite values", f"{int(np.sum(~np.isfinite(value)))} NaN/inf entries")
        if not (np.isfinite(self.fps) and self.fps > 0):
            raise FormatError(file, "fps", "a positive frame rate", repr(self.fps))
        if self.split not in SPLITS:
            raise FormatError(file, "split", f"one of {SPLITS}", repr(self.split))

    def to_arrays(self) -> dict[str, np.ndarray]:
        return {
            "id": np.array(self.id),
            "source": np.array(self.source),
            "split": np.array(self.split),
            "fps": np.array(float(self.fps)),
            "global_orient": self.global_orient,
            "body_pose": self.body_pose,
            "transl": self.transl,
            "contacts": self.contacts,
        }


def save_motion(path: str | Path, motion: Motion, **extra: np.ndarray) -> None:
    """Write ``motion.npz`` (the keys of :data:`MOTION_KEYS`, plus ``extra`` arrays) atomically."""
    clash = set(extra) & set(MOTION_KEYS)
    if clash:
        raise ValueError(f"extra keys {sorted(clash)} clash with the motion keys")
    write_npz(path, {**motion.to_arrays(), **extra})


def load_motion(path: str | Path) -> Motion:
    """Read and validate ``motion.npz``."""
    path = Path(path)
    data = load_npz(path)
    missing = [k for k in MOTION_KEYS if k not in data]
    if missing:
        raise FormatError(path, missing[0], "present (motion.npz keys: " + ", ".join(MOTION_KEYS) + ")", "missing")
    for key in ("id", "source", "split"):
        if data[key].shape != () or data[key].dtype.kind != "U":
            raise FormatError(path, key, "a string", f"{data[key].dtype} {data[key].shape}")
    if data["fps"].shape != () or data["fps"].dtype.kind not in "iuf":
        raise FormatError(path, "fps", "one number", f"{data['fps'].dtype} {data['fps'].shape}")
    for key in ("global_orient", "body_pose", "transl"):
        if data[key].dtype.kind not in "iuf":
            raise FormatError(path, key, "dtype float", str(data[key].dtype))
    motion = Motion.__new__(Motion)
    motion.id = str(data["id"])
    motion.source = str(data["source"])
    motion.split = str(data["split"])
    motion.fps = float(data["fps"])
    motion.global_orient = data["global_orient"].astype(np.float64)
    motion.body_pose = data["body_pose"].astype(np.float64)
    motion.transl = data["transl"].astype(np.float64)
    motion.contacts = data["contacts"]
    if motion.contacts.dtype != bool:
        raise FormatError(path, "contacts", "dtype bool", str(motion.contacts.dtype))
    motion.validate(path)
    return motion
