"""OpenCV cameras (per-frame ``K``, world-to-camera ``R_cw``, ``t_cw``) as Blender cameras.

The conversion itself is pure numpy (:func:`blender_camera_params`), so it is tested without
Blender; :func:`apply_camera` writes it onto a ``bpy`` camera object, keyframed per frame.

Blender's camera looks down its local −Z with +Y up (``R_cw = diag(1, −1, −1) R_blender_wc``ᵀ);
its focal length is ``lens / sensor_width · W`` pixels with the horizontal sensor fit; its
principal point sits at the image centre moved by ``shift_x, shift_y`` in units of the image width
(the larger side). With pixel (0, 0) at the centre of the top-left pixel (docs/conventions.md):

    cx = W/2 − 0.5 − shift_x · W        cy = H/2 − 0.5 + shift_y · W

Checked on a rendered ground plane (tests/test_render_camera.py): the planar depth of every pixel
matches the ray through ``K⁻¹ (u, v, 1)`` with the principal point moved off-centre.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from generator.render.motion_blur import unwrap_angle
from hcm.conventions import BLENDER_TO_OPENCV_CAMERA, principal_point_unshifted
from hcm.errors import HCMInputError
from hcm.geometry import invert_pose

#: Any sensor width works (the focal length in pixels is what matters); 36 mm is Blender's default.
SENSOR_WIDTH_MM = 36.0


@dataclass(frozen=True)
class BlenderCamera:
    """Per-frame Blender camera settings: ``lens (T,)`` mm, ``shift_x, shift_y (T,)``,
    ``matrix_world (T, 4, 4)`` camera-to-world in Blender's camera axes."""

    lens: np.ndarray
    shift_x: np.ndarray
    shift_y: np.ndarray
    matrix_world: np.ndarray
    sensor_width: float = SENSOR_WIDTH_MM


def blender_camera_params(K: np.ndarray, R_cw: np.ndarray, t_cw: np.ndarray, width: int, height: int,
                          *, sensor_width: float = SENSOR_WIDTH_MM) -> BlenderCamera:
    """Blender settings reproducing the pinhole cameras ``K (T,3,3)``, ``R_cw (T,3,3)``, ``t_cw (T,3)``.

    Blender has one focal length and no skew, so ``K`` must have ``fx == fy`` and zero skew.
    The image must be landscape or square (the shift unit is then the width).
    """
    K = np.asarray(K, dtype=np.float64)
    if K.ndim != 3 or K.shape[1:] != (3, 3):
        raise HCMInputError(f"K: expected shape (T, 3, 3), got {K.shape}")
    if width < height:
        raise HCMInputError(f"resolution {width}x{height}: expected width >= height")
    fx, fy, skew = K[:, 0, 0], K[:, 1, 1], K[:, 0, 1]
    if np.any(np.abs(fx - fy) > 1e-9 * fx) or np.any(np.abs(skew) > 1e-12):
        raise HCMInputError("K: expected square pixels (fx == fy) and no skew; Blender models neither")
    cx0, cy0 = principal_point_unshifted(width, height)
    R_wc, C = invert_pose(R_cw, t_cw)
    M = np.zeros((len(K), 4, 4))
    M[:, :3, :3] = R_wc @ BLENDER_TO_OPENCV_CAMERA  # OpenCV axes → Blender's (x, −y, −z)
    M[:, :3, 3] = C
    M[:, 3, 3] = 1.0
    return BlenderCamera(
        lens=fx / width * sensor_width,
        shift_x=(cx0 - K[:, 0, 2]) / width,
        shift_y=(K[:, 1, 2] - cy0) / width,
        matrix_world=M,
        sensor_width=sensor_width,
    )


def intrinsics_from_blender(cam: BlenderCamera, width: int, height: int) -> np.ndarray:
    """The inverse of :func:`blender_camera_params` for the intrinsics: ``K (T, 3, 3)``."""
    f = cam.lens / cam.sensor_width * width
    cx0, cy0 = principal_point_unshifted(width, height)
    K = np.zeros((len(f), 3, 3))
    K[:, 0, 0] = K[:, 1, 1] = f
    K[:, 0, 2] = cx0 - cam.shift_x * width
    K[:, 1, 2] = cy0 + cam.shift_y * width
    K[:, 2, 2] = 1.0
    return K


def apply_camera(camera_object, cam: BlenderCamera, *, first_frame: int = 0,
                 interpolation: str = "CONSTANT") -> None:  # pragma: no cover - bpy
    """Keyframe ``cam`` onto a ``bpy`` camera object, frame ``first_frame + i`` for entry ``i``.
    ``interpolation`` ``CONSTANT`` holds each frame's values until the next; ``LINEAR`` (motion blur)
    moves between them, each frame's Euler angles unwrapped towards the frame before's so that no turn
    between two frames goes the long way round."""
    from mathutils import Matrix

    data = camera_object.data
    data.sensor_fit = "HORIZONTAL"
    data.sensor_width = cam.sensor_width
    data.type = "PERSP"
    for i in range(len(cam.lens)):
        frame = first_frame + i
        data.lens = float(cam.lens[i])
        data.shift_x = float(cam.shift_x[i])
        data.shift_y = float(cam.shift_y[i])
        camera_object.matrix_world = Matrix(cam.matrix_world[i].tolist())
        if interpolation == "LINEAR" and i > 0:
            camera_object.rotation_euler = [unwrap_angle(a, p) for a, p in zip(camera_object.rotation_euler, previous)]
        previous = tuple(camera_object.rotation_euler)
        for path in ("lens", "shift_x", "shift_y"):
            data.keyframe_insert(path, frame=frame)
        camera_object.keyframe_insert("location", frame=frame)
        camera_object.keyframe_insert("rotation_euler", frame=frame)
    # Keyframes hold exact values per frame; without motion blur nothing between them is rendered, and
    # constant curves make sure no sub-frame evaluation can drift.
    for anim in (camera_object.animation_data, data.animation_data):
        if anim and anim.action:
            for fc in _fcurves(anim.action):
                for kp in fc.keyframe_points:
                    kp.interpolation = interpolation


def _fcurves(action):  # pragma: no cover - bpy
    """F-curves of an action across Blender versions (5.0 moved them into layers and slots)."""
    if hasattr(action, "fcurves") and action.fcurves is not None:
        try:
            return list(action.fcurves)
        except TypeError:
            pass
    curves = []
    for layer in getattr(action, "layers", []):
        for strip in layer.strips:
            for bag in getattr(strip, "channelbags", []):
                curves.extend(bag.fcurves)
    return curves
