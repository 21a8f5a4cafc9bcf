"""PACE's problem: the observations as tensors, and the initialisation of paper §3.1.

Only the observations are read (tracks, SLAM, the given intrinsics); never the dataset.

Frames and windows: each track covers the span from its first to its last observed frame; the spans of
all tracks lie end to end on one *flat* frame axis, cut into the prior's 128-frame windows with 16 frames
of overlap (:mod:`baselines.prior.windows`). Frames of a span without an observation are gaps: no data
term sees them, the prior fills them.

Initialisation (the paper's §3.1, and the choices it leaves open, in docs/pace.md):

* ``R0``: the rotation that takes the mean body up-axis of every detection (the SLAM rotation times the
  detector's camera-frame root, applied to +Z) to +Z, the least rotation that does so (the world's yaw
  is free);
* world root orientation ``Φ_t = R0 R_t Φ^c_t``; local pose from the detector; gaps take the nearest
  observed frame's values; per window, the heading of its first frame is removed (the prior's canonical
  frame) and kept as the window's yaw, and the windows are encoded into ``z_Φ``, ``z_θ`` (``encode``);
* shape ``β``: the median of the per-frame phenotypes;
* root trajectory: the translation network on the *decoded* motion (rotated into the world by the yaw),
  its steps and height scaled by the person's leg length over the training skeleton's;
* ``s``, ``h0`` and each track's start: one linear least-squares fit that makes the camera-frame pelvis,
  carried into the world by the camera, land on that trajectory (horizontal and vertical), so the people
  stand on z = 0. A camera that does not move leaves ``s`` free: a weak pull to 1 then decides it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import torch
from torch import Tensor

from baselines.prior.api import MotionPrior
from baselines.prior.data import heading_yaw, rest_axes, rot_z
from baselines.prior.windows import WindowLayout, layout, overlap_pairs, stitch
from hcm.errors import HCMInputError
from hcm.geometry import axis_angle_to_matrix
from hcm.io.observations import SequenceObservations
from hcm.torch_index import take

#: HCM-24 ankles (the leg length is pelvis height over the ankles).
_ANKLES = (7, 8)


@dataclass
class PaceProblem:
    """Everything PACE optimises against, as tensors on one device (float ``dtype``).

    Shapes: T frames, K tracks, F flat frames (all spans), N windows of W = 128 frames, M observed track
    frames, Q point observations kept for E_PCL.
    """

    name: str
    n_frames: int
    image_size: tuple[int, int]
    track_ids: list[int]
    span_start: list[int]            # first video frame of each span
    lay: WindowLayout
    flat_frame: Tensor               # (F,) video frame of each flat frame
    flat_track: Tensor               # (F,) track of each flat frame
    smooth_valid: Tensor             # (F - 2,) bool: flat frames t-1, t, t+1 of one track
    K: Tensor                        # (T, 3, 3)
    R_slam: Tensor                   # (T, 3, 3) camera-to-world, SLAM frame
    t_slam: Tensor                   # (T, 3)
    # observed track frames
    obs_flat: Tensor                 # (M,) flat frame
    obs_frame: Tensor                # (M,) video frame
    keypoints: Tensor                # (M, 24, 2)
    confidence: Tensor               # (M, 24), zero below min_confidence
    # per window (dense over the span, gaps filled)
    local_obs: Tensor                # (N, W, 23, 3, 3) the detector's local pose
    pose_weight: Tensor              # (N, W) stitch weight where observed, else 0
    pairs: tuple[Tensor, Tensor, Tensor, Tensor]
    # prior latents at initialisation and the encoder's Gaussian
    z_root0: Tensor
    z_local0: Tensor
    mu_root: Tensor
    sigma_root: Tensor
    mu_local: Tensor
    sigma_local: Tensor
    yaw0: Tensor                     # (N,) heading of each window's first frame
    beta0: Tensor                    # (K, 6) median phenotype
    # camera transform and starts at initialisation
    R0_init: Tensor                  # (3, 3)
    log_s0: float
    h0_init: float
    start0: Tensor                   # (K, 2)
    # SLAM points for E_PCL (observations outside every person box)
    points: Tensor                   # (P, 3) SLAM frame
    pcl_frame: Tensor                # (Q,)
    pcl_point: Tensor                # (Q,)
    pcl_uv: Tensor                   # (Q, 2)
    pcl_median_depth_slam: float     # median depth of those observations in their SLAM cameras (SLAM units)
    report: dict

    @property
    def n_tracks(self) -> int:
        return len(self.track_ids)


def _fill_nearest(frames: np.ndarray, span: int) -> np.ndarray:
    """``(span,)`` index into ``frames`` (sorted, relative to the span start) of the nearest observation."""
    t = np.arange(span)
    right = np.clip(np.searchsorted(frames, t), 0, len(frames) - 1)
    left = np.clip(right - 1, 0, len(frames) - 1)
    return np.where(np.abs(frames[left] - t) <= np.abs(frames[right] - t), left, right)


def align_to_up(u: np.ndarray) -> np.ndarray:
    """The least rotation ``(3, 3)`` taking unit ``u`` to +Z."""
    z = np.array([0.0, 0.0, 1.0])
    v = np.cross(u, z)
    c = float(u @ z)
    if np.linalg.norm(v) < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    Kx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + Kx + Kx @ Kx / (1.0 + c)


def leg_length(rest_joints: Tensor) -> Tensor:
    """Rest pelvis height over the mean ankle ``(...)`` of skeletons ``(..., 24, 3)``: the scale the
    translation network's steps and heights are moved to a body of another size by."""
    return rest_joints[..., 0, 2] - (rest_joints[..., _ANKLES[0], 2] + rest_joints[..., _ANKLES[1], 2]) / 2


def fittable_tracks(obs: SequenceObservations, *, min_confidence: float) -> tuple[list, list[int]]:
    """The tracks PACE fits and the ids of those it leaves out: a track without one keypoint at
    ``min_confidence`` (the detector never saw a joint of a person a few pixels tall) has no E_2D and
    nothing to place it by, so it is left out of the optimisation and of the prediction (the evaluator
    counts it as a missed person) instead of the whole sequence being refused."""
    keep = [t for t in obs.tracks if (t.keypoints_2d[..., 2] >= min_confidence).any()]
    kept = {t.track_id for t in keep}
    return keep, [int(t.track_id) for t in obs.tracks if t.track_id not in kept]


def check_observations(obs: SequenceObservations, *, min_confidence: float) -> None:
    """Refuse observations PACE cannot use, with one line naming the part."""
    where = f"{obs.name}"
    if obs.slam is None:
        raise HCMInputError(f"{where}: no slam.npz; PACE needs the SLAM cameras and points")
    check_tracks(obs, min_confidence=min_confidence, who="PACE")
    if len(obs.K) != len(obs.slam.R_wc):
        raise HCMInputError(f"{where}: intrinsics.npz has {len(obs.K)} frames but slam.npz has {len(obs.slam.R_wc)}")


def check_tracks(obs: SequenceObservations, *, min_confidence: float, who: str) -> None:
    """Refuse what no method on PACE's model can fit, with one line naming the part (``who``: the
    method, for the message): no intrinsics, no track, no track with a confident keypoint, a track whose
    frames do not increase or lie outside the intrinsics' frames."""
    K = getattr(obs, "K", None)
    if K is None:
        raise HCMInputError(f"{obs.name}: no intrinsics.npz; {who} needs the per-frame intrinsics K the method is given")
    if not obs.tracks:
        raise HCMInputError(f"{obs.name}: tracks.npz has no track; {who} has nobody to fit")
    if not fittable_tracks(obs, min_confidence=min_confidence)[0]:
        raise HCMInputError(f"{obs.name}: no track has a keypoint with confidence >= {min_confidence}; "
                            f"{who} has nobody to fit")
    for t in obs.tracks:
        if len(t.frames) > 1 and np.any(np.diff(t.frames) <= 0):
            raise HCMInputError(f"{obs.name}: track {t.track_id}: frames are not strictly increasing")
        if len(t.frames) and (t.frames[0] < 0 or t.frames[-1] >= len(K)):
            raise HCMInputError(f"{obs.name}: track {t.track_id}: frames outside the {len(K)} frames of intrinsics.npz")


def ground_height_slam(points: np.ndarray, R0: np.ndarray) -> float | None:
    """The first camera's height over the ground in SLAM units: minus the 10th percentile of the SLAM
    points' heights after ``R0`` (the ground is the lowest surface a camera films), or None with fewer
    than 20 points below the camera."""
    if len(points) == 0:
        return None
    z = points @ R0[2]
    below = z[z < 0]
    if len(below) < 20:
        return None
    return float(-np.percentile(below, 10))


def placement_rows(Q: np.ndarray, Z: np.ndarray, pelvis_cam: np.ndarray, R_slam: np.ndarray, t_slam: np.ndarray,
                   R0: np.ndarray, track: int, n_tracks: int) -> tuple[np.ndarray, np.ndarray]:
    """Rows ``A x = b`` of one track for ``x = [s, h0, start_1 (2), …, start_K (2)]``: at each observed
    frame, the camera-frame pelvis carried into the world, ``R0 (R_t c + s T_t) + h0 e_z``, equals the
    trajectory's pelvis ``(start + Q, Z)``.

    Shapes: ``Q (n, 2)`` horizontal displacement from the track's first frame, ``Z (n,)`` pelvis height,
    ``pelvis_cam (n, 3)``, ``R_slam (n, 3, 3)``, ``t_slam (n, 3)`` (camera-to-world, SLAM frame), ``R0 (3, 3)``.
    """
    a = np.einsum("ij,tjk,tk->ti", R0, R_slam, pelvis_cam)                 # R0 R_t c
    ts = t_slam @ R0.T                                                      # R0 T_t
    n = len(Q)
    A = np.zeros((3 * n, 2 + 2 * n_tracks))
    A[0::3, 0], A[1::3, 0], A[2::3, 0] = ts[:, 0], ts[:, 1], ts[:, 2]
    A[2::3, 1] = 1.0
    A[0::3, 2 + 2 * track] = -1.0
    A[1::3, 3 + 2 * track] = -1.0
    b = np.zeros(3 * n)
    b[0::3] = Q[:, 0] - a[:, 0]
    b[1::3] = Q[:, 1] - a[:, 1]
    b[2::3] = Z - a[:, 2]
    return A, b


def solve_placement(rows_A: list[np.ndarray], rows_b: list[np.ndarray], n_tracks: int,
                     ground_slam: float | None) -> tuple[float, float, np.ndarray, dict]:
    """Least squares for ``x = [s, h0, start_1 (2), …, start_K (2)]`` with Huber reweighting (0.5 m).

    Besides the per-frame rows, one row ``s · h_slam = h0`` says the first camera stands as high over the
    SLAM points' ground as over the people's feet. It weighs as one frame's row: the points' ground is
    rough (a tilt error of ``R0`` of a degree moves distant points by more than the camera's height), so it
    only decides ``s`` when the camera barely moves and nothing else does. Without points, a weak pull of
    ``s`` to 1 does."""
    A = np.concatenate(rows_A)
    b = np.concatenate(rows_b)
    n = A.shape[1]
    pull = np.zeros((1, n))
    if ground_slam is not None:
        pull[0, 0], pull[0, 1] = ground_slam, -1.0
        target = 0.0
    else:
        pull[0, 0] = 1e-3 * np.sqrt(len(A) / 3.0)  # a thousandth of the frames' weight: no bias where they speak
        target = pull[0, 0]
    A_all = np.concatenate([A, pull])
    b_all = np.concatenate([b, [target]])
    w = np.ones(len(A_all))
    for _ in range(5):
        x, *_ = np.linalg.lstsq(A_all * w[:, None], b_all * w, rcond=None)
        r = np.abs(A_all @ x - b_all)
        w = np.sqrt(np.where(r <= 0.5, 1.0, 0.5 / np.maximum(r, 1e-12)))
        w[-1] = 1.0
    if not x[0] > 1e-6:  # a zero or negative scale is meaningless: keep the SLAM's and fit the rest to it
        keep = np.arange(1, n)
        x_rest, *_ = np.linalg.lstsq(A[:, keep] * w[:-1, None], (b - A[:, 0]) * w[:-1], rcond=None)
        fallback = f"fitted s = {x[0]:.4g} <= 0; s = 1 kept"
        x = np.concatenate([[1.0], x_rest])
    else:
        fallback = None
    s = float(x[0])
    resid = A @ x - b
    info = {"fit_rows": int(len(A)), "fit_residual_median_m": float(np.median(np.abs(resid))),
            "ground_height_slam": ground_slam,
            "camera_motion_slam": float(np.linalg.norm(A[:, 0]))}
    if fallback:
        info["scale_fallback"] = fallback
    return s, float(x[1]), x[2:].reshape(n_tracks, 2), info


@dataclass
class TrackMotion:
    """The people's initial motion, shared by PACE and the methods built on its model (GLAMR-style):
    the tracks on the flat frame axis, the detector's poses cut into the prior's windows and encoded, and
    the translation network's trajectory of the decoded motion. numpy float64 unless said.

    Shapes: K tracks, F flat frames, N windows of W frames, M observed track frames.
    """

    tracks: list                     # the ObservedTracks, by track id
    spans: list[int]
    lay: WindowLayout                # float64 weights, CPU
    flat_frame: np.ndarray           # (F,) video frame of each flat frame
    flat_track: np.ndarray           # (F,)
    observed: np.ndarray             # (F,) bool
    local_w: Tensor                  # (N, W, 23, 3, 3) float64, the detector's local pose (gaps filled)
    latents: dict[str, Tensor]       # mu_root, logvar_root, mu_local, logvar_local (N, latent) float64
    yaw0: Tensor                     # (N,) float64
    beta0: np.ndarray                # (K, 6) median phenotype in [0, 1]
    rest_tracks: Tensor              # (K, 24, 3) float64 rest joints of each track's shape
    ratio: np.ndarray                # (K,) leg length over the training skeleton's (1 with a body-conditioned prior)
    velocity: np.ndarray             # (F, 3) m/frame of the training skeleton
    height: np.ndarray               # (F,)
    rest0_prior_z: float             # the training skeleton's rest pelvis height
    obs_flat: np.ndarray             # (M,)
    obs_frame: np.ndarray            # (M,)
    keypoints: np.ndarray            # (M, 24, 2)
    confidence: np.ndarray           # (M, 24), zero below min_confidence

    def trajectory(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Track ``k``'s pelvis path from the translation network, moved to its body by the leg ratio:
        ``Q (span, 2)`` horizontal displacement from the span's first frame, ``Z (span,)`` height."""
        off = int(self.lay.offsets[k])
        sl = slice(off, off + self.spans[k])
        v = self.velocity[sl, :2] * self.ratio[k]
        Q = np.concatenate([np.zeros((1, 2)), np.cumsum(v[:-1], axis=0)])
        return Q, self.ratio[k] * (self.rest0_prior_z + self.height[sl])

    def pelvis_cam(self, k: int) -> np.ndarray:
        """``(Tk, 3)`` track ``k``'s camera-frame pelvis at its observed frames (the detector's root
        translation plus the rest pelvis of the track's shape)."""
        return self.tracks[k].cam_transl + self.rest_tracks[k, 0].numpy()


def track_motion(tracks: list, R0: np.ndarray, R_cam: np.ndarray, prior: MotionPrior, body, config) -> TrackMotion:
    """The people's initial motion with the cameras' rotations ``R0 @ R_cam[t]`` (camera-to-world,
    ``R0 (3, 3)``, ``R_cam (T, 3, 3)``): world root orientation ``R0 R_t Φ^c_t``, gaps filled by the
    nearest observed frame, each window canonicalised by its first heading and encoded; the translation
    network on the decoded windows (see the module docstring)."""
    tracks = sorted(tracks, key=lambda t: t.track_id)
    spans = [int(tr.frames[-1] - tr.frames[0] + 1) for tr in tracks]
    lay = layout(spans)
    offsets = lay.offsets.numpy()
    flat_frame = np.concatenate([np.arange(tr.frames[0], tr.frames[-1] + 1) for tr in tracks])
    flat_track = lay.flat_track().numpy()

    root_world = np.zeros((lay.n_frames, 3, 3))
    local = np.zeros((lay.n_frames, 23, 3, 3))
    observed = np.zeros(lay.n_frames, dtype=bool)
    beta0 = np.zeros((len(tracks), 6))
    obs_flat, obs_frame, kps, confs = [], [], [], []
    for k, tr in enumerate(tracks):
        rel = tr.frames - tr.frames[0]
        near = _fill_nearest(rel, spans[k])
        f_near = tr.frames[near]
        Rc = axis_angle_to_matrix(tr.cam_global_orient)[near]
        sl = slice(offsets[k], offsets[k] + spans[k])
        root_world[sl] = np.einsum("ij,tjk,tkl->til", R0, R_cam[f_near], Rc)
        local[sl] = axis_angle_to_matrix(tr.body_pose)[near]
        observed[offsets[k] + rel] = True
        beta0[k] = np.median(tr.phenotype, axis=0)
        obs_flat.append(offsets[k] + rel)
        obs_frame.append(tr.frames)
        kps.append(tr.keypoints_2d[..., :2])
        conf = tr.keypoints_2d[..., 2].copy()
        conf[conf < config.min_confidence] = 0.0
        confs.append(conf)
    beta0 = np.clip(beta0, 0.0, 1.0)

    f64 = torch.float64
    with torch.no_grad():
        rest_tracks = body.rest_joints_torch(torch.as_tensor(beta0, dtype=body.dtype, device=body.device)).cpu().to(f64)
    rest_prior = prior.rest_joints.detach().cpu().to(f64)
    forward, _ = rest_axes(rest_prior)
    forward_t = torch.as_tensor(forward, dtype=f64)

    # Windows of the initial world motion, canonicalised by each window's first heading, encoded.
    root_w = torch.as_tensor(root_world, dtype=f64)[lay.index]            # (N, W, 3, 3)
    local_w = torch.as_tensor(local, dtype=f64)[lay.index]
    yaw0 = heading_yaw(root_w[:, 0], rest_forward=forward_t)              # (N,)
    root_c = rot_z(-yaw0)[:, None] @ root_w
    prior_dev = prior.device
    with torch.no_grad():
        lat = prior.encode(root_c.to(prior_dev, torch.float32), local_w.to(prior_dev, torch.float32))
        lat = {k: v.detach().cpu().to(f64) for k, v in lat.items()}
        dec = prior.decode(lat["mu_root"].to(prior_dev, torch.float32), lat["mu_local"].to(prior_dev, torch.float32))
        root_dec = rot_z(yaw0)[:, None] @ dec["root_orient"].cpu().to(f64)
        # A body-conditioned network reads each person's own skeleton and walks their steps; the first
        # networks were trained on one skeleton, whose steps and heights the leg ratio rescales.
        own = take(rest_tracks, lay.track).to(prior_dev, torch.float32) if prior.body_conditioned else None
        tr_out = prior.translate(root_dec.to(prior_dev, torch.float32), dec["local_rot"].to(prior_dev, torch.float32),
                                 rest_joints=own)
    if prior.body_conditioned:
        ratio = np.ones(len(rest_tracks))
    else:
        ratio = (leg_length(rest_tracks) / leg_length(rest_prior)).numpy()   # (K,)
    vel = stitch(tr_out["velocity"].cpu().to(f64), lay).numpy()          # (F, 3) m/frame, training skeleton
    height = stitch(tr_out["height"].cpu().to(f64), lay).numpy()         # (F,)
    rest0_prior_z = float(rest_prior[0, 2])
    return TrackMotion(
        tracks=tracks, spans=spans, lay=lay, flat_frame=flat_frame, flat_track=flat_track, observed=observed,
        local_w=local_w, latents=lat, yaw0=yaw0, beta0=beta0, rest_tracks=rest_tracks, ratio=ratio,
        velocity=vel, height=height, rest0_prior_z=rest0_prior_z, obs_flat=np.concatenate(obs_flat),
        obs_frame=np.concatenate(obs_frame), keypoints=np.concatenate(kps), confidence=np.concatenate(confs))


def image_size_of(obs: SequenceObservations, K: np.ndarray) -> tuple[int, int]:
    """The observations' image size, or the one the principal point of ``K (T, 3, 3)`` implies."""
    if obs.image_size is not None:
        return obs.image_size
    return int(round(2 * (K[0, 0, 2] + 0.5))), int(round(2 * (K[0, 1, 2] + 0.5)))


def assemble_problem(name: str, motion: TrackMotion, *, K: np.ndarray, image_size: tuple[int, int],
                     R_cam: np.ndarray, t_cam: np.ndarray, R0: np.ndarray, scale: float, h0: float,
                     starts: np.ndarray, points: np.ndarray, point_obs: np.ndarray, pcl_depth: float,
                     report: dict, config, device: torch.device | str, dtype: torch.dtype) -> PaceProblem:
    """A :class:`PaceProblem` from the people's motion, the cameras ``R_cam (T, 3, 3)``, ``t_cam (T, 3)``
    (camera-to-world in their own frame) with the transform ``R0``, ``scale``, ``h0``, the tracks'
    ``starts (K, 2)`` and E_PCL's points ``(P, 3)`` and observations ``(Q, 4)`` (frame, point, u, v)."""
    lay = motion.lay
    f64 = torch.float64
    pose_weight = (lay.weight * torch.as_tensor(motion.observed)[lay.index]).to(f64)
    seg = motion.flat_track
    smooth_valid = (seg[2:] == seg[1:-1]) & (seg[1:-1] == seg[:-2])
    sig = lambda lv: torch.clamp(torch.exp(0.5 * lv), min=config.vae_min_sigma)  # noqa: E731
    to = lambda x, dt=dtype: torch.as_tensor(np.asarray(x) if not isinstance(x, Tensor) else x).to(device=device, dtype=dt)  # noqa: E731
    long = torch.long
    lat = motion.latents
    pairs = tuple(p.to(device) for p in overlap_pairs(lay))
    return PaceProblem(
        name=name, n_frames=len(R_cam), image_size=(int(image_size[0]), int(image_size[1])),
        track_ids=[t.track_id for t in motion.tracks],
        span_start=[int(t.frames[0]) for t in motion.tracks], lay=lay.to(device, dtype),
        flat_frame=to(motion.flat_frame, long), flat_track=to(motion.flat_track, long),
        smooth_valid=to(smooth_valid, torch.bool),
        K=to(K), R_slam=to(R_cam), t_slam=to(t_cam),
        obs_flat=to(motion.obs_flat, long), obs_frame=to(motion.obs_frame, long),
        keypoints=to(motion.keypoints), confidence=to(motion.confidence),
        local_obs=to(motion.local_w), pose_weight=to(pose_weight), pairs=pairs,
        z_root0=to(lat["mu_root"]), z_local0=to(lat["mu_local"]),
        mu_root=to(lat["mu_root"]), sigma_root=to(sig(lat["logvar_root"])),
        mu_local=to(lat["mu_local"]), sigma_local=to(sig(lat["logvar_local"])),
        yaw0=to(motion.yaw0), beta0=to(motion.beta0), R0_init=to(R0), log_s0=float(np.log(scale)), h0_init=h0,
        start0=to(starts), points=to(points), pcl_frame=to(point_obs[:, 0], long), pcl_point=to(point_obs[:, 1], long),
        pcl_uv=to(point_obs[:, 2:4]), pcl_median_depth_slam=pcl_depth, report=report,
    )


def build_problem(obs: SequenceObservations, prior: MotionPrior, body, config, *, device: torch.device | str = "cpu",
                  dtype: torch.dtype = torch.float32) -> PaceProblem:
    """The problem and its initialisation from one sequence's observations (see the module docstring)."""
    check_observations(obs, min_confidence=config.min_confidence)
    fitted, left_out = fittable_tracks(obs, min_confidence=config.min_confidence)
    obs = replace(obs, tracks=fitted)
    slam = obs.slam
    T = len(slam.R_wc)
    K_np = np.asarray(obs.K, dtype=np.float64)
    R_s, t_s = np.asarray(slam.R_wc, np.float64), np.asarray(slam.t_wc, np.float64)
    tracks = sorted(obs.tracks, key=lambda t: t.track_id)

    # R0: the mean detected up-axis to +Z.
    ups = []
    for tr in tracks:
        Rc = axis_angle_to_matrix(tr.cam_global_orient)
        ups.append(np.einsum("tij,tjk->tik", R_s[tr.frames], Rc)[:, :, 2])
    u = np.concatenate(ups).mean(0)
    R0 = align_to_up(u / np.linalg.norm(u))
    motion = track_motion(tracks, R0, R_s, prior, body, config)

    # s, h0, starts: the camera-frame pelvis carried into the world lands on the network's trajectory.
    rows_A, rows_b = [], []
    for k, tr in enumerate(tracks):
        Q, Z = motion.trajectory(k)
        rel = tr.frames - tr.frames[0]
        A, bvec = placement_rows(Q[rel], Z[rel], motion.pelvis_cam(k), R_s[tr.frames], t_s[tr.frames], R0, k,
                                 len(tracks))
        rows_A.append(A)
        rows_b.append(bvec)
    pts = np.asarray(slam.points, np.float64).reshape(-1, 3)
    s, h0, starts, fit_info = solve_placement(rows_A, rows_b, len(tracks), ground_height_slam(pts, R0))

    # E_PCL observations: outside every observed person box of their frame.
    po = np.asarray(slam.point_obs, np.float64).reshape(-1, 4)
    keep = np.ones(len(po), dtype=bool)
    if len(po):
        f = po[:, 0].astype(int)
        for tr in tracks:
            box = np.full((T, 4), np.nan)
            box[tr.frames] = tr.bbox
            b = box[f]
            inside = (po[:, 2] >= b[:, 0]) & (po[:, 2] <= b[:, 2]) & (po[:, 3] >= b[:, 1]) & (po[:, 3] <= b[:, 3])
            keep &= ~inside
    po = po[keep]
    pcl_depth = 1.0
    if len(po):  # the map's own depth scale, so E_PCL's depth floor means the same in any SLAM's unit
        f, i = po[:, 0].astype(int), po[:, 1].astype(int)
        z_cam = np.einsum("qj,qj->q", pts[i] - t_s[f], R_s[f][:, :, 2])        # (R_wc^T (X - t))_z
        if (z_cam > 0).any():
            pcl_depth = float(np.median(z_cam[z_cam > 0]))

    report = {"tracks_left_out": left_out,  # no keypoint at min_confidence (fittable_tracks)
              "R0_init": R0.tolist(), "scale_init": s, "h0_init": h0, "n_windows": motion.lay.n_windows,
              "n_flat_frames": motion.lay.n_frames, "leg_ratio": motion.ratio.tolist(), "pcl_observations": int(len(po)),
              "pcl_observations_in_boxes": int((~keep).sum()),
              "pcl_median_depth_slam": pcl_depth, **fit_info}
    return assemble_problem(obs.name, motion, K=K_np, image_size=image_size_of(obs, K_np), R_cam=R_s, t_cam=t_s,
                            R0=R0, scale=s, h0=h0, starts=starts, points=pts, point_obs=po, pcl_depth=pcl_depth,
                            report=report, config=config, device=device, dtype=dtype)
