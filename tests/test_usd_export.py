"""scene.usdc read back through USD's own API: stage metadata, meshes, and a camera that projects
world points to the pixels of hcm.geometry.project_points."""

from __future__ import annotations

import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom

from generator.usd_export import UsdMesh, UsdSkinnedBody, posed_points, write_scene_usd
from hcm.body import get_body_model, sample_phenotype
from hcm.errors import HCMInputError
from hcm.geometry import look_at_R_cw, project_points

W, H, T = 160, 90, 6


def _camera(rng: np.random.Generator):
    """A moving, zooming camera with fx != fy and an off-centre principal point."""
    eye = np.stack([np.linspace(-3, 3, T), np.full(T, -7.0), np.linspace(1.2, 2.5, T)], axis=-1)
    target = np.stack([np.zeros(T), np.linspace(0, 1, T), np.full(T, 1.0)], axis=-1)
    R = look_at_R_cw(eye, target)
    t = -np.einsum("tij,tj->ti", R, eye)
    K = np.zeros((T, 3, 3))
    f = 120.0 * np.linspace(1.0, 2.5, T)
    K[:, 0, 0], K[:, 1, 1] = f, 1.08 * f
    K[:, 0, 2], K[:, 1, 2] = 71.3 + rng.uniform(-2, 2), 50.6 + rng.uniform(-2, 2)
    K[:, 2, 2] = 1.0
    return K, R, t


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    rng = np.random.default_rng(11)
    K, R, t = _camera(rng)
    person = rng.normal(size=(T, 50, 3)) + [0, 0, 1]
    faces = rng.integers(0, 50, size=(40, 3))
    ground = np.array([[-5, -5, 0], [5, -5, 0], [5, 5, 0], [-5, 5, 0.0]])
    meshes = [UsdMesh("person_0", faces, person, np.array([0.8, 0.5, 0.4]), "person"),
              UsdMesh("terrain", np.array([[0, 1, 2], [0, 2, 3]]), ground, np.array([0.3, 0.3, 0.3]), "terrain"),
              UsdMesh("box 1", np.array([[0, 1, 2]]), ground[:3] + [0, 0, 1], np.array([0.1, 0.2, 0.9]), "obstacle")]
    path = tmp_path_factory.mktemp("usd") / "scene.usdc"
    write_scene_usd(path, meshes=meshes, K=K, R_cw=R, t_cw=t, width=W, height=H, fps=25)
    return path, meshes, K, R, t, rng


def test_stage_metadata(scene):
    path = scene[0]
    stage = Usd.Stage.Open(str(path))
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0, T - 1)
    assert stage.GetTimeCodesPerSecond() == 25 and stage.GetFramesPerSecond() == 25
    assert stage.GetDefaultPrim().GetPath() == "/World"
    assert path.read_bytes()[:8] == b"PXR-USDC"  # the binary crate format
    assert [p.name for p in path.parent.iterdir()] == ["scene.usdc"]  # no temporary left


def test_meshes_read_back(scene):
    path, meshes, *_ = scene
    stage = Usd.Stage.Open(str(path))
    person = UsdGeom.Mesh(stage.GetPrimAtPath("/World/People/person_0"))
    for t in (0, 2, T - 1):
        pts = np.array(person.GetPointsAttr().Get(t))
        np.testing.assert_array_equal(pts, meshes[0].vertices[t].astype(np.float32))
    assert person.GetPointsAttr().GetTimeSamples() == list(range(T))
    np.testing.assert_array_equal(np.array(person.GetFaceVertexIndicesAttr().Get()), meshes[0].faces.reshape(-1))
    assert set(person.GetFaceVertexCountsAttr().Get()) == {3}
    assert person.GetPrim().GetAttribute("hcm:kind").Get() == "person"
    np.testing.assert_allclose(np.array(person.GetDisplayColorAttr().Get())[0], [0.8, 0.5, 0.4], rtol=1e-6)
    terrain = UsdGeom.Mesh(stage.GetPrimAtPath("/World/Terrain/terrain"))
    assert terrain.GetPointsAttr().GetNumTimeSamples() == 0
    np.testing.assert_array_equal(np.array(terrain.GetPointsAttr().Get()), meshes[1].vertices.astype(np.float32))
    box = stage.GetPrimAtPath("/World/Obstacles/box_1")
    assert box and box.GetAttribute("hcm:kind").Get() == "obstacle"


def _usd_pixels(stage, X: np.ndarray, t: int) -> np.ndarray:
    """Pixels of world points ``X (N, 3)`` through Gf.Camera's view and projection matrices."""
    frustum = UsdGeom.Camera(stage.GetPrimAtPath("/World/Camera")).GetCamera(float(t)).frustum
    P = np.array(frustum.ComputeViewMatrix()) @ np.array(frustum.ComputeProjectionMatrix())
    Xh = np.c_[X, np.ones(len(X))] @ P  # row vectors, as USD multiplies
    ndc = Xh[:, :2] / Xh[:, 3:]
    return np.stack([(ndc[:, 0] + 1) / 2 * W - 0.5, (1 - ndc[:, 1]) / 2 * H - 0.5], axis=-1)


def test_camera_reprojects_like_opencv(scene):
    path, _, K, R, t, rng = scene
    stage = Usd.Stage.Open(str(path))
    X = rng.uniform([-3, -2, 0], [3, 3, 2.5], size=(T, 40, 3))
    uv, z = project_points(X, K, R, t)
    assert np.all(z > 0)
    for frame in range(T):
        np.testing.assert_allclose(_usd_pixels(stage, X[frame], frame), uv[frame], atol=1e-3)
    # A point in front of the USD camera lies on its local -Z axis.
    M = np.array(UsdGeom.Xformable(stage.GetPrimAtPath("/World/Camera")).ComputeLocalToWorldTransform(3))
    forward = -M[2, :3]
    np.testing.assert_allclose(forward, R[3, 2], atol=1e-9)


def test_focal_length_is_animated(scene):
    path, _, K, *_ = scene
    stage = Usd.Stage.Open(str(path))  # held: a prim outlives no stage
    cam = UsdGeom.Camera(stage.GetPrimAtPath("/World/Camera"))
    focal = np.array([cam.GetFocalLengthAttr().Get(t) for t in range(T)])
    assert np.all(np.diff(focal) > 0)
    np.testing.assert_allclose(focal / focal[0], K[:, 0, 0] / K[0, 0, 0], rtol=1e-6)
    gf = [cam.GetCamera(t) for t in (0, T - 1)]
    assert gf[0].horizontalFieldOfView > 2 * gf[1].horizontalFieldOfView
    assert cam.GetProjectionAttr().Get() == UsdGeom.Tokens.perspective
    assert tuple(cam.GetClippingRangeAttr().Get()) == pytest.approx((0.05, 1000.0))
    assert cam.GetPrim().GetAttribute("hcm:resolution").Get() == Gf.Vec2i(W, H)


def test_overwrite_and_bad_input(scene, tmp_path):
    _, meshes, K, R, t, _ = scene
    path = tmp_path / "scene.usdc"
    path.write_text("old")
    write_scene_usd(path, meshes=meshes[:1], K=K, R_cw=R, t_cw=t, width=W, height=H, fps=30)
    assert Usd.Stage.Open(str(path)).GetPrimAtPath("/World/People/person_0")
    bad_kind = UsdMesh("x", meshes[0].faces, meshes[0].vertices, np.ones(3), "tree")
    bad_frames = UsdMesh("x", meshes[0].faces, meshes[0].vertices[:2], np.ones(3), "person")
    bad_faces = UsdMesh("x", meshes[0].faces + 100, meshes[0].vertices, np.ones(3), "person")
    for mesh, word in ((bad_kind, "kind"), (bad_frames, "vertices"), (bad_faces, "faces")):
        with pytest.raises(HCMInputError, match=word):
            write_scene_usd(path, meshes=[mesh], K=K, R_cw=R, t_cw=t, width=W, height=H, fps=30)
    skewed = K.copy()
    skewed[:, 0, 1] = 0.5
    with pytest.raises(HCMInputError, match="skew"):
        write_scene_usd(path, meshes=[], K=skewed, R_cw=R, t_cw=t, width=W, height=H, fps=30)
    with pytest.raises(HCMInputError, match="repeated"):
        write_scene_usd(path, meshes=[meshes[0], meshes[0]], K=K, R_cw=R, t_cw=t, width=W, height=H, fps=30)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scene.usdc"]


def test_size_per_person_frame(tmp_path, scene):
    """Bytes per person-frame of a 13,718-vertex body (docs/usd.md quotes the printed figure):
    usdc stores float32 point caches uncompressed, 12 bytes a vertex."""
    _, _, K, R, t, rng = scene
    n_vertices, faces = 13_718, rng.integers(0, 13_718, size=(27_000, 3))
    vertices = rng.normal(size=(T, n_vertices, 3))
    sizes = []
    for verts in (vertices[0], vertices):  # one points value, then one per frame
        mesh = UsdMesh("person_0", faces, verts, np.ones(3), "person")
        write_scene_usd(tmp_path / "s.usdc", meshes=[mesh], K=K, R_cw=R, t_cw=t, width=W, height=H, fps=30)
        sizes.append((tmp_path / "s.usdc").stat().st_size)
    per_person_frame = (sizes[1] - sizes[0]) / (T - 1)
    print(f"scene.usdc: {per_person_frame:.0f} bytes per person-frame ({n_vertices * 12} raw float32 points)")
    assert n_vertices * 12 <= per_person_frame < n_vertices * 12 * 1.01


@pytest.fixture(scope="module")
def skinned(tmp_path_factory, scene):
    """One Anny body as UsdSkel, 20-32 m from the origin, with its hcm.body vertices."""
    _, _, K, R, t, _ = scene
    body = get_body_model("anny")
    rng = np.random.default_rng(5)
    phenotype = sample_phenotype(rng)
    go, bp = rng.normal(size=(T, 3)) * 0.6, rng.normal(size=(T, 23, 3)) * 0.3
    out = body.forward(phenotype, go, bp, rng.normal(size=(T, 3)) + [20.0, -25.0, 0.0])
    extent = np.stack([out.vertices.min(1), out.vertices.max(1)], axis=1)
    person = UsdSkinnedBody("person_0", body.rig(phenotype), out.bone_poses, np.array([0.7, 0.5, 0.4]), extent)
    path = tmp_path_factory.mktemp("skel") / "scene.usdc"
    write_scene_usd(path, meshes=[], bodies=[person], K=K, R_cw=R, t_cw=t, width=W, height=H, fps=30)
    return path, person, out.vertices


def test_skinned_body_poses_like_hcm_body(skinned):
    """UsdSkel's own skinning (SkinningQuery.ComputeSkinnedPoints) gives hcm.body's vertices within
    float32's rounding at 30 m; the mesh is stored once, the animation per frame."""
    from pxr import UsdSkel

    path, person, vertices = skinned
    stage = Usd.Stage.Open(str(path))
    errors = [np.abs(posed_points(stage, "/World/People/person_0", float(f)) - vertices[f]).max() for f in range(T)]
    print(f"UsdSkel body vs hcm.body: max {max(errors):.2e} m over {T} frames")
    assert max(errors) < 1e-5
    root = stage.GetPrimAtPath("/World/People/person_0")
    assert root.IsA(UsdSkel.Root) and root.GetAttribute("hcm:kind").Get() == "person"
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/World/People/person_0/Mesh"))
    assert mesh.GetPointsAttr().GetNumTimeSamples() == 0
    anim = UsdSkel.Animation(stage.GetPrimAtPath("/World/People/person_0/Animation"))
    assert anim.GetRotationsAttr().GetNumTimeSamples() == T
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath("/World/People/person_0/Skeleton"))
    assert list(skel.GetJointNamesAttr().Get()) == list(person.rig.bone_names)
    bind = np.array(skel.GetBindTransformsAttr().Get())
    np.testing.assert_allclose(np.swapaxes(bind, -1, -2), person.rig.bind_poses, atol=1e-12)
    # The bounds follow the body.
    lo, hi = np.array(root.GetAttribute("extent").Get(3.0))
    np.testing.assert_allclose([lo, hi], person.extent[3], atol=1e-5)


def test_skinned_body_is_small(skinned, tmp_path):
    """Bytes per person-frame of a UsdSkel body against the 13,718-vertex point cache (docs/usd.md
    quotes both figures): the 104 joints' transforms a frame, the mesh and its weights once."""
    path, person, vertices = skinned
    one = tmp_path / "one.usdc"
    first = UsdSkinnedBody("person_0", person.rig, person.bone_poses[:1], person.color, person.extent[:1])
    cam = _camera(np.random.default_rng(0))
    write_scene_usd(one, meshes=[], bodies=[first], K=cam[0][:1], R_cw=cam[1][:1], t_cw=cam[2][:1], width=W, height=H,
                    fps=30)
    per_frame = (path.stat().st_size - one.stat().st_size) / (T - 1)
    cache = vertices.shape[1] * 12
    print(f"scene.usdc UsdSkel body: {per_frame:.0f} bytes per person-frame, {one.stat().st_size} bytes for one "
          f"frame with the mesh (point cache: {cache} bytes per person-frame)")
    assert per_frame < 0.05 * cache


def test_skinned_body_bad_input(skinned, tmp_path):
    _, person, _ = skinned
    cam = _camera(np.random.default_rng(0))
    short = UsdSkinnedBody("person_0", person.rig, person.bone_poses[:2], person.color, person.extent)
    with pytest.raises(HCMInputError, match="bone_poses"):
        write_scene_usd(tmp_path / "s.usdc", meshes=[], bodies=[short], K=cam[0], R_cw=cam[1], t_cw=cam[2],
                        width=W, height=H, fps=30)
    cached = UsdMesh("person_0", person.rig.faces, np.zeros((T, len(person.rig.rest_vertices), 3)), person.color,
                     "person")
    with pytest.raises(HCMInputError, match="repeated"):
        write_scene_usd(tmp_path / "s.usdc", meshes=[cached], bodies=[person], K=cam[0], R_cw=cam[1], t_cw=cam[2],
                        width=W, height=H, fps=30)
    assert not list(tmp_path.iterdir())
