"""``hcm-perceive DATASET --out OBS [--slam simulated|colmap] [--noise paper|low|high] [--seed S]``."""

from __future__ import annotations

import sys

from hcm.cli import ArgumentParser
from hcm.errors import FormatError, HCMInputError


def main(argv: list[str] | None = None) -> int:
    from baselines.perception.noise import PRESETS

    ap = ArgumentParser(prog="hcm-perceive", description="Write observations (docs/formats.md). Exit status: "
                                 "0 done, 1 some sequences got no SLAM (--slam colmap), 2 bad input, "
                                 "130 interrupted.")
    ap.add_argument("dataset", help="dataset folder (index.json)")
    ap.add_argument("--out", required=True, help="observations folder to write")
    ap.add_argument("--slam", default="simulated", choices=("simulated", "colmap"),
                    help="simulated (default, DROID-SLAM-like) or colmap (pycolmap on the rendered frames)")
    ap.add_argument("--noise", default="paper", choices=sorted(PRESETS))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--sequences", nargs="*", default=None, help="only these sequences")
    args = ap.parse_args(argv)
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    from baselines.perception.perceive import perceive_dataset

    if args.slam == "colmap":
        import pycolmap

        pycolmap.logging.minloglevel = 2  # COLMAP's INFO lines would bury the progress bar; errors still show
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
               TextColumn("ETA"), TimeRemainingColumn())
    try:
        from hcm.io.dataset import Dataset
        from hcm.io.validate import check_out_folder

        ds = Dataset(args.dataset)  # bad input is told before the bar starts
        check_out_folder(args.out, "the observations")
        with Progress(*columns, transient=False) as bar:
            n = len(args.sequences) if args.sequences else len(ds.sequence_names)
            task = bar.add_task("sequences", total=n)

            failed: list[str] = []

            def tick(name, obs):
                note = ""
                if obs.slam is None:
                    failed.append(name)
                    note = f": no SLAM ({obs.meta['slam'].get('failed', 'none')})"
                elif obs.slam.registered is not None and not obs.slam.registered.all():
                    note = f" ({int((~obs.slam.registered).sum())} frames not registered, interpolated)"
                bar.console.log(f"{name}{note}")
                bar.advance(task)

            names = perceive_dataset(args.dataset, args.out, noise=args.noise, seed=args.seed, slam=args.slam,
                                     sequences=args.sequences, progress=tick)
    except (FormatError, HCMInputError) as e:
        print(f"hcm-perceive: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("hcm-perceive: interrupted; sequences already written are complete", file=sys.stderr)
        return 130
    print(f"hcm-perceive: {len(names)} sequences → {args.out} (noise {args.noise}, seed {args.seed}, "
          f"slam {args.slam})")
    if failed:
        print(f"hcm-perceive: {len(failed)} sequences have no slam.npz (COLMAP built no model): {', '.join(failed)}; "
              "their meta.json says why", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
