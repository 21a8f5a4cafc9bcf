"""``benchmarks/methods.py`` (docs/baselines.md): the paper's order checks and the table's flags."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "methods.py"


@pytest.fixture(scope="module")
def script():
    spec = importlib.util.spec_from_file_location("methods_benchmark", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_order_checks_follow_the_papers_table(script):
    from evaluation.paper import HCM_TABLE, COLUMNS, row_for

    paper = {m: dict(zip(COLUMNS, HCM_TABLE[row_for(m)])) for m in script.METHODS}
    assert [ok for _, ok in script.order_checks(paper)] == ["yes", "yes", "yes"]
    swapped = {**paper, "slahmr": {**paper["slahmr"], "W-MPJPE": 2000.0}}  # SLAHMR now behind direct
    assert [ok for _, ok in script.order_checks(swapped)] == ["NO", "yes", "yes"]
    no_glamr = {m: v for m, v in paper.items() if m != "glamr"}
    assert [ok for _, ok in script.order_checks(no_glamr)] == ["yes", "yes", "not measured"]


def test_unknown_method_is_refused(tmp_path):
    r = subprocess.run([sys.executable, str(SCRIPT), "--methods", "nope"], capture_output=True, text=True)
    assert r.returncode == 2 and "--methods: unknown method 'nope'" in r.stderr


@pytest.mark.parametrize("only", ["3,x", "4-2", ""])
def test_a_malformed_only_is_refused(tmp_path, only):
    r = subprocess.run([sys.executable, str(SCRIPT), str(tmp_path), "--work", str(tmp_path), "--only", only],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "error: --only: expected sequence indices" in r.stderr, r.stderr


def test_the_table_of_chosen_sequences_says_which(tmp_path):
    from hcm.fixtures import make_dataset

    make_dataset(tmp_path / "gt", np.random.default_rng(0), n_sequences=2, n_frames=30, n_people=1, width=320,
                 height=180, heuristics=("arc",))
    r = subprocess.run([sys.executable, str(SCRIPT), str(tmp_path / "gt"), "--work", str(tmp_path / "work"),
                        "--methods", "direct", "--only", "1"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert ": 1 sequences (1 of them on this machine" in r.stdout
    assert "sequences: 00001 (arc, 1 people)" in r.stdout and "| direct |" in r.stdout
    assert not (tmp_path / "work" / "direct" / "seq_00000.npz").exists()  # not chosen, not run
