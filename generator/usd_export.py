"""``scene.usdc`` of a sequence: terrain, obstacles, animated bodies and the animated camera.

Bodies with a rig (:class:`UsdSkinnedBody`, Anny's) are UsdSkel skeletons: the rest mesh, its skin
weights and the bind poses once, a joint animation per frame; other animated meshes are point caches.

The OpenCV camera of the dataset (docs/conventions.md) is converted here, at the USD boundary; the
formulas are in docs/usd.md. Time code = frame index; the stage is Z-up, in metres.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hcm.body.rig import BodyRig, local_poses
from hcm.conventions import principal_point_unshifted
from hcm.errors import HCMInputError
from hcm.geometry import camera_centers

#: Where each kind of mesh goes on the stage; the kind is also a custom attribute ``hcm:kind``.
KIND_SCOPES = {"terrain": "/World/Terrain", "obstacle": "/World/Obstacles", "person": "/World/People"}
CAMERA_PATH = "/World/Camera"
#: USD cameras look down local -Z with +Y up; OpenCV's look down +Z with +Y down.
OPENCV_TO_USD_CAM = np.diag([1.0, -1.0, -1.0])
#: Horizontal film aperture (mm, a full-frame sensor); the focal length follows from fx.
HORIZONTAL_APERTURE = 36.0


@dataclass
class UsdMesh:
    """One triangle mesh: ``faces (F, 3)`` int, ``vertices (V, 3)`` static or ``(T, V, 3)``
    animated (one ``points`` time sample per frame), ``color (3,)`` linear RGB, ``kind`` one of
    :data:`KIND_SCOPES`."""

    name: str
    faces: np.ndarray
    vertices: np.ndarray
    color: np.ndarray
    kind: str


@dataclass
class UsdSkinnedBody:
    """One person as a UsdSkel body: the ``rig`` (:class:`hcm.body.rig.BodyRig`) posed by
    ``bone_poses (T, J, 4, 4)`` (world, column-vector), ``color (3,)`` linear RGB. ``extent (T, 2, 3)``,
    the posed mesh's min and max corner per frame, is written as the body's bounds. ``hair``
    (:class:`generator.hair.PosedHair`, or None) becomes a second mesh bound rigidly to its bone, ``garment``
    (:class:`generator.garments.PosedGarment`, or None) a third with its own joint indices and weights."""

    name: str
    rig: BodyRig
    bone_poses: np.ndarray
    color: np.ndarray
    extent: np.ndarray
    hair: object | None = None
    garment: object | None = None


def opencv_to_usd_camera(K: np.ndarray, width: int, height: int, *,
                         horizontal_aperture: float = HORIZONTAL_APERTURE) -> dict[str, np.ndarray]:
    """USD camera attributes per frame from intrinsics ``K (T, 3, 3)`` (no skew).

    Returns ``focalLength``, ``horizontalAperture``, ``verticalAperture``,
    ``horizontalApertureOffset``, ``verticalApertureOffset``, each ``(T,)`` in mm.
    """
    K = np.asarray(K, dtype=np.float64)
    fx, fy, cx, cy = K[:, 0, 0], K[:, 1, 1], K[:, 0, 2], K[:, 1, 2]
    cx0, cy0 = principal_point_unshifted(width, height)
    ha = np.full_like(fx, horizontal_aperture)
    va = ha * height / width * fx / fy
    return {
        "focalLength": fx / width * ha,
        "horizontalAperture": ha,
        "verticalAperture": va,
        # The film window moves right (+x) / up (+Y) by the offset; the optical axis, which stays
        # put, then lands left of / below the image centre.
        "horizontalApertureOffset": (cx0 - cx) / width * ha,
        "verticalApertureOffset": (cy - cy0) / height * va,
    }


def camera_to_world_usd(R_cw: np.ndarray, t_cw: np.ndarray) -> np.ndarray:
    """USD local-to-world matrices ``(T, 4, 4)`` of the camera, in USD's row-vector convention
    (``p_world = p_cam @ M``): rows 0-2 hold ``diag(1,-1,-1) @ R_cw``, row 3 the centre."""
    R_usd = OPENCV_TO_USD_CAM @ np.asarray(R_cw, dtype=np.float64)
    M = np.zeros((R_usd.shape[0], 4, 4))
    M[:, :3, :3] = R_usd
    M[:, 3, :3] = camera_centers(R_cw, t_cw)
    M[:, 3, 3] = 1.0
    return M


def _check_inputs(meshes: Sequence[UsdMesh], bodies: Sequence[UsdSkinnedBody], K: np.ndarray, R_cw: np.ndarray,
                  t_cw: np.ndarray, width: int, height: int, fps: float) -> int:
    T = K.shape[0] if K.ndim == 3 else -1
    if K.shape != (T, 3, 3) or T < 1:
        raise HCMInputError(f"write_scene_usd: K: expected shape (T, 3, 3), got {K.shape}")
    if R_cw.shape != (T, 3, 3) or t_cw.shape != (T, 3):
        raise HCMInputError(f"write_scene_usd: R_cw/t_cw: expected (T, 3, 3)/(T, 3) with T = {T}, "
                            f"got {R_cw.shape}/{t_cw.shape}")
    if np.any(np.abs(K[:, 0, 1]) > 1e-9):
        raise HCMInputError("write_scene_usd: K: expected zero skew (USD cameras have none), got K[0, 1] != 0")
    if width <= 0 or height <= 0 or not fps > 0:
        raise HCMInputError(f"write_scene_usd: width/height/fps: expected positive, got {width}/{height}/{fps}")
    names = set()
    for m in meshes:
        if m.kind not in KIND_SCOPES:
            raise HCMInputError(f"write_scene_usd: mesh {m.name!r}: kind: expected one of {sorted(KIND_SCOPES)}, "
                                f"got {m.kind!r}")
        v = np.asarray(m.vertices)
        if not (v.ndim == 2 and v.shape[1] == 3) and not (v.ndim == 3 and v.shape[0] == T and v.shape[2] == 3):
            raise HCMInputError(f"write_scene_usd: mesh {m.name!r}: vertices: expected (V, 3) or ({T}, V, 3), "
                                f"got {v.shape}")
        f = np.asarray(m.faces)
        if f.ndim != 2 or f.shape[1] != 3 or f.min(initial=0) < 0 or f.max(initial=0) >= v.shape[-2]:
            raise HCMInputError(f"write_scene_usd: mesh {m.name!r}: faces: expected (F, 3) indices < {v.shape[-2]}, "
                                f"got shape {f.shape}")
        if np.shape(m.color) != (3,):
            raise HCMInputError(f"write_scene_usd: mesh {m.name!r}: color: expected (3,), got {np.shape(m.color)}")
        key = (m.kind, m.name)
        if key in names:
            raise HCMInputError(f"write_scene_usd: mesh name {m.name!r} repeated under {KIND_SCOPES[m.kind]}")
        names.add(key)
    for b in bodies:
        J = len(b.rig.bone_names)
        if np.shape(b.bone_poses) != (T, J, 4, 4):
            raise HCMInputError(f"write_scene_usd: body {b.name!r}: bone_poses: expected ({T}, {J}, 4, 4), "
                                f"got {np.shape(b.bone_poses)}")
        if np.shape(b.extent) != (T, 2, 3):
            raise HCMInputError(f"write_scene_usd: body {b.name!r}: extent: expected ({T}, 2, 3), "
                                f"got {np.shape(b.extent)}")
        if np.shape(b.color) != (3,):
            raise HCMInputError(f"write_scene_usd: body {b.name!r}: color: expected (3,), got {np.shape(b.color)}")
        key = ("person", b.name)
        if key in names:
            raise HCMInputError(f"write_scene_usd: mesh name {b.name!r} repeated under {KIND_SCOPES['person']}")
        names.add(key)
    return T


def _extent(points: np.ndarray):
    from pxr import Gf, Vt

    lo, hi = points.min(axis=0), points.max(axis=0)
    return Vt.Vec3fArray([Gf.Vec3f(*map(float, lo)), Gf.Vec3f(*map(float, hi))])


def _define_triangles(stage, path: str, faces: np.ndarray, color: np.ndarray):
    """A ``UsdGeom.Mesh`` at ``path``: triangles ``faces (F, 3)``, no subdivision, one display colour."""
    from pxr import Gf, UsdGeom, Vt

    geom = UsdGeom.Mesh.Define(stage, path)
    faces = np.ascontiguousarray(faces, dtype=np.int32)
    geom.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(faces), 3, dtype=np.int32)))
    geom.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(faces.reshape(-1)))
    geom.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    geom.CreateDisplayColorAttr(Vt.Vec3fArray([Gf.Vec3f(*map(float, color))]))
    return geom


def _add_mesh(stage, mesh: UsdMesh) -> None:
    from pxr import Sdf, Tf, Vt

    geom = _define_triangles(stage, f"{KIND_SCOPES[mesh.kind]}/{Tf.MakeValidIdentifier(mesh.name)}", mesh.faces,
                             mesh.color)
    geom.GetPrim().CreateAttribute("hcm:kind", Sdf.ValueTypeNames.String, custom=True).Set(mesh.kind)
    verts = np.ascontiguousarray(mesh.vertices, dtype=np.float32)
    points, extent = geom.CreatePointsAttr(), geom.CreateExtentAttr()
    if verts.ndim == 2:
        points.Set(Vt.Vec3fArray.FromNumpy(verts))
        extent.Set(_extent(verts))
    else:
        for t, frame in enumerate(verts):
            points.Set(Vt.Vec3fArray.FromNumpy(frame), float(t))
            extent.Set(_extent(frame), float(t))


def _usd_matrices(M: np.ndarray):
    """Column-vector transforms ``(N, 4, 4)`` as USD's row-vector ``Vt.Matrix4dArray``."""
    from pxr import Vt

    return Vt.Matrix4dArray.FromNumpy(np.ascontiguousarray(np.swapaxes(M, -1, -2), dtype=np.float64))


def joint_paths(names: Sequence[str], parents: np.ndarray) -> list[str]:
    """UsdSkel joint paths (``root/pelvis_L/…``) of bones ``names`` with ``parents`` (-1 at the root)."""
    from pxr import Tf

    paths: list[str] = []
    for name, parent in zip(names, parents):
        own = Tf.MakeValidIdentifier(name)
        paths.append(own if parent < 0 else f"{paths[parent]}/{own}")
    if len(set(paths)) != len(paths):
        raise HCMInputError("write_scene_usd: bone names: expected distinct names once made USD identifiers")
    return paths


def _add_skinned_body(stage, body: UsdSkinnedBody) -> None:
    """``/World/People/<name>``: a SkelRoot holding ``Skeleton`` (bind and rest poses), ``Animation``
    (per-frame joint transforms, the root's in the world) and ``Mesh`` (the rest mesh, its skin)."""
    from pxr import Gf, Sdf, Tf, UsdSkel, Vt

    rig = body.rig
    root_path = f"{KIND_SCOPES['person']}/{Tf.MakeValidIdentifier(body.name)}"
    root = UsdSkel.Root.Define(stage, root_path)
    root.GetPrim().CreateAttribute("hcm:kind", Sdf.ValueTypeNames.String, custom=True).Set("person")
    extent = root.CreateExtentAttr()
    for t, (lo, hi) in enumerate(np.asarray(body.extent, dtype=np.float64)):
        extent.Set(Vt.Vec3fArray([Gf.Vec3f(*map(float, lo)), Gf.Vec3f(*map(float, hi))]), float(t))
    joints = Vt.TokenArray(joint_paths(rig.bone_names, rig.bone_parents))

    skel = UsdSkel.Skeleton.Define(stage, f"{root_path}/Skeleton")
    skel.CreateJointsAttr(joints)
    skel.CreateJointNamesAttr(Vt.TokenArray(list(rig.bone_names)))
    skel.CreateBindTransformsAttr(_usd_matrices(rig.bind_poses))
    skel.CreateRestTransformsAttr(_usd_matrices(local_poses(rig.bind_poses, rig.bone_parents)))

    anim = UsdSkel.Animation.Define(stage, f"{root_path}/Animation")
    anim.CreateJointsAttr(joints)
    anim.CreateTranslationsAttr()
    anim.CreateRotationsAttr()
    anim.CreateScalesAttr()
    for t, local in enumerate(local_poses(body.bone_poses, rig.bone_parents)):
        anim.SetTransforms(_usd_matrices(local), float(t))
    UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])

    _add_skinned_mesh(stage, f"{root_path}/Mesh", skel, rig.faces, rig.rest_vertices, body.color,
                      rig.skin_indices, rig.skin_weights)
    if body.garment is not None:  # its own weights, per vertex, on the same skeleton
        g = body.garment.mesh
        _add_skinned_mesh(stage, f"{root_path}/Garment", skel, g.faces, g.rest_vertices, body.color,
                          g.skin_indices, g.skin_weights)
    if body.hair is not None:  # rigid skinning: every point on the one bone (a constant joint index)
        h = body.hair.mesh
        _add_skinned_mesh(stage, f"{root_path}/Hair", skel, h.faces, h.rest_vertices, body.color,
                          np.array([[int(h.bone)]]), np.array([[1.0]]), constant=True)


def _add_skinned_mesh(stage, path: str, skel, faces: np.ndarray, rest_vertices: np.ndarray, color: np.ndarray,
                      indices: np.ndarray, weights: np.ndarray, *, constant: bool = False) -> None:
    """A mesh at ``path``, its rest points once, bound to ``skel`` with joint ``indices`` and ``weights``
    ``(V, K)`` per vertex, or ``(1, K)`` for every vertex with ``constant``."""
    from pxr import Gf, UsdSkel, Vt

    mesh = _define_triangles(stage, path, faces, color)
    rest = np.ascontiguousarray(rest_vertices, dtype=np.float32)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(rest))
    mesh.CreateExtentAttr(_extent(rest))
    binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    binding.CreateSkeletonRel().SetTargets([skel.GetPath()])
    k = indices.shape[1]
    binding.CreateJointIndicesPrimvar(constant, k).Set(
        Vt.IntArray.FromNumpy(np.ascontiguousarray(indices, dtype=np.int32).reshape(-1)))
    binding.CreateJointWeightsPrimvar(constant, k).Set(
        Vt.FloatArray.FromNumpy(np.ascontiguousarray(weights, dtype=np.float32).reshape(-1)))
    binding.CreateGeomBindTransformAttr(Gf.Matrix4d(1.0))


def _add_camera(stage, K: np.ndarray, R_cw: np.ndarray, t_cw: np.ndarray, width: int, height: int,
                clipping: tuple[float, float]) -> None:
    from pxr import Gf, Sdf, UsdGeom

    cam = UsdGeom.Camera.Define(stage, CAMERA_PATH)
    cam.CreateProjectionAttr(UsdGeom.Tokens.perspective)
    cam.CreateClippingRangeAttr(Gf.Vec2f(float(clipping[0]), float(clipping[1])))
    attrs = opencv_to_usd_camera(K, width, height)
    usd_attrs = {
        "focalLength": cam.CreateFocalLengthAttr(),
        "horizontalAperture": cam.CreateHorizontalApertureAttr(),
        "verticalAperture": cam.CreateVerticalApertureAttr(),
        "horizontalApertureOffset": cam.CreateHorizontalApertureOffsetAttr(),
        "verticalApertureOffset": cam.CreateVerticalApertureOffsetAttr(),
    }
    op = cam.AddTransformOp()
    for t, M in enumerate(camera_to_world_usd(R_cw, t_cw)):
        op.Set(Gf.Matrix4d(M.tolist()), float(t))
        for key, attr in usd_attrs.items():
            attr.Set(float(attrs[key][t]), float(t))
    # The image size, so a reader can turn apertures back into pixels.
    cam.GetPrim().CreateAttribute("hcm:resolution", Sdf.ValueTypeNames.Int2, custom=True).Set(
        Gf.Vec2i(int(width), int(height)))


def write_scene_usd(path: str | Path, *, meshes: Sequence[UsdMesh], K: np.ndarray, R_cw: np.ndarray,
                    t_cw: np.ndarray, width: int, height: int, fps: float,
                    bodies: Sequence[UsdSkinnedBody] = (),
                    clipping: tuple[float, float] = (0.05, 1000.0)) -> None:
    """Write ``scene.usdc``: meshes under ``/World/{Terrain,Obstacles,People}``, UsdSkel ``bodies``
    under ``/World/People``, the camera at ``/World/Camera``; ``K (T, 3, 3)``, ``R_cw (T, 3, 3)``,
    ``t_cw (T, 3)`` as in camera.npz.

    Written to a temporary ``.usdc`` name in the same folder and renamed, so a killed run never
    leaves half a file.
    """
    from pxr import Usd, UsdGeom

    path = Path(path)
    K, R_cw, t_cw = (np.asarray(a, dtype=np.float64) for a in (K, R_cw, t_cw))
    T = _check_inputs(meshes, bodies, K, R_cw, t_cw, width, height, fps)
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetStartTimeCode(0)
    stage.SetEndTimeCode(T - 1)
    stage.SetTimeCodesPerSecond(float(fps))
    stage.SetFramesPerSecond(float(fps))
    world = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world.GetPrim())
    kinds = {m.kind for m in meshes} | ({"person"} if bodies else set())
    for kind, scope in KIND_SCOPES.items():
        if kind in kinds:
            UsdGeom.Scope.Define(stage, scope)
    for mesh in meshes:
        _add_mesh(stage, mesh)
    for body in bodies:
        _add_skinned_body(stage, body)
    _add_camera(stage, K, R_cw, t_cw, width, height, clipping)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp.usdc")
    try:
        if not stage.GetRootLayer().Export(str(tmp)):
            raise OSError(f"write_scene_usd: USD could not write {tmp}")
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def posed_points(stage, prim_path: str, time: float, *, mesh: str = "Mesh") -> np.ndarray:
    """World vertices ``(V, 3)`` of the mesh or UsdSkel body at ``prim_path`` at time code ``time``, read
    back as a USD reader poses them (``UsdSkel.SkinningQuery.ComputeSkinnedPoints`` for a SkelRoot, the
    point cache of a mesh); float64 of USD's float32. ``mesh``: which of a body's skinned meshes
    (``Mesh`` the body, ``Hair`` its hair and ``Garment`` its modelled garment where there are)."""
    from pxr import Usd, UsdGeom, UsdSkel

    prim = stage.GetPrimAtPath(prim_path)
    if not prim:
        raise HCMInputError(f"{prim_path}: no such prim")
    if prim.IsA(UsdGeom.Mesh):
        return np.asarray(UsdGeom.Mesh(prim).GetPointsAttr().Get(time), dtype=np.float64)
    if not prim.IsA(UsdSkel.Root):
        raise HCMInputError(f"{prim_path}: expected a Mesh or a SkelRoot, got {prim.GetTypeName()!r}")
    cache = UsdSkel.Cache()
    root = UsdSkel.Root(prim)
    cache.Populate(root, Usd.PrimDefaultPredicate)
    bindings = cache.ComputeSkelBindings(root, Usd.PrimDefaultPredicate)
    targets = [t for t in bindings[0].GetSkinningTargets() if t.GetPrim().GetName() == mesh] if len(bindings) == 1 else []
    if len(targets) != 1:
        raise HCMInputError(f"{prim_path}: expected one skeleton skinning a mesh named {mesh!r}")
    binding, target = bindings[0], targets[0]
    xforms = cache.GetSkelQuery(binding.GetSkeleton()).ComputeSkinningTransforms(time)
    points = UsdGeom.Mesh(target.GetPrim()).GetPointsAttr().Get(time)
    if xforms is None or points is None or not target.ComputeSkinnedPoints(xforms, points, time):
        raise HCMInputError(f"{prim_path}: UsdSkel could not pose the body at time {time}")
    # Skinned points are in the skeleton's space; its (identity here) transform takes them to the world.
    to_world = np.array(UsdGeom.Xformable(binding.GetSkeleton().GetPrim()).ComputeLocalToWorldTransform(time))
    p = np.asarray(points, dtype=np.float64)
    return p @ to_world[:3, :3] + to_world[3, :3]


__all__ = ["CAMERA_PATH", "HORIZONTAL_APERTURE", "KIND_SCOPES", "UsdMesh", "UsdSkinnedBody", "camera_to_world_usd",
           "joint_paths", "opencv_to_usd_camera", "posed_points", "write_scene_usd"]
