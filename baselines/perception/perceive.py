"""``perceive_dataset``: the simulated observations (docs/formats.md) of every sequence of a dataset.

Random streams: ``np.random.default_rng([seed, sequence index, stream, person])`` with one stream per
detector, so a change in one simulated detector leaves the others' noise as it was.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

from baselines.perception.bodies import simulate_bodies
from baselines.perception.keypoints import simulate_keypoints
from baselines.perception.noise import NoisePreset, get_preset
from baselines.perception.slam_colmap import ColmapFailed, ColmapOptions, run_colmap
from baselines.perception.slam_sim import ground_plane, people_cover, scene_distance, simulate_slam
from baselines.perception.tracks import assign_tracks
from hcm.errors import FormatError, HCMInputError, seed_problem
from hcm.io.dataset import Dataset, SequenceGT
from hcm.io.frames import RGB_DIR, frame_path
from hcm.io.observations import (
    ObservedTrack,
    SequenceObservations,
    Slam,
    write_observations,
    write_observations_record,
)
from hcm.io.validate import check_out_folder

STREAM_KEYPOINTS, STREAM_BODIES, STREAM_TRACKS, STREAM_SLAM, STREAM_BOXES = 1, 2, 3, 4, 5
SLAM_MODES = ("simulated", "colmap")


def colmap_source(options: ColmapOptions) -> str:
    """``meta.json``'s ``slam.source`` line for COLMAP run with ``options`` (its mapper and unit named)."""
    mapper = "global mapping (GLOMAP)" if options.mapper == "global" else f"{options.mapper} mapping"
    unit = (f"unit: the first {options.unit_frames} registered frames' scene depth" if options.unit_frames > 0
            else "COLMAP's own scale")
    return (f"COLMAP (pycolmap): SIFT, sequential matching, {mapper}; intrinsics fixed; features on people "
            f"masked with the track boxes; {unit}"
            + ("; frames locally contrast-normalised before SIFT" if options.contrast_sigma_px > 0 else ""))


def _rng(seed: int, index: int, stream: int, person: int = 0) -> np.random.Generator:
    return np.random.default_rng([int(seed), int(index), stream, person])


def _surface(seq_dir: Path | None):
    """The static scene for SLAM points: the sequence's ``scene_static.npz`` (terrain and obstacles, read
    without the generator or a user scene's file); in a dataset from before that file, spec.json's scene
    rebuilt through ``generator.spec`` (noted as such); else the ground plane."""
    from hcm.io.scene import STATIC_SCENE_FILE, read_static_scene

    if seq_dir is not None and (seq_dir / STATIC_SCENE_FILE).is_file():
        return (scene_distance(read_static_scene(seq_dir / STATIC_SCENE_FILE)),
                f"{STATIC_SCENE_FILE} scene (terrain and obstacles)")
    if seq_dir is None or not (seq_dir / "spec.json").is_file():
        return ground_plane, "ground plane z = 0 (no spec.json)"
    from generator.spec import read_spec, scene_from_dict

    spec = read_spec(seq_dir / "spec.json")
    return (scene_distance(scene_from_dict(spec.scene, search=spec.search, file=spec.file)),
            f"spec.json scene (terrain and obstacles; no {STATIC_SCENE_FILE}: a dataset made before it, "
            "rebuilt through generator.spec)")


def _colmap_slam(seq: SequenceGT, tracks: list[ObservedTrack], seq_dir: Path | None, work_dir: Path,
                 options: ColmapOptions) -> tuple[Slam, dict]:
    """COLMAP on the sequence's RGB frames, features masked with the (observed) track boxes."""
    if seq_dir is None:
        raise HCMInputError(f"{seq.name}: --slam colmap needs the sequence folder with its rgb/ frames")
    T = seq.n_frames
    per_frame: list[list[np.ndarray]] = [[] for _ in range(T)]
    for tr in tracks:
        for f, box in zip(tr.frames, tr.bbox):
            per_frame[int(f)].append(box)
    boxes = [np.asarray(b, dtype=np.float64).reshape(-1, 4) for b in per_frame]
    paths = [frame_path(seq_dir, RGB_DIR, t) for t in range(T)]
    return run_colmap(paths, seq.camera.K, boxes, work_dir, width=int(seq.meta["width"]),
                      height=int(seq.meta["height"]), options=options)


def sequence_index(seq: SequenceGT, meta_path: Path | str = "meta.json") -> int:
    """The index whose noise streams a sequence's observations are drawn from: its own (``meta.json``'s
    ``index``, else the number of its name, ``seq_00012`` → 12), never its place in the dataset's folder,
    so a dataset made or perceived in parts (``hcm-generate --only``) gets, sequence by sequence, the
    observations of the whole one."""
    index = seq.meta.get("index", int(seq.name.removeprefix("seq_")))
    if isinstance(index, bool) or not isinstance(index, int) or index < 0:
        raise FormatError(meta_path, "index", "the sequence's index, a whole number >= 0", repr(index))
    return index


def perceive_sequence(seq: SequenceGT, index: int, *, noise: str | NoisePreset = "paper", seed: int = 0,
                      seq_dir: Path | None = None, slam: str = "simulated", work_dir: Path | None = None,
                      colmap_options: ColmapOptions | None = None) -> SequenceObservations:
    """Observations of one ground-truth sequence (read with every person key): simulated detectors,
    and a simulated SLAM or COLMAP on the frames in ``seq_dir/rgb`` (scratch in ``work_dir``)."""
    from hcm.body import get_body_model

    preset = get_preset(noise)
    W, H, T = int(seq.meta["width"]), int(seq.meta["height"]), seq.n_frames
    cam = seq.camera
    body = get_body_model(seq.meta.get("body_model", "anny"))
    per_person = []
    for p in seq.people:
        f = p.frames
        kp = simulate_keypoints(_rng(seed, index, STREAM_KEYPOINTS, p.index), p.joints_2d, p.joint_visible, p.bbox,
                                p.visible_fraction, W, H, preset)
        rest_pelvis = body.rest_joints(p.phenotype)[0]
        bodies = simulate_bodies(_rng(seed, index, STREAM_BODIES, p.index), global_orient=p.global_orient,
                                 body_pose=p.body_pose, transl=p.transl, phenotype=p.phenotype,
                                 rest_pelvis=rest_pelvis, R_cw=cam.R_cw[f], t_cw=cam.t_cw[f],
                                 visible_fraction=p.visible_fraction, preset=preset)
        box_rng = _rng(seed, index, STREAM_BOXES, p.index)
        size = np.concatenate([p.bbox[:, 2:] - p.bbox[:, :2]] * 2, axis=1)
        box = p.bbox + preset.box_jitter_rel * size * box_rng.standard_normal(p.bbox.shape)
        box[:, [0, 2]] = np.clip(np.sort(box[:, [0, 2]], axis=1), -0.5, W - 0.5)
        box[:, [1, 3]] = np.clip(np.sort(box[:, [1, 3]], axis=1), -0.5, H - 0.5)
        per_person.append({"frames": f, "bbox": box, "keypoints_2d": kp, **bodies})
    assignment = assign_tracks(_rng(seed, index, STREAM_TRACKS), [p.frames for p in seq.people],
                               [p.bbox for p in seq.people], [p.visible_fraction for p in seq.people], T, preset)
    tracks = []
    for tid, rows in assignment:
        fields = {key: np.stack([per_person[p][key][r] for p, r in rows]) for key in per_person[0]}
        tracks.append(ObservedTrack(track_id=tid, **fields))
    if slam == "colmap":
        options = colmap_options or ColmapOptions(seed=int(seed))
        work = work_dir if work_dir is not None else Path(tempfile.mkdtemp(prefix="hcm-colmap-"))
        slam_meta = {"source": colmap_source(options), "options": options.to_dict()}
        try:
            slam_obs, report = _colmap_slam(seq, tracks, seq_dir, Path(work), options)
            slam_meta.update(report, unregistered_frames=[int(t) for t in np.flatnonzero(~slam_obs.registered)],
                             unregistered_poses="interpolated (slerp / linear), registered = false")
        except ColmapFailed as e:  # the other parts stand; slam.npz is not written
            slam_obs, slam_meta["failed"] = None, str(e)
        finally:
            shutil.rmtree(work, ignore_errors=True)
    else:
        surface, surface_note = _surface(seq_dir)
        cover = people_cover([p.bbox for p in seq.people], [p.frames for p in seq.people], T, W, H)
        slam_obs, _scale = simulate_slam(_rng(seed, index, STREAM_SLAM), cam, cover, W, H, preset, surface=surface)
        slam_meta = {"source": "simulated DROID-SLAM-like, unknown scale", "points_from": surface_note}
    meta = {"source": "simulated", "tool": "hcm-perceive", "noise": preset.name, "noise_params": preset.to_dict(),
            "seed": int(seed), "sequence_index": int(index), "body_model": seq.meta.get("body_model", "anny"),
            "intrinsics": "the dataset's camera.npz K, exact",
            "keypoints_2d": "simulated ViTPose-like (HCM-24, dropped joints: x = y = 0, confidence 0)",
            "bodies": "simulated HybrIK-like, camera frame", "tracks": "simulated ByteTrack-like",
            "slam": slam_meta}
    return SequenceObservations(name=seq.name, tracks=tracks, slam=slam_obs, meta=meta, K=cam.K.copy(),
                                image_size=(W, H))


def perceive_dataset(dataset: str | Path, out: str | Path, *, noise: str | NoisePreset = "paper", seed: int = 0,
                     slam: str = "simulated", sequences: list[str] | None = None,
                     progress: Callable[[str, SequenceObservations], None] | None = None,
                     colmap_options: ColmapOptions | None = None) -> list[str]:
    """Write ``OUT/seq_XXXXX/{intrinsics.npz, tracks.npz, slam.npz, meta.json}`` for every sequence and
    ``OUT/observations.json`` (the dataset's absolute path, its sequences, noise, seed, SLAM); return
    the names. ``progress(name, observations)`` is called after each sequence is written. With
    ``slam="colmap"`` a sequence COLMAP builds no model of gets no ``slam.npz``; ``meta.json``'s
    ``slam.failed`` says why. ``colmap_options`` default to ``ColmapOptions(seed=seed)``."""
    if slam not in SLAM_MODES:
        raise HCMInputError(f"--slam: expected one of {SLAM_MODES}, got {slam!r}")
    preset = get_preset(noise)
    if (bad := seed_problem(seed)) is not None:
        raise HCMInputError(bad)
    ds = Dataset(dataset)
    names = ds.sequence_names if sequences is None else ds.known(list(sequences))  # refused before a write
    out = check_out_folder(out, "the observations")
    write_observations_record(out, {"dataset": str(ds.root.resolve()), "dataset_sequences": ds.sequence_names,
                                    "noise": preset.name, "noise_params": preset.to_dict(), "seed": int(seed),
                                    "slam": slam})
    for stale in out.glob(".colmap-*"):  # scratch of a run that was killed
        shutil.rmtree(stale, ignore_errors=True)
    for name in names:
        seq = ds.sequence(name)  # refuses a name the dataset does not have
        index = sequence_index(seq, ds.root / name / "meta.json")
        obs = perceive_sequence(seq, index, noise=noise, seed=seed, seq_dir=ds.root / name, slam=slam,
                                work_dir=out / f".colmap-{name}-{os.getpid()}", colmap_options=colmap_options)
        write_observations(out / name, obs)
        if progress is not None:
            progress(name, obs)
    return names
