"""``hcm-baseline pace``: PACE as a method of the runner (baselines/runner.py).

    hcm-baseline pace --obs OBS --out PRED [--device cpu|cuda] [--workers N]
                      [--stages 1,2,3,4] [--variants] [--steps N] [--config FILE.json] [--prior WEIGHTS]

The main prediction is stage 4's. ``--stages`` also writes the named stages' solutions to
``PRED/stage1 …``; ``--variants`` adds the paper's ablation rows: ``PRED/stages_2-4`` (stages 2-4 run as
one after stage 1), ``PRED/stages_3-4`` and ``PRED/stage4_no_pcl`` (stage 4 without E_PCL), each branched
from the state of the stage before it, so the shared stages run once.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass, field, replace
from typing import Any

import torch

from baselines.pace.config import PaceConfig, merged
from baselines.pace.model import PaceModel
from baselines.pace.optimize import Progress, restore, run_stage, snapshot, state
from baselines.pace.problem import build_problem
from baselines.runner import Method, MethodOutput, RunContext
from hcm.errors import HCMInputError
from hcm.io.observations import SequenceObservations
from hcm.io.predictions import SequencePrediction

VARIANTS = ("stages_2-4", "stages_3-4", "stage4_no_pcl")


@dataclass(frozen=True)
class PaceOptions:
    config: PaceConfig = field(default_factory=PaceConfig)
    write_stages: tuple[int, ...] = ()
    variants: bool = False
    prior_weights: str | None = None
    dtype: str = "float32"

    def to_dict(self) -> dict[str, Any]:
        return {"config": self.config.to_dict(), "write_stages": list(self.write_stages), "variants": self.variants,
                "prior_weights": self.prior_weights or "shipped", "dtype": self.dtype}


@dataclass
class PaceResult:
    prediction: SequencePrediction
    extra: dict[str, SequencePrediction]
    log: dict[str, Any]


_PRIORS: dict[tuple[str | None, str], Any] = {}


def _prior(weights: str | None, device: str):
    from baselines.prior.api import MotionPrior

    key = (weights, device)
    if key not in _PRIORS:
        _PRIORS[key] = MotionPrior.load(weights, device=device)
    return _PRIORS[key]


def optimiser_parts(obs: SequenceObservations, *, prior_weights: str | None, dtype: str, device: str):
    """What every optimiser built on PACE's model starts from: the torch dtype named by ``dtype``
    (``float32`` or ``float64``), the motion prior (cached per weights and device) and the observations'
    body model in that precision on ``device`` (a cached copy; the generator's stays float64)."""
    from hcm.body import get_body_model

    tdtype = {"float32": torch.float32, "float64": torch.float64}[dtype]
    prior = _prior(prior_weights, device)
    body = get_body_model(obs.meta.get("body_model", "anny"), device=device, dtype=tdtype)
    return tdtype, prior, body


def run_pace(obs: SequenceObservations, options: PaceOptions | None = None, *, device: str = "cpu",
             progress: Progress | None = None) -> PaceResult:
    """PACE on one sequence's observations (nothing else is read).

    On the CPU the same inputs give the same bytes at a fixed thread count without
    ``torch.use_deterministic_algorithms``: every gather on the optimised path is an ``index_select``
    (:mod:`hcm.torch_index`), whose backward adds in index order. On a GPU the scatters add atomically, so
    runs agree to rounding only."""
    return _run_pace(obs, options or PaceOptions(), device=device, progress=progress)


def _run_pace(obs: SequenceObservations, options: PaceOptions, *, device: str, progress: Progress | None) -> PaceResult:
    cfg = options.config
    t0 = time.perf_counter()
    dtype, prior, body = optimiser_parts(obs, prior_weights=options.prior_weights, dtype=options.dtype, device=device)
    problem = build_problem(obs, prior, body, cfg, device=device, dtype=dtype)
    model = PaceModel(problem, prior, body, cfg)
    t_init = time.perf_counter() - t0
    extra: dict[str, SequencePrediction] = {}
    stage_logs = []
    saved = {}
    stages = cfg.stages
    main = None
    for i, stage in enumerate(stages):
        stage_logs.append(run_stage(model, stage, progress=progress).to_dict())
        saved[i] = state(model)
        pred = snapshot(model, obs.tracks)
        if (i + 1) in options.write_stages:
            extra[stage.name] = pred
        main = pred
    if main is None:
        main = snapshot(model, obs.tracks)
    if options.variants:
        if len(stages) != 4:
            raise HCMInputError("--variants: the ablation rows need the paper's four stages")
        plans = {
            "stages_2-4": (0, merged(stages[1:], "stages_2-4")),
            "stages_3-4": (1, merged(stages[2:], "stages_3-4")),
            "stage4_no_pcl": (2, replace(stages[3], name="stage4_no_pcl",
                                         terms=tuple(t for t in stages[3].terms if t != "pcl"))),
        }
        for name, (base, stage) in plans.items():
            restore(model, saved[base])
            stage_logs.append({**run_stage(model, stage, progress=progress).to_dict(), "from": stages[base].name})
            extra[name] = snapshot(model, obs.tracks)
    log = {"sequence": obs.name, "device": str(device), "dtype": options.dtype, "init": problem.report,
           "init_seconds": round(t_init, 3), "stages": stage_logs,
           "wall_seconds": round(time.perf_counter() - t0, 3), "torch_threads": torch.get_num_threads()}
    return PaceResult(main, extra, log)


# ---- the runner's side ------------------------------------------------------------------------------
def _parse_stages(text: str) -> tuple[int, ...]:
    try:
        out = tuple(sorted({int(x) for x in text.split(",") if x.strip()}))
    except ValueError:
        raise HCMInputError(f"--stages: expected stage numbers such as 1,2,3,4, got {text!r}") from None
    if any(not 1 <= s <= 4 for s in out):
        raise HCMInputError(f"--stages: expected stage numbers in 1..4, got {text!r}")
    return out


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--stages", default="", metavar="1,2,3,4",
                   help="also write these stages' solutions to PRED/stage1 … (the main prediction is stage 4's)")
    p.add_argument("--variants", action="store_true",
                   help="add the paper's ablation rows: PRED/stages_2-4, PRED/stages_3-4, PRED/stage4_no_pcl")
    p.add_argument("--steps", type=int, default=None, help="steps of every stage (default: the paper's 500)")
    p.add_argument("--config", default=None, metavar="FILE.json", help="PACE config keys to override (docs/pace.md)")
    p.add_argument("--prior", default=None, metavar="WEIGHTS", help="motion prior weights (default: the shipped ones)")
    p.add_argument("--dtype", choices=("float32", "float64"), default="float32", help="optimisation precision")


def options_from_args(args: argparse.Namespace) -> PaceOptions:
    cfg = PaceConfig.from_file(args.config) if args.config else PaceConfig()
    if args.steps is not None:
        cfg = cfg.with_steps(args.steps)
    return PaceOptions(config=cfg, write_stages=_parse_stages(args.stages), variants=bool(args.variants),
                       prior_weights=args.prior, dtype=args.dtype)


def _run(obs: SequenceObservations, options: PaceOptions | None, context: RunContext) -> MethodOutput:
    progress = getattr(context, "progress", None)
    res = run_pace(obs, options, device=getattr(context, "device", "cpu"), progress=progress)
    return MethodOutput(prediction=res.prediction, variants=res.extra, log=res.log)


def _options_to_dict(options: PaceOptions | None) -> dict[str, Any]:
    return (options or PaceOptions()).to_dict()


METHOD = Method(name="pace", help="PACE (3DV 2024): people and camera optimised together in four stages with the motion prior",
                run=_run, add_arguments=add_arguments, options_from_args=options_from_args,
                options_to_dict=_options_to_dict)
