"""``benchmarks/translation_bodies.py`` (docs/prior.md, "Bodies of another size"): its pieces on hand cases,
and the procedural clips it plans on another body."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from benchmark_scripts import load_benchmark


@pytest.fixture(scope="module")
def script():
    return load_benchmark("translation_bodies")


def test_root_drift_by_hand():
    from baselines.prior.translation import root_drift

    # Two windows of 3 frames: one walks 1 m along x (0.5 m a frame), one stands (left out at 0.5 m).
    transl = torch.zeros(2, 3, 3)
    transl[0, :, 0] = torch.tensor([0.0, 0.5, 1.0])
    pred = transl[..., :2].clone()
    pred[0, :, 0] = torch.tensor([0.0, 0.6, 1.2])                  # walks 1.2 m: 0.2 m off at the end
    share, ratio = root_drift(pred, transl, min_walk=0.5)
    assert len(share) == 1 and float(share[0]) == pytest.approx(0.2) and float(ratio[0]) == pytest.approx(1.2)


def test_a_body_of_the_asked_stature_and_its_own_steps(script):
    from baselines.prior.data import builtin_motions
    from hcm.body import get_body_model
    from hcm.motion.procedural import skeleton

    phen = script.body_of_stature(1.6)
    rest = np.asarray(get_body_model("anny").rest_joints(phen)).reshape(24, 3)
    assert skeleton(rest).stature == pytest.approx(1.6, abs=1e-3)
    tall = np.asarray(get_body_model("anny").rest_joints(script.body_of_stature(1.9))).reshape(24, 3)
    a = builtin_motions(2, seed=0, n_frames=60, split="test", rest_joints=rest)
    b = builtin_motions(2, seed=0, n_frames=60, split="test", rest_joints=tall)
    same = lambda m: m.id.split("-skel")[0]  # noqa: E731  (the id names the parameters, then the skeleton)
    assert [same(m) for m in a] == [same(m) for m in b] and a[0].id != b[0].id  # the same clips, each body
    walk = lambda m: float(np.linalg.norm(np.diff(m.transl[:, :2], axis=0), axis=1).sum())  # noqa: E731
    # The same speed (a parameter of the clip), so the same distance, in fewer and longer steps: the
    # gait model's cadence falls with the stature, so the poses differ.
    assert walk(b[0]) == pytest.approx(walk(a[0]), abs=0.02)
    assert not np.allclose(a[0].body_pose, b[0].body_pose, atol=1e-3)
    with pytest.raises(SystemExit, match="outside Anny's adult range"):
        script.body_of_stature(3.5)
