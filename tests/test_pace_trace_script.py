"""``benchmarks/pace_trace.py`` and the walk of ``benchmarks/pace_scale.py`` (docs/pace.md, "Where the scale
goes"): the walk measure, the one-change-at-a-time rows, and a run on a tiny sequence."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from benchmark_scripts import BENCHMARKS as BENCH, load_benchmark as _load


def test_walk_is_the_horizontal_path_without_the_sway():
    scale = _load("pace_scale")
    t = np.arange(61)
    straight = np.stack([t / 30.0, np.zeros(61), np.full(61, 0.9)], 1)        # 2 m in 2 s
    assert scale.path_length_xy(straight) == pytest.approx(2.0, abs=1e-12)
    swaying = straight + np.stack([np.zeros(61), 0.02 * (-1.0) ** t, 0.05 * np.sin(t)], 1)  # ±2 cm a frame
    assert scale.path_length_xy(swaying) == pytest.approx(2.0, abs=1e-9)     # every 6th frame: one side
    assert scale.path_length_xy(swaying, every=1) > 3.0                      # every frame counts the sway
    square = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0.5]], float)
    assert scale.path_length_xy(square, every=1) == pytest.approx(3.0)
    assert scale.path_length_xy(square[:1]) == 0.0


def test_walks_compare_matched_tracks_with_their_people(tiny_dataset):
    from evaluation.evaluate import evaluate_sequence
    from hcm.fixtures import make_prediction

    scale = _load("pace_scale")
    _, seqs = tiny_dataset
    seq = seqs[0]
    rng = np.random.default_rng(0)
    exact = make_prediction(seq, rng)
    walked, true = scale.walks(seq, exact, evaluate_sequence(seq, exact))
    assert true > 0.1 and walked == pytest.approx(true, rel=1e-12)
    half = make_prediction(seq, rng, similarity=(0.5, np.eye(3), np.array([3.0, -1.0, 0.0])))
    walked, true2 = scale.walks(seq, half, evaluate_sequence(seq, half))
    assert true2 == pytest.approx(true) and walked == pytest.approx(0.5 * true, rel=1e-9)


def test_changes_leave_out_one_term_or_hold_one_group_at_a_time():
    from baselines.pace.config import paper_stages

    trace = _load("pace_trace")
    s1, s2 = paper_stages(7)[:2]
    assert [label for label, _ in trace.changes(s1)] == [
        "as configured", "without E_beta", "camera_transform held", "start held", "shape held"]
    rows = dict(trace.changes(s2))
    assert rows["as configured"] == s2
    assert rows["without E_vae"].terms == tuple(t for t in s2.terms if t != "vae")
    assert rows["without E_vae"].variables == s2.variables and rows["without E_vae"].steps == 7
    assert rows["E_2D and E_beta only"].terms == ("2d", "beta")
    assert rows["root held"].variables == ("camera_transform", "start", "shape")
    assert "without E_2d" not in rows and len(rows) == 1 + 6 + 1 + 4


def _table(text: str, title: str) -> dict[str, list[str]]:
    """Rows (label → cells) of the markdown table printed after the line starting with ``title``."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(title))
    rows, i = {}, start + 1
    while i < len(lines) and not lines[i].startswith("|"):
        i += 1
    for line in lines[i + 2:]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        rows[cells[0]] = cells[1:]
    return rows


def test_trace_on_a_tiny_sequence(tmp_path):
    from test_baseline_direct import make_anny_dataset

    make_anny_dataset(tmp_path / "gt", np.random.default_rng(5), n_sequences=1, n_frames=40, n_people=1,
                      heuristics=("arc",))
    r = subprocess.run([sys.executable, str(BENCH / "pace_trace.py"), str(tmp_path / "gt"), "--work",
                        str(tmp_path / "work"), "--sequence", "seq_00000", "--noise", "low", "--steps", "3",
                        "--trace", "1,2", "--threads", "1"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]
    plan = _table(r.stdout, "the paper's plan")
    assert list(plan) == ["initial placement", "stage1", "stage2", "stage3", "stage4"]
    one = _table(r.stdout, "stage 1 again")
    two = _table(r.stdout, "stage 2 again")
    # The stage run again as configured from the state before it is the plan's stage, to the digit.
    assert one["as configured"] == plan["stage1"] and two["as configured"] == plan["stage2"]
    # Holding the camera transform keeps s where the state before the stage had it.
    assert one["camera_transform held"][0] == plan["initial placement"][0]
    assert two["camera_transform held"][0] == plan["stage1"][0]
    assert one["camera_transform held"][0] != one["as configured"][0]
    assert len(two) == 12 and all(len(cells) == 6 for cells in two.values())
    assert (tmp_path / "work" / "obs_low" / "seq_00000" / "tracks.npz").is_file()


def test_trace_refuses_a_bad_stage_an_unknown_sequence_and_a_folder_that_is_no_dataset(tiny_dataset, tmp_path):
    gt, _ = tiny_dataset

    def trace(*args):
        return subprocess.run([sys.executable, str(BENCH / "pace_trace.py"), *args, "--work", str(tmp_path / "w")],
                              capture_output=True, text=True)

    r = trace(str(gt), "--trace", "5")
    assert r.returncode == 2 and "--trace: expected stage numbers in 1..4, got '5'" in r.stderr
    r = trace(str(gt), "--sequence", "seq_00042")
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "no sequence 'seq_00042'" in r.stderr, r.stderr
    r = trace(str(tmp_path / "nothing"))
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr, r.stderr
    assert not (tmp_path / "w").exists()


def test_exact_groups_take_one_error_away_and_keep_the_others_draws(tiny_dataset, tmp_path):
    from baselines.perception.noise import PRESETS
    from baselines.perception.perceive import perceive_dataset
    from hcm.io.observations import read_observations

    trace = _load("pace_trace")
    exact = trace.trace_preset("low", ["slam_rotation", "slam_translation", "slam_map"])
    assert exact.name == "low-exact-slam_rotation+slam_translation+slam_map"
    assert exact.slam_rot_step == exact.slam_trans_step == exact.slam_jitter == exact.slam_point_std == 0.0
    assert exact.slam_depth_scale_log_std == PRESETS["low"].slam_depth_scale_log_std  # the unit is a gauge
    assert exact.kp_rel == PRESETS["low"].kp_rel and exact.depth_rel == PRESETS["low"].depth_rel
    assert trace.trace_preset("zero", []).kp_rel == 0.0 and trace.trace_preset("paper", []) == PRESETS["paper"]
    gt, _ = tiny_dataset
    perceive_dataset(gt, tmp_path / "low", noise="low", seed=0, sequences=["seq_00000"])
    perceive_dataset(gt, tmp_path / "exact", noise=exact, seed=0, sequences=["seq_00000"])
    a, b = (read_observations(tmp_path / f / "seq_00000") for f in ("low", "exact"))
    assert all(np.array_equal(ta.keypoints_2d, tb.keypoints_2d) for ta, tb in zip(a.tracks, b.tracks, strict=True))
    assert not np.allclose(a.slam.t_wc, b.slam.t_wc)


def test_exact_groups_cover_every_error_of_the_preset():
    """All the groups at once take away every error ``--noise zero`` does (a new error of the preset that
    no group names would fail here), and no gauge: the SLAM's unit stays."""
    from dataclasses import replace

    from baselines.perception.noise import PRESETS

    trace = _load("pace_trace")
    everything = trace.trace_preset("paper", list(trace.EXACT_GROUPS))
    assert replace(everything, name="zero") == PRESETS["paper"].scaled("zero", 0.0)
