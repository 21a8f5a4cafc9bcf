"""The direct baseline (the paper's "HybrIK + SLAM" row): each track's per-frame camera-frame bodies
moved into the world with the SLAM cameras as they are (their scale included).

``hcm-baseline direct --obs OBS --out PRED`` (:data:`METHOD`, run by :mod:`baselines.runner`).
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from baselines.runner import Method, RunContext
from hcm.errors import HCMInputError
from hcm.io.observations import SequenceObservations
from hcm.io.predictions import PredictedTrack, SequencePrediction


def direct_sequence(obs: SequenceObservations, *, body_model: str = "anny") -> SequencePrediction:
    """World joints ``X_w = R_wc @ X_cam + t_wc`` per track frame; the SLAM cameras as the predicted camera."""
    from hcm.body import get_body_model

    if obs.slam is None:
        raise HCMInputError(f"{obs.name}: the observations have no slam.npz; the direct baseline needs cameras")
    body = get_body_model(body_model)
    camera = obs.slam.trajectory
    R_wc, t_wc = camera.R_wc, camera.t_wc
    pred = SequencePrediction(name=obs.name)
    for t in obs.tracks:
        # One shape per frame: phenotype (Tk, 6) with poses (Tk, 1, ...) is Tk one-frame people.
        X = body.joints(t.phenotype, t.cam_global_orient[:, None], t.body_pose[:, None], t.cam_transl[:, None])[:, 0]
        f = t.frames
        Xw = np.einsum("tij,tnj->tni", R_wc[f], X) + t_wc[f][:, None]
        pred.tracks.append(PredictedTrack(track_id=t.track_id, frames=f.copy(), bbox=t.bbox.copy(), joints_world=Xw))
    pred.camera = camera
    return pred


def _add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--data", default=None, metavar="DATASET",
                        help="deprecated and ignored: the observations carry all the method needs")


def _options_from_args(args: argparse.Namespace) -> None:
    if getattr(args, "data", None) is not None:
        print("hcm-baseline direct: --data is deprecated and ignored (the observations carry what it needs)",
              file=sys.stderr)
    return None


def _run(obs: SequenceObservations, options: None, ctx: RunContext) -> SequencePrediction:
    if obs.slam is None:
        raise HCMInputError("no slam.npz: the direct baseline needs the SLAM cameras")
    return direct_sequence(obs, body_model=obs.meta.get("body_model", "anny"))


METHOD = Method(
    name="direct",
    help='the paper\'s "HybrIK + SLAM" row: per-frame bodies moved into the world with the SLAM cameras',
    run=_run,
    add_arguments=_add_arguments,
    options_from_args=_options_from_args,
)
