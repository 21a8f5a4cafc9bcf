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
    with capsys.disabled():  # the figures the bounds below come from (pytest -s)
        print("\ndemo, direct:", {k: round(v, 2) for k, v in res["overall"].items() if v is not None})
    # The direct baseline on the demo's seeded data: measured PA-MPJPE 61.61 mm and ATE 19.56 mm at this
    # commit (pytest -s, one run of 284 s). Bounds: PA-MPJPE ±10%, ATE ±25% (2 cm over two sequences: a
    # relative bound wider for the smaller figure); the old 20-200 mm and < 2000 mm held any noise level.
    assert 55.0 < res["overall"]["PA-MPJPE"] < 68.0
    assert 14.5 < res["overall"]["ATE"] < 24.5
    assert res["counts"]["sequences"] == 2
