"""The sequence spec: every random choice of one sequence, made first, as JSON-ready plain data.

    config = GeneratorConfig(seed=0, n_frames=90, width=320, height=180)
    spec = make_spec(config, index=3)           # scene, people (motion, placement, shape, look), camera
    write_spec(path, spec); spec == read_spec(path)
    content = realize(spec)                     # arrays: the placed motions, the camera track, the scene

A sequence is a pure function of ``(config, index)``: its generator is seeded by a stable hash of
``(config.seed, index)`` (:func:`sequence_seed`), and each stage draws from its own stream
(``default_rng([seed, attempt, stream])``), so a change in one stage does not shift the others.
Nothing here imports ``bpy``; the renderer reads what :func:`realize` returns.

The spec stores no motion arrays: each person's clip is named by its source description (a procedural
family and seed, or a file and a window) and rebuilt, then placed with the stored heading and offset
(:func:`generator.placement.place_motion`). ``tests/test_spec.py`` checks that the rebuilt motion is
bit-for-bit the one placement produced.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, fields, replace
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from generator.cameras import (
    CAMERA_CHOICES, HEURISTICS, CameraPlacementError, Subject, camera_from_dict, camera_to_dict, sample_camera,
)
from generator.garments import MODELLED_KINDS
from generator.hair import hair_style_for
from generator.looks import Look, sample_look
from generator.placement import PlacementError, ProceduralMotions, place_motion, place_people
from generator.scenes import SCENE_FAMILIES, Scene, sample_scene
from hcm.body import BODY_MODELS, get_body_model
from hcm.errors import FormatError, HCMInputError, seed_problem
from hcm.io.atomic import write_text
from hcm.io.dataset import CameraTrack
from hcm.io.validate import check_sequence_name, missing_file

SPEC_SCHEMA = "hcm-spec/1"
#: Whole-sequence redraws (new scene, people and camera) before a sequence is given up.
MAX_SEQUENCE_ATTEMPTS = 8
#: Stream ids of :func:`stage_rng`.
_STREAMS = {"scene": 1, "people": 2, "looks": 3, "camera": 4}
#: Least horizontal distance between any two people's joints at any frame (the paper's appendix).
PERSON_CLEARANCE = 0.6
QUALITIES = ("auto", "final", "preview")
#: File types a ``--scenes`` entry may name instead of a family (navigable areas: meshes ``NavArea*``).
USER_SCENE_SUFFIXES = (".usd", ".usda", ".usdc", ".blend")


def sequence_seed(dataset_seed: int, index: int) -> int:
    """Stable 63-bit seed of sequence ``index`` of a dataset seeded ``dataset_seed`` (blake2b, so it does
    not depend on Python's hash randomisation or on the platform)."""
    digest = hashlib.blake2b(f"hcm-bench/{int(dataset_seed)}/{int(index)}".encode(), digest_size=8).digest()
    return int.from_bytes(digest, "little") >> 1


def stage_rng(seed: int, attempt: int, stage: str) -> np.random.Generator:
    """The generator of one stage (``scene``, ``people``, ``looks``, ``camera``) of one attempt."""
    return np.random.default_rng([int(seed), int(attempt), _STREAMS[stage]])


def is_user_scene_path(entry: str) -> bool:
    """Whether a ``--scenes`` entry names a user scene file (rather than a procedural family)."""
    return Path(entry).suffix.lower() in USER_SCENE_SUFFIXES and Path(entry).is_file()


@lru_cache(maxsize=8)
def _user_scene(path: str):
    from generator.scenes.user import load_user_scene

    return load_user_scene(path)


def scene_from_dict(d: dict[str, Any], *, search: Sequence[str | Path] = (), file: str | Path = "spec"):
    """A procedural :class:`~generator.scenes.Scene` or a :class:`~generator.scenes.user.UserScene`
    from the spec's ``scene``; a user scene's file is found by name and sha256 in ``search``, then
    ``HCM_ASSET_PATH`` (:mod:`generator.assets`), and must be unchanged."""
    if isinstance(d, dict) and d.get("family") == "user":
        from generator.scenes.user import UserScene

        return UserScene.from_dict(d, search=search, file=file)
    return Scene.from_dict(d)


def sequence_name(index: int) -> str:
    return f"seq_{int(index):05d}"


# --------------------------------------------------------------------------------------------- config
@dataclass(frozen=True)
class GeneratorConfig:
    """What ``hcm-generate`` was asked for. Fields that change the content of a sequence are
    :data:`CONTENT_FIELDS`; the rest only change how it is rendered."""

    seed: int = 0
    n_frames: int = 300
    fps: float = 30.0
    width: int = 1280
    height: int = 720
    camera: str = "random"
    people: tuple[int, int] = (1, 8)
    motions: str = "builtin"
    scenes: tuple[str, ...] = SCENE_FAMILIES
    quality: str = "auto"
    samples: int = 16
    denoise: bool = True
    #: The body model (``hcm.body.get_body_model`` name) that shapes, places and poses every person.
    body_model: str = "anny"
    #: Hair meshes (``--hair``, generator/hair.py): each person's style drawn from its look's seed.
    hair: bool = False
    #: Skirts and shorts as meshes (``--garments``, generator/garments.py) where a look wears one.
    garments: bool = False

    def __post_init__(self) -> None:
        def bad(key: str, expected: str) -> HCMInputError:
            flag = {"n_frames": "frames", "width": "resolution", "height": "resolution"}.get(key, key)
            return HCMInputError(f"--{flag.replace('_', '-')}: expected {expected}, got {getattr(self, key)!r}")

        if (seed_msg := seed_problem(self.seed)) is not None:
            raise HCMInputError(seed_msg)
        if not isinstance(self.n_frames, int) or self.n_frames < 8:
            raise bad("n_frames", "an integer >= 8")
        if not (isinstance(self.fps, (int, float)) and 1 <= self.fps <= 240):
            raise bad("fps", "a frame rate in [1, 240]")
        for key in ("width", "height"):
            v = getattr(self, key)
            if not isinstance(v, int) or not 16 <= v <= 8192:
                raise bad(key, "an image size in [16, 8192] pixels")
        if self.camera not in CAMERA_CHOICES:
            raise bad("camera", "one of " + ", ".join(CAMERA_CHOICES))
        lo, hi = self.people
        if not (isinstance(lo, int) and isinstance(hi, int) and 1 <= lo <= hi <= 8):
            raise bad("people", "a range LO-HI with 1 <= LO <= HI <= 8")
        unknown = [s for s in self.scenes if s not in SCENE_FAMILIES and not is_user_scene_path(s)]
        if not self.scenes or unknown:
            raise bad("scenes", "scene families among " + ", ".join(SCENE_FAMILIES) + " or scene files ("
                      + ", ".join(USER_SCENE_SUFFIXES) + ") that exist")
        if self.quality not in QUALITIES:
            raise bad("quality", "one of " + ", ".join(QUALITIES))
        if not isinstance(self.samples, int) or not 1 <= self.samples <= 4096:
            raise bad("samples", "an integer in [1, 4096]")
        if self.body_model not in BODY_MODELS:
            raise bad("body_model", "one of " + ", ".join(BODY_MODELS))
        if not isinstance(self.hair, bool):
            raise bad("hair", "true or false")
        if not isinstance(self.garments, bool):
            raise bad("garments", "true or false")
        if self.motions != "builtin" and not Path(self.motions).is_dir():
            raise HCMInputError(f"--motions: expected 'builtin' or a folder of motion .npz files, got {self.motions!r}")

    def all_fields(self) -> dict[str, Any]:
        """Every field, JSON-ready."""
        d = asdict(self)
        d["people"], d["scenes"] = list(self.people), list(self.scenes)
        return d

    def to_dict(self) -> dict[str, Any]:
        """What ``index.json`` records: every field, but ``hair`` and ``garments`` only when on (so a dataset
        made without them keeps the generator block, and with it its ledger identity, of before the options)."""
        d = self.all_fields()
        for key in ("hair", "garments"):
            if not d[key]:
                del d[key]
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> GeneratorConfig:
        known = {f.name for f in fields(cls)}
        if not isinstance(d, dict) or set(d) - known:
            raise HCMInputError(f"generator config: expected keys among {sorted(known)}, got {d!r}"[:300])
        d = dict(d)
        if "people" in d:
            d["people"] = tuple(d["people"])
        if "scenes" in d:
            d["scenes"] = tuple(d["scenes"])
        return cls(**d)

    def content(self) -> dict[str, Any]:
        """The fields that decide what a sequence contains (a rerun into a folder must match them)."""
        d = self.all_fields()
        return {k: d[k] for k in CONTENT_FIELDS}

    def asset_folders(self) -> tuple[Path, ...]:
        """Where the specs this config draws find their user files again: the ``--scenes`` files'
        folders and the ``--motions`` folder (the places named on the command line)."""
        folders = [Path(s).resolve().parent for s in self.scenes if is_user_scene_path(s)]
        if self.motions != "builtin":
            folders.append(Path(self.motions).resolve())
        return tuple(dict.fromkeys(folders))


CONTENT_FIELDS = ("seed", "n_frames", "fps", "width", "height", "camera", "people", "motions", "scenes", "body_model",
                  "hair", "garments")


# --------------------------------------------------------------------------------------------- spec
@dataclass
class PersonSpec:
    """One person: the clip (``motion_source`` rebuilds it), its placement and its body and look."""

    motion_id: str
    motion_source: dict[str, Any]
    yaw: float
    pivot: tuple[float, float]
    offset: tuple[float, float]
    phenotype: tuple[float, ...]
    look: Look

    def to_dict(self) -> dict[str, Any]:
        return {"motion_id": self.motion_id, "motion_source": dict(self.motion_source), "yaw": float(self.yaw),
                "pivot": [float(v) for v in self.pivot], "offset": [float(v) for v in self.offset],
                "phenotype": [float(v) for v in self.phenotype], "look": self.look.to_dict()}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> PersonSpec:
        return cls(d["motion_id"], dict(d["motion_source"]), float(d["yaw"]), tuple(d["pivot"]),
                   tuple(d["offset"]), tuple(d["phenotype"]), Look.from_dict(d["look"]))


@dataclass
class SequenceSpec:
    """Everything one sequence is made of. ``attempts`` records whole-sequence redraws (what failed) and
    ``placement`` every motion tried per person (:class:`generator.placement.Attempt` dicts)."""

    name: str
    index: int
    dataset_seed: int
    seed: int
    n_frames: int
    fps: float
    width: int
    height: int
    scene: dict[str, Any]
    people: list[PersonSpec]
    camera: dict[str, Any]
    camera_target: int
    placement: dict[str, Any]
    attempts: list[dict[str, Any]] = field(default_factory=list)
    body_model: str = "anny"
    schema: str = SPEC_SCHEMA
    #: Not part of the spec: where its user files are looked for (:mod:`generator.assets`): the spec
    #: file's folder when read, the config's asset folders when drawn; and the file it was read from.
    search: tuple[Path, ...] = field(default=(), compare=False, repr=False)
    file: str = field(default="spec", compare=False, repr=False)

    def to_dict(self) -> dict[str, Any]:
        return {"schema": self.schema, "name": self.name, "index": int(self.index),
                "dataset_seed": int(self.dataset_seed), "seed": int(self.seed), "n_frames": int(self.n_frames),
                "fps": float(self.fps), "width": int(self.width), "height": int(self.height),
                "body_model": self.body_model, "scene": self.scene, "people": [p.to_dict() for p in self.people],
                "camera": self.camera, "camera_target": int(self.camera_target), "placement": self.placement,
                "attempts": self.attempts}

    @classmethod
    def from_dict(cls, d: dict[str, Any], *, file: str | Path = "spec") -> SequenceSpec:
        if not isinstance(d, dict):
            raise FormatError(file, None, "a JSON object", type(d).__name__)
        if d.get("schema") != SPEC_SCHEMA:
            raise FormatError(file, "schema", repr(SPEC_SCHEMA), repr(d.get("schema")))
        if "name" in d:  # a path under --out: checked before anything is written (docs/formats.md)
            check_sequence_name(d["name"], file, "name")
        try:
            people = _people(d["people"], file)
            return cls(d["name"], _integer(d, "index", file), _integer(d, "dataset_seed", file),
                       _integer(d, "seed", file), _integer(d, "n_frames", file, minimum=1), _frame_rate(d, file),
                       _integer(d, "width", file, minimum=1), _integer(d, "height", file, minimum=1), d["scene"],
                       people, d["camera"], _integer(d, "camera_target", file, below=len(people)),
                       d["placement"], list(d["attempts"]), d["body_model"], d["schema"], file=str(file))
        except KeyError as e:
            raise FormatError(file, str(e.args[0]), "a key of the sequence spec", "missing") from None
        except FormatError:  # already names the file and the key
            raise
        except (TypeError, ValueError, OverflowError, HCMInputError) as e:  # OverflowError: 1e400 as an int
            raise FormatError(file, None, "a well-formed sequence spec", f"{type(e).__name__}: {e}") from None

    def to_json(self) -> str:
        # Python's float repr round-trips exactly, so a spec read back rebuilds the same arrays.
        return json.dumps(self.to_dict(), indent=1, sort_keys=True, allow_nan=False) + "\n"


def _integer(d: dict[str, Any], key: str, file: str | Path, *, minimum: int = 0, below: int | None = None) -> int:
    """``d[key]``, an integer in ``[minimum, below)``, else a :class:`FormatError` naming the key."""
    value = d[key]
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum or (below is not None and value >= below):
        bound = f">= {minimum}" if below is None else f"in [{minimum}, {below})"
        raise FormatError(file, key, f"an integer {bound}", repr(value)[:60])
    return value


def _frame_rate(d: dict[str, Any], file: str | Path) -> float:
    value = d["fps"]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value < float("inf"):
        raise FormatError(file, "fps", "a frame rate > 0", repr(value)[:60])
    return float(value)


def _people(value: Any, file: str | Path) -> list[PersonSpec]:
    """The spec's ``people``: a list of one or more person specs, a bad one named by its index."""
    if not isinstance(value, list) or not value:
        raise FormatError(file, "people", "a list of one or more people", repr(value)[:60])
    people = []
    for i, person in enumerate(value):
        try:
            people.append(PersonSpec.from_dict(person))
        except KeyError as e:
            raise FormatError(file, f"people.{i}.{e.args[0]}", "a key of the person's spec", "missing") from None
        except (TypeError, ValueError, OverflowError, AttributeError, HCMInputError) as e:  # a Look's own error
            raise FormatError(file, f"people.{i}", "a person's spec", f"{type(e).__name__}: {e}"[:200]) from None
    return people


def write_spec(path: str | Path, spec: SequenceSpec) -> None:
    write_text(Path(path), spec.to_json())


def read_spec(path: str | Path) -> SequenceSpec:
    path = Path(path)
    if not path.is_file():
        raise FormatError(path, None, "a sequence spec (spec.json)", missing_file(path))
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise FormatError(path, None, "valid JSON", f"{type(e).__name__}: {e}") from None
    spec = SequenceSpec.from_dict(data, file=path)
    spec.search = (path.resolve().parent,)  # its user files: beside it (or in HCM_ASSET_PATH)
    return spec


# --------------------------------------------------------------------------------------------- motions
def motion_source(config: GeneratorConfig):
    """The :class:`~generator.placement.MotionSource` of ``config.motions``."""
    if config.motions == "builtin":
        return ProceduralMotions(n_frames=config.n_frames, fps=float(config.fps))
    from generator.motion_files import FileMotions

    return FileMotions(config.motions, n_frames=config.n_frames, fps=float(config.fps))


def rebuild_motion(desc: dict[str, Any], rest_joints: np.ndarray, *, search: Sequence[str | Path] = (),
                   file: str | Path = "spec", key: str = "motion_source"):
    """The raw clip a ``motion_source`` description names (a motion file found in ``search``)."""
    kind = desc.get("kind")
    if kind == "procedural":
        return ProceduralMotions.build(desc, rest_joints)
    if kind == "file":
        from generator.motion_files import FileMotions

        return FileMotions.build(desc, search=search, file=file, key=f"{key}.path")
    raise HCMInputError(f"motion_source: expected kind 'procedural' or 'file', got {kind!r}")


def spec_assets(spec: SequenceSpec) -> list[Path]:
    """The user files ``spec`` names (its user scene, its motion files), found as :func:`realize` will find
    them (:func:`generator.assets.find_asset`): a missing or changed one is a :class:`FormatError` before
    anything is rendered."""
    from generator.assets import find_asset

    found = []
    if isinstance(spec.scene, dict) and spec.scene.get("family") == "user":
        found.append(find_asset(spec.scene.get("path"), spec.scene.get("sha256"), spec.search, file=spec.file,
                                key="scene.path", what="the user scene file"))
    for i, p in enumerate(spec.people):
        if p.motion_source.get("kind") == "file":
            found.append(find_asset(p.motion_source.get("path"), p.motion_source.get("sha256"), spec.search,
                                    file=spec.file, key=f"people.{i}.motion_source.path", what="the motion file"))
    return found


# --------------------------------------------------------------------------------------------- drawing
def camera_order(config: GeneratorConfig, index: int, rng: np.random.Generator) -> list[str]:
    """The heuristics to try, in order. A named one alone; for ``random``, the heuristic of slot
    ``index mod 7`` of a permutation fixed by the dataset seed first (so a dataset holds every heuristic
    about equally often, as breakdowns by camera need), then the others in an order drawn from ``rng``
    (a scene too tight for an orbit still gets a camera)."""
    if config.camera != "random":
        return [config.camera]
    kinds = list(HEURISTICS)
    slots = np.random.default_rng([int(config.seed), _STREAMS["camera"]]).permutation(len(kinds))
    first = kinds[int(slots[index % len(kinds)])]
    return [first] + [kinds[int(i)] for i in rng.permutation(len(kinds)) if kinds[int(i)] != first]


def _draw(config: GeneratorConfig, seed: int, attempt: int, source, index: int) -> tuple[dict, list, dict, int, dict]:
    rng = stage_rng(seed, attempt, "scene")
    family = config.scenes[int(rng.integers(len(config.scenes)))]
    scene = _user_scene(str(Path(family).resolve())) if is_user_scene_path(family) else sample_scene(family, rng)
    rng = stage_rng(seed, attempt, "people")
    lo, hi = config.people
    n_people = int(rng.integers(lo, hi + 1))
    body = get_body_model(config.body_model)
    placement = place_people(scene, source, rng, n_people=n_people, clearance=PERSON_CLEARANCE, body_model=body)
    rng = stage_rng(seed, attempt, "looks")
    looks = [sample_look(rng) for _ in placement.people]
    if config.hair:  # from each look's seed: no other draw moves
        looks = [replace(look, hair_style=hair_style_for(look.seed)) for look in looks]
    if config.garments:  # no draw: the look's own lower garment, where it is one that is modelled
        looks = [replace(look, garment=look.lower_kind in MODELLED_KINDS) for look in looks]
    people = [PersonSpec(p.motion_id, p.motion_source, p.yaw, p.pivot, p.offset, p.phenotype, look)
              for p, look in zip(placement.people, looks)]
    joints = tuple(body.joints(np.asarray(p.phenotype), p.global_orient, p.body_pose, p.transl)
                   for p in placement.people)
    rng = stage_rng(seed, attempt, "camera")
    target = int(rng.integers(len(joints)))
    camera = None
    errors = []
    for kind in camera_order(config, index, rng):
        try:
            camera = sample_camera(kind, rng, Subject(joints, target=target), scene, n_frames=config.n_frames,
                                   fps=float(config.fps), width=config.width, height=config.height)
            break
        except CameraPlacementError as e:
            errors.append(str(e))
    if camera is None:
        raise CameraPlacementError(f"camera {config.camera!r}: every heuristic tried failed: " + " || ".join(errors))
    pl = placement.to_dict()
    pl.pop("people")
    return scene.to_dict(), people, camera_to_dict(camera), target, pl


def make_spec(config: GeneratorConfig, index: int) -> SequenceSpec:
    """Draw sequence ``index`` of the dataset ``config`` describes.

    A scene too tight for the people drawn, or people no camera of the asked heuristic can film, make the
    whole sequence be drawn again from the next attempt's streams (at most :data:`MAX_SEQUENCE_ATTEMPTS`);
    each failure is recorded in ``spec.attempts``.
    """
    if int(index) != index or index < 0:
        raise HCMInputError(f"index: expected an integer >= 0, got {index!r}")
    seed = sequence_seed(config.seed, index)
    source = motion_source(config)
    failures: list[dict[str, Any]] = []
    for attempt in range(MAX_SEQUENCE_ATTEMPTS):
        try:
            scene, people, camera, target, placement = _draw(config, seed, attempt, source, int(index))
        except (PlacementError, CameraPlacementError) as e:
            failures.append({"attempt": attempt, "stage": "placement" if isinstance(e, PlacementError) else "camera",
                             "reason": str(e)[:500]})
            continue
        return SequenceSpec(sequence_name(index), int(index), config.seed, seed, config.n_frames, float(config.fps),
                            config.width, config.height, scene, people, camera, target, placement,
                            failures + [{"attempt": attempt, "stage": "done", "reason": ""}],
                            body_model=config.body_model, search=config.asset_folders())
    raise HCMInputError(f"sequence {index}: no valid scene, placement and camera in {MAX_SEQUENCE_ATTEMPTS} "
                        f"attempts: " + "; ".join(f["reason"][:120] for f in failures))


# --------------------------------------------------------------------------------------------- realizing
@dataclass
class PersonContent:
    """A realised person: world motion ``global_orient (T, 3)``, ``body_pose (T, 23, 3)``, ``transl (T, 3)``."""

    spec: PersonSpec
    global_orient: np.ndarray
    body_pose: np.ndarray
    transl: np.ndarray

    @property
    def phenotype(self) -> np.ndarray:
        return np.asarray(self.spec.phenotype, dtype=np.float64)


@dataclass
class SequenceContent:
    """The arrays a spec stands for."""

    spec: SequenceSpec
    scene: Any  # Scene or UserScene
    people: list[PersonContent]
    camera: CameraTrack


def realize(spec: SequenceSpec) -> SequenceContent:
    """Rebuild the scene, the placed motions and the camera track of ``spec`` (deterministic)."""
    scene = scene_from_dict(spec.scene, search=spec.search, file=spec.file)
    body = get_body_model(spec.body_model)
    people = []
    for i, p in enumerate(spec.people):
        phen = np.asarray(p.phenotype, dtype=np.float64)
        raw = rebuild_motion(p.motion_source, body.rest_joints(phen), search=spec.search, file=spec.file,
                             key=f"people.{i}.motion_source")
        if raw.n_frames != spec.n_frames:
            raise HCMInputError(f"{spec.name}: motion {p.motion_id!r} has {raw.n_frames} frames, "
                                f"expected n_frames={spec.n_frames}")
        go, bp, tr = place_motion(raw, phen, p.yaw, p.pivot, p.offset, scene.terrain_height, body_model=body)
        people.append(PersonContent(p, go, bp, tr))
    joints = tuple(body.joints(q.phenotype, q.global_orient, q.body_pose, q.transl) for q in people)
    cam = camera_from_dict(spec.camera)
    track = cam.trajectory(Subject(joints, target=spec.camera_target), n_frames=spec.n_frames, fps=spec.fps,
                           width=spec.width, height=spec.height)
    return SequenceContent(spec, scene, people, track)
