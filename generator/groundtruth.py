"""Ground truth of one person from the spec's geometry and the rendered masks and depth (docs/groundtruth.md).

Everything 3D comes from ``hcm.body`` on the spec's motion; the render only decides what is hidden.
Definitions (docs/groundtruth.md):

- the pixel of a 2D point ``(u, v)`` is ``(floor(v + 0.5), floor(u + 0.5))`` (pixel centres at integers,
  docs/conventions.md); the point is *in the image* when ``-0.5 <= u < W - 0.5``, ``-0.5 <= v < H - 0.5`` and its
  camera depth is positive;
- ``joint_visible``: in the image, the instance mask at its pixel is the person's own id, and the visible
  surface there is at most :data:`BODY_THICKNESS` in front of the joint. A joint hidden by the person's own
  arm or torso (the surface is further in front) is *not* visible: self-occlusion counts;
- ``bbox``: box of the person's mask pixels, xyxy in pixel-edge coordinates (``xmin - 0.5 …
  xmax + 0.5``); all zeros when no pixel is visible;
- ``bbox_full``: box of the projected mesh vertices, hair and modelled garments included (camera depth > 0), clipped to the image
  (``-0.5 … W - 0.5``); all zeros when the body is entirely outside;
- ``visible_fraction``: mask pixels / pixels of the person rendered alone (the renderer's solo pass);
  0 when the person covers no pixel even alone;
- ``joints_2d``, ``keypoints_coco_2d``: float pixels, NaN for points behind the camera;
- ``contacts``: the foot joints (ankles, feet) low over the terrain beneath them and slow
  (:func:`hcm.motion.ground.label_contacts`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from generator.garments import PosedGarment
from generator.hair import PosedHair
from hcm.conventions import FOOT_JOINTS
from hcm.geometry import project_points
from hcm.io.dataset import CameraTrack, PersonGT
from hcm.motion.ground import foot_clearance, label_contacts

#: Metres the visible surface may lie in front of a visible joint (the joint is inside the body).
BODY_THICKNESS = 0.25


def project(points_world: np.ndarray, K: np.ndarray, R_cw: np.ndarray, t_cw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pixels ``(T, N, 2)`` (NaN behind the camera) and camera depths ``(T, N)`` of ``points_world (T, N, 3)``."""
    uv, z = project_points(points_world, K, R_cw, t_cw)
    uv = np.where((z > 0)[..., None], uv, np.nan)
    return uv, z


def pixel_of(uv: np.ndarray, z: np.ndarray, width: int, height: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(rows, cols, in_image)`` of points ``uv (..., 2)`` with depths ``z (...)``; rows/cols are 0 where
    the point is outside the image."""
    with np.errstate(invalid="ignore"):
        u, v = uv[..., 0], uv[..., 1]
        inside = (z > 0) & (u >= -0.5) & (u < width - 0.5) & (v >= -0.5) & (v < height - 0.5)
    cols = np.where(inside, np.floor(np.nan_to_num(u) + 0.5), 0).astype(np.int64)
    rows = np.where(inside, np.floor(np.nan_to_num(v) + 0.5), 0).astype(np.int64)
    return rows, cols, inside


def joint_visibility(uv: np.ndarray, z: np.ndarray, mask: np.ndarray, depth: np.ndarray, instance_id: int) -> np.ndarray:
    """``(N,)`` bool visibility of the points ``uv (N, 2)``, ``z (N,)`` of the person with ``instance_id`` in
    one frame's ``mask (H, W)`` uint16 and planar ``depth (H, W)``."""
    H, W = mask.shape
    rows, cols, inside = pixel_of(uv, z, W, H)
    own = mask[rows, cols] == instance_id
    with np.errstate(invalid="ignore"):
        near_enough = depth[rows, cols] >= z - BODY_THICKNESS
    return inside & own & near_enough


def mask_box(mask: np.ndarray, instance_id: int) -> tuple[np.ndarray, int]:
    """``(box (4,), pixel count)`` of ``instance_id`` in ``mask (H, W)``; the zero box when absent."""
    hit = mask == instance_id
    n = int(hit.sum())
    if n == 0:
        return np.zeros(4), 0
    rows = np.flatnonzero(hit.any(axis=1))
    cols = np.flatnonzero(hit.any(axis=0))
    return np.array([cols[0] - 0.5, rows[0] - 0.5, cols[-1] + 0.5, rows[-1] + 0.5]), n


def full_boxes(vertices: np.ndarray, K: np.ndarray, R_cw: np.ndarray, t_cw: np.ndarray, width: int,
               height: int) -> np.ndarray:
    """``(T, 4)`` boxes of the projected ``vertices (T, V, 3)`` in front of the camera, clipped to the image."""
    out = np.zeros((len(vertices), 4))
    for t in range(len(vertices)):  # per frame: (V, 3) at a time keeps memory flat
        uv, z = project_points(vertices[t:t + 1].astype(np.float64), K[t:t + 1], R_cw[t:t + 1], t_cw[t:t + 1])
        front = z[0] > 0
        if not front.any():
            continue
        p = uv[0, front]
        x0, y0 = np.maximum(p.min(axis=0), -0.5)
        x1, y1 = np.minimum(p.max(axis=0), [width - 0.5, height - 0.5])
        if x1 > x0 and y1 > y0:
            out[t] = [x0, y0, x1, y1]
    return out


def terrain_contacts(joints: np.ndarray, fps: float, rest_joints: np.ndarray, sole_z: float, terrain_height) -> np.ndarray:
    """Contacts ``(T, 24)`` of world ``joints (T, 24, 3)`` over a terrain ``terrain_height(xy (N, 2))``."""
    rel = joints.copy()
    feet = list(FOOT_JOINTS)
    xy = rel[:, feet, :2].reshape(-1, 2)
    rel[:, feet, 2] -= np.asarray(terrain_height(xy)).reshape(len(rel), len(feet))
    return label_contacts(rel, fps, foot_clearance(rest_joints, sole_z))


@dataclass
class BodyTrack:
    """What the spec gives of one person (world frame): shape, motion, HCM-24 joints ``(T, 24, 3)``,
    COCO-17 keypoints ``(T, 17, 3)``, mesh vertices ``(T, V, 3)``, contacts ``(T, 24)`` and, for a model
    with a rig (Anny), its bone world poses ``(T, J, 4, 4)`` (what ``scene.usdc``'s UsdSkel bodies hold)."""

    phenotype: np.ndarray
    global_orient: np.ndarray
    body_pose: np.ndarray
    transl: np.ndarray
    joints_world: np.ndarray
    coco17_world: np.ndarray
    vertices: np.ndarray
    contacts: np.ndarray
    bone_poses: np.ndarray | None = None
    #: the hair mesh over the sequence (``--hair``, generator/hair.py), part of the person's mask and box
    hair: PosedHair | None = None
    #: the modelled lower garment (``--garments``, generator/garments.py), part of the mask and box too
    garment: PosedGarment | None = None

    def attachments(self) -> list[PosedHair | PosedGarment]:
        """The meshes worn over the body, in the order their vertices follow the body's: hair, garment."""
        return [a for a in (self.hair, self.garment) if a is not None]

    def outline_vertices(self) -> np.ndarray:
        """``(T, V [+ V_hair] [+ V_garment], 3)``: the body's vertices and what it wears, all that the
        person's mask covers."""
        worn = self.attachments()
        if not worn:
            return self.vertices
        return np.concatenate([self.vertices] + [a.vertices for a in worn], axis=1)


class FrameLabeler:
    """The per-frame labels (``joint_visible``, ``bbox``, mask pixel counts) of every person, made from each
    frame's instance mask and depth as the render loop holds them (:meth:`add`, the renderer's
    ``on_labels`` callback), so that no frame is read back from disk; person ``i`` has instance id ``i + 1``."""

    def __init__(self, bodies: list[BodyTrack], camera: CameraTrack):
        K, R, t = camera.K, camera.R_cw, camera.t_cw
        self.n_frames = camera.n_frames
        self.proj = [project(b.joints_world, K, R, t) for b in bodies]
        self.visible = [np.zeros(b.joints_world.shape[:2], dtype=bool) for b in bodies]
        self.bbox = [np.zeros((self.n_frames, 4)) for _ in bodies]
        self.pixels = np.zeros((self.n_frames, len(bodies)), dtype=np.int64)
        self.labelled = np.zeros(self.n_frames, dtype=bool)

    def add(self, f: int, mask: np.ndarray, depth: np.ndarray) -> None:
        """Label frame ``f`` from its ``mask (H, W)`` uint16 ids and planar ``depth (H, W)``."""
        for i, (uv, z) in enumerate(self.proj):
            self.visible[i][f] = joint_visibility(uv[f], z[f], mask, depth, i + 1)
            self.bbox[i][f], self.pixels[f, i] = mask_box(mask, i + 1)
        self.labelled[f] = True


def ground_truth_from_labels(bodies: list[BodyTrack], camera: CameraTrack, labels: FrameLabeler,
                             unoccluded_pixels: np.ndarray, *, width: int, height: int) -> list[PersonGT]:
    """Every key of ``people.npz`` for every person, from the frames' ``labels`` and ``unoccluded_pixels
    (T, P)``, the solo pixel counts of the renderer (``visible_fraction`` = mask pixels / solo pixels)."""
    K, R, t = camera.K, camera.R_cw, camera.t_cw
    if not labels.labelled.all():
        raise RuntimeError(f"frames {np.flatnonzero(~labels.labelled)[:5].tolist()}… were never labelled")
    solo = np.asarray(unoccluded_pixels, dtype=np.int64)
    over = np.argwhere(labels.pixels > solo)
    if len(over):  # the solo pass must cover every pixel the person shows
        f, i = map(int, over[0])
        raise RuntimeError(f"person {i}, frame {f}: {labels.pixels[f, i]} mask pixels but {solo[f, i]} when "
                           "rendered alone; the renderer's passes disagree")
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = np.where(solo > 0, labels.pixels / np.maximum(solo, 1), 0.0)
    return [PersonGT(index=i, frames=np.arange(labels.n_frames), phenotype=np.asarray(b.phenotype, dtype=np.float64),
                     global_orient=b.global_orient, body_pose=b.body_pose, transl=b.transl,
                     joints_world=b.joints_world, joints_2d=labels.proj[i][0], joint_visible=labels.visible[i],
                     bbox=labels.bbox[i], bbox_full=full_boxes(b.outline_vertices(), K, R, t, width, height),
                     visible_fraction=frac[:, i].copy(), keypoints_coco_2d=project(b.coco17_world, K, R, t)[0],
                     contacts=b.contacts)
            for i, b in enumerate(bodies)]


def sequence_ground_truth(bodies: list[BodyTrack], camera: CameraTrack, masks, depths,
                          unoccluded_pixels: np.ndarray, *, width: int, height: int) -> list[PersonGT]:
    """Every key of ``people.npz`` for every person (person ``i`` has instance id ``i + 1``) from frames
    already rendered: ``masks`` and ``depths``, per-frame ``(H, W)`` arrays indexable by frame (lists or
    lazy readers; each frame is read once); ``unoccluded_pixels (T, P)``: the solo pixel counts of the
    renderer. The generator labels in its render loop instead (:class:`FrameLabeler`): the same values."""
    labels = FrameLabeler(bodies, camera)
    for f in range(camera.n_frames):
        labels.add(f, masks[f], depths[f])
    return ground_truth_from_labels(bodies, camera, labels, unoccluded_pixels, width=width, height=height)
