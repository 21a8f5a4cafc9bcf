"""``hcm-motion``: convert mocap files to ``motion.npz``, sample procedural motions, list, preview.

    hcm-motion convert SRC [--asf FILE] --out motion.npz   (.amc + .asf, .bvh, AMASS .npz)
    hcm-motion sample FAMILY --seed S --out motion.npz
    hcm-motion list
    hcm-motion preview motion.npz --out preview.png|.gif

A thin layer over :mod:`hcm.motion`. Bad input prints one line to stderr and exits with status 2.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from hcm.cli import ArgumentParser
from hcm.errors import HCMInputError, seed_problem
from hcm.io.validate import check_out_file
from hcm.motion import procedural
from hcm.motion.core import SPLITS, TEST_FRACTION, Motion, load_motion, save_motion

#: Where motions come from (the ``source`` field).
SOURCES = {
    "builtin": "the procedural library (hcm-motion sample FAMILY)",
    "cmu": "CMU ASF/AMC clips (hcm-motion convert CLIP.amc --asf SUBJECT.asf)",
    "bvh": "BVH files, CMU-style or HCM-24 joint names (hcm-motion convert CLIP.bvh)",
    "amass": "AMASS .npz (SMPL, SMPL-H, SMPL-X; hcm-motion convert CLIP.npz)",
}


def convert(src: Path, *, asf: Path | None = None, motion_id: str | None = None) -> Motion:
    """Load ``src`` by its extension (``.amc``, ``.bvh``, ``.npz``)."""
    ext = src.suffix.lower()
    if not src.is_file():
        raise HCMInputError(f"{src}: no such file")
    if ext == ".amc":
        from hcm.motion.cmu import find_asf, load_cmu

        asf = asf or find_asf(src)
        if asf is None:
            raise HCMInputError(f"{src}: an AMC clip needs its skeleton: pass --asf SUBJECT.asf")
        return load_cmu(src, asf, motion_id=motion_id)
    if asf is not None:
        raise HCMInputError(f"{src}: --asf is only for .amc clips")
    if ext == ".bvh":
        from hcm.motion.bvh import load_bvh

        return load_bvh(src, motion_id=motion_id)
    if ext == ".npz":
        from hcm.motion.amass import load_amass

        return load_amass(src, motion_id=motion_id)
    raise HCMInputError(f"{src}: unknown motion format {ext or '(no extension)'!r}; expected .amc, .bvh or .npz")


def default_body_joints(motion: Motion) -> np.ndarray:
    """``joints_world (T, 24, 3)`` of ``motion`` on the default body at the mid phenotype."""
    from hcm.motion.ground import motion_joints
    from hcm.motion.retarget import default_body_rest

    rest, _ = default_body_rest()
    return motion_joints(motion, rest)


def _motion_out(out: str) -> Path:
    """``--out`` of convert and sample: a ``.npz`` file that can be written, checked before any work."""
    path = check_out_file(out, "the motion .npz")
    if path.suffix.lower() != ".npz":
        raise HCMInputError(f"{path}: the output must be a .npz file")
    return path


def _write(motion: Motion, out: Path) -> None:
    save_motion(out, motion, joints_world=default_body_joints(motion))


def _cmd_convert(args: argparse.Namespace) -> int:
    out = _motion_out(args.out)
    motion = convert(Path(args.src), asf=Path(args.asf) if args.asf else None, motion_id=args.id)
    _write(motion, out)
    print(f"{args.out}: {motion.id} ({motion.source}, {motion.split}), {motion.n_frames} frames at {motion.fps:g} fps")
    return 0


def _cmd_sample(args: argparse.Namespace) -> int:
    if args.family not in procedural.FAMILIES:
        raise HCMInputError(f"unknown motion family {args.family!r}; known: {', '.join(procedural.FAMILIES)}")
    if (bad := seed_problem(args.seed)) is not None:
        raise HCMInputError(bad)
    out = _motion_out(args.out)
    motion = procedural.sample(args.family, np.random.default_rng(args.seed))
    _write(motion, out)
    print(f"{args.out}: {motion.id} ({motion.split}), {motion.n_frames} frames at {motion.fps:g} fps")
    return 0


def _cmd_list(args: argparse.Namespace) -> int:
    print("families (hcm-motion sample FAMILY):")
    for name in procedural.FAMILIES:
        print(f"  {name}")
    print("sources:")
    for name, what in SOURCES.items():
        print(f"  {name:8s} {what}")
    print("splits (stable hash of the motion id):")
    for name in SPLITS:
        share = TEST_FRACTION if name == "test" else 1.0 - TEST_FRACTION
        print(f"  {name:8s} {share:.0%} of ids")
    return 0


def _cmd_preview(args: argparse.Namespace) -> int:
    from hcm.motion.preview import render_preview

    src = Path(args.motion)
    out = check_out_file(args.out, "the .png or .gif preview")
    motion = load_motion(src)
    joints = None
    with np.load(src, allow_pickle=False) as z:
        if "joints_world" in z.files:
            joints = z["joints_world"].astype(np.float64)
    if joints is None or joints.shape != (motion.n_frames, 24, 3):
        joints = default_body_joints(motion)
    out = render_preview(joints, out, fps=motion.fps, contacts=motion.contacts,
                         title=f"{motion.id} [{motion.source}, {motion.split}]")
    print(f"{out}: preview of {motion.id}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = ArgumentParser(prog="hcm-motion", description="Motions for HCM-bench (SMPL-24, 30 fps).")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("convert", help="convert an AMC (+ASF), BVH or AMASS .npz clip to motion.npz")
    p.add_argument("src", help="the clip: .amc, .bvh or .npz (AMASS)")
    p.add_argument("--asf", help="the ASF skeleton of an .amc clip (default: SUBJECT.asf beside it)")
    p.add_argument("--id", help="motion id (default: SOURCE/STEM)")
    p.add_argument("--out", required=True, help="output motion.npz")
    p.set_defaults(func=_cmd_convert)
    p = sub.add_parser("sample", help="sample a procedural motion")
    p.add_argument("family", help="motion family (see hcm-motion list)")
    p.add_argument("--seed", type=int, required=True, help="random seed")
    p.add_argument("--out", required=True, help="output motion.npz")
    p.set_defaults(func=_cmd_sample)
    p = sub.add_parser("list", help="list motion families, sources and splits")
    p.set_defaults(func=_cmd_list)
    p = sub.add_parser("preview", help="draw the skeleton over time (side and top views)")
    p.add_argument("motion", help="a motion.npz")
    p.add_argument("--out", required=True, help="preview.png or preview.gif")
    p.set_defaults(func=_cmd_preview)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status (2 on bad input, with one line on stderr)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except HCMInputError as exc:
        print(f"hcm-motion: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
