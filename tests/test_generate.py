"""End to end: ``hcm-generate`` on tiny sequences (160×90, 8 frames, preview), then ``hcm-check`` and
independent pixel checks of the ground truth against Blender's masks and depth."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from generator.check import check_dataset
from hcm.body import get_body_model
from hcm.geometry import project_points
from hcm.io.dataset import Dataset
from hcm.io.atomic import write_npz
from hcm.io.frames import frame_path, read_depth_exr, read_mask_png
from hcm.io.scene import STATIC_SCENE_FILE
from hcm.io.validate import load_npz

TINY = ["--frames", "8", "--resolution", "160x90", "--quality", "preview", "--people", "1-3", "--quiet"]


def generate(out: Path, *args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "generator.cli", "--out", str(out), *TINY, *args],
                          capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("gen") / "ds"
    r = generate(out, "--n", "3", "--seed", "0", "--workers", "2")
    assert r.returncode == 0, r.stderr[-3000:]
    return out


def test_generated_dataset_passes_hcm_check(dataset):
    report = check_dataset(dataset)
    assert report.ok, "\n".join(report.failures[:20])
    r = subprocess.run([sys.executable, "-m", "generator.check_cli", str(dataset)], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    ds = Dataset(dataset)
    assert len(ds.sequence_names) == 3
    for f in ("DATASHEET.md", "contact_sheet.png"):
        assert (dataset / f).is_file()
    from PIL import Image

    with Image.open(dataset / "contact_sheet.png") as sheet:  # the three sequences in one row of 320-px tiles
        assert sheet.size[0] == 3 * 320
    assert "## Contact sheet (all 3 sequences" in (dataset / "DATASHEET.md").read_text()
    for name in ds.sequence_names:
        for f in ("spec.json", "scene.usdc", "camera_tum.txt", "meta.json", STATIC_SCENE_FILE):
            assert (dataset / name / f).is_file()
        log = json.loads((dataset / name / "render_log.json").read_text())
        assert (log["quality"], log["device"], log["rgb"]) == ("preview", "CPU", True)  # preview is Workbench
        # the process's CPU seconds beside its wall seconds (cores a worker keeps busy: docs/scale.md)
        assert 0 < log["cpu"]["process_s"] and sum(log["timings_s"][k] for k in ("spec_and_bodies", "render_job",
                                                  "render", "ground_truth", "usd")) <= log["cpu"]["wall_s"]
    # Every person's scene.usdc body is UsdSkel, posed by USD as hcm.body poses people.npz.
    body_error = report.total()["usd_body_error_m"]
    assert body_error.count == 3 and body_error.value < 1e-4
    from pxr import Usd, UsdSkel

    stage = Usd.Stage.Open(str(dataset / ds.sequence_names[0] / "scene.usdc"))
    people = [p for p in stage.GetPrimAtPath("/World/People").GetChildren()]
    assert people and all(p.IsA(UsdSkel.Root) for p in people)


def test_default_quality_auto_renders(tmp_path):
    """``--quality auto`` (the default) asks Blender for a GPU in another interpreter: bpy imported in the
    main process would put its pure-Python half on the workers' sys.path (every sequence then failed on
    ``No module named '_bpy'``). And a ``--no-usd`` sequence passes hcm-check."""
    out = tmp_path / "auto"
    r = subprocess.run([sys.executable, "-m", "generator.cli", "--out", str(out), "--frames", "8", "--resolution",
                        "160x90", "--people", "1", "--n", "1", "--no-usd", "--quiet"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "--quality auto:" in r.stdout + r.stderr
    # Made with --no-usd: meta.json says so, and hcm-check does not count scene.usdc as missing.
    assert json.loads((out / "seq_00000" / "meta.json").read_text())["usd"] is False
    assert not (out / "seq_00000" / "scene.usdc").exists()
    report = check_dataset(out)
    assert report.ok, "\n".join(report.failures[:10])
    assert report.sequences[0].figures["usd_camera_error_px"].value is None


def test_visible_joints_land_on_their_mask_and_depth_agrees(dataset):
    ds = Dataset(dataset)
    on_mask = total = depth_ok = 0
    for name in ds.sequence_names:
        seq = ds.sequence(name)
        for t in range(seq.n_frames):
            mask = read_mask_png(frame_path(dataset / name, "masks", t))
            depth = read_depth_exr(frame_path(dataset / name, "depth", t))
            for p in seq.people:
                uv, z = project_points(p.joints_world[t:t + 1], seq.camera.K[t:t + 1], seq.camera.R_cw[t:t + 1],
                                       seq.camera.t_cw[t:t + 1])
                vis = p.joint_visible[t]
                cols = np.floor(uv[0, vis, 0] + 0.5).astype(int)
                rows = np.floor(uv[0, vis, 1] + 0.5).astype(int)
                total += int(vis.sum())
                on_mask += int((mask[rows, cols] == p.index + 1).sum())
                depth_ok += int((np.abs(depth[rows, cols] - z[0, vis]) <= 0.25).sum())
    assert total > 50
    assert on_mask / total >= 0.98 and depth_ok / total >= 0.98


def test_mesh_surface_agrees_with_rendered_depth_and_mask(dataset):
    """Independent of the labels: the person's own mesh, projected with the stored camera, must sit where
    Blender drew it. Vertices whose projected depth matches the rendered depth at their pixel (the visible
    surface) must carry the person's id, and most of the person's mask pixels must be hit by its vertices."""
    body = get_body_model("anny")
    ds = Dataset(dataset)
    agree = n_vis = 0
    for name in ds.sequence_names:
        seq = ds.sequence(name)
        for t in (0, seq.n_frames - 1):
            mask = read_mask_png(frame_path(dataset / name, "masks", t))
            depth = read_depth_exr(frame_path(dataset / name, "depth", t))
            H, W = mask.shape
            for p in seq.people:
                v = body.vertices(p.phenotype, p.global_orient[t:t + 1], p.body_pose[t:t + 1], p.transl[t:t + 1])
                uv, z = project_points(v, seq.camera.K[t:t + 1], seq.camera.R_cw[t:t + 1], seq.camera.t_cw[t:t + 1])
                u, w, z = uv[0, :, 0], uv[0, :, 1], z[0]
                inside = (z > 0) & (u >= -0.5) & (u < W - 0.5) & (w >= -0.5) & (w < H - 0.5)
                c = np.floor(u[inside] + 0.5).astype(int)
                r = np.floor(w[inside] + 0.5).astype(int)
                surface = np.abs(depth[r, c] - z[inside]) < 0.02
                n_vis += int(surface.sum())
                agree += int((mask[r, c][surface] == p.index + 1).sum())
    assert n_vis > 200
    assert agree / n_vis >= 0.98


def test_same_seed_gives_identical_ground_truth_and_from_spec_rerenders_it(dataset, tmp_path):
    again = tmp_path / "again"
    r = generate(again, "--n", "1", "--seed", "0")
    assert r.returncode == 0, r.stderr[-3000:]
    for f in ("camera.npz", "people.npz", "spec.json", STATIC_SCENE_FILE):
        assert (again / "seq_00000" / f).read_bytes() == (dataset / "seq_00000" / f).read_bytes(), f
    other = tmp_path / "from_spec"
    r = subprocess.run([sys.executable, "-m", "generator.cli", "--from-spec", str(dataset / "seq_00000" / "spec.json"),
                        "--out", str(other), "--quality", "preview", "--quiet"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-3000:]
    for f in ("camera.npz", "people.npz", "spec.json", "masks/000003.png"):
        assert (other / "seq_00000" / f).read_bytes() == (dataset / "seq_00000" / f).read_bytes(), f
    # --from-spec writes the index (and datasheet) of what it made: the config of a dataset of this one spec
    assert Dataset(other).sequence_names == ["seq_00000"] and (other / "DATASHEET.md").is_file()
    meta = json.loads((dataset / "seq_00000" / "meta.json").read_text())
    config = json.loads((other / "index.json").read_text())["generator"]["config"]
    assert (config["seed"], config["n_frames"], config["width"], config["height"]) == (0, 8, 160, 90)
    assert config["people"] == [len(meta["people"])] * 2 and config["camera"] == meta["camera"]["heuristic"]
    assert config["scenes"] == [meta["scene_family"]] and config["motions"] == "builtin"


def test_only_makes_just_those_indices_with_the_same_ground_truth(dataset, tmp_path):
    part = tmp_path / "part"
    r = generate(part, "--n", "3", "--seed", "0", "--only", "2")
    assert r.returncode == 0, r.stderr[-3000:]
    assert sorted(p.name for p in part.iterdir() if p.name.startswith("seq_")) == ["seq_00002"]
    for f in ("camera.npz", "people.npz", "spec.json", "masks/000005.png"):
        assert (part / "seq_00002" / f).read_bytes() == (dataset / "seq_00002" / f).read_bytes(), f
    assert Dataset(part).sequence_names == ["seq_00002"]


def test_no_rgb_writes_the_same_ground_truth_without_frames_and_passes_hcm_check(dataset, tmp_path):
    labels = tmp_path / "labels"
    r = generate(labels, "--n", "2", "--seed", "0", "--only", "1", "--no-rgb")
    assert r.returncode == 0, r.stderr[-3000:]
    seq, ref = labels / "seq_00001", dataset / "seq_00001"
    assert not (seq / "rgb").exists()
    for f in ("camera.npz", "people.npz", "spec.json", "masks/000005.png"):
        assert (seq / f).read_bytes() == (ref / f).read_bytes(), f
    assert np.array_equal(read_depth_exr(frame_path(seq, "depth", 5)), read_depth_exr(frame_path(ref, "depth", 5)))
    meta, ref_meta = (json.loads((d / "meta.json").read_text()) for d in (seq, ref))
    # The RGB run says its frames' exposure; without frames there is none.
    assert isinstance(ref_meta.pop("exposure"), float) and "exposure" not in meta
    assert meta.pop("rgb") is False and meta == ref_meta and "rgb" not in ref_meta
    report = check_dataset(labels)
    assert report.ok, "\n".join(report.failures[:20])
    assert "RGB frames: none" in (labels / "DATASHEET.md").read_text()
    from PIL import Image

    with Image.open(labels / "contact_sheet.png") as sheet:  # one sequence: one tile wide, no empty columns
        assert sheet.size[0] == 320
    # one dataset, one kind: sequences with RGB are not added to it
    r = generate(labels, "--n", "2", "--seed", "0", "--only", "0")
    assert r.returncode == 2 and "--no-rgb" in r.stderr and "seq_00001" in r.stderr, r.stderr
    assert not (labels / "seq_00000").exists()


@pytest.mark.parametrize("only", ["3", "1-0", "a", "0,,1", "-1"])
def test_only_outside_the_dataset_exits_2(tmp_path, only):
    r = generate(tmp_path / "x", "--n", "3", "--only", only)
    assert r.returncode == 2 and r.stderr.strip().startswith("hcm-generate: --only:"), r.stderr
    assert not (tmp_path / "x").exists()


def test_killed_run_resumes_to_a_complete_valid_dataset(tmp_path):
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "generator.cli", "--out", str(out), *TINY, "--n", "3", "--seed", "1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.time() + 300
    # Kill it while a sequence is being written (a temporary folder exists).
    while time.time() < deadline and proc.poll() is None:
        if out.is_dir() and any(p.name.startswith(".tmp-") for p in out.iterdir()):
            time.sleep(1.0)
            break
        time.sleep(0.1)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    finished = sorted(p.name for p in out.iterdir() if p.name.startswith("seq_"))
    assert len(finished) < 3, "the run finished before it could be killed"
    r = generate(out, "--n", "3", "--seed", "1")
    assert r.returncode == 0, r.stderr[-3000:]
    assert not [p for p in out.iterdir() if p.name.startswith((".tmp-", ".trash-"))]
    report = check_dataset(out)
    assert report.ok, "\n".join(report.failures[:20])
    assert len(Dataset(out).sequence_names) == 3
    # A rerun of a complete dataset does nothing.
    r = generate(out, "--n", "3", "--seed", "1")
    assert r.returncode == 0 and "0 sequences to make" in r.stdout


def _descendants(pid: int) -> set[int]:
    """Every process below ``pid`` (Linux /proc)."""
    found, todo = set(), [pid]
    while todo:
        p = todo.pop()
        for task in Path(f"/proc/{p}/task").glob("*"):
            try:
                kids = [int(k) for k in (task / "children").read_text().split()]
            except OSError:
                continue
            todo += [k for k in kids if k not in found]
            found.update(kids)
    return found


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_text().replace("\0", " ")
    except OSError:
        return ""


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"  # a zombie has ended; only its exit status waits to be read


def test_sigterm_ends_the_workers_and_keeps_only_complete_sequences(tmp_path):
    out = tmp_path / "termed"
    cmd = [sys.executable, "-m", "generator.cli", "--out", str(out), *TINY, "--n", "4", "--seed", "1",
           "--workers", "2"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None:  # until a worker is writing a sequence
        if out.is_dir() and any(p.name.startswith(".tmp-") for p in out.iterdir()):
            break
        time.sleep(0.1)
    children = _descendants(proc.pid)
    # multiprocessing's resource tracker is no worker: it writes nothing and ends by itself once the main
    # process's end closes its pipe, a moment after the exit (CI saw it still running at the first look).
    tracker = {p for p in children if "multiprocessing.resource_tracker" in _cmdline(p)}
    workers = children - tracker
    assert workers, "no worker process was started"
    proc.send_signal(signal.SIGTERM)  # the main process only, as kill or a batch system sends it
    try:
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, err[-2000:]
    assert "interrupted; rerun the same command to finish" in err and "Traceback" not in err
    assert not [p for p in workers if _alive(p)], "workers outlived hcm-generate"
    deadline = time.time() + 10
    while time.time() < deadline and any(_alive(p) for p in tracker):
        time.sleep(0.05)
    assert not [p for p in tracker if _alive(p)], "the resource tracker did not end after hcm-generate"
    before = sorted(p.name for p in out.iterdir() if p.name.startswith("seq_"))
    assert len(before) < 4, "the run finished before SIGTERM"
    time.sleep(3.0)  # nothing writes after the exit
    assert sorted(p.name for p in out.iterdir() if p.name.startswith("seq_")) == before
    from generator.pipeline import is_complete

    assert all(is_complete(out / n, 8) for n in before)


def test_bad_input_exits_2_with_one_line(tmp_path):
    r = generate(tmp_path / "x", "--n", "1", "--resolution", "wide")
    assert r.returncode == 2 and "--resolution" in r.stderr and "Traceback" not in r.stderr
    r = subprocess.run([sys.executable, "-m", "generator.cli", "--out", str(tmp_path / "y"), "--from-spec",
                        str(tmp_path / "missing.json")], capture_output=True, text=True)
    assert r.returncode == 2 and "missing.json" in r.stderr and "Traceback" not in r.stderr
    (tmp_path / "afile").write_text("keep me")
    for extra in (["--n", "1"], ["--from-spec", str(tmp_path / "afile")]):
        r = generate(tmp_path / "afile", *extra)
        assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr[-2000:]
        assert r.stderr.strip().splitlines()[-1].startswith("hcm-generate: ")
    r = generate(tmp_path / "afile", "--n", "1")
    assert r.stderr.strip() == f"hcm-generate: {tmp_path / 'afile'}: expected a folder for the dataset (--out), got an existing file"
    assert (tmp_path / "afile").read_text() == "keep me"


@pytest.mark.parametrize("case", ["empty folder", "broken file", "out under a file"])
def test_a_bad_motions_folder_or_out_path_exits_2_before_a_worker_starts(tmp_path, capsys, case):
    """Reliability table: a --motions folder without usable motions, or with a broken file, failed inside the
    worker (exit 1, "failed: seq_00000: …") after the run had begun; ``--out FILE/ds`` was a traceback."""
    from generator.cli import main as generate_main

    (tmp_path / "motions").mkdir()
    out = tmp_path / "ds"
    if case == "broken file":
        (tmp_path / "motions" / "bad.npz").write_text("not a motion")
        expected = "bad.npz: expected a readable pickle-free .npz file"
    elif case == "empty folder":
        expected = "expected at least one test-split motion of >= 8 frames at 30 fps, found none"
    else:
        (tmp_path / "taken").write_text("keep me")
        out = tmp_path / "taken" / "ds"
        expected = f"{out}: expected a folder for the dataset (--out), got a path under the file {tmp_path / 'taken'}"
    motions = [] if case == "out under a file" else ["--motions", str(tmp_path / "motions")]
    assert generate_main(["--out", str(out), *TINY, "--n", "1", *motions]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("hcm-generate: ") and expected in err[0], err
    assert not (tmp_path / "ds").exists()


@pytest.mark.parametrize("args, expected", [
    (["--motion-blur", "0.5"], "hcm-generate: --motion-blur: only --quality final (Cycles) blurs; got --quality preview"),
    (["--quality", "final", "--motion-blur", "1.5"], "hcm-generate: --motion-blur: expected a shutter in [0, 1] "
                                                     "frame intervals, got 1.5")])
def test_bad_motion_blur_exits_2_with_one_line(tmp_path, args, expected):
    r = generate(tmp_path / "ds", "--n", "1", *args)
    assert r.returncode == 2 and r.stderr.strip() == expected, r.stderr[-2000:]
    assert not (tmp_path / "ds").exists()


@pytest.mark.slow
def test_motion_blur_is_recorded_and_leaves_the_ground_truth_exact(dataset, tmp_path):
    """``final`` with a shutter: meta.json and render_log.json say so, and the labels are the frame's own: the
    same people.npz and masks as the preview sequence of the same config, and hcm-check passes."""
    out = tmp_path / "blur"
    r = generate(out, "--n", "1", "--seed", "0", "--quality", "final", "--samples", "2", "--motion-blur", "0.5")
    assert r.returncode == 0, r.stderr[-3000:]
    seq, preview = out / "seq_00000", dataset / "seq_00000"
    assert json.loads((seq / "meta.json").read_text())["motion_blur"] == {"shutter": 0.5, "position": "center"}
    assert "motion_blur" not in json.loads((preview / "meta.json").read_text())
    log = json.loads((seq / "render_log.json").read_text())
    assert log["motion_blur"] == 0.5 and log["final_lighting"] == "physical" and log["sky_strength"] > 0
    assert (seq / "people.npz").read_bytes() == (preview / "people.npz").read_bytes()
    for i in range(8):
        np.testing.assert_array_equal(read_mask_png(frame_path(seq, "masks", i)),
                                      read_mask_png(frame_path(preview, "masks", i)))
    report = check_dataset(out)
    assert report.ok, "\n".join(report.failures[:20])
    # Going on without the shutter would mix blurred and sharp frames under one index: refused.
    r = generate(out, "--n", "2", "--seed", "0", "--quality", "final", "--samples", "2")
    assert r.returncode == 2 and r.stderr.strip().splitlines()[-1] == (
        f"hcm-generate: {out}: holds sequences rendered with motion blur 0.5 (seq_00000); rerun with "
        "--motion-blur 0.5 or use another --out"), r.stderr[-2000:]


def _generated_and_checked(out: Path, n: int, option: str) -> None:
    """``hcm-generate --n N --seed 0 --workers 2 --OPTION`` into ``out``: it passes hcm-check and its index
    records the option (the module's dataset, made without it, does not)."""
    r = generate(out, "--n", str(n), "--seed", "0", "--workers", "2", f"--{option}")
    assert r.returncode == 0, r.stderr[-3000:]
    report = check_dataset(out)
    assert report.ok, "\n".join(report.failures[:20])
    assert json.loads((out / "index.json").read_text())["generator"]["config"][option] is True


def _pixels_alone(seq_dir: Path, index: int, person) -> float:
    """The pixels person ``index`` covers with nothing in front, summed over its frames (mask / visible
    fraction: the solo render's count)."""
    mask = np.array([np.count_nonzero(read_mask_png(frame_path(seq_dir, "masks", int(t))) == index + 1)
                     for t in person.frames])
    vf = person.visible_fraction
    return float(np.sum(np.divide(mask, vf, out=np.zeros(len(vf)), where=vf > 0)))


def _usd_mesh_moved_fails_the_check(seq_dir: Path, tmp_path: Path, prim: str) -> None:
    """A copy of ``seq_dir`` whose USD mesh ``prim`` is moved 1 mm fails ``usd_body_error_m`` by 1 mm."""
    import shutil

    from pxr import Gf, Usd, UsdGeom

    from generator.check import check_sequence

    moved = tmp_path / "moved" / seq_dir.name
    shutil.copytree(seq_dir, moved)
    stage = Usd.Stage.Open(str(moved / "scene.usdc"))
    points = UsdGeom.Mesh(stage.GetPrimAtPath(prim)).GetPointsAttr()
    points.Set([Gf.Vec3f(v[0] + 1e-3, v[1], v[2]) for v in points.Get()])
    stage.Save()
    figure = check_sequence(moved).figures["usd_body_error_m"]
    assert figure.value == pytest.approx(1e-3, abs=2e-5) and not figure.passed


def test_hair_is_in_the_masks_and_the_checks_still_hold(dataset, tmp_path):
    """``--hair``: the same people (joints bit for bit) with hair meshes that their masks cover: more
    pixels alone than in the painted-only run of the same config where a person has a style, and hcm-check's
    mask and depth checks (visible joints on their own mask: at least 98%) pass."""
    out = tmp_path / "hair"
    _generated_and_checked(out, 3, "hair")
    assert "hair" not in json.loads((dataset / "index.json").read_text())["generator"]["config"]
    styled = 0
    for name in ("seq_00000", "seq_00001", "seq_00002"):
        meta = json.loads((out / name / "meta.json").read_text())
        with_hair, without = Dataset(out).sequence(name), Dataset(dataset).sequence(name)
        for i, (a, b) in enumerate(zip(with_hair.people, without.people)):
            np.testing.assert_array_equal(a.joints_world, b.joints_world)
            style = meta["people"][i]["look"].get("hair_style", "none")
            alone = [_pixels_alone(out / name, i, a), _pixels_alone(dataset / name, i, b)]
            if style != "none" and alone[1] > 0:  # a styled person in the picture
                styled += 1
                assert alone[0] > alone[1], (name, i, style, alone)
            # the whole-body box holds the mask's, hair included
            inside = (a.bbox[:, 0] >= a.bbox_full[:, 0] - 0.5) & (a.bbox[:, 2] <= a.bbox_full[:, 2] + 0.5)
            assert np.all(inside | (a.bbox.sum(axis=1) == 0))
    assert styled >= 2
    # scene.usdc: each styled person's hair is a mesh bound to the head joint; USD poses it as rendered.
    from pxr import Usd

    from generator.hair import posed_hair
    from generator.usd_export import posed_points

    seq = Dataset(out).sequence("seq_00000")
    meta = json.loads((out / "seq_00000" / "meta.json").read_text())
    stage = Usd.Stage.Open(str(out / "seq_00000" / "scene.usdc"))
    model = get_body_model("anny")
    for i, p in enumerate(seq.people):
        style = meta["people"][i]["look"].get("hair_style", "none")
        if style == "none":
            continue
        out_i = model.forward(p.phenotype, p.global_orient, p.body_pose, p.transl)
        hair = posed_hair(style, model, p.phenotype, out_i.bone_poses)
        for t in (0, 7):
            usd = posed_points(stage, f"/World/People/person_{i}", float(p.frames[t]), mesh="Hair")
            assert np.abs(usd - hair.vertices[t]).max() < 1e-4
    # hcm-check poses the hair too: a USD hair 1 mm off fails usd_body_error_m by 1 mm.
    styled_one = next(i for i, q in enumerate(meta["people"]) if q["look"].get("hair_style", "none") != "none")
    _usd_mesh_moved_fails_the_check(out / "seq_00000", tmp_path, f"/World/People/person_{styled_one}/Hair")


def test_garments_are_in_the_masks_and_the_usd_and_the_checks_still_hold(dataset, tmp_path):
    """``--garments``: the same people (joints bit for bit); seq 0's skirt covers more pixels alone than its
    painting does in the run without the option, and shorts (seq 1) do not cover fewer; scene.usdc binds
    each garment to the person's skeleton and poses it as rendered; hcm-check passes and catches a garment
    moved 1 mm in the USD."""
    from pxr import Usd

    from generator.garments import posed_garment
    from generator.looks import Look
    from generator.usd_export import posed_points

    out = tmp_path / "garments"
    _generated_and_checked(out, 2, "garments")
    model = get_body_model("anny")
    worn = {}
    for name in ("seq_00000", "seq_00001"):
        meta = json.loads((out / name / "meta.json").read_text())
        seq, without = Dataset(out).sequence(name), Dataset(dataset).sequence(name)
        stage = Usd.Stage.Open(str(out / name / "scene.usdc"))
        for i, (a, b) in enumerate(zip(seq.people, without.people)):
            np.testing.assert_array_equal(a.joints_world, b.joints_world)
            look = meta["people"][i]["look"]
            if not look.get("garment"):
                continue
            worn[look["lower_kind"]] = [_pixels_alone(out / name, i, a), _pixels_alone(dataset / name, i, b)]
            fw = model.forward(a.phenotype, a.global_orient, a.body_pose, a.transl)
            garment = posed_garment(Look.from_dict(look), model, a.phenotype, fw.bone_poses)
            for t in (0, 7):
                usd = posed_points(stage, f"/World/People/person_{i}", float(a.frames[t]), mesh="Garment")
                assert np.abs(usd - garment.vertices[t]).max() < 1e-4
    assert set(worn) == {"skirt", "shorts"}, worn
    assert worn["skirt"][0] > worn["skirt"][1] > 0 and worn["shorts"][0] >= worn["shorts"][1], worn
    _usd_mesh_moved_fails_the_check(out / "seq_00000", tmp_path, "/World/People/person_0/Garment")


def test_rerun_with_other_settings_is_refused(dataset):
    r = generate(dataset, "--n", "3", "--seed", "5")
    assert r.returncode == 2 and "seed" in r.stderr
    # Going on at another quality would mix preview and final frames under one index: refused, nothing made.
    before = sorted(p.name for p in dataset.iterdir())
    r = generate(dataset, "--n", "4", "--seed", "0", "--quality", "final")
    assert r.returncode == 2, r.stderr[-2000:]
    assert r.stderr.strip().splitlines()[-1] == (f"hcm-generate: {dataset}: holds sequences rendered at quality "
                                                 "preview (seq_00000); rerun with --quality preview or use another --out")
    assert sorted(p.name for p in dataset.iterdir()) == before


def _user_scene(path: Path) -> None:
    """A 30 m ground, a 20 m navigable square on it and a 2 m block, as a user would model them."""
    from pxr import Gf, Usd, UsdGeom, Vt

    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)

    def quad(name, half, z, color):
        m = UsdGeom.Mesh.Define(stage, f"/World/{name}")
        m.CreatePointsAttr(Vt.Vec3fArray([Gf.Vec3f(x, y, z) for x, y in
                                          ((-half, -half), (half, -half), (half, half), (-half, half))]))
        m.CreateFaceVertexCountsAttr([4])
        m.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
        m.CreateDisplayColorAttr([Gf.Vec3f(*color)])

    quad("Ground", 15.0, 0.0, (0.4, 0.45, 0.35))
    quad("NavArea", 10.0, 0.0, (1, 1, 1))
    box = UsdGeom.Mesh.Define(stage, "/World/Block")
    pts = [Gf.Vec3f(x, y, z) for z in (0.0, 2.0) for x, y in ((2, 2), (4, 2), (4, 4), (2, 4))]
    box.CreatePointsAttr(Vt.Vec3fArray(pts))
    box.CreateFaceVertexCountsAttr([4] * 6)
    box.CreateFaceVertexIndicesAttr([0, 3, 2, 1, 4, 5, 6, 7, 0, 1, 5, 4, 1, 2, 6, 5, 2, 3, 7, 6, 3, 0, 4, 7])
    box.CreateDisplayColorAttr([Gf.Vec3f(0.7, 0.3, 0.2)])
    stage.GetRootLayer().Save()


def test_a_user_usd_scene_generates_and_checks(tmp_path):
    scene = tmp_path / "yard.usda"
    _user_scene(scene)
    out = tmp_path / "user"
    r = generate(out, "--n", "1", "--scenes", str(scene), "--people", "1-2", "--camera", "static")
    assert r.returncode == 0, r.stderr[-3000:]
    meta = Dataset(out).sequence("seq_00000").meta
    assert meta["scene_family"] == "user" and meta["scene"].startswith("user/yard/")
    report = check_dataset(out)
    assert report.ok, "\n".join(report.failures[:20])


def test_hcm_check_reports_a_camera_outside_the_scene(dataset, tmp_path):
    """camera_outside_scene_m: the farthest a camera centre lies outside the ground's extent (0 inside);
    checked against 0 (docs/check.md); the scene is read from scene_static.npz."""
    import shutil

    from generator.check import check_sequence
    from hcm.io.dataset import Dataset

    seq = tmp_path / "seq_00000"
    shutil.copytree(dataset / "seq_00000", seq)
    static = dict(load_npz(seq / STATIC_SCENE_FILE))  # what hcm-check reads the scene from
    C = Dataset(dataset).sequence("seq_00000", person_keys=("frames",)).camera.centers
    # The extent shrunk to end 3 m west of the easternmost camera centre, and to cover every y.
    xmin, ymin, xmax, ymax = static["extent"]
    static["extent"] = np.array([min(xmin, float(C[:, 0].min()) - 10.0), min(ymin, float(C[:, 1].min()) - 1.0),
                                 float(C[:, 0].max()) - 3.0, max(ymax, float(C[:, 1].max()) + 1.0)])
    write_npz(seq / STATIC_SCENE_FILE, static)
    fig = check_sequence(seq).figures["camera_outside_scene_m"]
    assert fig.threshold == 0.0 and not fig.passed  # checked: a camera off the ground fails
    assert abs(fig.value - 3.0) < 1e-9


def test_hcm_check_flags_a_camera_below_the_terrain(dataset, tmp_path):
    import shutil

    from generator.check import check_sequence

    seq = tmp_path / "seq_00000"
    shutil.copytree(dataset / "seq_00000", seq)
    first = check_sequence(seq).figures
    assert first["camera_above_terrain_m"].passed
    assert first["camera_outside_scene_m"].value is not None and first["camera_outside_scene_m"].value >= 0.0
    static = dict(load_npz(seq / STATIC_SCENE_FILE))  # what hcm-check reads the scene from
    static["terrain_base"] = np.asarray(50.0)  # the ground now lies 50 m higher: every camera is under it
    write_npz(seq / STATIC_SCENE_FILE, static)
    result = check_sequence(seq)
    assert not result.figures["camera_above_terrain_m"].passed
    assert any("camera_above_terrain_m" in f for f in result.failures)


def test_anny_cache_is_built_once_in_the_main_process_when_missing(tmp_path, monkeypatch):
    """docs/generator.md: on a new machine every worker built Anny's cache at once (about a minute each)."""
    import anny.paths
    from anny.models.model_data import CURRENT_DATA_VERSION

    from generator.dataset import anny_cache_ready, warm_body_cache

    get_body_model("anny")  # builds or loads the real cache: the check must name what Anny writes
    assert anny_cache_ready()
    assert not warm_body_cache("anny", say=pytest.fail, build=pytest.fail)
    monkeypatch.setattr(anny.paths, "_ANNY_CACHE_DIR", [tmp_path / "new"])
    assert not anny_cache_ready()
    said, built = [], []
    assert warm_body_cache("anny", say=said.append, build=lambda: built.append(1))
    assert built == [1] and len(said) == 1 and str(tmp_path / "new") in said[0] and "once" in said[0]
    assert not warm_body_cache("smpl", say=pytest.fail, build=pytest.fail)  # only Anny has this cache
    folder = tmp_path / "new" / f"v{CURRENT_DATA_VERSION}"
    folder.mkdir(parents=True)
    for builder in ("load_data", "build_model_data"):
        (folder / f"{builder}_0.safetensors").write_bytes(b"")
    assert not anny_cache_ready()  # one builder's file missing: still to build
    (folder / "build_compact_model_data_0.safetensors").write_bytes(b"")
    assert anny_cache_ready()


@pytest.fixture
def dask_cluster(tmp_path):
    """A scheduler and two single-threaded workers started with dask's own commands, as docs/scale.md does."""
    exe = Path(sys.executable).parent / "dask"
    sched_file = tmp_path / "scheduler.json"
    procs = [subprocess.Popen([str(exe), "scheduler", "--port", "0", "--no-dashboard", "--scheduler-file",
                               str(sched_file)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    deadline = time.time() + 120
    while not sched_file.is_file() and time.time() < deadline:
        time.sleep(0.5)
    procs.append(subprocess.Popen([str(exe), "worker", "--scheduler-file", str(sched_file), "--nworkers", "2",
                                   "--nthreads", "1", "--no-dashboard"], stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL))
    from distributed import Client

    client = Client(scheduler_file=str(sched_file), timeout="60s")
    client.wait_for_workers(2, timeout=120)
    yield json.loads(sched_file.read_text())["address"], client
    client.close()
    for p in reversed(procs):
        p.terminate()
        p.wait(timeout=60)


def test_a_dask_cluster_makes_the_local_bytes_and_a_lost_worker_costs_one_sequence(dataset, dask_cluster, tmp_path):
    address, client = dask_cluster
    out = tmp_path / "dask"
    proc = subprocess.Popen([sys.executable, "-m", "generator.cli", "--out", str(out), *TINY, "--n", "3", "--seed", "0",
                             "--scheduler", address], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # a worker killed while its sequence renders: the scheduler gives the task to a worker again
    deadline = time.time() + 300
    while time.time() < deadline and not any(list(d.glob("masks/*.png")) for d in out.glob(".tmp-seq_*")):
        time.sleep(0.2)
    pids = list(client.run(os.getpid).values())
    os.kill(pids[0], signal.SIGKILL)
    stdout, stderr = proc.communicate(timeout=900)
    assert proc.returncode in (0, 1), stderr[-2000:]
    assert "as tasks of " + address in stdout
    r = generate(out, "--n", "3", "--seed", "0", "--scheduler", address)  # a rerun makes what is missing
    assert r.returncode == 0, r.stderr[-2000:]
    assert not list(out.glob(".tmp-*")), "the lost process's folder is left"
    assert Dataset(out).sequence_names == ["seq_00000", "seq_00001", "seq_00002"]
    for name in Dataset(out).sequence_names:
        for f in ("camera.npz", "people.npz", "spec.json", "masks/000003.png"):
            assert (out / name / f).read_bytes() == (dataset / name / f).read_bytes(), (name, f)
    assert check_dataset(out).ok


def test_a_scheduler_that_is_not_there_exits_2_with_one_line(tmp_path):
    r = generate(tmp_path / "x", "--n", "1", "--scheduler", "tcp://127.0.0.1:9")
    assert r.returncode == 2, r.stderr[-2000:]
    lines = r.stderr.strip().splitlines()
    assert lines[-1].startswith("hcm-generate: --scheduler:") and "Traceback" not in r.stderr, r.stderr[-2000:]


LABELS_FROM_FILES = r"""
import sys
from pathlib import Path
import numpy as np
import generator.render.blender as blender
from generator.groundtruth import sequence_ground_truth
from generator.pipeline import body_tracks, generate_sequence
from generator.spec import GeneratorConfig, make_spec, realize
from hcm.io.dataset import SequenceGT, read_sequence, write_sequence
from hcm.io.frames import frame_path, read_depth_exr, read_mask_png

out = Path(sys.argv[1])
spec = make_spec(GeneratorConfig(seed=5, n_frames=8, width=160, height=90, people=(3, 3)), 0)
captured = {}
real_render = blender.render
def render(*args, **kwargs):
    captured["result"] = real_render(*args, **kwargs)
    return captured["result"]
blender.render = render  # only to keep the solo pixel counts, which no file holds
seq_dir = generate_sequence(spec, out / "loop", usd=False).path
# The same labels from the frames read back from disk (the generator's earlier path).
content = realize(spec)
T = spec.n_frames
masks = [read_mask_png(frame_path(seq_dir, "masks", f)) for f in range(T)]
depths = [read_depth_exr(frame_path(seq_dir, "depth", f)) for f in range(T)]
people = sequence_ground_truth(body_tracks(content), content.camera, masks, depths,
                               captured["result"].unoccluded_pixels, width=spec.width, height=spec.height)
loop = read_sequence(seq_dir)
write_sequence(out / "files", SequenceGT(spec.name, loop.meta, content.camera, people))
print("SAME" if (out / "files" / "people.npz").read_bytes() == (seq_dir / "people.npz").read_bytes() else "DIFFERENT")
"""


def test_labels_in_the_render_loop_equal_labels_from_the_files(tmp_path):
    """people.npz labelled from the arrays the render loop holds is byte for byte the people.npz labelled
    from the masks and depth read back from disk (issue: label in the loop)."""
    r = subprocess.run([sys.executable, "-c", LABELS_FROM_FILES, str(tmp_path)], capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    assert r.stdout.strip().splitlines()[-1] == "SAME"
