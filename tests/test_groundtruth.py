"""Ground-truth labels from geometry plus rendered masks/depth (generator/groundtruth.py)."""

from __future__ import annotations

import numpy as np
import pytest

from generator.groundtruth import (
    BODY_THICKNESS, BodyTrack, full_boxes, joint_visibility, mask_box, pixel_of, sequence_ground_truth,
    terrain_contacts,
)
from hcm.io.dataset import CameraTrack


def test_pixel_of_uses_pixel_centres_and_image_bounds():
    W, H = 4, 3
    uv = np.array([[-0.5, -0.5], [-0.51, 0.0], [3.49, 2.49], [3.5, 0.0], [1.49, 1.51], [0.0, 0.0]])
    z = np.array([1.0, 1.0, 1.0, 1.0, 1.0, -1.0])
    rows, cols, inside = pixel_of(uv, z, W, H)
    assert inside.tolist() == [True, False, True, False, True, False]
    assert (rows[inside].tolist(), cols[inside].tolist()) == ([0, 2, 2], [0, 3, 1])


def test_joint_visibility_own_mask_and_depth_rule():
    mask = np.zeros((3, 4), np.uint16)
    mask[:, :2] = 1
    mask[:, 2] = 2
    depth = np.full((3, 4), np.inf, np.float32)
    depth[:, :3] = 5.0
    uv = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 1.0], [3.0, 1.0], [0.0, 2.0]])
    # joint 1 lies 0.1 m behind the surface (inside the body); joint 4 lies BODY_THICKNESS + 0.1 behind it
    # (hidden by the person's own arm: self-occlusion), joint 2 is on person 2's pixels.
    z = np.array([5.05, 5.1, 5.1, 5.1, 5.0 + BODY_THICKNESS + 0.1])
    vis = joint_visibility(uv, z, mask, depth, 1)
    assert vis.tolist() == [True, True, False, False, False]


def test_mask_box_is_in_pixel_edge_coordinates():
    mask = np.zeros((5, 6), np.uint16)
    mask[1:3, 2:5] = 3
    box, n = mask_box(mask, 3)
    assert n == 6 and box.tolist() == [1.5, 0.5, 4.5, 2.5]
    box, n = mask_box(mask, 1)
    assert n == 0 and box.tolist() == [0, 0, 0, 0]


def _camera(T: int, f: float = 50.0, W: int = 64, H: int = 48) -> CameraTrack:
    K = np.tile(np.array([[f, 0, W / 2 - 0.5], [0, f, H / 2 - 0.5], [0, 0, 1.0]]), (T, 1, 1))
    return CameraTrack(K=K, R_cw=np.tile(np.eye(3), (T, 1, 1)), t_cw=np.zeros((T, 3)))


def test_full_boxes_clip_to_the_image_and_skip_points_behind():
    cam = _camera(3)
    v = np.array([[[0.0, 0.0, 2.0], [0.5, 0.25, 2.0]],                # inside
                  [[-10.0, 0.0, 2.0], [0.5, 0.25, 2.0]],              # left part outside: clipped
                  [[0.0, 0.0, -2.0], [0.5, 0.25, -2.0]]])             # behind: zero box
    boxes = full_boxes(v, cam.K, cam.R_cw, cam.t_cw, 64, 48)
    assert np.allclose(boxes[0], [31.5, 23.5, 31.5 + 12.5, 23.5 + 6.25])
    assert np.allclose(boxes[1], [-0.5, 23.5, 44.0, 29.75])
    assert boxes[2].tolist() == [0, 0, 0, 0]


def _track(T: int, x: float) -> BodyTrack:
    joints = np.zeros((T, 24, 3))
    joints[..., 0] = x
    joints[..., 2] = 4.0
    return BodyTrack(np.full(6, 0.5), np.zeros((T, 3)), np.zeros((T, 23, 3)), np.zeros((T, 3)), joints,
                     joints[:, :17], joints.astype(np.float32), np.zeros((T, 24), bool))


def test_sequence_ground_truth_labels_and_visible_fraction():
    T, W, H = 2, 64, 48
    cam = _camera(T)
    bodies = [_track(T, 0.0), _track(T, 0.4)]
    masks = [np.zeros((H, W), np.uint16) for _ in range(T)]
    depths = [np.full((H, W), np.inf, np.float32) for _ in range(T)]
    masks[0][20:28, 28:36] = 1          # person 0 visible at its joints (pixel (24, 32) after rounding)
    depths[0][20:28, 28:36] = 3.95
    masks[1][20:28, 28:36] = 2          # frame 1: person 1 stands in front of person 0
    depths[1][20:28, 28:36] = 2.0
    solo = np.array([[64, 0], [64, 64]])
    people = sequence_ground_truth(bodies, cam, masks, depths, solo, width=W, height=H)
    assert people[0].joint_visible[0].all() and not people[0].joint_visible[1].any()
    assert people[0].visible_fraction.tolist() == [1.0, 0.0]
    assert people[1].visible_fraction.tolist() == [0.0, 1.0]
    assert people[0].bbox[0].tolist() == [27.5, 19.5, 35.5, 27.5]
    assert people[1].bbox[0].tolist() == [0, 0, 0, 0]
    # the joints' pixels and the projection agree: u = f x / z + cx
    assert np.allclose(people[1].joints_2d[0, 0], [50 * 0.4 / 4 + 31.5, 23.5])


def test_sequence_ground_truth_refuses_a_solo_pass_smaller_than_the_mask():
    T, W, H = 1, 64, 48
    masks = [np.ones((H, W), np.uint16)]
    depths = [np.full((H, W), 4.0, np.float32)]
    with pytest.raises(RuntimeError, match="rendered alone"):
        sequence_ground_truth([_track(T, 0.0)], _camera(T), masks, depths, np.array([[10]]), width=W, height=H)


def test_terrain_contacts_follow_the_ground_under_the_feet():
    from hcm.body import MID_PHENOTYPE, get_body_model

    body = get_body_model("anny")
    p = np.asarray(MID_PHENOTYPE)
    rest = body.rest_joints(p)
    sole = float(body.rest_sole_z(p))
    T = 10
    transl = np.tile([[0.0, 0.0, -sole]], (T, 1))
    joints = body.joints(p, np.zeros((T, 3)), np.zeros((T, 23, 3)), transl)  # standing still on z = 0

    def raised(xy):
        return 1.5 + 0.0 * xy[:, 0]

    on_flat = terrain_contacts(joints, 30.0, rest, sole, lambda xy: 0.0 * xy[:, 0])
    lifted = joints + np.array([0.0, 0.0, 1.5])
    assert on_flat[:, [7, 8, 10, 11]].all()
    assert terrain_contacts(lifted, 30.0, rest, sole, raised)[:, [7, 8, 10, 11]].all()
    # the same pose 1.5 m above a flat ground floats: no contact
    assert not terrain_contacts(lifted, 30.0, rest, sole, lambda xy: 0.0 * xy[:, 0]).any()
