"""PACE's variables and the forward pass from them to world joints, cameras and the energy terms.

Variables (groups of :data:`~baselines.pace.config.VARIABLE_GROUPS`):

* ``camera_transform``: ``log_s`` (SLAM-to-metric scale), ``h0`` (first camera's height), ``r0`` (an
  axis-angle correction of the initial ``R0``);
* ``start``: each track's first pelvis position on the ground plane (xy);
* ``shape``: each track's phenotype β;
* ``root``: each window's ``z_Φ`` and heading (yaw); ``local``: each window's ``z_θ``;
* ``camera``: per-frame corrections ``dr_t`` (axis-angle) and ``dT_t`` (metres);
* ``camera_scale``: ``log_s`` and ``h0`` alone (the SLAM's rotations kept).

Camera-to-world of frame t: ``R_t = Exp(r0) R0 Exp(dr_t) R^slam_t`` and
``T_t = Exp(r0) R0 (s T^slam_t + dT_t) + h0 e_z``; SLAM points land at ``Exp(r0) R0 s X^slam + h0 e_z``.

Human motion of window w: the decoder gives the canonical root and local rotations from ``(z_Φ, z_θ)``;
the root is turned by the window's yaw into the world; the translation network gives the root velocity
and height, stitched over windows, scaled by the person's leg length over the training skeleton's, and
integrated from the track's start (one trajectory per track, so windows agree on it); forward kinematics
of the person's own rest skeleton (from β) then gives the window's joints, and the windows are stitched.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from baselines.pace import losses
from baselines.pace.config import PaceConfig, Stage
from baselines.pace.problem import PaceProblem, leg_length
from baselines.prior.api import MotionPrior
from baselines.prior.data import CONTACT_JOINTS, rot_z
from baselines.prior.windows import cut, stitch
from hcm.torch_geometry import axis_angle_to_matrix, forward_kinematics
from hcm.torch_index import take, take_pairs

#: The parameter names of each variable group.
GROUP_PARAMS: dict[str, tuple[str, ...]] = {
    "camera_transform": ("log_s", "h0", "r0"),
    "start": ("start",),
    "shape": ("beta",),
    "root": ("z_root", "yaw"),
    "local": ("z_local",),
    "camera": ("dr", "dT"),
    "camera_scale": ("log_s", "h0"),
}


class PaceVariables(nn.Module):
    """The optimised quantities, initialised from a :class:`PaceProblem`."""

    def __init__(self, problem: PaceProblem):
        super().__init__()
        p = problem
        dt, dev = p.K.dtype, p.K.device
        z = lambda *s: nn.Parameter(torch.zeros(*s, dtype=dt, device=dev))  # noqa: E731
        self.log_s = nn.Parameter(torch.tensor([p.log_s0], dtype=dt, device=dev))
        self.h0 = nn.Parameter(torch.tensor([p.h0_init], dtype=dt, device=dev))
        self.r0 = z(3)
        self.start = nn.Parameter(p.start0.clone())
        self.beta = nn.Parameter(p.beta0.clone())
        self.z_root = nn.Parameter(p.z_root0.clone())
        self.yaw = nn.Parameter(p.yaw0.clone())
        self.z_local = nn.Parameter(p.z_local0.clone())
        self.dr = z(p.n_frames, 3)
        self.dT = z(p.n_frames, 3)

    def free(self, stage: Stage) -> list[nn.Parameter]:
        """Set ``requires_grad`` to the stage's variables only; return them."""
        names = {n for g in stage.variables for n in GROUP_PARAMS[g]}
        out = []
        for name, param in self.named_parameters():
            param.requires_grad_(name in names)
            if name in names:
                out.append(param)
        return out


class PaceModel(nn.Module):
    """Forward pass: variables → cameras, world joints and every energy term."""

    def __init__(self, problem: PaceProblem, prior: MotionPrior, body, config: PaceConfig):
        super().__init__()
        self.problem = problem
        self.prior = prior
        self.body = body
        self.config = config
        self.vars = PaceVariables(problem)
        self._decoded: dict[str, Tensor] | None = None
        p = problem
        self._rest_prior = prior.rest_joints.to(device=p.K.device, dtype=p.K.dtype)
        self._leg_prior = leg_length(self._rest_prior)
        # A body-conditioned translation network walks each person on their initial shape's skeleton
        # (β0: fixed, so the stage-1 cache of the decoding stays valid while β moves).
        self._rest_windows = None
        if prior.body_conditioned:
            with torch.no_grad():
                rest0 = body.rest_joints_torch(p.beta0.to(body.dtype), validate=False)
            self._rest_windows = take(rest0.to(prior.device, torch.float32), p.lay.track.to(prior.device))
        self._contact = torch.as_tensor(CONTACT_JOINTS, device=p.K.device)
        self._cam_frames = torch.ones(max(p.n_frames - 2, 0), dtype=torch.bool, device=p.K.device)

    def reset_cache(self) -> None:
        """Forget the cached prior output (a new stage may free the latents)."""
        self._decoded = None

    # ---- pieces ---------------------------------------------------------------------------------
    def camera(self) -> tuple[Tensor, Tensor]:
        """Camera-to-world ``R_wc (T, 3, 3)``, ``t_wc (T, 3)`` of the current variables."""
        v, p = self.vars, self.problem
        R0 = axis_angle_to_matrix(v.r0) @ p.R0_init
        R = R0 @ axis_angle_to_matrix(v.dr) @ p.R_slam
        t = (torch.exp(v.log_s) * p.t_slam + v.dT) @ R0.T
        t = t + torch.stack([torch.zeros_like(v.h0), torch.zeros_like(v.h0), v.h0], -1)
        return R, t

    def pcl_depth_floor(self) -> Tensor:
        """E_PCL's depth floor (m): ``pcl_min_depth`` times the map's median depth, scaled by s with the
        map, so the share of observations it keeps does not change when a stage moves s."""
        return self.config.pcl_min_depth * self.problem.pcl_median_depth_slam * torch.exp(self.vars.log_s.detach())

    def points_world(self) -> Tensor:
        v, p = self.vars, self.problem
        R0 = axis_angle_to_matrix(v.r0) @ p.R0_init
        pts = torch.exp(v.log_s) * p.points @ R0.T
        return pts + torch.stack([torch.zeros_like(v.h0), torch.zeros_like(v.h0), v.h0], -1)

    def decoded(self, *, cache: bool) -> dict[str, Tensor]:
        """The prior's windows: the decoder's canonical root, local rotations and contacts, the root in the
        world (turned by each window's heading), and the translation network's stitched velocity and
        height. Cached while neither the latents nor the headings are optimised (stage 1)."""
        if cache and self._decoded is not None:
            return self._decoded
        p, v = self.problem, self.vars
        dev, dt = self.prior.device, p.K.dtype
        out = self.prior.decode(v.z_root.to(dev, torch.float32), v.z_local.to(dev, torch.float32))
        out = {k: t.to(p.K.device, dt) for k, t in out.items()}
        out["root"] = rot_z(v.yaw)[:, None] @ out["root_orient"]               # (N, W, 3, 3) world
        tr = self.prior.translate(out["root"].to(dev, torch.float32), out["local_rot"].to(dev, torch.float32),
                                  rest_joints=self._rest_windows)
        out["velocity"] = stitch(tr["velocity"].to(p.K.device, dt), p.lay)    # (F, 3)
        out["height"] = stitch(tr["height"].to(p.K.device, dt), p.lay)        # (F,)
        self._decoded = {k: t.detach() for k, t in out.items()} if cache else None
        return out

    def motion(self, *, cache_decoder: bool = False) -> dict[str, Tensor]:
        """World motion of every window and the stitched joints of every flat frame."""
        p, v = self.problem, self.vars
        lay = p.lay
        dec = self.decoded(cache=cache_decoder)
        root, local, vel, height = dec["root"], dec["local_rot"], dec["velocity"], dec["height"]
        # β stays in [0, 1] by projection after each step (optimize.run_stage), not by a clamp here,
        # which would zero its gradient for good once a step overshoots.
        beta = v.beta
        rest = self.body.rest_joints_torch(beta.to(self.body.dtype), validate=False).to(p.K.dtype)  # (K, 24, 3)
        if self._rest_windows is None:
            ratio = leg_length(rest) / self._leg_prior                      # (K,)
        else:  # the network already walked each body's own steps
            ratio = torch.ones(len(rest), dtype=rest.dtype, device=rest.device)
        r_flat = take(ratio, p.flat_track)
        step = vel[:, :2] * r_flat[:, None]
        excl = torch.cumsum(step, 0) - step                                  # exclusive, over all spans
        xy = excl - take(excl, lay.offsets[p.flat_track]) + take(v.start, p.flat_track)
        z = r_flat * (self._rest_prior[0, 2] + height)
        pelvis = torch.cat([xy, z[:, None]], -1)                             # (F, 3)
        rest_w = take(rest, lay.track)                                 # (N, 24, 3)
        transl = cut(pelvis, lay) - rest_w[:, None, 0]                       # (N, W, 3)
        joints_w, _ = forward_kinematics(rest_w[:, None], root, local, transl)  # (N, W, 24, 3)
        joints = stitch(joints_w, lay)                                        # (F, 24, 3)
        return {"root": root, "local": local, "contacts": dec["contacts"], "joints_w": joints_w,
                "joints": joints, "pelvis": pelvis, "rest": rest, "beta": beta}

    # ---- energy ---------------------------------------------------------------------------------
    def energy(self, terms: tuple[str, ...], *, cache_decoder: bool = False) -> tuple[Tensor, dict[str, Tensor], dict]:
        """The weighted sum of ``terms``, each term's value (unweighted) and the forward outputs."""
        cfg, p, v = self.config, self.problem, self.vars
        m = self.motion(cache_decoder=cache_decoder)
        R_wc, t_wc = self.camera()
        vals: dict[str, Tensor] = {}
        if "2d" in terms:
            f = p.obs_frame
            uv, _ = losses.project(take(m["joints"], p.obs_flat), take(R_wc, f), take(t_wc, f), p.K[f])
            vals["2d"] = losses.reprojection(uv, p.keypoints, p.confidence, cfg.sigma_px)
        if "beta" in terms:
            vals["beta"] = losses.shape_prior(m["beta"], p.beta0)
        if "pose" in terms:
            vals["pose"] = losses.pose_prior(m["local"], p.local_obs, p.pose_weight)
        if "smooth" in terms:
            vals["smooth"] = losses.smoothness(m["joints"], p.smooth_valid)
        if "vae" in terms:
            vals["vae"] = (losses.vae_prior(v.z_root, p.mu_root, p.sigma_root)
                           + losses.vae_prior(v.z_local, p.mu_local, p.sigma_local))
        if "consist" in terms:
            wa, fa, wb, fb = p.pairs
            vals["consist"] = losses.consistency(take_pairs(m["joints_w"], wa, fa), take_pairs(m["joints_w"], wb, fb))
        if "contact" in terms or "height" in terms:
            cj = take(m["joints_w"], self._contact, 2)
            valid = p.lay.valid
            if "contact" in terms:
                vals["contact"] = losses.contact_velocity(cj, m["contacts"], valid)
            if "height" in terms:
                vals["height"] = losses.contact_height(cj, m["contacts"], valid, cfg.contact_delta)
        if "pcl" in terms:
            if len(p.pcl_frame):
                f = p.pcl_frame
                X = take(self.points_world(), p.pcl_point)[:, None]                       # (Q, 1, 3)
                uv, zc = losses.project(X, take(R_wc, f), take(t_wc, f), p.K[f])
                w = (zc[:, 0] > self.pcl_depth_floor()).to(uv.dtype)[:, None]
                vals["pcl"] = losses.reprojection(uv, p.pcl_uv[:, None], w, cfg.sigma_px)
            else:
                vals["pcl"] = t_wc.new_zeros(())
        if "cam_smooth" in terms:
            vals["cam_smooth"] = losses.smoothness(t_wc, self._cam_frames) + losses.smoothness(v.dr, self._cam_frames)
        total = sum(cfg.weight(k) * val for k, val in vals.items())
        return total, vals, {**m, "R_wc": R_wc, "t_wc": t_wc}
