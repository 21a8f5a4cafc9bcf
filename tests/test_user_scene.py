"""User scenes (generator.scenes.user): USD stages written here as text, a .blend made by a bpy
subprocess; conversion to metres / +Z up, the height map, the obstacle distance bound, the navigable
grid, the hash check, and placement + a camera on the loaded scene."""

import functools
import json
import math
import shutil
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from generator.scenes.user import ObstacleField, UserScene, classify, load_user_scene
from hcm.errors import HCMInputError
from hcm.io.atomic import file_sha256

# Box obstacle of scene A: centre and half extents, world metres (Z up).
BOX_C = np.array([3.0, 2.0, 1.0])
BOX_H = np.array([1.0, 0.75, 1.0])
NAV_HALF = 6.0  # NavArea: [-6, 6]^2 at z = 0
MARGIN = 0.4


def _quad(x0, y0, x1, y1, z0=0.0, z1=None):
    """Quad from (x0, y0) to (x1, y1); z0 at x0 and z1 (default z0) at x1."""
    z1 = z0 if z1 is None else z1
    return np.array([[x0, y0, z0], [x1, y0, z1], [x1, y1, z1], [x0, y1, z0]]), [4], [0, 1, 2, 3]


def _box(half):
    hx, hy, hz = half
    p = np.array([[sx * hx, sy * hy, sz * hz] for sz in (-1, 1) for sy in (-1, 1) for sx in (-1, 1)])
    faces = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]]
    return p, [4] * 6, sum(faces, [])


def _usda(meshes, *, up="Z", mpu=1.0) -> str:
    """A stage holding ``meshes``: (path under /World, points (world metres, Z up), counts, indices, colour,
    translate of its parent Xform (metres, Z up)). Written in ``up`` axis and ``mpu`` metres per unit."""

    def conv(p):
        p = np.asarray(p, dtype=np.float64).reshape(-1, 3)
        if up == "Y":
            p = np.stack([p[:, 0], p[:, 2], -p[:, 1]], axis=1)
        return p / mpu

    def vec(rows):
        return ", ".join(f"({r[0]:.9g}, {r[1]:.9g}, {r[2]:.9g})" for r in rows)

    body = []
    for parent, name, pts, counts, idx, color, translate in meshes:
        t = conv(translate)[0]
        body.append(textwrap.indent(textwrap.dedent(f"""\
            def Xform "{parent}"
            {{
                double3 xformOp:translate = ({t[0]:.9g}, {t[1]:.9g}, {t[2]:.9g})
                uniform token[] xformOpOrder = ["xformOp:translate"]
                def Mesh "{name}"
                {{
                    int[] faceVertexCounts = [{", ".join(map(str, counts))}]
                    int[] faceVertexIndices = [{", ".join(map(str, idx))}]
                    point3f[] points = [{vec(conv(pts))}]
                    color3f[] primvars:displayColor = [({color[0]}, {color[1]}, {color[2]})]
                }}
            }}
            """), "    "))
    return (f'#usda 1.0\n(\n    defaultPrim = "World"\n    metersPerUnit = {mpu}\n    upAxis = "{up}"\n)\n\n'
            f'def Xform "World"\n{{\n' + "".join(body) + "}\n")


def _scene_a(**kw) -> str:
    box = _box(BOX_H)
    ground = _quad(-10, -10, 10, 10)
    nav = _quad(-NAV_HALF, -NAV_HALF, NAV_HALF, NAV_HALF)
    return _usda([("Ground", "Plane", *ground, (0.3, 0.5, 0.2), (0, 0, 0)),
                  ("NavArea_main", "Plane", *nav, (1, 0, 1), (0, 0, 0)),
                  ("Props", "Box", *box, (0.8, 0.2, 0.1), BOX_C)], **kw)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("user")
    (tmp / "a_zup.usda").write_text(_scene_a())
    (tmp / "a_yup_cm.usda").write_text(_scene_a(up="Y", mpu=0.01))
    t4, t10 = math.tan(math.radians(4.0)), math.tan(math.radians(10.0))
    slope = _usda([("NavArea_gentle", "Mesh", *_quad(0, -4, 8, 4, 0.0, 8 * t4), (1, 1, 1), (0, 0, 0)),
                   ("NavArea_steep", "Mesh", *_quad(-8, -4, 0, 4, 8 * t10, 0.0), (1, 1, 1), (0, 0, 0))])
    (tmp / "slope.usda").write_text(slope)
    return tmp


@pytest.fixture(scope="module")
def scene_a(files):
    return load_user_scene(files / "a_zup.usda", margin=MARGIN)


def _box_sdf(p):
    q = np.abs(p - BOX_C) - BOX_H
    return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)


def test_classify_naming_rule():
    assert classify(["World", "NavArea_1", "Plane"]) == ("navarea", False)
    assert classify(["World", "Terrain", "Mesh"]) == ("ground", False)
    assert classify(["Ground_floor"]) == ("ground", False)
    assert classify(["World", "Ceiling", "Plane"]) == ("obstacle", True)
    assert classify(["NavArea", "Box"]) == ("navarea", False)  # the nearest named prim decides
    assert classify(["World", "Props", "Box"]) == ("obstacle", False)


def test_id_extent_meshes(scene_a, files):
    s = scene_a
    assert s.family == "user" and s.id.startswith("user/a_zup/") and len(s.id.split("/")[-1]) == 12
    np.testing.assert_allclose(s.extent, (-10, -10, 10, 10), atol=1e-6)
    assert not s.indoor
    rendered = {m.name: m for m in s.render_meshes()}
    assert set(rendered) == {"/World/Ground/Plane", "/World/Props/Box"}  # NavArea is not rendered
    box = rendered["/World/Props/Box"]
    np.testing.assert_allclose(box.vertices.min(axis=0), BOX_C - BOX_H, atol=1e-6)  # parent translate applied
    assert box.faces.shape == (12, 3) and box.color == pytest.approx((0.8, 0.2, 0.1))


def test_y_up_centimetres_convert_to_z_up_metres(scene_a, files):
    b = load_user_scene(files / "a_yup_cm.usda", margin=MARGIN)
    np.testing.assert_allclose(b.extent, scene_a.extent, atol=1e-5)
    assert b.navigable.shape == scene_a.navigable.shape
    np.testing.assert_array_equal(b.navigable.cells, scene_a.navigable.cells)
    box = {m.name: m for m in b.render_meshes()}["/World/Props/Box"]
    np.testing.assert_allclose(box.vertices.min(axis=0), BOX_C - BOX_H, atol=1e-5)
    np.testing.assert_allclose(box.vertices.max(axis=0), BOX_C + BOX_H, atol=1e-5)
    p = np.array([[3.0, 2.0, 1.0], [3.0, 4.0, 1.0]])
    np.testing.assert_allclose(b.obstacle_distance(p), scene_a.obstacle_distance(p), atol=1e-5)


def test_binary_usdc_reads_the_same(scene_a, files):
    from pxr import Usd

    assert Usd.Stage.Open(str(files / "a_zup.usda")).Export(str(files / "a_bin.usdc"))
    b = load_user_scene(files / "a_bin.usdc", margin=MARGIN)
    assert b.id.startswith("user/a_bin/") and b.sha256 != scene_a.sha256
    np.testing.assert_array_equal(b.navigable.cells, scene_a.navigable.cells)


def test_terrain_height_and_slope_limit(files):
    s = load_user_scene(files / "slope.usda")
    rng = np.random.default_rng(0)
    xy = np.column_stack([rng.uniform(0.2, 7.8, 500), rng.uniform(-3.8, 3.8, 500)])
    np.testing.assert_allclose(s.terrain_height(xy), math.tan(math.radians(4.0)) * xy[:, 0], atol=1e-6)
    xs = np.column_stack([rng.uniform(-7.8, -0.2, 500), rng.uniform(-3.8, 3.8, 500)])
    np.testing.assert_allclose(s.terrain_height(xs), -math.tan(math.radians(10.0)) * xs[:, 0], atol=1e-6)
    # Outside every ground triangle: the nearest ground height.
    np.testing.assert_allclose(s.terrain_height(np.array([[5.0, 9.0], [20.0, 0.0]])),
                               math.tan(math.radians(4.0)) * np.array([5.0, 8.0]), atol=0.01)
    c = s.navigable.centers().reshape(-1, 2)
    nav = s.navigable.cells.ravel()
    assert nav[(c[:, 0] > 0.2) & (np.abs(c[:, 1]) < 3.8)].all()  # 4 deg: walkable
    assert not nav[c[:, 0] < -0.2].any()  # 10 deg > max_nav_slope_deg 6
    assert np.all(np.isinf(s.obstacle_distance(np.zeros((3, 3)))))  # no obstacles
    with pytest.raises(HCMInputError, match="slope.usda.*navigable cells"):  # 4 deg > 3: nothing left
        load_user_scene(files / "slope.usda", max_nav_slope_deg=3.0)


def test_obstacle_distance_is_a_lower_bound(scene_a):
    rng = np.random.default_rng(1)
    p = BOX_C + rng.uniform(-2.5, 2.5, (3000, 3)) * np.array([1.0, 1.0, 0.9])
    exact = _box_sdf(p)
    d = scene_a.obstacle_distance(p)
    h = scene_a.obstacles.h
    assert np.all(d <= exact + 1e-9)
    assert np.all(d[exact < 0] < 0)  # negative inside the closed box
    # Tight: within h of the truth up to the fine search reach (1 m), at least that reach minus h beyond.
    reach = ObstacleField.REACH[0] * scene_a.obstacles.spacing
    assert np.all(d >= np.minimum(exact, reach) - h - 1e-9)
    assert (exact > reach).sum() > 100
    assert (exact < 0).sum() > 100 and (exact > 0).sum() > 1000
    far = np.array([[-8.0, -8.0, 1.0], [-40.0, 30.0, 5.0], [300.0, 0.0, 0.0]])
    assert np.all(scene_a.obstacle_distance(far) <= _box_sdf(far))
    assert np.all(scene_a.obstacle_distance(far) >= 0.88 * _box_sdf(far))  # coarser levels: within 12 %


def test_navigable_cells_avoid_the_box(scene_a):
    g = scene_a.navigable
    c = g.centers().reshape(-1, 2)
    nav = g.cells.ravel()
    horiz = np.linalg.norm(np.maximum(np.abs(c - BOX_C[:2]) - BOX_H[:2], 0.0), axis=1)
    on_nav = np.all(np.abs(c) < NAV_HALF, axis=1)
    assert not nav[horiz < MARGIN].any()  # under and near the box
    assert nav[on_nav & (horiz > MARGIN + 0.05)].all()  # far from it, on the NavArea
    assert not nav[~on_nav].any()  # ground outside the NavArea
    assert scene_a.is_navigable(np.array([[-4.0, -4.0], [3.0, 2.0], [8.0, 8.0]])).tolist() == [True, False, False]
    m = scene_a.navigable_margin(np.array([[-4.0, -4.0], [3.0, 2.0]]))
    assert m[0] > 1.0 and m[1] < 0


def test_ceiling_makes_it_indoor_and_open_meshes_have_no_inside(tmp_path):
    stage = _usda([("NavArea", "Plane", *_quad(-3, -3, 3, 3), (1, 1, 1), (0, 0, 0)),
                   ("Ceiling", "Plane", *_quad(-3, -3, 3, 3, 3.0), (1, 1, 1), (0, 0, 0))])
    (tmp_path / "hall.usda").write_text(stage)
    s = load_user_scene(tmp_path / "hall.usda")
    assert s.indoor and {m.name for m in s.render_meshes()} == {"/World/Ceiling/Plane"}
    d = s.obstacle_distance(np.array([[0.0, 0.0, 2.0], [0.0, 0.0, 4.0], [0.1, 0.2, 3.0]]))
    assert d[0] == pytest.approx(1.0, abs=2 * s.obstacles.h) and d[1] == pytest.approx(1.0, abs=2 * s.obstacles.h)
    assert -s.obstacles.h <= d[2] <= 0.0  # on the sheet: within the bound, never "deep inside"
    assert s.navigable.cells.any()


INSTANCED = """#usda 1.0
(
    upAxis = "Z"
    metersPerUnit = 1
)
class Xform "Proto"
{
    def Mesh "Pillar"
    {
        int[] faceVertexCounts = [4, 4, 4, 4, 4, 4]
        int[] faceVertexIndices = [0, 2, 3, 1, 4, 5, 7, 6, 0, 1, 5, 4, 2, 6, 7, 3, 0, 4, 6, 2, 1, 3, 7, 5]
        point3f[] points = [(-0.2, -0.2, 0), (0.2, -0.2, 0), (-0.2, 0.2, 0), (0.2, 0.2, 0),
                            (-0.2, -0.2, 3), (0.2, -0.2, 3), (-0.2, 0.2, 3), (0.2, 0.2, 3)]
    }
}
def Mesh "NavArea"
{
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(-4, -4, 0), (4, -4, 0), (4, 4, 0), (-4, 4, 0)]
}
def Xform "P1" (
    instanceable = true
    references = </Proto>
)
{
    double3 xformOp:translate = (2, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
"""


def test_instanced_meshes_and_malformed_usd(tmp_path):
    (tmp_path / "inst.usda").write_text(INSTANCED)
    s = load_user_scene(tmp_path / "inst.usda")
    assert [m.name for m in s.render_meshes()] == ["/P1/Pillar"]  # the class prototype itself is not a mesh
    assert s.obstacle_distance(np.array([[2.0, 0.0, 1.0]]))[0] < 0
    assert not s.is_navigable(np.array([[2.0, 0.0]]))[0] and s.is_navigable(np.array([[-2.0, 0.0]]))[0]
    (tmp_path / "bad.usda").write_text("#usda 1.0\ndef Mesh \"NavArea\" (\n")
    with pytest.raises(HCMInputError, match="bad.usda.*USD stage"):
        load_user_scene(tmp_path / "bad.usda")


def test_round_trip_and_hash_check(files):
    path = files / "copy.usda"
    shutil.copy(files / "a_zup.usda", path)
    s = load_user_scene(path, cell=0.5, margin=0.3)
    d = json.loads(json.dumps(s.to_dict()))
    # The file by its name in its folder, not by its place (docs/user_scenes.md).
    assert d["path"] == "copy.usda" and d["sha256"] == s.sha256 and d["cell"] == 0.5 and d["margin"] == 0.3
    back = UserScene.from_dict(d, search=[files])
    assert back.id == s.id and back.to_dict() == s.to_dict()
    np.testing.assert_array_equal(back.navigable.cells, s.navigable.cells)
    path.write_text(path.read_text() + "\n# edited\n")
    with pytest.raises(HCMInputError, match="copy.usda") as err:
        UserScene.from_dict(d, search=[files])
    # The expected hash only: the hash of what was found would tell the content of any file.
    assert s.sha256 in str(err.value) and file_sha256(path) not in str(err.value)


@functools.lru_cache(maxsize=1)
def _drawn_people() -> str:
    """The people of a drawn 24-frame spec, as JSON (a spec holds one or more; the reader refuses none)."""
    from generator.spec import GeneratorConfig, make_spec

    config = GeneratorConfig(seed=0, n_frames=24, width=160, height=90, people=(1, 1))
    return json.dumps(make_spec(config, 0).to_dict()["people"])


def _spec_with_scene(folder, scene: dict):
    """A minimal spec.json (one drawn person, no camera) in ``folder/seq_00000`` whose scene is ``scene``."""
    seq = folder / "seq_00000"
    seq.mkdir(parents=True)
    spec = {"schema": "hcm-spec/1", "name": "seq_00000", "index": 0, "dataset_seed": 0, "seed": 0, "n_frames": 24,
            "fps": 30.0, "width": 160, "height": 90, "body_model": "anny", "scene": scene,
            "people": json.loads(_drawn_people()),
            "camera": {}, "camera_target": 0, "placement": {}, "attempts": []}
    (seq / "spec.json").write_text(json.dumps(spec))
    return seq / "spec.json"


def test_a_spec_scene_path_opens_no_file_outside_the_search_path(files, tmp_path, capsys, monkeypatch):
    """A spec's user-scene path is a name looked for in the spec's folder and HCM_ASSET_PATH (issue 16,
    item 7): an absolute path or a ``..`` never reaches a file elsewhere, and a mismatch names the
    expected hash only, never that of the file found (it printed the sha256 of a system file)."""
    from generator.cli import main as generate_main
    from generator.spec import read_spec, spec_assets

    monkeypatch.delenv("HCM_ASSET_PATH", raising=False)
    system = files / "system" / "secret.usda"  # stands for /etc/passwd: a readable file outside
    system.parent.mkdir(exist_ok=True)
    system.write_text("root:x:0:0\n")
    good = load_user_scene(files / "a_zup.usda").to_dict()
    cases = {"absolute": (str(system), "no such file"),
             "climbs": (f"../../system/{system.name}", "which leaves it"),
             "beside": (system.name, "a file with other content")}
    for case, (name, why) in cases.items():
        spec = _spec_with_scene(tmp_path / case, {**good, "path": name})
        if case == "beside":
            shutil.copy(system, spec.parent / system.name)  # the spec's folder holds a file of that name
        out = tmp_path / case / "out"
        assert generate_main(["--from-spec", str(spec), "--out", str(out), "--quiet"]) == 2, case
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and str(spec) in err[0] and "key 'scene.path'" in err[0] and why in err[0], (case, err)
        assert file_sha256(system) not in err[0], case
        assert not out.exists(), case
    # Beside the spec, or in a folder of HCM_ASSET_PATH, the right file is found.
    spec = _spec_with_scene(tmp_path / "found", {**good, "path": "a_zup.usda"})
    with pytest.raises(HCMInputError, match="HCM_ASSET_PATH"):
        spec_assets(read_spec(spec))
    monkeypatch.setenv("HCM_ASSET_PATH", str(files))
    assert spec_assets(read_spec(spec)) == [files / "a_zup.usda"]
    monkeypatch.delenv("HCM_ASSET_PATH")
    shutil.copy(files / "a_zup.usda", spec.parent)
    assert spec_assets(read_spec(spec)) == [spec.parent / "a_zup.usda"]


def test_bad_input(files, tmp_path):
    with pytest.raises(HCMInputError, match="no such file"):
        load_user_scene(tmp_path / "missing.usda")
    (tmp_path / "scene.obj").write_text("v 0 0 0\n")
    with pytest.raises(HCMInputError, match="scene.obj.*expected a scene file ending"):
        load_user_scene(tmp_path / "scene.obj")
    (tmp_path / "nonav.usda").write_text(_usda([("Ground", "Plane", *_quad(-5, -5, 5, 5), (1, 1, 1), (0, 0, 0))]))
    with pytest.raises(HCMInputError, match="nonav.usda.*NavArea"):
        load_user_scene(tmp_path / "nonav.usda")
    blocked = _usda([("NavArea", "Plane", *_quad(-2, -2, 2, 2), (1, 1, 1), (0, 0, 0)),
                     ("Wall", "Box", *_box((3, 3, 1)), (1, 1, 1), (0, 0, 1))])
    (tmp_path / "blocked.usda").write_text(blocked)
    with pytest.raises(HCMInputError, match="blocked.usda.*navigable cells"):
        load_user_scene(tmp_path / "blocked.usda")
    with pytest.raises(HCMInputError, match="cell"):
        load_user_scene(files / "a_zup.usda", cell=0.0)


MAKE_BLEND = textwrap.dedent("""
    import sys
    import bpy

    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.unit_settings.scale_length = 0.5  # 1 Blender unit = 0.5 m

    def mat(name, rgb):
        m = bpy.data.materials.new(name)
        m.use_nodes = True
        m.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (*rgb, 1.0)
        return m

    bpy.ops.mesh.primitive_plane_add(size=20.0, location=(0, 0, 0))
    bpy.context.object.name = "Ground"
    bpy.ops.mesh.primitive_plane_add(size=12.0, location=(0, 0, 0.0))
    bpy.context.object.name = "NavArea"
    bpy.context.object.hide_render = True  # a NavArea is read even when hidden from rendering
    bpy.ops.mesh.primitive_cube_add(size=1.0, location=(2.0, 1.0, 0.75))
    cube = bpy.context.object
    cube.name = "Crate"
    cube.scale = (1.0, 1.0, 1.5)  # an object transform, applied through matrix_world
    cube.data.materials.append(mat("red", (0.9, 0.1, 0.1)))
    bpy.ops.mesh.primitive_plane_add(size=1.0, location=(-3, -3, 0.5))
    bpy.context.object.name = "Hidden"
    bpy.context.object.hide_render = True
    bpy.ops.wm.save_as_mainfile(filepath=sys.argv[1])
""")


@pytest.mark.slow
def test_blend_scene(tmp_path):
    blend = tmp_path / "yard.blend"
    run = subprocess.run([sys.executable, "-c", MAKE_BLEND, str(blend)], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]
    s = load_user_scene(blend, margin=MARGIN)
    assert s.id.startswith("user/yard/")
    meshes = {m.name: m for m in s.render_meshes()}
    assert set(meshes) == {"Ground", "Crate"}  # NavArea not rendered, hidden obstacle skipped
    crate = meshes["Crate"]
    assert crate.color == pytest.approx((0.9, 0.1, 0.1), abs=1e-6)
    # Blender units times scale_length 0.5: the crate spans (0.75, 0.25, 0) to (1.25, 0.75, 0.75) m.
    np.testing.assert_allclose(crate.vertices.min(axis=0), (0.75, 0.25, 0.0), atol=1e-6)
    np.testing.assert_allclose(crate.vertices.max(axis=0), (1.25, 0.75, 0.75), atol=1e-6)
    np.testing.assert_allclose(s.extent, (-5, -5, 5, 5), atol=1e-6)
    d = s.obstacle_distance(np.array([[1.0, 0.5, 0.375], [1.0, 1.5, 0.375]]))
    assert -0.25 - 2 * s.obstacles.h <= d[0] <= -0.25 and 0.75 - 2 * s.obstacles.h <= d[1] <= 0.75
    assert s.is_navigable(np.array([[-2.0, 2.0], [1.0, 0.5], [1.0, 0.9], [4.0, 0.0]])).tolist() == \
        [True, False, False, False]


@pytest.mark.slow
def test_placement_and_camera_on_a_user_scene(scene_a):
    from generator.cameras import sample_camera
    from generator.cameras.scene import segment_clear
    from generator.cameras.subject import Subject
    from generator.placement import ProceduralMotions, place_people
    from hcm.body import get_body_model

    pl = place_people(scene_a, ProceduralMotions(n_frames=30), np.random.default_rng(0), n_people=2)
    assert len(pl.people) == 2 and pl.scene_id == scene_a.id
    body = get_body_model("anny")
    joints = [body.joints(np.asarray(p.phenotype), p.global_orient, p.body_pose, p.transl) for p in pl.people]
    for J in joints:
        assert scene_a.is_navigable(J[..., :2].reshape(-1, 2)).all()
    subject = Subject(tuple(joints), target=0)
    clip = dict(n_frames=30, fps=30.0, width=160, height=90)
    cam = sample_camera("static", np.random.default_rng(1), subject, scene_a, **clip)
    tr = cam.trajectory(subject, **clip)
    C = -np.einsum("tji,tj->ti", tr.R_cw, tr.t_cw)
    assert np.all(C[:, 2] > scene_a.terrain_height(C[:, :2]) + 0.5)
    assert np.all(scene_a.obstacle_distance(C) > 0)
    assert segment_clear(scene_a, C[:1], joints[0][:1, 0]).all()
