"""PACE (baselines/pace): loss terms by hand, windows, gradients, stages, determinism, inputs only, bad input."""

from __future__ import annotations

import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from baselines.pace import losses
from baselines.pace.config import TERMS, VARIABLE_GROUPS, PaceConfig, Stage, camera_early_stages, merged, paper_stages
from baselines.prior.windows import cut, layout, overlap_pairs, stitch, window_starts
from hcm.errors import HCMInputError

# ---- loss terms by hand -----------------------------------------------------------------------------


def test_geman_mcclure_by_hand():
    # A keypoint 100 px off with σ = 100 px: σ² r² / (σ² + r²) = 1e4 · 1e4 / 2e4 = 5000.
    r2 = torch.tensor([100.0**2])
    assert float(losses.geman_mcclure(r2, 100.0)) == pytest.approx(5000.0)
    # Weighted by its confidence, and 0 for a keypoint on target.
    uv = torch.tensor([[[100.0, 0.0], [5.0, 5.0]]])
    target = torch.tensor([[[0.0, 0.0], [5.0, 5.0]]])
    conf = torch.tensor([[0.5, 1.0]])
    assert float(losses.reprojection(uv, target, conf, 100.0)) == pytest.approx(2500.0)
    # Quadratic near zero, saturating at σ² far away.
    assert float(losses.geman_mcclure(torch.tensor([1.0]), 100.0)) == pytest.approx(1.0, rel=1e-3)
    assert float(losses.geman_mcclure(torch.tensor([1e12]), 100.0)) == pytest.approx(1e4, rel=1e-6)


def test_pcl_is_zero_for_points_projected_exactly():
    from hcm.geometry import axis_angle_to_matrix, project_points

    rng = np.random.default_rng(0)
    T, P = 5, 30
    R_cw = axis_angle_to_matrix(rng.normal(0, 0.1, (T, 3)))
    t_cw = rng.normal(0, 0.5, (T, 3))
    K = np.broadcast_to(np.array([[300.0, 0, 159.5], [0, 300.0, 89.5], [0, 0, 1]]), (T, 3, 3)).copy()
    pts = rng.normal(0, 1, (P, 3)) + np.array([0, 0, 6.0])
    uv, _ = project_points(np.broadcast_to(pts, (T, P, 3)), K, R_cw, t_cw)
    R_wc = np.swapaxes(R_cw, -1, -2)
    t_wc = -np.einsum("tij,tj->ti", R_wc, t_cw)
    f = torch.tensor(R_wc), torch.tensor(t_wc), torch.tensor(K)
    uv_t, z = losses.project(torch.tensor(pts)[None].expand(T, P, 3), *f)
    e = losses.reprojection(uv_t, torch.tensor(uv), torch.ones(T, P, dtype=torch.float64), 100.0)
    assert float(e) < 1e-12
    assert bool((z > 0).all())
    # One point 3 px off in one frame costs ρ(9) = 1e4·9/(1e4 + 9).
    target = torch.tensor(uv).clone()
    target[2, 4, 0] += 3.0
    e = losses.reprojection(uv_t, target, torch.ones(T, P, dtype=torch.float64), 100.0)
    assert float(e) == pytest.approx(1e4 * 9 / (1e4 + 9), rel=1e-6)


def test_contact_and_height_terms_by_hand():
    # One window of 3 frames, one contact joint moving 0.1 m a frame, in contact with probability 1/2.
    joints = torch.zeros(1, 3, 1, 3)
    joints[0, :, 0, 0] = torch.tensor([0.0, 0.1, 0.2])
    joints[0, :, 0, 2] = 0.3
    contacts = torch.full((1, 3, 1), 0.5)
    valid = torch.tensor([[True, True, False]])
    # Only the step 0 → 1 has both frames valid: 0.5 · 0.1² = 0.005.
    assert float(losses.contact_velocity(joints, contacts, valid)) == pytest.approx(0.005)
    # Height 0.3 m with δ = 0.1: 0.5 · 0.2 over the two valid frames.
    assert float(losses.contact_height(joints, contacts, valid, 0.1)) == pytest.approx(0.2)


def test_smoothness_counts_only_frames_of_one_track():
    x = torch.tensor([0.0, 1.0, 4.0, 9.0])[:, None]      # second differences 2, 2
    assert float(losses.smoothness(x, torch.tensor([True, True]))) == pytest.approx(8.0)
    assert float(losses.smoothness(x, torch.tensor([True, False]))) == pytest.approx(4.0)


# ---- windows ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(4))
def test_windows_cut_and_stitch_are_exact_on_random_lengths(seed):
    rng = np.random.default_rng(seed)
    spans = [1, 16, 128, 129, 241] + rng.integers(1, 700, size=5).tolist()
    lay = layout(spans)
    x = torch.tensor(rng.normal(size=(lay.n_frames, 4, 3)))
    np.testing.assert_allclose(stitch(cut(x, lay), lay).numpy(), x.numpy(), rtol=0, atol=1e-14)
    # Every real frame's weights sum to one; padding weighs nothing.
    total = torch.zeros(lay.n_frames, dtype=torch.float64).index_add(0, lay.index.reshape(-1), lay.weight.reshape(-1))
    np.testing.assert_allclose(total.numpy(), 1.0, atol=1e-14)
    assert float(lay.weight[~lay.valid].abs().sum()) == 0.0
    # Consecutive windows share exactly 16 frames; the pairs point at the same flat frame.
    wa, fa, wb, fb = overlap_pairs(lay)
    assert torch.equal(lay.index[wa, fa], lay.index[wb, fb])
    assert len(wa) == 16 * sum(len(window_starts(s)) - 1 for s in spans)
    # A track with gaps is cut on its span: the windows of a track cover exactly its frames.
    for k, span in enumerate(spans):
        mine = lay.index[(lay.track == k)][lay.valid[lay.track == k]]
        assert set(mine.tolist()) == set(range(int(lay.offsets[k]), int(lay.offsets[k]) + span))


def test_window_starts():
    assert window_starts(1) == [0]
    assert window_starts(128) == [0]
    assert window_starts(129) == [0, 112]
    assert window_starts(240) == [0, 112]
    assert window_starts(241) == [0, 112, 224]


# ---- config -----------------------------------------------------------------------------------------


def test_config_round_trip_and_refusals(tmp_path):
    cfg = PaceConfig()
    assert [s.name for s in cfg.stages] == ["stage1", "stage2", "stage3", "stage4"]
    assert cfg.stages[3].lr == 0.001 and all(s.steps == 500 for s in cfg.stages)
    assert PaceConfig.from_dict(cfg.to_dict()) == cfg
    assert all(s.steps == 7 for s in cfg.with_steps(7).stages)
    path = tmp_path / "c.json"
    path.write_text('{"w_pcl": 0.0}')
    assert PaceConfig.from_file(path).w_pcl == 0.0
    path.write_text('{"w_pcll": 0.0}')
    with pytest.raises(HCMInputError, match="w_pcll"):
        PaceConfig.from_file(path)
    with pytest.raises(HCMInputError, match="unknown variable group"):
        Stage("x", ("cameras",), ("2d",))
    m = merged(paper_stages()[1:], "2-4")
    assert "camera" in m.variables and "pcl" in m.terms and m.lr == 0.01


# ---- PACE on a tiny sequence ------------------------------------------------------------------------


def _read(root: Path):
    from hcm.io.observations import read_observations

    return read_observations(root / "obs" / "seq_00000")


def _small(steps: int = 12):
    from baselines.pace.method import PaceOptions

    return PaceOptions(config=PaceConfig().with_steps(steps), write_stages=(1, 2, 3, 4))


def _model(obs, cfg=None):
    from baselines.pace.method import _prior
    from baselines.pace.model import PaceModel
    from baselines.pace.problem import build_problem
    from hcm.body import get_body_model

    cfg = cfg or PaceConfig()
    prior = _prior(None, "cpu")
    body = get_body_model("anny", dtype=torch.float32)
    return PaceModel(build_problem(obs, prior, body, cfg), prior, body, cfg)


def test_the_camera_early_plan_is_the_papers_with_the_camera_freed_in_stages_2_and_3():
    """The default is the paper's plan; benchmarks/pace_camera_in_stages_2_3.json (docs/pace.md, "The
    camera-early plan") is ``camera_early_stages``: the paper's stages but for the per-frame camera, E_PCL
    and the camera smoothness in stages 2 and 3, and differs from the default in nothing else."""
    path = Path(__file__).resolve().parents[1] / "benchmarks" / "pace_camera_in_stages_2_3.json"
    cfg, paper = PaceConfig.from_file(path), PaceConfig()
    assert paper.stages == paper_stages() and cfg.stages == camera_early_stages()
    assert cfg.stages[0] == paper.stages[0] and cfg.stages[3] == paper.stages[3]
    for stage, base in zip(cfg.stages[1:3], paper.stages[1:3]):
        assert (stage.name, stage.steps, stage.lr) == (base.name, base.steps, base.lr)
        assert set(stage.variables) == set(base.variables) | {"camera"}
        assert set(stage.terms) == set(base.terms) | {"pcl", "cam_smooth"}
    assert replace(cfg, stages=paper.stages) == paper  # nothing else differs
    # In the paper's plan stage 4 alone moves the per-frame camera; in the camera-early plan stages 2-4 do.
    assert [("camera" in s.variables) for s in paper.stages] == [False, False, False, True]
    assert [("camera" in s.variables) for s in cfg.stages] == [False, True, True, True]


def test_gradients_are_finite_and_reach_only_the_stage_variables(tiny_obs):
    from baselines.pace.model import GROUP_PARAMS
    from baselines.pace.optimize import run_stage

    obs = _read(tiny_obs)
    model = _model(obs)
    for stage in model.config.stages:
        model.vars.free(stage)
        total, vals, _ = model.energy(stage.terms)
        assert set(vals) == set(stage.terms)
        total.backward()
        names = {n for g in stage.variables for n in GROUP_PARAMS[g]}
        for name, p in model.vars.named_parameters():
            if name in names:  # every freed variable feeds a term of its stage
                assert p.grad is not None and bool(torch.isfinite(p.grad).all()), (stage.name, name)
                assert float(p.grad.abs().max()) > 0, (stage.name, name)
            p.grad = None
        # One optimiser step moves the stage's variables and leaves every other one as it was.
        before = {k: v.detach().clone() for k, v in model.vars.named_parameters()}
        run_stage(model, replace(stage, steps=1))
        for name, p in model.vars.named_parameters():
            moved = not torch.equal(p.detach(), before[name])
            assert moved == (name in names), (stage.name, name, moved)


def test_the_energy_graph_has_no_racy_gather(tiny_obs):
    """PACE's determinism on the CPU rests on every gather being an ``index_select`` (hcm/torch_index.py):
    advanced indexing's backward (``IndexBackward0``: an accumulating index_put) adds from several threads
    in a racy order. Walked over the graph of every term with every variable freed, none is left."""
    obs = _read(tiny_obs)
    model = _model(obs)
    every = Stage("all", variables=VARIABLE_GROUPS, terms=TERMS, steps=1, lr=0.01)
    model.vars.free(every)
    total, vals, _ = model.energy(every.terms)
    assert set(vals) == set(TERMS)
    seen, todo, names = set(), [total.grad_fn], set()
    while todo:
        fn = todo.pop()
        if fn is None or fn in seen:
            continue
        seen.add(fn)
        names.add(type(fn).__name__)
        todo.extend(f for f, _ in fn.next_functions)
    assert "IndexSelectBackward0" in names      # the gathers are there, as index_select
    assert not {n for n in names if n.startswith(("IndexBackward", "IndexPutBackward", "MaskedSelectBackward"))}


def test_camera_transform_report_and_the_pcl_depth_floor_follow_the_map(tiny_obs):
    """The stage logs' camera transform: s as the variable has it, and the share of E_PCL's observations
    in front of their camera. E_PCL's depth floor is a share of the map's median depth, scaled by s with
    the map: a stage that shrinks s (a barely translating camera lets s drift, docs/pace.md) leaves the
    share as it was, where a floor in metres dropped every point of a map shrunk onto the cameras."""
    import torch

    from baselines.pace import losses
    from baselines.pace.optimize import camera_transform_report

    model = _model(_read(tiny_obs))
    p = model.problem
    assert len(p.pcl_frame) > 0 and p.pcl_median_depth_slam > 0
    start = camera_transform_report(model)
    assert start["scale"] == pytest.approx(float(np.exp(p.log_s0)), rel=1e-6)
    assert start["r0_deg"] == 0.0 and start["pcl_in_front"] > 0.9
    s0 = float(np.exp(p.log_s0))
    assert float(model.pcl_depth_floor()) == pytest.approx(model.config.pcl_min_depth * p.pcl_median_depth_slam * s0,
                                                           rel=1e-5)
    s_small = 0.05 / p.pcl_median_depth_slam  # the map shrunk until its median depth is 5 cm
    with torch.no_grad():
        e_before = float(model.energy(("pcl",))[1]["pcl"])
        model.vars.log_s.fill_(float(np.log(s_small)))
        model.vars.r0.copy_(torch.tensor([0.0, 0.0, np.deg2rad(10.0)]))
    shrunk = camera_transform_report(model)
    assert shrunk["scale"] == pytest.approx(s_small, rel=1e-4) and shrunk["r0_deg"] == pytest.approx(10.0, abs=1e-4)
    assert shrunk["pcl_in_front"] == pytest.approx(start["pcl_in_front"], abs=1e-6)
    # The map's reprojection is scale-free while the per-frame corrections are zero: E_PCL keeps its
    # value, where a floor in metres dropped its observations.
    with torch.no_grad():
        model.vars.r0.zero_()
        e_shrunk = float(model.energy(("pcl",))[1]["pcl"])
    assert e_shrunk == pytest.approx(e_before, rel=1e-3)
    R_wc, t_wc = model.camera()
    f = p.pcl_frame
    _, z = losses.project(model.points_world()[p.pcl_point][:, None], R_wc[f], t_wc[f], p.K[f])
    assert float((z[:, 0] > 0.1).to(z.dtype).mean()) < 0.1  # a 0.1 m floor would have kept about none


def test_placement_recovers_scale_height_and_starts_exactly():
    """The camera-frame pelvis carried into the world lands on the people's trajectories: with exact
    inputs (a moving camera in SLAM units, two walkers) the fit gives back s, h0 and each start."""
    from baselines.pace.problem import placement_rows, solve_placement
    from hcm.geometry import axis_angle_to_matrix

    rng = np.random.default_rng(0)
    T, s_true, h0_true = 60, 7.5, 1.6
    R0 = axis_angle_to_matrix(np.array([0.3, -0.2, 0.1]))
    # World camera: centre walking along x at 1.6 m, slowly turning; SLAM = R0ᵀ (world − h0 e_z) / s.
    C = np.stack([np.linspace(0, 3, T), np.zeros(T), np.full(T, h0_true)], 1)
    R_wc = axis_angle_to_matrix(np.stack([np.zeros(T), np.zeros(T), np.linspace(0, 0.5, T)], 1)) @ \
        axis_angle_to_matrix(np.array([-np.pi / 2, 0, 0]))
    R_slam = R0.T @ R_wc
    t_slam = (C - [0, 0, h0_true]) @ R0 / s_true
    rows_A, rows_b, starts = [], [], []
    for k in range(2):
        start = rng.uniform(-2, 2, 2) + [0, 6]
        P = np.stack([start[0] + 0.04 * np.arange(T) * (k + 1), start[1] + 0.01 * np.arange(T), 0.9 + 0.02 * np.sin(np.arange(T))], 1)
        c = np.einsum("tji,tj->ti", R_wc, P - C)                            # camera-frame pelvis
        A, b = placement_rows(P[:, :2] - start, P[:, 2], c, R_slam, t_slam, R0, k, 2)
        rows_A.append(A)
        rows_b.append(b)
        starts.append(start)
    s, h0, fitted, info = solve_placement(rows_A, rows_b, 2, None)
    assert s == pytest.approx(s_true, rel=1e-3)
    assert h0 == pytest.approx(h0_true, abs=2e-3)
    np.testing.assert_allclose(fitted, np.array(starts), atol=1e-2)
    assert info["fit_residual_median_m"] < 1e-3


def test_heading_round_trip_keeps_each_window_facing(tiny_obs):
    from baselines.prior.data import heading_yaw, rest_axes

    model = _model(_read(tiny_obs))
    forward, _ = rest_axes(model.prior.rest_joints)
    with torch.no_grad():
        root = model.decoded(cache=False)["root"][:, 0].double()
    yaw = heading_yaw(root, rest_forward=torch.as_tensor(forward, dtype=torch.float64))
    d = torch.remainder(yaw - model.problem.yaw0.double() + np.pi, 2 * np.pi) - np.pi
    assert float(d.abs().max()) < np.radians(10), np.degrees(d.numpy())


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_pace_runs_on_cuda(tiny_obs):
    from baselines.pace.method import PaceOptions, run_pace

    res = run_pace(_read(tiny_obs), PaceOptions(config=PaceConfig().with_steps(2)), device="cuda")
    assert all(np.isfinite(t.joints_world).all() for t in res.prediction.tracks)


def test_every_stage_lowers_the_loss_and_pace_beats_direct(tiny_obs, tmp_path):
    from baselines.direct import direct_sequence
    from baselines.pace.method import run_pace
    from evaluation.evaluate import evaluate
    from hcm.io.predictions import write_prediction

    obs = _read(tiny_obs)
    res = run_pace(obs, _small(40))
    for st in res.log["stages"]:
        assert st["total"][-1] < st["total"][0], st["name"]
        assert len(st["total"]) == st["steps"] + 1
        assert set(st["camera_transform"]) == {"scale", "h0", "r0_deg", "pcl_in_front"}
    assert sorted(res.extra) == ["stage1", "stage2", "stage3", "stage4"]
    write_prediction(tmp_path / "pace" / "seq_00000.npz", res.prediction)
    write_prediction(tmp_path / "direct" / "seq_00000.npz", direct_sequence(obs))
    pace = evaluate(tmp_path / "pace", tiny_obs / "gt", n_bootstrap=10, workers=1).overall
    direct = evaluate(tmp_path / "direct", tiny_obs / "gt", n_bootstrap=10, workers=1).overall
    assert pace["W-MPJPE"] < direct["W-MPJPE"], (pace, direct)
    # The output covers each track's whole span, and the camera every frame.
    for tr, o in zip(res.prediction.tracks, sorted(obs.tracks, key=lambda t: t.track_id)):
        assert tr.frames[0] == o.frames[0] and tr.frames[-1] == o.frames[-1]
        assert len(tr.frames) == o.frames[-1] - o.frames[0] + 1
    assert res.prediction.R_cw.shape == (len(obs.K), 3, 3)


def test_pace_is_deterministic_and_branches_the_variants(tiny_obs):
    from baselines.pace.method import PaceOptions, run_pace

    obs = _read(tiny_obs)
    opts = PaceOptions(config=PaceConfig().with_steps(4), variants=True)
    a = run_pace(obs, opts)
    b = run_pace(obs, opts)
    assert sorted(a.extra) == ["stage4_no_pcl", "stages_2-4", "stages_3-4"]
    for pa, pb in [(a.prediction, b.prediction)] + [(a.extra[k], b.extra[k]) for k in a.extra]:
        assert np.array_equal(pa.R_cw, pb.R_cw) and np.array_equal(pa.t_cw, pb.t_cw)
        for ta, tb in zip(pa.tracks, pb.tracks):
            assert np.array_equal(ta.joints_world, tb.joints_world)
    # Variants start where their base stage ended: stage 4 without E_PCL starts from stage 3's end,
    # as stage 4 does, so its first energy is stage 4's less the weighted E_PCL.
    st = {s["name"]: s for s in a.log["stages"]}
    w_pcl = opts.config.w_pcl
    assert st["stage4_no_pcl"]["total"][0] == pytest.approx(st["stage4"]["total"][0] - w_pcl * st["stage4"]["terms"]["pcl"][0],
                                                            rel=1e-5)
    assert st["stages_3-4"]["terms"]["2d"][0] == pytest.approx(st["stage3"]["terms"]["2d"][0], rel=1e-6)
    assert st["stages_2-4"]["terms"]["2d"][0] == pytest.approx(st["stage2"]["terms"]["2d"][0], rel=1e-6)
    assert not np.array_equal(a.extra["stage4_no_pcl"].t_cw, a.prediction.t_cw)
    assert [s.get("from") for s in a.log["stages"][4:]] == ["stage1", "stage2", "stage3"]


def test_bad_observations_are_refused_with_one_line(tiny_obs):
    from baselines.pace.method import run_pace

    obs = _read(tiny_obs)
    with pytest.raises(HCMInputError, match="no slam.npz"):
        run_pace(replace(obs, slam=None), _small(1))
    with pytest.raises(HCMInputError, match="intrinsics"):
        run_pace(replace(obs, K=None), _small(1))
    blind = lambda t: replace(t, keypoints_2d=t.keypoints_2d * np.array([1.0, 1.0, 0.0]))  # noqa: E731
    with pytest.raises(HCMInputError, match="no track has a keypoint with confidence >= 0.05"):
        run_pace(replace(obs, tracks=[blind(t) for t in obs.tracks]), _small(1))


def test_a_track_without_a_confident_keypoint_is_left_out_not_the_sequence(tiny_obs):
    """The default benchmark's perception gives a 9-pixel person a track whose keypoints all have
    confidence under 0.05 (seq 15): that track is left out (recorded in the log), the others are fitted,
    and they come out as they do without the blind track there at all."""
    from baselines.pace.method import run_pace

    obs = _read(tiny_obs)
    assert len(obs.tracks) >= 2
    dead = replace(obs.tracks[0], keypoints_2d=obs.tracks[0].keypoints_2d * np.array([1.0, 1.0, 0.0]))
    res = run_pace(replace(obs, tracks=[dead] + obs.tracks[1:]), _small(2))
    assert res.log["init"]["tracks_left_out"] == [dead.track_id]
    assert [t.track_id for t in res.prediction.tracks] == [t.track_id for t in obs.tracks[1:]]
    alone = run_pace(replace(obs, tracks=obs.tracks[1:]), _small(2))
    assert alone.log["init"]["tracks_left_out"] == []
    for a, b in zip(res.prediction.tracks, alone.prediction.tracks):
        assert np.array_equal(a.joints_world, b.joints_world)
    assert np.array_equal(res.prediction.t_cw, alone.prediction.t_cw)


def test_hcm_baseline_pace_reads_only_the_observations(tiny_obs, tmp_path):
    from baselines.baseline_cli import main

    obs_copy = tmp_path / "obs"
    shutil.copytree(tiny_obs / "obs", obs_copy)
    args = ["pace", "--obs", str(obs_copy), "--steps", "3", "--stages", "1,4", "--variants"]
    assert main(args + ["--out", str(tmp_path / "a")]) == 0
    gt = tmp_path / "gt_moved"
    shutil.copytree(tiny_obs / "gt", gt)
    shutil.rmtree(tiny_obs / "gt")  # the dataset is gone: PACE must not need it
    try:
        assert main(args + ["--out", str(tmp_path / "b")]) == 0
    finally:
        shutil.copytree(gt, tiny_obs / "gt")
    for sub in ["", "stage1", "stage4", "stages_2-4", "stages_3-4", "stage4_no_pcl"]:
        a = (tmp_path / "a" / sub / "seq_00000.npz").read_bytes()
        b = (tmp_path / "b" / sub / "seq_00000.npz").read_bytes()
        assert a == b, sub
    assert (tmp_path / "a" / "logs" / "seq_00000.json").is_file()
    # The ablation rows on one leaderboard: each folder scored, its run record naming the row and stage.
    from evaluation.cli import main as eval_main
    from evaluation.leaderboard_cli import main as board_main

    results = []
    for sub in ["stage1", "stages_2-4", ""]:
        out = tmp_path / f"results_{sub or 'pace'}.json"
        assert eval_main([str(tmp_path / "a" / sub), "--out", str(out), "--bootstrap", "10", "--workers", "1"]) == 0
        results.append(str(out))
    assert board_main(results + ["--out", str(tmp_path / "board.md")]) == 0
    board = (tmp_path / "board.md").read_text()
    header = next(line for line in board.splitlines() if line.startswith("| method"))
    assert header.startswith("| method | stage |")
    rows = [line for line in board.splitlines() if line.startswith("| pace")]
    assert {r.split("|")[2].strip() for r in rows} >= {"stage1", "stages_2-4", ""}


def test_hcm_baseline_pace_bad_input_exits_2(tiny_obs, tmp_path, capsys):
    from baselines.baseline_cli import main

    obs_copy = tmp_path / "obs"
    shutil.copytree(tiny_obs / "obs", obs_copy)
    (obs_copy / "seq_00000" / "slam.npz").unlink()
    assert main(["pace", "--obs", str(obs_copy), "--out", str(tmp_path / "p"), "--steps", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "slam" in err[0]
    assert not (tmp_path / "p" / "seq_00000.npz").exists()
    bad = tmp_path / "bad.json"
    bad.write_text('{"w_nope": 1}')
    assert main(["pace", "--obs", str(tiny_obs / "obs"), "--out", str(tmp_path / "q"), "--config", str(bad)]) == 2
    assert "w_nope" in capsys.readouterr().err


def test_a_body_conditioned_prior_walks_each_person_on_their_own_skeleton(tiny_obs):
    """With weights trained on bodies of every size (issue 13, ``aug_bodies``) the translation network gets
    each window's own rest joints (its track's initial shape) and the steps are not rescaled by the leg
    ratio; with the one-skeleton weights the walk follows β through that ratio."""
    from baselines.pace.method import _prior
    from baselines.pace.model import PaceModel
    from baselines.pace.problem import build_problem
    from hcm.body import get_body_model

    obs = _read(tiny_obs)
    body = get_body_model("anny", dtype=torch.float32)
    cfg = PaceConfig()
    walks = {}
    for conditioned in (False, True):
        prior = _prior(None, "cpu")
        prior.config = {**prior.config, "aug_bodies": 16 if conditioned else 0}
        seen = []
        original = prior.translate

        def spy(root, local, *, start=None, rest_joints=None, _orig=original, _seen=seen):
            _seen.append(rest_joints)
            return _orig(root, local, start=start, rest_joints=rest_joints)

        prior.translate = spy
        problem = build_problem(obs, prior, body, cfg)
        model = PaceModel(problem, prior, body, cfg)
        xy0 = model.motion()["pelvis"][:, :2].detach().clone()
        with torch.no_grad():
            model.vars.beta.add_(0.2).clamp_(0.0, 1.0)
        xy1 = model.motion()["pelvis"][:, :2].detach()
        walks[conditioned] = float((xy1 - xy0).abs().max())
        if conditioned:
            assert all(r is not None and r.shape == (problem.lay.n_windows, 24, 3) for r in seen)
            assert problem.report.get("leg_ratio", [1.0]) == [1.0] * problem.n_tracks
        else:
            assert all(r is None for r in seen)
    assert walks[True] < 1e-9 < 1e-4 < walks[False]
