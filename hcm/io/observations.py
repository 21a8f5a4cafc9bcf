"""The observations format (DESIGN §6): what a method is given, ``OBS/seq_XXXXX/``.

    tracks.npz   track_ids (K,); per track k, keys "t{k}_": frames (Tk,), bbox (Tk,4),
                 keypoints_2d (Tk,24,3) (x, y, confidence), cam_global_orient (Tk,3),
                 body_pose (Tk,23,3), cam_transl (Tk,3), phenotype (Tk,6)
    slam.npz     R_wc (T,3,3), t_wc (T,3) camera-to-world, first camera at the origin, unknown scale;
                 points (N,3); point_obs (M,4): frame, point index, u, v;
                 registered (T,) bool, optional: False where a frame was interpolated
    meta.json    where each part came from
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hcm.conventions import NUM_BODY_JOINTS, NUM_JOINTS
from hcm.errors import FormatError
from hcm.io.atomic import write_json, write_npz
from hcm.io.validate import (
    check_array,
    check_boxes,
    check_frames,
    check_rotations,
    load_json,
    load_npz,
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
    """Camera-to-world ``R_wc (T,3,3)``, ``t_wc (T,3)`` up to scale; ``points (N,3)``; ``point_obs (M,4)``."""

    R_wc: np.ndarray
    t_wc: np.ndarray
    points: np.ndarray
    point_obs: np.ndarray
    registered: np.ndarray | None = None


@dataclass
class SequenceObservations:
    name: str
    tracks: list[ObservedTrack]
    slam: Slam | None
    meta: dict[str, Any] = field(default_factory=dict)


def write_observations(seq_dir: str | Path, obs: SequenceObservations) -> None:
    seq_dir = Path(seq_dir)
    seq_dir.mkdir(parents=True, exist_ok=True)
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


def read_observations(seq_dir: str | Path, *, n_frames: int | None = None) -> SequenceObservations:
    """Read one observation folder; ``n_frames`` (the dataset's) bounds frames and fixes the SLAM length."""
    seq_dir = Path(seq_dir)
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
    return SequenceObservations(name=seq_dir.name, tracks=tracks, slam=slam, meta=meta)
