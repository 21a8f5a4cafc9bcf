"""``benchmarks/calibrate_perception.py``: the SLAM rotation drift it prints (docs/perception.md)."""

from __future__ import annotations

import numpy as np
import pytest
from benchmark_scripts import load_benchmark
from scipy.spatial.transform import Rotation


def _script():
    return load_benchmark("calibrate_perception")


def test_rotation_drift_is_the_error_of_rotations_relative_to_the_first_frame():
    drift_of = _script().rotation_drift
    rng = np.random.default_rng(0)
    T = 40
    R_true = Rotation.from_rotvec(np.cumsum(rng.normal(0, 0.05, (T, 3)), axis=0)).as_matrix()
    world = Rotation.from_rotvec([0.4, -1.0, 2.0]).as_matrix()               # another world frame: no drift
    assert np.allclose(drift_of(world @ R_true, R_true), 0.0, atol=1e-6)
    # A turn of the world that grows to 5 degrees about z over the sequence, in the SLAM's own frame.
    grow = Rotation.from_rotvec(np.outer(np.linspace(0, np.radians(5), T), [0, 0, 1])).as_matrix()
    drift = drift_of(world @ grow @ R_true, R_true)
    assert drift[0] == pytest.approx(0.0, abs=1e-6) and drift[-1] == pytest.approx(5.0, abs=1e-6)
    assert np.all(np.diff(drift) > 0)
    registered = np.ones(T, bool)
    registered[:3] = False                                                    # measured from frame 3 on
    part = drift_of(world @ grow @ R_true, R_true, registered)
    assert len(part) == T - 3 and part[0] == pytest.approx(0.0, abs=1e-6)
    assert part[-1] == pytest.approx(5.0 * (T - 4) / (T - 1), abs=1e-6)


def test_colmap_observations_outlive_a_change_of_the_simulated_slam_only():
    from dataclasses import replace

    from baselines.perception.noise import PRESETS

    used = _script()._used_params
    old = replace(PRESETS["paper"], slam_rot_step=0.0012).to_dict()
    new = PRESETS["paper"].to_dict()
    assert used(old, "colmap") == used(new, "colmap") and "slam_rot_step" not in used(new, "colmap")
    assert used(old, "simulated") != used(new, "simulated")
    people = replace(PRESETS["paper"], depth_rel=0.2).to_dict()                # the people's noise counts
    assert used(people, "colmap") != used(new, "colmap")
