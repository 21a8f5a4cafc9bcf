"""Where SLAHMR-style's camera scale goes, one term and one variable at a time, and what its figures are
with the scale held (a diagnosis of its W-MPJPE and ATE-S: it reads the ground truth, which the method
never does).

    python benchmarks/slahmr_trace.py DATASET --work DIR [--sequence seq_00010] [--noise paper|zero]
                                      [--exact keypoints,...] [--seed 0] [--trace smooth_fit]
                                      [--held initial,true] [--threads N]

The sequence is perceived once into ``DIR/obs_NOISE`` as benchmarks/pace.py perceives it (``--noise``
and ``--exact`` as in benchmarks/pace_trace.py), and SLAHMR-style is built from those observations
alone at its defaults (``baselines/slahmr/method.py``: SLAHMR's schedule and weights; its own flags,
``--root-iters`` …, shorten the schedule). Printed:

1. **The schedule as configured:** after the initial placement and after each phase (``root_fit``,
   ``smooth_fit``, ``motion_chunks``), the camera scale s, its ratio to the true scale (the Sim(3) scale
   of the SLAM centres onto the true ones, benchmarks/pace_scale.py), ATE-S (mm), W-MPJPE (mm) and the
   people's walk (benchmarks/pace_trace.py's figures).
2. **The pull on s** before and after each phase that frees it: each weighted term's derivative by
   log s (``w · ∂E/∂log s``; a positive one pulls s down under gradient descent), and the sum.
3. **One change at a time** (``--trace``, phases ``root_fit`` and ``smooth_fit``): each traced phase
   run again from the state the schedule left before it, once as configured and once per change: each
   of its terms but E_2D left out, then each of its variable groups held (``camera_scale held``: s and
   the first camera's height as the phase found them); ``root_fit`` also with the prior's E_VAE and
   E_consist added (PACE's weights), which it lacks.
4. **The whole schedule with s held** (``--held``): ``initial``, s (and h0) held at the initial
   placement's values through every phase; ``true``, s set to the true scale (a ground-truth input, the
   rest of the placement as estimated) and held. Each row is a full run of SLAHMR's schedule.

A one-person 300-frame sequence takes 10-20 minutes a full schedule on one core, so the default
(``--held initial,true``) takes about an hour there; ``--held ''`` leaves part 4 out, and ``--until
root_fit`` (or ``smooth_fit``) stops the schedules after that phase.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))  # benchmarks/pace_trace.py, pace_scale.py

from pace_trace import (EXACT_GROUPS, _fmt, changes, comma_list, described, figures, print_figures,  # noqa: E402
                        progress_bar, trace_parser, traced_sequence)

from baselines.slahmr.method import (PHASES, SlahmrOptions, add_arguments, build_model, lbfgs_phase,  # noqa: E402
                                     options_from_args)

PHASE_NAMES = tuple(PHASES)
HELD = ("initial", "true")


@dataclass(frozen=True)
class TracedOptions(SlahmrOptions):
    """SLAHMR-style's options with some phases' stages replaced (a term left out, a variable held)."""

    stages: dict = field(default_factory=dict)

    def config(self, phase: str):
        cfg = super().config(phase)
        return replace(cfg, stages=(self.stages[phase],)) if phase in self.stages else cfg


def traced(options: SlahmrOptions, stages: dict) -> TracedOptions:
    """``options`` with ``stages`` (phase → its replacement stage)."""
    return TracedOptions(**{f.name: getattr(options, f.name) for f in fields(SlahmrOptions)}, stages=stages)


def phase_steps(phase: str, n_frames: int, options: SlahmrOptions) -> list[int | None]:
    """The horizon of each L-BFGS step of ``phase`` at ``options``' schedule (None: every frame)."""
    from baselines.slahmr.method import horizons

    if phase == "motion_chunks":
        return horizons(n_frames, chunk_size=options.chunk_size, init_steps=options.init_steps,
                        chunk_steps=options.chunk_steps)
    return [None] * (options.root_iters if phase == "root_fit" else options.smooth_iters)


def run_phase(model, phase: str, options: SlahmrOptions, full: dict, progress) -> None:
    lbfgs_phase(model, phase, phase_steps(phase, model.problem.n_frames, options), options, full=full,
                 progress=progress)


def pull_on_scale(model, phase: str, options: SlahmrOptions) -> dict[str, float]:
    """Each weighted term of ``phase`` differentiated by log s at the model's state, and their sum."""
    import torch

    cfg = options.config(phase)
    model.config = cfg
    model.reset_cache()
    log_s = model.vars.log_s
    log_s.requires_grad_(True)
    try:
        _, vals, _ = model.energy(cfg.stages[0].terms)
        out = {}
        for k, v in vals.items():
            if not v.requires_grad:  # a term s does not enter (E_β, E_pose)
                out[k] = 0.0
                continue
            g, = torch.autograd.grad(cfg.weight(k) * v, log_s, retain_graph=True, allow_unused=True)
            out[k] = 0.0 if g is None else float(g.sum())
    finally:
        log_s.requires_grad_(False)
    out["sum"] = sum(out.values())
    return out


def traced_changes(stage) -> list[tuple[str, object]]:
    """benchmarks/pace_trace.py's one-at-a-time changes of ``stage``, and, where the phase frees the
    windows' root latents without the prior's terms (``root_fit``), the phase with E_VAE and E_consist
    added at PACE's weights: what PACE's plan never leaves out when it frees them."""
    rows = changes(stage)
    if "root" in stage.variables and "vae" not in stage.terms:
        rows.append(("with E_vae and E_consist", replace(stage, terms=stage.terms + ("vae", "consist"))))
    return rows


def print_pulls(pulls: list[tuple[str, dict[str, float]]]) -> None:
    """The table of :func:`pull_on_scale`'s values, one row per ``(state, pulls)`` (none: no phase run
    frees s, nothing printed)."""
    if not pulls:
        return
    terms = sorted({k for _, p in pulls for k in p if k != "sum"})
    print("\nthe pull on s: w · ∂E/∂log s per term (positive: gradient descent lowers s)\n")
    print("| state | " + " | ".join(f"E_{k}" for k in terms) + " | sum |")
    print("|---|" + "---:|" * (len(terms) + 1))
    for label, p in pulls:
        print(f"| {label} | " + " | ".join(f"{p[k]:.4g}" if k in p else "—" for k in terms) + f" | {p['sum']:.4g} |")
    sys.stdout.flush()


def held_stages(options: SlahmrOptions) -> dict:
    """Every phase's stage without the ``camera_scale`` group."""
    out = {}
    for phase in PHASE_NAMES:
        stage = options.config(phase).stages[0]
        out[phase] = replace(stage, variables=tuple(v for v in stage.variables if v != "camera_scale"))
    return out


def main() -> None:
    ap = trace_parser(__doc__, sequence="seq_00010")
    ap.add_argument("--trace", default="smooth_fit", help="phases run again one change at a time, among root_fit,smooth_fit")
    ap.add_argument("--held", default="initial,true", help="whole schedules with s held: initial, true (or '')")
    ap.add_argument("--until", choices=PHASE_NAMES, default=PHASE_NAMES[-1],
                    help="the last phase of the schedule run (as configured and held); default: all of it")
    add_arguments(ap)  # SLAHMR-style's own flags (its schedule, its prior); the defaults are SLAHMR's
    args = ap.parse_args()
    trace = comma_list(ap, "--trace", args.trace, ("root_fit", "smooth_fit"), "phases ")
    if any(PHASE_NAMES.index(ph) > PHASE_NAMES.index(args.until) for ph in trace):
        ap.error(f"--trace: {args.trace!r} has a phase after --until {args.until}")
    held = comma_list(ap, "--held", args.held, HELD)
    exact = comma_list(ap, "--exact", args.exact, EXACT_GROUPS, "groups ")
    from hcm.errors import HCMInputError

    try:
        run(args, trace, held, exact)
    except HCMInputError as e:  # a dataset, sequence or observation that is not what it should be
        print(f"slahmr_trace.py: {e}", file=sys.stderr)
        raise SystemExit(2) from None


def run(args: argparse.Namespace, trace: list[str], held: list[str], exact: list[str]) -> None:
    import torch

    from baselines.pace.optimize import restore, state
    from hcm.errors import HCMInputError

    if args.threads:
        torch.set_num_threads(args.threads)
    preset, obs, gt, path, truth = traced_sequence(args, exact, who="SLAHMR-style")
    if "true" in held and truth is None:
        raise HCMInputError(f"--held true: {args.sequence}'s camera does not move ({path:.2f} m): it has no true scale")

    options = options_from_args(args)
    t0 = time.perf_counter()
    model, full = build_model(obs, options)
    n = model.problem.n_frames
    phases = PHASE_NAMES[:PHASE_NAMES.index(args.until) + 1]
    planned = {ph: traced_changes(options.config(ph).stages[0]) for ph in trace}
    schedule = sum(len(phase_steps(ph, n, options)) for ph in phases)
    total = schedule * (1 + len(held)) + sum(len(phase_steps(ph, n, options)) * len(rows) for ph, rows in planned.items())
    print(f"{described(args, preset, obs, gt, path, truth)}; SLAHMR's schedule ({schedule} L-BFGS steps), "
          f"{torch.get_num_threads()} torch threads\n")

    # Each table is printed as soon as its runs are done (a long trace stopped early keeps what it did).
    with progress_bar("root_fit", total) as progress:
        initial = state(model)
        plan = [("initial placement", figures(model, obs, gt, truth))]
        before, pulls = {}, []
        for phase in phases:
            before[phase] = state(model)
            frees_s = "camera_scale" in options.config(phase).stages[0].variables
            if frees_s:
                pulls.append((f"before {phase}", pull_on_scale(model, phase, options)))
            run_phase(model, phase, options, full, progress)
            plan.append((phase, figures(model, obs, gt, truth)))
            if frees_s:
                pulls.append((f"after {phase}", pull_on_scale(model, phase, options)))
        print_figures("SLAHMR's schedule, as configured", "after", plan)
        print_pulls(pulls)
        for phase, rows in planned.items():
            out = []
            for label, stage in rows:
                restore(model, before[phase])
                run_phase(model, phase, traced(options, {phase: stage}), full, progress)
                out.append((label, figures(model, obs, gt, truth)))
            start = plan[PHASE_NAMES.index(phase)]
            print_figures(f"\n{phase} again from the state before it ({start[0]}: s {start[1].scale:.3f}, ATE-S "
                          f"{_fmt(start[1].ate_s)}, walk {start[1].walk_m:.2f} m), one change at a time", phase, out)
        for how in held:
            restore(model, initial)
            if how == "true":
                with torch.no_grad():
                    model.vars.log_s.fill_(float(np.log(truth)))
            rows = [("start", figures(model, obs, gt, truth))]
            held_opts = traced(options, held_stages(options))
            for phase in phases:
                run_phase(model, phase, held_opts, full, progress)
                rows.append((phase, figures(model, obs, gt, truth)))
            what = "the initial placement's" if how == "initial" else "the true scale (a ground-truth input)"
            print_figures(f"\nthe whole schedule with s held at {what}", "after", rows)
    print(f"\n{time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
