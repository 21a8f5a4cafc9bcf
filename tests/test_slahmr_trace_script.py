"""``benchmarks/slahmr_trace.py`` and ``benchmarks/pace_scale.py --method slahmr`` (docs/baselines.md,
"Where SLAHMR-style's scale goes"): the pull on s, the one-change-at-a-time rows, the held schedules."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from test_pace_trace_script import _table

from benchmark_scripts import BENCHMARKS as BENCH, load_benchmark as _load

#: A schedule of a few steps (the wiring, not SLAHMR's figures).
SHORT = ["--root-iters", "2", "--smooth-iters", "2", "--init-steps", "1", "--chunk-steps", "1", "--chunk-size", "20",
         "--lbfgs-max-iter", "2"]


@pytest.fixture(scope="module")
def arc(tmp_path_factory):
    """A one-person 40-frame sequence with an arcing camera, perceived at ``low`` noise."""
    from test_baseline_direct import make_anny_dataset

    from baselines.perception.perceive import perceive_dataset

    root = tmp_path_factory.mktemp("slahmr_trace")
    make_anny_dataset(root / "gt", np.random.default_rng(5), n_sequences=1, n_frames=40, n_people=1,
                      heuristics=("arc",))
    perceive_dataset(root / "gt", root / "work" / "obs_low", noise="low", seed=0, sequences=["seq_00000"])
    return root


def test_the_pull_on_s_is_the_derivative_of_each_weighted_term(arc):
    import torch

    from baselines.slahmr.method import SlahmrOptions, build_model
    from hcm.io.observations import read_observations

    trace = _load("slahmr_trace")
    options = SlahmrOptions()
    model, _ = build_model(read_observations(arc / "work" / "obs_low" / "seq_00000"), options)
    pull = trace.pull_on_scale(model, "smooth_fit", options)
    assert set(pull) == {"2d", "beta", "pose", "smooth", "sum"}
    # E_β and E_pose do not see the camera; the smoothness is of the people's world joints, which s does
    # not move either (s scales the SLAM's camera path alone): s is pulled through E_2D only.
    assert pull["beta"] == pull["pose"] == pull["smooth"] == 0.0
    assert pull["sum"] == pytest.approx(pull["2d"])
    assert not model.vars.log_s.requires_grad

    def e2d(log_s: float) -> float:
        with torch.no_grad():
            model.vars.log_s.fill_(log_s)
            return float(options.config("smooth_fit").weight("2d") * model.energy(("2d",))[1]["2d"])

    s0, h = float(model.vars.log_s), 1e-3
    numeric = (e2d(s0 + h) - e2d(s0 - h)) / (2 * h)
    assert pull["2d"] != 0.0 and pull["2d"] == pytest.approx(numeric, rel=2e-2)


def test_trace_on_a_tiny_sequence(arc):
    r = subprocess.run([sys.executable, str(BENCH / "slahmr_trace.py"), str(arc / "gt"), "--work", str(arc / "work"),
                        "--sequence", "seq_00000", "--noise", "low", "--threads", "1", *SHORT],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]
    plan = _table(r.stdout, "SLAHMR's schedule")
    assert list(plan) == ["initial placement", "root_fit", "smooth_fit", "motion_chunks"]
    assert plan["root_fit"][0] == plan["initial placement"][0]  # root_fit does not free s
    pulls = _table(r.stdout, "the pull on s")
    assert list(pulls) == ["before smooth_fit", "after smooth_fit", "before motion_chunks", "after motion_chunks"]
    smooth = _table(r.stdout, "smooth_fit again")
    # Run again as configured from the state before it, the phase is the schedule's, to the digit.
    assert smooth["as configured"] == plan["smooth_fit"]
    assert smooth["camera_scale held"][0] == plan["root_fit"][0] != plan["smooth_fit"][0]
    assert {"without E_smooth", "without E_pose", "local held"} <= set(smooth)
    initial = _table(r.stdout, "the whole schedule with s held at the initial")
    assert list(initial) == ["start", *list(plan)[1:]]
    assert {cells[0] for cells in initial.values()} == {plan["initial placement"][0]}
    true = _table(r.stdout, "the whole schedule with s held at the true scale")
    assert {cells[1] for cells in true.values()} == {"1.00"}  # s / true s


def test_trace_of_root_fit_alone_adds_the_priors_terms(arc):
    r = subprocess.run([sys.executable, str(BENCH / "slahmr_trace.py"), str(arc / "gt"), "--work", str(arc / "work"),
                        "--sequence", "seq_00000", "--noise", "low", "--threads", "1", "--until", "root_fit",
                        "--trace", "root_fit", "--held", "", *SHORT], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]
    plan = _table(r.stdout, "SLAHMR's schedule")
    assert list(plan) == ["initial placement", "root_fit"]
    rows = _table(r.stdout, "root_fit again")
    assert list(rows) == ["as configured", "without E_smooth", "start held", "root held", "with E_vae and E_consist"]
    assert rows["as configured"] == plan["root_fit"]
    assert rows["root held"][3] != rows["as configured"][3]  # W-MPJPE: the root is what root_fit moves most
    assert "the whole schedule" not in r.stdout and "the pull on s" not in r.stdout  # no phase run frees s


def test_trace_refuses_a_bad_phase_a_bad_hold_and_a_static_camera_with_the_true_scale(tiny_dataset, tmp_path):
    gt, seqs = tiny_dataset

    def trace(*args):
        return subprocess.run([sys.executable, str(BENCH / "slahmr_trace.py"), str(gt), "--work", str(tmp_path / "w"),
                               *args], capture_output=True, text=True)

    r = trace("--trace", "motion_chunks")
    assert r.returncode == 2 and "--trace: expected phases among root_fit,smooth_fit, got 'motion_chunks'" in r.stderr
    r = trace("--trace", "smooth_fit", "--until", "root_fit")
    assert r.returncode == 2 and "has a phase after --until root_fit" in r.stderr
    r = trace("--held", "zero")
    assert r.returncode == 2 and "--held: expected among initial,true, got 'zero'" in r.stderr
    r = trace("--sequence", "seq_00042")
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "no sequence 'seq_00042'" in r.stderr, r.stderr
    assert np.ptp(seqs[1].camera.centers, axis=0).max() < 1e-9  # the fixture's static camera
    r = trace("--sequence", "seq_00001", "--noise", "low", "--held", "true")
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "has no true scale" in r.stderr, r.stderr


def test_pace_scale_reads_either_methods_logs_and_stage_folders(tmp_path):
    scale = _load("pace_scale")
    slahmr_log = {"stages": [{"name": "root_fit", "scale": 4.3}, {"name": "smooth_fit", "scale": 1.4e-4},
                             {"name": "motion_chunks", "scale": 1.2e-4}]}
    assert scale.stage_scales(slahmr_log, "slahmr") == {"root_fit": 4.3, "smooth_fit": 1.4e-4, "motion_chunks": 1.2e-4}
    pace_log = {"stages": [{"name": "stage1", "camera_transform": {"scale": 3.0}},
                           {"name": "stages_2-4", "from": "stage1", "camera_transform": {"scale": 9.0}}]}
    assert scale.stage_scales(pace_log, "pace") == {"stage1": 3.0}  # an ablation row is no stage of the plan
    assert scale.stage_folder(tmp_path, "slahmr", "motion_chunks") == tmp_path / "slahmr"
    assert scale.stage_folder(tmp_path, "slahmr", "smooth_fit") == tmp_path / "slahmr" / "smooth_fit"
    assert scale.stage_folder(tmp_path, "pace", "stage4") == tmp_path / "pace" / "stage4"
    assert scale.fmt_scale(1.4e-4) == "0.00014" and scale.fmt_scale(4.321) == "4.32" and scale.fmt_scale(0.0) == "0.00"
    r = subprocess.run([sys.executable, str(BENCH / "pace_scale.py"), str(tmp_path), "--work", str(tmp_path),
                        "--method", "slahmr", "--refit"], capture_output=True, text=True)
    assert r.returncode == 2 and "--refit: PACE's stages only" in r.stderr


def test_pace_scale_prints_slahmr_styles_scale_walk_and_errors_per_phase(tiny_dataset, tmp_path):
    """A work folder as benchmarks/methods.py leaves it for SLAHMR-style (logs, ``root_fit/``,
    ``smooth_fit/``, the last phase on top), with the ground truth as ``root_fit``'s people and a similarity
    of half its size as the last phase's: the script reads the right folder for each phase."""
    import json

    from baselines.perception.perceive import perceive_dataset
    from hcm.fixtures import make_prediction
    from hcm.io.predictions import write_prediction

    gt, seqs = tiny_dataset
    work = tmp_path / "work"
    perceive_dataset(gt, work / "obs_low", noise="low", seed=0, sequences=["seq_00000"])
    rng = np.random.default_rng(1)
    half = (0.5, np.eye(3), np.array([1.0, 0.0, 0.0]))
    for sub, pred in (("root_fit", make_prediction(seqs[0], rng)),
                      ("smooth_fit", make_prediction(seqs[0], rng, joint_noise=0.05)),
                      ("", make_prediction(seqs[0], rng, similarity=half))):
        write_prediction(work / "slahmr" / sub / "seq_00000.npz", pred)
    log = {"init": {"scale_init": 2.0}, "stages": [{"name": "root_fit", "scale": 2.0}, {"name": "smooth_fit", "scale": 1.5e-4},
                                                  {"name": "motion_chunks", "scale": 3.0}]}
    (work / "slahmr" / "logs").mkdir(parents=True)
    (work / "slahmr" / "logs" / "seq_00000.json").write_text(json.dumps(log))
    r = subprocess.run([sys.executable, str(BENCH / "pace_scale.py"), str(gt), "--work", str(work), "--noise", "low",
                        "--method", "slahmr"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]
    row = next(line for line in r.stdout.splitlines() if line.startswith("| seq_00000 | arc | ") and "0.00015" in line)
    assert "| 2.00 | 2.00 | 0.00015 | 3.00 |" in row
    walk = _table(r.stdout, "the people's walk after each stage")
    assert walk["seq_00000"][2:] == ["1.00", walk["seq_00000"][3], "0.50"]
    errors = _table(r.stdout, "W-MPJPE / ATE-S (mm) after each stage")
    assert errors["seq_00000"][0].startswith("0.0 / ")                        # the ground truth itself
    assert float(errors["seq_00000"][1].split(" / ")[0]) > 10.0                # 5 cm of noise a joint
