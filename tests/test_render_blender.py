"""The Blender adapter end to end on tiny sequences (160×90, a few frames, Workbench): Anny bodies on a
ground plane, and a checker-textured plane. Ground truth is computed here with hcm.body and
hcm.geometry and must agree with the pixels. Blender runs in a subprocess (one per sequence)."""

import json
import subprocess
import sys

import numpy as np
import pytest

from generator.render.blender import (RenderJob, RenderMesh, RenderResult, _solo_groups, load_job,
                                      person_boxes, save_job)
from generator.scenes.model import Lighting, PointLight
from hcm.body import MID_PHENOTYPE, get_body_model
from hcm.errors import HCMInputError
from hcm.geometry import look_at_R_cw, project_points
from hcm.io.frames import read_depth_exr, read_mask_png, read_rgb_png
from hcm.motion.procedural import sample

W, H, T = 160, 90, 3
LIGHT = Lighting((0.4, -0.5, 0.77), 3.0, (1.0, 0.95, 0.9), (0.3, 0.45, 0.8), (0.7, 0.75, 0.8), 1.0,
                 [PointLight((0.0, 0.0, 3.0), 200.0, (1.0, 0.9, 0.8))])


def run_job(job: RenderJob, out, *, unoccluded: bool = True) -> RenderResult:
    """Render ``job`` in a fresh Blender process, as the pipeline does."""
    out.mkdir(parents=True, exist_ok=True)
    save_job(job, out / "job.npz")
    cmd = [sys.executable, "-m", "generator.render.blender", str(out / "job.npz"), str(out)]
    run = subprocess.run(cmd + ([] if unoccluded else ["--no-unoccluded"]), capture_output=True, text=True,
                         timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]
    return RenderResult.from_dict(json.loads((out / "render.json").read_text()))


def read_frames(out, n):
    masks = np.stack([read_mask_png(out / "masks" / f"{i:06d}.png") for i in range(n)])
    depth = np.stack([read_depth_exr(out / "depth" / f"{i:06d}.exr") for i in range(n)])
    rgb = np.stack([read_rgb_png(out / "rgb" / f"{i:06d}.png") for i in range(n)])
    return masks, depth, rgb


def camera(eye, target, f):
    """Per-frame OpenCV camera looking from ``eye (T, 3)`` at ``target (3,)``, focal ``f (T,)``."""
    n = len(eye)
    R_cw = look_at_R_cw(eye, np.tile(target, (n, 1)))
    t_cw = -np.einsum("tij,tj->ti", R_cw, eye)
    K = np.tile(np.array([[0.0, 0, W / 2 - 0.5 + 3.0], [0, 0, H / 2 - 0.5], [0, 0, 1]]), (n, 1, 1))
    K[:, 0, 0] = K[:, 1, 1] = f
    return K, R_cw, t_cw


def bodies_job(offsets, eye_offset, *, people=None, **kw) -> tuple[RenderJob, list[np.ndarray]]:
    """Walking Anny bodies at ``offsets`` on a ground plane; ``people`` picks which are drawn (ids kept)."""
    body = get_body_model("anny")
    motion = sample("walk_straight", np.random.default_rng(0), n_frames=T)
    out = body.forward(MID_PHENOTYPE, motion.global_orient, motion.body_pose, motion.transl)
    sole = body.rest_sole_z(MID_PHENOTYPE)
    target = out.joints[:, 0].mean(axis=0)
    eye = np.tile(target + np.asarray(eye_offset), (T, 1))
    eye[:, 0] += np.linspace(0.0, 0.3, T)
    K, R_cw, t_cw = camera(eye, target, np.array([140.0, 160.0, 180.0]))  # a zoom
    ground = np.array([[-30, -30, 0], [30, -30, 0], [30, 30, 0], [-30, 30, 0]], float) + [0, 0, sole]
    meshes = [RenderMesh("ground", np.array([[0, 1, 2], [0, 2, 3]]), ground, (0.4, 0.4, 0.35), 0)]
    for i, o in enumerate(offsets):
        if people is None or i in people:
            meshes.append(RenderMesh(f"person{i}", body.faces, (out.vertices + o).astype(np.float32),
                                     (0.8, 0.3 + 0.3 * i, 0.2), i + 1))
    return RenderJob(W, H, K, R_cw, t_cw, meshes, **kw), [out.joints + o for o in offsets]


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    job, joints = bodies_job([np.zeros(3), np.array([1.2, 0.4, 0.0])], [1.0, -4.0, 0.6], lighting=LIGHT)
    out = tmp_path_factory.mktemp("render") / "seq"
    result = run_job(job, out)
    masks, depth, rgb = read_frames(out, T)
    return {"dir": out, "masks": masks, "depth": depth, "rgb": rgb, "joints": joints, "K": job.K,
            "R_cw": job.R_cw, "t_cw": job.t_cw, "result": result}


@pytest.mark.slow
def test_outputs_and_exact_instance_ids(rendered):
    masks, depth, rgb = rendered["masks"], rendered["depth"], rendered["rgb"]
    assert masks.dtype == np.uint16 and masks.shape == (T, H, W)
    assert sorted(p.name for p in (rendered["dir"] / "depth").iterdir()) == [f"{i:06d}.exr" for i in range(T)]
    for i in range(T):
        assert set(np.unique(masks[i])) == {0, 1, 2}  # exact ids: no blended edge values
        assert rgb[i].shape == (H, W, 3) and rgb[i].std() > 5
    assert depth.dtype == np.float32 and np.all(depth > 0)
    assert np.all(np.isfinite(depth[masks > 0]))  # a person's pixel always hit a surface
    # No person is hidden here, so every solo count is the mask's own count.
    res = rendered["result"]
    assert res.unoccluded_pixels.shape == (T, 2)
    np.testing.assert_array_equal(res.unoccluded_pixels, [[np.sum(m == p) for p in (1, 2)] for m in masks])
    assert res.per_frame_seconds.shape == (T,) and 0 < res.render_seconds < res.total_seconds
    assert res.solo_renders == T  # the two boxes do not overlap: one shared solo render per frame


@pytest.mark.slow
def test_projected_joints_land_on_their_own_mask(rendered):
    """docs/architecture.md (what always holds): projected ground-truth joints fall on their person's
    pixels, and the surface seen there is in front of the joint by less than the body's thickness."""
    on_own, total = 0, 0
    for p, joints in enumerate(rendered["joints"]):
        uv, z = project_points(joints, rendered["K"], rendered["R_cw"], rendered["t_cw"])
        u, v = np.rint(uv[..., 0]).astype(int), np.rint(uv[..., 1]).astype(int)
        inside = (u >= 0) & (u < W) & (v >= 0) & (v < H) & (z > 0)
        t_idx = np.broadcast_to(np.arange(T)[:, None], u.shape)
        ids = rendered["masks"][t_idx[inside], v[inside], u[inside]]
        on_own += int(np.sum(ids == p + 1))
        total += int(inside.sum())
        seen = rendered["depth"][t_idx[inside], v[inside], u[inside]][ids == p + 1]
        behind = z[inside][ids == p + 1] - seen  # > 0: the surface is in front of the joint
        # Joints are inside the body: the visible surface is at most a torso's width in front
        # (self-occlusion by an arm included) and, at 160×90, a thin hand may round onto the body behind it.
        assert np.all(behind < 0.45) and np.all(behind > -0.2) and np.median(behind) > 0
    assert total > 0.9 * 2 * T * 24 and on_own / total >= 0.98


@pytest.mark.slow
def test_unoccluded_counts_with_an_occluder(tmp_path):
    """Person 2 stands partly behind person 1: its visible pixels are fewer than its unoccluded
    count, person 1's are equal, and person 2 rendered alone covers exactly its unoccluded count."""
    offsets, eye = [np.zeros(3), np.array([0.35, 1.5, 0.0])], [1.0, -4.0, 0.6]
    both, _ = bodies_job(offsets, eye)
    alone, _ = bodies_job(offsets, eye, people={1})
    res_both, res_alone = run_job(both, tmp_path / "both"), run_job(alone, tmp_path / "alone")
    masks_both, _, _ = read_frames(tmp_path / "both", T)
    masks_alone, _, _ = read_frames(tmp_path / "alone", T)
    visible = np.array([[np.sum(m == p) for p in (1, 2)] for m in masks_both])
    n = res_both.unoccluded_pixels
    np.testing.assert_array_equal(visible[:, 0], n[:, 0])
    assert np.all(visible[:, 1] < n[:, 1]) and np.all(visible[:, 1] > 0.2 * n[:, 1])  # partly hidden
    np.testing.assert_array_equal(n[:, 1], [np.sum(m == 2) for m in masks_alone])
    np.testing.assert_array_equal(res_alone.unoccluded_pixels[:, 1], n[:, 1])
    assert np.all(res_alone.unoccluded_pixels[:, 0] == 0) and res_both.solo_renders == 2 * T


def checker_plane(**kw) -> tuple[RenderJob, np.ndarray]:
    """A 4 m plane with a red/blue 2×2 checker texture repeated twice each way, seen from above;
    returns the job and the centres of its 16 squares ``(16, 3)`` with the expected colour (1 red)."""
    tex = np.zeros((64, 64, 3), np.uint8)
    tex[:, :] = (20, 40, 230)
    tex[:32, :32] = tex[32:, 32:] = (230, 30, 20)  # rows top-down: the top-left square is red
    V = np.array([[-2, -2, 0], [2, -2, 0], [2, 2, 0], [-2, 2, 0]], float)
    F = np.array([[0, 1, 2], [0, 2, 3]])
    uv = ((V[F][..., :2] + 2.0) / 2.0)  # u, v in [0, 2]: the texture repeats
    centres = np.array([[x, y, 0.0] for x in (-1.5, -0.5, 0.5, 1.5) for y in (-1.5, -0.5, 0.5, 1.5)])
    u, v = (centres[:, 0] + 2) / 2 % 1, (centres[:, 1] + 2) / 2 % 1
    red = (u < 0.5) == (v > 0.5)  # v = 1 is the image's top row
    n = 2
    K, R_cw, t_cw = camera(np.tile([0.3, -2.5, 5.0], (n, 1)), np.zeros(3), np.full(n, 75.0))
    mesh = RenderMesh("floor", F, V, (0.5, 0.5, 0.5), 0, uv=uv, texture="checker")
    kw.setdefault("textures", {"checker": tex})
    job = RenderJob(W, H, K, R_cw, t_cw, [mesh], **kw)
    return job, np.concatenate([centres, red[:, None]], axis=1)


def checker_colours_match(job, rgb, centres) -> float:
    """Fraction of square centres whose pixel has the square's colour (red vs blue dominance)."""
    uv, z = project_points(centres[None, :, :3], job.K[:1], job.R_cw[:1], job.t_cw[:1])
    u, v = np.rint(uv[0]).astype(int).T
    assert np.all((u >= 0) & (u < W) & (v >= 0) & (v < H))
    px = rgb[v, u].astype(int)
    is_red = px[:, 0] > px[:, 2] + 40
    is_blue = px[:, 2] > px[:, 0] + 40
    return float(np.mean(np.where(centres[:, 3] > 0, is_red, is_blue)))


@pytest.mark.slow
def test_textured_preview_shows_the_checker_where_expected(tmp_path):
    job, centres = checker_plane(lighting=LIGHT)
    run_job(job, tmp_path, unoccluded=False)
    masks, depth, rgb = read_frames(tmp_path, 2)
    assert checker_colours_match(job, rgb[0], centres) == 1.0
    assert np.all(masks == 0) and np.isinf(depth).any() and np.isfinite(depth).any()


# ---------------------------------------------------------------------------------- without Blender
def test_job_round_trip_and_validation(tmp_path):
    job, _ = checker_plane(lighting=LIGHT, quality="final", samples=4, denoise=False, device="cpu")
    save_job(job, tmp_path / "job.npz")
    back = load_job(tmp_path / "job.npz")
    assert (back.width, back.height, back.quality, back.samples, back.denoise, back.device) == \
        (W, H, "final", 4, False, "cpu")
    assert back.lighting == job.lighting and back.meshes[0].texture == "checker"
    np.testing.assert_array_equal(back.textures["checker"], job.textures["checker"])
    np.testing.assert_array_equal(back.meshes[0].uv, job.meshes[0].uv)
    np.testing.assert_array_equal(back.K, job.K)
    for change, key in [({"quality": "best"}, "quality"), ({"device": "tpu"}, "device"), ({"samples": 0}, "samples"),
                        ({"textures": {"checker": np.zeros((4, 4), np.uint8)}}, "textures")]:
        bad, _ = checker_plane(**change)
        with pytest.raises(HCMInputError, match=key):
            bad.validate()
    bad, _ = checker_plane()
    bad.meshes[0].texture = "missing"
    with pytest.raises(HCMInputError, match="texture"):
        bad.validate()
    bad.meshes[0].texture, bad.meshes[0].uv = None, np.zeros((3, 3, 2))
    with pytest.raises(HCMInputError, match="uv"):
        bad.validate()


def test_person_boxes_and_solo_groups():
    K = np.array([[100.0, 0, 79.5], [0, 100.0, 44.5], [0, 0, 1]])
    R, t = np.eye(3), np.zeros(3)
    square = np.array([[-0.1, -0.1, 2], [0.1, 0.1, 2]])  # u, v = 79.5 ± 5, 44.5 ± 5
    assert person_boxes(square, K, R, t, W, H, margin=0) == (75, 40, 86, 51)  # 84.5 is in pixel 85
    assert person_boxes(square + [5.0, 0, 0], K, R, t, W, H) is None  # off to the right
    assert person_boxes(-square, K, R, t, W, H) is None  # behind the camera
    assert person_boxes(np.array([[0, 0, -1.0], [0, 0, 2.0]]), K, R, t, W, H) == (0, 0, W, H)
    boxes = {1: (0, 0, 10, 10), 2: (5, 5, 20, 20), 3: (10, 0, 30, 5), 4: (40, 40, 50, 50)}
    groups = _solo_groups(boxes)
    assert groups == [[1, 3, 4], [2]]
