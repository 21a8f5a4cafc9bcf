"""``benchmarks/ledger.py``: per-sequence scores kept across machines (docs/pace.md, "The ledger"). The
pooled figures must equal hcm-eval's to the last digit; a record counts only for the inputs, options and
code that made it."""

from __future__ import annotations

import importlib.util
import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

from hcm.errors import FormatError

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, BENCH / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def bench():
    ledger, pace = _load("ledger"), _load("pace")
    yield ledger, pace
    for name in ("ledger", "pace"):
        sys.modules.pop(name, None)


@pytest.fixture(scope="module")
def gt(tmp_path_factory) -> Path:
    from hcm.fixtures import make_dataset

    root = tmp_path_factory.mktemp("ledger") / "gt"
    make_dataset(root, np.random.default_rng(0), n_sequences=2, n_frames=40, n_people=1, width=320, height=180,
                 heuristics=("arc",))
    return root


def _args(pace, gt: Path, work: Path, ledger: Path, **kw):
    ap_defaults = dict(dataset=gt, work=work, ledger=ledger, noise="paper", seed=0, steps=2, sequences=None,
                       only=None, workers=1, config=None, figures=None, runtime=False, ledger_only=False)
    ap_defaults.update(kw)
    import argparse

    return argparse.Namespace(**ap_defaults)


def _without(gt: Path, name: str, out: Path) -> Path:
    """A copy of the dataset lacking one sequence (as `hcm-generate --only` makes a part of it)."""
    shutil.copytree(gt, out)
    shutil.rmtree(out / name)
    index = json.loads((out / "index.json").read_text())
    index["sequences"] = [s for s in index["sequences"] if s["name"] != name]
    (out / "index.json").write_text(json.dumps(index))
    return out


def _table(printed: str) -> list[str]:
    return [line for line in printed.splitlines() if line.startswith("| ")]


@pytest.fixture(scope="module")
def first_run(bench, gt, tmp_path_factory):
    """pace.py once on both sequences, with a ledger file."""
    _, pace = bench
    tmp = tmp_path_factory.mktemp("run1")
    args = _args(pace, gt, tmp / "work", tmp / "ledger.json")
    import contextlib
    import io

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        pace.accuracy(args)
    return args, out.getvalue()


def test_pooled_ledger_figures_are_hcm_evals_to_the_digit(bench, gt, first_run):
    from evaluation.evaluate import evaluate

    ledger_mod, pace = bench
    args, _ = first_run
    ledger = ledger_mod.Ledger.open(args.ledger, gt)
    (kp,) = [k for k in ledger.data["methods"] if k.startswith("pace ")]
    (kd,) = [k for k in ledger.data["methods"] if k.startswith("direct ")]
    names = ["seq_00000", "seq_00001"]
    assert ledger_mod.pooled(ledger, kd, "direct", names) == evaluate(args.work / "direct", gt, n_bootstrap=1).overall
    for row in ("stage1", "stage2", "stage3", "stages_2-4", "stage4_no_pcl"):
        assert ledger_mod.pooled(ledger, kp, row, names) == evaluate(args.work / "pace" / row, gt, n_bootstrap=1).overall
    assert ledger_mod.pooled(ledger, kp, "stage4", names) == evaluate(args.work / "pace", gt, n_bootstrap=1).overall
    rec = ledger.record(kp, "seq_00001")
    assert rec["about"]["camera"] == "arc" and rec["about"]["n_frames"] == 40
    assert set(rec["inputs"]["gt"]) == {"camera.npz", "people.npz"} and "tracks.npz" in rec["inputs"]["obs"]


def test_a_machine_without_a_sequence_takes_its_record_and_runs_nothing(bench, gt, first_run, tmp_path, capsys):
    _, pace = bench
    args, printed = first_run
    part = _without(gt, "seq_00001", tmp_path / "part")
    pace.accuracy(_args(pace, part, tmp_path / "work", args.ledger, sequences=3))
    again = capsys.readouterr().out
    assert "pace: 1 of 1 sequences from the ledger, 0 scored from" in again and "0 to run" in again
    assert not list((tmp_path / "work" / "pace").glob("seq_*.npz"))  # nothing was run here
    assert _table(again) == _table(printed)  # the same 2-sequence table, one of them from the ledger
    assert "--n 3 --only 2" in again  # the sequence below --sequences that nobody has


def test_only_perceives_runs_and_pools_just_those_sequences(bench, gt, first_run, tmp_path, capsys):
    ledger_mod, pace = bench
    args, _ = first_run
    work = tmp_path / "work"
    pace.accuracy(_args(pace, gt, work, args.ledger, only=(1,)))
    again = capsys.readouterr().out
    assert sorted(p.name for p in (work / "obs_paper").glob("seq_*")) == ["seq_00001"]  # seq_00000 not perceived
    assert "1 sequences (1 of them on this machine" in again and "0 to run" in again
    ledger = ledger_mod.Ledger.open(args.ledger, gt)
    (kd,) = [k for k in ledger.data["methods"] if k.startswith("direct ")]
    w_mpjpe = ledger_mod.pooled(ledger, kd, "direct", ["seq_00001"])["W-MPJPE"]
    assert f"| HybrIK + SLAM (direct) | {w_mpjpe:.1f} |" in again  # the table pools seq_00001 alone
    assert w_mpjpe != ledger_mod.pooled(ledger, kd, "direct", ["seq_00000", "seq_00001"])["W-MPJPE"]
    pace.say_missing(_args(pace, gt, work, args.ledger, only=(1, 5)), ["seq_00001"])
    assert "1 of the sequences asked for" in capsys.readouterr().out  # seq 5: asked for, made by nobody


def test_records_of_other_ground_truth_are_left_out_of_the_table_and_named(bench, gt, first_run, tmp_path,
                                                                              capsys):
    """The generator's output may change under one dataset config (new draws of a person's look): a
    sequence whose methods' records were made from different ground truth is not pooled, and is named."""
    ledger_mod, pace = bench
    args, printed = first_run
    data = json.loads(Path(args.ledger).read_text())
    (kp,) = [k for k in data["methods"] if k.startswith("pace ")]
    data["methods"][kp]["sequences"]["seq_00000"]["inputs"]["gt"]["people.npz"] = "0" * 64  # another dataset's
    ledger_file = tmp_path / "ledger.json"
    ledger_file.write_text(json.dumps(data))
    pace.accuracy(_args(pace, gt, tmp_path / "nowhere", ledger_file, ledger_only=True))
    out = capsys.readouterr().out
    assert "1 sequences left out: direct, pace have records of them made from different ground truth (00000" in out
    assert "--only 0`" in out and "1 sequences (0 of them on this machine" in out
    ledger = ledger_mod.Ledger.open(ledger_file, gt)
    (kd,) = [k for k in ledger.data["methods"] if k.startswith("direct ")]
    assert pace.scored_names(ledger, [kd, kp], None) == ["seq_00001"]
    w_mpjpe = ledger_mod.pooled(ledger, kd, "direct", ["seq_00001"])["W-MPJPE"]
    assert f"| HybrIK + SLAM (direct) | {w_mpjpe:.1f} |" in out and _table(out) != _table(printed)
    # run here, on this machine's sequences, the stale record is made again and the table is whole
    pace.accuracy(_args(pace, gt, first_run[0].work, ledger_file))
    out = capsys.readouterr().out
    assert "pace on seq_00000: its record was made from other inputs; running it again" in out
    assert "left out" not in out and _table(out) == _table(printed)


def test_ledger_only_prints_the_table_and_runs_nothing(bench, gt, first_run, tmp_path, capsys):
    _, pace = bench
    args, printed = first_run
    before = Path(args.ledger).read_bytes()
    pace.accuracy(_args(pace, gt, tmp_path / "nowhere", args.ledger, ledger_only=True))
    again = capsys.readouterr().out
    assert _table(again) == _table(printed) and not (tmp_path / "nowhere").exists()
    assert Path(args.ledger).read_bytes() == before  # a print, not a write


def test_observations_of_another_seed_in_the_work_folder_are_made_again(bench, gt, first_run, tmp_path, capsys):
    """Observations left in WORK/obs_NOISE by another seed (or noise, code, ground truth) are not scored as
    these: they are perceived again, and the records they would have spoiled stand."""
    from baselines.perception.perceive import perceive_dataset

    ledger_mod, pace = bench
    args, printed = first_run
    ledger_file = tmp_path / "ledger.json"
    shutil.copy(args.ledger, ledger_file)
    work = tmp_path / "work"
    perceive_dataset(gt, work / "obs_paper", noise="paper", seed=7, sequences=["seq_00000"])  # other detections
    pace.accuracy(_args(pace, gt, work, ledger_file))
    out = capsys.readouterr().out
    assert "obs_paper: 1 sequences' observations were made from other ground truth, seed" in out
    assert "pace: 2 of 2 sequences from the ledger" in out and "running it again" not in out
    assert _table(out) == _table(printed)
    for f in ("tracks.npz", "slam.npz"):
        assert ((work / "obs_paper" / "seq_00000" / f).read_bytes()
                == (args.work / "obs_paper" / "seq_00000" / f).read_bytes())
    assert ledger_file.read_text() == Path(args.ledger).read_text()  # nothing rescored or rerun
    stamp = work / "obs_paper" / ".made_from" / "seq_00001.json"  # a stamp of another seed
    stamp.write_text(json.dumps({**json.loads(stamp.read_text()), "seed": 99}))
    pace.accuracy(_args(pace, gt, work, ledger_file))
    assert "obs_paper: 1 sequences' observations were made from other ground truth, seed" in capsys.readouterr().out
    assert json.loads(stamp.read_text())["seed"] == 0


def _entry(sha: str, files: dict[str, str]) -> dict:
    return {"method": "direct", "options": {}, "noise": "paper", "seed": 0,
            "code": {"sha256": sha, "files": files, "packages": {"torch": "2.13.0"}}}


def test_other_code_supersedes_the_records_and_names_the_changed_files(bench, gt, tmp_path):
    ledger_mod, _ = bench
    path = tmp_path / "l.json"
    a = ledger_mod.Ledger.open(path, gt)
    assert a.use("k", _entry("1", {"x.py": "a", "y.py": "b"})) == []
    a.put("k", "seq_00000", {"inputs": {}, "rows": {}})
    b = ledger_mod.Ledger.open(path, gt)  # a second writer: it must not lose the first one's record
    b.put("k", "seq_00001", {"inputs": {}, "rows": {}})
    assert ledger_mod.Ledger.open(path, gt).names("k") == ["seq_00000", "seq_00001"]
    assert b.use("k", _entry("1", {"x.py": "a", "y.py": "b"})) == [] and b.names("k") == ["seq_00000", "seq_00001"]
    # Read only (--ledger-only): the other code's records do not count, and the file stays as it was.
    before = path.read_bytes()
    viewer = ledger_mod.Ledger.open(path, gt, read_only=True)
    assert viewer.use("k", _entry("2", {"x.py": "a", "y.py": "c"})) == ["y.py"] and viewer.names("k") == []
    assert path.read_bytes() == before
    assert b.use("k", _entry("2", {"x.py": "a", "y.py": "c"})) == ["y.py"]
    after = ledger_mod.Ledger.open(path, gt)
    assert after.names("k") == []
    # Not lost: the records of the earlier code, whole, under its fingerprint.
    (old,) = after.data["superseded"]
    assert old["key"] == "k" and old["code"]["sha256"] == "1" and sorted(old["sequences"]) == ["seq_00000", "seq_00001"]


def test_a_ledger_of_another_dataset_or_a_broken_one_is_refused(bench, gt, tmp_path):
    ledger_mod, _ = bench
    path = tmp_path / "l.json"
    ledger_mod.Ledger.open(path, gt).use("k", _entry("1", {}))
    data = json.loads(path.read_text())
    data["dataset"]["config"] = {"n_sequences": 99}
    path.write_text(json.dumps(data))
    with pytest.raises(FormatError, match=r"l\.json.*'dataset'.*another dataset"):
        ledger_mod.Ledger.open(path, gt)
    path.write_text("{")
    with pytest.raises(FormatError, match=r"l\.json.*valid JSON"):
        ledger_mod.Ledger.open(path, gt)


def test_predictions_of_other_options_in_the_work_folder_are_set_aside(bench, gt, tmp_path):
    ledger_mod, pace = bench
    local, sub = pace.perceived(gt, tmp_path, noise="paper", seed=0, sequences=None)
    ledger = ledger_mod.Ledger.open(None, gt)
    (tmp_path / "direct").mkdir()
    (tmp_path / "direct" / "seq_00000.npz").write_bytes(b"made by something else")
    (tmp_path / "direct" / ".ledger.json").write_text('{"key": "other", "code": "x"}')
    key = ledger_mod.run_scored(ledger, "direct", None, row_folders={"direct": tmp_path / "direct"}, names=local,
                                dataset=gt, obs=sub, work=tmp_path, noise="paper", seed=0, workers=1)
    (aside,) = tmp_path.glob("direct.other-*")
    assert (aside / "seq_00000.npz").read_bytes() == b"made by something else"
    assert ledger.names(key) == local and (tmp_path / "direct" / "seq_00000.npz").stat().st_size > 100


def test_the_code_fingerprint_covers_the_method_the_prior_and_the_evaluator_only(bench):
    ledger_mod, _ = bench
    fp = ledger_mod.code_fingerprint("pace")
    files = set(fp["files"])
    assert {"baselines/pace/losses.py", "baselines/pace/method.py", "evaluation/evaluate.py",
            "evaluation/metrics.py", "baselines/perception/slam_sim.py"} <= files
    assert any(f.startswith("baselines/prior/weights/") for f in files)
    # loaded when PACE runs, not when it is imported
    assert {"hcm/body/anny_backend.py", "baselines/prior/translation.py"} <= files
    assert not any(f.startswith(("generator/", ".venv", "tests/", "baselines/glamr", "evaluation/leaderboard"))
                   for f in files)
    assert fp["packages"]["torch"] and len(fp["sha256"]) == 64
    assert ledger_mod.code_fingerprint("pace") == fp  # the same tree, the same fingerprint
