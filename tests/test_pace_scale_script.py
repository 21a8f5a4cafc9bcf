"""``benchmarks/pace_scale.py`` (docs/pace.md, "Where the scale goes"): the true scale it compares with."""

from __future__ import annotations

import numpy as np
from benchmark_scripts import load_benchmark
from scipy.spatial.transform import Rotation


def _script():
    return load_benchmark("pace_scale")


def test_true_scale_undoes_a_similarity_and_is_none_without_motion():
    script = _script()
    rng = np.random.default_rng(0)
    slam = np.cumsum(rng.normal(0, 0.1, (50, 3)), axis=0)
    R = Rotation.from_rotvec([0.3, -0.2, 1.0]).as_matrix()
    true = 4.2 * slam @ R.T + np.array([1.0, 2.0, 0.5])
    assert abs(script.true_scale(slam, true) - 4.2) < 1e-9
    assert script.true_scale(slam, np.zeros((50, 3))) is None
