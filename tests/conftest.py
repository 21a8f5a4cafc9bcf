"""Shared fixtures: tiny datasets in the real format, made by hcm.fixtures (never the generator)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hcm.fixtures import make_dataset, make_prediction, write_predictions

SHARED_CMU = Path(__file__).resolve().parents[2] / "shared" / "data" / "cmu"


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture
def tiny_dataset(tmp_path: Path) -> tuple[Path, list]:
    """Three 30-frame sequences (arc, static, arc camera) with two people each."""
    seqs = make_dataset(tmp_path / "gt", np.random.default_rng(7), n_sequences=3, n_frames=30, n_people=2)
    return tmp_path / "gt", seqs


@pytest.fixture
def noisy_predictions(tmp_path: Path, tiny_dataset) -> Path:
    _, seqs = tiny_dataset
    rng = np.random.default_rng(8)
    write_predictions(tmp_path / "pred", [make_prediction(s, rng, joint_noise=0.02, camera_noise=0.01) for s in seqs])
    return tmp_path / "pred"


@pytest.fixture(scope="module")
def tiny_obs(tmp_path_factory):
    """``ROOT/gt`` and ``ROOT/obs``: one 80-frame arc-camera sequence, two people (Anny on the fixture
    motion), perceived with ``low`` noise; the optimisers' tests (PACE, GLAMR-style, SLAHMR-style) share
    it, one copy per test module (some move its ``gt`` away and back)."""
    from test_baseline_direct import make_anny_dataset

    from baselines.perception.perceive import perceive_dataset

    root = tmp_path_factory.mktemp("optimisers")
    make_anny_dataset(root / "gt", np.random.default_rng(3), n_sequences=1, n_frames=80, n_people=2,
                      heuristics=("arc",))
    perceive_dataset(root / "gt", root / "obs", noise="low", seed=0)
    return root
