"""One sequence, from its spec to a complete folder (docs/formats.md), written atomically.

    spec = make_spec(config, index)
    result = generate_sequence(spec, out_root, quality="preview")     # out_root/seq_00003/

Steps: :func:`generator.spec.realize` rebuilds the motions and the camera; ``hcm.body`` gives each
person's joints, COCO keypoints and mesh; the Blender adapter draws RGB, exact masks, planar depth and
each person's solo silhouette; ground truth comes from the spec's geometry, with the masks and depth
deciding only what is hidden (:mod:`generator.groundtruth`). Everything is written into
``out_root/.tmp-<name>-<pid>/`` and renamed to ``out_root/<name>`` when complete, so a killed run leaves
no half-written sequence under its final name.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from generator.scenes import Lighting
from generator.groundtruth import BodyTrack, FrameLabeler, ground_truth_from_labels, terrain_contacts
from generator.garments import posed_garment
from generator.hair import posed_hair
from generator.scenes.static import static_scene
from generator.spec import SequenceContent, SequenceSpec, realize, write_spec
from hcm.body import get_body_model
from hcm.io.dataset import SequenceGT, write_sequence
from hcm.io.frames import DEPTH_DIR, MASK_DIR, RGB_DIR, frame_path
from hcm.io.scene import STATIC_SCENE_FILE, write_static_scene

GENERATOR_VERSION = "0.4.0"
#: Files a complete sequence folder holds besides the per-frame folders. (``scene_static.npz`` is
#: written too but not required: sequences made before it existed stay complete.)
SEQUENCE_FILES = ("meta.json", "camera.npz", "people.npz", "camera_tum.txt", "spec.json")
#: Texture sizes (pixels) of the ground and obstacle materials and of a person's body.
MATERIAL_TEXTURE_SIZE = 512
BODY_TEXTURE_SIZE = 1024
#: Light of user scenes, which bring none: a sun 50° high and a pale sky.
DEFAULT_LIGHTING = Lighting(sun_direction=(0.45, 0.3, 0.84), sun_intensity=3.0, sun_color=(1.0, 0.96, 0.9),
                            sky_zenith_color=(0.35, 0.5, 0.8), sky_horizon_color=(0.75, 0.8, 0.88), sky_intensity=1.0)


@dataclass
class SequenceResult:
    """Where a sequence went and what it cost (seconds, by stage)."""

    path: Path
    timings: dict[str, float] = field(default_factory=dict)
    #: what rendered it: ``CPU`` or the Cycles GPU backend (``OPTIX``, ``CUDA``, …; ``final`` only)
    device: str = "CPU"


def body_tracks(content: SequenceContent) -> list[BodyTrack]:
    """Joints, keypoints, float32 mesh vertices and contacts of every person of ``content``."""
    body = get_body_model(content.spec.body_model)
    out = []
    for p in content.people:
        fw = body.forward(p.phenotype, p.global_orient, p.body_pose, p.transl)
        contacts = terrain_contacts(fw.joints, content.spec.fps, body.rest_joints(p.phenotype),
                                    float(body.rest_sole_z(p.phenotype)), content.scene.terrain_height)
        hair = posed_hair(p.spec.look.hair_style, body, p.phenotype, fw.bone_poses)
        garment = posed_garment(p.spec.look, body, p.phenotype, fw.bone_poses)
        out.append(BodyTrack(p.phenotype, p.global_orient, p.body_pose, p.transl, fw.joints, fw.coco17,
                             fw.vertices.astype(np.float32), contacts, fw.bone_poses, hair, garment))
    return out


def _material_key(material) -> str:
    return hashlib.sha1(json.dumps(material.to_dict(), sort_keys=True).encode()).hexdigest()[:16]


def build_render_job(content: SequenceContent, bodies: list[BodyTrack], *, quality: str, samples: int = 16,
                     denoise: bool = True, motion_blur: float = 0.0, final_lighting: str = "physical"):
    """The plain-data :class:`~generator.render.blender.RenderJob` of a realised sequence: the scene's
    textured terrain and obstacles (instance 0), then person ``i`` as instance ``i + 1`` with its look."""
    from generator.looks import body_uv, paint_body_texture
    from generator.meshes import scene_meshes
    from generator.render.blender import RenderJob, RenderMesh
    from generator.textures import paint_material

    spec = content.spec
    textures: dict[str, np.ndarray] = {}
    meshes = []
    if content.scene.family == "user":  # meshes of the user's file, in their own colours
        for k, m in enumerate(content.scene.render_meshes()):
            meshes.append(RenderMesh(f"{m.role}_{k:03d}", m.faces, m.vertices, color=tuple(m.color), instance_id=0))
    else:
        for m in scene_meshes(content.scene):
            key = None
            if m.material is not None:
                key = "mat_" + _material_key(m.material)
                if key not in textures:
                    textures[key] = paint_material(m.material, size=MATERIAL_TEXTURE_SIZE)
            color = tuple(m.material.base_color) if m.material is not None else (0.6, 0.6, 0.6)
            meshes.append(RenderMesh(m.name, m.faces, m.vertices, color=color, instance_id=0, uv=m.uv,
                                     texture=key))
    model = get_body_model(spec.body_model)
    uv = body_uv(model)
    for i, (p, b) in enumerate(zip(content.people, bodies)):
        key = f"person_{i}"
        textures[key] = paint_body_texture(p.spec.look, model, size=BODY_TEXTURE_SIZE)
        faces, vertices, corners = model.faces, b.vertices, uv
        worn = b.attachments()
        if worn:  # one mesh a person: hair and garments are theirs in every pass, their UVs on their texture
            offsets = np.cumsum([b.vertices.shape[1]] + [a.vertices.shape[1] for a in worn])
            faces = np.vstack([faces] + [a.mesh.faces + o for a, o in zip(worn, offsets)])
            vertices, corners = b.outline_vertices(), np.concatenate([uv] + [a.mesh.uv for a in worn])
        meshes.append(RenderMesh(key, faces, vertices, color=tuple(p.spec.look.skin),
                                 instance_id=i + 1, uv=corners, texture=key))
    cam = content.camera
    lighting = getattr(content.scene, "lighting", None) or DEFAULT_LIGHTING
    return RenderJob(spec.width, spec.height, cam.K, cam.R_cw, cam.t_cw, meshes,
                     world_color=tuple(lighting.sky_horizon_color), textures=textures, lighting=lighting,
                     quality=quality, samples=samples, denoise=denoise, motion_blur=motion_blur,
                     final_lighting=final_lighting)


def sequence_meta(spec: SequenceSpec, content: SequenceContent, *, quality: str, rgb: bool = True,
                  exposure: float | None = None, usd: bool = True, motion_blur: float = 0.0) -> dict:
    """``meta.json`` (docs/formats.md): what a user of the sequence needs to know, JSON-ready. ``"rgb":
    false`` only in a sequence made without RGB frames (``--no-rgb``), ``"usd": false`` only in one made
    without ``scene.usdc`` (``--no-usd``); otherwise the keys are absent. ``exposure``: the stops the RGB
    frames were exposed by (auto exposure), where there are any; ``"motion_blur"`` (the shutter, in frame
    intervals, centred on the frame) only in a sequence whose RGB frames are blurred."""
    blur = {"motion_blur": {"shutter": float(motion_blur), "position": "center"}} if rgb and motion_blur > 0 else {}
    return (({} if rgb else {"rgb": False}) | ({} if usd else {"usd": False}) | blur
            | ({} if exposure is None else {"exposure": float(exposure)})) | {
        "name": spec.name, "seed": int(spec.seed), "dataset_seed": int(spec.dataset_seed), "index": int(spec.index),
        "scene": content.scene.id, "scene_family": content.scene.family, "indoor": bool(content.scene.indoor),
        "camera": spec.camera, "camera_target": int(spec.camera_target), "fps": float(spec.fps),
        "n_frames": int(spec.n_frames), "width": int(spec.width), "height": int(spec.height),
        "body_model": spec.body_model, "quality": quality, "generator_version": GENERATOR_VERSION,
        "people": [{"id": i, "motion_id": p.motion_id, "motion_source": p.motion_source,
                    "phenotype": [float(v) for v in p.phenotype], "look": p.look.to_dict()}
                   for i, p in enumerate(spec.people)],
    }


def has_rgb(meta: dict) -> bool:
    """Whether a sequence's ``meta.json`` says it has RGB frames (all do but those of ``--no-rgb``)."""
    return meta.get("rgb", True) is not False


def tmp_dir_for(out_root: Path, name: str) -> Path:
    return out_root / f".tmp-{name}-{os.getpid()}"


def generate_sequence(spec: SequenceSpec, out_root: str | Path, *, quality: str = "preview", samples: int = 16,
                      denoise: bool = True, usd: bool = True, rgb: bool = True, motion_blur: float = 0.0,
                      final_lighting: str = "physical",
                      on_frame: Callable[[int], None] | None = None) -> SequenceResult:
    """Render ``spec`` and write its complete folder ``out_root/<spec.name>`` (replacing a broken one);
    ``rgb=False`` skips the RGB pass (the ground truth, masks and depth are the same bytes);
    ``motion_blur`` and ``final_lighting`` are ``final``'s (generator/render/blender.py ``RenderJob``)."""
    from generator.render.blender import render

    out_root = Path(out_root)
    out_root.mkdir(parents=True, exist_ok=True)
    timings: dict[str, float] = {}
    clock = time.perf_counter()
    # Process CPU time (all threads: Blender's and software OpenGL's): cpu / wall is the cores a worker
    # keeps busy, which bounds what more workers on the same cores can give (docs/scale.md).
    cpu_start, wall_start = time.process_time(), clock

    def lap(name: str) -> None:
        nonlocal clock
        now = time.perf_counter()
        timings[name] = timings.get(name, 0.0) + now - clock
        clock = now

    content = realize(spec)
    bodies = body_tracks(content)
    lap("spec_and_bodies")
    tmp = tmp_dir_for(out_root, spec.name)
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir()
    job = build_render_job(content, bodies, quality=quality, samples=samples, denoise=denoise, motion_blur=motion_blur,
                           final_lighting=final_lighting)
    lap("render_job")
    labels = FrameLabeler(bodies, content.camera)  # labelled in the render loop: no frame is read back
    result = render(job, tmp, on_frame=on_frame, on_labels=labels.add, rgb=rgb)
    timings["render_calls"] = float(result.render_seconds)
    timings.update(rgb_pass=float(result.rgb_seconds), id_pass=float(result.id_seconds),
                   solo_passes=float(result.solo_seconds))
    lap("render")
    people = ground_truth_from_labels(bodies, content.camera, labels, result.unoccluded_pixels, width=spec.width,
                                      height=spec.height)
    exposure = float(result.exposure) if rgb else None
    seq = SequenceGT(spec.name, sequence_meta(spec, content, quality=quality, rgb=rgb, exposure=exposure, usd=usd,
                                              motion_blur=motion_blur),
                     content.camera, people)
    write_sequence(tmp, seq)
    write_spec(tmp / "spec.json", spec)
    # The scene the queries of perception and hcm-check read, without generator.spec or a user's file.
    write_static_scene(tmp / STATIC_SCENE_FILE, static_scene(content.scene))
    lap("ground_truth")
    if usd:
        write_usd(tmp / "scene.usdc", job, bodies, body_model=spec.body_model, fps=spec.fps)
        lap("usd")
    timings["render_outside_calls"] = timings["render"] - timings["render_calls"]
    cpu = {"process_s": time.process_time() - cpu_start, "wall_s": time.perf_counter() - wall_start}
    (tmp / "render_log.json").write_text(json.dumps({"quality": quality, "samples": samples, "denoise": denoise,
                                                     "rgb": rgb, "device": result.device, "exposure": exposure,
                                                     "metered_luma": result.metered_luma,
                                                     "final_lighting": result.final_lighting,
                                                     "sky_strength": result.sky_strength,
                                                     "motion_blur": float(motion_blur),
                                                     "per_frame_s": [float(v) for v in result.per_frame_seconds],
                                                     "timings_s": timings, "cpu": cpu},
                                                    indent=1) + "\n")
    final = out_root / spec.name
    if final.exists():  # a broken folder from an earlier run: move aside first, so the rename is atomic
        trash = out_root / f".trash-{spec.name}-{os.getpid()}"
        os.replace(final, trash)
        shutil.rmtree(trash)
    os.replace(tmp, final)
    return SequenceResult(final, timings, device=str(result.device))


def write_usd(path: Path, job, bodies: list[BodyTrack], *, body_model: str, fps: float) -> None:
    """``scene.usdc`` of a render job: static scene meshes, the camera, and person ``i`` (the job's
    instance ``i + 1``) as a UsdSkel body from ``bodies[i]``'s rig and bone poses, or as a point cache of
    its vertices for a model without a rig (docs/usd.md)."""
    from generator.usd_export import UsdMesh, UsdSkinnedBody, write_scene_usd

    model = get_body_model(body_model)
    meshes, skinned = [], []
    for m in job.meshes:
        if m.instance_id > 0:
            b = bodies[m.instance_id - 1]
            rig = model.rig(b.phenotype) if b.bone_poses is not None else None
            if rig is not None:
                outline = b.outline_vertices()
                extent = np.stack([outline.min(axis=1), outline.max(axis=1)], axis=1)
                skinned.append(UsdSkinnedBody(m.name, rig, b.bone_poses, np.asarray(m.color, dtype=np.float64),
                                              extent, b.hair, b.garment))
                continue
        kind = ("person" if m.instance_id > 0 else
                "terrain" if m.name == "terrain" or m.name.startswith("ground_") else "obstacle")
        meshes.append(UsdMesh(m.name, np.asarray(m.faces), np.asarray(m.vertices),
                              np.asarray(m.color, dtype=np.float64), kind))
    write_scene_usd(path, meshes=meshes, bodies=skinned, K=job.K, R_cw=job.R_cw, t_cw=job.t_cw, width=job.width,
                    height=job.height, fps=fps)


def is_complete(seq_dir: Path, n_frames: int | None = None) -> bool:
    """Whether ``seq_dir`` holds every file of a finished sequence (cheap: names and counts only)."""
    if not seq_dir.is_dir() or not all((seq_dir / f).is_file() for f in SEQUENCE_FILES):
        return False
    try:
        meta = json.loads((seq_dir / "meta.json").read_text())
        T = int(meta["n_frames"])
    except (OSError, ValueError, KeyError, TypeError):
        return False
    if n_frames is not None and T != n_frames:
        return False
    kinds = (RGB_DIR, MASK_DIR, DEPTH_DIR) if has_rgb(meta) else (MASK_DIR, DEPTH_DIR)
    return all(frame_path(seq_dir, kind, T - 1).is_file() and len(list((seq_dir / kind).iterdir())) == T
               for kind in kinds)
