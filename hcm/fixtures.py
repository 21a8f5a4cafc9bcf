"""Tiny datasets and predictions in the real file formats, for tests, the demo and benchmarks.

These are *fixtures*, not the benchmark: a rigid stick-figure skeleton walking with sinusoidal
limb swing, filmed by an analytic camera. Everything is a pure function of an explicit
``numpy.random.Generator``. The generator (``hcm-generate``) makes the real data.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hcm.conventions import COCO17_KEYPOINT_NAMES, FPS, HCM24_JOINT_NAMES, NUM_BODY_JOINTS, principal_point_unshifted
from hcm.camera import CameraTrajectory
from hcm.geometry import axis_angle_to_matrix, look_at_R_cw
from hcm.io.dataset import CameraTrack, PersonGT, SequenceGT, write_index, write_sequence
from hcm.io.predictions import PredictedTrack, SequencePrediction, write_prediction
from hcm.kinematics import forward_kinematics

#: A stick-figure T-pose, built x forward / y left and turned to the body convention of hcm.body
#: (facing -Y, left at +X, +Z up, pelvis at the origin) — for fixtures only.
_STICK_X_FORWARD = np.array([
    [0.00, 0.00, 0.95], [0.00, 0.09, 0.88], [0.00, -0.09, 0.88], [0.00, 0.00, 1.05],
    [0.00, 0.09, 0.50], [0.00, -0.09, 0.50], [0.00, 0.00, 1.18], [0.00, 0.09, 0.08],
    [0.00, -0.09, 0.08], [0.00, 0.00, 1.24], [0.12, 0.09, 0.02], [0.12, -0.09, 0.02],
    [0.00, 0.00, 1.45], [0.00, 0.07, 1.38], [0.00, -0.07, 1.38], [0.02, 0.00, 1.60],
    [0.00, 0.18, 1.40], [0.00, -0.18, 1.40], [0.00, 0.45, 1.40], [0.00, -0.45, 1.40],
    [0.00, 0.70, 1.40], [0.00, -0.70, 1.40], [0.00, 0.79, 1.40], [0.00, -0.79, 1.40],
]) - np.array([0.0, 0.0, 0.95])
FIXTURE_REST_JOINTS = np.stack([_STICK_X_FORWARD[:, 1], -_STICK_X_FORWARD[:, 0], _STICK_X_FORWARD[:, 2]], axis=-1)

# COCO-17 from HCM-24 for the stick figure: the five face points at the head, limbs at their joints.
_J = {n: i for i, n in enumerate(HCM24_JOINT_NAMES)}
_COCO_FROM_HCM = [_J["head"] if name in ("nose", "left_eye", "right_eye", "left_ear", "right_ear") else _J[name]
                  for name in COCO17_KEYPOINT_NAMES]


def walking_person(rng: np.random.Generator, n_frames: int, *, start: np.ndarray, heading: float,
                   speed: float) -> dict[str, np.ndarray]:
    """SMPL-24 parameters and joints ``(T, 24, 3)`` of the stick figure walking along ``heading``."""
    t = np.arange(n_frames) / FPS
    phase = 2 * np.pi * rng.uniform(0.8, 1.1) * t + rng.uniform(0, 2 * np.pi)
    pose = np.zeros((n_frames, NUM_BODY_JOINTS, 3))
    swing = rng.uniform(0.3, 0.5)
    # Hips swing about the body's lateral (x) axis in antiphase; knees bend; shoulders counter-swing.
    pose[:, _J["left_hip"] - 1, 0] = swing * np.sin(phase)
    pose[:, _J["right_hip"] - 1, 0] = -swing * np.sin(phase)
    pose[:, _J["left_knee"] - 1, 0] = 0.4 * np.clip(np.sin(phase + 1.0), 0, None)
    pose[:, _J["right_knee"] - 1, 0] = 0.4 * np.clip(-np.sin(phase + 1.0), 0, None)
    pose[:, _J["left_shoulder"] - 1, 2] = -0.3 * np.sin(phase)
    pose[:, _J["right_shoulder"] - 1, 2] = 0.3 * np.sin(phase)
    yaw = heading + 0.05 * np.sin(0.3 * t)
    global_orient = np.stack([np.zeros_like(yaw), np.zeros_like(yaw), yaw], axis=-1)
    direction = np.stack([np.sin(yaw), -np.cos(yaw), np.zeros_like(yaw)], axis=-1)  # R_z(yaw) @ (0, -1, 0)
    transl = start + np.cumsum(direction * speed / FPS, axis=0) - direction[0] * speed / FPS
    transl[:, 2] += 0.95
    transl[:, 2] += 0.01 * np.sin(2 * phase)
    joints, _ = forward_kinematics(FIXTURE_REST_JOINTS, axis_angle_to_matrix(global_orient),
                                   axis_angle_to_matrix(pose), transl)
    return {"global_orient": global_orient, "body_pose": pose, "transl": transl, "joints_world": joints}


def orbit_camera(rng: np.random.Generator, n_frames: int, target: np.ndarray, width: int, height: int,
                 *, static: bool = False, spread: float = 0.0) -> CameraTrack:
    """A camera arcing around ``target (T, 3)`` (or standing still, looking at its mean) with a
    slowly changing focal length, ``spread`` metres farther than it would for one person."""
    angle0 = rng.uniform(0, 2 * np.pi)
    radius = rng.uniform(5.0, 7.0) + spread
    rate = 0.0 if static else rng.uniform(0.2, 0.5) / FPS
    angles = angle0 + rate * np.arange(n_frames)
    if static:
        target = np.broadcast_to(target.mean(axis=0), target.shape)
    eye = np.stack([target[:, 0] + radius * np.cos(angles), target[:, 1] + radius * np.sin(angles),
                    np.full(n_frames, rng.uniform(1.4, 1.9))], axis=-1)
    R_cw = look_at_R_cw(eye, target)
    f0 = width * rng.uniform(0.9, 1.2)
    f = f0 * (1.0 if static else 1.0 + 0.1 * np.sin(np.linspace(0, np.pi, n_frames)))
    cx, cy = principal_point_unshifted(width, height)
    K = np.zeros((n_frames, 3, 3))
    K[:, 0, 0], K[:, 1, 1], K[:, 0, 2], K[:, 1, 2], K[:, 2, 2] = f, f, cx, cy, 1.0
    return CameraTrack.from_centers(R_cw, eye, K=K)


def _boxes(uv: np.ndarray, width: int, height: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Full and visible boxes and the visible fraction; a person wholly behind the camera gets
    empty boxes at (0, 0) and fraction 0."""
    behind = np.all(np.isnan(uv[..., 0]), axis=1)
    safe = np.where(behind[:, None, None], 0.0, uv)
    lo, hi = np.nanmin(safe, axis=1), np.nanmax(safe, axis=1)
    pad = 0.1 * (hi - lo)
    full = np.concatenate([lo - pad, hi + pad], axis=-1)
    vis = full.copy()
    vis[:, [0, 2]] = np.clip(vis[:, [0, 2]], -0.5, width - 0.5)
    vis[:, [1, 3]] = np.clip(vis[:, [1, 3]], -0.5, height - 0.5)
    area_full = (full[:, 2] - full[:, 0]) * (full[:, 3] - full[:, 1])
    area_vis = (vis[:, 2] - vis[:, 0]) * (vis[:, 3] - vis[:, 1])
    frac = np.where(area_full > 0, area_vis / np.maximum(area_full, 1e-9), 0.0)
    return vis, full, np.clip(frac, 0.0, 1.0)


def make_sequence(rng: np.random.Generator, name: str, *, n_frames: int = 30, n_people: int = 2,
                  width: int = 160, height: int = 90, heuristic: str = "arc") -> SequenceGT:
    """One fixture sequence with ``n_people`` walkers, filmed by an arcing (or ``static``) camera."""
    people_params = []
    for i in range(n_people):
        start = np.array([rng.uniform(-1.5, 1.5), 1.2 * i + rng.uniform(-0.2, 0.2), 0.0])
        people_params.append(walking_person(rng, n_frames, start=start, heading=rng.uniform(-0.1, 0.1),
                                            speed=rng.uniform(0.8, 1.5)))
    centroid = np.mean([p["joints_world"][:, 0] for p in people_params], axis=0)  # (T, 3)
    spread = max(float(np.max(np.linalg.norm(p["joints_world"][:, 0] - centroid, axis=-1))) for p in people_params)
    camera = orbit_camera(rng, n_frames, centroid, width, height, static=heuristic == "static", spread=2 * spread)
    people, meta_people = [], []
    for i, p in enumerate(people_params):
        first = int(rng.integers(0, max(1, n_frames // 10)))
        frames = np.arange(first, n_frames)
        sel = {k: v[frames] for k, v in p.items()}
        uv, z = camera[frames].project(sel["joints_world"])
        inside = (uv[..., 0] >= -0.5) & (uv[..., 0] <= width - 0.5) & (uv[..., 1] >= -0.5) & (uv[..., 1] <= height - 0.5)
        bbox, bbox_full, frac = _boxes(uv, width, height)
        foot_z = sel["joints_world"][..., 2]
        contacts = np.zeros((len(frames), 24), dtype=bool)
        for j in (7, 8, 10, 11):
            contacts[:, j] = foot_z[:, j] < foot_z[:, j].min() + 0.03
        phenotype = rng.uniform(0.2, 0.8, size=6)
        people.append(PersonGT(index=i, frames=frames, phenotype=phenotype, joints_2d=uv,
                               joint_visible=inside & (z > 0), bbox=bbox, bbox_full=bbox_full, visible_fraction=frac,
                               keypoints_coco_2d=uv[:, _COCO_FROM_HCM], contacts=contacts, **sel))
        meta_people.append({"id": i, "motion_id": f"fixture/walk/{i}", "motion_source": "fixture",
                            "phenotype": phenotype.round(6).tolist(), "look": {}})
    meta = {"seed": int(rng.integers(2**31)), "scene": "fixture", "fps": FPS, "n_frames": n_frames,
            "width": width, "height": height, "people": meta_people,
            "camera": {"heuristic": heuristic, "params": {}}}
    return SequenceGT(name=name, meta=meta, camera=camera, people=people)


def make_dataset(root: str | Path, rng: np.random.Generator, *, n_sequences: int = 3, n_frames: int = 30,
                 n_people: int | tuple[int, int] = 2, width: int = 160, height: int = 90,
                 heuristics: tuple[str, ...] = ("arc", "static", "arc")) -> list[SequenceGT]:
    """Write a fixture dataset to ``root`` and return its sequences."""
    root = Path(root)
    seqs = []
    for s in range(n_sequences):
        k = n_people if isinstance(n_people, int) else int(rng.integers(n_people[0], n_people[1] + 1))
        seq = make_sequence(rng, f"seq_{s:05d}", n_frames=n_frames, n_people=k, width=width, height=height,
                            heuristic=heuristics[s % len(heuristics)])
        write_sequence(root / seq.name, seq)
        seqs.append(seq)
    write_index(root, sequences=[{"name": q.name, "n_frames": q.n_frames, "n_people": len(q.people),
                                  "camera": q.meta["camera"]["heuristic"]} for q in seqs],
                generator={"name": "hcm.fixtures", "version": "0", "config": {"n_sequences": n_sequences}})
    return seqs


def similarity_camera(R_cw: np.ndarray, t_cw: np.ndarray, s: float, R: np.ndarray,
                      t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Extrinsics of the same cameras after the world is mapped by ``x ↦ s R x + t``
    (:meth:`hcm.camera.CameraTrajectory.apply_similarity` on bare arrays)."""
    moved = CameraTrajectory.from_world_to_camera(R_cw, t_cw).apply_similarity(s, R, t)
    return moved.R_cw, moved.t_cw


def make_prediction(seq: SequenceGT, rng: np.random.Generator, *, joint_noise: float = 0.0,
                    camera_noise: float = 0.0, similarity: tuple[float, np.ndarray, np.ndarray] | None = None,
                    with_camera: bool = True, with_gt_person: bool = False) -> SequencePrediction:
    """A prediction from the ground truth: optional Gaussian noise (m) and a global similarity."""
    s, R, t = similarity if similarity is not None else (1.0, np.eye(3), np.zeros(3))
    pred = SequencePrediction(name=seq.name)
    for i, person in enumerate(seq.people):
        joints = person.joints_world + joint_noise * rng.standard_normal(person.joints_world.shape)
        joints = s * joints @ R.T + t
        pred.tracks.append(PredictedTrack(track_id=10 + i, frames=person.frames.copy(), bbox=person.bbox.copy(),
                                          joints_world=joints, gt_person=i if with_gt_person else None))
    if with_camera:
        camera = seq.camera
        if camera_noise:
            C = camera.centers + camera_noise * rng.standard_normal((seq.n_frames, 3))
            camera = CameraTrajectory.from_centers(camera.R_cw, C)
        pred.camera = camera.apply_similarity(s, R, t)
    return pred


def write_predictions(pred_dir: str | Path, preds: list[SequencePrediction]) -> None:
    for p in preds:
        write_prediction(Path(pred_dir) / f"{p.name}.npz", p)


__all__ = ["FIXTURE_REST_JOINTS", "make_dataset", "make_prediction", "make_sequence", "similarity_camera",
           "walking_person", "orbit_camera", "write_predictions"]
