"""How a real detector treats the frames: OpenCV's HOG people detector against the ground truth, per
quality and scene family (docs/rendering.md, "A real-detector probe").

    python benchmarks/realism.py DATASET [DATASET ...] [--stride 10] [--min-height 128]
                                         [--min-visible 0.8] [--colmap OBS] [--sheet PNG]

Every ``--stride``-th frame of every sequence with RGB frames (of every DATASET, pooled) goes through ``cv2.HOGDescriptor``'s
default people detector (Dalal and Triggs' INRIA model, which ships inside ``opencv-python-headless``;
nothing is downloaded). A person counts where the detector can see them: the whole-body box
(``bbox_full``) at least ``--min-height`` px tall (the detector's 128-px window) and clear of the image's
edges (the whole person in the picture), and at least ``--min-visible`` of the body visible. Detections are matched one to one (scipy's
``linear_sum_assignment`` on box IoU) to those people's visible boxes (``bbox``) at IoU ≥ 0.5;
a detection left over that overlaps another visible person (too small or too hidden to count) at IoU
≥ 0.5 is neither right nor wrong, and any other is a false positive. HOG's boxes are its 64×128
window, in which the INRIA people stand 96 px tall and about 40 px wide: each box is cut to that
central part before matching (``HOG_PERSON``). Printed: recall and precision per quality and scene
family, the people's median display luma there (auto exposure's band, generator/render/exposure.py), the
recall per quality by what the people do (walking, running, in place) and how tall they stand (what holds
a detector trained on upright pedestrians back), with ``--sheet PNG`` a contact sheet of each sequence
found in both qualities (preview | final), and with ``--colmap OBS`` (``hcm-perceive --slam colmap``
observations of the same dataset) the share of frames COLMAP registered, per camera heuristic.
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

#: The person inside HOG's 64×128 detection window (width, height shares) of the INRIA training set.
HOG_PERSON = (40 / 64, 96 / 128)
MIN_IOU = 0.5


def hog_detector():
    import cv2

    hog = cv2.HOGDescriptor()
    hog.setSVMDetector(cv2.HOGDescriptor_getDefaultPeopleDetector())
    return hog


def person_boxes(windows: np.ndarray) -> np.ndarray:
    """HOG's ``(x, y, w, h)`` windows ``(N, 4)`` → xyxy boxes ``(N, 4)`` of the person inside each."""
    w = np.asarray(windows, float).reshape(-1, 4)
    cx, cy = w[:, 0] + w[:, 2] / 2, w[:, 1] + w[:, 3] / 2
    hw, hh = w[:, 2] * HOG_PERSON[0] / 2, w[:, 3] * HOG_PERSON[1] / 2
    return np.stack([cx - hw, cy - hh, cx + hw, cy + hh], axis=1)


def match_frame(detections: np.ndarray, people: np.ndarray, ignored: np.ndarray,
                *, min_iou: float = MIN_IOU) -> tuple[int, int, int]:
    """``(true positives, false positives, missed)`` of one frame: ``detections (N, 4)`` matched one to one
    to ``people (M, 4)`` (the ones that count) at IoU ≥ ``min_iou``; an unmatched detection on one of
    ``ignored (K, 4)`` at IoU ≥ ``min_iou`` is not counted."""
    found, fp = match_people(detections, people, ignored, min_iou=min_iou)
    return int(found.sum()), fp, int((~found).sum())


def match_people(detections: np.ndarray, people: np.ndarray, ignored: np.ndarray,
                 *, min_iou: float = MIN_IOU) -> tuple[np.ndarray, int]:
    """Which of ``people (M, 4)`` a detection found ``(M,)`` bool, and the false positives, by the rule of
    :func:`match_frame`."""
    from scipy.optimize import linear_sum_assignment

    from evaluation.matching import box_iou

    detections, people, ignored = (np.asarray(a, float).reshape(-1, 4) for a in (detections, people, ignored))
    found, left = np.zeros(len(people), bool), np.ones(len(detections), bool)
    if len(detections) and len(people):
        iou = box_iou(detections[:, None], people[None])
        rows, cols = linear_sum_assignment(-iou)
        good = iou[rows, cols] >= min_iou
        found[cols[good]] = True
        left[rows[good]] = False
    rest = detections[left]
    if len(rest) and len(ignored):
        rest = rest[~(box_iou(rest[:, None], ignored[None]) >= min_iou).any(axis=1)]
    return found, len(rest)


def in_picture(box_full: np.ndarray, width: int, height: int) -> bool:
    """Whether a whole-body box (clipped to the image, ``-0.5 … W - 0.5``) stays clear of the image's
    edges: the whole person is in the picture. ``visible_fraction`` cannot say it, since the solo render
    that is its denominator counts only the pixels inside the image."""
    x0, y0, x1, y1 = (float(v) for v in box_full)
    return x0 > 0.5 and y0 > 0.5 and x1 < width - 1.5 and y1 < height - 1.5


#: Motion families (procedural clip names, generator/motions) in the recall-by-motion table.
MOTION_KINDS = {"walk": ("walk_straight", "walk_curved", "walk_backwards", "wave_while_walking", "stop_and_go",
                         "side_step"),
                "run": ("jog", "run"), "in place": ("stand_sway", "turn_in_place", "squat", "jump")}


def motion_kind(motion_id: str) -> str:
    """``walk``, ``run``, ``in place`` or ``other`` (a user's motion) for a person's ``motion_id``
    (``builtin/<clip>/<hash>`` for the procedural library's)."""
    parts = str(motion_id).split("/")
    clip = parts[1] if parts[0] == "builtin" and len(parts) > 1 else ""
    return next((k for k, names in MOTION_KINDS.items() if any(clip.startswith(n) for n in names)), "other")


def probe(dataset: Path, *, stride: int, min_height: float, min_visible: float,
          lumas: dict | None = None, by_motion: dict | None = None) -> dict:
    """Per (quality, scene family): summed true positives, false positives, missed, frames. ``lumas``,
    when given, gets per (quality, scene family) the display luma of every people pixel of those frames
    (generator/render/exposure.py); ``by_motion`` per (quality, motion kind, height band) the people
    found and counted (``[found, counted]``)."""
    from PIL import Image

    from generator.pipeline import has_rgb
    from generator.render.exposure import display_luma
    from hcm.io.dataset import Dataset
    from hcm.io.frames import MASK_DIR, RGB_DIR, frame_path, read_mask_png

    ds = Dataset(dataset)
    hog = hog_detector()
    counts: dict[tuple[str, str], list[int]] = defaultdict(lambda: [0, 0, 0, 0])
    skipped = []
    for name in ds.sequence_names:
        seq = ds.sequence(name, person_keys=("frames", "bbox", "bbox_full", "visible_fraction"))
        if not has_rgb(seq.meta):
            skipped.append(name)
            continue
        key = (str(seq.meta.get("quality", "?")), str(seq.meta.get("scene_family", "?")))
        W, H = int(seq.meta["width"]), int(seq.meta["height"])
        for t in range(0, seq.n_frames, stride):
            rgb = np.asarray(Image.open(frame_path(ds.root / name, RGB_DIR, t)).convert("RGB"))
            if lumas is not None:
                mask = read_mask_png(frame_path(ds.root / name, MASK_DIR, t))
                lumas.setdefault(key, []).append(display_luma(rgb)[mask > 0])
            windows, _ = hog.detectMultiScale(rgb, winStride=(8, 8), padding=(8, 8), scale=1.05)
            counted, ignored, kinds = [], [], []
            for i, p in enumerate(seq.people):
                k = np.searchsorted(p.frames, t)
                if k == len(p.frames) or p.frames[k] != t:
                    continue
                box, full = p.bbox[k], p.bbox_full[k]
                if box[2] <= box[0] or box[3] <= box[1]:
                    continue  # nothing of the person is visible
                tall = full[3] - full[1] >= min_height
                if tall and p.visible_fraction[k] >= min_visible and in_picture(full, W, H):
                    counted.append(box)
                    band = "< 192 px" if full[3] - full[1] < 192 else ">= 192 px"
                    kinds.append((motion_kind(seq.meta["people"][i].get("motion_id", "")), band))
                else:
                    ignored.append(box)
            found, fp = match_people(person_boxes(windows), np.array(counted), np.array(ignored))
            tp, fn = int(found.sum()), int((~found).sum())
            if by_motion is not None:
                for (kind, band), f in zip(kinds, found):
                    cell = by_motion.setdefault((key[0], kind, band), [0, 0])
                    cell[0] += int(f)
                    cell[1] += 1
            c = counts[key]
            c[0] += tp
            c[1] += fp
            c[2] += fn
            c[3] += 1
    if skipped:
        print(f"without RGB frames (--no-rgb), left out: {', '.join(skipped)}")
    return dict(counts)


def contact_sheet(datasets: list[Path], path: Path) -> int:
    """A picture: for the first sequence of each scene family found in both ``preview`` and ``final``
    among ``datasets``, its first frame in each quality side by side; returns how many rows."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from hcm.io.atomic import atomic_open
    from hcm.io.dataset import Dataset
    from hcm.io.frames import RGB_DIR, frame_path, read_rgb_png

    frames: dict[tuple[str, str], dict[str, Path]] = defaultdict(dict)
    for dataset in datasets:
        ds = Dataset(dataset)
        for name in ds.sequence_names:
            meta = ds.sequence(name, person_keys=("frames",)).meta
            if frame_path(ds.root / name, RGB_DIR, 0).is_file():
                frames[(str(meta.get("scene_family")), name)][str(meta.get("quality"))] = frame_path(ds.root / name,
                                                                                                     RGB_DIR, 0)
    rows, families = [], set()
    for key, q in sorted(frames.items()):  # the first sequence of each scene family found in both
        if {"preview", "final"} <= set(q) and key[0] not in families:
            rows.append((key, q))
            families.add(key[0])
    if not rows:
        return 0
    fig, axes = plt.subplots(len(rows), 2, figsize=(8, 2.3 * len(rows)), squeeze=False)
    for (key, q), ax in zip(rows, axes):
        for a, quality in zip(ax, ("preview", "final")):
            a.imshow(read_rgb_png(q[quality]))
            a.set_title(f"{key[0]} {key[1]}: {quality}", fontsize=8)
            a.axis("off")
    fig.tight_layout()
    with atomic_open(path) as f:
        fig.savefig(f, dpi=72, format="png")
    plt.close(fig)
    return len(rows)


def colmap_shares(obs: Path, dataset: Path) -> dict[str, list[int]]:
    """Per camera heuristic: frames COLMAP registered, frames in all (``slam.npz``'s ``registered``)."""
    from hcm.io.dataset import Dataset
    from hcm.io.observations import read_observations

    ds = Dataset(dataset)
    out: dict[str, list[int]] = defaultdict(lambda: [0, 0])
    for name in ds.sequence_names:
        if not (obs / name).is_dir():
            continue
        o = read_observations(obs / name)
        heuristic = ds.sequence(name, person_keys=("frames",)).meta["camera"]["heuristic"]
        reg = o.slam.registered if o.slam is not None and o.slam.registered is not None else None
        n = o.n_frames
        out[heuristic][0] += int(np.count_nonzero(reg)) if reg is not None else (n if o.slam is not None else 0)
        out[heuristic][1] += n
    return dict(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dataset", type=Path, nargs="+", help="one or more datasets, pooled")
    ap.add_argument("--stride", type=int, default=10, help="every N-th frame (default 10)")
    ap.add_argument("--min-height", type=float, default=128.0, help="px, of the whole-body box (default 128)")
    ap.add_argument("--min-visible", type=float, default=0.8, help="visible share of the body (default 0.8)")
    ap.add_argument("--colmap", type=Path, default=None, metavar="OBS",
                    help="hcm-perceive --slam colmap observations of DATASET: registered share per camera")
    ap.add_argument("--sheet", type=Path, default=None, metavar="PNG",
                    help="a contact sheet: per scene family, the first frame of a sequence found in both qualities")
    args = ap.parse_args()
    if args.stride < 1 or not args.min_height > 0 or not 0 <= args.min_visible <= 1:
        ap.error("--stride >= 1, --min-height > 0 and --min-visible in [0, 1] are expected")
    from hcm.errors import HCMInputError

    try:
        lumas: dict[tuple[str, str], list[np.ndarray]] = {}
        by_motion: dict[tuple[str, str, str], list[int]] = {}
        counts: dict[tuple[str, str], list[int]] = defaultdict(lambda: [0, 0, 0, 0])
        for dataset in args.dataset:
            for key, c in probe(dataset, stride=args.stride, min_height=args.min_height,
                                min_visible=args.min_visible, lumas=lumas, by_motion=by_motion).items():
                counts[key] = [a + b for a, b in zip(counts[key], c)]
        if args.colmap and len(args.dataset) > 1:
            ap.error("--colmap takes the observations of one DATASET")
        shares = colmap_shares(args.colmap, args.dataset[0]) if args.colmap else {}
    except HCMInputError as e:
        print(f"realism.py: {e}", file=sys.stderr)
        sys.exit(2)
    print(f"\nHOG people detector (OpenCV), every {args.stride}th frame; people at least {args.min_height:g} px "
          f"tall and {args.min_visible:.0%} visible; IoU >= {MIN_IOU}\n")
    from generator.render.exposure import EXPOSURE_BAND

    print(f"people luma: the median display luma of the people's pixels (band {EXPOSURE_BAND[0]:g}-"
          f"{EXPOSURE_BAND[1]:g}, generator/render/exposure.py)\n")
    print("| quality | scene family | frames | people | recall | precision | people luma |")
    print("|---|---|---|---|---|---|---|")
    total: dict[str, list[int]] = defaultdict(lambda: [0, 0, 0, 0])
    for (quality, family), (tp, fp, fn, frames) in sorted(counts.items()):
        for k in (quality, "all"):
            total[k] = [a + b for a, b in zip(total[k], (tp, fp, fn, frames))]
        print(f"| {quality} | {family} | {frames} | {tp + fn} | {_share(tp, tp + fn)} | {_share(tp, tp + fp)} | "
              f"{_luma(lumas.get((quality, family), []))} |")
    for k, (tp, fp, fn, frames) in sorted(total.items()):
        pooled = [a for (q, _), v in lumas.items() if k in (q, "all") for a in v]
        print(f"| **{k}** | all | {frames} | {tp + fn} | {_share(tp, tp + fn)} | {_share(tp, tp + fp)} | "
              f"{_luma(pooled)} |")
    if by_motion:
        print("\nrecall by what the people do and how tall they are (whole-body box):\n")
        print("| quality | motion | height | people | recall |\n|---|---|---|---|---|")
        for (quality, kind, band), (found, n) in sorted(by_motion.items()):
            print(f"| {quality} | {kind} | {band} | {n} | {_share(found, n)} |")
    if args.sheet is not None:
        pairs = contact_sheet(args.dataset, args.sheet)
        print(f"\ncontact sheet of {pairs} sequence(s) in both qualities (one a scene family): {args.sheet}")
    if shares:
        print("\n| camera | frames | registered by COLMAP |\n|---|---|---|")
        for heuristic, (reg, n) in sorted(shares.items()):
            print(f"| {heuristic} | {n} | {_share(reg, n)} |")


def _luma(values: list[np.ndarray]) -> str:
    """The median of the people pixels' display luma, and whether it is in the exposure band."""
    from generator.render.exposure import EXPOSURE_BAND

    pixels = np.concatenate(values) if values else np.zeros(0)
    if not len(pixels):
        return "—"
    m = float(np.median(pixels))
    return f"{m:.3f}" + ("" if EXPOSURE_BAND[0] <= m <= EXPOSURE_BAND[1] else " (out of band)")


def _share(a: int, b: int) -> str:
    return f"{a / b:.1%}" if b else "—"


if __name__ == "__main__":
    main()
