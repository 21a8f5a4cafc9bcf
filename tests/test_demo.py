"""``make demo``: generate → perceive → direct, GLAMR-style, SLAHMR-style and PACE → evaluate → leaderboard."""

from hcm_demo import run


def test_demo_runs_the_whole_pipeline(tmp_path, capsys):
    tiny = {"root_iters": 1, "smooth_iters": 1, "init_steps": 1, "chunk_steps": 1, "lbfgs_max_iter": 2}
    res = run(tmp_path / "demo", pace_steps=10, glamr_steps=5, slahmr=tiny)  # few steps: the test checks the wiring
    out = capsys.readouterr().out
    root = tmp_path / "demo"
    for rel in ("dataset/index.json", "dataset/seq_00001/rgb/000089.png", "observations/seq_00000/tracks.npz",
                "predictions/seq_00000.npz", "predictions_pace/seq_00000.npz", "predictions_glamr/seq_00000.npz",
                "predictions_slahmr/seq_00000.npz", "results.json", "results_pace.json", "results_glamr.json",
                "results_slahmr.json", "results.md", "board.md", "board.html"):
        assert (root / rel).exists(), rel
        assert rel.split("/")[0] in out
    html = (root / "board.html").read_text()
    assert "<table" in html and html.count("data:image/png;base64") >= 2
    board = (root / "board.md").read_text()
    for label in ("direct (HybrIK + SLAM)", "glamr (GLAMR-style, 5 steps)", "slahmr (SLAHMR-style, a short schedule)",
                  "pace (10 steps a stage)"):
        assert label in board, label
    # Each row beside the paper's own (the board's second table).
    assert board.index("## The paper's figures") < board.index("Stage-4 (PACE)") < board.index("## 95%")
    assert "PACE: 10 steps a stage (the paper: 500)" in out
    assert "GLAMR-style: 5 refinement steps (GLAMR: 500)" in out and "SLAHMR-style: a short schedule" in out
    with capsys.disabled():  # the figures the bounds below come from (pytest -s)
        print("\ndemo, direct:", {k: round(v, 2) for k, v in res["overall"].items() if v is not None})
    # The direct baseline on the demo's seeded data: measured PA-MPJPE 61.61 mm and ATE 19.56 mm at this
    # commit (pytest -s, one run of 284 s). Bounds: PA-MPJPE ±10%, ATE ±25% (2 cm over two sequences: a
    # relative bound wider for the smaller figure); the old 20-200 mm and < 2000 mm held any noise level.
    assert 55.0 < res["overall"]["PA-MPJPE"] < 68.0
    assert 14.5 < res["overall"]["ATE"] < 24.5
    assert res["counts"]["sequences"] == 2
