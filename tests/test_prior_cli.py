"""``hcm-train-prior``: --evaluate output format, bad input exits 2 with one line, Ctrl-C exits 130, a tiny run."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from baselines.prior import cli
from baselines.prior import train as T
from baselines.prior.data import builtin_motions
from hcm.motion.core import save_motion


@pytest.fixture(scope="module")
def test_clip(tmp_path_factory) -> Path:
    (motion,) = builtin_motions(1, seed=7, n_frames=150, split="test")
    path = tmp_path_factory.mktemp("clips") / "clip.npz"
    save_motion(path, motion)
    return path


def _run(argv, capsys) -> tuple[int, str, str]:
    try:
        rc = cli.main([str(a) for a in argv])
    except SystemExit as e:  # argparse's own errors
        rc = e.code
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_evaluate_prints_rows_and_the_mean_line_last(test_clip, capsys):
    rc, out, err = _run(["--evaluate", test_clip, test_clip, "--fit-steps", "3"], capsys)
    assert rc == 0, err
    lines = out.strip().splitlines()
    assert len(lines) == 4  # header, two rows, the mean
    assert re.fullmatch(r"mean roundtrip_mm \d+\.\d fit_mm \d+\.\d", lines[-1]), lines[-1]
    row = lines[1].split()
    assert row[0] == str(test_clip) and row[1] == "150"
    rt, fit = float(row[2]), float(row[3])
    # Measured with the shipped weights of issue 13 (CPU): round trip 5.9 mm, fit 5.5 mm (3 Adam steps from
    # mu gain 0.4 mm; the weights before gained 1.0 mm from 8.0). Bounds: the round trip within ±1 mm, and the
    # fit at least 0.2 mm better than it (the print rounds to 0.1 mm).
    assert 4.9 < rt < 6.9 and 4.5 < fit <= rt - 0.2, (rt, fit)


@pytest.mark.parametrize("argv, needle", [
    (["--evaluate", "/nonexistent/clip.npz"], "no such file"),
    (["--size", "xl", "--out", "x.pt"], "size"),
    (["--clips", "4"], "--out"),
    (["--motions", "builtin,/nonexistent/folder", "--out", "x.pt"], "neither"),
    (["--epochs", "zero", "--out", "x.pt"], "epochs"),
    (["--out", "x.txt", "--clips", "0", "--motions", "builtin"], "x.txt"),
    # Reliability table: a folder as --out, or a NaN log-variance, started training (it failed, or ran, after).
    (["--out", ".", "--clips", "0"], ".: expected a file for the .pt weights (--out), got an existing folder"),
    (["--logvar-init", "nan", "--out", "x.pt"], "logvar_init"),
    (["--clips", "0", "--out", "x.pt"], "--motions 'builtin' with --clips 0: expected at least one 128-frame window"),
])
def test_bad_input_exits_2_with_one_line(argv, needle, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(T, "CACHE_DIR", tmp_path / "cache")
    rc, out, err = _run(argv, capsys)
    assert rc == 2
    assert len(err.strip().splitlines()) == 1 and needle in err, err


def test_bad_weights_and_bad_motion_file_exit_2(test_clip, tmp_path, capsys):
    bad = tmp_path / "w.pt"
    bad.write_bytes(b"\x00" * 100)
    rc, _, err = _run(["--evaluate", test_clip, "--weights", bad], capsys)
    assert rc == 2 and "w.pt" in err and len(err.strip().splitlines()) == 1
    junk = tmp_path / "junk.npz"
    junk.write_text("no npz")
    rc, _, err = _run(["--evaluate", junk], capsys)
    assert rc == 2 and "junk.npz" in err


def test_a_clip_shorter_than_the_window_is_evaluated_on_its_frames(tmp_path, capsys):
    """A 40-frame clip (issue 13: two seconds of a person is a normal case) is one padded window; a clip of
    one frame is refused by its file's name (reliability table: not by the motion's id)."""
    (motion,) = builtin_motions(1, seed=7, n_frames=40, split="test")
    save_motion(tmp_path / "short.npz", motion)
    rc, out, _ = _run(["--evaluate", tmp_path / "short.npz", "--fit-steps", "2"], capsys)
    row = next(line for line in out.splitlines() if "short.npz" in line).split()
    assert rc == 0 and row[1] == "40" and 0.0 < float(row[2]) < 100.0
    one = builtin_motions(1, seed=7, n_frames=2, split="test")[0]
    one = type(one)(id=one.id, source=one.source, fps=30.0, split=one.split, global_orient=one.global_orient[:1],
                    body_pose=one.body_pose[:1], transl=one.transl[:1], contacts=one.contacts[:1])
    save_motion(tmp_path / "one.npz", one)
    rc, _, err = _run(["--evaluate", tmp_path / "one.npz"], capsys)
    assert rc == 2 and err.strip() == (f"hcm-train-prior: {tmp_path / 'one.npz'}: expected a motion of at least 2 "
                                       "frames at 30 fps, got 1")


def test_sigterm_ends_the_run_as_ctrl_c_does(monkeypatch, tmp_path, capsys):
    """kill (SIGTERM) reaches train_prior as a KeyboardInterrupt (which writes the checkpoint), exits 130,
    and the previous SIGTERM handler is back afterwards."""
    import os
    import signal
    import time

    def killed(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(10)  # the handler raises here
        raise AssertionError("SIGTERM did not interrupt the run")

    def harmless(signum, frame):  # without the CLI's handler the test fails on the AssertionError, not by dying
        pass

    original = signal.signal(signal.SIGTERM, harmless)
    try:
        monkeypatch.setattr(T, "train_prior", killed)
        rc, _, err = _run(["--out", tmp_path / "p.pt", "--threads", "1"], capsys)
        assert rc == 130 and "checkpoint" in err
        assert signal.getsignal(signal.SIGTERM) is harmless
    finally:
        signal.signal(signal.SIGTERM, original)


def test_ctrl_c_exits_130(monkeypatch, tmp_path, capsys):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(T, "train_prior", interrupted)
    rc, _, err = _run(["--out", tmp_path / "p.pt", "--threads", "1"], capsys)
    assert rc == 130 and "checkpoint" in err


def test_tiny_training_run_through_the_cli(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(T, "CACHE_DIR", tmp_path / "cache")
    monkeypatch.setattr(T, "TrainConfig", _small_translation(T.TrainConfig))
    out = tmp_path / "p.pt"
    rc, stdout, err = _run(["--clips", "1", "--size", "t", "--epochs", "1", "--batch", "4", "--out", out,
                            "--threads", "1"], capsys)
    assert rc == 0, err
    assert out.is_file() and out.with_suffix(".json").is_file() and "written" in stdout
    from baselines.prior.api import MotionPrior

    prior = MotionPrior.load(out)
    assert prior.config["clips"] == 1 and prior.config["size"] == "t"


def _small_translation(cls):
    """TrainConfig with a tiny translation network by default (the CLI keeps A's recommended size)."""
    from dataclasses import dataclass

    @dataclass(frozen=True)
    class Small(cls):
        trans_channels: int = 16
        trans_layers: int = 1

    return Small
