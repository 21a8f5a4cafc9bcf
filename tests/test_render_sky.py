"""``final``'s physical sky: the sun angles and the irradiance measure on hand cases, and in Blender the
sky's sun where the scene's sun is and its strength matched to the gradient sky it replaces."""

from __future__ import annotations

import math
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from generator.render.sky import PROBE_SIZE, horizontal_irradiance, sky_sun_angles


def test_sun_angles_follow_blenders_sky_convention():
    # Rotation about +Z from +Y towards +X (measured on Blender's equirectangular renders: docs/rendering.md).
    assert sky_sun_angles((0.0, 1.0, 0.0)) == pytest.approx((0.0, 0.0))
    assert sky_sun_angles((1.0, 0.0, 0.0)) == pytest.approx((0.0, math.pi / 2))
    assert sky_sun_angles((0.0, -1.0, 0.0)) == pytest.approx((0.0, math.pi))
    assert sky_sun_angles((-1.0, 0.0, 0.0)) == pytest.approx((0.0, 3 * math.pi / 2))
    s = math.sqrt(0.5)
    assert sky_sun_angles((s * s, s * s, s)) == pytest.approx((math.pi / 4, math.pi / 4))


def test_horizontal_irradiance_of_hand_skies():
    W, H = PROBE_SIZE
    uniform = np.ones((H, W, 3))
    assert horizontal_irradiance(uniform) == pytest.approx(math.pi, rel=2e-3)  # midpoint rule at 32 rows
    assert horizontal_irradiance(3.0 * uniform) == pytest.approx(3 * horizontal_irradiance(uniform))
    below = uniform.copy()
    below[: H // 2] = 0.0  # only the lower half lit: an upward-facing surface sees none of it
    assert horizontal_irradiance(below) == 0.0
    # Radiance L(θ) = cos θ (brightest overhead): ∫ cos² θ dω = 2π/3.
    elevation = (0.5 - (np.arange(H) + 0.5) / H) * math.pi
    zenith_bright = np.repeat(np.clip(np.sin(elevation), 0, None)[:, None, None], W, axis=1).repeat(3, axis=2)
    assert horizontal_irradiance(zenith_bright) == pytest.approx(2 * math.pi / 3, rel=5e-3)
    green = np.zeros((H, W, 3))
    green[..., 1] = 1.0  # luminance: Rec. 709 weights
    assert horizontal_irradiance(green) == pytest.approx(0.7152 * horizontal_irradiance(uniform))


SKY = textwrap.dedent("""
    import math, sys
    from pathlib import Path
    import bpy, numpy as np
    from generator.render.blender import _sky_world
    from generator.render.sky import _probe_irradiance, physical_sky, sky_sun_angles
    from generator.scenes.model import Lighting
    from hcm.io.frames import read_exr_channels

    out = Path(sys.argv[1])
    bpy.ops.wm.read_factory_settings(use_empty=True)
    light = Lighting((-0.3, -0.6, 0.74), 4.0, (1.0, 0.95, 0.88), (0.25, 0.4, 0.85), (0.75, 0.8, 0.85), 1.2, [])
    world = _sky_world(bpy, light, (0.5, 0.5, 0.5))
    gradient = _probe_irradiance(bpy, world, out / "g.exr")
    strength = physical_sky(bpy, world, light, out)
    print("GRADIENT", gradient, "PHYSICAL", _probe_irradiance(bpy, world, out / "p.exr"), "STRENGTH", strength)
    # The sky's own sun, widened, where the scene's sun is: the brightest pixel of a panorama.
    sky = next(n for n in world.node_tree.nodes if n.bl_idname == "ShaderNodeTexSky")
    sky.sun_disc, sky.sun_size = True, math.radians(8)
    scene = bpy.data.scenes.new("pano")
    scene.world = world
    cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
    cam.data.type, cam.data.panorama_type = "PANO", "EQUIRECTANGULAR"
    cam.rotation_euler = (math.pi / 2, 0.0, 0.0)  # looking along +Y: the middle column is +Y
    scene.collection.objects.link(cam)
    scene.camera = cam
    scene.render.engine = "CYCLES"
    scene.cycles.samples = 4
    scene.render.resolution_x, scene.render.resolution_y = 144, 72
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.filepath = str(out / "sun.exr")
    bpy.ops.render.render(write_still=True, scene="pano")
    red = next(iter(read_exr_channels(out / "sun.exr").values()))[..., 0]
    row, col = np.unravel_index(np.argmax(red), red.shape)
    elevation = (0.5 - (row + 0.5) / 72) * math.pi
    azimuth = math.pi / 2 + (72 - (col + 0.5)) / 144 * 2 * math.pi  # +Y in the middle, +X to its right
    print("SUN", math.cos(elevation) * math.cos(azimuth), math.cos(elevation) * math.sin(azimuth), math.sin(elevation))
    # The sky as rendered (its disc off): below the horizon, the horizon's haze in every row to the nadir.
    sky.sun_disc = False
    bpy.ops.render.render(write_still=True, scene="pano")
    red = next(iter(read_exr_channels(out / "sun.exr").values()))[..., 0]
    print("BELOW", float(np.median(red[37:], axis=1).min()), "HORIZON", float(np.median(red[35])))
""")


@pytest.mark.slow
def test_physical_sky_matches_the_gradient_and_puts_its_sun_at_the_scenes(tmp_path):
    run = subprocess.run([sys.executable, "-c", SKY, str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]
    words = run.stdout.split("GRADIENT")[-1].split()
    gradient, physical, strength = float(words[0]), float(words[2]), float(words[4])
    assert physical == pytest.approx(gradient, rel=0.02) and strength > 0
    sun = np.array([float(v) for v in run.stdout.split("SUN")[-1].split()[:3]])
    want = np.array([-0.3, -0.6, 0.74]) / np.linalg.norm([-0.3, -0.6, 0.74])
    assert np.degrees(np.arccos(np.clip(sun @ want, -1, 1))) < 5.0  # a pixel is 2.5 degrees
    # Below the horizon: the horizon's sky (haze), not the model's dark ground.
    below, horizon = (float(run.stdout.split(k)[-1].split()[0]) for k in ("BELOW", "HORIZON"))
    assert below == pytest.approx(horizon, rel=0.1)
