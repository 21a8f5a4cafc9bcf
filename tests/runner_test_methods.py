"""Test-only methods for baselines.runner (tests/test_runner.py), registered through the registry's
environment hook ``HCM_BASELINE_METHODS="sleepy=runner_test_methods:SLEEPY"`` or a monkeypatched
``METHODS``; not a test module itself (pytest collects ``test_*.py`` only).

``sleepy`` is cheap (no body model): each track's world joints are its camera-frame translation moved
with the SLAM camera, the SLAM camera is the prediction's; a ``stage1`` variant without the camera and a
log. ``--sleep-on NAME --seconds S`` sleeps S seconds on sequence NAME (to interrupt a run there).
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass

import numpy as np

from baselines.runner import Method, MethodOutput, RunContext
from hcm.errors import HCMInputError
from hcm.io.observations import SequenceObservations
from hcm.io.predictions import PredictedTrack, SequencePrediction


@dataclass
class SleepyOptions:
    sleep_on: str | None = None
    seconds: float = 0.0


def _add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--sleep-on", default=None, help="the sequence to sleep on")
    parser.add_argument("--seconds", type=float, default=0.0, help="how long")


def _options(args: argparse.Namespace) -> SleepyOptions:
    if args.seconds < 0:
        raise HCMInputError(f"--seconds: expected a duration >= 0, got {args.seconds}")
    return SleepyOptions(args.sleep_on, args.seconds)


def _run(obs: SequenceObservations, options: SleepyOptions, ctx: RunContext) -> MethodOutput:
    if options.sleep_on == obs.name:
        time.sleep(options.seconds)
    R_wc, t_wc = obs.slam.R_wc, obs.slam.t_wc
    tracks = []
    for t in obs.tracks:
        f = t.frames
        X = np.repeat(t.cam_transl[:, None], 24, axis=1)
        Xw = np.einsum("tij,tnj->tni", R_wc[f], X) + t_wc[f][:, None]
        tracks.append(PredictedTrack(t.track_id, f.copy(), t.bbox.copy(), Xw))
    pred = SequencePrediction(obs.name, tracks, np.swapaxes(R_wc, -1, -2), -np.einsum("tji,tj->ti", R_wc, t_wc))
    stage1 = SequencePrediction(obs.name, tracks)
    log = {"tracks": len(tracks), "fx0": obs.K[0, 0, 0], "image_size": obs.image_size, "threads": ctx.threads,
           "device": ctx.device, "seed": ctx.seed, "loss": float("nan")}
    return MethodOutput(pred, {"stage1": stage1}, log)


SLEEPY = Method("sleepy", "test-only: cheap predictions, sleeps where told", _run, _add_arguments, _options)


def _plain(obs: SequenceObservations, options, ctx: RunContext) -> SequencePrediction:
    return _run(obs, SleepyOptions(), ctx).prediction


#: The same predictions as a plain SequencePrediction, without flags.
PLAIN = Method("plain", "test-only: sleepy's prediction alone", _plain)
