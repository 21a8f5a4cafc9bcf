"""``hcm-baseline METHOD --obs OBS --out PRED [--workers N | --scheduler ADDRESS] [--device cpu|cuda] [--force]
[--seed S] [flags]``.

One subcommand per method of the registry (:data:`baselines.runner.METHODS`); the method's own flags
follow the common ones. See docs/runner.md.
"""

from __future__ import annotations

import argparse
import sys

from hcm.cli import ArgumentParser
from hcm.errors import HCMInputError

PROG = "hcm-baseline"


def build_parser(methods: dict) -> argparse.ArgumentParser:
    """The parser, one subcommand per entry of ``methods`` (name → Method, or the MethodUnavailable error)."""
    from baselines.runner import Method

    ap = ArgumentParser(
        prog=PROG, description="Run a method on observations (hcm-perceive's output) and write its predictions. "
        "Exit status: 0 done, 1 sequences lost with their cluster workers, 2 bad input, 130 interrupted "
        "(sequences finished are kept; rerun to go on).")
    sub = ap.add_subparsers(dest="method", required=True, metavar="METHOD")
    for name, method in methods.items():
        if not isinstance(method, Method):
            sub.add_parser(name, help=f"(unavailable: {method})")
            continue
        p = sub.add_parser(name, help=method.help, description=method.help)
        p.add_argument("--obs", required=True, help="observations folder (hcm-perceive's output: seq_XXXXX/ folders)")
        p.add_argument("--out", required=True, help="predictions folder to write (seq_XXXXX.npz, method.json)")
        p.add_argument("--workers", type=int, default=1, help="processes running sequences in parallel (default 1)")
        p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="a running dask.distributed scheduler (tcp://host:8786): each sequence becomes one of "
                       "its tasks; its workers must read --obs at the same path (docs/scale.md)")
        p.add_argument("--device", choices=("cpu", "cuda"), default="cpu", help="torch device (default cpu)")
        p.add_argument("--force", action="store_true", help="redo sequences already in --out (default: skip them)")
        p.add_argument("--seed", type=int, default=0, help="seed given to the method (default 0)")
        method.add_arguments(p)
    return ap


def main(argv: list[str] | None = None) -> int:
    from baselines.runner import MethodUnavailable, RunInterrupted, SequencesLost, get_method, registry, run_method

    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        names = registry()
    except HCMInputError as e:
        print(f"{PROG}: {e}", file=sys.stderr)
        return 2
    methods: dict = {}
    for name in names:
        try:
            methods[name] = get_method(name)
        except MethodUnavailable as e:  # only this subcommand fails
            methods[name] = e
    chosen = next((a for a in argv if not a.startswith("-")), None)
    if isinstance(methods.get(chosen), MethodUnavailable):
        print(f"{PROG}: {methods[chosen]}", file=sys.stderr)
        return 2
    args = build_parser(methods).parse_args(argv)
    method = methods[args.method]
    try:
        if args.scheduler is not None and args.workers != 1:
            raise HCMInputError(f"--workers {args.workers} and --scheduler: give one (the cluster's workers run "
                                "the sequences)")
        options = method.options_from_args(args)
        written = run_method(method, args.obs, args.out, options=options, workers=args.workers, device=args.device,
                             force=args.force, seed=args.seed, progress=True, scheduler=args.scheduler)
    except HCMInputError as e:
        print(f"{PROG}: {e}", file=sys.stderr)
        return 2
    except SequencesLost as e:
        print(f"{PROG}: {e}; the others are written in {args.out}; rerun the same command to make them",
              file=sys.stderr)
        return 1
    except RunInterrupted as e:
        print(f"{PROG}: interrupted: {e.done} of {e.total} sequences done in {e.out} (the one running left "
              "nothing); rerun the same command to go on", file=sys.stderr)
        return 130
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    print(f"{PROG} {method.name}: {len(written)} sequences written → {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
