"""Fuzzed readers (issue 16): every reader of a project file format, fed broken files.

Valid files are written once per module with the project's own writers (``hcm.fixtures``,
``write_prediction``, ``write_observations``, ``write_spec``, ``save_motion``, ``write_bvh``, hcm-eval's
results, ``write_static_scene`` of a procedural and of a user-like scene, ``write_depth_exr``); each example
copies one reader's folder and breaks one file in it:

* ``raw``: the file replaced by random bytes, truncated at a random offset, or with random bytes
  overwritten (zip headers, CRCs, numbers);
* ``structured``: for ``.npz`` a key dropped, renamed or added, a dtype changed (float → int, str,
  object, bool, complex), a shape changed (extra axis, wrong length, empty, scalar), NaN/inf or extreme
  values put in; for JSON keys dropped or renamed, types changed (str ↔ number ↔ list ↔ null ↔ object),
  values nested wrongly, huge or negative numbers, NaN; for text formats (BVH, ASF/AMC, TUM) tokens
  replaced, lines dropped or repeated; for the depth EXR another valid OpenEXR file: the channel renamed
  or joined by others, half or uint pixels, another size, NaN or negative depths, tiles.

Some readers are called with what their callers do next, since a file they accept must be usable:
``read_static_scene`` with the terrain, obstacle and navigable queries of hcm-perceive and hcm-check;
``load_entries`` (hcm-leaderboard's reader) with the Markdown board of the two results it reads.

The only allowed outcomes are a valid object or the project's :class:`~hcm.errors.HCMInputError`
whose message is one line; any other exception (KeyError, ValueError, TypeError, zipfile errors,
numpy errors, ...) fails the test. An ``.npz`` is read without pickles: an object array is refused and
never unpickled (:func:`test_a_pickled_npz_is_refused_not_executed`).

Examples: ``HCM_FUZZ_EXAMPLES`` per reader and strategy (default 50: 15 readers x 2 strategies =
1500 examples, derandomized so CI is deterministic). For a longer run::

    HCM_FUZZ_EXAMPLES=2000 .venv/bin/python -m pytest tests/test_fuzz_readers.py
"""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_motion_utils import REST, random_motion

from hcm.errors import HCMInputError

EXAMPLES = int(os.environ.get("HCM_FUZZ_EXAMPLES", "50"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
CMU = Path(__file__).resolve().parents[2] / "shared" / "data" / "cmu" / "02"
SEQ = "seq_00000"
N_FRAMES = 12


@dataclass(frozen=True)
class Reader:
    """A reader: the files (relative to its folder) the fuzzer breaks and how it is called."""

    files: tuple[str, ...]
    call: Callable[[Path], object]


def _observations(seq, rng: np.random.Generator):
    from hcm.io.observations import ObservedTrack, SequenceObservations, Slam

    tracks = []
    for i, p in enumerate(seq.people):
        T = len(p.frames)
        kp = np.concatenate([np.nan_to_num(p.joints_2d), rng.uniform(0, 1, (T, 24, 1))], axis=-1)
        tracks.append(ObservedTrack(track_id=3 + i, frames=p.frames, bbox=p.bbox, keypoints_2d=kp,
                                    cam_global_orient=p.global_orient, body_pose=p.body_pose,
                                    cam_transl=p.transl, phenotype=np.tile(p.phenotype, (T, 1))))
    cams = seq.camera
    points = rng.normal(size=(20, 3))
    point_obs = np.stack([rng.integers(0, seq.n_frames, 30), rng.integers(0, 20, 30),
                          rng.uniform(0, 160, 30), rng.uniform(0, 90, 30)], axis=-1).astype(np.float64)
    slam = Slam.from_trajectory(cams, points, point_obs, registered=np.ones(seq.n_frames, dtype=bool))
    return SequenceObservations(name=seq.name, tracks=tracks, slam=slam, meta={"body_model": "anny"},
                                K=cams.K, image_size=(160, 90))


def _user_static_scene():
    """A user scene's static scene as plain arrays: a 4 m grid terrain, no primitives, two closed meshes
    (tetrahedra), so the mesh keys and their offsets have something to break."""
    from hcm.io.scene import GridTerrain, Mesh, NavCells, Primitives, StaticScene

    tetra = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    faces = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]], dtype=np.int64)
    heights = np.add.outer(np.linspace(0.0, 0.3, 8), np.linspace(0.0, 0.2, 8))
    return StaticScene(id="user/yard", family="user", extent=(-2.0, -2.0, 2.0, 2.0), indoor=False,
                       terrain=GridTerrain((-2.0, -2.0), 0.5, heights), primitives=Primitives(),
                       meshes=[Mesh(tetra, faces), Mesh(tetra + [1.5, 0.0, 0.0], faces)], mesh_spacing=0.25,
                       navigable=NavCells((-2.0, -2.0), 0.5, np.ones((8, 8), dtype=bool)))


QUERY_XY = np.array([[0.0, 0.0], [1.3, -0.7], [-5.0, 40.0]])


def _read_and_query_static_scene(folder: Path):
    """``read_static_scene``, then the queries hcm-perceive and hcm-check ask of what it returns: a file the
    reader accepts must answer them."""
    from hcm.io.scene import STATIC_SCENE_FILE, read_static_scene

    scene = read_static_scene(folder / STATIC_SCENE_FILE)
    points = np.concatenate([QUERY_XY, np.full((3, 1), 0.5)], axis=1)
    return scene.terrain_height(QUERY_XY), scene.obstacle_distance(points), scene.is_navigable(QUERY_XY)


def _build(root: Path) -> dict[str, Reader]:
    """Write one valid instance of every format under ``root``; return the readers, by name."""
    from evaluation.evaluate import evaluate
    from evaluation.leaderboard import load_entries, markdown_board, read_results
    from generator.scenes import sample_scene
    from generator.scenes.static import static_scene
    from generator.spec import GeneratorConfig, make_spec, read_spec, write_spec
    from hcm.fixtures import make_dataset, make_prediction, write_predictions
    from hcm.io.atomic import write_json
    from hcm.io.dataset import Dataset
    from hcm.io.frames import read_depth_exr, write_depth_exr
    from hcm.io.observations import read_observations, read_observations_record, write_observations, \
        write_observations_record
    from hcm.io.predictions import read_prediction
    from hcm.io.scene import STATIC_SCENE_FILE, write_static_scene
    from hcm.io.tum import read_tum
    from hcm.motion import load_amass, load_bvh, load_cmu, write_bvh
    from hcm.motion.core import load_motion, save_motion
    from hcm.motion.ground import put_on_ground

    rng = np.random.default_rng(16)
    seqs = make_dataset(root / "dataset", rng, n_sequences=1, n_frames=N_FRAMES, n_people=2)
    seq = seqs[0]
    write_predictions(root / "prediction", [make_prediction(seq, rng, joint_noise=0.02, with_gt_person=True)])
    write_observations(root / "observations" / SEQ, _observations(seq, rng))
    write_observations_record(root / "observations", {"dataset": "gt", "seed": 0})
    results = evaluate(root / "prediction", root / "dataset", n_bootstrap=20, seed=0).to_dict()
    (root / "results").mkdir()
    write_json(root / "results" / "results.json", results, sort_keys=False)
    (root / "spec").mkdir()
    write_spec(root / "spec" / "spec.json",
               make_spec(GeneratorConfig(seed=1, n_frames=24, width=160, height=90, people=(1, 2)), 0))
    motion = put_on_ground(random_motion(np.random.default_rng(3), T=16, fps=30.0, scale=0.5), REST, floor_z=0.0)
    (root / "motion").mkdir()
    save_motion(root / "motion" / "motion.npz", motion)
    (root / "bvh").mkdir()
    write_bvh(root / "bvh" / "clip.bvh", motion, REST)
    T = 12
    poses = np.zeros((T, 156))
    poses[:, 0] = np.pi / 2
    poses[:, 66:] = rng.normal(0, 0.3, size=(T, 90))
    trans = np.stack([np.linspace(0, 1, T), np.zeros(T), np.full(T, 0.9)], axis=1)
    (root / "amass").mkdir()
    np.savez(root / "amass" / "clip.npz", poses=poses, trans=trans, betas=np.zeros(16), gender="neutral",
             mocap_framerate=60.0)

    (root / "static_scene").mkdir()
    write_static_scene(root / "static_scene" / STATIC_SCENE_FILE,
                       static_scene(sample_scene("plaza", np.random.default_rng(0))))
    (root / "static_scene_user").mkdir()
    write_static_scene(root / "static_scene_user" / STATIC_SCENE_FILE, _user_static_scene())
    (root / "depth").mkdir()
    depth = np.linspace(1.0, 9.0, 12 * 16, dtype=np.float32).reshape(12, 16)
    depth[0, :3] = np.inf  # no hit
    write_depth_exr(root / "depth" / "000000.exr", depth)
    (root / "leaderboard").mkdir()
    for name, method in (("a.json", "direct"), ("b.json", "other")):
        write_json(root / "leaderboard" / name, {"method": method, **results}, sort_keys=False)

    body = {"rest_joints": REST, "floor_z": 0.0}
    readers = {
        "prediction": Reader((f"{SEQ}.npz",),
                             lambda d: read_prediction(d / f"{SEQ}.npz", n_frames=N_FRAMES, n_people=2)),
        "dataset": Reader(("index.json", f"{SEQ}/meta.json", f"{SEQ}/camera.npz", f"{SEQ}/people.npz"),
                          lambda d: Dataset(d).sequence(SEQ)),
        "tum": Reader((f"{SEQ}/camera_tum.txt",), lambda d: read_tum(d / SEQ / "camera_tum.txt")),
        "observations": Reader(tuple(f"{SEQ}/{f}" for f in ("intrinsics.npz", "tracks.npz", "slam.npz", "meta.json")),
                               lambda d: read_observations(d / SEQ, n_frames=N_FRAMES)),
        "observations_record": Reader(("observations.json",), read_observations_record),
        "results": Reader(("results.json",), lambda d: read_results(d / "results.json")),
        "spec": Reader(("spec.json",), lambda d: read_spec(d / "spec.json")),
        "motion": Reader(("motion.npz",), lambda d: load_motion(d / "motion.npz")),
        "amass": Reader(("clip.npz",), lambda d: load_amass(d / "clip.npz", **body)),
        "bvh": Reader(("clip.bvh",), lambda d: load_bvh(d / "clip.bvh", **body)),
        "static_scene": Reader((STATIC_SCENE_FILE,), _read_and_query_static_scene),
        "static_scene_user": Reader((STATIC_SCENE_FILE,), _read_and_query_static_scene),
        "depth": Reader(("000000.exr",), lambda d: read_depth_exr(d / "000000.exr")),
        "leaderboard": Reader(("a.json", "b.json"),
                              lambda d: markdown_board(load_entries([d / "a.json", d / "b.json"]))),
    }
    if (CMU / "02.asf").is_file():
        (root / "cmu").mkdir()
        shutil.copy(CMU / "02.asf", root / "cmu" / "02.asf")
        lines = (CMU / "02_01.amc").read_text().splitlines()
        header = next(i for i, ln in enumerate(lines) if ln.strip() == "1")
        frame_len = next(i for i, ln in enumerate(lines[header + 1:]) if ln.strip().isdigit()) + 1
        (root / "cmu" / "02_01.amc").write_text("\n".join(lines[:header + 6 * frame_len]) + "\n")
        readers["cmu"] = Reader(("02.asf", "02_01.amc"),
                                lambda d: load_cmu(d / "02_01.amc", d / "02.asf", **body))
    for name, reader in readers.items():  # the copies the examples start from must be valid
        folder = {"tum": "dataset", "observations_record": "observations"}.get(name, name)
        reader.call(root / folder)
    return readers


FOLDERS = {"tum": "dataset", "observations_record": "observations"}
NAMES = ["prediction", "dataset", "tum", "observations", "observations_record", "results", "spec", "motion",
         "amass", "bvh", "cmu", "static_scene", "static_scene_user", "depth", "leaderboard"]


class Valid(tuple):
    """``(root, readers)``; a short repr, as Hypothesis prints it with every failing example."""

    def __repr__(self) -> str:
        return f"<valid files under {self[0]}>"


@pytest.fixture(scope="module")
def valid(tmp_path_factory) -> Valid:
    root = tmp_path_factory.mktemp("fuzz_valid")
    return Valid((root, _build(root)))


# ------------------------------------------------------------------------------------ mutations

NUMBERS = st.sampled_from([0, -1, 1, 2, 10**12, -(10**12), 10**400, 1e308, -1e308, 0.5, -0.0])
JSON_VALUES = st.one_of(
    st.none(), st.booleans(), NUMBERS, st.just(float("nan")), st.just(float("inf")),
    st.text(max_size=8), st.just("seq_00000"), st.just("../x"), st.just([]), st.just({}),
    st.lists(st.integers(-3, 3), max_size=3), st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
)


def raw_mutation(data: st.DataObject, blob: bytes) -> bytes:
    how = data.draw(st.sampled_from(["bytes", "truncate", "overwrite"]), label="raw")
    if how == "bytes":
        prefix = data.draw(st.sampled_from([b"", b"PK\x03\x04", b"\x93NUMPY", b"{", b"HIERARCHY\n"]))
        return prefix + data.draw(st.binary(max_size=512))
    if how == "truncate":
        return blob[:data.draw(st.integers(0, max(0, len(blob) - 1)), label="cut")]
    out = bytearray(blob)
    for _ in range(data.draw(st.integers(1, 8), label="n_bytes")):
        i = data.draw(st.integers(0, len(out) - 1), label="at")
        out[i] = data.draw(st.integers(0, 255))
    return bytes(out)


def _load_arrays(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def npz_mutation(data: st.DataObject, path: Path) -> None:
    arrays = _load_arrays(path)
    keys = sorted(arrays)
    key = data.draw(st.sampled_from(keys), label="key")
    a = arrays[key]
    op = data.draw(st.sampled_from(["drop", "rename", "add", "dtype", "shape", "nonfinite", "values"]), label="op")
    if op == "drop":
        del arrays[key]
    elif op == "rename":
        arrays[data.draw(st.sampled_from([key + "_x", "x" + key, key.upper(), "t99_" + key, "p9_frames"]))] = \
            arrays.pop(key)
    elif op == "add":
        arrays[data.draw(st.sampled_from(["extra", "t7_frames", "p5_frames", "__", "track_ids_"]))] = \
            data.draw(st.sampled_from([np.zeros(3), np.array("s"), np.arange(4)]))
    elif op == "dtype":
        to = data.draw(st.sampled_from(["int", "float32", "str", "object", "bool", "complex", "uint8", "bytes"]))
        if to == "object":
            arrays[key] = np.array([object()] * max(1, a.size), dtype=object)[:a.size].reshape(a.shape) \
                if a.size else np.empty(a.shape, dtype=object)
        else:
            dtype = {"int": np.int64, "float32": np.float32, "str": np.str_, "bool": bool, "complex": np.complex128,
                     "uint8": np.uint8, "bytes": np.bytes_}[to]
            with warnings.catch_warnings(), np.errstate(all="ignore"):
                warnings.simplefilter("ignore")
                try:
                    arrays[key] = np.nan_to_num(a).astype(dtype) if a.dtype.kind in "fc" and to in ("int", "uint8") \
                        else a.astype(dtype)
                except (ValueError, TypeError):  # a string that is no number
                    arrays[key] = np.zeros(a.shape, dtype)
    elif op == "shape":
        how = data.draw(st.sampled_from(["extra_axis", "shorter", "longer", "empty", "scalar", "flat", "swap"]))
        if how == "extra_axis":
            arrays[key] = a[None]
        elif how == "shorter" and a.ndim:
            arrays[key] = a[:-1]
        elif how == "longer" and a.ndim:
            arrays[key] = np.concatenate([a, a[:1]]) if len(a) else np.zeros((1, *a.shape[1:]), a.dtype)
        elif how == "empty":
            arrays[key] = np.zeros((0, *a.shape[1:]), a.dtype)
        elif how == "scalar":
            arrays[key] = np.array(a.flat[0] if a.size else 0, dtype=a.dtype)
        elif how == "flat":
            arrays[key] = a.reshape(-1)
        elif how == "swap" and a.ndim >= 2:
            arrays[key] = np.swapaxes(a, 0, -1)
        else:
            arrays[key] = np.zeros((2, 2, 2))
    elif op == "nonfinite" and a.dtype.kind == "f" and a.size:
        b = a.copy()
        b.flat[data.draw(st.integers(0, a.size - 1))] = data.draw(st.sampled_from([np.nan, np.inf, -np.inf]))
        arrays[key] = b
    elif a.size and a.dtype.kind in "iufb":
        b = a.copy()
        value = data.draw(st.sampled_from([0, -1, 1, 2, 10**9, -(10**9), np.iinfo(np.int64).max,
                                           np.iinfo(np.int64).min, 1e300, -1e300, 0.5]))
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            try:
                b.flat[data.draw(st.integers(0, a.size - 1))] = value
            except (OverflowError, ValueError):
                b = np.full(a.shape, value)
        if data.draw(st.booleans(), label="everywhere"):
            b = np.full(a.shape, b.flat[0], dtype=b.dtype)
        arrays[key] = b
    path.unlink()
    with open(path, "wb") as f:  # np.savez pickles object arrays: exactly what a reader must refuse
        np.savez(f, **arrays)


def _json_paths(obj, prefix=()):
    yield prefix
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _json_paths(v, (*prefix, k))
    elif isinstance(obj, list):
        for i, v in enumerate(obj[:4]):
            yield from _json_paths(v, (*prefix, i))


def json_mutation(data: st.DataObject, path: Path) -> None:
    obj = json.loads(path.read_text())
    where = data.draw(st.sampled_from(list(_json_paths(obj))), label="where")
    op = data.draw(st.sampled_from(["replace", "drop", "rename", "nest", "add"]), label="op")
    if not where:
        parent, last = None, None
    else:
        parent = obj
        for k in where[:-1]:
            parent = parent[k]
        last = where[-1]
    current = obj if parent is None else parent[last]
    if op == "replace" or parent is None and op in ("drop", "rename"):
        new = data.draw(JSON_VALUES, label="value")
        if isinstance(current, (int, float)) and not isinstance(current, bool) and data.draw(st.booleans()):
            new = -current if current else -1
        if isinstance(current, str) and data.draw(st.booleans()):
            new = current + data.draw(st.text(max_size=3)) if isinstance(new, str) else new
    elif op == "nest":
        new = data.draw(st.sampled_from([[current], {"value": current}, [[current]]]))
    elif op == "add" and isinstance(current, dict):
        new = {**current, data.draw(st.sampled_from(["extra", "", "id", "name"])): data.draw(JSON_VALUES)}
    elif op == "add" and isinstance(current, list):
        new = [*current, data.draw(JSON_VALUES)] if data.draw(st.booleans()) else current + current
    else:
        new = current
    if parent is None:
        obj = new
    elif op == "drop":
        del parent[last]
    elif op == "rename" and isinstance(parent, dict):
        parent[str(last) + data.draw(st.sampled_from(["_", "x", " "]))] = parent.pop(last)
    else:
        parent[last] = new
    path.write_text(json.dumps(obj, allow_nan=True))


def text_mutation(data: st.DataObject, path: Path) -> None:
    lines = path.read_text().splitlines()
    for _ in range(data.draw(st.integers(1, 3), label="n_edits")):
        i = data.draw(st.integers(0, len(lines) - 1), label="line")
        op = data.draw(st.sampled_from(["token", "drop", "repeat", "blank"]), label="op")
        if op == "token":
            tokens = lines[i].split() or [""]
            j = data.draw(st.integers(0, len(tokens) - 1))
            tokens[j] = data.draw(st.one_of(
                st.sampled_from(["nan", "inf", "-1", "0", "1e400", "-1e308", "}", "{", "ROOT", "JOINT", "End",
                                 "CHANNELS", "OFFSET", "MOTION", "Frames:", ":", "begin", "end", "9999999999",
                                 "x", ""]),
                st.text(max_size=6)))
            lines[i] = " ".join(tokens)
        elif op == "drop":
            del lines[i]
            if not lines:
                lines = [""]
        elif op == "repeat":
            lines.insert(i, lines[i])
        else:
            lines[i] = ""
    path.write_text("\n".join(lines) + "\n", errors="surrogatepass")


def exr_mutation(data: st.DataObject, path: Path) -> None:
    """The depth EXR written again as another valid OpenEXR file that breaks the depth format: the channel
    renamed or joined by others, another pixel type, another size, NaN or negative depths, tiles."""
    import OpenEXR

    with OpenEXR.File(str(path)) as f:
        z = np.array(f.parts[0].channels["Z"].pixels)
    channels: dict[str, np.ndarray] = {"Z": z}
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    op = data.draw(st.sampled_from(["rename", "add", "dtype", "shape", "values", "tiled"]), label="op")
    if op == "rename":
        channels = {data.draw(st.sampled_from(["Y", "R", "z", "Z.depth", "depth.Z"])): z}
    elif op == "add":
        channels[data.draw(st.sampled_from(["R", "A", "Zback"]))] = z.copy()
    elif op == "dtype":
        to = data.draw(st.sampled_from([np.float16, np.uint32]))
        channels["Z"] = np.nan_to_num(z, posinf=0.0).astype(to)
    elif op == "shape":
        channels["Z"] = np.ascontiguousarray(data.draw(st.sampled_from([z[:1, :1], z[:, :1], z.T, z[:1]])))
    elif op == "values":
        b = z.copy()
        b.flat[data.draw(st.integers(0, z.size - 1))] = data.draw(st.sampled_from([np.nan, -np.inf, -1.0, 0.0]))
        channels["Z"] = b
    else:
        tiles = OpenEXR.TileDescription()
        tiles.xSize, tiles.ySize, tiles.mode = 4, 4, OpenEXR.ONE_LEVEL
        header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.tiledimage, "tiles": tiles}
    path.unlink()
    with OpenEXR.File(header, channels) as f:
        f.write(str(path))


def structured_mutation(data: st.DataObject, path: Path) -> None:
    if path.suffix == ".npz":
        npz_mutation(data, path)
    elif path.suffix == ".exr":
        exr_mutation(data, path)
    elif path.suffix == ".json":
        json_mutation(data, path)
    else:
        text_mutation(data, path)


# ------------------------------------------------------------------------------------ the property


def check_reader(valid, name: str, data: st.DataObject, mutate: Callable[[st.DataObject, Path], None]) -> None:
    root, readers = valid
    if name not in readers:
        pytest.skip(f"CMU clips not found at {CMU}")
    reader = readers[name]
    with tempfile.TemporaryDirectory(dir=root) as tmp:
        folder = Path(tmp) / "case"
        shutil.copytree(root / FOLDERS.get(name, name), folder)
        target = folder / data.draw(st.sampled_from(reader.files), label="file")
        mutate(data, target)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # a warning is not an outcome; exceptions are
                reader.call(folder)
        except HCMInputError as exc:
            message = str(exc)
            assert message and "\n" not in message and "\r" not in message, f"a multi-line error: {message!r}"


def _raw(data: st.DataObject, path: Path) -> None:
    path.write_bytes(raw_mutation(data, path.read_bytes()))


@pytest.mark.parametrize("name", NAMES)
@FUZZ
@given(data=st.data())
def test_raw_bytes_and_truncations_give_a_result_or_a_one_line_error(valid, name, data):
    check_reader(valid, name, data, _raw)


@pytest.mark.parametrize("name", NAMES)
@FUZZ
@given(data=st.data())
def test_key_shape_dtype_and_type_mutations_give_a_result_or_a_one_line_error(valid, name, data):
    check_reader(valid, name, data, structured_mutation)


class _Boom:
    """Unpickling this writes a file: a reader that allowed pickles would run it."""

    marker: Path | None = None

    def __reduce__(self):
        return (Path.write_text, (self.marker, "executed"))


@pytest.mark.parametrize("name,key", [("prediction", "track_ids"), ("dataset", "K"), ("observations", "K"),
                                      ("motion", "global_orient"), ("amass", "poses")])
def test_a_pickled_npz_is_refused_not_executed(valid, tmp_path, name, key):
    root, readers = valid
    folder = tmp_path / "case"
    shutil.copytree(root / name, folder)
    target = next(folder / f for f in readers[name].files if f.endswith(".npz") and
                  key in _load_arrays(folder / f))
    boom = _Boom()
    boom.marker = tmp_path / "executed.txt"
    arrays = _load_arrays(target)
    arrays[key] = np.array([boom], dtype=object)
    target.unlink()
    np.savez(target, **arrays)
    with pytest.raises(HCMInputError) as err:
        readers[name].call(folder)
    assert "\n" not in str(err.value) and target.name in str(err.value)
    assert not boom.marker.exists()


# ------------------------------------------------------------------- what the fuzzer found (issue 16)


def _case(valid, tmp_path, name: str) -> tuple[Path, Reader]:
    root, readers = valid
    if name not in readers:
        pytest.skip(f"CMU clips not found at {CMU}")
    shutil.copytree(root / FOLDERS.get(name, name), tmp_path / "case")
    return tmp_path / "case", readers[name]


def _resave(path: Path, **changes) -> None:
    arrays = {**_load_arrays(path), **changes}
    path.unlink()
    np.savez(path, **arrays)


@pytest.mark.parametrize("name,file,key,value", [
    ("amass", "clip.npz", "mocap_framerate", np.array(60 + 0j)),  # was a TypeError from float()
    ("amass", "clip.npz", "poses", np.zeros((12, 156), dtype=str)),  # was a ValueError from astype
    ("motion", "motion.npz", "fps", np.array(30 + 0j)),  # was a TypeError from float()
    ("motion", "motion.npz", "fps", np.array([30.0, 30.0])),  # was a TypeError (not a scalar)
    ("motion", "motion.npz", "transl", np.full((16, 3), "x")),  # was a ValueError from astype
])
def test_npz_values_of_the_wrong_kind_name_the_key(valid, tmp_path, name, file, key, value):
    folder, reader = _case(valid, tmp_path, name)
    _resave(folder / file, **{key: value})
    with pytest.raises(HCMInputError, match=rf"{file}: key '{key}'"):
        reader.call(folder)


def test_a_spec_number_too_large_for_a_float_is_a_format_error(valid, tmp_path):
    """JSON allows 10**400; float() of it was an OverflowError out of Look (people[0].look.hair)."""
    folder, reader = _case(valid, tmp_path, "spec")
    spec = json.loads((folder / "spec.json").read_text())
    spec["people"][0]["look"]["hair"][0] = 10**400
    (folder / "spec.json").write_text(json.dumps(spec))
    with pytest.raises(HCMInputError, match=r"spec\.json.*hair"):
        reader.call(folder)


@pytest.mark.parametrize("edit,match", [
    (lambda asf: asf.replace("name lfemur", "name"), r"bone #\d+.*'name'"),  # was an IndexError
    (lambda asf: asf.replace(":hierarchy\n  begin\n", ":hierarchy\n  begin\n    lfemur root\n"),
     r":hierarchy.*a tree rooted at 'root'"),  # was a misleading "unknown bone" error from the AMC
])
def test_asf_bone_without_a_name_or_a_cyclic_hierarchy_is_refused(valid, tmp_path, edit, match):
    folder, reader = _case(valid, tmp_path, "cmu")
    asf = folder / "02.asf"
    asf.write_text(edit(asf.read_text()))
    with pytest.raises(HCMInputError) as err:
        reader.call(folder)
    assert "02.asf: key" in str(err.value) and re.search(match, str(err.value))
