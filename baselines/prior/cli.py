"""``hcm-train-prior``: train the motion prior, or evaluate weights on motion files.

    hcm-train-prior [--motions builtin[,PATH...]] [--clips N] [--size S] [--epochs N] [--seed S]
                    [--aug-copies N --aug-speed MIN,MAX --aug-mirror --aug-bodies N --aug-still-deg D
                     --aug-root-tilt-deg D --short-share P] [--folders-all --hold-out IDS --folder-repeat R]
                    [--init W.pt] --out prior.pt
    hcm-train-prior --evaluate MOTION.npz... [--weights W] [--fit-steps 300]
    hcm-train-prior --finetune-translation [--weights BASE] [--steps N] [--seed S] --out prior.pt

Training is seeded and resumable: a rerun with the same arguments continues from ``OUT.ckpt``
(Ctrl-C or SIGTERM writes it and exits 130). The ``--aug-*`` and ``--short-*`` options are the training
data's augmentations, ``--folders-all``/``--hold-out`` learn from a user's own folders whole or all but
some clips (docs/prior.md, "Coverage"). ``--evaluate`` loads the shipped (or ``--weights``) prior and prints
one row per motion (frames, round-trip MPJPE of encode → decode with the true translation, latent-fit
MPJPE after ``--fit-steps`` Adam steps on z; mm, means over the clip's windows) and as the last line
``mean roundtrip_mm X fit_mm Y`` (means over the motions). Motions: HCM ``motion.npz``, AMASS
``.npz``, CMU ``.amc`` (its ``.asf`` beside it) or ``.bvh``. ``--finetune-translation`` runs the
second training phase (``baselines.prior.finetune``): the translation network of ``--weights`` (default
the shipped prior) trained further on the VAE's decoding of windows with detector-like errors, written
with the VAE unchanged to ``--out``. Exit 0 ok, 2 bad input (one line).
"""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

from hcm.cli import ArgumentParser
from hcm.errors import FormatError, HCMInputError
from hcm.io.validate import check_out_file


def _parser() -> argparse.ArgumentParser:
    from .train import TrainConfig

    d = TrainConfig()
    ap = ArgumentParser(prog="hcm-train-prior", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--motions", default=d.motions, help="builtin and/or folders, comma-separated (default builtin)")
    ap.add_argument("--clips", type=int, default=d.clips, help=f"procedural train clips (default {d.clips})")
    ap.add_argument("--size", default=d.size, help=f"decoder size s, m or l (default {d.size})")
    ap.add_argument("--epochs", type=int, default=d.epochs, help=f"passes over the windows (default {d.epochs})")
    ap.add_argument("--seed", type=int, default=d.seed)
    ap.add_argument("--batch", type=int, default=d.batch)
    ap.add_argument("--lr", type=float, default=d.lr)
    ap.add_argument("--logvar-init", type=float, default=d.logvar_init,
                    help=f"initial bias of the encoders' log-variance (default {d.logvar_init:g})")
    ap.add_argument("--aug-copies", type=int, default=d.aug_copies,
                    help="augmented copies of every clip, each at a random speed and maybe mirrored (default 0)")
    ap.add_argument("--aug-speed", default=f"{d.aug_speed_min:g},{d.aug_speed_max:g}", metavar="MIN,MAX",
                    help="speed range of the copies (default 1,1)")
    ap.add_argument("--aug-mirror", action="store_true", help="mirror half of the copies left-right")
    ap.add_argument("--aug-bodies", type=int, default=d.aug_bodies,
                    help="plan the procedural clips on this many sampled Anny bodies (default 0: the mid body)")
    ap.add_argument("--aug-still-deg", type=float, default=d.aug_still_deg,
                    help="per-step smooth rotations of the joints the library keeps still, up to this (degrees)")
    ap.add_argument("--aug-root-tilt-deg", type=float, default=d.aug_root_tilt_deg,
                    help="per-step smooth root pitch and roll up to this (degrees)")
    ap.add_argument("--aug-share", type=float, default=d.aug_share,
                    help=f"share of each batch the per-step rotations touch (default {d.aug_share:g})")
    ap.add_argument("--short-share", type=float, default=d.short_share,
                    help="share of each batch cut to a short window (default 0)")
    ap.add_argument("--short-min", type=int, default=d.short_min,
                    help=f"shortest such window in frames (default {d.short_min})")
    ap.add_argument("--folders-all", action="store_true",
                    help="learn from every motion of the --motions folders, whatever its id's split (your own split)")
    ap.add_argument("--hold-out", default="", metavar="IDS", help="motion ids never trained on, comma-separated")
    ap.add_argument("--folder-repeat", type=int, default=d.folder_repeat,
                    help="times each folder window appears per epoch (default 1)")
    ap.add_argument("--init", type=Path, help="start from these weights instead of a fresh initialisation")
    ap.add_argument("--threads", type=int, default=2, help="torch CPU threads (default 2)")
    ap.add_argument("--no-resume", action="store_true", help="ignore an existing checkpoint")
    ap.add_argument("--out", type=Path, help="weights file to write (.pt)")
    ap.add_argument("--evaluate", nargs="+", type=Path, metavar="MOTION", help="motion files to evaluate")
    ap.add_argument("--weights", type=Path,
                    help="weights for --evaluate, or the base of --finetune-translation (default: the shipped prior)")
    ap.add_argument("--fit-steps", type=int, default=300, help="latent-fit Adam steps for --evaluate")
    ap.add_argument("--finetune-translation", action="store_true",
                    help="the second phase: fine-tune the translation network of --weights on detector-like input")
    ap.add_argument("--steps", type=int, default=None, help="Adam steps of --finetune-translation (default 2000)")
    return ap


def read_motion(path: Path):
    """A motion file of any supported format (HCM motion.npz first, then by extension)."""
    from hcm.motion.cli import convert
    from hcm.motion.core import MOTION_KEYS, load_motion

    if not path.is_file():
        raise HCMInputError(f"{path}: no such file")
    if path.suffix.lower() == ".npz":
        import numpy as np

        try:
            with np.load(path, allow_pickle=False) as f:
                keys = set(f.files)
        except Exception as e:  # noqa: BLE001 - not a readable npz at all
            raise FormatError(path, None, "a .npz motion file", f"unreadable ({type(e).__name__})") from None
        if set(MOTION_KEYS) <= keys:
            return load_motion(path)
    return convert(path)


def evaluate(paths: list[Path], *, weights: Path | None, fit_steps: int) -> int:
    import torch

    from .api import MotionPrior
    from .data import at_fps
    from .evaluate import evaluation_windows, latent_fit_mpjpe, roundtrip_mpjpe

    if fit_steps < 0:
        raise HCMInputError(f"--fit-steps: expected an integer >= 0, got {fit_steps}")
    motions = [at_fps(read_motion(p)) for p in paths]  # read all first: a bad file fails before any work
    for path, motion in zip(paths, motions):
        if motion.n_frames < 2:
            raise HCMInputError(f"{path}: expected a motion of at least 2 frames at 30 fps, got {motion.n_frames}")
    prior = MotionPrior.load(weights)
    rt_all, fit_all = [], []
    print(f"{'motion':40s} {'frames':>7s} {'roundtrip_mm':>13s} {'fit_mm':>8s}")
    for path, motion in zip(paths, motions):
        ws = evaluation_windows(motion, rest_joints=prior.rest_joints)
        with torch.no_grad():
            rt = float(roundtrip_mpjpe(prior, ws).mean())
        fit = float(latent_fit_mpjpe(prior, ws, steps=fit_steps).mean())
        rt_all.append(rt)
        fit_all.append(fit)
        print(f"{path!s:40s} {motion.n_frames:7d} {rt:13.1f} {fit:8.1f}", flush=True)
    print(f"mean roundtrip_mm {sum(rt_all) / len(rt_all):.1f} fit_mm {sum(fit_all) / len(fit_all):.1f}")
    return 0


def train(args: argparse.Namespace) -> int:
    import torch

    from .train import TrainConfig, train_prior

    if args.out is None:
        raise HCMInputError("--out: expected the weights file to write (prior.pt), or --evaluate MOTION...")
    check_out_file(args.out, "the .pt weights")  # before hours of training, not after
    if args.threads < 1:
        raise HCMInputError(f"--threads: expected an integer >= 1, got {args.threads}")
    for src in [s.strip() for s in args.motions.split(",") if s.strip()]:
        if src != "builtin" and not Path(src).is_dir():
            raise HCMInputError(f"--motions: {src!r} is neither 'builtin' nor a folder of motions")
    try:
        speed = tuple(float(v) for v in args.aug_speed.split(","))
    except ValueError:
        speed = ()
    if len(speed) != 2:
        raise HCMInputError(f"--aug-speed: expected MIN,MAX (two numbers), got {args.aug_speed!r}")
    config = TrainConfig(motions=args.motions, clips=args.clips, size=args.size, epochs=args.epochs,
                         seed=args.seed, batch=args.batch, lr=args.lr, logvar_init=args.logvar_init,
                         aug_copies=args.aug_copies, aug_speed_min=speed[0], aug_speed_max=speed[1],
                         aug_mirror=bool(args.aug_mirror), aug_bodies=args.aug_bodies, aug_still_deg=args.aug_still_deg,
                         aug_root_tilt_deg=args.aug_root_tilt_deg, aug_share=args.aug_share,
                         short_share=args.short_share, short_min=args.short_min, folders_all=bool(args.folders_all),
                         hold_out=args.hold_out, folder_repeat=args.folder_repeat,
                         init="" if args.init is None else str(args.init))
    if args.init is not None and not args.init.is_file():
        raise HCMInputError(f"--init: {args.init}: no such weights file")
    torch.set_num_threads(args.threads)

    def stop(signum, frame):  # SIGTERM (kill, a batch system) ends the run as Ctrl-C does: checkpoint kept
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, stop)
    try:
        out = train_prior(config, out=args.out, resume=not args.no_resume, progress=True)
    finally:
        signal.signal(signal.SIGTERM, previous)
    print(f"{out}: written ({out.with_suffix('.json').name} beside it)")
    return 0


def finetune(args: argparse.Namespace) -> int:
    import torch

    from hcm.io.atomic import file_sha256

    from .api import SHIPPED, MotionPrior
    from .finetune import FinetuneConfig, finetune_translation, write_finetuned
    from .train import TrainConfig, training_windows

    if args.out is None or args.out.suffix != ".pt":
        raise HCMInputError(f"--out: expected the .pt weights file to write, got {args.out}")
    if args.threads < 1:
        raise HCMInputError(f"--threads: expected an integer >= 1, got {args.threads}")
    base = SHIPPED if args.weights is None else args.weights
    if args.out.resolve() == Path(base).resolve():
        raise HCMInputError(f"--out: {args.out} is the base weights file; write the fine-tuned prior elsewhere")
    config = FinetuneConfig(seed=args.seed, **({} if args.steps is None else {"steps": args.steps}))
    prior = MotionPrior.load(base)
    torch.set_num_threads(args.threads)
    windows = training_windows(TrainConfig.from_dict(prior.config))  # the base's own training data

    def stop(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, stop)
    try:
        state, record = finetune_translation(prior, windows, config, checkpoint=args.out.with_suffix(".ckpt"),
                                             progress=True, base_sha256=file_sha256(Path(base)))
    finally:
        signal.signal(signal.SIGTERM, previous)
    write_finetuned(Path(base), args.out, state, record)
    print(f"{args.out}: written ({args.out.with_suffix('.json').name} beside it)")
    return 0


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.evaluate:
            return evaluate(list(args.evaluate), weights=args.weights, fit_steps=args.fit_steps)
        if args.finetune_translation:
            return finetune(args)
        return train(args)
    except HCMInputError as e:
        print(f"hcm-train-prior: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("hcm-train-prior: interrupted (the checkpoint is kept; rerun to resume)", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
