"""The direct baseline ("HybrIK + SLAM") on simulated observations, scored by the evaluator.

The fixture's stick-figure joints are replaced by Anny's on the same motion, so that the body model the
baseline uses is the one that made the ground truth (as in a generated dataset).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from baselines.baseline_cli import main as baseline_main
from baselines.perception.noise import PRESETS
from baselines.perception.perceive import perceive_dataset
from baselines.runner import get_method, run_method
from evaluation.evaluate import evaluate
from evaluation.metrics import PAPER_METRICS
from hcm.fixtures import _COCO_FROM_HCM, _boxes, make_sequence
from hcm.geometry import project_points
from hcm.io.atomic import write_npz
from hcm.io.dataset import write_index, write_sequence
from hcm.io.validate import load_npz

#: Documented ranges (docs/perception.md, "Regression fixture") of the direct baseline with ``noise=paper``
#: on the fixture below, on the five columns the noise sets (W-MPJPE, W-RJE and ATE-S are the SLAM gauge's):
#: measured WA-MPJPE 963.6, PA-MPJPE 68.7, ACCEL 65.4, ATE 134.4, CAM ACCEL 16.5 with the SLAM rotation drift
#: of COLMAP's models (the docs' table to 0.1: the chain is seeded), held to ±5%. ``paper`` itself is calibrated against the paper's row
#: on the default benchmark (benchmarks/calibrate_perception.py, which no test runs: it needs 25 generated
#: sequences); this fixture is a regression guard of the whole chain, not the calibration.
PAPER_RANGES = {"WA-MPJPE": (915.4, 1011.8), "PA-MPJPE": (65.3, 72.1), "ACCEL": (62.1, 68.7),
                "ATE": (127.7, 141.1), "CAM ACCEL": (15.7, 17.3)}


def make_anny_dataset(root: Path, rng: np.random.Generator, *, n_sequences: int = 2, n_frames: int = 60,
                      n_people: int = 2, width: int = 320, height: int = 180,
                      heuristics: tuple[str, ...] = ("arc", "static")) -> list:
    """hcm.fixtures sequences whose joints, 2D joints and boxes come from Anny on the fixture motion."""
    from hcm.body import get_body_model

    body = get_body_model("anny")
    seqs = []
    for s in range(n_sequences):
        seq = make_sequence(rng, f"seq_{s:05d}", n_frames=n_frames, n_people=n_people, width=width, height=height,
                            heuristic=heuristics[s % len(heuristics)])
        cam = seq.camera
        for p in seq.people:
            f = p.frames
            p.joints_world = body.joints(p.phenotype, p.global_orient, p.body_pose, p.transl)
            uv, z = project_points(p.joints_world, cam.K[f], cam.R_cw[f], cam.t_cw[f])
            p.joints_2d = uv
            p.joint_visible = (z > 0) & (uv[..., 0] >= -0.5) & (uv[..., 0] <= width - 0.5) \
                & (uv[..., 1] >= -0.5) & (uv[..., 1] <= height - 0.5)
            p.bbox, p.bbox_full, p.visible_fraction = _boxes(uv, width, height)
            p.keypoints_coco_2d = uv[:, _COCO_FROM_HCM]
        seq.meta["body_model"] = "anny"
        write_sequence(root / seq.name, seq)
        seqs.append(seq)
    write_index(root, sequences=[{"name": q.name, "n_frames": q.n_frames, "n_people": len(q.people),
                                  "camera": q.meta["camera"]["heuristic"]} for q in seqs],
                generator={"name": "anny fixture (tests/test_baseline_direct.py)", "version": "0", "config": {}})
    return seqs


def _score(gt: Path, tmp: Path, noise, tag: str) -> dict:
    perceive_dataset(gt, tmp / f"obs_{tag}", noise=noise, seed=0)
    run_method(get_method("direct"), tmp / f"obs_{tag}", tmp / f"pred_{tag}", options=None, progress=False)
    return evaluate(tmp / f"pred_{tag}", gt, n_bootstrap=10).overall


@pytest.fixture(scope="module")
def calibration(tmp_path_factory) -> dict[str, dict]:
    """The regression fixture of docs/perception.md: 3 sequences × 300 frames at 1280×720 (arc, static,
    arc), two people each; direct baseline with ``low``, ``paper`` and ``high``, and with the three on a
    metric SLAM (``slam_scale_log_std = 0``: no scale gauge, only the noise)."""
    tmp = tmp_path_factory.mktemp("calib")
    make_anny_dataset(tmp / "gt", np.random.default_rng(3), n_sequences=3, n_frames=300, width=1280, height=720,
                      heuristics=("arc", "static", "arc"))
    out = {}
    for name in ("low", "paper", "high"):
        out[name] = _score(tmp / "gt", tmp, name, name)
        out[f"{name}, metric SLAM"] = _score(tmp / "gt", tmp, replace(PRESETS[name], slam_scale_log_std=0.0),
                                             f"{name}_metric")
    for name, r in out.items():
        print(f"\ncalibration ({name}):", {k: round(v, 1) for k, v in r.items() if v is not None})
    return out


def test_direct_paper_lands_in_documented_ranges(calibration):
    paper = calibration["paper"]
    for metric, (lo, hi) in PAPER_RANGES.items():
        assert lo <= paper[metric] <= hi, (metric, paper[metric])


#: The columns a monocular SLAM's scale gauge dominates for the direct baseline (metric bodies in a world
#: shrunk by the SLAM unit): there the noise's share is small and of either sign (docs/perception.md).
GAUGE_COLUMNS = ("W-MPJPE", "W-RJE")


def test_direct_presets_ordered_on_every_column(calibration):
    """``low < paper < high`` on each of the paper's eight columns where the noise acts on it
    (docs/perception.md, "Presets"): on all eight with a metric SLAM; with the SLAM's scale gauge, on all
    but W-MPJPE and W-RJE, which the gauge dominates."""
    for suffix, columns in (("", [m for m in PAPER_METRICS if m not in GAUGE_COLUMNS]),
                            (", metric SLAM", PAPER_METRICS)):
        low, paper, high = (calibration[n + suffix] for n in ("low", "paper", "high"))
        for metric in columns:
            assert low[metric] < paper[metric] < high[metric], (suffix, metric, low[metric], paper[metric], high[metric])


def test_noise_free_chain_recovers_ground_truth(tmp_path):
    """Zero noise and scale 1: camera-frame bodies through the SLAM cameras are the ground truth up to the
    SLAM frame (a rigid motion), so every Sim(3)-aligned error vanishes."""
    make_anny_dataset(tmp_path / "gt", np.random.default_rng(5), n_sequences=2, n_frames=30)
    zero = replace(PRESETS["paper"].scaled("zero", 0.0), slam_scale_log_std=0.0, min_visible_fraction=0.0)
    m = _score(tmp_path / "gt", tmp_path, zero, "zero")
    for metric in ("W-MPJPE", "WA-MPJPE", "PA-MPJPE", "ACCEL", "ATE", "ATE-S", "CAM ACCEL"):
        assert m[metric] < 1e-3, (metric, m[metric])


@pytest.fixture
def small(tmp_path) -> Path:
    make_anny_dataset(tmp_path / "gt", np.random.default_rng(6), n_sequences=2, n_frames=20, width=160, height=90)
    perceive_dataset(tmp_path / "gt", tmp_path / "obs", noise="paper", seed=1)
    return tmp_path


def test_cli_writes_predictions(small, capsys):
    rc = baseline_main(["direct", "--obs", str(small / "obs"), "--out", str(small / "pred")])
    assert rc == 0
    assert sorted(p.name for p in (small / "pred").iterdir()) == ["method.json", "seq_00000.npz", "seq_00001.npz"]
    report = evaluate(small / "pred", small / "gt", n_bootstrap=10)
    assert report.overall["PA-MPJPE"] is not None and report.overall["ATE"] is not None


def _rewrite(path: Path, **changes) -> None:
    data = dict(load_npz(path))
    data.update(changes)
    write_npz(path, data)


def test_refuses_frames_outside_dataset(small, capsys):
    path = small / "obs" / "seq_00001" / "tracks.npz"
    data = load_npz(path)
    frames = data["t0_frames"].copy()
    frames[-1] = 20  # the dataset has frames 0..19
    _rewrite(path, t0_frames=frames)
    rc = baseline_main(["direct", "--obs", str(small / "obs"), "--out", str(small / "pred")])
    err = capsys.readouterr().err
    assert rc == 2
    assert "t0_frames" in err and "[0, 20)" in err and "tracks.npz" in err
    assert len(err.strip().splitlines()) == 1


def test_refuses_slam_of_wrong_length(small, capsys):
    path = small / "obs" / "seq_00000" / "slam.npz"
    data = load_npz(path)
    _rewrite(path, R_wc=data["R_wc"][:-1], t_wc=data["t_wc"][:-1])
    rc = baseline_main(["direct", "--obs", str(small / "obs"), "--out", str(small / "pred")])
    err = capsys.readouterr().err
    assert rc == 2
    assert "slam.npz" in err and "R_wc" in err
    assert len(err.strip().splitlines()) == 1


def test_needs_no_dataset_same_bytes_and_workers(small, capsys):
    """The observations carry all the direct baseline needs: with the dataset deleted its predictions are
    byte-identical to the ones made while it existed (and to the dataset-reading path it replaced), and
    two workers write the same bytes as one."""
    import shutil

    from baselines.direct import direct_sequence
    from hcm.io.dataset import Dataset
    from hcm.io.observations import read_observations
    from hcm.io.predictions import write_prediction

    ds = Dataset(small / "gt")
    for name in ds.sequence_names:  # the former run_direct: lengths and body model read from the dataset
        seq = ds.sequence(name, person_keys=("frames",))
        obs = read_observations(small / "obs" / name, n_frames=seq.n_frames)
        write_prediction(small / "ref" / f"{name}.npz", direct_sequence(obs, body_model=seq.meta["body_model"]))
    assert baseline_main(["direct", "--obs", str(small / "obs"), "--out", str(small / "with")]) == 0
    shutil.rmtree(small / "gt")
    assert baseline_main(["direct", "--obs", str(small / "obs"), "--out", str(small / "without")]) == 0
    assert baseline_main(["direct", "--obs", str(small / "obs"), "--out", str(small / "two"), "--workers", "2"]) == 0
    # The deprecated --data is accepted and ignored, with a warning.
    capsys.readouterr()
    assert baseline_main(["direct", "--data", str(small / "gt"), "--obs", str(small / "obs"),
                          "--out", str(small / "data")]) == 0
    assert "--data is deprecated and ignored" in capsys.readouterr().err
    names = ["seq_00000.npz", "seq_00001.npz"]
    for name in names:
        ref = (small / "ref" / name).read_bytes()
        for folder in ("with", "without", "two", "data"):
            assert (small / folder / name).read_bytes() == ref, (folder, name)
    assert sorted(p.name for p in (small / "two").iterdir()) == ["method.json", *names]
