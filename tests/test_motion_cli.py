"""``hcm-motion`` through ``main([...])``: convert, preview, list, sample; exit status 2 on bad input."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from test_motion_utils import random_motion

from hcm.io.validate import load_npz
from hcm.motion import MOTION_KEYS, load_motion, save_motion
from hcm.motion.cli import main
from hcm.motion.ground import motion_joints
from hcm.motion.retarget import default_body_rest

CMU = Path(__file__).resolve().parents[2] / "shared" / "data" / "cmu" / "02"
needs_cmu = pytest.mark.skipif(not (CMU / "02.asf").is_file(), reason=f"CMU clips not found at {CMU}")


def _png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


@needs_cmu
def test_convert_and_preview_cmu(tmp_path, capsys):
    out = tmp_path / "walk.npz"
    assert main(["convert", str(CMU / "02_01.amc"), "--asf", str(CMU / "02.asf"), "--out", str(out)]) == 0
    assert "cmu/02_01" in capsys.readouterr().out
    with np.load(out) as z:
        assert set(MOTION_KEYS) | {"joints_world"} == set(z.files)
        joints = z["joints_world"]
    m = load_motion(out)
    assert joints.shape == (m.n_frames, 24, 3)
    rest, _ = default_body_rest()
    np.testing.assert_allclose(joints, motion_joints(m, rest), atol=1e-9)
    # The skeleton beside the clip is found without --asf.
    out2 = tmp_path / "walk2.npz"
    assert main(["convert", str(CMU / "02_01.amc"), "--out", str(out2)]) == 0
    png = tmp_path / "preview.png"
    assert main(["preview", str(out), "--out", str(png)]) == 0
    w, h = _png_size(png)
    assert w >= 800 and h >= 500


def test_preview_gif_and_motion_without_joints(tmp_path):
    m = random_motion(np.random.default_rng(0), T=20, fps=30.0, scale=0.3)
    src = tmp_path / "m.npz"
    save_motion(src, m)  # no joints_world: preview computes them on the default body
    gif = tmp_path / "p.gif"
    assert main(["preview", str(src), "--out", str(gif)]) == 0
    assert gif.read_bytes()[:6] in (b"GIF89a", b"GIF87a")
    assert not list(tmp_path.glob("*.tmp*"))


def test_bvh_convert_via_cli(tmp_path):
    from hcm.motion import write_bvh

    rest, _ = default_body_rest()
    m = random_motion(np.random.default_rng(1), T=15, fps=30.0, scale=0.3)
    bvh = tmp_path / "clip.bvh"
    write_bvh(bvh, m, rest)
    out = tmp_path / "clip.npz"
    assert main(["convert", str(bvh), "--out", str(out)]) == 0
    back = load_motion(out)
    assert back.id == "bvh/clip" and back.source == "bvh" and back.n_frames == 15


def test_bad_input_exits_2_with_one_line(tmp_path, capsys):
    cases = []
    cases.append(["convert", str(tmp_path / "missing.amc"), "--out", str(tmp_path / "o.npz")])
    weird = tmp_path / "clip.fbx"
    weird.write_text("x")
    cases.append(["convert", str(weird), "--out", str(tmp_path / "o.npz")])
    lonely = tmp_path / "lonely" / "07_01.amc"
    lonely.parent.mkdir()
    lonely.write_text(":DEGREES\n1\nroot 0 0 0 0 0 0\n")
    cases.append(["convert", str(lonely), "--out", str(tmp_path / "o.npz")])
    bad_bvh = tmp_path / "bad.bvh"
    bad_bvh.write_text("HIERARCHY\nROOT Pelvis_Bone\n{\n OFFSET 0 0 0\n CHANNELS 3 Xrotation Yrotation Zrotation\n"
                       " End Site\n {\n OFFSET 0 1 0\n }\n}\nMOTION\nFrames: 1\nFrame Time: 0.01\n0 0 0\n")
    cases.append(["convert", str(bad_bvh), "--out", str(tmp_path / "o.npz")])
    m = random_motion(np.random.default_rng(2), T=5, fps=30.0)
    nan = tmp_path / "nan.npz"
    save_motion(nan, m)
    arrays = dict(load_npz(nan))
    arrays["global_orient"][1, 1] = np.nan
    np.savez(nan, **arrays)
    cases.append(["preview", str(nan), "--out", str(tmp_path / "p.png")])
    good = tmp_path / "good.npz"
    save_motion(good, m)
    cases.append(["preview", str(good), "--out", str(tmp_path / "p.jpg")])
    cases.append(["sample", "no_such_family", "--seed", "1", "--out", str(tmp_path / "s.npz")])
    capsys.readouterr()
    for argv in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("hcm-motion: error: "), (argv, err)
        assert "Traceback" not in err
    assert not (tmp_path / "o.npz").exists()


def test_an_out_path_that_takes_no_file_or_a_negative_seed_exits_2_before_any_work(tmp_path, capsys):
    """Reliability table: ``--out`` naming a folder, or a path under a file, was a traceback after the motion
    was converted, sampled or drawn; ``sample --seed -1`` a traceback from numpy."""
    good = tmp_path / "good.npz"
    save_motion(good, random_motion(np.random.default_rng(2), T=5, fps=30.0))
    (tmp_path / "taken").write_text("keep me")
    (tmp_path / "m.npz").mkdir()
    (tmp_path / "p.png").mkdir()
    cases = {
        ("sample", "walk_straight", "--seed", "0", "--out", str(tmp_path / "m.npz")): "got an existing folder",
        ("sample", "walk_straight", "--seed", "0", "--out", str(tmp_path / "taken" / "m.npz")): "got a path under the file",
        ("sample", "walk_straight", "--seed", "-1", "--out", str(tmp_path / "s.npz")): "--seed: expected an integer in [0, 2**64), got -1",
        ("convert", str(good), "--out", str(tmp_path / "m.npz")): "got an existing folder",
        ("preview", str(good), "--out", str(tmp_path / "p.png")): "expected a file for the .png or .gif preview (--out)",
    }
    capsys.readouterr()
    for argv, needle in cases.items():
        assert main(list(argv)) == 2, argv
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("hcm-motion: error: ") and needle in err, (argv, err)
    assert (tmp_path / "taken").read_text() == "keep me" and not (tmp_path / "s.npz").exists()


@needs_cmu
def test_truncated_amc_via_cli(tmp_path, capsys):
    amc = tmp_path / "02_01.amc"
    text = (CMU / "02_01.amc").read_text()
    amc.write_text(text[: len(text) // 3])
    shutil.copy(CMU / "02.asf", tmp_path / "02.asf")
    assert main(["convert", str(amc), "--out", str(tmp_path / "o.npz")]) == 2
    err = capsys.readouterr().err
    assert "02_01.amc" in err and "frame" in err and err.count("\n") == 1


def test_list(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for word in ("families", "builtin", "cmu", "bvh", "amass", "train", "test"):
        assert word in out


def test_sample_family(tmp_path):
    procedural = pytest.importorskip("hcm.motion.procedural", reason="the procedural library is not installed")
    if not getattr(procedural, "FAMILIES", None):
        pytest.skip("the procedural library has no FAMILIES yet")
    family = list(procedural.FAMILIES)[0]
    out = tmp_path / "s.npz"
    assert main(["sample", family, "--seed", "3", "--out", str(out)]) == 0
    m = load_motion(out)
    assert m.fps == 30.0 and m.n_frames > 1
    out2 = tmp_path / "s2.npz"
    assert main(["sample", family, "--seed", "3", "--out", str(out2)]) == 0
    np.testing.assert_array_equal(load_motion(out2).body_pose, m.body_pose)
