"""Cycles ``final`` quality at 160×90: it renders, and masks/depth are the exact Workbench id passes of
the preview, whatever the quality. Blender runs in a subprocess (one per sequence)."""

import subprocess
import sys
import textwrap

import numpy as np
import pytest

from generator.render.blender import RenderJob, RenderMesh, RenderResult, save_job
from generator.scenes.model import Lighting, PointLight
from hcm.body import MID_PHENOTYPE, get_body_model
from hcm.geometry import look_at_R_cw
from hcm.io.frames import read_depth_exr, read_mask_png, read_rgb_png
from hcm.motion.procedural import sample

W, H, T = 160, 90, 2
LIGHT = Lighting((-0.3, -0.6, 0.74), 4.0, (1.0, 0.95, 0.88), (0.25, 0.4, 0.85), (0.75, 0.8, 0.85), 1.0,
                 [PointLight((1.0, -1.0, 2.5), 300.0, (1.0, 0.85, 0.7))])


def run_job(job: RenderJob, out) -> subprocess.CompletedProcess:
    out.mkdir(parents=True, exist_ok=True)
    save_job(job, out / "job.npz")
    return subprocess.run([sys.executable, "-m", "generator.render.blender", str(out / "job.npz"), str(out)],
                          capture_output=True, text=True, timeout=300)


def scene_job(*, pan: float = 0.0, **kw) -> RenderJob:
    """A walking Anny body on a checker-textured ground, lit by LIGHT; ``pan`` moves the camera sideways
    by that many metres a frame."""
    body = get_body_model("anny")
    motion = sample("walk_straight", np.random.default_rng(1), n_frames=T)
    out = body.forward(MID_PHENOTYPE, motion.global_orient, motion.body_pose, motion.transl)
    sole = body.rest_sole_z(MID_PHENOTYPE)
    target = out.joints[:, 0].mean(axis=0)
    eye = np.tile(target + [1.5, -3.5, 0.8], (T, 1)) + np.outer(np.arange(T), [pan, 0.0, 0.0])
    R_cw = look_at_R_cw(eye, np.tile(target, (T, 1)))
    t_cw = -np.einsum("tij,tj->ti", R_cw, eye)
    K = np.tile(np.array([[150.0, 0, W / 2 - 0.5], [0, 150.0, H / 2 - 0.5], [0, 0, 1]]), (T, 1, 1))
    tex = np.full((32, 32, 3), (200, 190, 170), np.uint8)
    tex[:16, :16] = tex[16:, 16:] = (60, 70, 90)
    ground = np.array([[-20, -20, 0], [20, -20, 0], [20, 20, 0], [-20, 20, 0]], float) + [0, 0, sole]
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    meshes = [RenderMesh("ground", faces, ground, (0.5, 0.5, 0.5), 0, uv=ground[faces][..., :2] / 2.0,
                         texture="checker", roughness=0.9),
              RenderMesh("person0", body.faces, out.vertices.astype(np.float32), (0.8, 0.5, 0.3), 1)]
    return RenderJob(W, H, K, R_cw, t_cw, meshes, textures={"checker": tex}, lighting=LIGHT, **kw)


@pytest.mark.slow
def test_final_renders_and_masks_match_preview(tmp_path):
    import json

    results, frames = {}, {}
    for q in ("preview", "final"):
        run = run_job(scene_job(quality=q, samples=4, device="auto"), tmp_path / q)
        assert run.returncode == 0, run.stderr[-3000:]
        results[q] = RenderResult.from_dict(json.loads((tmp_path / q / "render.json").read_text()))
        frames[q] = [(read_mask_png(tmp_path / q / "masks" / f"{i:06d}.png"),
                      read_depth_exr(tmp_path / q / "depth" / f"{i:06d}.exr"),
                      read_rgb_png(tmp_path / q / "rgb" / f"{i:06d}.png")) for i in range(T)]
    for (m_p, d_p, rgb_p), (m_f, d_f, rgb_f) in zip(frames["preview"], frames["final"]):
        assert set(np.unique(m_f)) == {0, 1}
        np.testing.assert_array_equal(m_f, m_p)  # masks and depth do not depend on the quality
        np.testing.assert_array_equal(d_f, d_p)
        assert rgb_f.shape == (H, W, 3) and rgb_f.std() > 5
        assert np.abs(rgb_f.astype(int) - rgb_p).mean() > 3  # Cycles, not a copy of the preview
        person = rgb_f[m_f == 1].mean(axis=0)
        assert person[0] > person[2]  # the orange body stays warmer than blue
    np.testing.assert_array_equal(results["final"].unoccluded_pixels, results["preview"].unoccluded_pixels)
    oidn = subprocess.run([sys.executable, "-c", "import bpy, _cycles; print(_cycles.with_openimagedenoise)"],
                          capture_output=True, text=True, timeout=120).stdout.split()[-1]
    assert results["final"].denoise == (oidn == "True") and results["preview"].denoise is False
    assert results["final"].device in ("CPU", "OPTIX", "CUDA", "HIP", "METAL", "ONEAPI")


def _frames(out, n):
    return [(read_mask_png(out / "masks" / f"{i:06d}.png"), read_depth_exr(out / "depth" / f"{i:06d}.exr"),
             read_rgb_png(out / "rgb" / f"{i:06d}.png").astype(float)) for i in range(n)]


@pytest.mark.slow
def test_motion_blur_blurs_the_rgb_and_nothing_else(tmp_path):
    """A camera panning 0.5 m a frame, a shutter of one frame: the RGB loses sharpness across the pan, while
    masks, depth and unoccluded counts are bit for bit those of the same job without blur."""
    import json

    frames, counts = {}, {}
    for shutter in (0.0, 1.0):
        out = tmp_path / f"blur{shutter}"
        run = run_job(scene_job(quality="final", samples=8, motion_blur=shutter, pan=0.5), out)
        assert run.returncode == 0, run.stderr[-3000:]
        frames[shutter] = _frames(out, T)
        counts[shutter] = RenderResult.from_dict(json.loads((out / "render.json").read_text())).unoccluded_pixels
        assert not list(out.glob(".*.pc2"))  # the point caches are gone
    np.testing.assert_array_equal(counts[1.0], counts[0.0])
    for (m0, d0, rgb0), (m1, d1, rgb1) in zip(frames[0.0], frames[1.0]):
        np.testing.assert_array_equal(m1, m0)
        np.testing.assert_array_equal(d1, d0)
        sharp, blurred = (np.abs(np.diff(rgb, axis=1)).mean() for rgb in (rgb0, rgb1))
        print(f"motion blur keeps {blurred / sharp:.3f} of the horizontal detail")
        assert blurred < 0.92 * sharp  # printed 0.845 and 0.856 of the sharp frames' horizontal detail


DETECT = textwrap.dedent("""
    import bpy
    bpy.ops.wm.read_factory_settings(use_empty=True)
    from generator.render.gpu import detect_gpu
    print("GPU=" + repr(detect_gpu()))
""")


@pytest.mark.slow
def test_detect_gpu_and_gpu_request(tmp_path):
    run = subprocess.run([sys.executable, "-c", DETECT], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr[-3000:]
    found = eval(run.stdout.split("GPU=")[-1].strip())  # repr of None or a backend name
    assert found is None or found in ("OPTIX", "CUDA", "HIP", "METAL", "ONEAPI")
    run = run_job(scene_job(quality="final", samples=1, device="gpu"), tmp_path / "gpu")
    if found is None:  # asked for a GPU that is not there: a clear error, not a silent CPU render
        assert run.returncode != 0 and "RenderJob.device" in run.stderr
    else:
        assert run.returncode == 0, run.stderr[-3000:]
