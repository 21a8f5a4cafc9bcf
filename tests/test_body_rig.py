"""hcm.body.rig: Anny's rig skins to Anny's own vertices, and the pure pose functions."""

from __future__ import annotations

import numpy as np
import pytest

from hcm.body import get_body_model, sample_phenotype
from hcm.body.rig import BodyRig, local_poses, skin_vertices, skinning_transforms


@pytest.fixture(scope="module")
def posed():
    body = get_body_model("anny")
    rng = np.random.default_rng(3)
    phenotype = sample_phenotype(rng)
    T = 4
    go, bp = rng.normal(size=(T, 3)) * 0.6, rng.normal(size=(T, 23, 3)) * 0.3
    transl = rng.normal(size=(T, 3)) + [12.0, -30.0, 0.5]
    return body, phenotype, body.forward(phenotype, go, bp, transl)


def test_anny_rig_skins_to_anny_vertices(posed):
    body, phenotype, out = posed
    rig = body.rig(phenotype)
    J = len(rig.bone_names)
    assert out.bone_poses.shape == (4, J, 4, 4) and rig.skin_indices.shape == (body.num_vertices, 9)
    np.testing.assert_allclose(rig.skin_weights.sum(1), 1.0, atol=1e-6)
    assert np.abs(skin_vertices(rig, out.bone_poses) - out.vertices).max() < 1e-9
    # The rest mesh is the rig in its bind pose: identity skinning transforms.
    assert np.abs(skin_vertices(rig, rig.bind_poses) - rig.rest_vertices).max() < 1e-12
    np.testing.assert_allclose(skinning_transforms(rig, rig.bind_poses), np.broadcast_to(np.eye(4), (J, 4, 4)),
                               atol=1e-12)
    # Another shape, another rig: the rig is the phenotype's, not a template's.
    other = body.rig(np.clip(phenotype + 0.2, 0, 1))
    assert np.abs(other.rest_vertices - rig.rest_vertices).max() > 1e-3


def test_local_poses_compose_back_to_world(posed):
    body, phenotype, out = posed
    rig = body.rig(phenotype)
    local = local_poses(out.bone_poses, rig.bone_parents)
    world = np.empty_like(local)
    for j, parent in enumerate(rig.bone_parents):
        world[:, j] = local[:, j] if parent < 0 else world[:, parent] @ local[:, j]
    assert np.abs(world - out.bone_poses).max() < 1e-9
    np.testing.assert_array_equal(local[:, 0], out.bone_poses[:, 0])


def test_rig_validates_its_arrays(posed):
    body, phenotype, _ = posed
    rig = body.rig(phenotype)
    fields = dict(bone_names=rig.bone_names, bone_parents=rig.bone_parents, bind_poses=rig.bind_poses,
                  rest_vertices=rig.rest_vertices, skin_indices=rig.skin_indices, skin_weights=rig.skin_weights,
                  faces=rig.faces)
    with pytest.raises(ValueError, match="bind_poses"):
        BodyRig(**fields | {"bind_poses": rig.bind_poses[1:]})
    swapped = rig.bone_parents.copy()
    swapped[1] = 5  # a parent after its child
    with pytest.raises(ValueError, match="bone_parents"):
        BodyRig(**fields | {"bone_parents": swapped})
    with pytest.raises(Exception, match="phenotype"):
        body.rig(np.full((2, 6), 0.5))


def test_invert_poses_rigid_and_general():
    from scipy.spatial.transform import Rotation

    from hcm.body.rig import invert_poses

    rng = np.random.default_rng(1)
    M = np.tile(np.eye(4), (5, 1, 1))
    M[:, :3, :3] = Rotation.random(5, random_state=1).as_matrix()
    M[:, :3, 3] = rng.normal(size=(5, 3))
    np.testing.assert_allclose(invert_poses(M) @ M, np.broadcast_to(np.eye(4), M.shape), atol=1e-12)
    sheared = M.copy()
    sheared[:, 0, 1] += 0.3  # not rigid: the general inverse
    np.testing.assert_allclose(invert_poses(sheared) @ sheared, np.broadcast_to(np.eye(4), M.shape), atol=1e-12)
