"""The direct baseline (the paper's "HybrIK + SLAM" row): each track's per-frame camera-frame bodies
moved into the world with the SLAM cameras as they are (their scale included)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hcm.errors import FormatError, HCMInputError
from hcm.io.dataset import Dataset
from hcm.io.observations import SequenceObservations, read_observations
from hcm.io.predictions import PredictedTrack, SequencePrediction, write_prediction


def direct_sequence(obs: SequenceObservations, *, body_model: str = "anny") -> SequencePrediction:
    """World joints ``X_w = R_wc @ X_cam + t_wc`` per track frame; the SLAM camera as ``R_cw, t_cw``."""
    from hcm.body import get_body_model

    if obs.slam is None:
        raise HCMInputError(f"{obs.name}: the observations have no slam.npz; the direct baseline needs cameras")
    body = get_body_model(body_model)
    R_wc, t_wc = obs.slam.R_wc, obs.slam.t_wc
    pred = SequencePrediction(name=obs.name)
    for t in obs.tracks:
        # One shape per frame: phenotype (Tk, 6) with poses (Tk, 1, ...) is Tk one-frame people.
        X = body.joints(t.phenotype, t.cam_global_orient[:, None], t.body_pose[:, None], t.cam_transl[:, None])[:, 0]
        f = t.frames
        Xw = np.einsum("tij,tnj->tni", R_wc[f], X) + t_wc[f][:, None]
        pred.tracks.append(PredictedTrack(track_id=t.track_id, frames=f.copy(), bbox=t.bbox.copy(), joints_world=Xw))
    pred.R_cw = np.swapaxes(R_wc, -1, -2)
    pred.t_cw = -np.einsum("tji,tj->ti", R_wc, t_wc)
    return pred


def run_direct(data: str | Path, obs: str | Path, out: str | Path) -> list[str]:
    """Predictions ``OUT/seq_XXXXX.npz`` for every dataset sequence; observations are checked against it."""
    ds = Dataset(data)
    obs = Path(obs)
    out = Path(out)
    names = []
    for name in ds.sequence_names:
        seq_obs = obs / name
        if not seq_obs.is_dir():
            raise FormatError(seq_obs, None, f"observations for dataset sequence {name}", "no such folder")
        seq = ds.sequence(name, person_keys=("frames",))
        o = read_observations(seq_obs, n_frames=seq.n_frames)
        if o.slam is None:
            raise FormatError(seq_obs / "slam.npz", None, "the SLAM cameras (slam.npz)", "no such file")
        write_prediction(out / f"{name}.npz", direct_sequence(o, body_model=seq.meta.get("body_model", "anny")))
        names.append(name)
    return names
