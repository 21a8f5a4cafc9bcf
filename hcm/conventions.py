"""The one set of conventions used everywhere in HCM-bench (docs/conventions.md).

World: right-handed, metres, +Z up, nominal ground z = 0. Cameras: OpenCV pinhole
(x right, y down, z forward), world-to-camera extrinsics ``X_cam = R_cw @ X_world + t_cw``,
per-frame intrinsics ``K``, pixel (0, 0) is the centre of the top-left pixel.
Conversions to other conventions happen at the boundary (Blender, COLMAP, file readers) only.
"""

from __future__ import annotations

import numpy as np

#: Frames per second of every HCM sequence and motion unless a file says otherwise.
FPS: float = 30.0

#: Direction of gravity's opposite in the world frame.
UP = np.array([0.0, 0.0, 1.0])

#: HCM-24: the 24 SMPL joints, in SMPL order and with SMPL names.
HCM24_JOINT_NAMES: tuple[str, ...] = (
    "pelvis",
    "left_hip",
    "right_hip",
    "spine1",
    "left_knee",
    "right_knee",
    "spine2",
    "left_ankle",
    "right_ankle",
    "spine3",
    "left_foot",
    "right_foot",
    "neck",
    "left_collar",
    "right_collar",
    "head",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
    "left_hand",
    "right_hand",
)

#: Parent of each HCM-24 joint in the SMPL kinematic tree (-1 for the root).
HCM24_PARENTS: tuple[int, ...] = (
    -1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21,
)

NUM_JOINTS: int = len(HCM24_JOINT_NAMES)
NUM_BODY_JOINTS: int = NUM_JOINTS - 1  # local rotations, the root excluded
ROOT_JOINT: int = HCM24_JOINT_NAMES.index("pelvis")

#: HCM-24 joints used for foot-sliding and contacts.
FOOT_JOINTS: tuple[int, ...] = tuple(
    HCM24_JOINT_NAMES.index(n) for n in ("left_ankle", "right_ankle", "left_foot", "right_foot")
)

#: COCO-17 keypoint names, in COCO order.
COCO17_KEYPOINT_NAMES: tuple[str, ...] = (
    "nose",
    "left_eye",
    "right_eye",
    "left_ear",
    "right_ear",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
    "left_hip",
    "right_hip",
    "left_knee",
    "right_knee",
    "left_ankle",
    "right_ankle",
)
NUM_COCO_KEYPOINTS: int = len(COCO17_KEYPOINT_NAMES)

#: Blender's camera looks down its local -Z with +Y up; OpenCV's looks down +Z with +Y down.
#: ``R_cw = BLENDER_TO_OPENCV_CAMERA @ R_blender_world_to_cam`` (docs/conventions.md).
BLENDER_TO_OPENCV_CAMERA = np.diag([1.0, -1.0, -1.0])

#: Depth stored where a ray hits nothing (Blender writes 1e10 there; the dataset stores inf).
NO_HIT_DEPTH = np.inf


def principal_point_unshifted(width: int, height: int) -> tuple[float, float]:
    """Principal point of an unshifted camera under the pixel-centre convention of docs/conventions.md."""
    return width / 2.0 - 0.5, height / 2.0 - 0.5
