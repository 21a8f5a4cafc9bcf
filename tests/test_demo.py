"""``make demo``: generate → perceive → direct baseline and PACE → evaluate → leaderboard, end to end."""

from hcm_demo import run


def test_demo_runs_the_whole_pipeline(tmp_path, capsys):
    res = run(tmp_path / "demo", pace_steps=10)  # few PACE steps: the test checks the wiring
    out = capsys.readouterr().out
    root = tmp_path / "demo"
    for rel in ("dataset/index.json", "dataset/seq_00001/rgb/000089.png", "observations/seq_00000/tracks.npz",
                "predictions/seq_00000.npz", "predictions_pace/seq_00000.npz", "results.json", "results_pace.json",
                "results.md", "board.md", "board.html"):
        assert (root / rel).exists(), rel
        assert rel.split("/")[0] in out
    html = (root / "board.html").read_text()
    assert "<table" in html and html.count("data:image/png;base64") >= 2
    board = (root / "board.md").read_text()
    assert "HybrIK + SLAM (direct)" in board and "PACE (10 steps a stage)" in board
    assert "PACE: 10 steps a stage (the paper: 500)" in out
    # The direct baseline on simulated perception: errors of the paper's order, not zero, not absurd.
    assert 20 < res["overall"]["PA-MPJPE"] < 200
    assert res["overall"]["ATE"] < 2000
    assert res["counts"]["sequences"] == 2
