"""Pictures of an evaluation: top-down trajectories of the camera and of every person."""

from __future__ import annotations

from pathlib import Path

import matplotlib

from evaluation.matching import match_tracks, shared_frames
from evaluation.metrics import ate_alignment, wa_alignment
from hcm.conventions import ROOT_JOINT
from hcm.io.atomic import atomic_open
from hcm.io.dataset import SequenceGT
from hcm.io.predictions import SequencePrediction


def new_figure(**kwargs):
    """A figure drawn with the Agg canvas, outside pyplot: files only, never a window, and no global
    backend switch (``matplotlib.use``), so importing or calling this leaves the user's backend as it was."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(**kwargs)
    FigureCanvasAgg(fig)
    return fig


def plot_topdown(gt: SequenceGT, pred: SequencePrediction, out: str | Path, *, title: str = "") -> None:
    """Top-down (x, y) view: ground truth solid, prediction dashed.

    The prediction's world is brought onto the ground truth's by the camera's ATE (Sim(3))
    alignment, applied to its camera and people alike; without a predicted camera each track
    gets its own WA-MPJPE alignment.
    """
    fig = new_figure(figsize=(6, 6))
    ax = fig.subplots()
    colors = matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]
    gt_c = gt.camera.centers
    ax.plot(gt_c[:, 0], gt_c[:, 1], "k-", lw=2, label="camera (GT)")
    world = None
    if pred.has_camera:
        pc = pred.camera.centers
        world = ate_alignment(pc, gt_c, with_scale=True)
        pc = world.apply(pc)
        ax.plot(pc[:, 0], pc[:, 1], "k--", lw=1.5, label="camera (pred, Sim(3)-aligned)")
    for i, person in enumerate(gt.people):
        c = colors[i % len(colors)]
        root = person.joints_world[:, ROOT_JOINT]
        ax.plot(root[:, 0], root[:, 1], "-", color=c, lw=2, label=f"person {i} (GT)")
        ax.plot(*root[0, :2], "o", color=c)
    matching = match_tracks([t.frames for t in pred.tracks], [t.bbox for t in pred.tracks],
                            [p.frames for p in gt.people], [p.bbox for p in gt.people],
                            gt_person=[t.gt_person for t in pred.tracks])
    person_of = {k: p for k, p, _ in matching.pairs}
    for k, track in enumerate(pred.tracks):
        p = person_of.get(k)
        joints = track.joints_world
        if world is not None:
            joints = world.apply(joints.reshape(-1, 3)).reshape(joints.shape)
        elif p is not None:
            _, it, ip = shared_frames(track.frames, gt.people[p].frames)
            joints = wa_alignment(joints[it], gt.people[p].joints_world[ip]).apply(joints[it])
        c = colors[p % len(colors)] if p is not None else "0.5"
        ax.plot(joints[:, ROOT_JOINT, 0], joints[:, ROOT_JOINT, 1], "--", color=c, lw=1.2,
                label=f"track {track.track_id} (pred)" + ("" if p is not None else ", unmatched"))
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title or f"{gt.name}: top-down trajectories")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    with atomic_open(out, "wb") as f:
        fig.savefig(f, format="png", dpi=100)
