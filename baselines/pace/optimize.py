"""Run PACE's stages (Adam) on a :class:`~baselines.pace.model.PaceModel` and snapshot each one."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import torch

from baselines.pace import losses
from baselines.pace.config import Stage
from baselines.pace.model import PaceModel
from hcm.camera import CameraTrajectory
from hcm.io.predictions import PredictedTrack, SequencePrediction

#: ``progress(stage_name, step, steps, loss)`` after every step.
Progress = Callable[[str, int, int, float], None]


@dataclass
class StageResult:
    """What one stage did: its loss curve (total and per term, unweighted) and its wall time."""

    name: str
    steps: int
    seconds: float
    total: list[float] = field(default_factory=list)
    terms: dict[str, list[float]] = field(default_factory=dict)
    #: The camera transform after the stage (``scale`` s, ``h0`` m, ``r0_deg`` the turn of R0 from its
    #: initial value), and the share of E_PCL's observations in front of their camera: where a stage
    #: without E_PCL lets s drift, the map can end up behind the cameras (docs/pace.md).
    camera_transform: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"name": self.name, "steps": self.steps, "seconds": round(self.seconds, 3), "total": self.total,
                "terms": self.terms, "camera_transform": self.camera_transform}


def run_stage(model: PaceModel, stage: Stage, *, progress: Progress | None = None) -> StageResult:
    """Optimise ``stage.variables`` on ``stage.terms`` for ``stage.steps`` Adam steps at ``stage.lr``.

    The loss curve holds the value *before* each step and, last, the value after the final step, so it
    has ``steps + 1`` points and its ends are the stage's start and end.
    """
    params = model.vars.free(stage)
    cache = not ({"root", "local"} & set(stage.variables))  # the prior's output is fixed in this stage
    model.reset_cache()
    res = StageResult(stage.name, stage.steps, 0.0)
    t0 = time.perf_counter()
    opt = torch.optim.Adam(params, lr=stage.lr) if params and stage.steps else None

    def record(total, vals):
        res.total.append(float(total.detach()))
        for k, v in vals.items():
            res.terms.setdefault(k, []).append(float(v.detach()))

    for step in range(stage.steps if opt is not None else 0):
        opt.zero_grad(set_to_none=True)
        total, vals, _ = model.energy(stage.terms, cache_decoder=cache)
        record(total, vals)
        total.backward()
        opt.step()
        with torch.no_grad():  # the phenotype's range, by projection
            model.vars.beta.clamp_(0.0, 1.0)
        if progress is not None:
            progress(stage.name, step + 1, stage.steps, res.total[-1])
    with torch.no_grad():
        total, vals, _ = model.energy(stage.terms, cache_decoder=False)
    record(total, vals)
    for p in model.vars.parameters():
        p.requires_grad_(False)
    res.seconds = time.perf_counter() - t0
    res.camera_transform = camera_transform_report(model)
    return res


def camera_transform_report(model: PaceModel) -> dict[str, float]:
    """``scale``, ``h0``, ``r0_deg`` and ``pcl_in_front`` (share of E_PCL's observations in front of their
    camera, 1.0 without observations) of the current variables."""
    v, p = model.vars, model.problem
    with torch.no_grad():
        out = {"scale": float(torch.exp(v.log_s)), "h0": float(v.h0), "r0_deg": float(torch.rad2deg(v.r0.norm()))}
        front = 1.0
        if len(p.pcl_frame):
            R_wc, t_wc = model.camera()
            f = p.pcl_frame
            _, z = losses.project(model.points_world()[p.pcl_point][:, None], R_wc[f], t_wc[f], p.K[f])
            front = float((z[:, 0] > model.pcl_depth_floor()).to(z.dtype).mean())  # E_PCL's own depth test
        out["pcl_in_front"] = front
    return {k: round(val, 6) for k, val in out.items()}


def snapshot(model: PaceModel, obs_tracks) -> SequencePrediction:
    """The current solution as a prediction: each track's world joints over its whole span, the boxes
    over the span (observed ones; gaps interpolated), the metric camera as ``R_cw``, ``t_cw``."""
    p = model.problem
    with torch.no_grad():
        m = model.motion()
        R_wc, t_wc = model.camera()
    joints = m["joints"].detach().cpu().double().numpy()
    R_wc = R_wc.detach().cpu().double().numpy()
    t_wc = t_wc.detach().cpu().double().numpy()
    # Re-orthonormalise (float32 products drift by ~1e-7).
    u, _, vt = np.linalg.svd(R_wc)
    camera = CameraTrajectory.from_camera_to_world(u @ vt, t_wc)
    pred = SequencePrediction(name=p.name)
    offsets = p.lay.offsets.cpu().numpy()
    spans = p.lay.spans.cpu().numpy()
    by_id = {t.track_id: t for t in obs_tracks}
    for k, tid in enumerate(p.track_ids):
        tr = by_id[tid]
        frames = np.arange(tr.frames[0], tr.frames[-1] + 1)
        box = np.stack([np.interp(frames, tr.frames, tr.bbox[:, i]) for i in range(4)], axis=1)
        pred.tracks.append(PredictedTrack(track_id=tid, frames=frames, bbox=box,
                                          joints_world=joints[offsets[k]:offsets[k] + spans[k]].copy()))
    pred.camera = camera
    return pred


def state(model: PaceModel) -> dict[str, torch.Tensor]:
    """A copy of the variables (to branch the ablation variants from)."""
    return {k: v.detach().clone() for k, v in model.vars.state_dict().items()}


def restore(model: PaceModel, saved: dict[str, torch.Tensor]) -> None:
    with torch.no_grad():
        model.vars.load_state_dict(saved)
