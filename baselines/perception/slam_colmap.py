"""A real SLAM on the rendered frames: COLMAP (``pycolmap``) SIFT features (on locally contrast-normalised
frames), sequential matching and COLMAP's global mapper (or its incremental one), with the dataset's
per-frame intrinsics held fixed and features on people masked out with the tracker's boxes.

The boundary conventions live here and nowhere else:

- COLMAP's pixel origin is the corner of the top-left pixel (its centre is (0.5, 0.5)); docs/conventions.md
  puts pixel centres at integers. Principal points go in with +0.5 and observations come out with -0.5.
- COLMAP's world is arbitrary in scale, orientation and origin. The result is re-expressed in the
  first camera's frame (docs/formats.md: ``x_slam = R_cw[0] x + t_cw[0]``) and, by default, in the unit a
  monocular SLAM sets (:func:`monocular_unit`: the first frames' scene depth is 1).

A sequence COLMAP builds no model of raises :class:`ColmapFailed`: structure from motion needs
parallax, which a panning or static camera (a fixed centre) does not give. Frames COLMAP does not
register (in the largest model), and those whose pose jumps off the path (:func:`jumping_frames`), get a
pose interpolated between the nearest registered frames (slerp of the orientation, linear in the
centre; held before the first and after the last) and ``registered[t] = False``. COLMAP's results vary
from run to run even with its seed set and one thread (RANSAC, the mapper's choices), so the
observations it gives are not byte-repeatable.
"""

from __future__ import annotations

import shutil
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from hcm.camera import CameraTrajectory
from hcm.errors import HCMInputError
from hcm.io.observations import Slam


class ColmapFailed(RuntimeError):
    """COLMAP built no model of a sequence (no parallax: a panning or static camera; or too little texture)."""


#: COLMAP's pixel centre offset relative to docs/conventions.md's.
COLMAP_PIXEL_OFFSET = 0.5


def to_colmap_pixels(uv: np.ndarray) -> np.ndarray:
    """docs/conventions.md pixel coordinates ``(..., 2)`` (centres at integers) → COLMAP's (centres at +0.5)."""
    return np.asarray(uv, dtype=np.float64) + COLMAP_PIXEL_OFFSET


def from_colmap_pixels(xy: np.ndarray) -> np.ndarray:
    """COLMAP pixel coordinates ``(..., 2)`` → docs/conventions.md's."""
    return np.asarray(xy, dtype=np.float64) - COLMAP_PIXEL_OFFSET


#: The mappers :class:`ColmapOptions` can name.
MAPPERS = ("incremental", "global")


@dataclass(frozen=True)
class ColmapOptions:
    """The COLMAP settings ``hcm-perceive --slam colmap`` uses (recorded in ``meta.json``).

    ``contrast_sigma_px`` and ``peak_threshold`` (below SIFT's default 0.0067) are there because the
    renders' textures are low in contrast (a wall's texture spans a few grey levels), so SIFT finds few
    features on them and the mapper settles on a different wrong model from run to run
    (docs/perception.md). ``init_min_tri_angle`` is relaxed from 16° because a handheld or tracking
    camera moves a metre or so in a short clip, a few degrees of parallax on a scene 5 m away.
    """

    #: Standard deviation (px) of the Gaussian window of the local contrast normalisation applied to
    #: the frames before SIFT (:func:`local_contrast`); 0 gives COLMAP the frames as rendered.
    contrast_sigma_px: float = 8.0
    #: Grey levels added to the local standard deviation in that normalisation (against noise).
    contrast_eps: float = 4.0
    peak_threshold: float = 0.002
    max_num_features: int = 4096
    overlap: int = 10
    #: COLMAP's watermark test (a pure 2D shift of the matches near the image border within 4 px) marks
    #: every pair of adjacent video frames a watermark, since they move less than that; their matches
    #: then carry no epipolar geometry. Rendered frames have no watermark: off (docs/perception.md).
    detect_watermark: bool = False
    #: ``incremental`` (COLMAP's incremental mapper) or ``global`` (its global mapper, GLOMAP: rotation
    #: averaging, then global positioning and bundle adjustment).
    mapper: str = "global"
    init_min_tri_angle: float = 4.0
    init_min_num_inliers: int = 50
    #: Pixels added around every person box in the feature mask.
    box_margin_px: float = 4.0
    #: Incremental mapping is run again (another seed) while its largest model registers fewer than
    #: this share of the frames, at most ``mapping_attempts`` times; the best model is kept.
    min_registered_share: float = 0.9
    mapping_attempts: int = 3
    #: The best model must register at least this share of the frames to be the sequence's camera path;
    #: otherwise the sequence has no SLAM (:class:`ColmapFailed`). A panning camera's 3-frame model of
    #: 40 frames would leave 37 poses held from those 3, a camera that is not one.
    min_model_share: float = 0.5
    #: A registered frame whose centre lies more than this share of the scene depth (the median depth of
    #: the model's point observations) off the line between its kept neighbours is a pose COLMAP got
    #: wrong (:func:`jumping_frames`) and is not registered. Good COLMAP paths lie 0.3-3.5% of the depth
    #: off that line (docs/perception.md; ``benchmarks/colmap_slam.py`` prints it); the 300-frame pan of
    #: docs/rendering.md had one frame 29.6 scene depths away and a 37-frame run at a second centre.
    max_jump_depth: float = 0.05
    #: The model's unit is set as monocular SLAM sets it (DROID-SLAM's 8 warm-up keyframes, DPVO): the
    #: median depth of the point observations in the first ``unit_frames`` registered frames is 1, the
    #: convention the simulated SLAM models (:func:`monocular_unit`); 0 keeps COLMAP's own unit.
    unit_frames: int = 8
    num_threads: int = -1
    seed: int = 0

    def __post_init__(self) -> None:
        if self.mapper not in MAPPERS:
            raise HCMInputError(f"ColmapOptions.mapper: expected one of {', '.join(MAPPERS)}, got {self.mapper!r}")

    def to_dict(self) -> dict:
        return asdict(self)


def person_mask(width: int, height: int, boxes: np.ndarray, *, margin_px: float) -> np.ndarray:
    """COLMAP feature mask ``(H, W)`` uint8: 0 (no features) inside any of ``boxes (N, 4)``
    (x0, y0, x1, y1, pixel edges) grown by ``margin_px``, 255 elsewhere."""
    mask = np.full((height, width), 255, dtype=np.uint8)
    for x0, y0, x1, y1 in np.asarray(boxes, dtype=np.float64).reshape(-1, 4):
        if not np.all(np.isfinite([x0, y0, x1, y1])):
            continue
        c0 = int(np.clip(np.floor(x0 + 0.5 - margin_px), 0, width))
        c1 = int(np.clip(np.ceil(x1 + 0.5 + margin_px), 0, width))
        r0 = int(np.clip(np.floor(y0 + 0.5 - margin_px), 0, height))
        r1 = int(np.clip(np.ceil(y1 + 0.5 + margin_px), 0, height))
        mask[r0:r1, c0:c1] = 0
    return mask


def local_contrast(gray: np.ndarray, *, sigma_px: float, eps: float = 4.0) -> np.ndarray:
    """Local contrast normalisation of a grey frame: ``z = (I - μ) / (σ + eps)``, with μ and σ the
    Gaussian-weighted (``sigma_px``) local mean and standard deviation, mapped to ``128 + 40 z`` and
    clipped to 8 bits.

    It brings a texture of a few grey levels (a dark wall) to the contrast SIFT needs, whatever its
    brightness; ``eps`` (grey levels) keeps flat regions and 8-bit quantisation from turning into
    noise (with 1 grey level the arc clip of docs/perception.md did worse than with none). People are normalised too (the feature mask keeps their features out); a variant that
    skipped the masked pixels, so that a person leaves no halo on the scene, did worse in our trials
    (docs/perception.md).

    Args:
        gray: ``(H, W)`` grey levels in [0, 255].
        sigma_px: the window's standard deviation in pixels.

    Returns:
        ``(H, W)`` uint8.
    """
    from scipy.ndimage import gaussian_filter

    gray = np.asarray(gray, dtype=np.float64)
    if gray.ndim != 2:
        raise ValueError(f"local_contrast: expected a (H, W) grey frame, got shape {gray.shape}")
    mu = gaussian_filter(gray, sigma_px)
    sd = np.sqrt(gaussian_filter((gray - mu) ** 2, sigma_px))
    z = (gray - mu) / (sd + eps)
    return np.clip(np.rint(128.0 + 40.0 * z), 0, 255).astype(np.uint8)


def fill_unregistered(R_wc: np.ndarray, C: np.ndarray, registered: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Poses of unregistered frames from their registered neighbours.

    Args:
        R_wc: ``(T, 3, 3)`` camera-to-world rotations, valid where ``registered``.
        C: ``(T, 3)`` camera centres, valid where ``registered``.
        registered: ``(T,)`` bool, at least one True.

    Returns:
        ``R_wc (T, 3, 3)`` and ``C (T, 3)``: slerp / linear between registered frames, held before the
        first and after the last; registered frames unchanged.
    """
    reg = np.flatnonzero(registered)
    if len(reg) == 0:
        raise ValueError("fill_unregistered: no registered frame")
    T = len(registered)
    t = np.clip(np.arange(T, dtype=np.float64), reg[0], reg[-1])
    R_out, C_out = np.array(R_wc, dtype=np.float64), np.array(C, dtype=np.float64)
    missing = ~np.asarray(registered, dtype=bool)
    if not missing.any():
        return R_out, C_out
    if len(reg) == 1:
        R_out[missing], C_out[missing] = R_wc[reg[0]], C[reg[0]]
        return R_out, C_out
    slerp = Slerp(reg.astype(np.float64), Rotation.from_matrix(R_wc[reg]))
    R_out[missing] = slerp(t[missing]).as_matrix()
    for k in range(3):
        C_out[missing, k] = np.interp(t[missing], reg, C[reg, k])
    return R_out, C_out


#: Centres within this share of the scene depth are one centre: a moving camera covers it within a frame
#: (a handheld walk about 1% of the scene depth a frame), a pan's or static camera's COLMAP centres
#: agree to 1e-5 of it.
FIXED_CENTRE_DEPTH = 1e-3


def jumping_frames(C: np.ndarray, registered: np.ndarray, scene_depth: float, *, max_jump_depth: float) -> np.ndarray:
    """Registered frames whose camera centre jumps off the path of the others.

    Two rules, both with the tolerance ``max_jump_depth * scene_depth``:

    1. **A fixed camera's model:** when more than half the registered frames share one centre (within
       ``FIXED_CENTRE_DEPTH * scene_depth`` of their median: COLMAP registered them with no baseline, as
       it does a pan or a static camera), frames farther than the tolerance from that centre, between
       two frames at it, are dropped: no camera leaves a place and comes back to it within a thousandth
       of the scene depth, but without a baseline the mapper can place a run of frames at a second,
       consistent centre and alternate between the two (the 300-frame pan of docs/rendering.md: 40
       frames 0.2 scene depths away), which the second rule alone would take for a move. A camera that
       stands still and then walks away keeps its walk.
    2. **Jumps off the path:** repeatedly drops the registered frame farthest from the line between its
       nearest kept neighbours (from the one neighbour at either end), until every kept frame lies within
       the tolerance of that line (:func:`offsets_from_path`). A single wrong frame (one of that pan's
       was 29.6 scene depths away; a dolly zoom's 0.07-0.11) is dropped, and its neighbours, half as far
       off the line, are kept.

    Args:
        C: ``(T, 3)`` camera centres, valid where ``registered``.
        registered: ``(T,)`` bool.
        scene_depth: the model's scale of distances (the median depth of its point observations), > 0.
        max_jump_depth: the tolerance as a share of ``scene_depth``.

    Returns:
        ``(T,)`` bool, True for the dropped frames (a subset of ``registered``).
    """
    C = np.asarray(C, dtype=np.float64)
    registered = np.asarray(registered, dtype=bool)
    if not (np.isfinite(scene_depth) and scene_depth > 0):
        raise ValueError(f"jumping_frames: expected a positive scene depth, got {scene_depth}")
    limit = max_jump_depth * scene_depth
    dropped = np.zeros(len(registered), dtype=bool)
    reg = np.flatnonzero(registered)
    if len(reg):
        off_centre = np.linalg.norm(C[reg] - np.median(C[reg], axis=0), axis=1)
        fixed = off_centre <= FIXED_CENTRE_DEPTH * scene_depth
        if np.count_nonzero(fixed) > len(reg) / 2:
            between = (reg > reg[fixed][0]) & (reg < reg[fixed][-1])
            dropped[reg[between & (off_centre > limit)]] = True
    kept = reg[~dropped[reg]]
    while len(kept) >= 3:
        off = offsets_from_path(C, kept, kept)
        worst = int(np.argmax(off))
        if off[worst] <= limit:
            break
        dropped[kept[worst]] = True
        kept = np.delete(kept, worst)
    return dropped


def _path_neighbours(kept: np.ndarray, frames: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each of ``frames``: the nearest ``kept`` frames before and after it (itself left out; the one
    neighbour at either end) and its share ``(len(frames), 1)`` of the way from the first to the second."""
    kept, frames = np.asarray(kept), np.asarray(frames)
    before = np.searchsorted(kept, frames, side="left") - 1
    after = np.searchsorted(kept, frames, side="right")
    prev = kept[np.where(before >= 0, before, np.minimum(after, len(kept) - 1))]
    nxt = kept[np.where(after < len(kept), after, np.maximum(before, 0))]
    w = np.where(nxt != prev, (frames - prev) / np.where(nxt != prev, nxt - prev, 1), 0.0)[:, None]
    return prev, nxt, w


def offsets_from_path(C: np.ndarray, kept: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """Distance ``(len(frames),)`` of each of ``frames``' centres from the line between the nearest
    ``kept`` frames before and after it (itself left out; the one neighbour at either end): what
    :func:`jumping_frames` holds against its tolerance.

    Args:
        C: ``(T, 3)`` camera centres.
        kept: sorted frame indices of the path, at least one other than any of ``frames``.
        frames: frame indices to measure.
    """
    prev, nxt, w = _path_neighbours(kept, frames)
    return np.linalg.norm(C[frames] - (C[prev] + w * (C[nxt] - C[prev])), axis=1)


def rotation_offsets_from_path(R_wc: np.ndarray, kept: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """Angle ``(len(frames),)`` in radians between each of ``frames``' orientation and the slerp between
    the nearest ``kept`` frames before and after it (as :func:`offsets_from_path` for the centres): how
    far a frame's rotation leaves the path of the others (docs/perception.md, "Rotations off the path").

    Args:
        R_wc: ``(T, 3, 3)`` camera-to-world rotations.
        kept: sorted frame indices of the path, at least one other than any of ``frames``.
        frames: frame indices to measure.
    """
    from hcm.geometry import axis_angle_to_matrix, matrix_to_axis_angle, rotation_angle

    prev, nxt, w = _path_neighbours(kept, frames)
    R_prev = R_wc[prev]
    step = matrix_to_axis_angle(np.einsum("nji,njk->nik", R_prev, R_wc[nxt]))  # R_prev^T R_next
    R_path = np.einsum("nij,njk->nik", R_prev, axis_angle_to_matrix(w * step))
    return rotation_angle(np.einsum("nji,njk->nik", R_path, R_wc[np.asarray(frames)]))


def check_model_share(n_registered: int, n_frames: int, min_share: float, *, where: Path | str,
                      after: str | None = None) -> None:
    """Raise :class:`ColmapFailed` unless COLMAP's best model (``n_registered`` of ``n_frames`` frames)
    registers at least ``min_share`` of the frames; 0 registered is "no model". ``after`` names what was
    dropped from the model before the count (said in the message)."""
    why = "no parallax, as with a panning or static camera, or too little texture"
    if n_registered == 0:
        raise ColmapFailed(f"COLMAP built no model of the {n_frames} frames in {where} ({why})")
    if n_registered < min_share * n_frames:
        counted = f" after {after}" if after else ""
        raise ColmapFailed(f"COLMAP built no model of the {n_frames} frames in {where}: its largest registers "
                           f"{n_registered}{counted}, under the {100 * min_share:.0f}% a camera path needs ({why})")


def _import_pycolmap():
    try:
        import pycolmap
    except ImportError as e:  # pragma: no cover - a dependency of the project
        raise HCMInputError(f"--slam colmap needs pycolmap (pip install pycolmap): {e}") from None
    return pycolmap


def _write_inputs(rgb_paths: Sequence[Path], boxes: Sequence[np.ndarray], work: Path, width: int, height: int,
                  options: ColmapOptions) -> tuple[Path, Path, list[str]]:
    from PIL import Image

    img_dir, mask_dir = work / "images", work / "masks"
    img_dir.mkdir(parents=True)
    mask_dir.mkdir()
    names = []
    for i, (src, b) in enumerate(zip(rgb_paths, boxes)):
        if not Path(src).is_file():
            raise HCMInputError(f"{src}: rendered frame {i} not found (--slam colmap runs on the RGB frames)")
        name = f"{i:06d}.png"
        mask = person_mask(width, height, b, margin_px=options.box_margin_px)
        if options.contrast_sigma_px > 0:
            gray = np.asarray(Image.open(src).convert("L"))
            if gray.shape != (height, width):
                raise HCMInputError(f"{src}: expected a {width}x{height} frame, got {gray.shape[1]}x{gray.shape[0]}")
            normalised = local_contrast(gray, sigma_px=options.contrast_sigma_px, eps=options.contrast_eps)
            Image.fromarray(normalised).save(img_dir / name)
        else:
            (img_dir / name).symlink_to(Path(src).resolve())
        Image.fromarray(mask).save(mask_dir / f"{name}.png")
        names.append(name)
    return img_dir, mask_dir, names


def _map(pycolmap, db_path: Path, img_dir: Path, out: Path, options: ColmapOptions, *, seed: int) -> dict:
    """COLMAP's models of the matched frames (``options.mapper``), the intrinsics held fixed."""
    pycolmap.set_random_seed(seed)
    if options.mapper == "global":
        mapping = pycolmap.GlobalPipelineOptions()
        mapping.random_seed = seed
        mapping.num_threads = options.num_threads
        ba = mapping.mapper.bundle_adjustment
        ba.refine_focal_length = ba.refine_principal_point = ba.refine_extra_params = False
        return pycolmap.global_mapping(db_path, img_dir, out, options=mapping)
    mapping = pycolmap.IncrementalPipelineOptions()
    mapping.random_seed = seed
    mapping.num_threads = options.num_threads
    # The intrinsics are known exactly: nothing of the camera is refined.
    mapping.ba_refine_focal_length = False
    mapping.ba_refine_principal_point = False
    mapping.ba_refine_extra_params = False
    mapping.mapper.abs_pose_refine_focal_length = False
    mapping.mapper.abs_pose_refine_extra_params = False
    mapping.mapper.init_min_tri_angle = options.init_min_tri_angle
    mapping.mapper.init_min_num_inliers = options.init_min_num_inliers
    return pycolmap.incremental_mapping(db_path, img_dir, out, options=mapping)


def _pinhole(K: np.ndarray) -> list[float]:
    cx, cy = to_colmap_pixels(K[:2, 2])
    return [float(K[0, 0]), float(K[1, 1]), float(cx), float(cy)]


def run_colmap(rgb_paths: Sequence[Path], K: np.ndarray, boxes: Sequence[np.ndarray], work_dir: Path, *,
               width: int, height: int, options: ColmapOptions = ColmapOptions()) -> tuple[Slam, dict]:
    """COLMAP SLAM of one sequence.

    Args:
        rgb_paths: the T rendered frames, in order.
        K: ``(T, 3, 3)`` per-frame intrinsics (docs/conventions.md), held fixed in COLMAP.
        boxes: per frame, ``(n_t, 4)`` person boxes whose pixels get no features.
        work_dir: scratch folder (created; removed first if it exists).
        width, height: frame size in pixels.

    Returns:
        The :class:`Slam` (first camera at the origin, COLMAP's scale, ``registered`` per frame) and a
        report for ``meta.json`` (registered frames, models, points, seconds per stage, options).
    """
    pycolmap = _import_pycolmap()
    T = len(rgb_paths)
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (T, 3, 3):
        raise HCMInputError(f"run_colmap: expected K of shape ({T}, 3, 3) for {T} frames, got {K.shape}")
    if len(boxes) != T:
        raise HCMInputError(f"run_colmap: expected person boxes for {T} frames, got {len(boxes)}")
    work = Path(work_dir)
    if work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True)
    img_dir, mask_dir, names = _write_inputs(rgb_paths, boxes, work, width, height, options)
    pycolmap.set_random_seed(int(options.seed))
    constant_K = bool(np.allclose(K, K[0], rtol=0.0, atol=1e-9))
    db_path = work / "database.db"
    reader = pycolmap.ImageReaderOptions(camera_model="PINHOLE", camera_params=",".join(map(repr, _pinhole(K[0]))),
                                         mask_path=str(mask_dir))
    extraction = pycolmap.FeatureExtractionOptions()
    extraction.num_threads = options.num_threads
    extraction.sift.peak_threshold = options.peak_threshold
    extraction.sift.max_num_features = options.max_num_features
    timings = {}
    t0 = time.perf_counter()
    mode = pycolmap.CameraMode.SINGLE if constant_K else pycolmap.CameraMode.PER_IMAGE
    pycolmap.extract_features(db_path, img_dir, image_names=names, camera_mode=mode, reader_options=reader,
                              extraction_options=extraction, device=pycolmap.Device.cpu)
    if not constant_K:  # a dolly zoom: every frame its own camera with its own focal length
        db = pycolmap.Database.open(db_path)
        for image in db.read_all_images():
            cam = db.read_camera(image.camera_id)
            cam.params = _pinhole(K[int(image.name[:6])])
            db.update_camera(cam)
        db.close()
    timings["features"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    pairing = pycolmap.SequentialPairingOptions()
    pairing.overlap = options.overlap
    pairing.loop_detection = False  # needs a vocabulary tree (a download); clips are short
    verification = pycolmap.TwoViewGeometryOptions()
    verification.detect_watermark = options.detect_watermark
    pycolmap.match_sequential(db_path, pairing_options=pairing, verification_options=verification,
                              device=pycolmap.Device.cpu)
    timings["matching"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    # The mapper's choices are random (RANSAC, the initial pair): a run that splits the clip into several
    # models is tried again with another seed, and the model registering most frames wins.
    best, tries = None, []
    for attempt in range(max(1, options.mapping_attempts)):
        models = _map(pycolmap, db_path, img_dir, work / f"sparse{attempt}", options, seed=int(options.seed) + attempt)
        tries.append({str(k): int(r.num_reg_images()) for k, r in models.items()})
        for rec in models.values():
            if best is None or rec.num_reg_images() > best.num_reg_images():
                best = rec
        if best is not None and best.num_reg_images() >= options.min_registered_share * T:
            break
    timings["mapping"] = time.perf_counter() - t0
    report = {"tool": f"pycolmap {pycolmap.__version__}", "options": options.to_dict(), "constant_intrinsics": constant_K,
              "models": tries[-1], "mapping_attempts": tries,
              "seconds": {k: round(v, 2) for k, v in timings.items()}}
    check_model_share(0 if best is None else int(best.num_reg_images()), T, options.min_model_share,
                      where=Path(rgb_paths[0]).parent)
    slam, jumped = drop_jumping_frames(_slam_from_reconstruction(best, T), max_jump_depth=options.max_jump_depth)
    report["jumping_frames"] = [int(f) for f in np.flatnonzero(jumped)]
    if options.unit_frames > 0:
        slam, report["unit_scale"] = monocular_unit(slam, frames=options.unit_frames)
    check_model_share(int(slam.registered.sum()), T, options.min_model_share, where=Path(rgb_paths[0]).parent,
                      after=f"dropping {int(jumped.sum())} frames whose pose jumps off the path")
    report["registered"] = int(slam.registered.sum())
    report["points"] = len(slam.points)
    return slam, report


def _observation_depths(slam: Slam) -> tuple[np.ndarray, np.ndarray]:
    """The frame ``(M,)`` and the camera-frame depth ``(M,)`` of each of ``slam``'s point observations."""
    traj = slam.trajectory
    f, p = slam.point_obs[:, 0].astype(int), slam.point_obs[:, 1].astype(int)
    return f, np.einsum("nij,nj->ni", traj.R_cw[f], slam.points[p])[:, 2] + traj.t_cw[f, 2]


def scene_depth(slam: Slam) -> float:
    """The median camera-frame depth of ``slam``'s point observations (its scale of distances); NaN
    without observations."""
    if len(slam.point_obs) == 0:
        return float("nan")
    return float(np.median(_observation_depths(slam)[1]))


def monocular_unit(slam: Slam, *, frames: int) -> tuple[Slam, float]:
    """``slam`` scaled about its origin so that the median depth of the point observations in its first
    ``frames`` registered frames is 1 (all its observations where those frames have none), the unit a
    monocular SLAM sets; and the factor applied (1.0 where there is no positive depth to set it by).
    Rotations, registration and every point's projection are unchanged.

    COLMAP's own unit is its mapper's choice (the first frames of GLOMAP's models of the default
    benchmark were 1.9 to 991 units deep, docs/perception.md), which the columns that cannot fit a scale
    (W-MPJPE, W-RJE; the ATE of a camera that does not travel) would carry.
    """
    f, depth = _observation_depths(slam)
    registered = np.ones(len(slam.R_wc), bool) if slam.registered is None else np.asarray(slam.registered, bool)
    first = np.isin(f, np.flatnonzero(registered)[:frames])
    unit = float(np.median(depth[first] if first.any() else depth)) if len(depth) else float("nan")
    if not (np.isfinite(unit) and unit > 0):
        return slam, 1.0
    k = 1.0 / unit
    return Slam(R_wc=slam.R_wc, t_wc=slam.t_wc * k, points=slam.points * k, point_obs=slam.point_obs,
                registered=slam.registered), k


def drop_jumping_frames(slam: Slam, *, max_jump_depth: float) -> tuple[Slam, np.ndarray]:
    """``slam`` without the frames :func:`jumping_frames` finds (its scene depth: :func:`scene_depth`).

    Returns:
        The :class:`Slam` with those frames not registered, their poses interpolated (as COLMAP's
        unregistered frames'), their point observations left out and, if frame 0 moved, re-expressed in
        the first camera's frame again; and the ``(T,)`` bool dropped frames.
    """
    traj = slam.trajectory
    registered = np.ones(len(traj.R_cw), dtype=bool) if slam.registered is None else np.asarray(slam.registered)
    depth = scene_depth(slam)
    if not (depth > 0):  # no observations, or a model behind its cameras: nothing to measure jumps by
        return slam, np.zeros(len(registered), dtype=bool)
    dropped = jumping_frames(traj.centers, registered, depth, max_jump_depth=max_jump_depth)
    if not dropped.any():
        return slam, dropped
    kept = registered & ~dropped
    filled = CameraTrajectory.from_camera_to_world(*fill_unregistered(traj.R_wc, traj.centers, kept))
    R0, t0 = filled.R_cw[0], filled.t_cw[0]
    point_obs = slam.point_obs[~dropped[slam.point_obs[:, 0].astype(int)]]
    return Slam.from_trajectory(filled.relative_to(0), slam.points @ R0.T + t0, point_obs, registered=kept), dropped


def _slam_from_reconstruction(rec, T: int) -> Slam:
    R_cw = np.tile(np.eye(3), (T, 1, 1))
    t_cw = np.zeros((T, 3))
    registered = np.zeros(T, dtype=bool)
    frame_of = {}
    for image_id, image in rec.images.items():
        if not image.has_pose:
            continue
        f = int(image.name[:6])
        pose = image.cam_from_world()
        R_cw[f] = pose.rotation.matrix()
        t_cw[f] = pose.translation
        registered[f] = True
        frame_of[image_id] = f
    colmap = CameraTrajectory.from_world_to_camera(R_cw, t_cw)
    filled = CameraTrajectory.from_camera_to_world(*fill_unregistered(colmap.R_wc, colmap.centers, registered))
    # Into the first camera's frame: x_slam = R0 x + t0, with (R0, t0) frame 0's (possibly filled) pose.
    R0, t0 = filled.R_cw[0], filled.t_cw[0]
    cameras = filled.relative_to(0)
    point_ids = sorted(rec.points3D)
    index = {pid: i for i, pid in enumerate(point_ids)}
    xyz = np.array([rec.points3D[pid].xyz for pid in point_ids], dtype=np.float64).reshape(-1, 3)
    points = xyz @ R0.T + t0
    obs = []
    for image_id, f in frame_of.items():
        for p2d in rec.images[image_id].points2D:
            if p2d.has_point3D():
                obs.append((f, index[p2d.point3D_id], *p2d.xy))
    point_obs = np.array(sorted(obs), dtype=np.float64).reshape(-1, 4)
    point_obs[:, 2:] = from_colmap_pixels(point_obs[:, 2:])
    return Slam.from_trajectory(cameras, points, point_obs, registered=registered)
