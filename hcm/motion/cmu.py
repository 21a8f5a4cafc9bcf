"""CMU / Acclaim ASF + AMC: parse the skeleton and its motion, retarget onto SMPL-24.

Acclaim semantics (as VICON BodyBuilder writes them for the CMU database):

- ``:units``: ``length`` is the factor that turns inches into file units (CMU: 0.45), so metres are
  ``value / length * 0.0254``; ``angle`` is ``deg`` or ``rad``.
- Each bone has a rest ``direction`` (unit vector, *world* axes of the rest pose) and a ``length``;
  the rest pose has every bone rotation equal to the identity in world axes.
- ``axis a b c ORDER`` gives the bone's local frame ``C`` as rotations about fixed (global) axes in
  ORDER; the AMC values of the bone's ``dof`` give ``M`` (rotations about the fixed axes of ``C``, in
  the order the dofs are listed). The bone's rotation relative to its parent, in world axes, is
  ``C M C^-1``, so a bone's world rotation relative to its rest is
  ``W_b = W_parent C_b M_b C_b^-1``, and its tip is ``start + W_b (length * direction)``.
- The root's ``order`` line says in which order its AMC values come and in which order its
  rotations are applied (about fixed axes).

CMU is y-up and faces +z; the conversion to +Z up happens in :func:`amc_to_source` (docs/conventions.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from hcm.errors import FormatError
from hcm.motion.core import Motion
from hcm.motion.retarget import Y_UP_TO_Z_UP, SourceMotion, source_to_motion

INCH = 0.0254
#: Frame rate of the CMU database's AMC files (their header does not say it).
CMU_FPS = 120.0

#: SMPL-24 joint <- CMU bone whose world rotation drives it (see docs/motion_loaders.md).
#: The CMU forearm is split in ``radius`` (elbow flexion) and ``wrist`` (forearm twist); the SMPL
#: elbow takes the twisted forearm (``lwrist``), the SMPL wrist the hand (``lhand``), the SMPL hand
#: the fingers. ``upperneck`` is folded into ``neck``/``head``.
CMU_TO_SMPL: dict[str, str] = {
    "pelvis": "root",
    "left_hip": "lfemur",
    "right_hip": "rfemur",
    "spine1": "lowerback",
    "left_knee": "ltibia",
    "right_knee": "rtibia",
    "spine2": "upperback",
    "left_ankle": "lfoot",
    "right_ankle": "rfoot",
    "spine3": "thorax",
    "left_foot": "ltoes",
    "right_foot": "rtoes",
    "neck": "lowerneck",
    "left_collar": "lclavicle",
    "right_collar": "rclavicle",
    "head": "head",
    "left_shoulder": "lhumerus",
    "right_shoulder": "rhumerus",
    "left_elbow": "lwrist",
    "right_elbow": "rwrist",
    "left_wrist": "lhand",
    "right_wrist": "rhand",
    "left_hand": "lfingers",
    "right_hand": "rfingers",
}

#: Where the rotation source does not start at the SMPL joint: CMU's elbow is the start of ``radius``.
CMU_ANCHORS: dict[str, str] = {"left_elbow": "lradius", "right_elbow": "rradius"}

_AXIS_LETTERS = set("xyz")


@dataclass
class AsfBone:
    """One bone of an ASF skeleton (file units and radians already applied)."""

    name: str
    direction: np.ndarray  # (3,) unit vector, world axes of the rest pose
    length: float  # metres
    axis: np.ndarray  # (3, 3) the bone frame C
    dof: tuple[str, ...]  # e.g. ("rx", "ry", "rz")
    limits: tuple[tuple[float, float], ...]  # radians, one per dof (may be empty)


@dataclass
class AsfSkeleton:
    """A parsed ASF file. ``bones[0]`` is the root (zero length)."""

    file: str
    bones: list[AsfBone]
    parents: list[int]  # index into ``bones``, -1 for the root
    root_order: tuple[str, ...]  # e.g. ("tx", "ty", "tz", "rx", "ry", "rz")
    root_position: np.ndarray  # (3,) metres
    angle_scale: float  # radians per AMC angle unit
    length_scale: float  # metres per file length unit

    def index(self, name: str) -> int:
        for i, b in enumerate(self.bones):
            if b.name == name:
                return i
        raise KeyError(name)


def _euler(order: str, angles: np.ndarray) -> np.ndarray:
    """Rotation matrices for rotations about fixed axes applied in ``order`` (e.g. ``"xyz"``)."""
    if not order:
        return np.broadcast_to(np.eye(3), np.shape(angles)[:-1] + (3, 3)).copy()
    return Rotation.from_euler(order, np.asarray(angles).reshape(-1, len(order))).as_matrix().reshape(
        np.shape(angles)[:-1] + (3, 3)
    )


def _floats(file: str, key: str, tokens: list[str], n: int) -> np.ndarray:
    if len(tokens) < n:
        raise FormatError(file, key, f"{n} numbers", f"{len(tokens)}: {' '.join(tokens)!r}")
    try:
        return np.array([float(t) for t in tokens[:n]])
    except ValueError:
        raise FormatError(file, key, f"{n} numbers", repr(" ".join(tokens))) from None


def read_asf(path: str | Path) -> AsfSkeleton:
    """Parse an ASF skeleton file. Raises :class:`FormatError` naming the file and the key."""
    path = Path(path)
    file = str(path)
    if not path.is_file():
        raise FormatError(file, None, "an existing .asf file")
    lines = [ln.split("#", 1)[0].strip() for ln in path.read_text(errors="replace").splitlines()]
    lines = [ln for ln in lines if ln]
    length_unit, angle_unit = 1.0, "deg"
    root_order: tuple[str, ...] = ("tx", "ty", "tz", "rx", "ry", "rz")
    root_axis, root_pos, root_ori = "xyz", np.zeros(3), np.zeros(3)
    raw_bones: list[dict] = []
    hierarchy: list[list[str]] = []
    section = None
    i = 0
    while i < len(lines):
        ln = lines[i]
        tok = ln.split()
        if ln.startswith(":"):
            section = tok[0][1:].lower()
            i += 1
            continue
        key = tok[0].lower()
        if section == "units":
            if key == "length":
                length_unit = float(_floats(file, ":units length", tok[1:], 1)[0])
            elif key == "angle":
                angle_unit = tok[1].lower() if len(tok) > 1 else ""
        elif section == "root":
            if key == "order":
                root_order = tuple(t.lower() for t in tok[1:])
            elif key == "axis":
                root_axis = tok[1].lower() if len(tok) > 1 else ""
            elif key == "position":
                root_pos = _floats(file, ":root position", tok[1:], 3)
            elif key == "orientation":
                root_ori = _floats(file, ":root orientation", tok[1:], 3)
        elif section == "bonedata":
            if key == "begin":
                raw_bones.append({"limits": []})
            elif key == "end":
                pass
            elif not raw_bones:
                raise FormatError(file, ":bonedata", "'begin' before bone fields", repr(ln))
            else:
                bone = raw_bones[-1]
                if key == "limits":
                    bone["limits"].append(" ".join(tok[1:]))
                elif key.startswith("(") and "dof" in bone:  # continuation lines of limits
                    bone["limits"].append(ln)
                else:
                    bone[key] = tok[1:]
        elif section == "hierarchy":
            if key not in ("begin", "end"):
                hierarchy.append(tok)
        i += 1

    if angle_unit not in ("deg", "rad"):
        raise FormatError(file, ":units angle", "'deg' or 'rad'", repr(angle_unit))
    if not (length_unit > 0):
        raise FormatError(file, ":units length", "a positive number", repr(length_unit))
    angle_scale = np.pi / 180.0 if angle_unit == "deg" else 1.0
    length_scale = INCH / length_unit
    if not raw_bones:
        raise FormatError(file, ":bonedata", "at least one bone", "none")
    if not hierarchy:
        raise FormatError(file, ":hierarchy", "a parent/child list", "none")
    allowed = {"tx", "ty", "tz", "rx", "ry", "rz"}
    if (any(c not in _AXIS_LETTERS for c in root_axis) or not set(root_order) <= allowed
            or not {"tx", "ty", "tz"} <= set(root_order) or len(set(root_order)) != len(root_order)):
        raise FormatError(file, ":root order/axis", "TX TY TZ plus RX/RY/RZ tokens and an axis like XYZ",
                          f"order {' '.join(root_order)!r}, axis {root_axis!r}")

    root = AsfBone(
        name="root",
        direction=np.array([0.0, 1.0, 0.0]),
        length=0.0,
        axis=_euler(root_axis, root_ori * angle_scale),
        dof=tuple(t for t in root_order if t.startswith("r")),
        limits=(),
    )
    bones = [root]
    for n, raw in enumerate(raw_bones):
        name = (raw.get("name") or [None])[0]  # a 'name' line without a value is no name
        if name is None:
            raise FormatError(file, f":bonedata bone #{n + 1}", "a 'name' field", "none")
        for k in ("direction", "length", "axis"):
            if k not in raw:
                raise FormatError(file, f"bone '{name}' {k}", "present", "missing")
        direction = _floats(file, f"bone '{name}' direction", raw["direction"], 3)
        norm = np.linalg.norm(direction)
        if not norm > 0:
            raise FormatError(file, f"bone '{name}' direction", "a non-zero vector", str(direction))
        length = float(_floats(file, f"bone '{name}' length", raw["length"], 1)[0])
        axis_vals = _floats(file, f"bone '{name}' axis", raw["axis"], 3)
        order = raw["axis"][3].lower() if len(raw["axis"]) > 3 else "xyz"
        if sorted(order) != ["x", "y", "z"]:
            raise FormatError(file, f"bone '{name}' axis", "an order like XYZ", repr(order))
        dof = tuple(d.lower() for d in raw.get("dof", []))
        if any(d not in ("rx", "ry", "rz") for d in dof):
            raise FormatError(file, f"bone '{name}' dof", "rotation dofs rx/ry/rz", repr(dof))
        limits = []
        for text in raw["limits"]:
            vals = text.replace("(", " ").replace(")", " ").split()
            lims = _floats(file, f"bone '{name}' limits", vals, 2)
            limits.append((lims[0] * angle_scale, lims[1] * angle_scale))
        if limits and len(limits) != len(dof):
            raise FormatError(file, f"bone '{name}' limits", f"{len(dof)} ranges (one per dof)", str(len(limits)))
        bones.append(
            AsfBone(
                name=name,
                direction=direction / norm,
                length=length * length_scale,
                axis=_euler(order, axis_vals * angle_scale),
                dof=dof,
                limits=tuple(limits),
            )
        )
    names = [b.name for b in bones]
    if len(set(names)) != len(names):
        raise FormatError(file, ":bonedata", "unique bone names", "duplicates")
    parents = [-2] * len(bones)
    parents[0] = -1
    for tok in hierarchy:
        for name in tok:
            if name not in names:
                raise FormatError(file, ":hierarchy", "names of bones in :bonedata", repr(name))
        p = names.index(tok[0])
        for child in tok[1:]:
            parents[names.index(child)] = p
    orphans = [names[k] for k, p in enumerate(parents) if p == -2]
    if orphans:
        raise FormatError(file, ":hierarchy", "every bone attached to the tree", f"no parent for {orphans}")
    # Parents must come before children for a single forward pass.
    order_idx = _topological(parents)
    if len(order_idx) != len(bones):  # a cycle (a bone its own ancestor, or 'root' given a parent)
        placed = set(order_idx)
        lost = [names[k] for k in range(len(bones)) if k not in placed]
        raise FormatError(file, ":hierarchy", "a tree rooted at 'root'", f"a cycle through {lost[:4]}")
    remap = {old: new for new, old in enumerate(order_idx)}
    bones = [bones[k] for k in order_idx]
    parents = [-1 if parents[k] < 0 else remap[parents[k]] for k in order_idx]
    return AsfSkeleton(
        file=file,
        bones=bones,
        parents=parents,
        root_order=root_order,
        root_position=root_pos * length_scale,
        angle_scale=angle_scale,
        length_scale=length_scale,
    )


def root_order_rotations(order: tuple[str, ...]) -> str:
    """The root's rotation axes in application order, e.g. ``"xyz"``."""
    return "".join(t[1] for t in order if t.startswith("r") and len(t) == 2)


def _topological(parents: list[int]) -> list[int]:
    out: list[int] = []
    children: dict[int, list[int]] = {}
    for k, p in enumerate(parents):
        children.setdefault(p, []).append(k)
    stack = [k for k, p in enumerate(parents) if p == -1]
    while stack:
        k = stack.pop(0)
        out.append(k)
        stack = children.get(k, []) + stack
    return out


def read_amc(path: str | Path, skeleton: AsfSkeleton) -> dict[str, np.ndarray]:
    """Parse an AMC file against its skeleton.

    Returns ``{bone name: (T, n_values)}`` in file units (angles as written, root translation in file
    length units). Every frame must hold every bone that has dofs, with one value per dof; a file
    cut short mid-frame raises :class:`FormatError` naming the frame.
    """
    path = Path(path)
    file = str(path)
    if not path.is_file():
        raise FormatError(file, None, "an existing .amc file")
    n_values = {b.name: len(b.dof) for b in skeleton.bones if b.dof}
    n_values["root"] = len(skeleton.root_order)
    frames: list[dict[str, list[float]]] = []
    frame_ids: list[int] = []
    for lineno, raw in enumerate(path.read_text(errors="replace").splitlines(), start=1):
        ln = raw.strip()
        if not ln or ln.startswith("#") or ln.startswith(":"):
            continue
        tok = ln.split()
        if len(tok) == 1 and tok[0].isdigit():
            frames.append({})
            frame_ids.append(int(tok[0]))
            continue
        if not frames:
            raise FormatError(file, f"line {lineno}", "a frame number before bone values", repr(ln[:40]))
        name = tok[0]
        if name not in n_values:
            raise FormatError(file, f"frame {frame_ids[-1]}", f"bones of {skeleton.file}", f"unknown bone {name!r}")
        vals = tok[1:]
        if len(vals) != n_values[name]:
            raise FormatError(
                file, f"frame {frame_ids[-1]} bone '{name}'", f"{n_values[name]} values", f"{len(vals)} (truncated file?)"
            )
        try:
            frames[-1][name] = [float(v) for v in vals]
        except ValueError:
            raise FormatError(file, f"frame {frame_ids[-1]} bone '{name}'", "numbers", repr(" ".join(vals))) from None
    if not frames:
        raise FormatError(file, None, "at least one frame", "none")
    for fid, fr in zip(frame_ids, frames):
        missing = [n for n in n_values if n not in fr]
        if missing:
            raise FormatError(
                file, f"frame {fid}", "values for every bone with dofs", f"missing {missing[:4]} (truncated file?)"
            )
    out = {n: np.array([fr[n] for fr in frames], dtype=np.float64) for n in n_values}
    for n, v in out.items():
        if not np.all(np.isfinite(v)):
            raise FormatError(file, f"bone '{n}'", "finite values", "NaN/inf")
    return out


def amc_to_source(skeleton: AsfSkeleton, values: dict[str, np.ndarray], *, fps: float = CMU_FPS) -> SourceMotion:
    """World rotations and rest positions of every bone, converted to +Z up metres.

    The source joint of a bone is its start (its parent's tip); its rotation is ``W_b``.
    """
    nb = len(skeleton.bones)
    T = len(values["root"])
    W = np.empty((T, nb, 3, 3))
    rest_start = np.zeros((nb, 3))
    seg = np.zeros((nb, 3))
    root_vals = values["root"]
    t_idx = [skeleton.root_order.index(t) for t in ("tx", "ty", "tz")]
    r_idx = [k for k, t in enumerate(skeleton.root_order) if t.startswith("r")]
    root_pos = root_vals[:, t_idx] * skeleton.length_scale + skeleton.root_position
    for k, (bone, p) in enumerate(zip(skeleton.bones, skeleton.parents)):
        C = bone.axis
        if k == 0:
            M = _euler(root_order_rotations(skeleton.root_order), root_vals[:, r_idx] * skeleton.angle_scale)
            W[:, 0] = C @ M @ C.T
            rest_start[0] = skeleton.root_position
        else:
            if bone.dof:
                order = "".join(d[1] for d in bone.dof)
                M = _euler(order, values[bone.name] * skeleton.angle_scale)
                W[:, k] = W[:, p] @ (C @ M @ C.T)
            else:
                W[:, k] = W[:, p]
            rest_start[k] = rest_start[p] + seg[p]
        seg[k] = bone.direction * bone.length
    P = Y_UP_TO_Z_UP
    return SourceMotion(
        names=tuple(b.name for b in skeleton.bones),
        parents=tuple(skeleton.parents),
        rest_positions=rest_start @ P.T,
        segment_dirs=seg @ P.T,
        world_rotations=P @ W @ P.T,
        root_positions=root_pos @ P.T,
        fps=fps,
        file=skeleton.file,
    )


def load_cmu(
    amc_path: str | Path,
    asf_path: str | Path,
    *,
    motion_id: str | None = None,
    rest_joints: np.ndarray | None = None,
    floor_z: float | None = None,
    fps: float = CMU_FPS,
    level: bool = True,
) -> Motion:
    """Load a CMU ASF/AMC clip as a 30 fps SMPL-24 :class:`Motion` (z-up metres, grounded, contacts).

    Args:
        amc_path, asf_path: the motion and its skeleton.
        motion_id: defaults to ``cmu/<amc stem>``.
        rest_joints: ``(24, 3)`` rest joints of the body the motion is fitted to (root scale, ground,
            contacts); defaults to the default body at the mid phenotype.
        floor_z: height of that body's soles in its rest pose (defaults with ``rest_joints``).
        fps: the AMC frame rate (CMU: 120).
        level: level a tilted capture floor (:func:`hcm.motion.ground.level_floor`).
    """
    skeleton = read_asf(asf_path)
    values = read_amc(amc_path, skeleton)
    source = amc_to_source(skeleton, values, fps=fps)
    source.file = str(amc_path)
    return source_to_motion(
        source,
        CMU_TO_SMPL,
        anchors=CMU_ANCHORS,
        motion_id=motion_id or f"cmu/{Path(amc_path).stem}",
        source_name="cmu",
        rest_joints=rest_joints,
        floor_z=floor_z,
        level=level,
    )


def find_asf(amc_path: str | Path) -> Path | None:
    """The skeleton beside a CMU clip: ``SS.asf`` for ``SS_NN.amc``, else the only ``.asf`` there."""
    amc_path = Path(amc_path)
    subject = amc_path.stem.split("_")[0]
    cand = amc_path.with_name(subject + ".asf")
    if cand.is_file():
        return cand
    found = sorted(amc_path.parent.glob("*.asf"))
    return found[0] if len(found) == 1 else None
