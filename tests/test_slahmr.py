"""The SLAHMR-style method (baselines/slahmr): its schedule, its scale-only camera, end to end."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
import torch

from baselines.slahmr.method import SlahmrOptions, horizon_problem, horizons, lbfgs_phase, run_slahmr
from test_glamr import _read

CHEAP = dict(root_iters=3, smooth_iters=3, init_steps=2, chunk_steps=1, chunk_size=40, lbfgs_max_iter=4)


def test_horizons_follow_slahmrs_chunk_count():
    """SLAHMR runs ``init_steps + chunk_steps · (⌈T / chunk_size⌉ + 1)`` steps, the horizon one chunk
    more after each ``chunk_steps``, capped at the sequence."""
    h = horizons(25, chunk_size=10, init_steps=2, chunk_steps=3)
    assert h == [10] * 2 + [20] * 3 + [25] * 9
    assert len(horizons(300, chunk_size=10, init_steps=20, chunk_steps=20)) == 20 + 20 * 31
    assert horizons(5, chunk_size=10, init_steps=1, chunk_steps=1) == [5, 5, 5]


def test_horizon_masks_the_data_terms_of_later_frames(tiny_obs):
    from baselines.pace.method import _prior
    from baselines.pace.problem import build_problem
    from hcm.body import get_body_model

    opts = SlahmrOptions()
    p = build_problem(_read(tiny_obs), _prior(None, "cpu"), get_body_model("anny", dtype=torch.float32),
                      opts.config("root_fit"))
    full = {"confidence": p.confidence, "pose_weight": p.pose_weight}
    q = horizon_problem(p, full, 30)
    late = p.obs_frame >= 30
    assert late.any() and (~late).any()
    assert torch.all(q.confidence[late] == 0) and torch.equal(q.confidence[~late], p.confidence[~late])
    frame_of = p.flat_frame[p.lay.index]                                  # (N, W) video frame
    assert torch.all(q.pose_weight[frame_of >= 30] == 0)
    assert torch.equal(q.pose_weight[frame_of < 30], p.pose_weight[frame_of < 30])
    back = horizon_problem(q, full, None)
    assert torch.equal(back.confidence, p.confidence) and torch.equal(back.pose_weight, p.pose_weight)


def test_slahmr_keeps_the_slam_rotations_lowers_its_energy_and_beats_direct(tiny_obs, tmp_path):
    from baselines.direct import direct_sequence
    from evaluation.evaluate import evaluate
    from hcm.io.predictions import write_prediction

    obs = _read(tiny_obs)
    res = run_slahmr(obs, SlahmrOptions(**CHEAP))
    names = [s["name"] for s in res.log["stages"]]
    assert names == ["root_fit", "smooth_fit", "motion_chunks"]
    for st in res.log["stages"][:2]:
        assert st["total"][-1] < st["start"], st["name"]
    chunks = res.log["stages"][2]
    assert chunks["horizon"] == horizons(len(obs.K), chunk_size=40, init_steps=2, chunk_steps=1)
    # The camera is the SLAM's up to one scale and one change of world frame: every camera's rotation
    # relative to the first one's (R_0^T R_t, the same in any world frame) is the SLAM's.
    R_slam = obs.slam.R_wc
    for pred in [res.prediction, *res.variants.values()]:
        R_wc = np.swapaxes(pred.R_cw, 1, 2)
        rel = np.swapaxes(R_wc[:1], 1, 2) @ R_wc
        np.testing.assert_allclose(rel, np.swapaxes(R_slam[:1], 1, 2) @ R_slam, atol=2e-6)
    assert sorted(res.variants) == ["root_fit", "smooth_fit"]
    write_prediction(tmp_path / "slahmr" / "seq_00000.npz", res.prediction)
    write_prediction(tmp_path / "direct" / "seq_00000.npz", direct_sequence(obs))
    slahmr = evaluate(tmp_path / "slahmr", tiny_obs / "gt", n_bootstrap=10, workers=1).overall
    direct = evaluate(tmp_path / "direct", tiny_obs / "gt", n_bootstrap=10, workers=1).overall
    assert slahmr["W-MPJPE"] < direct["W-MPJPE"], (slahmr, direct)


def test_hcm_baseline_slahmr_is_deterministic_and_refuses_bad_flags(tiny_obs, tmp_path, capsys):
    from baselines.baseline_cli import main

    obs = tmp_path / "obs"
    shutil.copytree(tiny_obs / "obs", obs)
    flags = ["--root-iters", "2", "--smooth-iters", "2", "--init-steps", "1", "--chunk-steps", "1",
             "--chunk-size", "40", "--lbfgs-max-iter", "3"]
    for out in ("a", "b"):
        assert main(["slahmr", "--obs", str(obs), "--out", str(tmp_path / out)] + flags) == 0
    for sub in ["", "root_fit", "smooth_fit"]:
        assert (tmp_path / "a" / sub / "seq_00000.npz").read_bytes() == (tmp_path / "b" / sub / "seq_00000.npz").read_bytes()
    capsys.readouterr()
    assert main(["slahmr", "--obs", str(obs), "--out", str(tmp_path / "c"), "--chunk-size", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--chunk-size" in err[0]
    (obs / "seq_00000" / "slam.npz").unlink()
    assert main(["slahmr", "--obs", str(obs), "--out", str(tmp_path / "d")] + flags) == 2
    assert "slam" in capsys.readouterr().err


def test_a_non_finite_energy_puts_the_variables_back_and_ends_the_phase(tiny_obs, monkeypatch):
    """SLAHMR reloads its checkpoint on a NaN loss; ours restores the variables of before the step."""
    from baselines.pace.optimize import state
    from baselines.slahmr.method import SlahmrModel, build_model

    opts = SlahmrOptions(lbfgs_max_iter=2)
    model, full = build_model(_read(tiny_obs), opts)
    before = state(model)
    energy = SlahmrModel.energy

    def broken(self, terms, **kw):  # finite while L-BFGS steps, NaN when the step is checked
        total, vals, out = energy(self, terms, **kw)
        return (total if torch.is_grad_enabled() else total * float("nan")), vals, out

    monkeypatch.setattr(SlahmrModel, "energy", broken)
    log = lbfgs_phase(model, "root_fit", [None] * 3, opts, full=full, progress=None)
    assert log["stopped"] == "non-finite energy at step 0" and log["total"] == []
    for k, v in model.vars.state_dict().items():
        assert torch.equal(v, before[k]), k


def test_the_smoothness_is_slahmrs_first_difference_of_the_world_joints(tiny_obs):
    """SLAHMR's ``joints3d_smooth`` is ``½ Σ |J[t+1] − J[t]|²`` within each track (its weights are tuned for
    it), not PACE's second difference; the other terms are PACE's."""
    from baselines.pace.model import PaceModel
    from baselines.slahmr.method import build_model, joint_velocity

    model, _ = build_model(_read(tiny_obs), SlahmrOptions())
    model.config = SlahmrOptions().config("smooth_fit")
    p = model.problem
    with torch.no_grad():
        total, vals, out = model.energy(("2d", "smooth"))
        joints = out["joints"].double().numpy()
        track = p.flat_track.numpy()
        expected = sum(0.5 * ((joints[i + 1] - joints[i]) ** 2).sum()
                       for i in range(len(track) - 1) if track[i + 1] == track[i])
        assert len(set(track)) == 2  # two tracks: the pair across their seam is left out
        assert float(vals["smooth"]) == pytest.approx(expected, rel=1e-5)
        pace_total, pace_vals, _ = PaceModel.energy(model, ("2d", "smooth"))
        assert float(pace_vals["smooth"]) < 0.5 * float(vals["smooth"])  # PACE's term: the changes of the walk
        assert float(vals["2d"]) == float(pace_vals["2d"])
        assert float(total) == pytest.approx(0.001 * float(vals["2d"]) + 10.0 * float(vals["smooth"]), rel=1e-6)
        assert float(model.energy(("2d",))[0]) == float(PaceModel.energy(model, ("2d",))[0])
    steps = torch.zeros(4, 24, 3, dtype=torch.float64)
    steps[:, 0, 0] = torch.tensor([0.0, 1.0, 3.0, 6.0])
    assert float(joint_velocity(steps, torch.tensor([True, False, True]))) == pytest.approx(0.5 * (1 + 9))


def test_a_failed_svd_in_the_line_search_ends_the_phase_like_a_non_finite_energy(tiny_obs, monkeypatch):
    """Non-finite trial variables make the body model's SVD raise inside L-BFGS's line search (measured on
    the runtime fixture): the variables are put back and the phase ends, logged, instead of a traceback."""
    from baselines.pace.optimize import state
    from baselines.slahmr.method import SlahmrModel, build_model

    opts = SlahmrOptions(lbfgs_max_iter=3)
    model, full = build_model(_read(tiny_obs), opts)
    energy = SlahmrModel.energy
    calls = {"n": 0}

    def failing(self, terms, **kw):  # the step's third evaluation meets a non-finite trial point
        calls["n"] += 1
        if calls["n"] == 3:
            raise torch.linalg.LinAlgError("linalg.svd: the input matrix contained non-finite values")
        return energy(self, terms, **kw)

    monkeypatch.setattr(SlahmrModel, "energy", failing)
    before = state(model)
    log = lbfgs_phase(model, "root_fit", [None] * 3, opts, full=full, progress=None)
    assert log["stopped"] == "non-finite variables in the line search at step 0" and log["total"] == []
    for k, v in model.vars.state_dict().items():
        assert torch.equal(v, before[k]), k
