"""The method runner and ``hcm-baseline``: the registry, the files written, skipping and --force,
workers, bad input, interruption (Ctrl-C / SIGTERM), and ``hcm-eval PRED`` from the run record."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import baselines.runner as runner
from baselines.baseline_cli import main as baseline_main
from baselines.perception.perceive import perceive_dataset
from baselines.runner import METHODS_ENV, Method, RunInterrupted, get_method, run_method
from evaluation.cli import main as eval_main
from hcm.errors import FormatError, HCMInputError
from hcm.fixtures import make_dataset
from hcm.io import atomic
from hcm.io.predictions import read_prediction
from hcm.io.validate import load_npz

TESTS = Path(__file__).resolve().parent
SEQS = ["seq_00000", "seq_00001", "seq_00002"]


@pytest.fixture(scope="module")
def perceived(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("runner")
    make_dataset(root / "gt", np.random.default_rng(21), n_sequences=3, n_frames=20, n_people=2, width=160, height=90)
    perceive_dataset(root / "gt", root / "obs", noise="paper", seed=2)
    return root


@pytest.fixture
def obs(perceived, tmp_path) -> Path:
    """A copy of the observations this test may damage."""
    shutil.copytree(perceived / "obs", tmp_path / "obs")
    return tmp_path / "obs"


@pytest.fixture
def sleepy(monkeypatch) -> Method:
    monkeypatch.setitem(runner.METHODS, "sleepy", "runner_test_methods:SLEEPY")
    return get_method("sleepy")


def _bytes(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*.npz"))}


def test_registry_is_lazy_and_names_every_bundled_method(monkeypatch):
    assert runner.METHODS["direct"] == "baselines.direct:METHOD"
    assert runner.METHODS["pace"] == "baselines.pace.method:METHOD"
    assert runner.METHODS["glamr"] == "baselines.glamr.method:METHOD"
    assert runner.METHODS["slahmr"] == "baselines.slahmr.method:METHOD"
    for name in runner.METHODS:
        assert get_method(name).name == name
    with pytest.raises(HCMInputError, match="unknown method 'nope'; registered: direct, glamr, pace, slahmr"):
        get_method("nope")
    monkeypatch.setenv(METHODS_ENV, "sleepy=runner_test_methods:SLEEPY, plain=runner_test_methods:PLAIN")
    assert get_method("sleepy").name == "sleepy" and get_method("plain").name == "plain"
    monkeypatch.setenv(METHODS_ENV, "sleepy")
    with pytest.raises(HCMInputError, match=f"\\${METHODS_ENV}: expected NAME=module:ATTRIBUTE"):
        runner.registry()


def test_a_broken_method_fails_alone(monkeypatch, obs, tmp_path, capsys):
    monkeypatch.setitem(runner.METHODS, "broken", "no_such_module_here:METHOD")
    monkeypatch.setitem(runner.METHODS, "notamethod", "baselines.direct:direct_sequence")
    with pytest.raises(SystemExit):
        baseline_main(["--help"])
    out = capsys.readouterr().out
    assert "direct" in out and "pace" in out and "broken" in out and "unavailable" in out
    assert baseline_main(["broken", "--obs", str(obs), "--out", str(tmp_path / "p")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["hcm-baseline: method 'broken' is unavailable: ModuleNotFoundError: "
                   "No module named 'no_such_module_here'"]
    assert baseline_main(["notamethod", "--obs", str(obs), "--out", str(tmp_path / "p")]) == 2
    assert "is a function, not a baselines.runner.Method" in capsys.readouterr().err
    # The other methods still run.
    assert baseline_main(["direct", "--obs", str(obs), "--out", str(tmp_path / "p")]) == 0


def test_writes_predictions_variants_logs_and_records(sleepy, perceived, obs, tmp_path):
    out = tmp_path / "pred"
    done = run_method(sleepy, obs, out, options=sleepy.options_from_args(_namespace()), seed=7, progress=False)
    assert done == SEQS
    assert sorted(p.name for p in out.iterdir()) == ["logs", "method.json", *[f"{n}.npz" for n in SEQS], "stage1"]
    assert sorted(p.name for p in (out / "stage1").iterdir()) == ["method.json", *[f"{n}.npz" for n in SEQS]]
    for n in SEQS:
        assert read_prediction(out / f"{n}.npz").has_camera
        assert not read_prediction(out / "stage1" / f"{n}.npz").has_camera
    log = json.loads((out / "logs" / "seq_00000.json").read_text())
    assert log["loss"] is None  # NaN is not JSON: null
    assert log["seed"] == 7 and log["device"] == "cpu" and log["threads"] == max(1, os.cpu_count())
    assert log["image_size"] == [160, 90] and log["fx0"] > 0
    record = json.loads((out / "method.json").read_text())
    assert record["method"] == "sleepy" and record["options"] == {"sleep_on": None, "seconds": 0.0}
    assert record["seed"] == 7 and record["device"] == "cpu" and record["workers"] == 1
    assert record["observations"] == str(obs.resolve()) and record["dataset"] == str((perceived / "gt").resolve())
    assert record["sequences"] == SEQS and record["hcm_bench_version"] and "variant" not in record
    stage = json.loads((out / "stage1" / "method.json").read_text())
    assert stage == {**record, "variant": "stage1"}


def _namespace(**kw):
    import argparse

    return argparse.Namespace(**{"sleep_on": None, "seconds": 0.0, **kw})


def test_rerun_skips_and_force_rewrites(sleepy, obs, tmp_path, capsys):
    out = tmp_path / "pred"
    opts = sleepy.options_from_args(_namespace())
    run_method(sleepy, obs, out, options=opts, progress=False)
    inodes = {n: (out / f"{n}.npz").stat().st_ino for n in SEQS}
    (out / "seq_00001.npz").unlink()
    capsys.readouterr()
    assert run_method(sleepy, obs, out, options=opts, progress=False) == ["seq_00001"]
    assert "2 of 3 sequences already in" in capsys.readouterr().out
    assert all((out / f"{n}.npz").stat().st_ino == inodes[n] for n in ("seq_00000", "seq_00002"))
    before = _bytes(out)
    assert run_method(sleepy, obs, out, options=opts, progress=False, force=True) == SEQS
    assert all((out / f"{n}.npz").stat().st_ino != inodes[n] for n in ("seq_00000", "seq_00002"))
    assert _bytes(out) == before
    # Going on with other options would mix two runs in one folder: refused, --force allowed.
    other = sleepy.options_from_args(_namespace(seconds=0.5))
    with pytest.raises(FormatError, match=r"method.json: key 'options': expected .*--force"):
        run_method(sleepy, obs, out, options=other, progress=False)
    with pytest.raises(FormatError, match=r"method.json: key 'seed'"):
        run_method(sleepy, obs, out, options=opts, progress=False, seed=1)
    assert run_method(sleepy, obs, out, options=other, progress=False, force=True) == SEQS
    assert json.loads((out / "method.json").read_text())["options"]["seconds"] == 0.5


def test_sequences_runs_only_those_and_refuses_an_unknown_name(sleepy, obs, tmp_path):
    out = tmp_path / "pred"
    opts = sleepy.options_from_args(_namespace())
    assert run_method(sleepy, obs, out, options=opts, progress=False, sequences=["seq_00001"]) == ["seq_00001"]
    assert sorted(p.name for p in out.glob("*.npz")) == ["seq_00001.npz"]
    assert json.loads((out / "method.json").read_text())["sequences"] == ["seq_00001"]
    # A later call with more names adds to the same folder; the one already there is skipped.
    assert run_method(sleepy, obs, out, options=opts, progress=False, sequences=["seq_00002", "seq_00001"]) \
        == ["seq_00002"]
    assert json.loads((out / "method.json").read_text())["sequences"] == ["seq_00001", "seq_00002"]
    with pytest.raises(HCMInputError, match=r"obs: no observations of sequence 'seq_00009'; it has seq_00000, "):
        run_method(sleepy, obs, out, options=opts, progress=False, sequences=["seq_00001", "seq_00009"])


def test_workers_give_the_same_bytes_and_real_errors(sleepy, obs, tmp_path, capsys):
    opts = sleepy.options_from_args(_namespace())
    run_method(sleepy, obs, tmp_path / "one", options=opts, progress=False)
    run_method(sleepy, obs, tmp_path / "two", options=opts, workers=2, progress=False)
    assert _bytes(tmp_path / "one") == _bytes(tmp_path / "two") and len(_bytes(tmp_path / "one")) == 6
    logs = json.loads((tmp_path / "two" / "logs" / "seq_00000.json").read_text())
    assert logs["threads"] == max(1, os.cpu_count() // 2)
    # A bad observation file inside a worker: the user gets its FormatError, one line, exit 2.
    path = obs / "seq_00001" / "intrinsics.npz"
    data = dict(load_npz(path))
    data["K"] = np.where(np.arange(len(data["K"]))[:, None, None] == 3, np.inf, data["K"])
    atomic.write_npz(path, data)
    capsys.readouterr()
    rc = baseline_main(["sleepy", "--obs", str(obs), "--out", str(tmp_path / "bad"), "--workers", "2"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1, err
    assert err[0] == f"hcm-baseline: {path}: key 'K': expected finite values, got 9 NaN/inf entries"
    assert not (tmp_path / "bad" / "seq_00001.npz").exists()


def _one_line_exit_2(argv, capsys, *needles):
    capsys.readouterr()
    rc = baseline_main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1, err
    assert "Traceback" not in err[0] and err[0].startswith("hcm-baseline: ")
    for needle in needles:
        assert needle in err[0], (needle, err[0])


def test_bad_input_exits_2_with_one_line(sleepy, obs, tmp_path, capsys):
    out = str(tmp_path / "pred")  # the direct runs below stop at a bad sequence; the good ones before it stay
    _one_line_exit_2(["direct", "--obs", str(tmp_path / "nope"), "--out", out], capsys,
                     "nope: expected an observations folder", "no such folder")
    (tmp_path / "empty").mkdir()
    _one_line_exit_2(["direct", "--obs", str(tmp_path / "empty"), "--out", out], capsys,
                     "empty: expected seq_XXXXX/ observation folders, got none")
    (tmp_path / "file").write_text("x")
    _one_line_exit_2(["direct", "--obs", str(obs), "--out", str(tmp_path / "file")], capsys,
                     "file: expected a folder for the predictions (--out), got an existing file")
    _one_line_exit_2(["direct", "--obs", str(obs), "--out", out, "--workers", "0"], capsys, "--workers")
    _one_line_exit_2(["sleepy", "--obs", str(obs), "--out", out, "--seconds", "-1"], capsys, "--seconds")
    import torch

    if not torch.cuda.is_available():
        _one_line_exit_2(["direct", "--obs", str(obs), "--out", out, "--device", "cuda"], capsys,
                         "--device cuda: torch.cuda.is_available() is False")
    (obs / "seq_00002" / "slam.npz").unlink()
    _one_line_exit_2(["direct", "--obs", str(obs), "--out", out], capsys,
                     "seq_00002: no slam.npz: the direct baseline needs the SLAM cameras")
    (obs / "seq_00002" / "intrinsics.npz").unlink()
    _one_line_exit_2(["direct", "--obs", str(obs), "--out", out], capsys,
                     "seq_00002/intrinsics.npz: expected an existing .npz file")
    (obs / "seq_00001" / "meta.json").write_text("{not json")
    _one_line_exit_2(["direct", "--obs", str(obs), "--out", str(tmp_path / "pred2")], capsys,
                     "seq_00001/meta.json: expected valid JSON")
    (obs / "observations.json").write_text('{"format": "other"}')
    _one_line_exit_2(["direct", "--obs", str(obs), "--out", out], capsys,
                     "observations.json: key 'format': expected 'hcm-observations'")


def test_a_seed_out_of_range_or_an_out_under_a_file_exits_2_before_anything(obs, tmp_path, capsys):
    """Reliability table: ``--seed -1`` ran (numpy refuses a negative seed where a method seeds from it),
    ``--seed 10**23`` was torch's overflow traceback, ``--out FILE/pred`` a NotADirectoryError traceback."""
    out = tmp_path / "pred"
    for seed in ("-1", str(10**23)):
        _one_line_exit_2(["direct", "--obs", str(obs), "--out", str(out), "--seed", seed], capsys,
                         f"--seed: expected an integer in [0, 2**64), got {seed}")
    (tmp_path / "file").write_text("x")
    _one_line_exit_2(["direct", "--obs", str(obs), "--out", str(tmp_path / "file" / "pred")], capsys,
                     "file/pred: expected a folder for the predictions (--out), got a path under the file")
    assert not out.exists() and (tmp_path / "file").read_text() == "x"


def test_interrupt_keeps_finished_sequences_and_nothing_of_the_partial_one(sleepy, obs, tmp_path, monkeypatch):
    out = tmp_path / "pred"
    real = runner.write_prediction

    def interrupted(path, pred):  # Ctrl-C after seq_00001's variant was written, before its prediction
        if Path(path) == out / "seq_00001.npz":
            raise KeyboardInterrupt
        real(path, pred)

    monkeypatch.setattr(runner, "write_prediction", interrupted)
    with pytest.raises(RunInterrupted) as info:
        run_method(sleepy, obs, out, options=sleepy.options_from_args(_namespace()), progress=False)
    assert (info.value.done, info.value.total) == (1, 3)
    assert sorted(p.relative_to(out).as_posix() for p in out.rglob("*")) == [
        "logs", "logs/seq_00000.json", "method.json", "seq_00000.npz", "stage1", "stage1/method.json",
        "stage1/seq_00000.npz"]
    assert json.loads((out / "method.json").read_text())["sequences"] == ["seq_00000"]
    monkeypatch.setattr(runner, "write_prediction", real)
    assert run_method(sleepy, obs, out, options=sleepy.options_from_args(_namespace()), progress=False) == \
        ["seq_00001", "seq_00002"]


@pytest.mark.parametrize("workers", [1, 2])
def test_sigterm_keeps_finished_sequences_and_exits_130(perceived, tmp_path, workers):
    out = tmp_path / "pred"
    exe = Path(sys.executable).with_name("hcm-baseline")
    assert exe.exists(), "hcm-baseline is not installed beside the interpreter"
    env = {**os.environ, METHODS_ENV: "sleepy=runner_test_methods:SLEEPY",
           "PYTHONPATH": os.pathsep.join(filter(None, [str(TESTS), os.environ.get("PYTHONPATH")]))}
    proc = subprocess.Popen([str(exe), "sleepy", "--obs", str(perceived / "obs"), "--out", str(out),
                             "--sleep-on", "seq_00001", "--seconds", "120", "--workers", str(workers)],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    expect = ["seq_00000"] if workers == 1 else ["seq_00000", "seq_00002"]
    try:
        deadline = time.monotonic() + 120
        while not all((out / f"{n}.npz").exists() for n in expect):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "the run did not get going"
            time.sleep(0.2)
        time.sleep(0.5)  # it is sleeping in seq_00001 now
        t0 = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert time.monotonic() - t0 < 30  # it did not wait for the sleep to end
    assert proc.returncode == 130, err
    last = err.strip().splitlines()[-1]
    assert last.startswith(f"hcm-baseline: interrupted: {len(expect)} of 3 sequences done in {out}"), err
    assert "Traceback" not in err
    files = sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file())
    assert files == sorted(["method.json", "stage1/method.json", *[f"{n}.npz" for n in expect],
                            *[f"stage1/{n}.npz" for n in expect], *[f"logs/{n}.json" for n in expect]])


def test_hcm_eval_scores_against_the_recorded_dataset(perceived, tmp_path, capsys):
    """perceive → hcm-baseline → hcm-eval PRED: the dataset comes from the records."""
    out = tmp_path / "pred"
    assert baseline_main(["direct", "--obs", str(perceived / "obs"), "--out", str(out)]) == 0
    capsys.readouterr()
    assert eval_main([str(out), "--bootstrap", "10", "--workers", "1"]) == 0
    printed = capsys.readouterr()
    assert f"scoring against {(perceived / 'gt').resolve()}" in printed.err and "**overall**" in printed.out


# -- --scheduler: sequences as tasks of a dask.distributed cluster ------------------------------------------


@pytest.fixture
def cluster():
    """A LocalCluster of two single-threaded worker processes whose scheduler gives up on a task at the
    first worker that dies under it (``allowed-failures`` 0), so a lost worker shows in one run."""
    import dask
    from distributed import Client, LocalCluster

    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        local = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    client = Client(local)
    yield local.scheduler_address, client
    client.close()
    local.close()


def test_a_cluster_gives_the_local_bytes(sleepy, perceived, cluster, tmp_path):
    address, _ = cluster
    for method in (sleepy, get_method("direct")):
        opts = method.options_from_args(_namespace())
        here, there = tmp_path / method.name / "here", tmp_path / method.name / "there"
        run_method(method, perceived / "obs", here, options=opts, progress=False)
        written = run_method(method, perceived / "obs", there, options=opts, progress=False, scheduler=address)
        assert sorted(written) == SEQS
        assert _bytes(here) == _bytes(there) and _bytes(here), method.name
    record = json.loads((tmp_path / "sleepy" / "there" / "method.json").read_text())
    assert record["scheduler"] == address and record["sequences"] == SEQS
    # torch in a task gets the machine's cores over the two task threads that share it
    log = json.loads((tmp_path / "sleepy" / "there" / "logs" / "seq_00000.json").read_text())
    assert log["threads"] == max(1, (os.cpu_count() or 1) // 2)
    # a bad observation file read on a worker: its FormatError comes back as it was raised, nothing of it written
    obs = tmp_path / "obs"
    shutil.copytree(perceived / "obs", obs)
    path = obs / "seq_00001" / "intrinsics.npz"
    data = dict(load_npz(path))
    data["K"] = np.where(np.arange(len(data["K"]))[:, None, None] == 3, np.inf, data["K"])
    atomic.write_npz(path, data)
    with pytest.raises(FormatError, match=r"intrinsics.npz: key 'K': expected finite values, got 9 NaN/inf"):
        run_method(sleepy, obs, tmp_path / "bad", options=sleepy.options_from_args(_namespace()), progress=False,
                   scheduler=address)
    assert not (tmp_path / "bad" / "seq_00001.npz").exists()
    # --device cuda is asked of the cluster's workers (CPU-only here), before anything is written
    with pytest.raises(HCMInputError, match=r"--device cuda: torch.cuda.is_available\(\) is False on 2 worker"):
        run_method(sleepy, obs, tmp_path / "gpu", options=sleepy.options_from_args(_namespace()), progress=False,
                   device="cuda", scheduler=address)
    assert not (tmp_path / "gpu").exists()


def test_a_worker_lost_mid_sequence_costs_that_sequence_and_a_rerun_makes_it(perceived, cluster, tmp_path):
    address, client = cluster
    out = tmp_path / "pred"
    exe = Path(sys.executable).with_name("hcm-baseline")
    env = {**os.environ, METHODS_ENV: "sleepy=runner_test_methods:SLEEPY",
           "PYTHONPATH": os.pathsep.join(filter(None, [str(TESTS), os.environ.get("PYTHONPATH")]))}
    argv = [str(exe), "sleepy", "--obs", str(perceived / "obs"), "--out", str(out), "--sleep-on", "seq_00001",
            "--seconds", "10", "--scheduler", address]
    proc = subprocess.Popen(argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while not all((out / f"{n}.npz").exists() for n in ("seq_00000", "seq_00002")):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "the run did not get going"
            time.sleep(0.1)
        # the other two are done, so the worker still processing is inside seq_00001's sleep: kill it
        busy = [w for w, keys in client.processing().items() if any("seq_00001" in str(k) for k in keys)]
        assert len(busy) == 1, client.processing()
        os.kill(next(iter(client.run(os.getpid, workers=busy).values())), signal.SIGKILL)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 1, err
    assert err.strip().splitlines()[-1] == (f"hcm-baseline: 1 sequence(s) lost with the workers that ran them: "
                                            f"seq_00001; the others are written in {out}; rerun the same "
                                            "command to make them"), err
    assert "Traceback" not in err
    assert sorted(p.name for p in out.glob("*.npz")) == ["seq_00000.npz", "seq_00002.npz"]
    assert not list(out.rglob("*seq_00001*")) and not list(out.rglob("*.tmp"))
    client.wait_for_workers(2, timeout=60)  # the nanny restarts the killed one
    rerun = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    assert "2 of 3 sequences already in" in rerun.stdout
    local = tmp_path / "local"  # the same predictions as a local run (the sleep is no part of them)
    subprocess.run([*argv[:5], str(local), "--sleep-on", "seq_00001", "--seconds", "0"], env=env, check=True,
                   capture_output=True, timeout=300)
    assert _bytes(local) == _bytes(out) and len(_bytes(out)) == 6


def test_scheduler_bad_input_exits_2_before_anything_is_written(sleepy, perceived, tmp_path, capsys):
    out = tmp_path / "pred"
    base = ["sleepy", "--obs", str(perceived / "obs"), "--out", str(out)]
    _one_line_exit_2([*base, "--scheduler", "tcp://127.0.0.1:9"], capsys,
                     "--scheduler: expected the address of a running dask scheduler", "'tcp://127.0.0.1:9'")
    _one_line_exit_2([*base, "--scheduler", "tcp://127.0.0.1:9", "--workers", "2"], capsys,
                     "--workers 2 and --scheduler: give one")
    assert not out.exists()
