"""The predictions format (docs/formats.md): what a method returns, one ``PRED/seq_XXXXX.npz`` a sequence.

    R_cw (T,3,3), t_cw (T,3)      optional: the estimated metric camera trajectory
    track_ids (K,)                ints
    t{k}_frames (Tk,), t{k}_bbox (Tk,4), t{k}_joints_world (Tk,24,3)
    t{k}_gt_person ()             optional: the ground-truth person this track follows
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hcm.camera import CameraTrajectory
from hcm.conventions import NUM_JOINTS
from hcm.errors import FormatError
from hcm.io.atomic import write_npz
from hcm.io.validate import check_array, check_boxes, check_frames, check_rotations, load_npz, require


@dataclass
class PredictedTrack:
    """One predicted person track: ``frames (Tk,)``, ``bbox (Tk, 4)``, ``joints_world (Tk, 24, 3)``."""

    track_id: int
    frames: np.ndarray
    bbox: np.ndarray
    joints_world: np.ndarray
    gt_person: int | None = None


@dataclass
class SequencePrediction:
    """A method's output for one sequence; the camera is ``None`` when the method gives none."""

    name: str
    tracks: list[PredictedTrack] = field(default_factory=list)
    R_cw: np.ndarray | None = None
    t_cw: np.ndarray | None = None

    @property
    def has_camera(self) -> bool:
        return self.R_cw is not None

    @property
    def camera(self) -> CameraTrajectory | None:
        """The predicted camera trajectory (no intrinsics) from ``R_cw``, ``t_cw``; ``None`` without one.
        Setting it (a trajectory, or ``None``) sets ``R_cw`` and ``t_cw``."""
        if self.R_cw is None:
            return None
        return CameraTrajectory.from_world_to_camera(self.R_cw, self.t_cw)

    @camera.setter
    def camera(self, trajectory: CameraTrajectory | None) -> None:
        if trajectory is None:
            self.R_cw = self.t_cw = None
        elif not isinstance(trajectory, CameraTrajectory):
            raise TypeError(f"SequencePrediction.camera: expected a CameraTrajectory or None, got {type(trajectory).__name__}")
        else:
            self.R_cw, self.t_cw = trajectory.R_cw, trajectory.t_cw


def write_prediction(path: str | Path, pred: SequencePrediction) -> None:
    """Write ``seq_XXXXX.npz`` atomically."""
    arrays: dict[str, np.ndarray] = {"track_ids": np.array([t.track_id for t in pred.tracks], dtype=np.int64)}
    if pred.has_camera:
        arrays["R_cw"] = np.asarray(pred.R_cw, dtype=np.float64)
        arrays["t_cw"] = np.asarray(pred.t_cw, dtype=np.float64)
    for t in pred.tracks:
        k = t.track_id
        arrays[f"t{k}_frames"] = np.asarray(t.frames, dtype=np.int64)
        arrays[f"t{k}_bbox"] = np.asarray(t.bbox, dtype=np.float64)
        arrays[f"t{k}_joints_world"] = np.asarray(t.joints_world, dtype=np.float64)
        if t.gt_person is not None:
            arrays[f"t{k}_gt_person"] = np.array(int(t.gt_person), dtype=np.int64)
    write_npz(path, arrays, compress=False)


def read_prediction(path: str | Path, *, n_frames: int | None = None, n_people: int | None = None) -> SequencePrediction:
    """Read and validate one prediction file.

    ``n_frames`` (the ground truth's) bounds frame indices and fixes the camera length;
    ``n_people`` bounds ``gt_person``.
    """
    path = Path(path)
    data = load_npz(path)
    ids = require(data, "track_ids", path)
    if ids.ndim != 1 or ids.dtype.kind not in "iu":
        raise FormatError(path, "track_ids", "a 1-D integer array (K,)", f"{ids.dtype} {ids.shape}")
    if len(set(ids.tolist())) != len(ids):
        raise FormatError(path, "track_ids", "unique track ids", "a repeated id")
    pred = SequencePrediction(name=path.stem)
    if ("R_cw" in data) != ("t_cw" in data):
        raise FormatError(path, "R_cw" if "R_cw" not in data else "t_cw", "present together with its pair", "missing")
    if "R_cw" in data:
        dims: dict[str, int] = {} if n_frames is None else {"T": n_frames}
        pred.R_cw = check_array(path, "R_cw", data["R_cw"], ("T", 3, 3), kind="f", dims=dims)
        pred.t_cw = check_array(path, "t_cw", data["t_cw"], ("T", 3), kind="f", dims=dims)
        check_rotations(path, "R_cw", pred.R_cw, tol=1e-4)
    known = {"track_ids", "R_cw", "t_cw"}
    for k in ids.tolist():
        dims = {}
        frames = check_frames(path, f"t{k}_frames", require(data, f"t{k}_frames", path), n_frames)
        dims["Tk"] = len(frames)
        bbox = check_array(path, f"t{k}_bbox", require(data, f"t{k}_bbox", path), ("Tk", 4), kind="f", dims=dims)
        check_boxes(path, f"t{k}_bbox", bbox)
        joints = check_array(path, f"t{k}_joints_world", require(data, f"t{k}_joints_world", path),
                             ("Tk", NUM_JOINTS, 3), kind="f", dims=dims)
        gt_person = None
        if f"t{k}_gt_person" in data:
            g = data[f"t{k}_gt_person"]
            if g.shape != () or g.dtype.kind not in "iu":
                raise FormatError(path, f"t{k}_gt_person", "an integer scalar", f"{g.dtype} {g.shape}")
            gt_person = int(g)
            if gt_person < 0 or (n_people is not None and gt_person >= n_people):
                raise FormatError(path, f"t{k}_gt_person", f"a person index in [0, {n_people})", str(gt_person))
        known |= {f"t{k}_frames", f"t{k}_bbox", f"t{k}_joints_world", f"t{k}_gt_person"}
        pred.tracks.append(PredictedTrack(int(k), frames, bbox, joints, gt_person))
    unknown = sorted(set(data) - known)
    if unknown:
        raise FormatError(path, unknown[0], "only the keys of the predictions format (docs/formats.md)",
                          "an unknown key")
    claimed = [t.gt_person for t in pred.tracks if t.gt_person is not None]
    if len(set(claimed)) != len(claimed):
        raise FormatError(path, "t*_gt_person", "each ground-truth person claimed by at most one track",
                          "two tracks with the same gt_person")
    return pred
