"""The observations format (docs/formats.md): what a method is given, ``OBS/seq_XXXXX/``.

    intrinsics.npz  K (T,3,3) float64: the per-frame intrinsics a method is given (the dataset's);
                    image_size (2,) int64: (width, height) in pixels. T is the sequence's length.
    tracks.npz   track_ids (K,); per track k, keys "t{k}_": frames (Tk,), bbox (Tk,4),
                 keypoints_2d (Tk,24,3) (x, y, confidence), cam_global_orient (Tk,3),
                 body_pose (Tk,23,3), cam_transl (Tk,3), phenotype (Tk,6)
    slam.npz     R_wc (T,3,3), t_wc (T,3) camera-to-world, first camera at the origin, unknown scale;
                 points (N,3); point_obs (M,4): frame, point index, u, v;
                 registered (T,) bool, optional: False where a frame was interpolated
    meta.json    where each part came from; "body_model" (the dataset's, e.g. "anny")

A method reads nothing else: never the dataset (its ``camera.npz`` holds the true poses).
``OBS/observations.json`` (``hcm-perceive``'s record of the whole folder: the dataset, noise,
seed, SLAM) is read by :func:`read_observations_record`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hcm.camera import CameraTrajectory
from hcm.conventions import NUM_BODY_JOINTS, NUM_JOINTS
from hcm.errors import FormatError
from hcm.io.atomic import write_json, write_npz
from hcm.io.validate import (
    check_array,
    check_boxes,
    check_frames,
    check_intrinsics,
    check_rotations,
    load_json,
    load_npz,
    missing_folder,
    require,
)

#: tracks.npz, per track: key → (shape, dtype kind).
TRACK_SCHEMA: dict[str, tuple[tuple[int | str, ...], str]] = {
    "frames": (("Tk",), "i"),
    "bbox": (("Tk", 4), "f"),
    "keypoints_2d": (("Tk", NUM_JOINTS, 3), "f"),
    "cam_global_orient": (("Tk", 3), "f"),
    "body_pose": (("Tk", NUM_BODY_JOINTS, 3), "f"),
    "cam_transl": (("Tk", 3), "f"),
    "phenotype": (("Tk", 6), "f"),
}


@dataclass
class ObservedTrack:
    track_id: int
    frames: np.ndarray
    bbox: np.ndarray
    keypoints_2d: np.ndarray
    cam_global_orient: np.ndarray
    body_pose: np.ndarray
    cam_transl: np.ndarray
    phenotype: np.ndarray


@dataclass
class Slam:
    """Camera-to-world ``R_wc (T,3,3)``, ``t_wc (T,3)`` up to scale (the keys of slam.npz); ``points (N,3)``;
    ``point_obs (M,4)``. :attr:`trajectory` is the same cameras as a :class:`~hcm.camera.CameraTrajectory`."""

    R_wc: np.ndarray
    t_wc: np.ndarray
    points: np.ndarray
    point_obs: np.ndarray
    registered: np.ndarray | None = None

    @property
    def trajectory(self) -> CameraTrajectory:
        """The SLAM cameras (no intrinsics); its ``R_wc``, ``t_wc`` are this object's arrays."""
        return CameraTrajectory.from_camera_to_world(self.R_wc, self.t_wc)

    @classmethod
    def from_trajectory(cls, trajectory: CameraTrajectory, points: np.ndarray, point_obs: np.ndarray,
                        registered: np.ndarray | None = None) -> Slam:
        """A SLAM result whose cameras are ``trajectory`` (stored camera-to-world, as slam.npz keeps them)."""
        return cls(R_wc=trajectory.R_wc, t_wc=trajectory.t_wc, points=points, point_obs=point_obs,
                   registered=registered)


@dataclass
class SequenceObservations:
    """One sequence's observations; ``K (T,3,3)`` and ``image_size`` (width, height) are ``None`` for
    observations written without ``intrinsics.npz``."""

    name: str
    tracks: list[ObservedTrack]
    slam: Slam | None
    meta: dict[str, Any] = field(default_factory=dict)
    K: np.ndarray | None = None
    image_size: tuple[int, int] | None = None

    @property
    def n_frames(self) -> int | None:
        """The sequence's number of frames (``len(K)``); ``None`` without intrinsics."""
        return None if self.K is None else int(len(self.K))


#: ``OBS/observations.json``: the record ``hcm-perceive`` writes beside the sequence folders.
RECORD_FILE = "observations.json"
RECORD_FORMAT = "hcm-observations"
RECORD_VERSION = 1


def write_observations(seq_dir: str | Path, obs: SequenceObservations) -> None:
    """Write ``intrinsics.npz`` (when ``obs.K`` is set), ``tracks.npz``, ``slam.npz`` (when ``obs.slam`` is
    set) and ``meta.json``; a file the observations do not have is removed (an earlier run's would not
    belong to these)."""
    seq_dir = Path(seq_dir)
    seq_dir.mkdir(parents=True, exist_ok=True)
    if obs.K is not None:
        if obs.image_size is None:
            raise ValueError(f"write_observations({seq_dir}): K is set but image_size (width, height) is not")
        write_npz(seq_dir / "intrinsics.npz", {"K": np.asarray(obs.K, dtype=np.float64),
                                               "image_size": np.asarray(obs.image_size, dtype=np.int64)})
    else:
        (seq_dir / "intrinsics.npz").unlink(missing_ok=True)
    arrays: dict[str, np.ndarray] = {"track_ids": np.array([t.track_id for t in obs.tracks], dtype=np.int64)}
    for t in obs.tracks:
        for key, (_, kind) in TRACK_SCHEMA.items():
            arrays[f"t{t.track_id}_{key}"] = np.asarray(getattr(t, key), dtype=np.int64 if kind == "i" else np.float64)
    write_npz(seq_dir / "tracks.npz", arrays)
    if obs.slam is not None:
        s = obs.slam
        slam = {"R_wc": s.R_wc, "t_wc": s.t_wc, "points": s.points, "point_obs": s.point_obs}
        if s.registered is not None:
            slam["registered"] = np.asarray(s.registered, dtype=bool)
        write_npz(seq_dir / "slam.npz", {k: np.asarray(v) for k, v in slam.items()})
    else:  # an earlier run's cameras would not belong to these observations
        (seq_dir / "slam.npz").unlink(missing_ok=True)
    write_json(seq_dir / "meta.json", obs.meta)


def read_intrinsics(path: str | Path, n_frames: int | None = None) -> tuple[np.ndarray, tuple[int, int]]:
    """Read and validate ``intrinsics.npz``: ``K (T,3,3)`` pinhole (``T = n_frames`` when given) and
    ``image_size (2,)`` positive integers (width, height)."""
    path = Path(path)
    data = load_npz(path)
    dims: dict[str, int] = {} if n_frames is None else {"T": n_frames}
    K = check_array(path, "K", require(data, "K", path), ("T", 3, 3), kind="f", dims=dims)
    check_intrinsics(path, "K", K)
    size = check_array(path, "image_size", require(data, "image_size", path), (2,), kind="i", dims={})
    if np.any(size <= 0):
        raise FormatError(path, "image_size", "(width, height) > 0 in pixels", str(size.tolist()))
    unknown = sorted(set(data) - {"K", "image_size"})
    if unknown:
        raise FormatError(path, unknown[0], "only the keys K and image_size", "an unknown key")
    return K, (int(size[0]), int(size[1]))


def read_observations(seq_dir: str | Path, *, n_frames: int | None = None) -> SequenceObservations:
    """Read one observation folder.

    The sequence length ``T`` is ``n_frames`` when given (the dataset's), else ``len(K)`` of
    ``intrinsics.npz``; it bounds the track frames and fixes the lengths of ``K`` and the SLAM.
    Without ``intrinsics.npz`` (observations of an older ``hcm-perceive``) ``K`` is ``None``.
    """
    seq_dir = Path(seq_dir)
    if not seq_dir.is_dir():
        raise FormatError(seq_dir, None, "an observations folder (tracks.npz, slam.npz, meta.json)", missing_folder(seq_dir))
    K = image_size = None
    if (seq_dir / "intrinsics.npz").exists():
        K, image_size = read_intrinsics(seq_dir / "intrinsics.npz", n_frames)
        n_frames = len(K)
    path = seq_dir / "tracks.npz"
    data = load_npz(path)
    ids = require(data, "track_ids", path)
    if ids.ndim != 1 or ids.dtype.kind not in "iu" or len(set(ids.tolist())) != len(ids):
        raise FormatError(path, "track_ids", "a 1-D array of unique integer ids", f"{ids.dtype} {ids.shape}")
    tracks = []
    for k in ids.tolist():
        dims: dict[str, int] = {}
        values = {key: check_array(path, f"t{k}_{key}", require(data, f"t{k}_{key}", path), shape, kind=kind, dims=dims)
                  for key, (shape, kind) in TRACK_SCHEMA.items()}
        values["frames"] = check_frames(path, f"t{k}_frames", values["frames"], n_frames)
        check_boxes(path, f"t{k}_bbox", values["bbox"])
        tracks.append(ObservedTrack(track_id=int(k), **values))
    slam = None
    slam_path = seq_dir / "slam.npz"
    if slam_path.exists():
        s = load_npz(slam_path)
        dims = {} if n_frames is None else {"T": n_frames}
        R = check_array(slam_path, "R_wc", require(s, "R_wc", slam_path), ("T", 3, 3), kind="f", dims=dims)
        t = check_array(slam_path, "t_wc", require(s, "t_wc", slam_path), ("T", 3), kind="f", dims=dims)
        check_rotations(slam_path, "R_wc", R, tol=1e-4)
        pts = check_array(slam_path, "points", require(s, "points", slam_path), ("N", 3), kind="f", dims=dims)
        obs = check_array(slam_path, "point_obs", require(s, "point_obs", slam_path), ("M", 4), kind="f", dims=dims)
        if obs.size:
            f, p = obs[:, 0], obs[:, 1]
            if np.any(f != np.round(f)) or np.any(f < 0) or np.any(f >= dims["T"]):
                raise FormatError(slam_path, "point_obs", f"integer frames in [0, {dims['T']}) in column 0", "others")
            if np.any(p != np.round(p)) or np.any(p < 0) or np.any(p >= dims["N"]):
                raise FormatError(slam_path, "point_obs", f"point indices in [0, {dims['N']}) in column 1", "others")
        registered = None
        if "registered" in s:
            registered = check_array(slam_path, "registered", s["registered"], ("T",), kind="b", dims=dims)
        slam = Slam(R_wc=R, t_wc=t, points=pts, point_obs=obs, registered=registered)
    meta_path = seq_dir / "meta.json"
    meta = load_json(meta_path) if meta_path.exists() else {}
    if not isinstance(meta, dict):
        raise FormatError(meta_path, None, "a JSON object", type(meta).__name__)
    return SequenceObservations(name=seq_dir.name, tracks=tracks, slam=slam, meta=meta, K=K, image_size=image_size)


def write_observations_record(obs_root: str | Path, record: dict[str, Any]) -> None:
    """Write ``OBS/observations.json`` with ``format`` and ``version`` added."""
    write_json(Path(obs_root) / RECORD_FILE, {"format": RECORD_FORMAT, "version": RECORD_VERSION, **record})


def read_observations_record(obs_root: str | Path) -> dict[str, Any] | None:
    """``OBS/observations.json`` checked (format, version, ``dataset`` a string or null); ``None`` when the
    folder has none (observations from elsewhere than ``hcm-perceive``)."""
    path = Path(obs_root) / RECORD_FILE
    if not path.exists():
        return None
    record = load_json(path)
    if not isinstance(record, dict):
        raise FormatError(path, None, "a JSON object", type(record).__name__)
    if record.get("format") != RECORD_FORMAT:
        raise FormatError(path, "format", repr(RECORD_FORMAT), repr(record.get("format")))
    if record.get("version") != RECORD_VERSION:
        raise FormatError(path, "version", str(RECORD_VERSION), repr(record.get("version")))
    if not isinstance(record.get("dataset"), (str, type(None))):
        raise FormatError(path, "dataset", "the dataset folder (a string) or null", repr(record.get("dataset")))
    return record
