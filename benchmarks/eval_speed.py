"""Evaluation speed: 25 sequences × 8 people × 1000 frames, against a plain per-frame loop.

    python benchmarks/eval_speed.py [--sequences 25] [--people 8] [--frames 1000]

Prints the wall time of the whole ``evaluate()`` (reading files, matching, every metric,
breakdowns, 1000 bootstrap resamples) in one process and with ``--workers`` processes, its ratio
to the 2 s target (2 cores), the time of a plain per-frame Python loop over the paper's eight
metrics on the same data, the speed-ups as ratios measured in this run, and the largest
difference between the loop and the vectorised code (they must agree).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from evaluation.evaluate import evaluate
from hcm.fixtures import make_dataset, make_prediction, write_predictions

TARGET_S = 2.0


def umeyama_loop(src: np.ndarray, dst: np.ndarray, with_scale: bool) -> tuple[float, np.ndarray, np.ndarray]:
    """Textbook Umeyama for one point set (N, 3), no batching."""
    mu_s, mu_d = src.mean(0), dst.mean(0)
    xs, xd = src - mu_s, dst - mu_d
    U, D, Vt = np.linalg.svd(xd.T @ xs / len(src))
    S = np.eye(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:
        S[2, 2] = -1
    R = U @ S @ Vt
    s = float(np.trace(np.diag(D) @ S) / (xs**2).sum(1).mean()) if with_scale else 1.0
    return s, R, mu_d - s * R @ mu_s


def loop_metrics(pred: np.ndarray, gt: np.ndarray) -> dict[str, float]:
    """The five human metrics of the paper, frame by frame in Python."""
    T = len(gt)
    out = {"W-MPJPE": [], "W-RJE": [], "WA-MPJPE": [], "PA-MPJPE": [], "ACCEL": []}
    s2, R2, t2 = umeyama_loop(pred[:2].reshape(-1, 3), gt[:2].reshape(-1, 3), True)
    sa, Ra, ta = umeyama_loop(pred.reshape(-1, 3), gt.reshape(-1, 3), True)
    wa = []
    for t in range(T):
        w = np.array([s2 * R2 @ p + t2 for p in pred[t]])
        out["W-MPJPE"].append(np.mean([np.linalg.norm(w[j] - gt[t, j]) for j in range(24)]) * 1000)
        out["W-RJE"].append(np.linalg.norm(w[0] - gt[t, 0]) * 1000)
        a = np.array([sa * Ra @ p + ta for p in pred[t]])
        wa.append(a)
        out["WA-MPJPE"].append(np.mean([np.linalg.norm(a[j] - gt[t, j]) for j in range(24)]) * 1000)
        s, R, tt = umeyama_loop(pred[t], gt[t], True)
        pa = np.array([s * R @ p + tt for p in pred[t]])
        out["PA-MPJPE"].append(np.mean([np.linalg.norm(pa[j] - gt[t, j]) for j in range(24)]) * 1000)
    for t in range(1, T - 1):
        e = []
        for j in range(24):
            ap = (wa[t + 1][j] - wa[t + 1][0]) - 2 * (wa[t][j] - wa[t][0]) + (wa[t - 1][j] - wa[t - 1][0])
            ag = (gt[t + 1, j] - gt[t + 1, 0]) - 2 * (gt[t, j] - gt[t, 0]) + (gt[t - 1, j] - gt[t - 1, 0])
            e.append(np.linalg.norm(ap - ag) * 1000)
        out["ACCEL"].append(np.mean(e))
    return {k: (float(np.sum(v)), len(v)) for k, v in out.items()}


def loop_camera(pred_C: np.ndarray, gt_C: np.ndarray) -> dict[str, tuple[float, int]]:
    res = {}
    for name, scale in (("ATE", True), ("ATE-S", False)):
        s, R, t = umeyama_loop(pred_C, gt_C, scale)
        res[name] = (float(sum(np.linalg.norm(s * R @ p + t - g) for p, g in zip(pred_C, gt_C)) * 1000), len(gt_C))
    s, R, t = umeyama_loop(pred_C, gt_C, True)
    al = [s * R @ p + t for p in pred_C]
    acc = [np.linalg.norm((al[i + 1] - 2 * al[i] + al[i - 1]) - (gt_C[i + 1] - 2 * gt_C[i] + gt_C[i - 1])) * 1000
           for i in range(1, len(gt_C) - 1)]
    res["CAM ACCEL"] = (float(np.sum(acc)), len(acc))
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sequences", type=int, default=25)
    ap.add_argument("--people", type=int, default=8)
    ap.add_argument("--frames", type=int, default=1000)
    ap.add_argument("--workers", type=int, default=2, help="processes for the timed evaluation (2 cores here)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        rng = np.random.default_rng(0)
        t0 = time.perf_counter()
        seqs = make_dataset(tmp / "gt", rng, n_sequences=args.sequences, n_frames=args.frames, n_people=args.people,
                            width=640, height=360, heuristics=("arc",))
        preds = [make_prediction(s, rng, joint_noise=0.03, camera_noise=0.02, with_gt_person=True) for s in seqs]
        write_predictions(tmp / "pred", preds)
        print(f"built {args.sequences} × {args.people} × {args.frames} fixture in {time.perf_counter() - t0:.1f} s")

        evaluate(tmp / "pred", tmp / "gt", n_bootstrap=10)  # warm caches (imports, page cache)
        t0 = time.perf_counter()
        report = evaluate(tmp / "pred", tmp / "gt", workers=1)
        t_one = time.perf_counter() - t0
        t0 = time.perf_counter()
        report = evaluate(tmp / "pred", tmp / "gt", workers=args.workers)
        t_vec = time.perf_counter() - t0
        overall = report.overall

        t0 = time.perf_counter()
        totals: dict[str, list[float]] = {}
        for seq, pred in zip(seqs, preds):
            for track in pred.tracks:
                person = seq.people[track.gt_person]
                for k, (s, n) in loop_metrics(track.joints_world, person.joints_world).items():
                    totals.setdefault(k, [0.0, 0])[0] += s
                    totals[k][1] += n
            for k, (s, n) in loop_camera(pred.camera.centers, seq.camera.centers).items():
                totals.setdefault(k, [0.0, 0])[0] += s
                totals[k][1] += n
        t_loop = time.perf_counter() - t0
        diff = max(abs(totals[k][0] / totals[k][1] - overall[k]) for k in totals)

    w = f"evaluate(), {args.workers} workers — everything"
    print(f"{'what':<48}{'seconds':>10}")
    print(f"{'evaluate(), 1 process — everything':<48}{t_one:>10.3f}")
    print(f"{w:<48}{t_vec:>10.3f}")
    print(f"{'plain per-frame loop, 1 process — 8 metrics':<48}{t_loop:>10.3f}")
    print(f"speed-up of the vectorised code (loop / evaluate(), both 1 process): {t_loop / t_one:.1f}x")
    print(f"speed-up of {args.workers} workers over 1 process: {t_one / t_vec:.2f}x")
    print(f"vectorised time / {TARGET_S:.0f} s target: {t_vec / TARGET_S:.2f}  ({'met' if t_vec < TARGET_S else 'MISSED'})")
    print(f"largest difference between the two over the 8 metrics: {diff:.2e} mm")


if __name__ == "__main__":
    main()
