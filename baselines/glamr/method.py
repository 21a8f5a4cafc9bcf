"""``hcm-baseline glamr``: a GLAMR-style method (our reading of GLAMR, CVPR 2022, not its code).

    hcm-baseline glamr --obs OBS --out PRED [--steps N] [--lr LR] [--prior WEIGHTS] [--dtype float32|float64]

No SLAM: the observations' ``slam.npz`` is never read (a test runs it with the file removed). Each
person's world motion is the motion prior's decoding of the detector's bodies (which fills the frames a
person is occluded or missed in), its trajectory the translation network's; the camera of every frame
follows from the people it sees (:mod:`baselines.glamr.camera`), shared by all of them; then one global
Adam refinement (GLAMR: 500 iterations at lr 1e-3) of the people's latents, starts, shapes and the
per-frame cameras on the reprojection of every person through the one shared camera, the prior's
terms and smoothness (docs/baselines.md). It is PACE's model (:mod:`baselines.pace.model`) with the
SLAM cameras replaced by the people's and no camera transform or point cloud.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import torch

from baselines.glamr.camera import camera_positions, level_rotations
from baselines.pace.config import PaceConfig, Stage
from baselines.pace.model import PaceModel
from baselines.pace.optimize import Progress, run_stage, snapshot
from baselines.pace.problem import (
    PaceProblem,
    assemble_problem,
    check_tracks,
    fittable_tracks,
    image_size_of,
    track_motion,
)
from baselines.runner import Method, MethodOutput, RunContext
from hcm.errors import HCMInputError
from hcm.geometry import axis_angle_to_matrix
from hcm.io.observations import SequenceObservations

#: The refinement's variables and terms (PACE's names): no camera transform (there is no SLAM frame to
#: move), no E_PCL, no scene terms (GLAMR has none).
REFINE_VARIABLES = ("start", "shape", "root", "local", "camera")
REFINE_TERMS = ("2d", "beta", "pose", "smooth", "vae", "consist", "cam_smooth")


@dataclass(frozen=True)
class GlamrOptions:
    steps: int = 500          # GLAMR's global optimisation: 500 iterations
    lr: float = 1e-3          # at lr 1e-3
    prior_weights: str | None = None
    dtype: str = "float32"

    def __post_init__(self) -> None:
        if self.steps < 0:
            raise HCMInputError(f"glamr: --steps: expected a number >= 0, got {self.steps}")
        if not self.lr > 0:
            raise HCMInputError(f"glamr: --lr: expected a number > 0, got {self.lr}")

    def config(self) -> PaceConfig:
        """PACE's weights with the one refinement stage."""
        return PaceConfig(stages=(Stage("refine", REFINE_VARIABLES, REFINE_TERMS, self.steps, self.lr),))

    def to_dict(self) -> dict[str, Any]:
        return {"steps": self.steps, "lr": self.lr, "prior_weights": self.prior_weights or "shipped",
                "dtype": self.dtype, "config": self.config().to_dict()}


def build_glamr_problem(obs: SequenceObservations, prior, body, config: PaceConfig, *, device="cpu",
                        dtype=torch.float32) -> PaceProblem:
    """The people's motion and the cameras they imply, as a :class:`PaceProblem` whose "SLAM" cameras
    are the people's (scale 1, no transform, no points)."""
    check_tracks(obs, min_confidence=config.min_confidence, who="the GLAMR-style method")  # SLAM is not needed
    fitted, left_out = fittable_tracks(obs, min_confidence=config.min_confidence)
    tracks = sorted(fitted, key=lambda t: t.track_id)
    K_np = np.asarray(obs.K, dtype=np.float64)
    T = len(K_np)
    Rc = [axis_angle_to_matrix(t.cam_global_orient) for t in tracks]
    conf = [np.where(t.keypoints_2d[..., 2] >= config.min_confidence, t.keypoints_2d[..., 2], 0.0).mean(-1)
            for t in tracks]
    R_wc = level_rotations(T, [t.frames for t in tracks], [r[:, :, 2] for r in Rc], conf)
    motion = track_motion(tracks, np.eye(3), R_wc, prior, body, config)
    targets, offsets = [], []
    for k, tr in enumerate(tracks):
        Q, Z = motion.trajectory(k)
        rel = tr.frames - tr.frames[0]
        targets.append(np.concatenate([Q[rel], Z[rel, None]], axis=1))
        offsets.append(np.einsum("tij,tj->ti", R_wc[tr.frames], motion.pelvis_cam(k)))
    centres, starts, info = camera_positions(T, [t.frames for t in tracks], targets, offsets)
    report = {"tracks_left_out": left_out, "n_windows": motion.lay.n_windows, "n_flat_frames": motion.lay.n_frames,
              "leg_ratio": motion.ratio.tolist(), "camera_path_m": float(np.linalg.norm(np.diff(centres, axis=0), axis=1).sum()),
              **info}
    return assemble_problem(obs.name, motion, K=K_np, image_size=image_size_of(obs, K_np), R_cam=R_wc, t_cam=centres,
                            R0=np.eye(3), scale=1.0, h0=0.0, starts=starts, points=np.zeros((0, 3)),
                            point_obs=np.zeros((0, 4)), pcl_depth=1.0, report=report, config=config,
                            device=device, dtype=dtype)


def run_glamr(obs: SequenceObservations, options: GlamrOptions | None = None, *, device: str = "cpu",
              progress: Progress | None = None) -> MethodOutput:
    """The GLAMR-style method on one sequence's observations (SLAM, if present, is not read): the
    prediction after the refinement, ``init`` (the people's cameras before it) as a variant, and a log."""
    from baselines.pace.method import optimiser_parts

    options = options or GlamrOptions()
    obs = replace(obs, slam=None)  # what the method is given: no camera
    t0 = time.perf_counter()
    cfg = options.config()
    tdtype, prior, body = optimiser_parts(obs, prior_weights=options.prior_weights, dtype=options.dtype, device=device)
    problem = build_glamr_problem(obs, prior, body, cfg, device=device, dtype=tdtype)
    model = PaceModel(problem, prior, body, cfg)
    t_init = time.perf_counter() - t0
    init = snapshot(model, obs.tracks)
    stage_log = run_stage(model, cfg.stages[0], progress=progress).to_dict()
    stage_log.pop("camera_transform", None)  # s, h0 and R0 are not variables here
    log = {"sequence": obs.name, "device": str(device), "dtype": options.dtype, "init": problem.report,
           "init_seconds": round(t_init, 3), "stages": [stage_log],
           "wall_seconds": round(time.perf_counter() - t0, 3), "torch_threads": torch.get_num_threads()}
    return MethodOutput(prediction=snapshot(model, obs.tracks), variants={"init": init}, log=log)


# ---- the runner's side ------------------------------------------------------------------------------
def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--steps", type=int, default=500, help="refinement steps (default: GLAMR's 500)")
    p.add_argument("--lr", type=float, default=1e-3, help="refinement learning rate (default: GLAMR's 1e-3)")
    p.add_argument("--prior", default=None, metavar="WEIGHTS", help="motion prior weights (default: the shipped ones)")
    p.add_argument("--dtype", choices=("float32", "float64"), default="float32", help="optimisation precision")


def options_from_args(args: argparse.Namespace) -> GlamrOptions:
    return GlamrOptions(steps=args.steps, lr=args.lr, prior_weights=args.prior, dtype=args.dtype)


def _run(obs: SequenceObservations, options: GlamrOptions | None, context: RunContext) -> MethodOutput:
    return run_glamr(obs, options, device=getattr(context, "device", "cpu"), progress=getattr(context, "progress", None))


def _options_to_dict(options: GlamrOptions | None) -> dict[str, Any]:
    return (options or GlamrOptions()).to_dict()


METHOD = Method(name="glamr", help="GLAMR-style (our reading of GLAMR, CVPR 2022): no SLAM, the camera from the "
                "people it sees, one global refinement",
                run=_run, add_arguments=add_arguments, options_from_args=options_from_args,
                options_to_dict=_options_to_dict)
