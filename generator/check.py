"""``hcm-check``: validate a generated dataset against its format and against its own pixels.

Each check is a named :class:`Figure` with a threshold (docs/check.md gives the definitions).
Input the checks cannot start from (no index.json, a sequence whose ground truth ``read_sequence``
rejects, an unreadable ``scene_static.npz``) raises :class:`hcm.errors.FormatError` (exit 2); a file
the checks examine that is missing *or* cannot be decoded (frames, ``scene.usdc``, ``spec.json``) is
a failed ``format`` check (exit 1), like any other figure that fails (docs/check.md, "Exit status").
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hcm.errors import FormatError, HCMInputError
from hcm.io.dataset import Dataset, SequenceGT, read_sequence
from hcm.io.frames import DEPTH_DIR, MASK_DIR, RGB_DIR, frame_path, read_depth_exr, read_mask_png
from hcm.io.scene import STATIC_SCENE_FILE, read_static_scene
from hcm.io.validate import load_json

#: The visible surface may lie this far (m) in front of a visible joint: the body's thickness.
BODY_TOLERANCE = 0.25
MIN_OWN_MASK_SHARE = 0.98
MIN_DEPTH_AGREE_SHARE = 0.98
MAX_FLOATING_SHARE = 0.02
MIN_LABEL_AGREEMENT = 0.999
MAX_BBOX_ERROR = 1e-6  # px
MAX_JOINTS_2D_ERROR = 1e-6  # px
MAX_JOINTS_WORLD_ERROR = 1e-6  # m
MAX_INTRINSICS_DRIFT = 1e-6  # px
MIN_DOLLY_FOCAL_RATIO = 1.5
MAX_USD_CAMERA_ERROR = 1e-3  # px
#: USD stores float32: a vertex 30 m from the origin is rounded by up to 2e-6 m, the joint rotations by
#: about 1e-7 rad (docs/usd.md); 0.1 mm is far above both and far below any real posing error.
MAX_USD_BODY_ERROR = 1e-4  # m
MIN_CAMERA_ABOVE_TERRAIN = 0.0  # m: no camera centre below the ground under it
MAX_CAMERA_OUTSIDE_SCENE = 0.0  # m: no camera centre beyond the scene's ground extent


def pinhole_project(points_world: np.ndarray, K: np.ndarray, R_cw: np.ndarray,
                    t_cw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The check's own projection, written from docs/conventions.md rather than imported from
    ``hcm.geometry`` (whose ``project_points`` the generator uses), so that a bug there shows here.

    ``points_world (T, N, 3)``, ``K (T, 3, 3)``, world-to-camera ``R_cw (T, 3, 3)``, ``t_cw (T, 3)``:
    ``X_cam = R_cw X + t_cw``, ``(u w, v w, w) = K X_cam`` (OpenCV; pixel (0, 0) is the centre of the
    top-left pixel). Returns ``uv (T, N, 2)``, NaN where the point is not in front (z ≤ 0), and the
    planar depth ``z (T, N)``.
    """
    X = np.einsum("tij,tnj->tni", R_cw, points_world) + t_cw[:, None, :]
    uvw = np.einsum("tij,tnj->tni", K, X)
    z = X[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = uvw[..., :2] / uvw[..., 2:]
    uv[z <= 0] = np.nan
    return uv, z


@dataclass
class Figure:
    """One checked quantity. ``relation`` is ``">="`` or ``"<="``; ``threshold None`` means
    reported, not checked; ``value None`` means nothing to measure (it passes). ``kind`` says how
    sequences combine: ``share`` (pooled over ``count``), ``max`` or ``count`` (summed)."""

    value: float | None
    threshold: float | None
    relation: str
    kind: str
    count: int = 0

    @property
    def passed(self) -> bool:
        if self.value is None or self.threshold is None:
            return True
        return self.value >= self.threshold if self.relation == ">=" else self.value <= self.threshold

    def to_dict(self) -> dict[str, Any]:
        return {**asdict(self), "passed": self.passed}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Figure:
        return cls(value=d["value"], threshold=d["threshold"], relation=d["relation"], kind=d["kind"],
                   count=int(d["count"]))


@dataclass
class SequenceCheck:
    """The figures of one sequence and its failures as readable strings."""

    name: str
    n_frames: int
    frames_checked: int
    n_people: int
    figures: dict[str, Figure] = field(default_factory=dict)
    failures: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)  # how something was checked (not failures)

    @property
    def ok(self) -> bool:
        return not self.failures

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "n_frames": self.n_frames, "frames_checked": self.frames_checked,
                "n_people": self.n_people, "figures": {k: f.to_dict() for k, f in self.figures.items()},
                "failures": list(self.failures), "notes": list(self.notes), "ok": self.ok}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SequenceCheck:
        return cls(name=d["name"], n_frames=int(d["n_frames"]), frames_checked=int(d["frames_checked"]),
                   n_people=int(d["n_people"]),
                   figures={k: Figure.from_dict(f) for k, f in d["figures"].items()}, failures=list(d["failures"]),
                   notes=list(d.get("notes", [])))


@dataclass
class CheckReport:
    """All checked sequences, dataset-level failures and the pooled figures."""

    root: str
    stride: int
    sequences: list[SequenceCheck] = field(default_factory=list)
    dataset_failures: list[str] = field(default_factory=list)  # not tied to one sequence
    seconds: float = 0.0  # wall time of the check

    @property
    def failures(self) -> list[str]:
        """Every failure: the dataset's, then each sequence's prefixed with its name."""
        return [f"dataset: {f}" for f in self.dataset_failures] + [
            f"{s.name}: {f}" for s in self.sequences for f in s.failures]

    @property
    def notes(self) -> list[str]:
        """Every sequence's notes, prefixed with its name."""
        return [f"{s.name}: {n}" for s in self.sequences for n in s.notes]

    @property
    def ok(self) -> bool:
        return not self.failures

    def total(self) -> dict[str, Figure]:
        """Figures over all sequences: shares pooled by count, maxima maxed, counts summed."""
        out: dict[str, Figure] = {}
        for name in dict.fromkeys(k for s in self.sequences for k in s.figures):
            figs = [s.figures[name] for s in self.sequences if name in s.figures]
            vals = [f for f in figs if f.value is not None]
            first = figs[0]
            count = sum(f.count for f in figs)
            if not vals:
                value = None
            elif first.kind == "share":
                value = sum(f.value * f.count for f in vals) / max(1, sum(f.count for f in vals))
            elif first.kind == "count":
                value = float(sum(f.value for f in vals))
            elif first.kind == "min":
                value = min(f.value for f in vals)
            else:
                value = max(f.value for f in vals)
            # A threshold that differs between sequences (e.g. dolly zoom only) is not pooled.
            thresholds = {f.threshold for f in figs}
            out[name] = Figure(value=value, threshold=first.threshold if len(thresholds) == 1 else None,
                               relation=first.relation, kind=first.kind, count=count)
        return out

    def to_dict(self) -> dict[str, Any]:
        return {"root": self.root, "stride": self.stride, "seconds": float(self.seconds), "ok": self.ok,
                "dataset_failures": list(self.dataset_failures),
                "sequences": [s.to_dict() for s in self.sequences],
                "total": {k: f.to_dict() for k, f in self.total().items()}}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> CheckReport:
        return cls(root=d["root"], stride=int(d["stride"]), dataset_failures=list(d["dataset_failures"]),
                   seconds=float(d["seconds"]),
                   sequences=[SequenceCheck.from_dict(s) for s in d["sequences"]])


def _share(num: int, den: int, threshold: float, relation: str) -> Figure:
    return Figure(value=None if den == 0 else num / den, threshold=threshold, relation=relation, kind="share",
                  count=int(den))


def _max(values: list[float], threshold: float | None) -> Figure:
    return Figure(value=float(max(values)) if values else None, threshold=threshold, relation="<=", kind="max",
                  count=len(values))


# The rules below re-implement generator/groundtruth.py on purpose: a checker that imported the code it
# checks would prove nothing. tests/test_check.py keeps the shared tolerance equal.
def pixel_of(uv: np.ndarray, z: np.ndarray, width: int, height: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """In-image flags and pixel rows/columns ``(...)`` of 2D points ``uv (..., 2)`` with depth ``z (...)``.

    Pixel centres are at integers: the pixel is ``(round(v), round(u))``, ties rounded up; a point is in the image
    iff ``-0.5 <= u < W - 0.5``, ``-0.5 <= v < H - 0.5`` and ``z > 0``. Rows/columns of points
    outside are 0.
    """
    u, v = uv[..., 0], uv[..., 1]
    with np.errstate(invalid="ignore"):
        inside = (z > 0) & (u >= -0.5) & (u < width - 0.5) & (v >= -0.5) & (v < height - 0.5)
    # Round half up, floor(x + 0.5), as the generator does (generator/groundtruth.py): -0.5 → 0.
    row = np.where(inside, np.floor(np.where(inside, v, 0.0) + 0.5), 0).astype(np.int64)
    col = np.where(inside, np.floor(np.where(inside, u, 0.0) + 0.5), 0).astype(np.int64)
    return inside, row, col


def joint_visibility(uv: np.ndarray, z: np.ndarray, person: int, mask: np.ndarray,
                     depth: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The generator's visibility rule for person ``person``'s joints ``uv (J, 2)``, ``z (J,)``.

    Returns ``visible (J,)`` (in image, on the person's own mask id ``person + 1``, and the
    visible surface at most :data:`BODY_TOLERANCE` in front of the joint), ``inside (J,)``, and
    the mask id and depth at each joint's pixel ``(J,)`` (0 and inf outside).
    """
    H, W = mask.shape
    inside, row, col = pixel_of(uv, z, W, H)
    ids = np.where(inside, mask[row, col], 0)
    d = np.where(inside, depth[row, col], np.inf)
    with np.errstate(invalid="ignore"):
        visible = inside & (ids == person + 1) & (d >= z - BODY_TOLERANCE)
    return visible, inside, ids, d


def _explained_nearby(uv: np.ndarray, z: np.ndarray, person: int, mask: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """``(J,)``: some pixel within one pixel of each joint (its 3×3 neighbourhood) shows the person
    itself or a surface no more than :data:`BODY_TOLERANCE` behind the joint. A joint with none is
    *floating* in front of the scene: a projection error. One pixel of slack, because a wrist or an
    ankle is thinner than a pixel at small image sizes (a 4 cm wrist 5 m away at 160×90 is about 1 px)."""
    H, W = mask.shape
    _, row, col = pixel_of(uv, z, W, H)
    ok = np.zeros(len(z), dtype=bool)
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            r, c = np.clip(row + dr, 0, H - 1), np.clip(col + dc, 0, W - 1)
            with np.errstate(invalid="ignore"):
                ok |= (mask[r, c] == person + 1) | (depth[r, c] <= z + BODY_TOLERANCE)
    return ok


def mask_box(mask_person: np.ndarray) -> np.ndarray:
    """xyxy box ``(4,)`` in pixel-edge coordinates of a boolean mask ``(H, W)``; zeros if empty."""
    rows, cols = np.flatnonzero(mask_person.any(axis=1)), np.flatnonzero(mask_person.any(axis=0))
    if rows.size == 0:
        return np.zeros(4)
    return np.array([cols[0] - 0.5, rows[0] - 0.5, cols[-1] + 0.5, rows[-1] + 0.5])


def _check_files(seq_dir: Path, seq: SequenceGT, frames: np.ndarray, failures: list[str]) -> int:
    """Existence of every frame file; image sizes of the checked frames. Returns the problem count."""
    from PIL import Image

    W, H, T = seq.meta["width"], seq.meta["height"], seq.n_frames
    problems = 0
    from generator.pipeline import has_rgb

    # docs/formats.md: the RGB frames may be one rgb.mp4 instead of PNGs, or absent (``--no-rgb``, said in
    # meta.json): then only depth and masks are checked.
    rgb_video = (seq_dir / "rgb.mp4").is_file() or not has_rgb(seq.meta)
    for kind in (DEPTH_DIR, MASK_DIR) if rgb_video else (RGB_DIR, DEPTH_DIR, MASK_DIR):
        missing = [t for t in range(T) if not frame_path(seq_dir, kind, t).is_file()]
        if missing:
            problems += len(missing)
            failures.append(f"format: {len(missing)} of {T} {kind} files missing (first: "
                            f"{frame_path(seq_dir, kind, missing[0]).name})")
    undecodable: list[str] = []
    for t in [] if rgb_video else frames:
        path = frame_path(seq_dir, RGB_DIR, int(t))
        if path.is_file():
            try:
                with Image.open(path) as im:
                    size = im.size
                    im.verify()  # every chunk and its CRC, without decoding the pixels: a cut file shows
            except Exception as exc:  # a damaged frame fails the format check, as a missing one does
                undecodable.append(f"{path.name}: {type(exc).__name__}: {exc}")
                continue
            if size != (W, H):
                problems += 1
                failures.append(f"format: {path.name} in rgb is {size[0]}x{size[1]}, expected {W}x{H}")
    problems += _undecodable(failures, RGB_DIR, undecodable, len(frames))
    # A sequence made with --no-usd says so in meta.json ("usd": false): its scene.usdc is not missing.
    expected = ("scene.usdc", "spec.json") if seq.meta.get("usd", True) is not False else ("spec.json",)
    for name in expected:
        if not (seq_dir / name).is_file():
            problems += 1
            failures.append(f"format: {name} missing")
    if (seq_dir / "spec.json").is_file():
        try:
            load_json(seq_dir / "spec.json")
        except FormatError as exc:
            problems += 1
            failures.append(f"format: spec.json cannot be decoded ({exc.got})")
    return problems


def _undecodable(failures: list[str], kind: str, problems: list[str], n_checked: int) -> int:
    """One failure line for the ``kind`` files that exist but cannot be decoded (``problems``: one
    ``"name: reason"`` each); returns their number."""
    if problems:
        failures.append(f"format: {len(problems)} of {n_checked} checked {kind} files cannot be decoded "
                        f"(first: {problems[0][:300]})")
    return len(problems)


def _open_usd(path: Path):
    from pxr import Usd

    try:
        stage = Usd.Stage.Open(str(path))
    except Exception as exc:  # pxr raises Tf.ErrorException, several lines long: its first line
        raise FormatError(path, None, "a USD stage", f"{type(exc).__name__}: "
                          + " ".join(str(exc).split())[:200]) from None
    if stage is None:
        raise FormatError(path, None, "a USD stage", "unreadable")
    return stage


def _usd_camera_error(path: Path, stage, seq: SequenceGT, frames: np.ndarray) -> float:
    """Largest pixel distance between the USD camera's projection (through Gf.Camera's frustum)
    and camera.npz's, over a few probe points in front of the camera at the checked frames."""
    from pxr import UsdGeom

    prim = stage.GetPrimAtPath("/World/Camera")
    if not prim or not prim.IsA(UsdGeom.Camera):
        raise FormatError(path, "/World/Camera", "a UsdGeom.Camera prim", "none")
    cam = UsdGeom.Camera(prim)
    W, H = seq.meta["width"], seq.meta["height"]
    c = seq.camera
    # Probe points: fixed camera-frame points spread over the image, taken to the world.
    X_cam = np.array([[0.0, 0.0, 3.0], [1.0, 0.5, 4.0], [-1.5, -0.7, 6.0], [0.3, -1.0, 2.0]])
    err = 0.0
    for t in frames:
        t = int(t)
        X = (X_cam - c.t_cw[t]) @ c.R_cw[t]  # R_cwᵀ (x - t)
        uv, _ = pinhole_project(X[None], c.K[t:t + 1], c.R_cw[t:t + 1], c.t_cw[t:t + 1])
        frustum = cam.GetCamera(float(t)).frustum
        P = np.array(frustum.ComputeViewMatrix()) @ np.array(frustum.ComputeProjectionMatrix())
        Xh = np.c_[X, np.ones(len(X))] @ P  # USD's row-vector convention
        ndc = Xh[:, :2] / Xh[:, 3:]
        uv_usd = np.stack([(ndc[:, 0] + 1) / 2 * W - 0.5, (1 - ndc[:, 1]) / 2 * H - 0.5], axis=-1)
        err = max(err, float(np.max(np.abs(uv_usd - uv[0]))))
    return err


def _usd_body_error(path: Path, stage, seq: SequenceGT, frames: np.ndarray) -> float | None:
    """Largest distance (m) between each person's vertices as USD poses them (UsdSkel skinning, or the
    point cache) and :mod:`hcm.body`'s from people.npz's shape and pose, at the checked frames where the
    person is present; None where the body model is not Anny (SMPL needs the user's files)."""
    from generator.usd_export import KIND_SCOPES, posed_points

    if seq.meta.get("body_model", "anny") != "anny":
        return None
    from hcm.body import get_body_model

    body = get_body_model("anny")
    err = 0.0
    for p in seq.people:
        rows = np.searchsorted(p.frames, frames)
        keep = (rows < len(p.frames)) & (p.frames[np.minimum(rows, len(p.frames) - 1)] == frames)
        if not keep.any():
            continue
        r, ts = rows[keep], frames[keep]
        out = body.forward(p.phenotype, p.global_orient[r], p.body_pose[r], p.transl[r])
        prim_path = f"{KIND_SCOPES['person']}/person_{p.index}"
        meshes = [("Mesh", out.vertices, "a posable person (a UsdSkel body or a point cache)")]
        style = _hair_style(seq, p.index)
        if style != "none":  # --hair: the hair mesh, posed as the generator poses it (generator/hair.py)
            from generator.hair import HAIR_STYLES, posed_hair

            if style not in HAIR_STYLES:
                raise FormatError(path.parent / "meta.json", f"people[{p.index}].look.hair_style",
                                  f"one of {', '.join(HAIR_STYLES)}", repr(style))

            hair = posed_hair(style, body, p.phenotype, out.bone_poses)
            meshes.append(("Hair", hair.vertices, f"the person's {style} hair bound to its skeleton"))
        look = _look(seq, p.index)
        if look.get("garment") is True:  # --garments: the skirt or shorts, skinned as the generator skins them
            from generator.garments import MODELLED_KINDS, posed_garment
            from generator.looks import Look

            kind = look.get("lower_kind")
            if kind not in MODELLED_KINDS:
                raise FormatError(path.parent / "meta.json", f"people[{p.index}].look.lower_kind",
                                  f"one of {', '.join(MODELLED_KINDS)} (the look has a garment mesh)", repr(kind))
            try:
                parsed = Look.from_dict(look)
            except FormatError as e:
                raise FormatError(path.parent / "meta.json", f"people[{p.index}].look.{e.key}", e.expected,
                                  e.got) from None
            garment = posed_garment(parsed, body, p.phenotype, out.bone_poses)
            meshes.append(("Garment", garment.vertices, f"the person's {kind} bound to its skeleton"))
        for mesh, verts, expected in meshes:
            where = prim_path if mesh == "Mesh" else f"{prim_path}/{mesh}"
            for v, t in zip(verts, ts):
                try:
                    usd = posed_points(stage, prim_path, float(t), mesh=mesh)
                except HCMInputError as exc:
                    raise FormatError(path, where, expected, str(exc)) from None
                if usd.shape != v.shape:
                    raise FormatError(path, where, f"{len(v)} vertices", f"{len(usd)}")
                err = max(err, float(np.max(np.abs(usd - v))))
    return err


def _look(seq: SequenceGT, index: int) -> dict:
    """Person ``index``'s look as meta.json records it (empty where there is none)."""
    people = seq.meta.get("people")
    look = people[index].get("look") if isinstance(people, list) and index < len(people) and isinstance(
        people[index], dict) else None
    return look if isinstance(look, dict) else {}


def _hair_style(seq: SequenceGT, index: int) -> str:
    """Person ``index``'s hair style as meta.json records it (``none`` where there is none)."""
    return _look(seq, index).get("hair_style", "none")


def _spec_scene(seq_dir: Path):
    """The sequence's scene from its ``spec.json``, rebuilt through ``generator.spec`` (a user scene
    from its original file); None without a spec.json."""
    spec_path = seq_dir / "spec.json"
    if not spec_path.is_file():
        return None
    from generator.spec import scene_from_dict

    spec = load_json(spec_path)
    if not isinstance(spec, dict) or not isinstance(spec.get("scene"), dict):
        raise FormatError(spec_path, "scene", "the sequence's scene (a sequence spec)", repr(spec)[:60])
    return scene_from_dict(spec["scene"], search=(seq_dir.resolve(),), file=spec_path)


def _spec_scene_id(seq_dir: Path) -> str | None:
    """``scene.id`` of the sequence's ``spec.json`` read as JSON (no scene rebuilt); None if absent."""
    spec_path = seq_dir / "spec.json"
    try:
        spec = load_json(spec_path) if spec_path.is_file() else None
    except FormatError:
        return None  # an unreadable spec.json is a format failure of _check_files' spec check
    scene = spec.get("scene") if isinstance(spec, dict) else None
    return str(scene["id"]) if isinstance(scene, dict) and "id" in scene else None


def sequence_scene(seq_dir: Path) -> tuple[Any, str | None]:
    """The static scene the camera figures are measured against, and a note when it is not the
    sequence's ``scene_static.npz``: that file (self-contained: no generator.spec, no user scene
    file); for a dataset made before it, ``spec.json``'s scene rebuilt through ``generator.spec``;
    ``(None, note)`` with neither."""
    static = seq_dir / STATIC_SCENE_FILE
    if static.is_file():
        return read_static_scene(static), None
    scene = _spec_scene(seq_dir)
    if scene is None:
        return None, f"no {STATIC_SCENE_FILE} and no spec.json: the camera-vs-scene figures are not measured"
    return scene, (f"no {STATIC_SCENE_FILE} (a dataset made before it): the scene was rebuilt from spec.json "
                   "through generator.spec")


def _camera_above_terrain(scene, seq: SequenceGT) -> Figure:
    """Least height ``(m)`` of the camera centres over the terrain of the sequence's scene (no figure
    without a scene)."""
    if scene is None:
        return Figure(None, MIN_CAMERA_ABOVE_TERRAIN, ">=", "min", 0)
    centres = seq.camera.centers
    above = centres[:, 2] - np.asarray(scene.terrain_height(centres[:, :2]))
    return Figure(float(above.min()), MIN_CAMERA_ABOVE_TERRAIN, ">=", "min", len(centres))


def _camera_outside_scene(scene, seq: SequenceGT) -> Figure:
    """Largest horizontal distance ``(m)`` of a camera centre outside the scene's ground extent (0 when
    every centre is over the ground; no figure without a scene). Checked against 0: the generator keeps
    its cameras 0.5 m inside the extent (``generator.cameras.MIN_EXTENT_MARGIN``; docs/check.md)."""
    if scene is None:
        return Figure(None, MAX_CAMERA_OUTSIDE_SCENE, "<=", "max", 0)
    xmin, ymin, xmax, ymax = scene.extent
    xy = seq.camera.centers[:, :2]
    outside = np.linalg.norm(xy - np.clip(xy, [xmin, ymin], [xmax, ymax]), axis=1)  # distance to the rectangle
    return Figure(float(outside.max()), MAX_CAMERA_OUTSIDE_SCENE, "<=", "max", len(xy))


def _check_intrinsics(seq: SequenceGT, figures: dict[str, Figure]) -> None:
    K = seq.camera.K
    f = np.sqrt(K[:, 0, 0] * K[:, 1, 1])
    ratio = float(f.max() / f.min())
    if seq.meta["camera"].get("heuristic") == "dolly_zoom":
        drift = float(np.max(np.abs(K[:, :2, 2] - K[0, :2, 2])))
        figures["dolly_zoom_focal_ratio"] = Figure(ratio, MIN_DOLLY_FOCAL_RATIO, ">=", "max", len(K))
        figures["intrinsics_drift_px"] = Figure(drift, MAX_INTRINSICS_DRIFT, "<=", "max", len(K))
    else:
        drift = float(np.max(np.abs(K - K[0])))
        figures["dolly_zoom_focal_ratio"] = Figure(ratio, None, ">=", "max", len(K))
        figures["intrinsics_drift_px"] = Figure(drift, MAX_INTRINSICS_DRIFT, "<=", "max", len(K))


def _check_joints(seq: SequenceGT, figures: dict[str, Figure], failures: list[str]) -> None:
    c = seq.camera
    err2d: list[float] = []
    err3d: list[float] = []
    body_model = seq.meta.get("body_model", "anny")
    body = None
    if body_model == "anny":
        from hcm.body import get_body_model

        body = get_body_model("anny")
    for p in seq.people:
        fr = p.frames
        uv, _ = pinhole_project(p.joints_world, c.K[fr], c.R_cw[fr], c.t_cw[fr])
        stored_nan, proj_nan = np.isnan(p.joints_2d), np.isnan(uv)
        if np.any(stored_nan != proj_nan):
            failures.append(f"joints_2d: person {p.index} has NaN (behind the camera) where the projection "
                            "has a pixel, or the other way round")
        both = ~(stored_nan | proj_nan)
        err2d.append(float(np.max(np.abs(p.joints_2d[both] - uv[both]), initial=0.0)))
        if body is not None:
            joints = body.joints(p.phenotype, p.global_orient, p.body_pose, p.transl)
            err3d.append(float(np.max(np.abs(joints - p.joints_world), initial=0.0)))
    figures["joints_2d_error_px"] = _max(err2d, MAX_JOINTS_2D_ERROR)
    figures["joints_world_error_m"] = _max(err3d, MAX_JOINTS_WORLD_ERROR if body is not None else None)


def check_sequence(seq_dir: str | Path, *, stride: int = 1) -> SequenceCheck:
    """Check one sequence folder on every ``stride``-th frame (file existence: every frame).

    Raises :class:`FormatError` when the sequence cannot be read.
    """
    if stride < 1:
        raise ValueError(f"stride: expected a positive integer, got {stride}")
    seq_dir = Path(seq_dir)
    seq = read_sequence(seq_dir)
    W, H, T = seq.meta["width"], seq.meta["height"], seq.n_frames
    n_people = len(seq.people)
    frames = np.arange(0, T, stride)
    result = SequenceCheck(name=seq_dir.name, n_frames=T, frames_checked=len(frames), n_people=n_people)
    figs, failures = result.figures, result.failures
    problems = _check_files(seq_dir, seq, frames, failures)

    # Per person: frame → row in the person's arrays; joint pixels and depths of all frames at once.
    rows = []
    proj = []
    for p in seq.people:
        index = np.full(T, -1)
        index[p.frames] = np.arange(len(p.frames))
        rows.append(index)
        proj.append(pinhole_project(p.joints_world, seq.camera.K[p.frames], seq.camera.R_cw[p.frames],
                                    seq.camera.t_cw[p.frames]))
    n_vis = n_own = n_depth_ok = n_inside = n_floating = n_labels = n_agree = n_vf_bad = 0
    bbox_err: list[float] = []
    undecodable: dict[str, list[str]] = {MASK_DIR: [], DEPTH_DIR: []}
    for t in frames:
        t = int(t)
        mpath, dpath = frame_path(seq_dir, MASK_DIR, t), frame_path(seq_dir, DEPTH_DIR, t)
        if not (mpath.is_file() and dpath.is_file()):
            continue  # counted as missing above
        images = {}
        for kind, path, read in ((MASK_DIR, mpath, read_mask_png), (DEPTH_DIR, dpath, read_depth_exr)):
            try:
                images[kind] = read(path)
            except FormatError as exc:  # damaged: a failed format check, as a missing file is
                undecodable[kind].append(f"{path.name}: expected {exc.expected}, got {exc.got}")
        if len(images) < 2:
            continue  # counted below
        mask, depth = images[MASK_DIR], images[DEPTH_DIR]
        bad = False
        for name, img in (("masks", mask), ("depth", depth)):
            if img.shape != (H, W):
                failures.append(f"format: {name}/{mpath.stem} is {img.shape[1]}x{img.shape[0]}, expected {W}x{H}")
                bad = True
        if int(mask.max(initial=0)) > n_people:
            failures.append(f"format: masks/{mpath.name} holds id {int(mask.max())} > {n_people} people")
            bad = True
        if np.any(np.isnan(depth) | (depth <= 0)):
            failures.append(f"format: depth/{dpath.name} holds NaN or non-positive values")
            bad = True
        if bad:
            problems += 1
            continue
        for i, p in enumerate(seq.people):
            r = rows[i][t]
            if r < 0:
                continue
            uv, z = proj[i][0][r], proj[i][1][r]
            visible, inside, ids, d = joint_visibility(uv, z, i, mask, depth)
            stored = p.joint_visible[r]
            n_vis += int(stored.sum())
            n_own += int(np.sum(stored & inside & (ids == i + 1)))
            n_depth_ok += int(np.sum(stored & (np.abs(d - z) <= BODY_TOLERANCE)))
            n_inside += int(inside.sum())
            with np.errstate(invalid="ignore"):
                floating = inside & ~_explained_nearby(uv, z, i, mask, depth)
            n_floating += int(floating.sum())
            n_labels += stored.size
            n_agree += int(np.sum(stored == visible))
            own = mask == i + 1
            bbox_err.append(float(np.max(np.abs(mask_box(own) - p.bbox[r]))))
            vf, has_pixels = float(p.visible_fraction[r]), bool(own.any())
            n_vf_bad += int(vf > 1.0 or (vf > 0) != has_pixels)
    for kind, bad_files in undecodable.items():
        problems += _undecodable(failures, kind, bad_files, len(frames))
    scene, note = sequence_scene(seq_dir)
    if note:
        result.notes.append(note)
    spec_id = _spec_scene_id(seq_dir) if note is None else None
    if spec_id is not None and spec_id != scene.id:  # a scene_static.npz of another sequence
        problems += 1
        failures.append(f"format: {STATIC_SCENE_FILE} holds scene {scene.id!r}, spec.json scene {spec_id!r}")
    usd = seq_dir / "scene.usdc"
    usd_err, body_err, body_measured = [], [], True
    if usd.is_file():
        probe = frames[:: max(1, len(frames) // 5)]
        try:
            stage = _open_usd(usd)
            usd_err = [_usd_camera_error(usd, stage, seq, probe)]
            one = _usd_body_error(usd, stage, seq, probe)
            body_measured = one is not None
            body_err = [one] if one is not None else []
        except FormatError as exc:  # a damaged scene.usdc fails the format check; its figure is not measured
            problems += 1
            where = f" {exc.key}" if exc.key else ""
            failures.append(f"format: scene.usdc{where}: expected {exc.expected}, got {exc.got}")
    figs["format_problems"] = Figure(float(problems), 0.0, "<=", "count", len(frames))
    figs["usd_camera_error_px"] = _max(usd_err, MAX_USD_CAMERA_ERROR)
    figs["usd_body_error_m"] = _max(body_err, MAX_USD_BODY_ERROR if body_measured else None)
    figs["own_mask_share"] = _share(n_own, n_vis, MIN_OWN_MASK_SHARE, ">=")
    figs["depth_agree_share"] = _share(n_depth_ok, n_vis, MIN_DEPTH_AGREE_SHARE, ">=")
    figs["floating_share"] = _share(n_floating, n_inside, MAX_FLOATING_SHARE, "<=")
    figs["label_agreement"] = _share(n_agree, n_labels, MIN_LABEL_AGREEMENT, ">=")
    figs["bbox_error_px"] = _max(bbox_err, MAX_BBOX_ERROR)
    figs["visible_fraction_bad"] = Figure(float(n_vf_bad), 0.0, "<=", "count", len(bbox_err))
    _check_joints(seq, figs, failures)
    _check_intrinsics(seq, figs)
    figs["camera_above_terrain_m"] = _camera_above_terrain(scene, seq)
    figs["camera_outside_scene_m"] = _camera_outside_scene(scene, seq)
    for name, fig in figs.items():
        if not fig.passed and name != "format_problems":
            failures.append(f"{name}: {fig.value:.6g}, expected {fig.relation} {fig.threshold:g}")
    return result


def check_dataset(root: str | Path, *, stride: int = 1, sequences: list[str] | None = None) -> CheckReport:
    """Check the sequences of a dataset (all, or those named) on every ``stride``-th frame.

    Raises :class:`FormatError` on unreadable input (no index.json, an unknown sequence name, a
    sequence the readers reject, an undecodable frame file).
    """
    start = time.perf_counter()
    ds = Dataset(root)
    names = ds.sequence_names
    report = CheckReport(root=str(root), stride=stride)
    if sequences:
        unknown = [n for n in sequences if n not in names]
        if unknown:
            raise FormatError(ds.root / "index.json", "sequences", f"a sequence named {unknown[0]!r}", "none")
        names = [n for n in names if n in sequences]
    else:
        unlisted = sorted(p.name for p in ds.root.iterdir() if (p / "meta.json").is_file() and p.name not in names)
        if unlisted:
            report.dataset_failures.append(f"index.json does not list {len(unlisted)} sequence folder(s): {unlisted[0]}, ...")
    for name in names:
        if not (ds.root / name).is_dir():
            raise FormatError(ds.root / "index.json", "sequences", f"a folder for sequence {name!r}", "none")
        report.sequences.append(check_sequence(ds.root / name, stride=stride))
    report.seconds = time.perf_counter() - start
    return report


__all__ = ["BODY_TOLERANCE", "CheckReport", "Figure", "SequenceCheck", "check_dataset", "check_sequence",
           "joint_visibility", "mask_box", "pixel_of", "sequence_scene"]
