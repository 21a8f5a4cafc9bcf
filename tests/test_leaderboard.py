"""``hcm-leaderboard`` on two fixture methods: bold best, LaTeX shape, self-contained HTML in Chromium."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from evaluation.evaluate import evaluate
from evaluation.leaderboard import best_mask, load_entries, markdown_board
from evaluation.leaderboard_cli import main
from evaluation.metrics import PAPER_METRICS
from hcm.fixtures import make_dataset, make_prediction, write_predictions
from hcm.io.atomic import write_json

CHROMIUM = shutil.which("chromium")
NOISE = {"good": (0.01, 0.005), "bad": (0.05, 0.03)}  # (joint, camera) noise in metres


@pytest.fixture(scope="module")
def board_inputs(tmp_path_factory) -> dict:
    """A 3-sequence fixture dataset (arc, static, arc cameras) and two methods scored as hcm-eval does."""
    root = tmp_path_factory.mktemp("lb")
    seqs = make_dataset(root / "gt", np.random.default_rng(3), n_sequences=3, n_frames=24, n_people=2)
    results = {}
    for i, (name, (jn, cn)) in enumerate(NOISE.items()):
        rng = np.random.default_rng(100 + i)
        write_predictions(root / name, [make_prediction(s, rng, joint_noise=jn, camera_noise=cn) for s in seqs])
        res = evaluate(root / name, root / "gt", n_bootstrap=200, seed=0).to_dict()
        write_json(root / f"{name}.json", res, sort_keys=False)
        results[name] = res
    return {"root": root, "results": results, "files": [root / "good.json", root / "bad.json"]}


def _table_rows(md: str, first_header: str) -> list[list[str]]:
    """The body rows of the first Markdown table whose header starts with ``first_header``."""
    lines = md.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(f"| {first_header} |"))
    rows = []
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        rows.append([c.strip() for c in line.strip("|").split("|")])
    return rows


def test_best_mask_ties_and_missing():
    assert best_mask([3.0, 1.0, None, 1.0]) == [False, True, False, True]
    assert best_mask([None, None]) == [False, False]


def test_markdown_bolds_the_better_method(board_inputs, tmp_path):
    out = tmp_path / "board.md"
    assert main([*map(str, board_inputs["files"]), "--out", str(out)]) == 0
    md = out.read_text()
    rows = {r[0]: r[1:] for r in _table_rows(md, "method")}
    assert list(rows) == ["good", "bad"]
    good, bad = board_inputs["results"]["good"]["overall"], board_inputs["results"]["bad"]["overall"]
    for j, m in enumerate(PAPER_METRICS):
        winner, loser = ("good", "bad") if good[m] < bad[m] else ("bad", "good")
        assert rows[winner][j] == f"**{board_inputs['results'][winner]['overall'][m]:.1f}**", m
        assert not rows[loser][j].startswith("**"), m
    # The less noisy method wins on every paper metric here.
    assert all(c.startswith("**") for c in rows["good"])
    # CI table: one interval per metric, each bracketing the pooled value.
    ci_rows = [r for r in _table_rows(md.split("## 95% confidence")[1], "method")]
    lo, hi = map(float, re.match(r"\[(.+), (.+)\]", ci_rows[0][1]).groups())
    assert lo <= good["W-MPJPE"] + 0.05 and good["W-MPJPE"] - 0.05 <= hi
    # Per-sequence tables: one per metric, one row per sequence, a bold winner per row.
    per_seq = md.split("## Per sequence")[1]
    assert per_seq.count("\n### ") == len(PAPER_METRICS)
    seq_rows = _table_rows(per_seq, "sequence")
    assert [r[0] for r in seq_rows] == list(board_inputs["results"]["good"]["per_sequence"])
    assert all(sum(c.startswith("**") for c in r[1:]) >= 1 for r in seq_rows)


def test_names_and_stage(board_inputs, tmp_path):
    staged = json.loads(board_inputs["files"][1].read_text()) | {"method": "PACE", "stage": "stage 2"}
    write_json(tmp_path / "results.json", staged, sort_keys=False)
    entries = load_entries([board_inputs["files"][0], tmp_path / "results.json"])
    assert [(e.name, e.stage) for e in entries] == [("good", None), ("PACE", "stage 2")]
    md = markdown_board(entries)
    assert md.splitlines()[4].startswith("| method | stage | W-MPJPE |")
    assert [e.name for e in load_entries(board_inputs["files"], names=["A", "B"])] == ["A", "B"]


def test_latex_is_compile_shaped(board_inputs, tmp_path):
    out = tmp_path / "board.tex"
    assert main([*map(str, board_inputs["files"]), "--out", str(out), "--names", "m_1,m&2"]) == 0
    tex = out.read_text()
    depth = 0
    for ch in re.sub(r"\\[{}]", "", tex):  # escaped braces do not count
        depth += {"{": 1, "}": -1}.get(ch, 0)
        assert depth >= 0
    assert depth == 0
    assert tex.count(r"\begin{tabular}") == tex.count(r"\end{tabular}") == 2 + len(PAPER_METRICS)
    assert tex.count(r"\begin{table}") == tex.count(r"\end{table}") == 2 + len(PAPER_METRICS)
    first = tex.split(r"\begin{tabular}")[1].split(r"\end{tabular}")[0]
    body = [line for line in first.splitlines() if line.endswith(r"\\")]
    assert len(body) == 3  # header + 2 methods
    assert all(len(re.findall(r"(?<!\\)&", line)) == len(PAPER_METRICS) for line in body)
    assert body[1].startswith(r"m\_1 &") and body[2].startswith(r"m\&2 &")
    assert body[1].count(r"\textbf{") == len(PAPER_METRICS) and r"\textbf{" not in body[2]


def _html(board_inputs, tmp_path) -> Path:
    out = tmp_path / "board.html"
    assert main([*map(str, board_inputs["files"]), "--out", str(out)]) == 0
    return out


def test_html_is_self_contained(board_inputs, tmp_path):
    page = _html(board_inputs, tmp_path).read_text()
    assert '<table id="leaderboard">' in page and page.count('class="per-sequence"') == len(PAPER_METRICS)
    assert re.search(r'<td class="num" title="95% CI \[[\d.]+, [\d.]+\]"><b>[\d.]+</b></td>', page)
    n_seq = len(board_inputs["results"]["good"]["per_sequence"])
    assert page.count('<img class="trajectory"') == 2 * n_seq  # every sequence, each method
    assert page.count('<img class="bars"') == len(PAPER_METRICS)
    srcs = re.findall(r'<img [^>]*src="([^"]+)"', page)
    assert srcs and all(s.startswith("data:image/png;base64,") for s in srcs)
    assert "<script" not in page and "http://" not in page and "https://" not in page


@pytest.mark.skipif(CHROMIUM is None, reason="no `chromium` binary (Debian: apt-get install chromium)")
def test_html_renders_in_headless_chromium(board_inputs, tmp_path):
    page = _html(board_inputs, tmp_path).read_text()
    # A probe copy: after load, write every image's decoded width into the DOM.
    probe = tmp_path / "probe.html"
    probe.write_text(page.replace("</body>", "<script>window.addEventListener('load',()=>{const p=document."
                                  "createElement('pre');p.id='probe';p.textContent=[...document.images].map("
                                  "i=>i.className+':'+i.naturalWidth).join(' ');document.body.appendChild(p);});"
                                  "</script></body>"))
    flags = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--virtual-time-budget=5000",
             f"--user-data-dir={tmp_path / 'profile'}"]
    dom = subprocess.run([*flags, "--dump-dom", probe.as_uri()], capture_output=True, text=True, timeout=120).stdout
    assert '<table id="leaderboard">' in dom
    widths = re.search(r'<pre id="probe">(.*?)</pre>', dom).group(1).split()
    assert len(widths) == page.count("<img ")
    assert all(int(w.split(":")[1]) > 100 for w in widths), widths
    assert {w.split(":")[0] for w in widths} == {"trajectory", "bars"}
    shot = tmp_path / "shot.png"
    subprocess.run([*flags, f"--screenshot={shot}", "--window-size=1000,1400", (tmp_path / "board.html").as_uri()],
                   capture_output=True, timeout=120)
    img = np.asarray(Image.open(shot).convert("RGB"))
    assert img.shape[:2] == (1400, 1000) and len(np.unique(img.reshape(-1, 3), axis=0)) > 50  # not blank


def test_different_datasets_are_refused(board_inputs, tmp_path, capsys):
    other = json.loads(board_inputs["files"][1].read_text())
    other["per_sequence"].pop("seq_00001")
    write_json(tmp_path / "other.json", other, sort_keys=False)
    assert main([str(board_inputs["files"][0]), str(tmp_path / "other.json"), "--out", str(tmp_path / "b.md")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "other.json" in err and "missing seq_00001" in err
    assert not (tmp_path / "b.md").exists()


BAD = {
    "missing file": (lambda d: d / "nope.json", "nope.json: expected a results JSON"),
    "not json": (lambda d: (d / "x.json").write_text("{oops") and d / "x.json", "x.json: expected valid JSON"),
    "no overall": (lambda d: (d / "y.json").write_text('{"per_sequence": {}}') and d / "y.json",
                   "y.json: key 'overall': expected an object"),
}


RAW_METRICS = {"true": "true", "NaN": "NaN", "Infinity": "Infinity", "a string": '"12"'}


def _with_metric(d: Path, source: Path, raw: str) -> Path:
    """A copy of a results file whose overall W-MPJPE is the raw JSON text ``raw``."""
    results = json.loads(source.read_text())
    results["overall"]["W-MPJPE"] = "@@"
    out = d / "metric.json"
    out.write_text(json.dumps(results).replace('"@@"', raw))
    return out


@pytest.mark.parametrize("case", list(BAD) + list(RAW_METRICS))
def test_bad_input_exits_2(board_inputs, tmp_path, capsys, case):
    if case in BAD:
        make, message = BAD[case]
    else:
        raw = RAW_METRICS[case]
        make = lambda d: _with_metric(d, board_inputs["files"][0], raw)  # noqa: E731
        message = "key 'overall.W-MPJPE': expected a finite number or null, got " + raw
    assert main([str(board_inputs["files"][0]), str(make(tmp_path)), "--out", str(tmp_path / "b.md")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and "Traceback" not in err


@pytest.mark.parametrize("where, value, key", [
    (("overall_ci95",), float("nan"), "overall_ci95"),
    (("overall_ci95", "ATE"), "seq_00000", "overall_ci95.ATE"),
    (("overall_ci95", "W-MPJPE"), [1.0], "overall_ci95.W-MPJPE"),
    (("per_sequence", "*", "metrics", "ATE"), "12", "metrics.ATE"),
    (("per_sequence", "*", "metrics", "W-MPJPE"), True, "metrics.W-MPJPE"),
])
def test_bad_intervals_and_per_sequence_scores_are_refused(board_inputs, tmp_path, capsys, where, value, key):
    """Found by tests/test_fuzz_readers.py: read_results checked only the overall scores, so a CI or a
    per-sequence score of the wrong type was a TypeError or ValueError traceback while writing the board."""
    results = json.loads(board_inputs["files"][0].read_text())
    node = results
    for part in where[:-1]:
        node = node[next(iter(node))] if part == "*" else node[part]
    node[where[-1]] = value
    (tmp_path / "r.json").write_text(json.dumps(results))
    assert main([str(tmp_path / "r.json"), "--out", str(tmp_path / "b.md")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{key}': expected " in err[0] and "Traceback" not in err[0], err


def test_bad_options_exit_2(board_inputs, tmp_path, capsys):
    files = list(map(str, board_inputs["files"]))
    assert main([*files, "--out", str(tmp_path / "b.pdf")]) == 2
    assert main([*files, "--out", str(tmp_path / "b.md"), "--names", "only-one"]) == 2
    moved = json.loads(board_inputs["files"][0].read_text())
    moved["config"]["gt"] = str(tmp_path / "gone")
    write_json(tmp_path / "moved.json", moved, sort_keys=False)
    assert main([str(tmp_path / "moved.json"), "--out", str(tmp_path / "b.html")]) == 2
    assert "config.gt" in capsys.readouterr().err.splitlines()[-1]
    # --gt points the plots at the dataset again.
    assert main([str(tmp_path / "moved.json"), "--out", str(tmp_path / "b.html"),
                 "--gt", str(board_inputs["root"] / "gt")]) == 0


@pytest.mark.parametrize("key, value", [("method", ["direct"]), ("method", ""), ("name", 7), ("stage", None)])
def test_a_row_name_that_is_not_a_string_is_refused(board_inputs, tmp_path, capsys, key, value):
    """Reliability table: a results file whose ``method`` was a list made a board row named after the file."""
    results = json.loads(board_inputs["files"][0].read_text())
    results[key] = value
    write_json(tmp_path / "named.json", results, sort_keys=False)
    assert main([str(tmp_path / "named.json"), "--out", str(tmp_path / "b.md")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"hcm-leaderboard: error: {tmp_path / 'named.json'}: key '{key}': expected a non-empty string "
                   f"(the method's name on the board), got {json.dumps(value)}"]
    assert not (tmp_path / "b.md").exists()


def test_a_folder_for_results_or_a_board_under_a_file_is_told_as_such(board_inputs, tmp_path, capsys):
    """Reliability table: a folder given as results was "no such file"; ``--out FILE/board.md`` a FileExistsError."""
    (tmp_path / "res.json").mkdir()
    assert main([str(tmp_path / "res.json"), "--out", str(tmp_path / "b.md")]) == 2
    assert capsys.readouterr().err.strip().endswith("res.json: expected a results JSON written by hcm-eval --out, "
                                                    "got a folder, not a file")
    good = str(board_inputs["files"][0])
    assert main([good, "--out", f"{good}/board.md"]) == 2
    assert capsys.readouterr().err.strip() == (f"hcm-leaderboard: error: {good}/board.md: expected a file for the board "
                                               f"(--out), got a path under the file {good}")


def test_empty_names_are_refused(board_inputs, tmp_path, capsys):
    """Reliability table: ``--names ''`` wrote a board whose row had no name."""
    files = list(map(str, board_inputs["files"]))
    assert main([*files, "--out", str(tmp_path / "b.md"), "--names", "a,"]) == 2
    assert capsys.readouterr().err.strip() == ("hcm-leaderboard: error: --names: expected a non-empty name for "
                                               "every results file, got 'a,'")
    assert not (tmp_path / "b.md").exists()


def test_relative_dataset_path_found_beside_the_results(board_inputs, tmp_path):
    rel = json.loads(board_inputs["files"][0].read_text())
    rel["config"]["gt"] = "somewhere/else/gt"  # as hcm-eval writes a relative --gt; a gt/ folder sits beside it
    write_json(board_inputs["root"] / "rel.json", rel, sort_keys=False)
    assert main([str(board_inputs["root"] / "rel.json"), "--out", str(tmp_path / "b.html"),
                 "--max-plot-sequences", "1"]) == 0
    assert (tmp_path / "b.html").read_text().count('<img class="trajectory"') == 1


def test_a_board_builds_from_another_folder_than_hcm_eval_ran_in(board_inputs, tmp_path, monkeypatch, capsys):
    """Issue 16: results.json stored the paths as given (relative), so the HTML board only worked from
    the folder hcm-eval ran in. They are stored absolute; an old file's relative paths still work from
    the folder it was made in."""
    from evaluation.cli import main as eval_main

    work = tmp_path / "work"
    shutil.copytree(board_inputs["root"] / "gt", work / "gt")
    shutil.copytree(board_inputs["root"] / "good", work / "good")
    monkeypatch.chdir(work)
    assert eval_main(["good", "--gt", "gt", "--out", "results/good.json", "--bootstrap", "20", "--workers", "1"]) == 0
    config = json.loads((work / "results" / "good.json").read_text())["config"]
    assert config["gt"] == str((work / "gt").resolve()) and config["predictions"] == str((work / "good").resolve())
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    capsys.readouterr()
    assert main([str(work / "results" / "good.json"), "--out", "b.html", "--max-plot-sequences", "1"]) == 0, \
        capsys.readouterr().err
    assert (elsewhere / "b.html").read_text().count('<img class="trajectory"') == 1
    # A results file written before (relative paths) is read as it was: from the folder it was made in.
    old = json.loads((work / "results" / "good.json").read_text())
    old["config"].update(gt="gt", predictions="good")
    write_json(work / "results" / "old.json", old, sort_keys=False)
    monkeypatch.chdir(work)
    assert main([str(work / "results" / "old.json"), "--out", str(elsewhere / "old.html"),
                 "--max-plot-sequences", "1"]) == 0


def test_markdown_board_escapes_names_as_the_html_board_does(board_inputs, tmp_path):
    """Issue 16: a method name holding <script> was written raw into board.md (the HTML board escapes
    it). Names reach the Markdown as literal text: HTML as entities, no emphasis, link or code, no extra
    cell or row."""
    evil = json.loads(board_inputs["files"][1].read_text()) | {
        "method": "<script>alert(1)</script> | *x* [l](javascript:y) `c`\nnext", "stage": "<b>s</b>_1_"}
    write_json(tmp_path / "evil.json", evil, sort_keys=False)
    assert main([str(board_inputs["files"][0]), str(tmp_path / "evil.json"), "--out", str(tmp_path / "b.md")]) == 0
    md = (tmp_path / "b.md").read_text()
    assert "<" not in md and ">" not in md and "&lt;script&gt;alert(1)&lt;/script&gt;" in md
    assert r"\*x\*" in md and r"\[l\](javascript:y)" in md and r"\`c\`" in md and r"&lt;b&gt;s&lt;/b&gt;\_1\_" in md
    lines = md.splitlines()
    start = lines.index(next(ln for ln in lines if ln.startswith("| method |")))
    rows = [re.split(r"(?<!\\)\|", ln.strip().strip("|")) for ln in lines[start + 2:start + 4]]
    assert all(len(r) == 2 + len(PAPER_METRICS) for r in rows), rows  # "\|" splits no cell
    assert not lines[start + 4].startswith("|") and "next" in lines[start + 3]  # no extra row
    assert "seq_00000" in md  # an underscore inside a word stays as it is


def test_the_papers_figures_stand_beside_the_rows_that_have_one(board_inputs, tmp_path):
    """Rows named as the bundled methods get the paper's own figures in a block of their own (Markdown,
    LaTeX, HTML), in the board's order; rows the paper has no counterpart for get none."""
    from evaluation.paper import HCM_TABLE, LABELS, row_for

    assert [row_for(*a) for a in [("pace", None), ("pace", "stage1"), ("pace", "stages_2-4"), ("direct", None),
                                  ("glamr", "init"), ("slahmr", None), ("mine", None), ("pace (100 steps a stage)", None),
                                  ("paceish", None)]] == \
        ["stage4", "stage1", "stages_2-4", "direct", None, "slahmr", None, "stage4", None]
    out = tmp_path / "board.md"
    assert main([*map(str, board_inputs["files"]), "--out", str(out), "--names", "direct,pace"]) == 0
    md = out.read_text()
    block = md.split("## The paper's figures")[1].split("\n## ")[0]
    rows = _table_rows(block, "paper's row")
    assert [r[0] for r in rows] == [LABELS["direct"], LABELS["stage4"]]
    assert rows[0][1:] == [f"{v:.1f}" for v in HCM_TABLE["direct"]]
    assert rows[1][1:] == [f"{v:.1f}" for v in HCM_TABLE["stage4"]]
    assert "Human motion: W-MPJPE, WA-MPJPE, W-RJE, PA-MPJPE, ACCEL; camera motion: ATE, ATE-S, CAM ACCEL." in md
    assert main([*map(str, board_inputs["files"]), "--out", str(tmp_path / "plain.md")]) == 0
    assert "The paper's figures" not in (tmp_path / "plain.md").read_text()
    assert main([*map(str, board_inputs["files"]), "--out", str(tmp_path / "b.tex"), "--names", "direct,pace"]) == 0
    tex = (tmp_path / "b.tex").read_text()
    assert tex.count(r"\begin{tabular}") == 3 + len(PAPER_METRICS) and "1137.3" in tex
    assert main([*map(str, board_inputs["files"]), "--out", str(tmp_path / "b.html"), "--names", "direct,pace"]) == 0
    page = (tmp_path / "b.html").read_text()
    assert page.index('<table id="leaderboard">') < page.index('<table id="paper">') < page.index("Per sequence")
    assert page.count('<tr class="groups">') == 2 and '<th colspan="5">human motion</th>' in page
