"""AMASS ``.npz`` (SMPL, SMPL-H or SMPL-X parameters) to a 30 fps HCM-24 :class:`Motion`.

An AMASS file holds ``poses`` ``(T, 72 | 156 | 165)`` axis-angle (root, then 21 body joints, then
SMPL's two hand joints, or SMPL-H's 30 finger joints, or SMPL-X's jaw, eyes and fingers), ``trans``
``(T, 3)`` and ``mocap_framerate`` (``mocap_frame_rate`` in SMPL-X releases). The world is already
+Z up, but the SMPL body itself rests y-up facing +z, so the root rotation carries the turn from
SMPL's rest frame to the world. HCM-24 bodies rest z-up (facing -y for the default body), so the
rotations are re-expressed in the target's rest frame: ``R_root' = R_root Q`` and
``L' = Q^T L Q`` with ``Q`` the rotation from the target's rest axes to SMPL's.

Body joints 1..21 come from the file; joints 22, 23 (SMPL's hands) are kept for SMPL files and
zeroed for SMPL-H/X, whose fingers HCM-24 does not have. The pelvis is placed at ``trans`` (SMPL adds
the rest pelvis J0 of the subject's shape, a constant offset of a few centimetres horizontally that
needs the model files; it is left out), then the clip is put on the ground for the target body.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hcm.conventions import FPS, NUM_BODY_JOINTS
from hcm.errors import FormatError
from hcm.geometry import axis_angle_to_matrix, matrix_to_axis_angle
from hcm.io.validate import load_npz
from hcm.motion.core import Motion
from hcm.motion.retarget import default_body_rest

#: Pose widths AMASS uses, and the model they belong to.
POSE_WIDTHS = {72: "SMPL", 156: "SMPL-H", 165: "SMPL-X"}


def rest_frame_to_smpl(rest_joints: np.ndarray) -> np.ndarray:
    """``Q (3, 3)``: rotation from the target body's rest axes (left, up, forward) to SMPL's (x, y, z)."""
    left = rest_joints[1] - rest_joints[2]
    left = np.array([left[0], left[1], 0.0])
    left /= np.linalg.norm(left)
    up = np.array([0.0, 0.0, 1.0])
    forward = np.cross(left, up)
    B = np.stack([left, up, forward], axis=1)  # columns: the target's axes in world coordinates
    return B.T


def load_amass(
    path: str | Path,
    *,
    motion_id: str | None = None,
    rest_joints: np.ndarray | None = None,
    floor_z: float | None = None,
    fps: float = FPS,
    level: bool = True,
) -> Motion:
    """Load an AMASS ``.npz`` as a ``fps`` HCM-24 :class:`Motion`, grounded on the given body."""
    from hcm.motion.ground import label_motion_contacts, level_floor, put_on_ground
    from hcm.motion.resample import resample

    path = Path(path)
    file = str(path)
    data = load_npz(path)
    for key in ("poses", "trans"):
        if key not in data:
            raise FormatError(file, key, "present (an AMASS file has poses, trans, mocap_framerate)", "missing")
    rate_key = next((k for k in ("mocap_framerate", "mocap_frame_rate") if k in data), None)
    if rate_key is None:
        raise FormatError(file, "mocap_framerate", "present (or mocap_frame_rate)", "missing")
    for key in ("poses", "trans", rate_key):  # a string, complex or bool array is no number
        if data[key].dtype.kind not in "iuf":
            raise FormatError(file, key, "numbers (dtype float)", str(data[key].dtype))
    poses = np.asarray(data["poses"], dtype=np.float64)
    trans = np.asarray(data["trans"], dtype=np.float64)
    if poses.ndim != 2 or poses.shape[1] not in POSE_WIDTHS or len(poses) < 1:
        raise FormatError(file, "poses", "shape (T, 72 | 156 | 165)", str(poses.shape))
    if trans.shape != (len(poses), 3):
        raise FormatError(file, "trans", f"shape ({len(poses)}, 3)", str(trans.shape))
    try:
        src_fps = float(np.asarray(data[rate_key]).reshape(()))
    except ValueError:
        raise FormatError(file, rate_key, "one number", str(np.shape(data[rate_key]))) from None
    for key, arr in (("poses", poses), ("trans", trans)):
        if not np.all(np.isfinite(arr)):
            raise FormatError(file, key, "finite values", f"{int(np.sum(~np.isfinite(arr)))} NaN/inf entries")
    if not (np.isfinite(src_fps) and src_fps > 0):
        raise FormatError(file, rate_key, "a positive frame rate", repr(src_fps))

    if rest_joints is None:
        rest_joints, default_floor = default_body_rest()
        floor_z = default_floor if floor_z is None else floor_z
    if floor_z is None:
        raise ValueError("floor_z (the rest pose's sole height) is needed with custom rest_joints")
    T = len(poses)
    body = np.zeros((T, NUM_BODY_JOINTS, 3))
    n_body = NUM_BODY_JOINTS if poses.shape[1] == 72 else 21
    body[:, :n_body] = poses[:, 3:3 + 3 * n_body].reshape(T, n_body, 3)
    Q = rest_frame_to_smpl(rest_joints)
    R0 = axis_angle_to_matrix(poses[:, :3]) @ Q
    L = Q.T @ axis_angle_to_matrix(body) @ Q
    motion = Motion(
        id=motion_id or f"amass/{path.stem}",
        source="amass",
        fps=src_fps,
        global_orient=matrix_to_axis_angle(R0),
        body_pose=matrix_to_axis_angle(L),
        transl=trans - rest_joints[0][None, :],
    )
    motion = resample(motion, fps)
    if level:
        motion = level_floor(motion, rest_joints, floor_z=floor_z)
    motion = put_on_ground(motion, rest_joints, floor_z=floor_z)
    return label_motion_contacts(motion, rest_joints, floor_z=floor_z)
