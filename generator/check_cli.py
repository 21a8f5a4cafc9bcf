"""``hcm-check DATASET``: print the check report; exit 0 all pass, 1 a check fails (a missing or
undecodable frame, scene.usdc or spec.json included), 2 the check cannot be made (bad options, no
index.json, unreadable ground truth or scene; docs/check.md, "Exit status")."""

from __future__ import annotations

import argparse
import sys

from generator.check import CheckReport, Figure, check_dataset
from hcm.cli import ArgumentParser
from hcm.errors import HCMInputError
from hcm.io.atomic import write_json
from hcm.io.validate import check_out_file

#: Report columns: figure name → header.
COLUMNS = {
    "format_problems": "format",
    "own_mask_share": "own mask",
    "depth_agree_share": "depth ok",
    "floating_share": "floating",
    "label_agreement": "labels",
    "bbox_error_px": "bbox px",
    "visible_fraction_bad": "vf bad",
    "joints_2d_error_px": "2d px",
    "joints_world_error_m": "3d m",
    "intrinsics_drift_px": "K drift",
    "dolly_zoom_focal_ratio": "f max/min",
    "usd_camera_error_px": "usd px",
    "usd_body_error_m": "usd body m",
    "camera_above_terrain_m": "cam above m",
    "camera_outside_scene_m": "cam outside m",
}


def build_parser() -> argparse.ArgumentParser:
    p = ArgumentParser(prog="hcm-check", description=__doc__)
    p.add_argument("dataset", help="dataset folder (with index.json)")
    p.add_argument("--sequences", nargs="+", metavar="NAME", help="check only these sequences")
    p.add_argument("--stride", type=int, default=1, help="check every N-th frame's pixels (default 1)")
    p.add_argument("--json", metavar="PATH", help="also write the report as JSON")
    return p


def _cell(fig: Figure | None) -> str:
    if fig is None or fig.value is None:
        return "-"
    text = f"{fig.value:.4g}"
    return text if fig.passed else f"{text} FAIL"


def format_report(report: CheckReport) -> str:
    """The report as a plain-text table: one row per sequence, a total row, then the failures."""
    header = ["sequence", "frames", *COLUMNS.values()]
    rows = [[s.name, f"{s.frames_checked}/{s.n_frames}", *(_cell(s.figures.get(k)) for k in COLUMNS)]
            for s in report.sequences]
    total = report.total()
    rows.append(["TOTAL", str(sum(s.frames_checked for s in report.sequences)), *(_cell(total.get(k)) for k in COLUMNS)])
    widths = [max(len(r[c]) for r in [header, *rows]) for c in range(len(header))]
    lines = ["  ".join(x.ljust(w) for x, w in zip(r, widths)).rstrip() for r in [header, *rows]]
    lines.insert(1, "  ".join("-" * w for w in widths))
    lines.extend(f"FAIL {f}" for f in report.failures)
    by_note: dict[str, list[str]] = {}
    for seq in report.sequences:
        for note in seq.notes:
            by_note.setdefault(note, []).append(seq.name)
    for note, names in by_note.items():  # one line per kind of note, however many sequences it concerns
        more = f" and {len(names) - 3} more" if len(names) > 3 else ""
        lines.append(f"NOTE {', '.join(names[:3])}{more}: {note}")
    n_frames = sum(s.frames_checked for s in report.sequences)
    lines.append(f"checked {n_frames} frames of {len(report.sequences)} sequence(s) in {report.seconds:.2f} s "
                 f"(stride {report.stride})")
    lines.append("PASS" if report.ok else "FAILED")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status (2 on bad input, with one line on stderr)."""
    args = build_parser().parse_args(argv)
    try:
        if args.stride < 1:
            raise HCMInputError(f"--stride: expected a positive integer, got {args.stride}")
        if args.json:  # told before the check runs, not after
            check_out_file(args.json, "the JSON report", flag="--json")
        report = check_dataset(args.dataset, stride=args.stride, sequences=args.sequences)
    except HCMInputError as exc:
        print(f"hcm-check: error: {exc}", file=sys.stderr)
        return 2
    print(format_report(report))
    if args.json:
        try:
            write_json(args.json, report.to_dict())
        except HCMInputError as exc:  # e.g. the folder became unwritable while the check ran
            print(f"hcm-check: error: {exc}", file=sys.stderr)
            return 2
    return 0 if report.ok else 1


if __name__ == "__main__":
    sys.exit(main())
