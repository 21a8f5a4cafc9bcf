"""``hcm-baseline slahmr``: a SLAHMR-style method (our reading of SLAHMR, CVPR 2023, not its code).

    hcm-baseline slahmr --obs OBS --out PRED [--root-iters 30] [--smooth-iters 60] [--chunk-size 10]
                        [--init-steps 20] [--chunk-steps 20] [--lbfgs-max-iter 20] [--prior WEIGHTS]

The SLAM cameras as they are up to one world scale (their rotations kept exactly), then SLAHMR's three
phases with L-BFGS and a strong-Wolfe line search (SLAHMR: lr 1, 20 inner iterations a step):

1. ``root_fit`` (30 steps): each person's root (the windows' ``z_Φ`` and headings) and start, on E_2D
   and the joints' smoothness (SLAHMR's ``joints3d_smooth``, ``½ Σ |J[t+1] − J[t]|²`` of the world
   joints, :func:`joint_velocity`; SLAHMR's weight 1);
2. ``smooth_fit`` (60 steps): + shape, local pose and the world scale, on E_2D, E_β, E_pose and the
   smoothness (weight 10);
3. ``motion_chunks``: + the motion prior's terms (E_VAE, E_consist) and the scene's (E_contact,
   E_height), over a horizon that grows ``chunk_size`` (10) frames at a time: the data terms see only
   the frames before the horizon, every variable is optimised at every step, ``init_steps`` (20) on the
   first chunk and ``chunk_steps`` (20) on each later one, and one more chunk at the full length (as
   SLAHMR counts them). Each chunk re-optimises every frame before it, so the cost grows with the
   sequence length as SLAHMR's does.

It is PACE's model and initialisation (:mod:`baselines.pace`) with SLAHMR's smoothness, another schedule
and another optimiser; our motion prior stands in for HuMoR (docs/baselines.md lists what is reproduced
and what replaced).
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import dataclass, field, replace
from typing import Any

import torch
from torch import Tensor

from baselines.pace.config import PaceConfig, Stage
from baselines.pace.model import PaceModel
from baselines.pace.optimize import Progress, snapshot
from baselines.pace.problem import PaceProblem
from baselines.pace.problem import build_problem
from baselines.runner import Method, MethodOutput, RunContext
from hcm.errors import HCMInputError
from hcm.io.observations import SequenceObservations
from hcm.torch_index import take

#: SLAHMR's loss weights (slahmr/confs/optim.yaml) where this project has a counterpart, per phase;
#: every other weight is PACE's (docs/pace.md).
SLAHMR_WEIGHTS: dict[str, dict[str, float]] = {
    "root_fit": {"w_2d": 0.001, "w_smooth": 1.0},
    "smooth_fit": {"w_2d": 0.001, "w_smooth": 10.0, "w_beta": 0.05},
    "motion_chunks": {"w_2d": 0.001, "w_beta": 0.05, "w_vae": 0.075, "w_contact": 100.0, "w_height": 10.0},
}
PHASES: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "root_fit": (("start", "root"), ("2d", "smooth")),
    "smooth_fit": (("start", "root", "shape", "local", "camera_scale"), ("2d", "beta", "pose", "smooth")),
    "motion_chunks": (("start", "root", "shape", "local", "camera_scale"),
                      ("2d", "beta", "pose", "vae", "consist", "contact", "height")),
}


@dataclass(frozen=True)
class SlahmrOptions:
    root_iters: int = 30
    smooth_iters: int = 60
    chunk_size: int = 10
    init_steps: int = 20
    chunk_steps: int = 20
    lbfgs_max_iter: int = 20
    lr: float = 1.0
    prior_weights: str | None = None
    dtype: str = "float32"
    weights: dict[str, dict[str, float]] = field(default_factory=lambda: {k: dict(v) for k, v in SLAHMR_WEIGHTS.items()})

    def __post_init__(self) -> None:
        for name in ("root_iters", "smooth_iters", "init_steps", "chunk_steps"):
            if getattr(self, name) < 0:
                raise HCMInputError(f"slahmr: --{name.replace('_', '-')}: expected a number >= 0, got {getattr(self, name)}")
        for name in ("chunk_size", "lbfgs_max_iter"):
            if getattr(self, name) < 1:
                raise HCMInputError(f"slahmr: --{name.replace('_', '-')}: expected a number >= 1, got {getattr(self, name)}")
        if not self.lr > 0:
            raise HCMInputError(f"slahmr: --lr: expected a number > 0, got {self.lr}")

    def config(self, phase: str) -> PaceConfig:
        """PACE's config with the phase's SLAHMR weights (its stage is a placeholder: the phases' steps
        are counted here)."""
        variables, terms = PHASES[phase]
        return replace(PaceConfig(), **self.weights[phase], stages=(Stage(phase, variables, terms, 0, self.lr),))

    def to_dict(self) -> dict[str, Any]:
        return {"root_iters": self.root_iters, "smooth_iters": self.smooth_iters, "chunk_size": self.chunk_size,
                "init_steps": self.init_steps, "chunk_steps": self.chunk_steps, "lbfgs_max_iter": self.lbfgs_max_iter,
                "lr": self.lr, "prior_weights": self.prior_weights or "shipped", "dtype": self.dtype,
                "weights": self.weights, "phases": {k: {"variables": list(v), "terms": list(t)} for k, (v, t) in PHASES.items()}}


def joint_velocity(joints: Tensor, valid: Tensor) -> Tensor:
    """SLAHMR's ``joints3d_smooth``: ``½ Σ |J[t+1] − J[t]|²`` over the world joints ``(F, 24, 3)`` of the
    flat frames, where ``valid (F − 1,)`` (both frames belong to one track). A first difference, so it
    weighs the walk itself; PACE's E_smooth is the second difference (docs/baselines.md)."""
    step = joints[1:] - joints[:-1]
    return 0.5 * (valid.to(step.dtype)[:, None, None] * step ** 2).sum()


class SlahmrModel(PaceModel):
    """PACE's model with SLAHMR's joints' smoothness as its ``smooth`` term (:func:`joint_velocity`),
    weighted by ``w_smooth`` (SLAHMR's ``joints3d_smooth`` weights, :data:`SLAHMR_WEIGHTS`)."""

    def __init__(self, problem: PaceProblem, prior, body, config: PaceConfig) -> None:
        super().__init__(problem, prior, body, config)
        seg = problem.flat_track
        self._pair_valid = seg[1:] == seg[:-1]

    def energy(self, terms: tuple[str, ...], *, cache_decoder: bool = False):
        if "smooth" not in terms:
            return super().energy(terms, cache_decoder=cache_decoder)
        total, vals, out = super().energy(tuple(t for t in terms if t != "smooth"), cache_decoder=cache_decoder)
        vals["smooth"] = joint_velocity(out["joints"], self._pair_valid)
        return total + self.config.weight("smooth") * vals["smooth"], vals, out


def build_model(obs: SequenceObservations, options: SlahmrOptions, *, device: str = "cpu") -> tuple[SlahmrModel, dict[str, Tensor]]:
    """SLAHMR-style's model at its initial placement (PACE's, docs/pace.md "Initialisation") and the
    unmasked data weights (``confidence (M, 24)``, ``pose_weight (N, W)``) the horizons are cut from."""
    from baselines.pace.method import optimiser_parts

    tdtype, prior, body = optimiser_parts(obs, prior_weights=options.prior_weights, dtype=options.dtype, device=device)
    cfg0 = options.config("root_fit")
    model = SlahmrModel(build_problem(obs, prior, body, cfg0, device=device, dtype=tdtype), prior, body, cfg0)
    return model, {"confidence": model.problem.confidence, "pose_weight": model.problem.pose_weight}


def horizons(n_frames: int, *, chunk_size: int, init_steps: int, chunk_steps: int) -> list[int]:
    """The horizon (frames the data terms see) of every step of ``motion_chunks``: ``chunk_size`` for
    the ``init_steps`` first steps, then ``chunk_steps`` steps at each further multiple of ``chunk_size``
    (capped at ``n_frames``), for SLAHMR's ``init_steps + chunk_steps · (⌈T / chunk_size⌉ + 1)`` steps
    (its ``MotionOptimizerChunks``: the last chunks run at the full length)."""
    n_chunks = math.ceil(n_frames / chunk_size)
    out = [min(chunk_size, n_frames)] * init_steps
    for c in range(1, n_chunks + 2):
        out += [min(chunk_size * (c + 1), n_frames)] * chunk_steps
    return out


def horizon_problem(problem, full: dict[str, torch.Tensor], horizon: int | None):
    """``problem`` with its data terms limited to the video frames before ``horizon`` (None: all): the
    keypoint confidences ``(M, 24)`` and the local-pose weights ``(N, W)`` of later frames are zero;
    ``full`` holds the unmasked ones."""
    p = problem
    if horizon is None:
        return replace(p, confidence=full["confidence"], pose_weight=full["pose_weight"])
    keep = (p.obs_frame < horizon).to(full["confidence"].dtype)
    seen = (p.flat_frame < horizon).to(full["pose_weight"].dtype)
    return replace(p, confidence=full["confidence"] * keep[:, None], pose_weight=full["pose_weight"] * take(seen, p.lay.index))


def lbfgs_phase(model: PaceModel, phase: str, steps: list[int | None], options: SlahmrOptions, *,
                 full: dict[str, torch.Tensor], progress: Progress | None) -> dict[str, Any]:
    """``len(steps)`` L-BFGS steps of one phase; ``steps[i]`` is step i's horizon (None: every frame)."""
    cfg = options.config(phase)
    model.config = cfg
    stage = cfg.stages[0]
    params = model.vars.free(stage)
    model.reset_cache()
    p = model.problem
    # ``start``: the energy before the first step; ``total``, ``terms``: after each step.
    log: dict[str, Any] = {"name": phase, "steps": len(steps), "start": None, "total": [], "terms": {},
                           "horizon": [], "stopped": None}
    t0 = time.perf_counter()
    opt = torch.optim.LBFGS(params, lr=options.lr, max_iter=options.lbfgs_max_iter, line_search_fn="strong_wolfe")
    current = None
    for i, horizon in enumerate(steps):
        if horizon != current:
            model.problem = p = horizon_problem(p, full, horizon)
            current = horizon  # one L-BFGS for the whole phase, its memory kept across chunks (as SLAHMR's)
        if i == 0:
            with torch.no_grad():
                log["start"] = float(model.energy(stage.terms)[0])
        before = {k: v.detach().clone() for k, v in model.vars.state_dict().items()}

        def closure():
            opt.zero_grad(set_to_none=True)
            total, _, _ = model.energy(stage.terms)
            total.backward()
            return total

        try:
            opt.step(closure)
            with torch.no_grad():
                model.vars.beta.clamp_(0.0, 1.0)
                total, vals, _ = model.energy(stage.terms)
            stopped = None if torch.isfinite(total) else f"non-finite energy at step {i}"
        except torch.linalg.LinAlgError:
            # A line-search trial point with non-finite variables fails the body model's SVD before
            # its energy can be checked: the same event as a non-finite energy, met one call earlier.
            stopped = f"non-finite variables in the line search at step {i}"
        if stopped is not None:  # SLAHMR backtracks to its checkpoint and stops the phase
            with torch.no_grad():
                model.vars.load_state_dict(before)
            log["stopped"] = stopped
            break
        log["total"].append(float(total))
        log["horizon"].append(int(horizon) if horizon is not None else p.n_frames)
        for k, v in vals.items():
            log["terms"].setdefault(k, []).append(float(v))
        if progress is not None:
            progress(phase, i + 1, len(steps), log["total"][-1])
    for q in model.vars.parameters():
        q.requires_grad_(False)
    model.problem = horizon_problem(p, full, None)
    log["seconds"] = round(time.perf_counter() - t0, 3)
    with torch.no_grad():
        log["scale"] = float(torch.exp(model.vars.log_s))
    return log


def run_slahmr(obs: SequenceObservations, options: SlahmrOptions | None = None, *, device: str = "cpu",
               progress: Progress | None = None) -> MethodOutput:
    """The SLAHMR-style method on one sequence's observations: the prediction after ``motion_chunks``,
    ``root_fit`` and ``smooth_fit`` as variants, and a log."""
    options = options or SlahmrOptions()
    if obs.slam is None:
        raise HCMInputError(f"{obs.name}: no slam.npz; the SLAHMR-style method needs the SLAM cameras")
    t0 = time.perf_counter()
    model, full = build_model(obs, options, device=device)
    problem = model.problem
    t_init = time.perf_counter() - t0
    logs, variants = [], {}
    for phase, n in (("root_fit", options.root_iters), ("smooth_fit", options.smooth_iters)):
        logs.append(lbfgs_phase(model, phase, [None] * n, options, full=full, progress=progress))
        variants[phase] = snapshot(model, obs.tracks)
    steps = horizons(problem.n_frames, chunk_size=options.chunk_size, init_steps=options.init_steps,
                     chunk_steps=options.chunk_steps)
    logs.append(lbfgs_phase(model, "motion_chunks", steps, options, full=full, progress=progress))
    log = {"sequence": obs.name, "device": str(device), "dtype": options.dtype, "init": problem.report,
           "init_seconds": round(t_init, 3), "stages": logs, "wall_seconds": round(time.perf_counter() - t0, 3),
           "torch_threads": torch.get_num_threads()}
    return MethodOutput(prediction=snapshot(model, obs.tracks), variants=variants, log=log)


# ---- the runner's side ------------------------------------------------------------------------------
def add_arguments(p: argparse.ArgumentParser) -> None:
    d = SlahmrOptions()
    for name, help_ in (("root_iters", "L-BFGS steps of root_fit"), ("smooth_iters", "L-BFGS steps of smooth_fit"),
                        ("chunk_size", "frames the horizon grows by in motion_chunks"),
                        ("init_steps", "L-BFGS steps on the first chunk"), ("chunk_steps", "L-BFGS steps on each later chunk"),
                        ("lbfgs_max_iter", "inner iterations of each L-BFGS step")):
        p.add_argument("--" + name.replace("_", "-"), type=int, default=getattr(d, name),
                       help=f"{help_} (default: SLAHMR's {getattr(d, name)})")
    p.add_argument("--lr", type=float, default=d.lr, help="L-BFGS learning rate (default: SLAHMR's 1)")
    p.add_argument("--prior", default=None, metavar="WEIGHTS", help="motion prior weights (default: the shipped ones)")
    p.add_argument("--dtype", choices=("float32", "float64"), default="float32", help="optimisation precision")


def options_from_args(args: argparse.Namespace) -> SlahmrOptions:
    return SlahmrOptions(root_iters=args.root_iters, smooth_iters=args.smooth_iters, chunk_size=args.chunk_size,
                         init_steps=args.init_steps, chunk_steps=args.chunk_steps, lbfgs_max_iter=args.lbfgs_max_iter,
                         lr=args.lr, prior_weights=args.prior, dtype=args.dtype)


def _run(obs: SequenceObservations, options: SlahmrOptions | None, context: RunContext) -> MethodOutput:
    return run_slahmr(obs, options, device=getattr(context, "device", "cpu"), progress=getattr(context, "progress", None))


def _options_to_dict(options: SlahmrOptions | None) -> dict[str, Any]:
    return (options or SlahmrOptions()).to_dict()


METHOD = Method(name="slahmr", help="SLAHMR-style (our reading of SLAHMR, CVPR 2023): SLAM cameras up to one scale, "
                "root, smooth and chunked motion fits with L-BFGS",
                run=_run, add_arguments=add_arguments, options_from_args=options_from_args,
                options_to_dict=_options_to_dict)
