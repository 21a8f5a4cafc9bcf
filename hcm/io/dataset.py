"""The dataset format written by ``hcm-generate`` (docs/formats.md): readers, writers, validation.

    DATASET/index.json
    DATASET/seq_XXXXX/{meta.json, camera.npz, people.npz, camera_tum.txt, ...}

Readers check every array's shape, dtype and finiteness and the consistency between files
(the camera covers ``meta.n_frames`` frames; people's frames lie inside it; the people in
``people.npz`` are those of ``meta.json``). Writers go through :mod:`hcm.io.atomic`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hcm.camera import CameraTrajectory
from hcm.conventions import NUM_BODY_JOINTS, NUM_COCO_KEYPOINTS, NUM_JOINTS
from hcm.errors import FormatError, HCMInputError
from hcm.io.atomic import write_json, write_npz
from hcm.io.tum import write_tum
from hcm.io.validate import (
    check_array,
    check_boxes,
    check_frames,
    check_intrinsics,
    check_rotations,
    check_sequence_name,
    load_json,
    load_npz,
    missing_folder,
    require,
)

SCHEMA_VERSION = "hcm-dataset/1"

#: people.npz, per person: key → (shape, dtype kind). "Ti" is the person's number of frames.
PERSON_SCHEMA: dict[str, tuple[tuple[int | str, ...], str]] = {
    "frames": (("Ti",), "i"),
    "phenotype": ((6,), "f"),
    "global_orient": (("Ti", 3), "f"),
    "body_pose": (("Ti", NUM_BODY_JOINTS, 3), "f"),
    "transl": (("Ti", 3), "f"),
    "joints_world": (("Ti", NUM_JOINTS, 3), "f"),
    "joints_2d": (("Ti", NUM_JOINTS, 2), "f"),
    "joint_visible": (("Ti", NUM_JOINTS), "b"),
    "bbox": (("Ti", 4), "f"),
    "bbox_full": (("Ti", 4), "f"),
    "visible_fraction": (("Ti",), "f"),
    "keypoints_coco_2d": (("Ti", NUM_COCO_KEYPOINTS, 2), "f"),
    "contacts": (("Ti", NUM_JOINTS), "b"),
}

#: 2D keys that hold NaN for a point behind the camera (it has no pixel; it is never visible).
BEHIND_CAMERA_NAN = ("joints_2d", "keypoints_coco_2d")

#: meta.json keys every sequence must have, with the type expected.
META_REQUIRED: dict[str, type | tuple[type, ...]] = {
    "seed": int,
    "scene": str,
    "camera": dict,
    "fps": (int, float),
    "n_frames": int,
    "width": int,
    "height": int,
    "people": list,
}


#: The dataset's per-frame camera: a :class:`hcm.camera.CameraTrajectory` with ``K (T, 3, 3)``,
#: world-to-camera ``R_cw (T, 3, 3)``, ``t_cw (T, 3)`` (``SequenceGT`` requires ``K``). The name stays
#: for the code that builds and reads dataset cameras.
CameraTrack = CameraTrajectory


@dataclass
class PersonGT:
    """Ground truth of one person; arrays as in :data:`PERSON_SCHEMA`, over ``frames``.

    A reader asked for fewer keys leaves the others ``None``.
    """

    index: int
    frames: np.ndarray
    phenotype: np.ndarray | None = None
    global_orient: np.ndarray | None = None
    body_pose: np.ndarray | None = None
    transl: np.ndarray | None = None
    joints_world: np.ndarray | None = None
    joints_2d: np.ndarray | None = None
    joint_visible: np.ndarray | None = None
    bbox: np.ndarray | None = None
    bbox_full: np.ndarray | None = None
    visible_fraction: np.ndarray | None = None
    keypoints_coco_2d: np.ndarray | None = None
    contacts: np.ndarray | None = None

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: getattr(self, k) for k in PERSON_SCHEMA}


@dataclass
class SequenceGT:
    """One sequence's ground truth: ``meta.json`` as a dict, the camera and the people."""

    name: str
    meta: dict[str, Any]
    camera: CameraTrack
    people: list[PersonGT] = field(default_factory=list)

    def __post_init__(self) -> None:
        if not isinstance(self.camera, CameraTrajectory) or self.camera.K is None:
            raise HCMInputError(f"{self.name}: a dataset sequence's camera must be a CameraTrajectory with "
                                f"per-frame intrinsics K, got {type(self.camera).__name__}"
                                + (" without K" if isinstance(self.camera, CameraTrajectory) else ""))

    @property
    def n_frames(self) -> int:
        return int(self.meta["n_frames"])

    @property
    def fps(self) -> float:
        return float(self.meta["fps"])


def _check_meta(file: Path, meta: Any) -> dict[str, Any]:
    if not isinstance(meta, dict):
        raise FormatError(file, None, "a JSON object", type(meta).__name__)
    for key, typ in META_REQUIRED.items():
        value = require(meta, key, file)
        if not isinstance(value, typ) or isinstance(value, bool):
            names = typ.__name__ if isinstance(typ, type) else " or ".join(t.__name__ for t in typ)
            raise FormatError(file, key, names, type(value).__name__)
    for key in ("n_frames", "width", "height"):
        if meta[key] <= 0:
            raise FormatError(file, key, "a positive integer", str(meta[key]))
    if not meta["fps"] > 0:
        raise FormatError(file, "fps", "a positive frame rate", str(meta["fps"]))
    heuristic = meta["camera"].get("heuristic")
    if not isinstance(heuristic, str):
        raise FormatError(file, "camera.heuristic", "a string naming the camera heuristic", repr(heuristic))
    for i, person in enumerate(meta["people"]):
        if not isinstance(person, dict) or "id" not in person:
            raise FormatError(file, f"people[{i}]", "an object with at least an 'id'", repr(person)[:60])
    return meta


def read_camera(path: str | Path, n_frames: int | None = None) -> CameraTrack:
    """Read and validate ``camera.npz`` (``K``, ``R_cw``, ``t_cw``, float64, ``T = n_frames``)."""
    path = Path(path)
    data = load_npz(path)
    dims: dict[str, int] = {} if n_frames is None else {"T": n_frames}
    K = check_array(path, "K", require(data, "K", path), ("T", 3, 3), kind="f", dims=dims)
    R = check_array(path, "R_cw", require(data, "R_cw", path), ("T", 3, 3), kind="f", dims=dims)
    t = check_array(path, "t_cw", require(data, "t_cw", path), ("T", 3), kind="f", dims=dims)
    check_intrinsics(path, "K", K)
    check_rotations(path, "R_cw", R)
    return CameraTrajectory(K=K, R_cw=R, t_cw=t)


def read_people(path: str | Path, n_people: int, n_frames: int, *,
                keys: tuple[str, ...] | None = None) -> list[PersonGT]:
    """Read and validate ``people.npz`` holding persons ``p0_ … p{n_people-1}_``.

    ``keys`` limits reading (and checking) to those per-person arrays (``frames`` always
    included); the others are ``None`` in the result. ``None`` reads everything.
    """
    path = Path(path)
    wanted = tuple(PERSON_SCHEMA) if keys is None else ("frames", *[k for k in keys if k != "frames"])
    unknown = set(wanted) - set(PERSON_SCHEMA)
    if unknown:
        raise ValueError(f"unknown people.npz keys {sorted(unknown)}")
    data = load_npz(path, keys=lambda k: k.split("_", 1)[-1] in wanted)
    people = []
    for i in range(n_people):
        dims: dict[str, int] = {}
        values: dict[str, np.ndarray | None] = dict.fromkeys(PERSON_SCHEMA)
        for key in wanted:
            shape, kind = PERSON_SCHEMA[key]
            full = f"p{i}_{key}"
            values[key] = check_array(path, full, require(data, full, path), shape, kind=kind, dims=dims,
                                      finite=key not in BEHIND_CAMERA_NAN)
        for key in (k for k in BEHIND_CAMERA_NAN if k in wanted):
            bad = ~np.isfinite(values[key]).all(axis=-1)
            if key == "joints_2d" and "joint_visible" in wanted and np.any(bad & values["joint_visible"]):
                raise FormatError(path, f"p{i}_{key}", "finite pixels wherever joint_visible is True",
                                  "NaN/inf at a visible joint")
            if np.any(np.isinf(values[key])):
                raise FormatError(path, f"p{i}_{key}", "finite pixels or NaN (behind the camera)", "inf")
        values["frames"] = check_frames(path, f"p{i}_frames", values["frames"], n_frames)
        for key in ("bbox", "bbox_full"):
            if key in wanted:
                check_boxes(path, f"p{i}_{key}", values[key])
        vf = values["visible_fraction"]
        if vf is not None and np.any((vf < 0) | (vf > 1)):
            raise FormatError(path, f"p{i}_visible_fraction", "values in [0, 1]", f"[{vf.min():.3g}, {vf.max():.3g}]")
        people.append(PersonGT(index=i, **values))
    extra = sorted({k.split("_", 1)[0] for k in data.all_keys} - {f"p{i}" for i in range(n_people)})
    if extra:
        raise FormatError(path, extra[0] + "_*", f"only the {n_people} people of meta.json", "an extra person")
    return people


def read_sequence(seq_dir: str | Path, *, person_keys: tuple[str, ...] | None = None) -> SequenceGT:
    """Read one sequence folder and check its files against each other.

    ``person_keys`` limits which per-person arrays are read (see :func:`read_people`).
    """
    seq_dir = Path(seq_dir)
    if not seq_dir.is_dir():
        raise FormatError(seq_dir, None, "a sequence folder", missing_folder(seq_dir))
    meta_path = seq_dir / "meta.json"
    meta = _check_meta(meta_path, load_json(meta_path))
    camera = read_camera(seq_dir / "camera.npz", meta["n_frames"])
    people = read_people(seq_dir / "people.npz", len(meta["people"]), meta["n_frames"], keys=person_keys)
    return SequenceGT(name=seq_dir.name, meta=meta, camera=camera, people=people)


def write_sequence(seq_dir: str | Path, seq: SequenceGT) -> None:
    """Write ``meta.json``, ``camera.npz``, ``people.npz`` and ``camera_tum.txt`` of one sequence."""
    seq_dir = Path(seq_dir)
    seq_dir.mkdir(parents=True, exist_ok=True)
    cam = seq.camera
    write_npz(seq_dir / "camera.npz", compress=False, arrays={"K": cam.K.astype(np.float64), "R_cw": cam.R_cw.astype(np.float64),
                                       "t_cw": cam.t_cw.astype(np.float64)})
    arrays: dict[str, np.ndarray] = {}
    for i, person in enumerate(seq.people):
        for key, (_, kind) in PERSON_SCHEMA.items():
            value = np.asarray(getattr(person, key))
            dtype = {"f": np.float64, "i": np.int64, "b": bool}[kind]
            arrays[f"p{i}_{key}"] = value.astype(dtype)
    # Uncompressed: float64 motion barely compresses, and reading stays a copy (evaluation speed).
    write_npz(seq_dir / "people.npz", arrays, compress=False)
    write_tum(seq_dir / "camera_tum.txt", cam.R_cw, cam.t_cw, fps=seq.fps)
    write_json(seq_dir / "meta.json", seq.meta)


def read_index(root: str | Path) -> dict[str, Any]:
    """Read and validate ``index.json`` of a dataset."""
    root = Path(root)
    path = root / "index.json"
    index = load_json(path)
    if not isinstance(index, dict):
        raise FormatError(path, None, "a JSON object", type(index).__name__)
    version = require(index, "schema_version", path)
    if version != SCHEMA_VERSION:
        raise FormatError(path, "schema_version", repr(SCHEMA_VERSION), repr(version))
    seqs = require(index, "sequences", path)
    if not isinstance(seqs, list) or not all(isinstance(s, dict) and isinstance(s.get("name"), str) for s in seqs):
        raise FormatError(path, "sequences", "a list of objects with a 'name'", repr(seqs)[:60])
    names = [check_sequence_name(s["name"], path, "sequences") for s in seqs]
    if len(set(names)) != len(names):
        raise FormatError(path, "sequences", "unique sequence names", "a repeated name")
    return index


def write_index(root: str | Path, *, sequences: list[dict[str, Any]], generator: dict[str, Any],
                splits: dict[str, list[str]] | None = None) -> None:
    """Write ``index.json``: schema version, generator (name, version, config), sequences, splits."""
    names = [s["name"] for s in sequences]
    write_json(Path(root) / "index.json", {
        "schema_version": SCHEMA_VERSION,
        "generator": generator,
        "sequences": sequences,
        "splits": splits if splits is not None else {"test": names},
    })


class Dataset:
    """A dataset folder: the index is read at once, sequences on demand."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        if not self.root.is_dir():
            raise FormatError(self.root, None, "a dataset folder with index.json", missing_folder(self.root))
        self.index = read_index(self.root)

    @property
    def sequence_names(self) -> list[str]:
        return [s["name"] for s in self.index["sequences"]]

    def known(self, names: list[str]) -> list[str]:
        """``names`` if the index lists every one, else a :class:`FormatError` naming the first it lacks
        (for a command to refuse its ``--sequences`` before it writes anything)."""
        for name in names:
            if name not in self.sequence_names:
                raise FormatError(self.root / "index.json", "sequences", f"a sequence named {name!r}", "none")
        return names

    def sequence(self, name: str, *, person_keys: tuple[str, ...] | None = None) -> SequenceGT:
        self.known([name])
        return read_sequence(self.root / name, person_keys=person_keys)
