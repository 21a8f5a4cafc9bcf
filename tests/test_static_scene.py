"""scene_static.npz (hcm.io.scene): the self-contained static scene of a sequence. Its queries answer bit
for bit as the generator's scene model (procedural families and a user scene); bad files name the file
and the key; and a dataset travels: moved to another folder with the user's scene file deleted,
hcm-perceive and hcm-check give the same results as before."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from generator.scenes import SCENE_FAMILIES, sample_scene
from generator.scenes.static import static_scene
from hcm.errors import FormatError, HCMInputError
from hcm.io.atomic import write_npz
from hcm.io.scene import STATIC_SCENE_FILE, GridTerrain, WaveTerrain, read_static_scene, write_static_scene
from hcm.io.validate import load_npz

#: A user scene: a 24 m ground with a 4 m ramp up to 1 m, a 16 m NavArea, a closed 2 m box, an open
#: sheet (a canopy, no inside).
USER_SCENE = textwrap.dedent("""\
    #usda 1.0
    (
        defaultPrim = "World"
        metersPerUnit = 1
        upAxis = "Z"
    )
    def Xform "World"
    {
        def Mesh "Ground"
        {
            int[] faceVertexCounts = [4, 4]
            int[] faceVertexIndices = [0, 1, 2, 3, 1, 4, 5, 2]
            point3f[] points = [(-12, -12, 0), (8, -12, 0), (8, 12, 0), (-12, 12, 0), (12, -12, 1), (12, 12, 1)]
        }
        def Mesh "NavArea"
        {
            int[] faceVertexCounts = [4]
            int[] faceVertexIndices = [0, 1, 2, 3]
            point3f[] points = [(-8, -8, 0), (8, -8, 0), (8, 8, 0), (-8, 8, 0)]
        }
        def Mesh "Block"
        {
            int[] faceVertexCounts = [4, 4, 4, 4, 4, 4]
            int[] faceVertexIndices = [0, 3, 2, 1, 4, 5, 6, 7, 0, 1, 5, 4, 1, 2, 6, 5, 2, 3, 7, 6, 3, 0, 4, 7]
            point3f[] points = [(2, 2, 0), (4, 2, 0), (4, 4, 0), (2, 4, 0), (2, 2, 2), (4, 2, 2), (4, 4, 2), (2, 4, 2)]
        }
        def Mesh "Canopy"
        {
            int[] faceVertexCounts = [4]
            int[] faceVertexIndices = [0, 1, 2, 3]
            point3f[] points = [(-6, -6, 3), (-3, -6, 3), (-3, -3, 3.5), (-6, -3, 3.5)]
        }
    }
    """)


def _random_queries(extent, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """``xy (n, 2)`` over the extent and 3 m beyond it, ``points (n, 3)`` from 1 m below to 6 m above 0."""
    rng = np.random.default_rng(seed)
    x0, y0, x1, y1 = extent
    xy = np.column_stack([rng.uniform(x0 - 3, x1 + 3, n), rng.uniform(y0 - 3, y1 + 3, n)])
    return xy, np.column_stack([xy, rng.uniform(-1.0, 6.0, n)])


def _assert_same_answers(scene, static, n: int = 4000, seed: int = 0) -> None:
    xy, p = _random_queries(scene.extent, n, seed)
    assert static.extent == tuple(scene.extent) and static.id == scene.id and static.family == scene.family
    assert static.indoor == scene.indoor
    # Exact: the same height field (analytic, or the same grid and bilinear rule), the same primitives,
    # the same obstacle meshes and sample spacing.
    np.testing.assert_array_equal(static.terrain_height(xy), scene.terrain_height(xy))
    d = scene.obstacle_distance(p)
    np.testing.assert_array_equal(static.obstacle_distance(p), d)
    np.testing.assert_array_equal(static.is_navigable(xy), scene.is_navigable(xy))
    return d


@pytest.mark.parametrize("family", SCENE_FAMILIES)
def test_procedural_family_answers_bit_for_bit(family, tmp_path):
    scene = sample_scene(family, np.random.default_rng(5))
    write_static_scene(tmp_path / STATIC_SCENE_FILE, static_scene(scene))
    back = read_static_scene(tmp_path / STATIC_SCENE_FILE)
    assert isinstance(back.terrain, WaveTerrain) and len(back.primitives) == len(scene.obstacles) and not back.meshes
    d = _assert_same_answers(scene, back, seed=SCENE_FAMILIES.index(family))
    assert (d < 0).any() or family == "courtyard"  # some points inside obstacles


@pytest.fixture(scope="module")
def user_scene_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("user") / "ramp_yard.usda"
    path.write_text(USER_SCENE)
    return path


def test_user_scene_answers_bit_for_bit(user_scene_file, tmp_path):
    from generator.scenes.user import load_user_scene

    scene = load_user_scene(user_scene_file)
    write_static_scene(tmp_path / STATIC_SCENE_FILE, static_scene(scene))
    user_scene_file.rename(user_scene_file.with_suffix(".gone"))  # the file is not needed to read it back
    try:
        back = read_static_scene(tmp_path / STATIC_SCENE_FILE)
    finally:
        user_scene_file.with_suffix(".gone").rename(user_scene_file)
    assert isinstance(back.terrain, GridTerrain) and len(back.meshes) == 2 and not len(back.primitives)
    assert back.obstacles.spacing == scene.obstacles.spacing and len(back.obstacles.closed) == 1  # the block
    d = _assert_same_answers(scene, back, n=6000)
    assert np.isfinite(d).all()
    # Near the block and the canopy: inside, on and just off the surfaces.
    rng = np.random.default_rng(2)
    near = np.concatenate([rng.uniform([1.5, 1.5, -0.5], [4.5, 4.5, 2.5], (2000, 3)),
                           rng.uniform([-6.5, -6.5, 2.5], [-2.5, -2.5, 4.0], (2000, 3))])
    dn = scene.obstacle_distance(near)
    np.testing.assert_array_equal(back.obstacle_distance(near), dn)
    assert (dn < 0).sum() > 500 and (np.abs(dn) < 0.05).sum() > 100
    xy, _ = _random_queries(scene.extent, 500, 1)
    ramp = xy[(xy[:, 0] > 8.1) & (xy[:, 0] < 11.9) & (np.abs(xy[:, 1]) < 11.9)]
    np.testing.assert_allclose(back.terrain_height(ramp), (ramp[:, 0] - 8.0) / 4.0, atol=1e-9)


@pytest.fixture
def good_file(tmp_path) -> Path:
    path = tmp_path / "seq_00000" / STATIC_SCENE_FILE
    write_static_scene(path, static_scene(sample_scene("plaza", np.random.default_rng(0))))
    return path


@pytest.mark.parametrize("key, damage, expected", [
    ("schema", lambda z: z.update(schema=np.asarray("hcm-static-scene/9")), "hcm-static-scene/1"),
    ("extent", lambda z: z.pop("extent"), "missing"),
    ("extent", lambda z: z.update(extent=np.zeros(3)), "shape"),
    ("extent", lambda z: z.update(extent=np.array([5.0, 0.0, -5.0, 1.0])), "xmin <= xmax"),
    ("terrain_kind", lambda z: z.update(terrain_kind=np.asarray("mesh")), "one of"),
    ("terrain_waves", lambda z: z.update(terrain_waves=np.full((2, 4), np.nan)), "finite"),
    ("primitive_center", lambda z: z.update(primitive_center=z["primitive_center"][:-1]), "shape"),
    ("primitive_shape", lambda z: z.update(primitive_shape=np.array(["cone"] * len(z["primitive_shape"]))),
     "shapes among"),
    ("colour", lambda z: z.update(colour=np.zeros(3)), "unknown key"),
    ("navigable_cell", lambda z: z.update(navigable_cell=np.asarray(0.0)), "positive"),
    ("mesh_faces", lambda z: z.update(mesh_vertices=np.zeros((3, 3)), mesh_faces=np.array([[0, 1, 3]]),
                                      mesh_vertex_offsets=np.array([0, 3]), mesh_face_offsets=np.array([0, 1])),
     "its own vertices"),
    ("mesh_face_offsets", lambda z: z.update(mesh_face_offsets=np.array([3])), "offsets from 0 to 0"),
    # Found by tests/test_fuzz_readers.py: both read, then the first query was an IndexError, or a MemoryError
    # (a sliver triangle with a vertex 1e9 m out asked for 1e15 surface samples).
    ("navigable_cells", lambda z: z.update(navigable_cells=np.zeros((0, 4), dtype=bool)), "a non-empty grid"),
    ("mesh_vertices", lambda z: z.update(mesh_vertices=np.array([[0.0, 0, 0], [1e9, 0, 0], [0, 1, 0]]),
                                         mesh_faces=np.array([[0, 1, 2]]), mesh_vertex_offsets=np.array([0, 3]),
                                         mesh_face_offsets=np.array([0, 1])), "at most 30,000,000 surface samples"),
])
def test_bad_file_names_file_and_key(good_file, key, damage, expected):
    z = dict(load_npz(good_file))
    damage(z)
    write_npz(good_file, z)
    with pytest.raises(FormatError, match=expected) as e:
        read_static_scene(good_file)
    assert e.value.file == str(good_file) and e.value.key == key


def test_unreadable_and_missing_files(tmp_path):
    with pytest.raises(FormatError, match="no such file"):
        read_static_scene(tmp_path / STATIC_SCENE_FILE)
    (tmp_path / STATIC_SCENE_FILE).write_bytes(b"PK\x03\x04 not a zip")
    with pytest.raises(FormatError, match="readable pickle-free"):
        read_static_scene(tmp_path / STATIC_SCENE_FILE)
    static = static_scene(sample_scene("plaza", np.random.default_rng(0)))
    with pytest.raises(HCMInputError, match=r"xy: expected an array of shape \(N, 2\)"):
        static.terrain_height(np.zeros((3, 3)))
    with pytest.raises(HCMInputError, match=r"points: expected an array of shape \(N, 3\)"):
        static.obstacle_distance(np.zeros((3, 2)))


# --------------------------------------------------------------------------------------------- travel
TINY = ["--frames", "8", "--resolution", "160x90", "--quality", "preview", "--people", "1-1", "--camera", "static",
        "--quiet"]


def _tree(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def _perceive_and_check(dataset: Path, obs: Path, report: Path) -> tuple[int, int]:
    from baselines.perceive_cli import main as perceive
    from generator.check_cli import main as check

    return perceive([str(dataset), "--out", str(obs), "--seed", "3"]), check([str(dataset), "--json", str(report)])


def _figures(report: Path) -> dict:
    d = json.loads(report.read_text())
    return {s["name"]: s["figures"] for s in d["sequences"]}


@pytest.mark.slow
def test_a_dataset_travels_without_the_user_scene_file(tmp_path, capsys, monkeypatch):
    """Generate a 1-sequence user-scene dataset; perceive and check it; move it to another folder and
    delete the user's .usda; perceive and check again: the same observation bytes (observations.json
    differs by the dataset's path only) and the same hcm-check figures, passing."""
    source = tmp_path / "scenes" / "yard.usda"
    source.parent.mkdir()
    source.write_text(USER_SCENE)
    here = tmp_path / "here" / "ds"
    r = subprocess.run([sys.executable, "-m", "generator.cli", "--out", str(here), *TINY, "--n", "1", "--seed", "4",
                        "--scenes", str(source)], capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    seq = here / "seq_00000"
    assert (seq / STATIC_SCENE_FILE).is_file()
    # The spec names the file, not its place: it is looked for beside the spec or in HCM_ASSET_PATH.
    assert json.loads((seq / "spec.json").read_text())["scene"]["path"] == "yard.usda"

    # The old path, for comparison: without scene_static.npz both tools rebuild the scene from spec.json
    # through the user's file (found through HCM_ASSET_PATH), and say so.
    monkeypatch.setenv("HCM_ASSET_PATH", str(source.parent))
    old = tmp_path / "old" / "ds"
    shutil.copytree(here, old)
    (old / "seq_00000" / STATIC_SCENE_FILE).unlink()
    assert _perceive_and_check(old, tmp_path / "obs_old", tmp_path / "old.json") == (0, 0)
    assert "NOTE seq_00000: no scene_static.npz" in capsys.readouterr().out

    assert _perceive_and_check(here, tmp_path / "obs_here", tmp_path / "here.json") == (0, 0)
    out = capsys.readouterr().out
    assert out.strip().endswith("PASS") and "NOTE" not in out
    monkeypatch.delenv("HCM_ASSET_PATH")

    there = tmp_path / "elsewhere" / "moved"
    there.parent.mkdir()
    shutil.move(here, there)
    source.unlink()  # and the user's scene file is gone
    assert _perceive_and_check(there, tmp_path / "obs_there", tmp_path / "there.json") == (0, 0)
    assert capsys.readouterr().out.strip().endswith("PASS")

    a, b = _tree(tmp_path / "obs_here"), _tree(tmp_path / "obs_there")
    assert set(a) == set(b) and {"seq_00000/slam.npz", "seq_00000/tracks.npz", "seq_00000/meta.json"} <= set(a)
    for name in a:
        if name != "observations.json":
            assert a[name] == b[name], name
    rec_a, rec_b = (json.loads(t[n]) for t, n in ((a, "observations.json"), (b, "observations.json")))
    assert rec_a.pop("dataset") != rec_b.pop("dataset") and rec_a == rec_b
    meta = json.loads(a["seq_00000/meta.json"])
    assert meta["slam"]["points_from"] == "scene_static.npz scene (terrain and obstacles)"
    assert _figures(tmp_path / "here.json") == _figures(tmp_path / "there.json")
    assert json.loads((tmp_path / "there.json").read_text())["ok"]

    # The file answers as the scene it was made from: the old path gave the same SLAM points and figures.
    old_obs = _tree(tmp_path / "obs_old")
    for name in ("seq_00000/slam.npz", "seq_00000/tracks.npz", "seq_00000/intrinsics.npz"):
        assert old_obs[name] == a[name], name
    assert "no scene_static.npz" in json.loads(old_obs["seq_00000/meta.json"])["slam"]["points_from"]
    assert _figures(tmp_path / "old.json") == _figures(tmp_path / "here.json")

    # Without the file and without the user's scene, the old path cannot read the scene: exit 2, naming it.
    from generator.check_cli import main as check

    assert check([str(old)]) == 2
    assert "yard.usda" in capsys.readouterr().err

    # A damaged scene_static.npz is bad input for both tools (exit 2, one line naming file and key).
    z = dict(load_npz(there / "seq_00000" / STATIC_SCENE_FILE))
    z["terrain_heights"] = z["terrain_heights"][:, :1].ravel()
    write_npz(there / "seq_00000" / STATIC_SCENE_FILE, z)
    assert _perceive_and_check(there, tmp_path / "obs_bad", tmp_path / "bad.json") == (2, 2)
    err = capsys.readouterr().err
    assert err.count("scene_static.npz: key 'terrain_heights': expected shape") == 2 and "Traceback" not in err
