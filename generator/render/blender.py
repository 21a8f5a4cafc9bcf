"""Draw a plain-data render job with Blender: RGB, planar depth, exact instance masks and the
unoccluded pixel count of every person.

The job (:class:`RenderJob`) is what the generator decided: meshes with their per-frame vertices
(bodies come from ``hcm.body``), colours or textures with UVs, instance ids, lighting and the
per-frame OpenCV camera. Nothing is decided here and nothing is read back as ground truth except
the passes themselves.

Each frame is rendered up to three ways:

1. RGB: ``preview`` is Workbench (studio light turned after the sun, textures, anti-aliased);
   ``final`` is Cycles (Principled BSDF, sun lamp, zenith/horizon sky, point lights, denoised).
2. An *id* render, whatever the quality: Workbench, flat light, each object coloured by its instance
   id, anti-aliasing and dithering off, written as a multilayer float EXR whose Combined pass holds
   the ids exactly and whose Z pass is the planar depth, so masks and depth agree pixel for pixel
   and do not depend on the quality.
3. *Solo* id renders (``unoccluded=True``): only some persons visible, restricted by a render border
   to their projected vertex boxes; the count of each person's pixels is what its silhouette covers
   with nothing in front (the denominator of the visible fraction, docs/groundtruth.md). Persons whose boxes
   do not overlap share one solo render: alone in the picture, their silhouettes cannot touch.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from generator.render.camera import apply_camera, blender_camera_params
from generator.render.depth import ID_SCALE, read_id_exr
from generator.render.exposure import EXPOSURE_TARGET, EXPOSURE_TOLERANCE, next_exposure, people_luma
from generator.render.gpu import DEVICES, select_device
from generator.render.motion_blur import MAX_SHUTTER, write_pc2
from generator.render.sky import CEILING_LAMP_SIZE, FINAL_LIGHTINGS, physical_sky
from generator.scenes.model import Lighting
from hcm.errors import HCMInputError
from hcm.geometry import project_points
from hcm.io.frames import DEPTH_DIR, MASK_DIR, RGB_DIR, frame_path, write_depth_exr, write_mask_png

__all__ = ["ID_SCALE", "QUALITIES", "RenderJob", "RenderMesh", "RenderResult", "read_id_exr", "render",
           "person_boxes", "save_job", "load_job", "main"]

QUALITIES = ("preview", "final")
#: Roughness of meshes that give none (a matte, slightly glossy surface).
DEFAULT_ROUGHNESS = 0.6
CLIP_START, CLIP_END = 0.05, 2000.0
#: Workbench anti-aliasing of the preview RGB: 5 jittered samples. FXAA (one sample and a filter) is
#: cheaper, but texture detail then shimmers from frame to frame (the textures alias) and a feature
#: tracker (COLMAP) loses it; supersampling averages it. 5 samples give most of what 8 give at about
#: half the cost (benchmarks/frame_consistency.py, docs/rendering.md).
PREVIEW_AA = "5"
#: Workbench's cavity shading in the preview RGB (measured: 1.14-1.16x the frame time; shadows 3.5-4.6x).
PREVIEW_CAVITY = True
#: Workbench's anti-aliasing choices (``scene.display.render_aa``).
PREVIEW_AA_CHOICES = ("OFF", "FXAA", "5", "8", "11", "16", "32")
#: Pixels added around a person's projected vertex box before it becomes a render border.
BORDER_MARGIN = 2
#: Frames auto exposure meters, and how many times it may render them.
EXPOSURE_PROBES = 3
EXPOSURE_ITERATIONS = 4


@dataclass
class RenderMesh:
    """One object.

    ``faces (F, 3)`` int; ``vertices`` ``(V, 3)`` static or ``(T, V, 3)`` per frame (float32 keeps
    memory down: 8 people × 300 frames × 13718 vertices is 0.4 GB); ``color`` linear RGB in [0, 1],
    used when there is no texture; ``instance_id`` 0 for the background, ``i + 1`` for person ``i``;
    ``uv (F, 3, 2)`` per face-corner texture coordinates (origin bottom-left, Blender's convention,
    values past 1 repeat the texture); ``texture`` a key of :attr:`RenderJob.textures`;
    ``roughness`` for Cycles (``None``: :data:`DEFAULT_ROUGHNESS`).
    """

    name: str
    faces: np.ndarray
    vertices: np.ndarray
    color: tuple[float, float, float] = (0.6, 0.6, 0.6)
    instance_id: int = 0
    uv: np.ndarray | None = None
    texture: str | None = None
    roughness: float | None = None

    @property
    def animated(self) -> bool:
        return np.asarray(self.vertices).ndim == 3


@dataclass
class RenderJob:
    """A sequence to draw: image size, per-frame camera ``K, R_cw (T,3,3)``, ``t_cw (T,3)``, meshes.

    ``textures`` maps a name to an ``(H, W, 3)`` uint8 sRGB image; ``lighting`` is the scene's sun and
    sky (``None``: ``world_color`` and a default sun); ``quality`` ``preview`` (Workbench) or
    ``final`` (Cycles with ``samples``, ``denoise`` and ``device`` in ``auto|cpu|gpu``); ``preview_aa``
    is Workbench's anti-aliasing of the preview RGB (one of :data:`PREVIEW_AA_CHOICES`);
    ``auto_exposure`` exposes the RGB so the people's median display luma is about
    :data:`~generator.render.exposure.EXPOSURE_TARGET` (off: exposure 0); ``final_lighting`` is how
    ``final`` draws the lighting: ``physical`` (Blender's physical sky matched to the scene's sky, ceiling
    lamps as disk area lights, generator/render/sky.py) or ``simple`` (the sky as a vertical gradient,
    point lamps: the lighting before the physical sky, kept for comparisons); ``motion_blur`` is
    ``final``'s shutter in frame intervals, centred on the frame (0: off; generator/render/motion_blur.py).
    """

    width: int
    height: int
    K: np.ndarray
    R_cw: np.ndarray
    t_cw: np.ndarray
    meshes: list[RenderMesh] = field(default_factory=list)
    world_color: tuple[float, float, float] = (0.55, 0.7, 0.9)
    textures: dict[str, np.ndarray] = field(default_factory=dict)
    lighting: Lighting | None = None
    quality: str = "preview"
    samples: int = 16
    denoise: bool = True
    device: str = "auto"
    preview_aa: str = PREVIEW_AA
    #: meter the people on a few probe frames and expose the RGB for them (generator/render/exposure.py)
    auto_exposure: bool = True
    final_lighting: str = "physical"
    motion_blur: float = 0.0

    @property
    def n_frames(self) -> int:
        return len(self.K)

    def validate(self) -> None:
        """Raise :class:`HCMInputError` naming the field for anything Blender would misdraw."""
        T = self.n_frames
        if not (isinstance(self.width, (int, np.integer)) and isinstance(self.height, (int, np.integer))
                and self.width > 0 and self.height > 0):
            raise HCMInputError(f"RenderJob.width/height: expected positive ints, got {self.width!r}, {self.height!r}")
        if T == 0 or np.shape(self.R_cw) != (T, 3, 3) or np.shape(self.t_cw) != (T, 3):
            raise HCMInputError(f"RenderJob camera: expected K, R_cw (T, 3, 3), t_cw (T, 3) with T > 0, got "
                                f"{np.shape(self.K)}, {np.shape(self.R_cw)}, {np.shape(self.t_cw)}")
        if self.quality not in QUALITIES:
            raise HCMInputError(f"RenderJob.quality: expected one of {QUALITIES}, got {self.quality!r}")
        if self.device not in DEVICES:
            raise HCMInputError(f"RenderJob.device: expected one of {DEVICES}, got {self.device!r}")
        if self.final_lighting not in FINAL_LIGHTINGS:
            raise HCMInputError(f"RenderJob.final_lighting: expected one of {FINAL_LIGHTINGS}, got {self.final_lighting!r}")
        if not (isinstance(self.motion_blur, (int, float, np.floating)) and 0.0 <= self.motion_blur <= MAX_SHUTTER):
            raise HCMInputError(f"RenderJob.motion_blur: expected a shutter in [0, {MAX_SHUTTER}] frames, got "
                                f"{self.motion_blur!r}")
        if self.motion_blur > 0 and self.quality != "final":
            raise HCMInputError(f"RenderJob.motion_blur: only final (Cycles) blurs; got {self.motion_blur!r} with "
                                f"quality {self.quality!r}")
        if self.preview_aa not in PREVIEW_AA_CHOICES:
            raise HCMInputError(f"RenderJob.preview_aa: expected one of {PREVIEW_AA_CHOICES}, got {self.preview_aa!r}")
        if not isinstance(self.samples, (int, np.integer)) or self.samples < 1:
            raise HCMInputError(f"RenderJob.samples: expected an int >= 1, got {self.samples!r}")
        for name, img in self.textures.items():
            img = np.asarray(img)
            if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8 or 0 in img.shape:
                raise HCMInputError(f"RenderJob.textures[{name!r}]: expected (H, W, 3) uint8, got {img.dtype} {img.shape}")
        for m in self.meshes:
            v, f = np.asarray(m.vertices), np.asarray(m.faces)
            if v.ndim not in (2, 3) or v.shape[-1] != 3 or (v.ndim == 3 and v.shape[0] != T):
                raise HCMInputError(f"mesh {m.name!r}: vertices: expected (V, 3) or (T={T}, V, 3), got {v.shape}")
            if f.ndim != 2 or f.shape[1] != 3 or (f.size and (f.min() < 0 or f.max() >= v.shape[-2])):
                raise HCMInputError(f"mesh {m.name!r}: faces: expected (F, 3) indices into {v.shape[-2]} vertices")
            if not 0 <= m.instance_id < ID_SCALE * 255:
                raise HCMInputError(f"mesh {m.name!r}: instance_id: expected 0 … {int(ID_SCALE * 255) - 1}")
            if m.uv is not None and np.shape(m.uv) != (len(f), 3, 2):
                raise HCMInputError(f"mesh {m.name!r}: uv: expected (F={len(f)}, 3, 2), got {np.shape(m.uv)}")
            if m.texture is not None and (m.texture not in self.textures or m.uv is None):
                raise HCMInputError(f"mesh {m.name!r}: texture: expected a key of RenderJob.textures and uv, got "
                                    f"{m.texture!r} (uv {'given' if m.uv is not None else 'missing'})")
            if m.roughness is not None and not 0.0 <= m.roughness <= 1.0:
                raise HCMInputError(f"mesh {m.name!r}: roughness: expected 0 … 1, got {m.roughness!r}")
        ids = [m.instance_id for m in self.meshes if m.instance_id > 0]
        if len(set(ids)) != len(ids):
            raise HCMInputError(f"RenderJob.meshes: instance_id: expected one mesh per person, got {sorted(ids)}")

    @property
    def n_persons(self) -> int:
        """Columns of :attr:`RenderResult.unoccluded_pixels`: the largest instance id."""
        return max((m.instance_id for m in self.meshes), default=0)


@dataclass
class RenderResult:
    """What :func:`render` measured. ``unoccluded_pixels (T, P)`` int64: column ``i`` is instance id
    ``i + 1`` (zeros when the solo renders are off); seconds inside ``bpy.ops.render.render``
    (``render_seconds``, split into ``rgb``/``id``/``solo``), overall and ``per_frame_seconds (T,)``."""

    unoccluded_pixels: np.ndarray
    render_seconds: float
    total_seconds: float
    per_frame_seconds: np.ndarray
    rgb_seconds: float = 0.0
    id_seconds: float = 0.0
    solo_seconds: float = 0.0
    solo_renders: int = 0
    device: str = "CPU"
    denoise: bool = False
    #: the RGB's exposure (stops) and the people's median display luma the metering measured at it
    #: (None: not metered, ``auto_exposure`` off or no RGB)
    exposure: float = 0.0
    metered_luma: float | None = None
    #: ``final``'s lighting (None in preview) and the physical sky's strength (None where not drawn)
    final_lighting: str | None = None
    sky_strength: float | None = None

    def to_dict(self) -> dict:
        return {"unoccluded_pixels": self.unoccluded_pixels.astype(int).tolist(),
                "render_seconds": float(self.render_seconds), "total_seconds": float(self.total_seconds),
                "per_frame_seconds": [float(s) for s in self.per_frame_seconds],
                "rgb_seconds": float(self.rgb_seconds), "id_seconds": float(self.id_seconds),
                "solo_seconds": float(self.solo_seconds), "solo_renders": int(self.solo_renders),
                "device": self.device, "denoise": bool(self.denoise), "exposure": float(self.exposure),
                "metered_luma": None if self.metered_luma is None else float(self.metered_luma),
                "final_lighting": self.final_lighting,
                "sky_strength": None if self.sky_strength is None else float(self.sky_strength)}

    @classmethod
    def from_dict(cls, d: dict) -> RenderResult:
        return cls(np.asarray(d["unoccluded_pixels"], dtype=np.int64).reshape(len(d["per_frame_seconds"]), -1),
                   d["render_seconds"], d["total_seconds"], np.asarray(d["per_frame_seconds"], dtype=np.float64),
                   d["rgb_seconds"], d["id_seconds"], d["solo_seconds"], d["solo_renders"], d["device"], d["denoise"],
                   d.get("exposure", 0.0), d.get("metered_luma"), d.get("final_lighting"), d.get("sky_strength"))


# ------------------------------------------------------------------------------------------ person boxes
def person_boxes(vertices: np.ndarray, K: np.ndarray, R_cw: np.ndarray, t_cw: np.ndarray, width: int,
                 height: int, *, margin: int = BORDER_MARGIN) -> tuple[int, int, int, int] | None:
    """Pixel box ``(col0, row0, col1, row1)`` (ends exclusive, rows top-down) holding the projection of
    ``vertices (V, 3)`` for one camera ``K (3,3)``, ``R_cw (3,3)``, ``t_cw (3,)``, grown by ``margin``
    and clipped to the image; ``None`` when it misses the image. A mesh reaching behind the near
    plane projects without bound, so it gets the whole image."""
    uv, z = project_points(np.asarray(vertices, dtype=np.float64)[None], K[None], R_cw[None], t_cw[None])
    uv, z = uv[0], z[0]
    if np.all(z <= CLIP_START):
        return None
    if np.any(z <= CLIP_START):
        return 0, 0, width, height
    # Pixel j covers u in [j - 0.5, j + 0.5) (pixel centres on integers, docs/conventions.md).
    c0 = int(np.floor(uv[:, 0].min() + 0.5)) - margin
    c1 = int(np.floor(uv[:, 0].max() + 0.5)) + 1 + margin
    r0 = int(np.floor(uv[:, 1].min() + 0.5)) - margin
    r1 = int(np.floor(uv[:, 1].max() + 0.5)) + 1 + margin
    c0, c1, r0, r1 = max(c0, 0), min(c1, width), max(r0, 0), min(r1, height)
    return None if c0 >= c1 or r0 >= r1 else (c0, r0, c1, r1)


def _solo_groups(boxes: dict[int, tuple[int, int, int, int]]) -> list[list[int]]:
    """Greedy groups of instance ids whose boxes overlap no other box of the group."""
    groups: list[list[int]] = []
    for pid, b in boxes.items():
        for g in groups:
            if all(b[2] <= boxes[q][0] or boxes[q][2] <= b[0] or b[3] <= boxes[q][1] or boxes[q][3] <= b[1]
                   for q in g):
                g.append(pid)
                break
        else:
            groups.append([pid])
    return groups


# -------------------------------------------------------------------------------------------- scene
def _new_mesh(bpy, m: RenderMesh):  # pragma: no cover - bpy
    faces = np.asarray(m.faces, dtype=np.int32)
    first = np.asarray(m.vertices[0] if m.animated else m.vertices, dtype=np.float32)
    mesh = bpy.data.meshes.new(m.name)
    mesh.vertices.add(len(first))
    mesh.vertices.foreach_set("co", first.ravel())
    mesh.loops.add(faces.size)
    mesh.loops.foreach_set("vertex_index", faces.ravel())
    mesh.polygons.add(len(faces))
    mesh.polygons.foreach_set("loop_start", np.arange(0, faces.size, 3, dtype=np.int32))
    mesh.polygons.foreach_set("loop_total", np.full(len(faces), 3, dtype=np.int32))
    if m.uv is not None:
        layer = mesh.uv_layers.new(name="uv")
        layer.data.foreach_set("uv", np.asarray(m.uv, dtype=np.float32).ravel())
    mesh.update()
    mesh.validate()
    return mesh


def _new_image(bpy, name: str, pixels: np.ndarray):  # pragma: no cover - bpy
    h, w = pixels.shape[:2]
    img = bpy.data.images.new(name, w, h, alpha=False, float_buffer=False)
    img.colorspace_settings.name = "sRGB"
    rgba = np.ones((h, w, 4), dtype=np.float32)
    rgba[..., :3] = pixels[::-1] / np.float32(255.0)  # Blender's rows go bottom-up
    img.pixels.foreach_set(rgba.ravel())
    # Not packed: packing PNG-encodes the image (a third of a second each); a generated image keeps
    # its pixels in memory for the whole render, which is all this process needs.
    return img


def _new_material(bpy, m: RenderMesh, images: dict):  # pragma: no cover - bpy
    mat = bpy.data.materials.new(m.name)
    mat.diffuse_color = (*m.color, 1.0)  # what Workbench shows without a texture
    nt = mat.node_tree
    bsdf = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    bsdf.inputs["Base Color"].default_value = (*m.color, 1.0)
    bsdf.inputs["Roughness"].default_value = DEFAULT_ROUGHNESS if m.roughness is None else float(m.roughness)
    if m.texture is not None:
        tex = nt.nodes.new("ShaderNodeTexImage")
        tex.image = images[m.texture]
        tex.extension = "REPEAT"
        uvmap = nt.nodes.new("ShaderNodeUVMap")
        uvmap.uv_map = "uv"
        nt.links.new(uvmap.outputs["UV"], tex.inputs["Vector"])
        nt.links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
        nt.nodes.active = tex  # Workbench's TEXTURE colour shows the active image node
    return mat


def _sky_world(bpy, lighting: Lighting | None, world_color):  # pragma: no cover - bpy
    """World with a vertical gradient (horizon at the horizon, zenith overhead) for Cycles;
    ``world.color`` (Workbench's background) is the gradient's mean."""
    world = bpy.data.worlds.new("world")
    if lighting is None:
        zenith = horizon = tuple(world_color)
        strength = 1.0
    else:
        zenith, horizon, strength = lighting.sky_zenith_color, lighting.sky_horizon_color, lighting.sky_intensity
    world.color = tuple(0.5 * (a + b) for a, b in zip(zenith, horizon))
    world["sky_mean"] = tuple(world.color)
    nt = world.node_tree
    if nt is None:
        world.use_nodes = True
        nt = world.node_tree
    bg = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeBackground")
    coord = nt.nodes.new("ShaderNodeTexCoord")
    xyz = nt.nodes.new("ShaderNodeSeparateXYZ")
    mix = nt.nodes.new("ShaderNodeMix")
    mix.data_type = "RGBA"
    mix.clamp_factor = True  # below the horizon stays horizon-coloured
    mix.inputs["A"].default_value = (*horizon, 1.0)
    mix.inputs["B"].default_value = (*zenith, 1.0)
    nt.links.new(coord.outputs["Generated"], xyz.inputs["Vector"])  # the view direction in a world shader
    nt.links.new(xyz.outputs["Z"], mix.inputs["Factor"])
    nt.links.new(mix.outputs["Result"], bg.inputs["Color"])
    bg.inputs["Strength"].default_value = float(strength)
    return world


def _lights(bpy, scene, lighting: Lighting | None, *, area_lamps: bool = False) -> None:  # pragma: no cover - bpy
    """The sun lamp and the scene's lamps: points, or (``area_lamps``) ceiling panels, disks
    :data:`~generator.render.sky.CEILING_LAMP_SIZE` wide shining down with the same power (an area
    light sends it all into the lower half-space, so the floor under a panel gets about twice a point
    lamp's light; exposure follows the people)."""
    from mathutils import Vector

    if lighting is None or lighting.sun_intensity <= 0:
        return
    sun = bpy.data.lights.new("sun", "SUN")
    sun.energy = float(lighting.sun_intensity)
    sun.color = tuple(lighting.sun_color)
    sun.angle = np.deg2rad(0.53)  # the sun's apparent diameter: soft shadow edges
    obj = bpy.data.objects.new("sun", sun)
    # A sun lamp shines along its local −Z, so +Z points at the sun.
    obj.rotation_euler = Vector(lighting.sun_direction).to_track_quat("Z", "Y").to_euler()
    scene.collection.objects.link(obj)
    for k, p in enumerate(lighting.point_lights):
        if area_lamps:  # an area light shines along its local -Z: unrotated, straight down
            light = bpy.data.lights.new(f"lamp{k}", "AREA")
            light.shape, light.size = "DISK", CEILING_LAMP_SIZE
        else:
            light = bpy.data.lights.new(f"lamp{k}", "POINT")
            light.shadow_soft_size = 0.2
        light.energy, light.color = float(p.intensity), tuple(p.color)
        obj = bpy.data.objects.new(f"lamp{k}", light)
        obj.location = tuple(p.position)
        scene.collection.objects.link(obj)


def _build_scene(job: RenderJob, tmp_dir: Path):  # pragma: no cover - exercised through the render tests
    """The scene, its objects (one per mesh), the physical sky's strength (``None``: not drawn) and the
    seconds its probe renders took."""
    import bpy

    bpy.ops.wm.read_factory_settings(use_empty=True)  # no state from an earlier job
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = job.width, job.height
    scene.render.resolution_percentage = 100
    scene.render.film_transparent = False
    scene.render.use_crop_to_border = False
    scene.view_settings.view_transform = "Standard"
    scene.world = _sky_world(bpy, job.lighting, job.world_color)
    physical = job.quality == "final" and job.final_lighting == "physical" and job.lighting is not None
    t0 = time.perf_counter()
    sky_strength = physical_sky(bpy, scene.world, job.lighting, tmp_dir) if physical else None
    sky_seconds = time.perf_counter() - t0
    _lights(bpy, scene, job.lighting, area_lamps=physical)
    images = {name: _new_image(bpy, name, np.asarray(img)) for name, img in job.textures.items()
              if any(m.texture == name for m in job.meshes)}
    objects = []
    for k, m in enumerate(job.meshes):
        obj = bpy.data.objects.new(m.name, _new_mesh(bpy, m))
        obj.data.materials.append(_new_material(bpy, m, images))
        scene.collection.objects.link(obj)
        objects.append(obj)
        if job.motion_blur > 0 and m.animated:  # Cycles must see the vertices between frames
            cache = Path(tmp_dir) / f".mesh{k}.{os.getpid()}.pc2"
            write_pc2(cache, m.vertices)
            mod = obj.modifiers.new("motion", "MESH_CACHE")
            mod.cache_format, mod.filepath = "PC2", str(cache)
            mod.time_mode, mod.play_mode, mod.interpolation = "FRAME", "SCENE", "LINEAR"
            mod.frame_start, mod.frame_scale = 0.0, 1.0
            mod.forward_axis, mod.up_axis = "POS_Y", "POS_Z"  # Blender's own axes: no conversion
            obj["pc2"] = str(cache)
    cam = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
    cam.data.clip_start, cam.data.clip_end = CLIP_START, CLIP_END
    scene.collection.objects.link(cam)
    scene.camera = cam
    apply_camera(cam, blender_camera_params(job.K, job.R_cw, job.t_cw, job.width, job.height),
                 interpolation="LINEAR" if job.motion_blur > 0 else "CONSTANT")
    scene.view_layers[0].use_pass_z = True
    return scene, objects, sky_strength, sky_seconds


def _set_rgb_mode(scene, objects, job: RenderJob, exposure: float = 0.0) -> None:  # pragma: no cover
    scene.view_settings.exposure = float(exposure)
    settings = scene.render.image_settings
    settings.media_type = "IMAGE"
    settings.file_format = "PNG"
    settings.color_mode = "RGB"
    settings.color_depth = "8"
    scene.render.use_border = False
    for obj in objects:
        obj.hide_render = False
    scene.render.dither_intensity = 1.0
    if job.quality == "final":
        scene.render.engine = "CYCLES"
        scene.view_settings.view_transform = "AgX"  # sun irradiance of a few W/m² overexposes Standard
        scene.render.use_motion_blur = job.motion_blur > 0
        if job.motion_blur > 0:
            scene.render.motion_blur_shutter = float(job.motion_blur)
            scene.render.motion_blur_position = "CENTER"  # the frame's ground truth is mid-exposure
        return
    scene.render.engine = "BLENDER_WORKBENCH"
    scene.view_settings.view_transform = "Standard"
    shading = scene.display.shading
    shading.light = "STUDIO"
    shading.color_type = "TEXTURE"
    shading.use_world_space_lighting = True
    # Cavity darkens creases and corners (the folds of a body, where a wall meets the ground) for about
    # 15% of a frame's time; Workbench's cast shadows cost 3.5-4.5x, so they stay off (docs/rendering.md).
    shading.show_cavity = PREVIEW_CAVITY
    shading.cavity_type = "WORLD"
    shading.show_shadows = False
    if job.lighting is not None:  # turn the studio light towards the sun's azimuth
        x, y, _ = job.lighting.sun_direction
        shading.studiolight_rotate_z = float(np.arctan2(y, x))
    scene.display.render_aa = job.preview_aa
    scene.world.color = tuple(scene.world["sky_mean"])  # Workbench's background: the sky's mean


def _set_id_mode(scene, objects, job: RenderJob) -> None:  # pragma: no cover
    scene.render.engine = "BLENDER_WORKBENCH"
    scene.render.use_motion_blur = False  # ids and depth are of the frame itself
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.exposure = 0.0  # the ids are colours: exposure would scale them
    shading = scene.display.shading
    shading.light = "FLAT"
    shading.color_type = "OBJECT"
    shading.show_cavity = shading.show_shadows = False  # they would shade the id colours
    scene.display.render_aa = "OFF"
    scene.render.dither_intensity = 0.0
    scene.world.color = (0.0, 0.0, 0.0)  # background reads back as id 0
    for obj, m in zip(objects, job.meshes):
        obj.color = (m.instance_id / ID_SCALE, 0.0, 0.0, 1.0)
    settings = scene.render.image_settings
    settings.media_type = "MULTI_LAYER_IMAGE"
    settings.file_format = "OPEN_EXR_MULTILAYER"
    settings.color_depth = "32"
    settings.exr_codec = "NONE"  # a temporary file read back at once: compression only costs time


def _setup_cycles(scene, job: RenderJob) -> tuple[str, bool]:  # pragma: no cover - bpy
    """Samples, denoiser and device for ``final``; returns (device used, denoising on)."""
    import _cycles

    cyc = scene.cycles
    cyc.samples = int(job.samples)
    cyc.use_adaptive_sampling = True
    cyc.use_denoising = bool(job.denoise and _cycles.with_openimagedenoise)
    if cyc.use_denoising:
        cyc.denoiser = "OPENIMAGEDENOISE"
    used = select_device(scene, job.device)
    return used, bool(cyc.use_denoising)


def _timed_render(bpy) -> float:  # pragma: no cover - bpy
    t0 = time.perf_counter()
    bpy.ops.render.render(write_still=True)
    return time.perf_counter() - t0


def _pose(scene, objects, job: RenderJob, i: int) -> None:  # pragma: no cover - bpy
    """Frame ``i``: the camera's keyframes and the animated meshes' vertices."""
    scene.frame_set(i)
    for obj, m in zip(objects, job.meshes):
        if m.animated and "pc2" not in obj:  # a point cache poses itself at the scene's frame
            obj.data.vertices.foreach_set("co", np.asarray(m.vertices[i], dtype=np.float32).ravel())
            obj.data.update()


def probe_frames(n_frames: int, count: int = EXPOSURE_PROBES) -> list[int]:
    """``count`` frames spread over the sequence (first, last and between) that auto exposure meters."""
    return sorted({int(round(x)) for x in np.linspace(0, n_frames - 1, min(count, n_frames))})


def _meter_exposure(bpy, scene, objects, job: RenderJob, id_tmp: Path,
                    rgb_tmp: Path) -> tuple[float, float, float]:  # pragma: no cover - bpy
    """The exposure (stops) that puts the people's median display luma on the probe frames at
    :data:`EXPOSURE_TARGET`, the luma measured at it, and the seconds spent in render calls. ``final``
    meters at half resolution and at most 8 samples (the median barely moves with them; the frames
    themselves use the job's)."""
    from hcm.io.frames import read_rgb_png

    frames = probe_frames(job.n_frames)
    cheap = job.quality == "final"
    if cheap:
        keep = scene.render.resolution_percentage, scene.cycles.samples
        scene.render.resolution_percentage, scene.cycles.samples = 50, min(int(job.samples), 8)
    masks, seconds = [], 0.0
    for i in frames:
        _pose(scene, objects, job, i)
        _set_id_mode(scene, objects, job)
        scene.render.filepath = str(id_tmp)
        seconds += _timed_render(bpy)
        masks.append(read_id_exr(id_tmp, depth=False)[0])
    exposure, measured, last = 0.0, None, EXPOSURE_ITERATIONS - 1
    for round_ in range(EXPOSURE_ITERATIONS):
        rgbs = []
        for i in frames:
            _pose(scene, objects, job, i)
            _set_rgb_mode(scene, objects, job, exposure)
            scene.render.filepath = str(rgb_tmp)
            seconds += _timed_render(bpy)
            rgbs.append(read_rgb_png(rgb_tmp))
        measured, _ = people_luma(rgbs, masks)
        after = next_exposure(exposure, measured)
        if abs(measured - EXPOSURE_TARGET) <= EXPOSURE_TOLERANCE or after == exposure or round_ == last:
            break  # the exposure returned is always the one the luma was measured at
        exposure = after
    if cheap:
        scene.render.resolution_percentage, scene.cycles.samples = keep
    rgb_tmp.unlink(missing_ok=True)
    return exposure, float(measured), seconds


def render(job: RenderJob, out_dir: str | Path, *, on_frame=None, on_labels=None, unoccluded: bool = True,
           rgb: bool = True) -> RenderResult:  # pragma: no cover
    """Render every frame into ``out_dir``: ``rgb/%06d.png`` (not with ``rgb=False``), ``depth/%06d.exr``
    (planar depth, ``inf`` = no hit), ``masks/%06d.png`` (uint16 instance ids), through ``hcm.io.frames``.
    ``on_labels(i, ids, depth)`` gets each frame's arrays as written (the ground truth is labelled from
    them, not from the files); ``on_frame(i)`` is called after each frame. Call once per process (Blender
    keeps global state); the scene is rebuilt from factory settings."""
    import bpy

    t_start = time.perf_counter()
    job.validate()
    out_dir = Path(out_dir)
    for sub in (RGB_DIR, DEPTH_DIR, MASK_DIR) if rgb else (DEPTH_DIR, MASK_DIR):
        (out_dir / sub).mkdir(parents=True, exist_ok=True)
    scene, objects, sky_strength, t_rgb = _build_scene(job, out_dir)  # the sky's probe renders are RGB work
    device, denoise = _setup_cycles(scene, job) if job.quality == "final" else ("CPU", False)
    T, P = job.n_frames, job.n_persons
    K, R_cw, t_cw = (np.asarray(a, dtype=np.float64) for a in (job.K, job.R_cw, job.t_cw))
    persons = {m.instance_id: k for k, m in enumerate(job.meshes) if m.instance_id > 0}
    counts = np.zeros((T, P), dtype=np.int64)
    per_frame = np.zeros(T)
    t_id = t_solo = 0.0
    n_solo = 0
    tmp = out_dir / f".ids.{os.getpid()}.exr"
    rgb_tmp = out_dir / (RGB_DIR if rgb else ".") / f".rgb.{os.getpid()}.png"
    exposure, metered = 0.0, None
    if rgb and job.auto_exposure:
        exposure, metered, t_meter = _meter_exposure(bpy, scene, objects, job, tmp, rgb_tmp)
        t_rgb += t_meter  # metering is RGB work
    for i in range(T):
        t_frame = time.perf_counter()
        _pose(scene, objects, job, i)
        if rgb:
            _set_rgb_mode(scene, objects, job, exposure)
            scene.render.filepath = str(rgb_tmp)
            t_rgb += _timed_render(bpy)
            os.replace(rgb_tmp, frame_path(out_dir, RGB_DIR, i))
        _set_id_mode(scene, objects, job)
        scene.render.filepath = str(tmp)
        t_id += _timed_render(bpy)
        ids, depth = read_id_exr(tmp)
        write_depth_exr(frame_path(out_dir, DEPTH_DIR, i), depth)
        write_mask_png(frame_path(out_dir, MASK_DIR, i), ids)
        if on_labels is not None:
            on_labels(i, ids, depth)
        if unoccluded and persons:
            boxes = {}
            for pid, k in persons.items():
                m = job.meshes[k]
                box = person_boxes(m.vertices[i] if m.animated else m.vertices, K[i], R_cw[i], t_cw[i],
                                   job.width, job.height)
                if box is not None:
                    boxes[pid] = box
            for group in _solo_groups(boxes):
                for obj, m in zip(objects, job.meshes):
                    obj.hide_render = m.instance_id not in group
                c0 = min(boxes[p][0] for p in group)
                r0 = min(boxes[p][1] for p in group)
                c1 = max(boxes[p][2] for p in group)
                r1 = max(boxes[p][3] for p in group)
                r = scene.render
                r.use_border = (c0, r0, c1, r1) != (0, 0, job.width, job.height)
                # Blender's border is in fractions of the image, y from the bottom.
                r.border_min_x, r.border_max_x = c0 / job.width, c1 / job.width
                r.border_min_y, r.border_max_y = 1.0 - r1 / job.height, 1.0 - r0 / job.height
                t_solo += _timed_render(bpy)
                n_solo += 1
                solo, _ = read_id_exr(tmp, depth=False)
                for p in group:
                    counts[i, p - 1] = int(np.count_nonzero(solo == p))
            scene.render.use_border = False
            for obj in objects:
                obj.hide_render = False
        per_frame[i] = time.perf_counter() - t_frame
        if on_frame is not None:
            on_frame(i)
    tmp.unlink(missing_ok=True)
    for obj in objects:
        if "pc2" in obj:
            Path(obj["pc2"]).unlink(missing_ok=True)
    return RenderResult(counts, t_rgb + t_id + t_solo, time.perf_counter() - t_start, per_frame,
                        t_rgb, t_id, t_solo, n_solo, device, denoise, exposure, metered,
                        job.final_lighting if job.quality == "final" else None, sky_strength)


# ------------------------------------------------------------------------------------ job files
def save_job(job: RenderJob, path: str | Path) -> None:
    """Write ``job`` as one ``.npz`` (arrays as they are, options as JSON), so that a fresh process
    can render it: ``python -m generator.render.blender JOB.npz OUT_DIR [--no-unoccluded]``."""
    import json

    job.validate()
    arrays: dict[str, np.ndarray] = {"K": np.asarray(job.K), "R_cw": np.asarray(job.R_cw),
                                     "t_cw": np.asarray(job.t_cw)}
    meshes = []
    for k, m in enumerate(job.meshes):
        arrays[f"mesh{k}_faces"], arrays[f"mesh{k}_vertices"] = np.asarray(m.faces), np.asarray(m.vertices)
        if m.uv is not None:
            arrays[f"mesh{k}_uv"] = np.asarray(m.uv)
        meshes.append({"name": m.name, "color": [float(c) for c in m.color], "instance_id": int(m.instance_id),
                       "texture": m.texture, "roughness": None if m.roughness is None else float(m.roughness)})
    names = sorted(job.textures)
    for t, name in enumerate(names):
        arrays[f"texture{t}"] = np.asarray(job.textures[name])
    options = {"width": int(job.width), "height": int(job.height), "meshes": meshes, "textures": names,
               "world_color": [float(c) for c in job.world_color], "quality": job.quality,
               "samples": int(job.samples), "denoise": bool(job.denoise), "device": job.device,
               "preview_aa": job.preview_aa, "auto_exposure": bool(job.auto_exposure),
               "final_lighting": job.final_lighting, "motion_blur": float(job.motion_blur),
               "lighting": None if job.lighting is None else job.lighting.to_dict()}
    from hcm.io.atomic import write_npz

    arrays["options"] = np.array(json.dumps(options))
    write_npz(path, arrays, compress=False)  # vertices are most of it and barely compress


def load_job(path: str | Path) -> RenderJob:
    """The :class:`RenderJob` written by :func:`save_job`."""
    import json

    from hcm.errors import FormatError

    path = Path(path)
    try:
        d = np.load(path, allow_pickle=False)
        o = json.loads(str(d["options"]))
    except (OSError, KeyError, ValueError) as exc:
        raise FormatError(path, "options", "a render job written by save_job", f"{type(exc).__name__}: {exc}") from None
    meshes = [RenderMesh(m["name"], d[f"mesh{k}_faces"], d[f"mesh{k}_vertices"], tuple(m["color"]), m["instance_id"],
                         d[f"mesh{k}_uv"] if f"mesh{k}_uv" in d else None, m["texture"], m["roughness"])
              for k, m in enumerate(o["meshes"])]
    return RenderJob(o["width"], o["height"], d["K"], d["R_cw"], d["t_cw"], meshes, tuple(o["world_color"]),
                     {name: d[f"texture{t}"] for t, name in enumerate(o["textures"])},
                     None if o["lighting"] is None else Lighting.from_dict(o["lighting"]),
                     o["quality"], o["samples"], o["denoise"], o["device"], o.get("preview_aa", PREVIEW_AA),
                     o.get("auto_exposure", True), o.get("final_lighting", "physical"),
                     o.get("motion_blur", 0.0))


def main(argv: list[str] | None = None) -> None:  # pragma: no cover - bpy
    """Render a saved job in this (fresh) process; writes ``OUT_DIR/render.json`` (the result)."""
    import argparse

    from hcm.io.atomic import write_json

    ap = argparse.ArgumentParser(prog="python -m generator.render.blender", description=main.__doc__)
    ap.add_argument("job")
    ap.add_argument("out_dir")
    ap.add_argument("--no-unoccluded", action="store_true", help="skip the solo renders")
    args = ap.parse_args(argv)
    result = render(load_job(args.job), args.out_dir, unoccluded=not args.no_unoccluded)
    write_json(Path(args.out_dir) / "render.json", result.to_dict())


if __name__ == "__main__":  # pragma: no cover
    main()
