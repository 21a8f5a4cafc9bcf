"""Loaders: CMU ASF/AMC (real clips), BVH (synthetic, round trip), AMASS-like npz; bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from test_motion_utils import REST, random_motion

from hcm.conventions import FOOT_JOINTS, HCM24_JOINT_NAMES, HCM24_PARENTS
from hcm.errors import FormatError, HCMInputError
from hcm.geometry import axis_angle_to_matrix
from hcm.motion import load_amass, load_bvh, load_cmu, read_amc, read_asf, split_of, write_bvh
from hcm.motion.ground import foot_clearance, motion_joints, put_on_ground
from hcm.motion.retarget import Y_UP_TO_Z_UP, default_body_rest

CMU = Path(__file__).resolve().parents[2] / "shared" / "data" / "cmu" / "02"
needs_cmu = pytest.mark.skipif(not (CMU / "02.asf").is_file(), reason=f"CMU clips not found at {CMU}")
J = {n: k for k, n in enumerate(HCM24_JOINT_NAMES)}


@pytest.fixture(scope="module")
def body():
    return default_body_rest()


# ---------------------------------------------------------------- CMU ASF/AMC


@needs_cmu
def test_asf_units_dofs_limits():
    sk = read_asf(CMU / "02.asf")
    femur = sk.bones[sk.index("lfemur")]
    assert femur.length == pytest.approx(7.59371 / 0.45 * 0.0254)
    assert femur.dof == ("rx", "ry", "rz")
    assert femur.limits[0] == pytest.approx((np.radians(-160.0), np.radians(20.0)))
    assert sk.bones[sk.index("lclavicle")].dof == ("ry", "rz")
    assert sk.parents[sk.index("ltibia")] == sk.index("lfemur")
    assert len(sk.bones) == 31  # root + 30 bones


@needs_cmu
def test_cmu_walk_02_01(body):
    rest, floor = body
    m = load_cmu(CMU / "02_01.amc", CMU / "02.asf")
    assert m.id == "cmu/02_01" and m.source == "cmu" and m.split == split_of("cmu/02_01")
    assert m.fps == 30.0 and m.n_frames == (343 - 1) // 4 + 1
    j = motion_joints(m, rest)
    duration = (m.n_frames - 1) / m.fps
    pelvis = j[:, 0]
    travel = pelvis[-1, :2] - pelvis[0, :2]
    speed = np.linalg.norm(travel) / duration
    assert 1.0 <= speed <= 1.8, speed
    # It walks forwards: the direction it faces (left-hip axis x up) is the direction it travels.
    left = j[:, J["left_hip"], :2] - j[:, J["right_hip"], :2]
    facing = np.stack([left[:, 1], -left[:, 0]], axis=1)  # (left x up) in the ground plane
    facing /= np.linalg.norm(facing, axis=1, keepdims=True)
    assert np.mean(facing @ (travel / np.linalg.norm(travel))) > 0.9
    # The left foot stays on the left of the direction of travel.
    side = np.array([-travel[1], travel[0]]) / np.linalg.norm(travel)
    assert np.mean((j[:, J["left_ankle"], :2] - j[:, J["right_ankle"], :2]) @ side) > 0.1
    # Pelvis height plausible for the body: a bit below its standing height (0.99 m).
    standing = rest[0, 2] - floor
    assert 0.9 * standing < pelvis[:, 2].mean() < 1.02 * standing
    # No foot under the ground; the lowest one touches it.
    clearance = foot_clearance(rest, floor)
    above = j[:, list(FOOT_JOINTS), 2] - clearance
    assert above.min() == pytest.approx(0.0, abs=1e-9)
    assert np.all(j[:, list(FOOT_JOINTS), 2] > 0.0)
    # Alternating foot contacts: left-only and right-only stance phases alternate, several times.
    lc = m.contacts[:, [J["left_ankle"], J["left_foot"]]].any(axis=1)
    rc = m.contacts[:, [J["right_ankle"], J["right_foot"]]].any(axis=1)
    phases = [("L" if a else "R") for a, b in zip(lc, rc) if a != b]
    runs = [p for k, p in enumerate(phases) if k == 0 or p != phases[k - 1]]
    assert len(runs) >= 4 and all(a != b for a, b in zip(runs, runs[1:]))
    assert 0.3 < lc.mean() < 0.9 and 0.3 < rc.mean() < 0.9
    assert not m.contacts[:, [J["pelvis"], J["head"], J["left_wrist"]]].any()
    # Bone lengths are constant over the clip.
    bones = np.linalg.norm(j[:, 1:] - j[:, list(HCM24_PARENTS[1:])], axis=-1)
    assert np.ptp(bones, axis=0).max() < 1e-6


@needs_cmu
def test_cmu_joint_angles_stay_human(body):
    rest, floor = body
    m = load_cmu(CMU / "02_01.amc", CMU / "02.asf")
    j = motion_joints(m, rest)
    # Knees bend forwards only: the shin never swings in front of the thigh's line by more than a little.
    for hip, knee, ankle in (("left_hip", "left_knee", "left_ankle"), ("right_hip", "right_knee", "right_ankle")):
        thigh = j[:, J[knee]] - j[:, J[hip]]
        shin = j[:, J[ankle]] - j[:, J[knee]]
        cosang = np.sum(thigh * shin, -1) / np.linalg.norm(thigh, axis=-1) / np.linalg.norm(shin, axis=-1)
        flex = np.degrees(np.arccos(np.clip(cosang, -1, 1)))
        assert flex.max() < 90.0 and flex.max() > 35.0  # a walking knee flexes 40-70 degrees
    # The head stays above the pelvis: upright walking.
    assert np.all(j[:, J["head"], 2] - j[:, J["pelvis"], 2] > 0.5)


@needs_cmu
def test_cmu_segments_point_where_the_source_bones_point():
    """Retargeting turns every one-bone SMPL segment exactly onto its CMU bone, frame by frame."""
    from hcm.motion.cmu import CMU_ANCHORS, CMU_TO_SMPL, amc_to_source
    from hcm.motion.retarget import source_to_motion

    sk = read_asf(CMU / "02.asf")
    src = amc_to_source(sk, read_amc(CMU / "02_01.amc", sk))
    m = source_to_motion(src, CMU_TO_SMPL, anchors=CMU_ANCHORS, motion_id="x", source_name="cmu",
                         rest_joints=REST, floor_z=0.0, fps=120.0, level=False)
    j = motion_joints(m, REST)
    # Source FK: a bone starts at its parent's tip.
    T, nb = len(src.root_positions), len(src.names)
    start, tip = np.zeros((T, nb, 3)), np.zeros((T, nb, 3))
    for k, p in enumerate(src.parents):
        start[:, k] = src.root_positions if p < 0 else tip[:, p]
        tip[:, k] = start[:, k] + np.einsum("tij,j->ti", src.world_rotations[:, k], src.segment_dirs[k])
    at = {**CMU_TO_SMPL, **CMU_ANCHORS}
    idx = {n: k for k, n in enumerate(src.names)}
    pairs = [("hip", "knee"), ("knee", "ankle"), ("ankle", "foot"), ("collar", "shoulder"),
             ("shoulder", "elbow"), ("elbow", "wrist"), ("wrist", "hand")]
    pairs = [(f"{s}_{a}", f"{s}_{b}") for s in ("left", "right") for a, b in pairs]
    pairs += [("spine1", "spine2"), ("spine2", "spine3"), ("spine3", "neck")]
    for a, b in pairs:
        d_t = j[:, J[b]] - j[:, J[a]]
        d_s = start[:, idx[at[b]]] - start[:, idx[at[a]]]
        cos = np.sum(d_t * d_s, -1) / np.linalg.norm(d_t, axis=-1) / np.linalg.norm(d_s, axis=-1)
        assert np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))).max() < 1e-3, (a, b)


@needs_cmu
def test_truncated_amc_is_a_clear_error(tmp_path):
    text = (CMU / "02_01.amc").read_text()
    cut_mid_line = tmp_path / "cut1.amc"
    cut_mid_line.write_text(text[: text.index("lfemur", len(text) // 2) + 15])
    with pytest.raises(FormatError, match=r"cut1\.amc.*frame \d+.*lfemur.*truncated"):
        load_cmu(cut_mid_line, CMU / "02.asf")
    lines = text.splitlines()
    cut_between_bones = tmp_path / "cut2.amc"
    cut_between_bones.write_text("\n".join(lines[: len(lines) // 2 - 3]) + "\n")
    with pytest.raises(FormatError, match=r"cut2\.amc.*frame \d+.*missing"):
        read_amc(cut_between_bones, read_asf(CMU / "02.asf"))
    with pytest.raises(FormatError, match="no_such.asf"):
        load_cmu(CMU / "02_01.amc", tmp_path / "no_such.asf")


# ---------------------------------------------------------------- BVH

P = Y_UP_TO_Z_UP.T  # world -> BVH (y-up) axes


def _small_cmu_bvh(frames: list[list[float]]) -> str:
    """A CMU-named leg-and-spine BVH in centimetres, y-up, whose rest skeleton is :data:`REST`."""
    def off(child: str, parent: str | None) -> str:
        v = P @ (REST[J[child]] - (REST[J[parent]] if parent else 0.0)) * 100.0
        return f"OFFSET {v[0]:.6f} {v[1]:.6f} {v[2]:.6f}"

    foot_end = P @ np.array([0.0, -0.1, 0.0]) * 100.0
    head_end = P @ np.array([0.0, 0.0, 0.1]) * 100.0
    leg = []
    for s, S in (("left", "Left"), ("right", "Right")):
        leg.append(f"""  JOINT {S}UpLeg
  {{
    {off(s + "_hip", "pelvis")}
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT {S}Leg
    {{
      {off(s + "_knee", s + "_hip")}
      CHANNELS 3 Xrotation Yrotation Zrotation
      JOINT {S}Foot
      {{
        {off(s + "_ankle", s + "_knee")}
        CHANNELS 3 Yrotation Xrotation Zrotation
        JOINT {S}ToeBase
        {{
          {off(s + "_foot", s + "_ankle")}
          CHANNELS 3 Zrotation Yrotation Xrotation
          End Site
          {{
            OFFSET {foot_end[0]:.6f} {foot_end[1]:.6f} {foot_end[2]:.6f}
          }}
        }}
      }}
    }}
  }}""")
    spine = f"""  JOINT LowerBack
  {{
    {off("spine1", "pelvis")}
    CHANNELS 3 Zrotation Yrotation Xrotation
    JOINT Neck
    {{
      {off("neck", "spine1")}
      CHANNELS 3 Zrotation Yrotation Xrotation
      JOINT Head
      {{
        {off("head", "neck")}
        CHANNELS 3 Zrotation Yrotation Xrotation
        End Site
        {{
          OFFSET {head_end[0]:.6f} {head_end[1]:.6f} {head_end[2]:.6f}
        }}
      }}
    }}
  }}"""
    body = "\n".join(leg + [spine])
    motion = "\n".join(" ".join(f"{v:.6f}" for v in f) for f in frames)
    return f"""HIERARCHY
ROOT Hips
{{
  {off("pelvis", None)}
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
{body}
}}
MOTION
Frames: {len(frames)}
Frame Time: 0.0333333333
{motion}
"""


# Channel layout of _small_cmu_bvh: root 6, then per leg 4 joints x 3, then spine 3 joints x 3.
N_CHANNELS = 6 + 2 * 12 + 9


def test_small_bvh_respects_channel_order(tmp_path):
    frames = np.zeros((3, N_CHANNELS))
    frames[:, 0:3] = [[0, 0, 0], [0, 0, 10.0], [5.0, 0, 20.0]]  # cm, y-up file axes
    frames[1, 6:9] = [30.0, 40.0, 0.0]  # LeftUpLeg: Zrotation 30 then Xrotation 40 (moving axes)
    frames[2, 9:12] = [60.0, 0.0, 0.0]  # LeftLeg: Xrotation 60
    path = tmp_path / "small.bvh"
    path.write_text(_small_cmu_bvh(frames.tolist()))
    m = load_bvh(path, rest_joints=REST, floor_z=0.0)
    assert m.fps == pytest.approx(30.0) and m.n_frames == 3 and m.source == "bvh" and m.id == "bvh/small"
    # Rest skeleton equals REST, so the left hip's local rotation is the file's, turned to z-up.
    R_file = Rotation.from_euler("ZX", [30.0, 40.0], degrees=True).as_matrix()
    expected = Y_UP_TO_Z_UP @ R_file @ Y_UP_TO_Z_UP.T
    np.testing.assert_allclose(axis_angle_to_matrix(m.body_pose[1, J["left_hip"] - 1]), expected, atol=1e-6)
    wrong_order = Y_UP_TO_Z_UP @ Rotation.from_euler("XZ", [40.0, 30.0], degrees=True).as_matrix() @ Y_UP_TO_Z_UP.T
    assert np.abs(expected - wrong_order).max() > 0.05  # the order matters, so the check above means something
    knee = axis_angle_to_matrix(m.body_pose[2, J["left_knee"] - 1])
    np.testing.assert_allclose(knee, Rotation.from_euler("x", 60.0, degrees=True).as_matrix(), atol=1e-6)
    # Root translation: file z (cm) is world -y (m); unmapped SMPL joints keep local identity.
    np.testing.assert_allclose(m.transl[:, 1] - m.transl[0, 1], [0.0, -0.1, -0.2], atol=1e-9)
    np.testing.assert_allclose(m.transl[:, 0] - m.transl[0, 0], [0.0, 0.0, 0.05], atol=1e-9)
    np.testing.assert_allclose(m.body_pose[:, J["left_shoulder"] - 1], 0.0, atol=1e-12)


def test_bvh_round_trip(tmp_path):
    m = random_motion(np.random.default_rng(7), T=24, fps=30.0, scale=0.6)
    m = put_on_ground(m, REST, floor_z=0.0)
    for order in ("ZXY", "XYZ", "YZX"):
        path = tmp_path / f"rt_{order}.bvh"
        write_bvh(path, m, REST, channel_order=order)
        back = load_bvh(path, rest_joints=REST, floor_z=0.0, level=False)
        np.testing.assert_allclose(axis_angle_to_matrix(back.global_orient), axis_angle_to_matrix(m.global_orient),
                                   atol=1e-6)
        np.testing.assert_allclose(axis_angle_to_matrix(back.body_pose), axis_angle_to_matrix(m.body_pose), atol=1e-6)
        np.testing.assert_allclose(back.transl, m.transl, atol=1e-6)


def test_bvh_round_trip_keeps_every_frame(tmp_path):
    """300 frames written are 300 frames read (issue 16: 299 came back). The writer's frame time reads
    back as exactly 1/fps; a file with a rounded frame time (9 decimals, as the writer used to write)
    is still read at its rate, not resampled to one frame fewer."""
    m = put_on_ground(random_motion(np.random.default_rng(3), T=300, fps=30.0, scale=0.6), REST, floor_z=0.0)
    path = tmp_path / "long.bvh"
    write_bvh(path, m, REST)
    back = load_bvh(path, rest_joints=REST, floor_z=0.0, level=False)
    assert back.n_frames == 300 and back.fps == 30.0
    np.testing.assert_allclose(back.transl, m.transl, atol=1e-6)
    text = path.read_text()
    line = next(ln for ln in text.splitlines() if ln.startswith("Frame Time:"))
    assert float(line.split(":", 1)[1]) == 1.0 / 30.0  # the shortest repr: exact
    path.write_text(text.replace(line, "Frame Time: 0.033333333"))
    back = load_bvh(path, rest_joints=REST, floor_z=0.0, level=False)
    assert back.n_frames == 300 and back.fps == 30.0
    np.testing.assert_allclose(axis_angle_to_matrix(back.body_pose), axis_angle_to_matrix(m.body_pose), atol=1e-6)


def test_bvh_unknown_joint_and_truncation(tmp_path):
    frames = np.zeros((2, N_CHANNELS)).tolist()
    text = _small_cmu_bvh(frames)
    bad = tmp_path / "unknown.bvh"
    bad.write_text(text.replace("JOINT Neck", "JOINT Tail_01"))
    with pytest.raises(HCMInputError, match=r"unknown\.bvh.*'Tail_01'"):
        load_bvh(bad, rest_joints=REST, floor_z=0.0)
    # The same file loads when a name map says what the joint is.
    from hcm.motion.bvh import DEFAULT_NAME_MAP

    m = load_bvh(bad, rest_joints=REST, floor_z=0.0, name_map={**DEFAULT_NAME_MAP, "Tail_01": "neck"})
    assert m.n_frames == 2
    cut = tmp_path / "cut.bvh"
    cut.write_text(text[: text.rindex(" ")])
    with pytest.raises(FormatError, match=r"cut\.bvh.*truncated"):
        load_bvh(cut, rest_joints=REST, floor_z=0.0)
    nan = tmp_path / "nan.bvh"
    nan.write_text(text.rsplit("\n", 2)[0] + "\n" + " ".join(["nan"] * N_CHANNELS) + "\n")
    with pytest.raises(FormatError, match=r"nan\.bvh.*NaN"):
        load_bvh(nan, rest_joints=REST, floor_z=0.0)


# ---------------------------------------------------------------- AMASS


def _amass_npz(path: Path, width: int, T: int = 12, rate_key: str = "mocap_framerate") -> np.ndarray:
    rng = np.random.default_rng(5)
    poses = np.zeros((T, width))
    poses[:, 0] = np.pi / 2  # AMASS roots carry SMPL's y-up -> z-up turn
    poses[:, 3 * J["left_knee"]] = np.linspace(0.0, 1.0, T)  # knee flexion about SMPL's x axis
    poses[:, 66:] = rng.normal(0, 0.3, size=(T, width - 66))  # hands/face: must not leak in (SMPL-H/X)
    trans = np.stack([np.linspace(0, 1, T), np.zeros(T), np.full(T, 0.9)], axis=1)
    np.savez(path, poses=poses, trans=trans, betas=np.zeros(16), gender="neutral", **{rate_key: 60.0})
    return poses


@pytest.mark.parametrize("width,rate_key", [(156, "mocap_framerate"), (165, "mocap_frame_rate"), (72, "mocap_framerate")])
def test_amass_like_npz_loads(tmp_path, width, rate_key):
    path = tmp_path / f"clip_{width}.npz"
    poses = _amass_npz(path, width, rate_key=rate_key)
    m = load_amass(path, rest_joints=REST, floor_z=0.0)
    assert m.source == "amass" and m.id == f"amass/clip_{width}" and m.fps == 30.0 and m.n_frames == 6
    # The root turn from SMPL's rest frame is absorbed: the body stands upright.
    np.testing.assert_allclose(axis_angle_to_matrix(m.global_orient), np.tile(np.eye(3), (6, 1, 1)), atol=1e-9)
    # SMPL's x axis is the body's left-right axis in both frames: the knee flexion carries over.
    np.testing.assert_allclose(m.body_pose[:, J["left_knee"] - 1, 0], np.linspace(0, 1, 12)[::2], atol=1e-9)
    hands = m.body_pose[:, [J["left_hand"] - 1, J["right_hand"] - 1]]
    if width == 72:  # SMPL's own hand joints are kept, re-expressed in the body's rest frame
        from hcm.motion.amass import rest_frame_to_smpl

        Q = rest_frame_to_smpl(REST)
        expected = Q.T @ axis_angle_to_matrix(poses[::2, 66:72].reshape(6, 2, 3)) @ Q
        np.testing.assert_allclose(axis_angle_to_matrix(hands), expected, atol=1e-9)
        assert np.abs(hands).max() > 0.1
    else:
        assert np.all(hands == 0.0)
    np.testing.assert_allclose(m.transl[:, 0] - m.transl[0, 0], np.linspace(0, 1, 12)[::2], atol=1e-9)
    j = motion_joints(m, REST)
    assert j[:, list(FOOT_JOINTS), 2].min() >= -1e-9


def test_amass_bad_input(tmp_path):
    path = tmp_path / "nan.npz"
    _amass_npz(path, 156)
    with np.load(path) as z:
        data = {k: z[k] for k in z.files}
    data["poses"][3, 10] = np.nan
    np.savez(path, **data)
    with pytest.raises(FormatError, match=r"nan\.npz.*'poses'.*NaN"):
        load_amass(path, rest_joints=REST, floor_z=0.0)
    data["poses"] = np.zeros((5, 100))
    np.savez(path, **data)
    with pytest.raises(FormatError, match=r"'poses'.*\(5, 100\)"):
        load_amass(path, rest_joints=REST, floor_z=0.0)
    del data["mocap_framerate"]
    data["poses"] = np.zeros((5, 156))
    np.savez(path, **data)
    with pytest.raises(FormatError, match="mocap_framerate"):
        load_amass(path, rest_joints=REST, floor_z=0.0)
