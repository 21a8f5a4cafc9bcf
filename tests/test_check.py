"""hcm-check on tiny synthetic datasets: a pristine one passes, each kind of damage fails its check."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from generator.scenes import Lighting, Material, NavGrid, Scene, Terrain
from PIL import Image

from generator.check import CheckReport, check_dataset, pinhole_project, pixel_of
from generator.check_cli import main
from generator.usd_export import UsdMesh, UsdSkinnedBody, write_scene_usd
from hcm.body import get_body_model
from hcm.fixtures import make_sequence
from hcm.geometry import axis_angle_to_matrix, project_points
from hcm.io.atomic import write_json, write_npz
from hcm.io.dataset import read_sequence, write_index, write_sequence
from hcm.io.frames import frame_path, write_depth_exr, write_mask_png
from hcm.io.validate import load_npz

W, H, T = 64, 48, 4
RADIUS = 2.0  # disc radius (px) drawn around each joint
IN_FRONT = 0.05  # the disc's surface lies this far in front of its joint


def _discs(uv: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Solo raster of one person: depth (H, W) (inf = empty) of discs around in-image joints."""
    depth = np.full((H, W), np.inf)
    rr, cc = np.mgrid[0:H, 0:W]
    for (u, v), zj in zip(uv, z):
        if not (zj > 0 and -0.5 <= u < W - 0.5 and -0.5 <= v < H - 0.5):
            continue
        disc = (cc - u) ** 2 + (rr - v) ** 2 <= RADIUS**2
        disc[int(np.floor(v + 0.5)), int(np.floor(u + 0.5))] = True  # the joint's own pixel is always covered
        depth = np.where(disc, np.minimum(depth, zj - IN_FRONT), depth)
    return depth, np.isfinite(depth)


def _write_sequence(seq_dir: Path, rng: np.random.Generator, heuristic: str) -> None:
    """A 64×48, 4-frame, 2-person sequence with Anny joints, rasterised masks/depth and labels
    computed here with plain loops (independently of generator.check)."""
    seq = make_sequence(rng, seq_dir.name, n_frames=T, n_people=2, width=W, height=H, heuristic="arc")
    K = np.repeat(seq.camera.K[:1], T, axis=0)
    if heuristic == "dolly_zoom":
        K[:, 0, 0] *= np.linspace(1.0, 2.0, T)
        K[:, 1, 1] *= np.linspace(1.0, 2.0, T)
    seq.camera = seq.camera.with_intrinsics(K)  # trajectories are frozen
    seq.meta["camera"]["heuristic"] = heuristic
    seq.meta["body_model"] = "anny"
    body = get_body_model("anny")
    proj = []
    for p in seq.people:
        p.joints_world = body.joints(p.phenotype, p.global_orient, p.body_pose, p.transl)
        uv, z = project_points(p.joints_world, K[p.frames], seq.camera.R_cw[p.frames], seq.camera.t_cw[p.frames])
        p.joints_2d, p.keypoints_coco_2d = uv, uv[:, :17]
        p.joint_visible = np.zeros((len(p.frames), 24), dtype=bool)
        proj.append((uv, z))
    for t in range(T):
        depth, mask = np.full((H, W), np.inf), np.zeros((H, W), dtype=np.uint16)
        solo = {}
        for i, p in enumerate(seq.people):
            if t not in p.frames:
                continue
            r = int(np.flatnonzero(p.frames == t)[0])
            d, cover = _discs(*[a[r] for a in proj[i]])
            solo[i] = (r, cover.sum())
            nearer = d < depth
            depth, mask = np.where(nearer, d, depth), np.where(nearer, i + 1, mask).astype(np.uint16)
        for i, (r, n_solo) in solo.items():
            p = seq.people[i]
            uv, z = proj[i][0][r], proj[i][1][r]
            for j in range(24):
                u, v = uv[j]
                if z[j] > 0 and -0.5 <= u < W - 0.5 and -0.5 <= v < H - 0.5:
                    px = int(np.floor(v + 0.5)), int(np.floor(u + 0.5))
                    p.joint_visible[r, j] = mask[px] == i + 1 and depth[px] >= z[j] - 0.25
            ys, xs = np.nonzero(mask == i + 1)
            p.bbox[r] = [xs.min() - 0.5, ys.min() - 0.5, xs.max() + 0.5, ys.max() + 0.5] if len(xs) else 0.0
            p.visible_fraction[r] = len(xs) / n_solo if n_solo else 0.0
        (seq_dir / "depth").mkdir(parents=True, exist_ok=True)
        (seq_dir / "masks").mkdir(exist_ok=True)
        (seq_dir / "rgb").mkdir(exist_ok=True)
        write_depth_exr(frame_path(seq_dir, "depth", t), depth.astype(np.float32))
        write_mask_png(frame_path(seq_dir, "masks", t), mask)
        Image.fromarray(np.full((H, W, 3), 128, dtype=np.uint8)).save(frame_path(seq_dir, "rgb", t))
    write_sequence(seq_dir, seq)
    _write_usd(seq_dir, seq, K)
    # hcm-check reads only the scene of the spec (the terrain under the camera): ground 100 m down.
    scene = Scene("flat", "plaza", (-50.0, -50.0, 50.0, 50.0), Terrain(base=-100.0), Material("asphalt", (0.3,) * 3,
                  (0.4,) * 3, 1.0, 0.5, 0), [], Lighting((0, 0, 1.0), 1.0, (1,) * 3, (1,) * 3, (1,) * 3, 1.0),
                  NavGrid((-50.0, -50.0), 1.0, np.ones((2, 2), bool)))
    write_json(seq_dir / "spec.json", {"schema": "hcm-spec/1", "heuristic": heuristic, "scene": scene.to_dict()})


def _write_usd(seq_dir: Path, seq, K: np.ndarray, *, shift: float = 0.0) -> None:
    """scene.usdc as the generator writes it: person 0 a UsdSkel body, person 1 a point cache (the
    fallback of a model without a rig), both moved by ``shift`` metres along x."""
    body = get_body_model("anny")
    meshes, bodies = [], []
    for p in seq.people:
        # The USD holds every frame; outside the person's frames, its nearest pose.
        rows = np.clip(np.searchsorted(p.frames, np.arange(T)), 0, len(p.frames) - 1)
        out = body.forward(p.phenotype, p.global_orient[rows], p.body_pose[rows], p.transl[rows] + [shift, 0.0, 0.0])
        if p.index == 0:
            extent = np.stack([out.vertices.min(1), out.vertices.max(1)], axis=1)
            bodies.append(UsdSkinnedBody("person_0", body.rig(p.phenotype), out.bone_poses, np.full(3, 0.5), extent))
        else:
            meshes.append(UsdMesh(f"person_{p.index}", body.faces, out.vertices, np.full(3, 0.5), "person"))
    write_scene_usd(seq_dir / "scene.usdc", meshes=meshes, bodies=bodies, K=K, R_cw=seq.camera.R_cw,
                    t_cw=seq.camera.t_cw, width=W, height=H, fps=seq.fps)


@pytest.fixture(scope="module")
def pristine(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("check") / "ds"
    rng = np.random.default_rng(7)
    names = {"seq_00000": "orbit", "seq_00001": "dolly_zoom"}
    for name, heuristic in names.items():
        _write_sequence(root / name, rng, heuristic)
    write_index(root, sequences=[{"name": n} for n in names], generator={"name": "test", "version": "0", "config": {}})
    return root


@pytest.fixture
def dataset(pristine, tmp_path) -> Path:
    root = tmp_path / "ds"
    shutil.copytree(pristine, root)
    return root


def _failed(report: CheckReport) -> set[str]:
    return {f.split(":")[0] for s in report.sequences for f in s.failures}


def test_pristine_dataset_passes(pristine, tmp_path, capsys):
    out = tmp_path / "report.json"
    assert main([str(pristine), "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "TOTAL" in text and "seq_00001" in text and text.strip().endswith("PASS")
    report = CheckReport.from_dict(json.loads(out.read_text()))
    assert report.ok and not report.failures and len(report.sequences) == 2
    total = report.total()
    # The discs put every visible joint on its own mask, in front of the joint by IN_FRONT.
    assert total["own_mask_share"].value == 1.0 and total["own_mask_share"].count > 50
    assert total["depth_agree_share"].value == 1.0
    assert total["floating_share"].value == 0.0
    assert total["label_agreement"].value == 1.0
    assert total["joints_world_error_m"].value < 1e-6
    assert total["usd_camera_error_px"].value < 1e-3
    assert total["usd_body_error_m"].value < 1e-5 and total["usd_body_error_m"].count == 2
    dolly = report.sequences[1].figures["dolly_zoom_focal_ratio"]
    assert dolly.threshold == 1.5 and dolly.value == pytest.approx(2.0)
    assert report.to_dict() == CheckReport.from_dict(report.to_dict()).to_dict()


def test_stride_and_subset(pristine):
    report = check_dataset(pristine, stride=3, sequences=["seq_00001"])
    assert [s.name for s in report.sequences] == ["seq_00001"]
    assert report.sequences[0].frames_checked == 2 and report.ok


def _rewrite_npz(path: Path, **changes) -> None:
    data = dict(load_npz(path))
    for key, fn in changes.items():
        data[key] = fn(data[key])
    write_npz(path, data, compress=False)


def test_shifted_principal_point_fails_projection(dataset):
    def shift(K):
        K = K.copy()
        K[:, 0, 2] += 3.0
        return K

    _rewrite_npz(dataset / "seq_00000" / "camera.npz", K=shift)
    assert main([str(dataset)]) == 1
    report = check_dataset(dataset)
    fig = report.sequences[0].figures["joints_2d_error_px"]
    assert fig.value == pytest.approx(3.0, abs=1e-6) and not fig.passed
    assert "usd_camera_error_px" in _failed(report)  # the USD camera still has the old K
    assert report.sequences[1].ok


def test_moved_usd_body_fails(dataset):
    """A scene.usdc whose bodies stand 1 mm off their people.npz pose fails usd_body_error_m (by 1 mm),
    through the UsdSkel body and the point cache alike."""
    seq = read_sequence(dataset / "seq_00000")
    _write_usd(dataset / "seq_00000", seq, seq.camera.K, shift=1e-3)
    report = check_dataset(dataset)
    fig = report.sequences[0].figures["usd_body_error_m"]
    assert fig.value == pytest.approx(1e-3, abs=2e-5) and not fig.passed
    assert _failed(report) == {"usd_body_error_m"} and report.sequences[1].ok


def test_usd_without_a_person_fails_format(dataset):
    seq = read_sequence(dataset / "seq_00000")
    write_scene_usd(dataset / "seq_00000" / "scene.usdc", meshes=[], K=seq.camera.K, R_cw=seq.camera.R_cw,
                    t_cw=seq.camera.t_cw, width=W, height=H, fps=seq.fps)
    report = check_dataset(dataset)
    assert any("format: scene.usdc /World/People/person_0: expected a posable person" in f
               for f in report.sequences[0].failures)
    assert report.sequences[0].figures["usd_body_error_m"].value is None


def test_flipped_visibility_label_fails(dataset):
    path = dataset / "seq_00000" / "people.npz"
    vis = load_npz(path)["p0_joint_visible"]
    r, j = map(int, np.argwhere(vis)[0])

    def flip(v):
        v = v.copy()
        v[r, j] = ~v[r, j]
        return v

    _rewrite_npz(path, p0_joint_visible=flip)
    assert main([str(dataset)]) == 1
    failed = _failed(check_dataset(dataset))
    assert "label_agreement" in failed and "joints_2d_error_px" not in failed


def test_deleted_mask_fails_format(dataset, capsys):
    frame_path(dataset / "seq_00001", "masks", 2).unlink()
    assert main([str(dataset)]) == 1
    assert "masks files missing" in capsys.readouterr().out
    report = check_dataset(dataset)
    assert not report.sequences[1].figures["format_problems"].passed and report.sequences[0].ok
    assert report.failures[0].startswith("seq_00001: format: 1 of 4 masks files missing")


def test_constant_K_claimed_as_dolly_zoom_fails(dataset):
    path = dataset / "seq_00000" / "meta.json"
    meta = json.loads(path.read_text())
    meta["camera"]["heuristic"] = "dolly_zoom"
    write_json(path, meta)
    assert main([str(dataset)]) == 1
    assert _failed(check_dataset(dataset)) == {"dolly_zoom_focal_ratio"}


def test_varying_K_without_dolly_zoom_fails(dataset):
    path = dataset / "seq_00001" / "meta.json"
    meta = json.loads(path.read_text())
    meta["camera"]["heuristic"] = "orbit"
    write_json(path, meta)
    assert _failed(check_dataset(dataset)) == {"intrinsics_drift_px"}


@pytest.mark.parametrize("kind, name", [("depth", "000001.exr"), ("masks", "000001.png"), ("rgb", "000001.png")])
def test_missing_and_corrupt_frame_files_both_fail_the_format_check(dataset, capfd, kind, name):
    """One rule (docs/check.md, "Exit status"; issue 16): a frame file the checks examine that is missing
    or cannot be decoded is a failed format check, exit 1 with the report listing it; it used to be
    exit 1 when missing and exit 2 when damaged. OpenEXR's own lines stay off the terminal."""
    seq = dataset / "seq_00000"
    missing, damaged = frame_path(seq, kind, 2), frame_path(seq, kind, 1)
    missing.unlink()
    damaged.write_bytes(damaged.read_bytes()[: len(damaged.read_bytes()) // 2])
    assert main([str(dataset)]) == 1
    out, err = capfd.readouterr()
    assert err == ""  # no error line, no traceback, nothing of OpenEXR's own (fd 2 or the binding's)
    fails = [line for line in out.splitlines() if line.startswith("FAIL seq_00000: format:")]
    assert any(f"1 of 4 {kind} files missing (first: 00000{2}" in line for line in fails), out
    assert any(f"1 of 4 checked {kind} files cannot be decoded (first: {name}" in line for line in fails), out
    assert all(line.startswith("FAIL ") for line in out.splitlines() if "EXR" in line), out  # only in the report
    report = check_dataset(dataset)
    assert report.sequences[0].figures["format_problems"].value == 2.0 and report.sequences[1].ok


def test_a_corrupt_usd_fails_the_format_check_and_corrupt_ground_truth_exits_2(dataset, capsys):
    """Damaged files the checks examine fail them (exit 1; scene.usdc's pxr error used to be a
    traceback); what they are measured against (meta.json, camera.npz, people.npz) exits 2."""
    from generator.scenes.static import static_scene
    from hcm.io.scene import STATIC_SCENE_FILE, write_static_scene

    seq = dataset / "seq_00001"
    # With scene_static.npz (what the camera figures are measured against), spec.json is only checked.
    scene = Scene.from_dict(json.loads((seq / "spec.json").read_text())["scene"])
    write_static_scene(seq / STATIC_SCENE_FILE, static_scene(scene))
    (seq / "scene.usdc").write_bytes(b"garbage")
    (seq / "spec.json").write_text("{not json")
    assert main([str(dataset)]) == 1
    out = capsys.readouterr().out
    assert "FAIL seq_00001: format: scene.usdc: expected a USD stage, got ErrorException" in out
    assert "FAIL seq_00001: format: spec.json cannot be decoded" in out
    report = check_dataset(dataset)
    assert report.sequences[1].figures["usd_camera_error_px"].value is None
    assert report.sequences[1].figures["format_problems"].value == 2.0
    # Without it, spec.json's scene is that reference: unreadable, the check cannot be made (exit 2).
    (seq / STATIC_SCENE_FILE).unlink()
    assert main([str(dataset)]) == 2
    assert "spec.json: expected valid JSON" in capsys.readouterr().err
    shutil.copy(dataset / "seq_00000" / "spec.json", seq / "spec.json")
    for name in ("meta.json", "camera.npz", "people.npz"):
        damaged = dataset / "seq_00000" / name
        keep = damaged.read_bytes()
        damaged.write_bytes(keep[:20])
        assert main([str(dataset)]) == 2, name
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("hcm-check: error: ") and name in err[0], err
        damaged.write_bytes(keep)


def test_changed_pose_fails_body_model_check(dataset):
    _rewrite_npz(dataset / "seq_00001" / "people.npz", p1_body_pose=lambda bp: bp + 0.1)
    # The stored joints, and the bodies scene.usdc poses, no longer follow the pose.
    assert _failed(check_dataset(dataset)) == {"joints_world_error_m", "usd_body_error_m"}


def test_blank_frame_shows_floating_joints(dataset):
    seq_dir = dataset / "seq_00000"
    for t in range(T):
        write_mask_png(frame_path(seq_dir, "masks", t), np.zeros((H, W), dtype=np.uint16))
        write_depth_exr(frame_path(seq_dir, "depth", t), np.full((H, W), np.inf, dtype=np.float32))
    report = check_dataset(dataset)
    assert report.sequences[0].figures["floating_share"].value == 1.0
    assert {"floating_share", "own_mask_share", "bbox_error_px"} <= _failed(report)


def test_mask_id_beyond_people_fails_format(dataset):
    seq_dir = dataset / "seq_00000"
    mask = np.zeros((H, W), dtype=np.uint16)
    mask[0, 0] = 3
    write_mask_png(frame_path(seq_dir, "masks", 0), mask)
    report = check_dataset(dataset)
    assert any("holds id 3" in f for f in report.sequences[0].failures)


def test_shifted_bbox_fails(dataset):
    def shift(b):
        return b + np.array([1.0, 0.0, 1.0, 0.0])

    _rewrite_npz(dataset / "seq_00000" / "people.npz", p1_bbox=shift)
    assert _failed(check_dataset(dataset)) == {"bbox_error_px"}


def test_camera_outside_the_scene_fails(dataset, capsys):
    """camera_outside_scene_m: the farthest a camera centre lies beyond the ground's extent, checked
    against 0. The pristine fixture's cameras stand over its 100 m ground; an extent shrunk to end 3 m
    short of the easternmost camera centre (and to cover every y) fails with 3 m."""
    assert check_dataset(dataset).sequences[0].figures["camera_outside_scene_m"].value == 0.0
    seq_dir = dataset / "seq_00000"
    C = -np.einsum("tji,tj->ti", *(load_npz(seq_dir / "camera.npz")[k] for k in ("R_cw", "t_cw")))
    spec = json.loads((seq_dir / "spec.json").read_text())
    xmin, ymin, xmax, ymax = spec["scene"]["extent"]
    spec["scene"]["extent"] = [min(xmin, float(C[:, 0].min()) - 10.0), min(ymin, float(C[:, 1].min()) - 1.0),
                               float(C[:, 0].max()) - 3.0, max(ymax, float(C[:, 1].max()) + 1.0)]
    write_json(seq_dir / "spec.json", spec)
    assert main([str(dataset)]) == 1
    assert "camera_outside_scene_m: 3, expected <= 0" in capsys.readouterr().out
    report = check_dataset(dataset)
    fig = report.sequences[0].figures["camera_outside_scene_m"]
    assert fig.threshold == 0.0 and not fig.passed and fig.value == pytest.approx(3.0, abs=1e-9)
    assert _failed(report) == {"camera_outside_scene_m"} and report.sequences[1].ok
    assert report.total()["camera_outside_scene_m"].value == pytest.approx(3.0, abs=1e-9)


def test_bad_input_exits_2(dataset, tmp_path, capsys):
    assert main([str(tmp_path / "nowhere")]) == 2
    assert main([str(dataset), "--sequences", "seq_99999"]) == 2
    assert main([str(dataset), "--stride", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all(line.startswith("hcm-check: error:") for line in err)


def test_a_json_report_that_cannot_be_written_is_refused_before_the_check(pristine, tmp_path, capsys):
    """Reliability table: ``--json`` naming a folder, or a path under a file, was a traceback after the whole
    check had run (and printed its report)."""
    (tmp_path / "taken").write_text("keep me")
    for where, got in ((tmp_path, "an existing folder"), (tmp_path / "taken" / "r.json", "a path under the file")):
        assert main([str(pristine), "--json", str(where)]) == 2
        out, err = capsys.readouterr()
        assert out == "" and err.count("\n") == 1, (out, err)
        assert err.startswith(f"hcm-check: error: {where}: expected a file for the JSON report (--json), got {got}")
    assert (tmp_path / "taken").read_text() == "keep me"


def test_pixel_rule_edges():
    uv = np.array([[-0.5, 0.0], [W - 0.5, 0.0], [W - 0.51, H - 0.51], [3.0, 4.0], [1.49, 2.51], [2.5, 4.5],
                   [np.nan, np.nan]])
    z = np.array([1.0, 1.0, 1.0, -1.0, 2.0, 1.0, -2.0])
    inside, row, col = pixel_of(uv, z, W, H)
    assert inside.tolist() == [True, False, True, False, True, True, False]
    # Ties round up (floor(x + 0.5)), as the generator rounds.
    assert (row[inside].tolist(), col[inside].tolist()) == ([0, H - 1, 3, 5], [0, W - 1, 1, 3])


def test_zero_visible_fraction_with_mask_pixels_fails(dataset):
    def zero_first(vf):
        vf = vf.copy()
        vf[0] = 0.0
        return vf

    _rewrite_npz(dataset / "seq_00001" / "people.npz", p0_visible_fraction=zero_first)
    report = check_dataset(dataset)
    assert _failed(report) == {"visible_fraction_bad"}
    assert report.sequences[1].figures["visible_fraction_bad"].value == 1.0


def test_unlisted_sequence_folder_fails(dataset):
    shutil.copytree(dataset / "seq_00000", dataset / "seq_00002")
    report = check_dataset(dataset)
    assert not report.ok and [s.ok for s in report.sequences] == [True, True]
    assert report.failures == ["dataset: index.json does not list 1 sequence folder(s): seq_00002, ..."]
    assert main([str(dataset)]) == 1


def test_checker_and_generator_use_the_same_visibility_tolerance():
    # hcm-check re-implements the visibility rule on purpose (a checker that imports what it checks
    # proves nothing), so the one shared constant must agree.
    from generator import check, groundtruth

    assert check.BODY_TOLERANCE == groundtruth.BODY_THICKNESS


def test_own_projection_agrees_with_the_generators():
    """hcm-check's pinhole (written from docs/conventions.md) and hcm.geometry's, on random cameras with
    per-frame K (skew, off-centre principal point) and points on both sides of the camera."""
    rng = np.random.default_rng(11)
    n_t, n = 6, 200
    K = np.zeros((n_t, 3, 3))
    K[:, 0, 0], K[:, 1, 1] = rng.uniform(200, 900, n_t), rng.uniform(200, 900, n_t)
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2], K[:, 2, 2] = rng.normal(0, 2, n_t), rng.uniform(0, 640, n_t), \
        rng.uniform(0, 360, n_t), 1.0
    R_cw = axis_angle_to_matrix(rng.standard_normal((n_t, 3)))
    t_cw = rng.normal(0, 3, (n_t, 3))
    X = rng.normal(0, 5, (n_t, n, 3))
    uv, z = pinhole_project(X, K, R_cw, t_cw)
    uv_ref, z_ref = project_points(X, K, R_cw, t_cw)
    assert 0.2 < (z <= 0).mean() < 0.8  # both sides are exercised
    assert np.allclose(z, z_ref, rtol=0, atol=1e-12)
    assert np.array_equal(np.isnan(uv), np.isnan(uv_ref)) and np.isnan(uv[z <= 0]).all()
    front = z > 1e-3  # far from the pole, where both round alike
    assert np.allclose(uv[front], uv_ref[front], rtol=1e-9, atol=1e-9)


def test_projection_bug_shared_with_the_generator_is_caught(dataset, monkeypatch):
    """A half-pixel slip in hcm.geometry's projection, written into joints_2d as a generator using it
    would write them: hcm-check projects on its own, so it sees the 0.5 px (it used hcm.geometry's and
    saw 0 before)."""
    import generator.check
    import hcm.geometry

    good = hcm.geometry.project_points

    def slipped(points_world, K, R_cw, t_cw):
        uv, z = good(points_world, K, R_cw, t_cw)
        return uv + np.array([0.5, 0.0]), z

    monkeypatch.setattr(hcm.geometry, "project_points", slipped)
    monkeypatch.setattr(generator.check, "project_points", slipped, raising=False)
    seq_dir = dataset / "seq_00000"
    seq = read_sequence(seq_dir)
    c = seq.camera
    changes = {f"p{p.index}_joints_2d": (lambda _old, p=p: slipped(p.joints_world, c.K[p.frames], c.R_cw[p.frames],
                                                                    c.t_cw[p.frames])[0]) for p in seq.people}
    _rewrite_npz(seq_dir / "people.npz", **changes)
    report = check_dataset(dataset)
    fig = report.sequences[0].figures["joints_2d_error_px"]
    assert fig.value == pytest.approx(0.5, abs=1e-6) and not fig.passed
    assert report.sequences[1].ok
