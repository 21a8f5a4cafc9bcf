"""PACE's (or SLAHMR-style's) camera scale s after each stage against the true scale, and how far its
people walk, per sequence (a diagnosis: it reads the ground truth, which the methods never do).

    python benchmarks/pace_scale.py DATASET --work DIR [--noise paper] [--method pace|slahmr] [--refit]

``DIR`` is a work folder of ``benchmarks/pace.py`` or ``benchmarks/methods.py`` (its
``METHOD/logs/seq_*.json``, ``obs_NOISE/`` and the stage folders: PACE's ``pace/stage1 …``,
SLAHMR-style's ``slahmr/root_fit``, ``slahmr/smooth_fit`` and, for its last phase ``motion_chunks``,
``slahmr/`` itself). The true scale of a sequence is the Sim(3) scale that maps the SLAM
camera centres onto the true ones (:func:`hcm.geometry.umeyama`); a camera that does not move has none
(printed "—"). For each finished sequence: the heuristic, the true camera path, the true scale, PACE's
initial scale (the least-squares placement, docs/pace.md "Initialisation") and s after each stage, and
the ratios to the truth; then the median ratio over the sequences whose camera moves. Then, from the
stage folders, the people's walk after each stage as a share of the true people's walk (:func:`walks`:
each matched track's horizontal pelvis path over the frames it shares with its person, sampled every
``WALK_EVERY`` frames), per sequence and pooled, beside s / true s (docs/pace.md, "Where the scale goes").

With ``--refit``, whose error sets s: on each sequence whose camera moves, the SLAM-to-world similarity
(s, a rotation, an offset) is fitted again by stage 1's E_2D (Geman-McClure, σ = 100 px) with the people
held, once with the true people against their true 2D joints (what the SLAM's own errors leave of s),
once with their horizontal walk shortened to ``WALK_GAIN_K`` of itself (how strongly a short walk pulls
s on that camera path), and once with PACE's people after each of stages 1-3 against the observed
keypoints (which must give back PACE's s: then s is set by PACE's people; :func:`refit_scale`).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

#: A camera path shorter than this (m) has no scale to speak of (pans, static cameras).
MIN_PATH_M = 0.5
#: The people's walk is measured on every WALK_EVERY-th frame (0.2 s at 30 fps): a pelvis swaying a few
#: centimetres a frame is not walking.
WALK_EVERY = 6
#: ``--refit`` shortens the true people's walk to this share of itself to measure the pull of a short walk.
WALK_GAIN_K = 0.9


def fmt_scale(v: float) -> str:
    """A scale or a ratio of scales: two decimals, or two significant digits below 0.01 (a scale that
    collapsed, 0.00014, is not 0.00)."""
    return f"{v:.2f}" if abs(v) >= 0.01 or v == 0 else f"{v:.2g}"


def path_length_xy(points: np.ndarray, every: int = WALK_EVERY) -> float:
    """Horizontal path length (m) of ``points (T, 3)`` sampled every ``every`` frames (and the last)."""
    if len(points) < 2:
        return 0.0
    idx = np.unique(np.r_[np.arange(0, len(points), every), len(points) - 1])
    xy = np.asarray(points, float)[idx, :2]
    return float(np.linalg.norm(np.diff(xy, axis=0), axis=1).sum())


def track_walks(gt, pred, result) -> dict[int, tuple[float, float]]:
    """Per matched track of ``result`` (``pred`` evaluated against ``gt`` by
    :func:`evaluation.evaluate.evaluate_sequence`): its walk and its person's (m), over the frames they
    share; joint 0 is the pelvis."""
    from evaluation.matching import shared_frames

    tracks = {t.track_id: t for t in pred.tracks}
    out = {}
    for pr in result.people:
        track, person = tracks[pr.track_id], gt.people[pr.person]
        _, it, ip = shared_frames(track.frames, person.frames)
        out[pr.track_id] = (path_length_xy(track.joints_world[it, 0]), path_length_xy(person.joints_world[ip, 0]))
    return out


def walks(gt, pred, result) -> tuple[float, float]:
    """The predicted and the true walk (m), summed over the matched tracks (:func:`track_walks`)."""
    per_track = track_walks(gt, pred, result).values()
    return sum(w for w, _ in per_track), sum(t for _, t in per_track)


def true_scale(slam_centres: np.ndarray, true_centres: np.ndarray) -> float | None:
    """The Sim(3) scale ``(T, 3) → (T, 3)`` of the SLAM centres onto the true ones, None without motion."""
    from hcm.geometry import umeyama

    if np.ptp(true_centres, axis=0).max() < 1e-6:
        return None
    s, _, _ = umeyama(np.asarray(slam_centres, float), np.asarray(true_centres, float))
    return float(s)


def refit_scale(slam_R_wc: np.ndarray, slam_t_wc: np.ndarray, K: np.ndarray, frames: np.ndarray,
                joints_world: np.ndarray, uv: np.ndarray, weight: np.ndarray, reference_R_wc: np.ndarray,
                reference_centres: np.ndarray, *, sigma_px: float | None = None) -> float:
    """The scale s of the SLAM-to-world similarity that best reprojects people held fixed.

    ``slam_R_wc (T, 3, 3)``, ``slam_t_wc (T, 3)`` the SLAM cameras; ``K (T, 3, 3)``; per observed row
    (a person in a frame) ``frames (M,)``, ``joints_world (M, 24, 3)``, targets ``uv (M, 24, 2)`` and
    their weights ``(M, 24)`` (0: unused). The cameras are ``R_wc = Exp(r) R_a R^slam``, ``t_wc = s Exp(r)
    R_a t^slam + c`` over ``(log s, r, c)``, started at the reference cameras' (``reference_R_wc (T, 3,
    3)``, ``reference_centres (T, 3)``): ``R_a`` their mean rotation from the SLAM's (a Sim(3) of the
    centres alone leaves the roll about a straight path free), then s and c by least squares; they
    minimise ``Σ w ρ(|π(X) − uv|²) / Σ w`` with stage 1's
    Geman-McClure ρ (:func:`baselines.pace.losses.geman_mcclure`, σ PACE's ``sigma_px`` unless given; a
    point behind the camera costs ρ's ceiling σ²); scipy's Powell, which needs no gradient.
    """
    from scipy.optimize import minimize

    from baselines.pace.config import PaceConfig
    from baselines.pace.losses import geman_mcclure
    from hcm.geometry import axis_angle_to_matrix, invert_pose, optimal_rotation, project_points

    sigma_px = PaceConfig().sigma_px if sigma_px is None else sigma_px

    R_a, _ = optimal_rotation(np.einsum("tij,tkj->ik", reference_R_wc, slam_R_wc))
    src = np.asarray(slam_t_wc, float) @ R_a.T
    src0, dst0 = src - src.mean(0), reference_centres - reference_centres.mean(0)
    s0 = max(float((src0 * dst0).sum() / max((src0 ** 2).sum(), 1e-12)), 1e-6)
    c0 = reference_centres.mean(0) - s0 * src.mean(0)
    frames = np.asarray(frames, int)
    weight = np.where(np.isfinite(uv).all(-1), weight, 0.0)
    uv = np.nan_to_num(uv)

    def energy(v: np.ndarray) -> float:
        R0 = axis_angle_to_matrix(v[1:4]) @ R_a
        R_cw, t_cw = invert_pose(R0 @ slam_R_wc, np.exp(v[0]) * slam_t_wc @ R0.T + v[4:7])
        proj, _ = project_points(joints_world, K[frames], R_cw[frames], t_cw[frames])
        r2 = ((proj - uv) ** 2).sum(-1)
        rho = np.where(np.isfinite(r2), geman_mcclure(np.nan_to_num(r2), sigma_px), sigma_px * sigma_px)
        return float((weight * rho).sum() / max(weight.sum(), 1e-12))

    res = minimize(energy, np.r_[np.log(s0), 0.0, 0.0, 0.0, c0], method="Powell",
                   options={"maxiter": 20000, "xtol": 1e-6, "ftol": 1e-10})
    return float(np.exp(res.x[0]))


def shorten_walks(joints_world: np.ndarray, k: float) -> np.ndarray:
    """``joints_world (T, 24, 3)`` of one person with the pelvis's horizontal path from its first frame
    scaled by ``k`` (the body moved with it, unchanged)."""
    pelvis = joints_world[:, 0, :2]
    out = np.array(joints_world, float)
    out[..., :2] += ((k - 1.0) * (pelvis - pelvis[0]))[:, None]
    return out


def refit_table(ds, work: Path, names: list[str], stages: list[str], noise: str, moving: set[str]) -> None:
    """The ``--refit`` table (module docstring) over the sequences whose camera moves (``moving``)."""
    from baselines.pace.config import PaceConfig
    from evaluation.evaluate import evaluate_sequence
    from hcm.io.observations import read_observations
    from hcm.io.predictions import read_prediction

    stages = [s for s in stages if s in ("stage1", "stage2", "stage3")]
    min_confidence = PaceConfig().min_confidence  # the keypoints PACE's E_2D uses
    print(f"\ns / true s refitted by stage 1's E_2D with the people held (--refit): the true people; their walk "
          f"x{WALK_GAIN_K}; PACE's people after each stage, beside PACE's own s\n")
    print("| sequence | camera | true s | true people | walk x%g | " % WALK_GAIN_K
          + " | ".join(f"{s} people | {s} (PACE)" for s in stages)
          + (" | stage1 people, each walk stretched to its person's" if "stage1" in stages else "") + " |")
    print("|---|---|" + "---:|" * (3 + 2 * len(stages) + ("stage1" in stages)))
    cols: dict[str, list[float]] = {}
    for name in (n for n in names if n in moving):
        log = json.loads((work / "pace" / "logs" / f"{name}.json").read_text())
        gt = ds.sequence(name)
        obs = read_observations(work / f"obs_{noise}" / name)
        truth = true_scale(obs.slam.t_wc, gt.camera.centers)
        people = [p for p in gt.people if len(p.frames)]
        rows = (np.concatenate([p.frames for p in people]), np.concatenate([p.joints_2d for p in people]),
                np.concatenate([p.joint_visible for p in people]).astype(float))

        def fit(joints, frames, uv, w, ref):
            return refit_scale(obs.slam.R_wc, obs.slam.t_wc, obs.K, frames, joints, uv, w, ref.R_wc, ref.centers) / truth

        cells = {"true people": fit(np.concatenate([p.joints_world for p in people]), *rows, gt.camera),
                 "walk": fit(np.concatenate([shorten_walks(p.joints_world, WALK_GAIN_K) for p in people]), *rows,
                             gt.camera)}
        pace_s = stage_scales(log, "pace")
        observed = {t.track_id: t for t in obs.tracks}
        for stage in stages:
            file = work / "pace" / stage / f"{name}.npz"
            if not file.is_file():
                continue
            pred = read_prediction(file, n_frames=gt.n_frames, n_people=len(gt.people))
            # each matched track's walk stretched to its person's (shared frames), for the "true walk" column
            stretch = {tid: true / walked if walked > 0 else 1.0
                       for tid, (walked, true) in track_walks(gt, pred, evaluate_sequence(gt, pred)).items()}
            J, J_true_walk, F, UV, W = [], [], [], [], []
            for track in pred.tracks:
                ob = observed[track.track_id]
                _, it, io = np.intersect1d(track.frames, ob.frames, return_indices=True)
                kp = ob.keypoints_2d[io]
                J.append(track.joints_world[it])
                J_true_walk.append(shorten_walks(track.joints_world, stretch.get(track.track_id, 1.0))[it])
                F.append(track.frames[it]); UV.append(kp[..., :2])
                W.append(np.where(kp[..., 2] >= min_confidence, kp[..., 2], 0.0))
            F, UV, W = np.concatenate(F), np.concatenate(UV), np.concatenate(W)
            cells[f"{stage} people"] = fit(np.concatenate(J), F, UV, W, pred.camera)
            cells[f"{stage} (PACE)"] = pace_s[stage] / truth
            if stage == "stage1":
                cells["stage1 people, true walk"] = fit(np.concatenate(J_true_walk), F, UV, W, pred.camera)
        for k, v in cells.items():
            cols.setdefault(k, []).append(v)
        order = ["true people", "walk"] + [f"{s} {w}" for s in stages for w in ("people", "(PACE)")] + \
            (["stage1 people, true walk"] if "stage1" in stages else [])
        print(f"| {name} | {gt.meta['camera']['heuristic']} | {truth:.2f} | "
              + " | ".join(f"{cells[k]:.3f}" if k in cells else "—" for k in order) + " |")
    if cols:
        print("\nmedians: " + ", ".join(f"{k} {np.median(v):.3f} (of {len(v)})" for k, v in cols.items()))


#: The methods whose logs this script reads, and the phase each writes to its top folder, not a subfolder.
METHODS = {"pace": None, "slahmr": "motion_chunks"}


def stage_scales(log: dict, method: str) -> dict[str, float]:
    """s after each stage (PACE's plan; the ablation rows, which start from another stage, left out) or
    each phase (SLAHMR-style's) of one sequence's log."""
    if method == "slahmr":
        return {s["name"]: s["scale"] for s in log["stages"]}
    return {s["name"]: s["camera_transform"]["scale"] for s in log["stages"] if "from" not in s}


def stage_folder(work: Path, method: str, stage: str) -> Path:
    """Where ``method`` wrote its predictions after ``stage``."""
    return work / method if METHODS[method] == stage else work / method / stage


def walk_table(ds, work: Path, names: list[str], stages: list[str], moving: set[str], method: str = "pace") -> None:
    """The people's walk after each stage over the true walk, per sequence and pooled, then W-MPJPE and
    ATE-S after each stage, from the stage folders (:func:`stage_folder`; a stage whose folder is missing
    is left out)."""
    from evaluation.evaluate import evaluate_sequence, pooled_from_sums
    from hcm.io.predictions import read_prediction

    folders = {s: stage_folder(work, method, s) for s in stages if stage_folder(work, method, s).is_dir()}
    if not folders:
        print(f"\n{work / method}: no stage folders (benchmarks/pace.py and methods.py write them): no walk table")
        return
    print("\nthe people's walk after each stage over the true people's walk (matched tracks, shared frames, "
          f"every {WALK_EVERY}th frame)\n")
    print("| sequence | camera | true walk (m) | " + " | ".join(folders) + " |")
    print("|---|---|" + "---:|" * (1 + len(folders)))
    sums = {k: {s: [0.0, 0.0] for s in folders} for k in ("all", "moving")}
    errors: dict[str, list[str]] = {}
    for name in names:
        gt = ds.sequence(name)
        cells, true_m = [], None
        errors[name] = []
        for stage, folder in folders.items():
            file = folder / f"{name}.npz"
            if not file.is_file():
                cells.append("—")
                errors[name].append("—")
                continue
            pred = read_prediction(file, n_frames=gt.n_frames, n_people=len(gt.people))
            result = evaluate_sequence(gt, pred)
            figures = pooled_from_sums([result.sums_counts()])
            errors[name].append(" / ".join("—" if figures[m] is None else f"{figures[m]:.1f}" for m in ("W-MPJPE", "ATE-S")))
            walked, true = walks(gt, pred, result)
            true_m = true
            cells.append("—" if true <= 0 else f"{walked / true:.2f}")
            for k in ("all", "moving") if name in moving else ("all",):
                sums[k][stage][0] += walked
                sums[k][stage][1] += true
        print(f"| {name} | {gt.meta['camera']['heuristic']} | {'—' if true_m is None else f'{true_m:.2f}'} | "
              + " | ".join(cells) + " |")
    for k, label in (("all", "every sequence"), ("moving", f"the cameras that move (path ≥ {MIN_PATH_M} m)")):
        vals = [f"{st} {w / t:.2f}" for st, (w, t) in sums[k].items() if t > 0]
        if vals:
            print(f"\npooled walk / true walk, {label}: " + ", ".join(vals))
    print("\nW-MPJPE / ATE-S (mm) after each stage\n")
    print("| sequence | " + " | ".join(folders) + " |")
    print("|---|" + "---:|" * len(folders))
    for name, cells in errors.items():
        print(f"| {name} | " + " | ".join(cells) + " |")


def main() -> None:
    from hcm.io.dataset import Dataset
    from hcm.io.observations import read_observations

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dataset", type=Path)
    ap.add_argument("--work", type=Path, required=True, help="a benchmarks/pace.py work folder")
    ap.add_argument("--noise", default="paper")
    ap.add_argument("--method", choices=tuple(METHODS), default="pace", help="whose logs and stage folders")
    ap.add_argument("--refit", action="store_true",
                    help="also refit s with the people held: the true ones, a shorter walk, PACE's (slow: minutes; "
                         "PACE only)")
    args = ap.parse_args()
    if args.refit and args.method != "pace":
        ap.error("--refit: PACE's stages only (it refits by stage 1's E_2D)")
    ds = Dataset(args.dataset)
    logs = sorted((args.work / args.method / "logs").glob("seq_*.json"))
    if not logs:
        ap.error(f"{args.work / args.method / 'logs'}: no {args.method} logs (run benchmarks/pace.py or methods.py first)")
    stages = None
    ratios: dict[str, list[float]] = {}
    moving: set[str] = set()
    for log_path in logs:
        log = json.loads(log_path.read_text())
        name = log_path.stem
        seq = ds.sequence(name, person_keys=("frames",))
        obs = read_observations(args.work / f"obs_{args.noise}" / name)
        centres = seq.camera.centers
        path = float(np.linalg.norm(np.diff(centres, axis=0), axis=1).sum())
        truth = true_scale(obs.slam.t_wc, centres) if path >= MIN_PATH_M else None
        by_stage = stage_scales(log, args.method)
        if stages is None:
            stages = list(by_stage)
            print("| sequence | camera | path (m) | true s | initial s | " + " | ".join(f"{s} s" for s in stages)
                  + " | initial / true | " + " | ".join(f"{s} / true" for s in stages) + " |")
            print("|---|---|" + "---:|" * (3 + 2 * len(stages) + 1))
        values = {"initial": log["init"]["scale_init"], **by_stage}
        cells = [fmt_scale(v) for v in values.values()]
        if truth is None:
            rel = ["—"] * len(values)
        else:
            moving.add(name)
            rel = []
            for k, v in values.items():
                ratios.setdefault(k, []).append(v / truth)
                rel.append(fmt_scale(v / truth))
        print(f"| {name} | {seq.meta['camera']['heuristic']} | {path:.2f} | "
              f"{'—' if truth is None else f'{truth:.2f}'} | " + " | ".join(cells) + " | " + " | ".join(rel) + " |")
    if ratios:
        n = len(next(iter(ratios.values())))
        print(f"\nmedian ratio to the true scale over the {n} sequences whose camera moves "
              f"(path ≥ {MIN_PATH_M} m): " + ", ".join(f"{k} {np.median(v):.2f}" for k, v in ratios.items()))
    walk_table(ds, args.work, [p.stem for p in logs], stages or [], moving, args.method)
    if args.refit:
        refit_table(ds, args.work, [p.stem for p in logs], stages or [], args.noise, moving)


if __name__ == "__main__":
    main()
