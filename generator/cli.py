"""``hcm-generate``: render an HCM dataset (a thin layer over :mod:`generator.dataset`).

    hcm-generate --n 25 --out DIR [--seed 0] [--frames 300] [--resolution 1280x720]
                 [--quality auto|final|preview] [--camera random|dolly_zoom|…] [--people 1-8]
                 [--motions builtin|PATH] [--workers N] [--shard K/N] [--only 0,3,9-24] [--no-rgb]
                 [--scheduler tcp://HOST:8786]
    hcm-generate --from-spec DIR/seq_00003/spec.json --out OTHER [--quality …]

Exit status: 0 done, 1 some sequences failed, 2 bad input, 130 interrupted (rerun to finish).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hcm.cli import ArgumentParser
from hcm.errors import HCMInputError


def _range(text: str) -> tuple[int, int]:
    try:
        lo, _, hi = text.partition("-")
        return int(lo), int(hi or lo)
    except ValueError:
        raise HCMInputError(f"--people: expected LO-HI (e.g. 1-8) or N, got {text!r}") from None


def _resolution(text: str) -> tuple[int, int]:
    try:
        w, h = text.lower().split("x")
        return int(w), int(h)
    except ValueError:
        raise HCMInputError(f"--resolution: expected WIDTHxHEIGHT (e.g. 1280x720), got {text!r}") from None


def _shard(text: str) -> tuple[int, int]:
    try:
        k, n = (int(v) for v in text.split("/"))
    except ValueError:
        raise HCMInputError(f"--shard: expected K/N with 0 <= K < N (e.g. 0/4), got {text!r}") from None
    if not 0 <= k < n:
        raise HCMInputError(f"--shard: expected K/N with 0 <= K < N (e.g. 0/4), got {text!r}")
    return k, n


def parse_only(text: str | None, n: int | None = None) -> tuple[int, ...] | None:
    """``--only 0,3,9-24`` → the sorted sequence indices (each below ``n`` where given); ``None`` when not
    given (shared by the benchmarks' ``--only``)."""
    if text is None:
        return None
    below = f" below --n {n}" if n is not None else ""
    bad = f"--only: expected sequence indices{below} as a comma-separated list of I or LO-HI " \
          f"(e.g. 0,3,9-24), got {text!r}"
    out: set[int] = set()
    for part in text.split(","):
        lo, sep, hi = part.strip().partition("-")
        try:
            a, b = int(lo), int(hi) if sep else int(lo)
        except ValueError:
            raise HCMInputError(bad) from None
        if not 0 <= a <= b or (n is not None and b >= n):
            raise HCMInputError(bad)
        out.update(range(a, b + 1))
    return tuple(sorted(out))


def parser() -> argparse.ArgumentParser:
    from generator.cameras import CAMERA_CHOICES
    from generator.scenes import SCENE_FAMILIES

    ap = ArgumentParser(prog="hcm-generate", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True, help="dataset folder (created; a rerun resumes it)")
    ap.add_argument("--n", type=int, default=25, help="number of sequences (default 25)")
    ap.add_argument("--seed", type=int, default=0, help="dataset seed (default 0)")
    ap.add_argument("--frames", type=int, default=300, help="frames per sequence (default 300)")
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--resolution", default="1280x720", help="WIDTHxHEIGHT (default 1280x720)")
    ap.add_argument("--quality", default="auto", choices=("auto", "final", "preview"),
                    help="auto (default): final (Cycles) where Blender finds a GPU, else preview (Workbench)")
    ap.add_argument("--samples", type=int, default=16, help="Cycles samples for --quality final (default 16)")
    ap.add_argument("--no-denoise", action="store_true", help="turn Cycles denoising off")
    ap.add_argument("--motion-blur", type=float, default=0.0, metavar="SHUTTER",
                    help="--quality final only: blur the RGB with a shutter open SHUTTER frame intervals (0-1), "
                         "centred on each frame (default 0: off); ground truth, masks and depth stay of the frame")
    ap.add_argument("--camera", default="random", choices=CAMERA_CHOICES)
    ap.add_argument("--people", default="1-8", help="people per sequence, LO-HI (default 1-8)")
    ap.add_argument("--scenes", default=",".join(SCENE_FAMILIES), help="comma-separated scene families")
    ap.add_argument("--hair", action="store_true",
                    help="hair meshes over the painted hair (styles none, short, medium, ponytail drawn per person; "
                         "they are in the masks: a person's mask covers their hair)")
    ap.add_argument("--garments", action="store_true",
                    help="skirts and shorts as meshes over their painting where a look wears one (skinned to the "
                         "body; in the person's mask like the body)")
    ap.add_argument("--motions", default="builtin", help="builtin (procedural library) or a folder of motion .npz")
    ap.add_argument("--workers", type=int, default=1, help="Blender processes at once (default 1)")
    ap.add_argument("--shard", default="0/1", help="K/N: make only sequences with index %% N == K (default 0/1)")
    ap.add_argument("--only", default=None, metavar="I,LO-HI",
                    help="make only these sequence indices (e.g. 0,3,9-24), each below --n; with --shard, "
                         "those of this shard")
    ap.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="a running dask.distributed scheduler (tcp://host:8786): each sequence becomes one of its "
                         "tasks; the workers must share --out's folder at the same path (docs/scale.md)")
    ap.add_argument("--no-rgb", action="store_true",
                    help="no RGB frames: ground truth, masks and depth only (the same ground truth; enough for "
                         "simulated perception and the benchmark scripts, not for a method that reads images)")
    ap.add_argument("--no-usd", action="store_true", help="skip scene.usdc (the scene, the camera and the bodies as UsdSkel)")
    ap.add_argument("--from-spec", help="render exactly the sequence a spec.json describes (its user scene and "
                    "motion files are looked for beside it, then in the folders of HCM_ASSET_PATH)")
    ap.add_argument("--quiet", action="store_true", help="no progress bars")
    return ap


def main(argv: list[str] | None = None) -> int:
    from generator.dataset import GenerateOptions, generate_dataset, generate_from_spec
    from generator.spec import GeneratorConfig

    args = parser().parse_args(argv)
    try:
        width, height = _resolution(args.resolution)
        if args.from_spec and args.only is not None:
            raise HCMInputError("--only: not with --from-spec (a spec is one sequence)")
        if not args.from_spec and args.n < 1:
            raise HCMInputError(f"--n: expected a number of sequences >= 1, got {args.n}")
        opts = GenerateOptions(quality=args.quality, samples=args.samples, denoise=not args.no_denoise,
                               workers=args.workers, shard=_shard(args.shard), usd=not args.no_usd, rgb=not args.no_rgb,
                               scheduler=args.scheduler, motion_blur=args.motion_blur,
                               progress=not args.quiet, only=parse_only(args.only, args.n))
        if args.from_spec:
            return generate_from_spec(Path(args.from_spec), Path(args.out), opts)
        config = GeneratorConfig(seed=args.seed, n_frames=args.frames, fps=args.fps, width=width, height=height,
                                 camera=args.camera, people=_range(args.people), motions=args.motions,
                                 scenes=tuple(s.strip() for s in args.scenes.split(",") if s.strip()),
                                 quality=args.quality, samples=args.samples, denoise=not args.no_denoise,
                                 hair=args.hair, garments=args.garments)
        return generate_dataset(config, Path(args.out), n=args.n, options=opts)
    except HCMInputError as e:
        print(f"hcm-generate: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("hcm-generate: interrupted; rerun the same command to finish (complete sequences are kept)",
              file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
