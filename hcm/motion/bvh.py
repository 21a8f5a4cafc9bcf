"""BVH: parse a hierarchy + motion, retarget onto SMPL-24; write a motion as BVH.

BVH semantics: a joint's ``CHANNELS`` give its local rotation as rotations about its *moving* axes
in the listed order (``Zrotation Xrotation Yrotation`` is ``Rz @ Rx @ Ry``); ``OFFSET`` is the rest
vector from the parent, in the parent's (rest = world) axes; the rest pose has all rotations equal
to the identity, so a joint's world rotation relative to its rest is the product of the local ones
along its chain. The root position is ``OFFSET + (X|Y|Z)position``. Position channels of other
joints are read but not used (only rotations are retargeted).

Joints are named through a name map (BVH name -> HCM-24 name, or ``None`` for a joint that is known
but not used). The default knows CMU-style hierarchies (the cgspeed/Hahne conversion of the CMU
database: Hips, LeftUpLeg, ..., LeftFingerBase) and hierarchies that use the HCM-24 names
themselves; any other joint stops with an error that names it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from hcm.conventions import HCM24_JOINT_NAMES, HCM24_PARENTS
from hcm.errors import FormatError, HCMInputError
from hcm.geometry import axis_angle_to_matrix
from hcm.io.atomic import write_text
from hcm.motion.core import Motion
from hcm.motion.retarget import Y_UP_TO_Z_UP, SourceMotion, source_to_motion, target_segment

#: CMU-style BVH joint -> HCM-24 joint (None: known, not used).
CMU_BVH_NAME_MAP: dict[str, str | None] = {
    "Hips": "pelvis",
    "LHipJoint": None,
    "LeftUpLeg": "left_hip",
    "LeftLeg": "left_knee",
    "LeftFoot": "left_ankle",
    "LeftToeBase": "left_foot",
    "RHipJoint": None,
    "RightUpLeg": "right_hip",
    "RightLeg": "right_knee",
    "RightFoot": "right_ankle",
    "RightToeBase": "right_foot",
    "LowerBack": "spine1",
    "Spine": "spine2",
    "Spine1": "spine3",
    "Neck": "neck",
    "Neck1": None,
    "Head": "head",
    "LeftShoulder": "left_collar",
    "LeftArm": "left_shoulder",
    "LeftForeArm": "left_elbow",
    "LeftHand": "left_wrist",
    "LeftFingerBase": "left_hand",
    "LeftHandIndex1": None,
    "LThumb": None,
    "RightShoulder": "right_collar",
    "RightArm": "right_shoulder",
    "RightForeArm": "right_elbow",
    "RightHand": "right_wrist",
    "RightFingerBase": "right_hand",
    "RightHandIndex1": None,
    "RThumb": None,
}
#: The default name map: CMU-style names and the HCM-24 names themselves.
DEFAULT_NAME_MAP: dict[str, str | None] = {**CMU_BVH_NAME_MAP, **{n: n for n in HCM24_JOINT_NAMES}}

#: Metres per BVH unit for the units :func:`guess_unit_scale` recognises, by rest-pose height.
_UNIT_GUESSES = (
    ((1.0, 2.5), 1.0, "metres"),
    ((100.0, 250.0), 0.01, "centimetres"),
    ((22.0, 48.0), 0.0254 / 0.45, "CMU ASF units (inches / 0.45)"),
    ((50.0, 99.0), 0.0254, "inches"),
)


@dataclass
class BvhData:
    """A parsed BVH file (file units, file axes)."""

    file: str
    names: list[str]
    parents: list[int]
    offsets: np.ndarray  # (J, 3)
    channels: list[list[str]]  # per joint, e.g. ["Xposition", ..., "Zrotation", ...]
    end_sites: dict[int, np.ndarray]  # joint index -> End Site offset (3,)
    frame_time: float
    values: np.ndarray  # (T, total channels)


def _tokens(text: str) -> list[str]:
    return text.replace("{", " { ").replace("}", " } ").replace(":", " : ").split()


def read_bvh(path: str | Path) -> BvhData:
    """Parse a BVH file; :class:`FormatError` naming the file and what is wrong otherwise."""
    path = Path(path)
    file = str(path)
    if not path.is_file():
        raise FormatError(file, None, "an existing .bvh file")
    text = path.read_text(errors="replace")
    head, sep, motion_text = text.partition("MOTION")
    if not sep:
        raise FormatError(file, "MOTION", "a MOTION section", "none")
    tok = _tokens(head)
    if not tok or tok[0] != "HIERARCHY":
        raise FormatError(file, "HIERARCHY", "the file to start with HIERARCHY", repr(tok[:1]))
    names: list[str] = []
    parents: list[int] = []
    offsets: list[np.ndarray] = []
    channels: list[list[str]] = []
    end_sites: dict[int, np.ndarray] = {}
    stack: list[int | str] = []
    pending: int | str | None = None
    i = 1

    def floats(n: int, key: str) -> np.ndarray:
        nonlocal i
        try:
            vals = np.array([float(t) for t in tok[i:i + n]])
        except ValueError:
            raise FormatError(file, key, f"{n} numbers", repr(" ".join(tok[i:i + n]))) from None
        if len(vals) != n:
            raise FormatError(file, key, f"{n} numbers", f"{len(vals)}")
        i += n
        return vals

    while i < len(tok):
        t = tok[i]
        i += 1
        if t in ("ROOT", "JOINT"):
            if i >= len(tok):
                raise FormatError(file, t, "a joint name", "end of hierarchy")
            parent = next((s for s in reversed(stack) if isinstance(s, int)), -1)
            if t == "ROOT" and names:
                raise FormatError(file, "ROOT", "one root", f"a second root {tok[i]!r}")
            names.append(tok[i])
            parents.append(parent)
            offsets.append(np.zeros(3))
            channels.append([])
            pending = len(names) - 1
            i += 1
        elif t == "End":
            if i < len(tok) and tok[i] == "Site":
                i += 1
            pending = "end"
        elif t == "{":
            if pending is None:
                raise FormatError(file, "HIERARCHY", "'{' after ROOT/JOINT/End Site", "a stray '{'")
            stack.append(pending)
            pending = None
        elif t == "}":
            if not stack:
                raise FormatError(file, "HIERARCHY", "balanced braces", "an extra '}'")
            stack.pop()
        elif t == "OFFSET":
            top = stack[-1] if stack else None
            if top == "end":
                owner = next((s for s in reversed(stack) if isinstance(s, int)), None)
                if owner is not None:
                    end_sites[owner] = floats(3, "End Site OFFSET")
                else:
                    i += 3
            elif isinstance(top, int):
                offsets[top] = floats(3, f"joint '{names[top]}' OFFSET")
            else:
                raise FormatError(file, "OFFSET", "inside a joint", "outside any joint")
        elif t == "CHANNELS":
            top = stack[-1] if stack else None
            if not isinstance(top, int):
                raise FormatError(file, "CHANNELS", "inside a joint", "outside any joint")
            try:
                n = int(tok[i])
            except (ValueError, IndexError):
                raise FormatError(file, f"joint '{names[top]}' CHANNELS", "a channel count", repr(tok[i:i + 1])) from None
            chans = tok[i + 1:i + 1 + n]
            valid = {a + k for a in "XYZ" for k in ("position", "rotation")}
            bad = [c for c in chans if c not in valid]
            if bad or len(chans) != n:
                raise FormatError(file, f"joint '{names[top]}' CHANNELS", f"{n} of {sorted(valid)}", repr(chans))
            channels[top] = chans
            i += 1 + n
        else:
            raise FormatError(file, "HIERARCHY", "ROOT/JOINT/End Site/OFFSET/CHANNELS", repr(t))
    if stack:
        raise FormatError(file, "HIERARCHY", "balanced braces", f"{len(stack)} unclosed")
    if not names:
        raise FormatError(file, "HIERARCHY", "a ROOT joint", "none")

    mt = _tokens(motion_text)
    try:
        k_frames = mt.index("Frames")
        n_frames = int(mt[k_frames + 2])
        k_time = mt.index("Time", k_frames)
        frame_time = float(mt[k_time + 2])
        data = np.array([float(v) for v in mt[k_time + 3:]])
    except (ValueError, IndexError):
        raise FormatError(file, "MOTION", "'Frames: N', 'Frame Time: DT' and numbers", "something else") from None
    n_ch = sum(len(c) for c in channels)
    if not (frame_time > 0):
        raise FormatError(file, "Frame Time", "a positive number", repr(frame_time))
    if n_frames < 1 or data.size != n_frames * n_ch:
        raise FormatError(file, "MOTION", f"{n_frames} frames x {n_ch} channels = {n_frames * n_ch} numbers",
                          f"{data.size} (truncated file?)")
    values = data.reshape(n_frames, n_ch)
    if not np.all(np.isfinite(values)):
        bad = int(np.argmax(~np.all(np.isfinite(values), axis=1)))
        raise FormatError(file, "MOTION", "finite channel values", f"NaN/inf in frame {bad}")
    return BvhData(file=file, names=names, parents=parents, offsets=np.array(offsets), channels=channels,
                   end_sites=end_sites, frame_time=frame_time, values=values)


def guess_unit_scale(bvh: BvhData, up: str = "y") -> float:
    """Metres per file unit, from the rest-pose height (metres, cm, CMU units or inches)."""
    pos = _rest_positions(bvh)
    ends = [pos[j] + o for j, o in bvh.end_sites.items()]
    pts = np.concatenate([pos, np.array(ends).reshape(-1, 3)])
    height = float(np.ptp(pts[:, "xyz".index(up)]))
    for (lo, hi), scale, _ in _UNIT_GUESSES:
        if lo <= height <= hi:
            return scale
    raise HCMInputError(f"{bvh.file}: cannot tell the length unit from a rest height of {height:.3g} file units; "
                        "pass unit_scale (metres per unit)")


def _rest_positions(bvh: BvhData) -> np.ndarray:
    pos = np.zeros((len(bvh.names), 3))
    for j, p in enumerate(bvh.parents):
        pos[j] = bvh.offsets[j] + (pos[p] if p >= 0 else 0.0)
    return pos


def bvh_to_source(bvh: BvhData, *, unit_scale: float | None = None, up: str = "y") -> SourceMotion:
    """World rotations and rest positions of every BVH joint, +Z up metres."""
    if up not in ("y", "z"):
        raise ValueError(f"up must be 'y' or 'z', got {up!r}")
    scale = guess_unit_scale(bvh, up) if unit_scale is None else float(unit_scale)
    T = len(bvh.values)
    nj = len(bvh.names)
    W = np.empty((T, nj, 3, 3))
    col = 0
    root_off = np.zeros((T, 3))
    for j, (chans, p) in enumerate(zip(bvh.channels, bvh.parents)):
        vals = bvh.values[:, col:col + len(chans)]
        col += len(chans)
        rot = [(c[0], k) for k, c in enumerate(chans) if c.endswith("rotation")]
        if rot:
            order = "".join(a for a, _ in rot)  # upper case: intrinsic (moving axes), BVH's convention
            L = Rotation.from_euler(order, np.deg2rad(vals[:, [k for _, k in rot]])).as_matrix()
        else:
            L = np.broadcast_to(np.eye(3), (T, 3, 3))
        W[:, j] = L if p < 0 else W[:, p] @ L
        if p < 0:
            for k, c in enumerate(chans):
                if c.endswith("position"):
                    root_off[:, "XYZ".index(c[0])] = vals[:, k]
    rest = _rest_positions(bvh)
    seg = np.zeros((nj, 3))
    children: dict[int, list[int]] = {}
    for j, p in enumerate(bvh.parents):
        children.setdefault(p, []).append(j)
    for j in range(nj):
        cands = [bvh.offsets[c] for c in children.get(j, [])]
        if j in bvh.end_sites:
            cands.append(bvh.end_sites[j])
        if cands:  # the longest child segment is the one the joint's rotation mostly moves
            seg[j] = max(cands, key=lambda v: float(np.linalg.norm(v)))
    root_pos = rest[0] + root_off
    P = Y_UP_TO_Z_UP if up == "y" else np.eye(3)
    return SourceMotion(
        names=tuple(bvh.names),
        parents=tuple(bvh.parents),
        rest_positions=rest * scale @ P.T,
        segment_dirs=seg * scale @ P.T,
        world_rotations=P @ W @ P.T,
        root_positions=root_pos * scale @ P.T,
        fps=1.0 / bvh.frame_time,
        file=bvh.file,
    )


def joint_map_from_names(file: str, names: list[str], name_map: dict[str, str | None]) -> dict[str, str]:
    """HCM-24 name -> BVH name; unknown BVH joints and doubly mapped HCM-24 joints raise."""
    out: dict[str, str] = {}
    for n in names:
        if n not in name_map:
            raise HCMInputError(f"{file}: unknown BVH joint {n!r}: it is not in the name map "
                                "(pass a name map that sends it to an HCM-24 joint name or to None)")
        target = name_map[n]
        if target is None:
            continue
        if target not in HCM24_JOINT_NAMES:
            raise HCMInputError(f"{file}: the name map sends {n!r} to {target!r}, which is not an HCM-24 joint")
        if target in out:
            raise HCMInputError(f"{file}: joints {out[target]!r} and {n!r} both map to {target!r}")
        out[target] = n
    if "pelvis" not in out or out["pelvis"] != names[0]:
        raise HCMInputError(f"{file}: the BVH root {names[0]!r} must map to 'pelvis'")
    return out


def load_bvh(
    path: str | Path,
    *,
    name_map: dict[str, str | None] | None = None,
    unit_scale: float | None = None,
    up: str = "y",
    motion_id: str | None = None,
    rest_joints: np.ndarray | None = None,
    floor_z: float | None = None,
    level: bool = True,
) -> Motion:
    """Load a BVH clip as a 30 fps SMPL-24 :class:`Motion` (z-up metres, grounded, contacts).

    Args:
        name_map: BVH joint name -> HCM-24 joint name (or ``None`` to skip it); default
            :data:`DEFAULT_NAME_MAP`.
        unit_scale: metres per BVH unit; ``None`` guesses it from the rest height.
        up: the file's up axis (``"y"``, BVH's usual, or ``"z"``).
        rest_joints, floor_z: the body the motion is fitted to (default: the default body).
        level: level a tilted capture floor (:func:`hcm.motion.ground.level_floor`).
    """
    bvh = read_bvh(path)
    jmap = joint_map_from_names(bvh.file, bvh.names, DEFAULT_NAME_MAP if name_map is None else name_map)
    source = bvh_to_source(bvh, unit_scale=unit_scale, up=up)
    return source_to_motion(source, jmap, motion_id=motion_id or f"bvh/{Path(path).stem}", source_name="bvh",
                            rest_joints=rest_joints, floor_z=floor_z, level=level)


def write_bvh(path: str | Path, motion: Motion, rest_joints: np.ndarray, *, channel_order: str = "ZXY",
              up: str = "y") -> None:
    """Write ``motion`` on a body with ``rest_joints (24, 3)`` as a BVH file with HCM-24 joint names.

    Lengths in metres. Leaf joints get End Sites along the directions :mod:`hcm.motion.retarget`
    uses for them, so :func:`load_bvh` with the same ``rest_joints`` gives the motion back.
    """
    if sorted(channel_order) != ["X", "Y", "Z"]:
        raise ValueError(f"channel_order must be a permutation of 'XYZ', got {channel_order!r}")
    rest = np.asarray(rest_joints, dtype=np.float64)
    P = Y_UP_TO_Z_UP.T if up == "y" else np.eye(3)  # world (+Z up) -> file axes
    R_world_local = np.concatenate([axis_angle_to_matrix(motion.global_orient)[:, None],
                                    axis_angle_to_matrix(motion.body_pose)], axis=1)
    R_file = P @ R_world_local @ P.T
    euler = np.rad2deg(Rotation.from_matrix(R_file.reshape(-1, 3, 3)).as_euler(channel_order)).reshape(
        motion.n_frames, 24, 3)
    children: dict[int, list[int]] = {}
    for j, p in enumerate(HCM24_PARENTS):
        children.setdefault(p, []).append(j)
    lines = ["HIERARCHY"]
    rot_ch = " ".join(a + "rotation" for a in channel_order)

    def emit(j: int, depth: int) -> None:
        ind = "  " * depth
        off = np.zeros(3) if j == 0 else P @ (rest[j] - rest[HCM24_PARENTS[j]])
        kind = "ROOT" if j == 0 else "JOINT"
        lines.append(f"{ind}{kind} {HCM24_JOINT_NAMES[j]}")
        lines.append(f"{ind}{{")
        lines.append(f"{ind}  OFFSET {off[0]:.9f} {off[1]:.9f} {off[2]:.9f}")
        if j == 0:
            lines.append(f"{ind}  CHANNELS 6 Xposition Yposition Zposition {rot_ch}")
        else:
            lines.append(f"{ind}  CHANNELS 3 {rot_ch}")
        kids = children.get(j, [])
        for c in kids:
            emit(c, depth + 1)
        if not kids:
            d = target_segment(rest, j)
            e = P @ (0.1 * d / np.linalg.norm(d))
            lines.append(f"{ind}  End Site")
            lines.append(f"{ind}  {{")
            lines.append(f"{ind}    OFFSET {e[0]:.9f} {e[1]:.9f} {e[2]:.9f}")
            lines.append(f"{ind}  }}")
        lines.append(f"{ind}}}")

    emit(0, 0)
    # The shortest repr reads back as exactly 1/fps: a rounded frame time (0.033333333) read back as
    # 30.0000003 fps made the resampler drop the last frame (299 of 300).
    lines += ["MOTION", f"Frames: {motion.n_frames}", f"Frame Time: {1.0 / motion.fps!r}"]
    root = (motion.transl + rest[0]) @ P.T
    order = _dfs_order(children)
    for t in range(motion.n_frames):
        vals = [f"{v:.9f}" for v in root[t]]
        for j in order:
            vals += [f"{v:.9f}" for v in euler[t, j]]
        lines.append(" ".join(vals))
    write_text(path, "\n".join(lines) + "\n")


def _dfs_order(children: dict[int, list[int]]) -> list[int]:
    out: list[int] = []

    def rec(j: int) -> None:
        out.append(j)
        for c in children.get(j, []):
            rec(c)

    rec(0)
    return out
