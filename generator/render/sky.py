"""``final``'s physical sky: Blender's multiple-scattering sky texture, its sun where the scene's sun is,
and its strength set so the sky lights the ground as the scene's sky was meant to.

The scene families give a sun (direction, W/m²) and a sky (zenith and horizon colours times an
intensity, docs/scenes.md); ``preview`` and the ``simple`` final lighting draw that sky as a vertical
gradient. The ``physical`` final lighting draws Blender's physical sky model for the sun's elevation
(its colour and its brightness around the sun and along the horizon), with the model's own sun disc off
because the sun lamp carries the direct light (a lamp is sampled directly; a 0.5° disc in the world is
noise at 16 samples), and below the horizon it shows the sky at the horizon in the same azimuth (the model's dark ground would
read as sea past a scene's edge). The model's absolute brightness would change the scene's balance of sun and sky,
and with it the shadows' depth; so its strength is chosen to give the same *horizontal irradiance*
(luminance) as the gradient sky, both measured the same way, from small equirectangular renders of each
world (:func:`horizontal_irradiance`).

Blender's sky texture places its sun at ``sun_elevation`` above the horizon and ``sun_rotation`` about
+Z from +Y towards +X (measured here on equirectangular renders with a widened sun disc: rotation 0 puts
it at +Y, 90° at +X, 180° at −Y); :func:`sky_sun_angles` converts the scene's sun direction to them.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from generator.render.exposure import REC709

#: The equirectangular probe renders that measure a world's horizontal irradiance.
PROBE_SIZE = (64, 32)
PROBE_SAMPLES = 4
FINAL_LIGHTINGS = ("physical", "simple")
#: Directions below this height (of a unit vector) see the sky at it: the horizon's haze, not the model's ground.
HORIZON_Z = 0.01
#: A ceiling lamp of the ``physical`` lighting: a disk area light this wide (m), shining down.
CEILING_LAMP_SIZE = 0.6


def sky_sun_angles(direction) -> tuple[float, float]:
    """``(sun_elevation, sun_rotation)`` in radians of Blender's sky texture for a unit vector
    ``direction (3,)`` from the scene towards the sun (+Z up)."""
    x, y, z = (float(v) for v in direction)
    return math.atan2(z, math.hypot(x, y)), math.atan2(x, y) % (2 * math.pi)


def horizontal_irradiance(pano: np.ndarray) -> float:
    """The luminance irradiance on an upward-facing surface, ``∫ L cos θ dω`` over the upper
    hemisphere, of an equirectangular panorama ``(H, W, 3)`` of linear radiance (row 0 the zenith,
    row ``H - 1`` the nadir, every row spanning all azimuths). A uniform sky of radiance ``L`` gives
    ``π L``."""
    pano = np.asarray(pano, dtype=np.float64)
    H, W = pano.shape[:2]
    elevation = (0.5 - (np.arange(H) + 0.5) / H) * math.pi  # the pixel centres' elevation
    up = elevation > 0
    # An upper pixel's solid angle is cos(elevation) dφ dθ; the surface sees it at cos θ = sin(elevation).
    weight = np.cos(elevation[up]) * np.sin(elevation[up]) * (2 * math.pi / W) * (math.pi / H)
    luminance = pano[up, :, :3] @ REC709  # (rows, W)
    return float((luminance.sum(axis=1) * weight).sum())


def _probe_irradiance(bpy, world, path: Path) -> float:  # pragma: no cover - bpy
    """Horizontal irradiance of ``world``, from an equirectangular Cycles render of it alone (a scene of
    its own, so nothing of the job's scene is touched)."""
    from hcm.io.frames import read_exr_channels

    scene = bpy.data.scenes.new("sky_probe")
    try:
        scene.world = world
        cam = bpy.data.objects.new("sky_probe_camera", bpy.data.cameras.new("sky_probe_camera"))
        cam.data.type = "PANO"
        cam.data.panorama_type = "EQUIRECTANGULAR"
        cam.rotation_euler = (math.pi / 2, 0.0, 0.0)  # horizontal view: row 0 the zenith
        scene.collection.objects.link(cam)
        scene.camera = cam
        scene.render.engine = "CYCLES"
        scene.cycles.samples = PROBE_SAMPLES
        scene.cycles.use_denoising = False
        scene.render.resolution_x, scene.render.resolution_y = PROBE_SIZE
        scene.render.resolution_percentage = 100
        scene.view_settings.view_transform = "Standard"
        settings = scene.render.image_settings
        settings.file_format = "OPEN_EXR"
        settings.color_depth = "32"
        scene.render.filepath = str(path)
        bpy.ops.render.render(write_still=True, scene=scene.name)
        pano = next(iter(read_exr_channels(path).values()))
        return horizontal_irradiance(pano)
    finally:
        path.unlink(missing_ok=True)
        bpy.data.scenes.remove(scene)


def physical_sky(bpy, world, lighting, tmp_dir: Path) -> float:  # pragma: no cover - bpy
    """Replace ``world``'s gradient (already built, with its strength) with the physical sky, its
    strength matched to the gradient's horizontal irradiance; returns that strength."""
    nt = world.node_tree
    bg = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeBackground")
    probe = Path(tmp_dir) / f".sky.{os.getpid()}.exr"
    target = _probe_irradiance(bpy, world, probe)
    sky = nt.nodes.new("ShaderNodeTexSky")
    sky.sky_type = "MULTIPLE_SCATTERING"
    sky.sun_disc = False  # the sun lamp is the direct light
    sky.sun_elevation, sky.sun_rotation = sky_sun_angles(lighting.sun_direction)
    # Below the horizon the model draws a dark ground that reads as sea past a scene's edge: look up the
    # horizon in the same azimuth there instead (as the gradient sky does), normalize((x, y, 0)) + HORIZON_Z up.
    coord = nt.nodes.new("ShaderNodeTexCoord")
    xyz = nt.nodes.new("ShaderNodeSeparateXYZ")
    flat = nt.nodes.new("ShaderNodeCombineXYZ")
    flat_unit = nt.nodes.new("ShaderNodeVectorMath")
    flat_unit.operation = "NORMALIZE"
    horizon = nt.nodes.new("ShaderNodeVectorMath")
    horizon.operation = "ADD"
    horizon.inputs[1].default_value = (0.0, 0.0, HORIZON_Z)
    above = nt.nodes.new("ShaderNodeMath")
    above.operation = "GREATER_THAN"
    above.inputs[1].default_value = HORIZON_Z
    pick = nt.nodes.new("ShaderNodeMix")
    pick.data_type = "VECTOR"
    nt.links.new(coord.outputs["Generated"], xyz.inputs["Vector"])
    nt.links.new(xyz.outputs["X"], flat.inputs["X"])
    nt.links.new(xyz.outputs["Y"], flat.inputs["Y"])
    nt.links.new(flat.outputs["Vector"], flat_unit.inputs[0])
    nt.links.new(flat_unit.outputs["Vector"], horizon.inputs[0])
    nt.links.new(xyz.outputs["Z"], above.inputs[0])
    nt.links.new(above.outputs["Value"], pick.inputs["Factor"])
    nt.links.new(horizon.outputs["Vector"], pick.inputs["A"])
    nt.links.new(coord.outputs["Generated"], pick.inputs["B"])
    nt.links.new(pick.outputs["Result"], sky.inputs["Vector"])
    nt.links.new(sky.outputs["Color"], bg.inputs["Color"])
    bg.inputs["Strength"].default_value = 1.0
    unit = _probe_irradiance(bpy, world, probe)
    strength = target / unit if unit > 0 else 1.0
    bg.inputs["Strength"].default_value = strength
    return strength


__all__ = ["CEILING_LAMP_SIZE", "FINAL_LIGHTINGS", "horizontal_irradiance", "physical_sky", "sky_sun_angles"]
