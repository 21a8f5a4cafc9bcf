"""``hcm-eval`` end to end on fixture datasets: the table, results.json, and every bad input."""

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from evaluation.cli import main
from evaluation.metrics import ALL_METRICS, PAPER_METRICS
from hcm.io import atomic
from hcm.io.validate import load_npz


def test_prints_paper_table_and_writes_results(noisy_predictions, tiny_dataset, tmp_path, capsys):
    root, _ = tiny_dataset
    out = tmp_path / "results.json"
    assert main([str(noisy_predictions), "--gt", str(root), "--out", str(out)]) == 0
    printed = capsys.readouterr()
    header = printed.out.splitlines()[0]
    assert header == "| sequence | " + " | ".join(PAPER_METRICS) + " |"
    assert "**overall**" in printed.out and "95% CI" in printed.out
    res = json.loads(out.read_text())
    assert list(res["overall"]) == list(ALL_METRICS)
    assert {"per_sequence", "per_person", "breakdowns", "overall_ci95", "counts", "units"} <= set(res)
    assert "static ground-truth camera" in printed.err


@pytest.mark.parametrize("fmt", ["csv", "json"])
def test_other_formats(noisy_predictions, tiny_dataset, capsys, fmt):
    root, _ = tiny_dataset
    assert main([str(noisy_predictions), "--gt", str(root), "--format", fmt]) == 0
    out = capsys.readouterr().out
    if fmt == "csv":
        assert out.splitlines()[0] == "sequence," + ",".join(PAPER_METRICS) and out.splitlines()[-1].startswith("overall,")
    else:
        assert set(json.loads(out)["overall"]) == set(ALL_METRICS)


def corrupt(pred_dir: Path, name: str, **changes):
    path = pred_dir / f"{name}.npz"
    data = load_npz(path)
    for k, v in changes.items():
        data[k] = v(data[k]) if callable(v) else v
    atomic.write_npz(path, data)


BAD_CASES = {
    "wrong shape": (lambda d: corrupt(d, "seq_00000", t10_joints_world=lambda a: a[:, :17]),
                    r"seq_00000.npz: key 't10_joints_world': expected shape \(Tk=\d+, 24, 3\), got \(\d+, 17, 3\)"),
    "NaN": (lambda d: corrupt(d, "seq_00001", t_cw=lambda a: np.where(np.arange(len(a))[:, None] == 3, np.nan, a)),
            r"seq_00001.npz: key 't_cw': expected finite values, got 3 NaN/inf entries"),
    "frames outside": (lambda d: corrupt(d, "seq_00002", t11_frames=lambda a: a + 5),
                       r"seq_00002.npz: key 't11_frames': expected frame indices inside the ground truth \[0, 30\)"),
    "missing": (lambda d: (d / "seq_00001.npz").unlink(),
                r"seq_00001.npz: expected a prediction for sequence 'seq_00001', got no such file"),
    "unknown": (lambda d: (d / "seq_00042.npz").write_bytes((d / "seq_00000.npz").read_bytes()),
                r"seq_00042.npz: expected a sequence of the ground truth .*, got unknown sequence 'seq_00042'"),
}


@pytest.mark.parametrize("case", list(BAD_CASES))
def test_bad_input_exits_2_with_one_line(noisy_predictions, tiny_dataset, capsys, case):
    root, _ = tiny_dataset
    damage, pattern = BAD_CASES[case]
    damage(noisy_predictions)
    assert main([str(noisy_predictions), "--gt", str(root)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("hcm-eval: error: ")
    assert re.search(pattern, err[0]), err[0]


def test_several_problems_one_line_each_and_no_strict(noisy_predictions, tiny_dataset, tmp_path, capsys):
    root, _ = tiny_dataset
    BAD_CASES["NaN"][0](noisy_predictions)
    BAD_CASES["unknown"][0](noisy_predictions)
    assert main([str(noisy_predictions), "--gt", str(root)]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 2
    out = tmp_path / "r.json"
    assert main([str(noisy_predictions), "--gt", str(root), "--no-strict", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert err.count("skipped: ") == 2
    res = json.loads(out.read_text())
    assert sorted(res["per_sequence"]) == ["seq_00000", "seq_00002"] and len(res["skipped"]) == 2


def test_no_strict_with_every_sequence_skipped_exits_2(noisy_predictions, tiny_dataset, capsys):
    """Reliability table: --no-strict with nothing left to score printed an empty table and exited 0."""
    root, _ = tiny_dataset
    for name in ("seq_00000", "seq_00001", "seq_00002"):
        (noisy_predictions / f"{name}.npz").write_text("not a prediction")
    assert main([str(noisy_predictions), "--gt", str(root), "--no-strict"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all("expected a readable pickle-free .npz file" in line for line in err), err


def test_missing_folders(tmp_path, tiny_dataset, capsys):
    root, _ = tiny_dataset
    assert main([str(tmp_path / "nope"), "--gt", str(root)]) == 2
    assert "expected a folder of seq_XXXXX.npz predictions" in capsys.readouterr().err
    assert main([str(tmp_path), "--gt", str(tmp_path / "no_gt")]) == 2
    assert "expected a dataset folder with index.json" in capsys.readouterr().err
    assert main([str(tmp_path), "--gt", str(root), "--chunk", "1"]) == 2
    (tmp_path / "a_file").write_text("x")  # reliability table: a file given as PRED was "no such folder"
    capsys.readouterr()
    assert main([str(tmp_path / "a_file"), "--gt", str(root)]) == 2
    assert capsys.readouterr().err.strip() == (f"hcm-eval: error: {tmp_path / 'a_file'}: expected a folder of "
                                               "seq_XXXXX.npz predictions, got a file, not a folder")


def _edit_index(root: Path, edit) -> None:
    index = json.loads((root / "index.json").read_text())
    edit(index["sequences"])
    (root / "index.json").write_text(json.dumps(index))


@pytest.mark.parametrize("case", ["lists a sequence without a folder", "leaves out a sequence folder",
                                  "not JSON", "sequences not a list"])
def test_a_broken_dataset_index_is_blamed_on_the_dataset(noisy_predictions, tiny_dataset, capsys, case):
    """Issue 16: a broken index.json was reported as a missing or unknown prediction; the one line names
    the dataset's index.json (and its key), never the predictions, also through PRED/method.json."""
    root, _ = tiny_dataset
    if case == "lists a sequence without a folder":  # index and predictions agree, the folder is gone
        _edit_index(root, lambda seqs: seqs.append(dict(seqs[0], name="seq_00007")))
        (noisy_predictions / "seq_00007.npz").write_bytes((noisy_predictions / "seq_00000.npz").read_bytes())
        (noisy_predictions / "seq_00001.npz").unlink()
        shutil.rmtree(root / "seq_00001")
        expected = ["key 'sequences': expected a folder for every sequence listed, got no such folder for 'seq_00001'",
                    "expected a folder for every sequence listed, got no such folder for 'seq_00007'"]
    elif case == "leaves out a sequence folder":
        _edit_index(root, lambda seqs: seqs.pop(1))
        expected = ["key 'sequences': expected every sequence folder of the dataset, got none for 'seq_00001'"]
    elif case == "not JSON":
        (root / "index.json").write_text("{broken")
        expected = ["expected valid JSON"]
    else:
        index = json.loads((root / "index.json").read_text())
        index["sequences"] = 5
        (root / "index.json").write_text(json.dumps(index))
        expected = ["key 'sequences': expected a list of objects"]
    atomic.write_json(noisy_predictions / "method.json", {"method": "m", "dataset": str(root)})
    for args in (["--gt", str(root)], []):
        assert main([str(noisy_predictions), *args]) == 2
        err = [ln for ln in capsys.readouterr().err.strip().splitlines() if "scoring against" not in ln]
        assert len(err) == len(expected), err
        for want in expected:
            assert any(want in line for line in err), (want, err)
        for line in err:
            assert line.startswith(f"hcm-eval: error: {root / 'index.json'}: "), line
            assert str(noisy_predictions) not in line, line


@pytest.mark.parametrize("args, message", [
    (["--bootstrap", "0"], "--bootstrap: expected at least 1 resample, got 0"),
    (["--bootstrap", "-1"], "--bootstrap: expected at least 1 resample, got -1"),
    (["--min-iou", "2"], "--min-iou: expected a box IoU in (0, 1], got 2.0"),
    (["--min-iou", "nan"], "--min-iou: expected a box IoU in (0, 1], got nan"),
    (["--min-iou", "0"], "--min-iou: expected a box IoU in (0, 1], got 0.0"),
    (["--out", "{folder}"], "{folder}: expected a file for the results JSON (--out), got an existing folder"),
    # Reliability table: these two were tracebacks (numpy's negative seed, NotADirectoryError after scoring).
    (["--seed", "-1"], "--seed: expected an integer in [0, 2**64), got -1"),
    (["--out", "{folder}/taken/results.json"], "{folder}/taken/results.json: expected a file for the results JSON "
                                               "(--out), got a path under the file {folder}/taken"),
])
def test_bad_options_exit_2_with_one_line(noisy_predictions, tiny_dataset, tmp_path, capsys, args, message):
    root, _ = tiny_dataset
    (tmp_path / "taken").write_text("keep me")
    args = [a.format(folder=tmp_path) for a in args]
    assert main([str(noisy_predictions), "--gt", str(root), *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["hcm-eval: error: " + message.format(folder=tmp_path)]


def test_console_script_runs_without_traceback(noisy_predictions, tiny_dataset):
    root, _ = tiny_dataset
    exe = Path(sys.executable).with_name("hcm-eval")
    assert exe.exists(), "hcm-eval is not installed beside the interpreter"
    ok = subprocess.run([str(exe), str(noisy_predictions), "--gt", str(root)], capture_output=True, text=True)
    assert ok.returncode == 0 and "W-MPJPE" in ok.stdout
    (noisy_predictions / "seq_00000.npz").write_bytes(b"garbage")
    bad = subprocess.run([str(exe), str(noisy_predictions), "--gt", str(root)], capture_output=True, text=True)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
    assert "seq_00000.npz: expected a readable pickle-free .npz file" in bad.stderr


def _record(pred_dir: Path, **record) -> None:
    atomic.write_json(pred_dir / "method.json", {"format": "hcm-method-run", "version": 1, "method": "direct", **record})


def test_without_gt_scores_against_the_recorded_dataset(noisy_predictions, tiny_dataset, capsys):
    root, _ = tiny_dataset
    assert main([str(noisy_predictions), "--gt", str(root), "--format", "json"]) == 0
    expected = json.loads(capsys.readouterr().out)["overall"]
    _record(noisy_predictions, dataset=str(root.resolve()))
    assert main([str(noisy_predictions), "--format", "json"]) == 0
    printed = capsys.readouterr()
    assert json.loads(printed.out)["overall"] == expected
    assert f"hcm-eval: scoring against {root.resolve()}" in printed.err
    # --gt overrides the record, even a record naming a folder that is gone.
    _record(noisy_predictions, dataset=str(root.parent / "gone"))
    assert main([str(noisy_predictions), "--gt", str(root), "--format", "json"]) == 0
    printed = capsys.readouterr()
    assert json.loads(printed.out)["overall"] == expected and "scoring against" not in printed.err


@pytest.mark.parametrize("case", ["no record", "not an object", "no dataset key", "null dataset", "dataset gone"])
def test_without_gt_a_bad_record_exits_2_with_one_line(noisy_predictions, tiny_dataset, capsys, case):
    root, _ = tiny_dataset
    path = noisy_predictions / "method.json"
    if case == "not an object":
        path.write_text("[1, 2]")
    elif case == "no dataset key":
        _record(noisy_predictions)
    elif case == "null dataset":
        _record(noisy_predictions, dataset=None)
    elif case == "dataset gone":
        _record(noisy_predictions, dataset=str(root.parent / "gone"))
    assert main([str(noisy_predictions)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    pattern = {
        "no record": r"method.json: expected the run record hcm-baseline writes \(or pass --gt DATASET\), got no such file",
        "not an object": r"method.json: expected a JSON object, got list",
        "no dataset key": r"method.json: key 'dataset': expected the dataset the observations came from .*, got missing",
        "null dataset": r"method.json: key 'dataset': expected the dataset folder .*, got None",
        "dataset gone": r"method.json: key 'dataset': expected an existing dataset folder with index.json .*gone: no such",
    }[case]
    assert err[0].startswith(f"hcm-eval: error: {noisy_predictions}") and re.search(pattern, err[0]), err[0]


def test_run_records_logs_and_variant_folders_are_not_predictions(noisy_predictions, tiny_dataset, capsys):
    """hcm-baseline's extras in PRED (method.json, logs/, a variant folder) are not scored or refused."""
    root, _ = tiny_dataset
    assert main([str(noisy_predictions), "--gt", str(root), "--format", "json"]) == 0
    expected = json.loads(capsys.readouterr().out)
    _record(noisy_predictions, dataset=str(root))
    (noisy_predictions / "logs").mkdir()
    (noisy_predictions / "logs" / "seq_00000.json").write_text("{}")
    (noisy_predictions / "stage1").mkdir()
    (noisy_predictions / "stage1" / "seq_00000.npz").write_bytes(b"not even an npz")
    (noisy_predictions / "stage1" / "seq_00042.npz").write_bytes(b"an unknown sequence")
    (noisy_predictions / "odd.npz").mkdir()  # a folder named like a prediction
    assert main([str(noisy_predictions), "--gt", str(root), "--format", "json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got["overall"] == expected["overall"] and got["per_sequence"] == expected["per_sequence"]
