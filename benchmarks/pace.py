"""PACE against the direct baseline on one dataset, its ablation rows, and its runtime curve.

    python benchmarks/pace.py DATASET --work DIR [--ledger FILE.json] [--noise paper|zero] [--seed 0]
                              [--steps 500] [--sequences N] [--only I,LO-HI] [--workers N]
    python benchmarks/pace.py --runtime [--frames 250 500 1000 2000] [--people 4] [--steps 500]

With a DATASET: ``hcm-perceive`` (simulated SLAM, ``--noise``) → ``hcm-baseline direct`` and
``hcm-baseline pace --stages 1,2,3,4 --variants`` → ``hcm-eval`` of every folder, printed as the paper's
ablation table (our numbers), then PACE's change against direct beside the targets (``TARGETS`` below,
the paper's own changes, quoted in docs/pace.md), and the stage-order checks. Each sequence is scored as
it finishes into the ledger (``--ledger``, benchmarks/ledger.py; without it, in memory), and the tables
pool the ledger's records: a sequence scored on another machine (from the same dataset config, code and
options) counts without being here, so a long run can be made a few sequences at a time, on machines
that keep nothing but the ledger (``hcm-generate --only`` makes just the sequences it still lacks).
Everything under ``--work`` is kept too, and a rerun resumes. ``--ledger-only`` prints the tables of what
the ledger holds for this code and these options, running and perceiving nothing.

With ``--runtime``: PACE's wall time (all four stages) on fixture sequences (hcm.fixtures, simulated
perception, no rendering) of each ``--frames`` length with ``--people`` people, in one process, and how it
grows: the ratio of the longest to the shortest and the exponent of a power-law fit.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))  # benchmarks/ledger.py, however this file is loaded

from evaluation.paper import COLUMNS, HCM_TABLE as PAPER, LABELS

ROWS = ("direct", "stage1", "stage2", "stage3", "stage4_no_pcl", "stages_2-4", "stages_3-4", "stage4")
#: PACE against direct: the largest relative change each column may have (None: "not worse").
TARGETS = {"W-MPJPE": -0.24, "WA-MPJPE": -0.38, "W-RJE": -0.23, "PA-MPJPE": 0.0, "ACCEL": -0.65, "ATE": -0.11,
           "ATE-S": -0.70, "CAM ACCEL": 0.0}


def _fmt(v) -> str:
    return "—" if v is None else f"{v:.1f}"


def perceived(dataset: Path, work: Path, *, noise: str, seed: int, sequences: int | None,
              only: tuple[int, ...] | None = None) -> tuple[list[str], Path]:
    """The dataset perceived once into ``WORK/obs_NOISE`` (only the sequences not yet there) and a folder
    of links to those of index below ``sequences`` (all when ``None``) and, with ``only``, among those
    indices, ``WORK/obs_NOISE_N[_only_I_J…]``, which keeps the runner to them. Returns the names of the
    sequences on this machine and that folder (shared by benchmarks/methods.py)."""
    from baselines.perception.perceive import perceive_dataset
    from hcm.io.atomic import write_json
    from hcm.io.dataset import Dataset
    from ledger import perception_stamp

    ds = Dataset(dataset)
    names = [n for n in ds.sequence_names if chosen(n, sequences, only)]
    obs = work / f"obs_{noise}"
    preset = noise_preset(noise)
    # Observations already here are reused only when made from this ground truth, seed, preset and
    # perception code (a stamp per sequence): others would be scored as these.
    stamps = {n: perception_stamp(dataset, n, noise=preset.to_dict(), seed=seed) for n in names}
    todo = [n for n in names if not (obs / n / "tracks.npz").is_file() or not (obs / n / "intrinsics.npz").is_file()
            or not (obs / ".made_from" / f"{n}.json").is_file()
            or json.loads((obs / ".made_from" / f"{n}.json").read_text()) != stamps[n]]
    stale = [n for n in todo if (obs / n).exists()]
    if stale:
        print(f"{obs}: {len(stale)} sequences' observations were made from other ground truth, seed, noise or "
              f"perception code (or say nothing of it): perceived again ({', '.join(stale[:4])}"
              f"{' …' if len(stale) > 4 else ''})")
    if todo:
        perceive_dataset(dataset, obs, noise=preset, seed=seed, sequences=todo)
        for n in todo:
            write_json(obs / ".made_from" / f"{n}.json", stamps[n])
    sub = work / (f"obs_{noise}_{sequences or 'all'}" + (f"_only_{'_'.join(map(str, only))}" if only else ""))
    sub.mkdir(parents=True, exist_ok=True)
    for n in names:
        link = sub / n
        if not link.exists():
            link.symlink_to((obs / n).resolve(), target_is_directory=True)
    return names, sub


def noise_preset(noise: str):
    """The perception preset named ``noise``, or ``zero``: perfect detections and a drift-free SLAM that
    keeps only its unknown unit (a diagnosis; shared with benchmarks/pace_trace.py)."""
    from baselines.perception.noise import PRESETS, get_preset

    return PRESETS["paper"].scaled("zero", 0.0) if noise == "zero" else get_preset(noise)


def add_selection(ap: argparse.ArgumentParser) -> None:
    """``--sequences N`` and ``--only I,LO-HI``: which of the dataset's sequences a benchmark runs and
    pools (shared by benchmarks/methods.py)."""
    ap.add_argument("--sequences", type=int, default=None, help="only the first N sequences")
    ap.add_argument("--only", default=None, metavar="I,LO-HI",
                    help="only these sequence indices (e.g. 3,10,14-18; with --sequences, those below N): a run "
                         "of a few chosen sequences, and the table pooled over them")


def parse_selection(ap: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """``args.only`` as the sorted indices (None: not given); a malformed one is argparse's error (exit 2)."""
    from generator.cli import parse_only
    from hcm.errors import HCMInputError

    try:
        args.only = parse_only(args.only)
    except HCMInputError as e:
        ap.error(str(e))


def chosen(name: str, sequences: int | None, only: tuple[int, ...] | None = None) -> bool:
    """Whether sequence ``name`` (``seq_00012``) is one of the first ``sequences`` of its dataset (any when
    ``None``) and, with ``only`` (``--only``), one of those indices."""
    i = int(name.removeprefix("seq_"))
    return (sequences is None or i < sequences) and (only is None or i in only)


def about(dataset: Path):
    """What the tables say of a sequence (kept in the ledger: the sequence need not be here to be listed)."""
    from hcm.io.dataset import Dataset

    ds = Dataset(dataset)

    def of(name: str) -> dict:
        seq = ds.sequence(name, person_keys=("frames",))
        path = float(np.linalg.norm(np.diff(seq.camera.centers, axis=0), axis=1).sum())
        return {"camera": seq.meta["camera"]["heuristic"], "camera_path_m": round(path, 4),
                "n_people": len(seq.people), "n_frames": seq.n_frames}
    return of


def _ground_truth(ledger, key: str, name: str) -> str:
    return json.dumps(ledger.record(key, name)["inputs"]["gt"], sort_keys=True)


def _recorded(ledger, keys: list[str], n: int | None, only: tuple[int, ...] | None) -> list[str]:
    return [x for x in set.intersection(*(set(ledger.names(k)) for k in keys)) if chosen(x, n, only)]


def scored_names(ledger, keys: list[str], n: int | None, only: tuple[int, ...] | None = None) -> list[str]:
    """The sequences every method of ``keys`` has a record of, made from the same ground truth (one table
    compares the same sequences), among the first ``n`` and ``only``."""
    return sorted(x for x in _recorded(ledger, keys, n, only)
                  if len({_ground_truth(ledger, k, x) for k in keys}) == 1)


def say_other_ground_truth(ledger, keys: list[str], names: list[str], n: int | None,
                           only: tuple[int, ...] | None = None) -> list[str]:
    """Print, and return, the sequences every method of ``keys`` has a record of that the table
    (``names``, :func:`scored_names`) leaves out because the records were made from different ground truth (the sha256 of ``spec.json``,
    ``camera.npz``, ``people.npz``): the generator's output changed between them, and the dataset config
    alone cannot tell which is today's. Regenerating those sequences here reruns whatever does not match."""
    other = sorted(set(_recorded(ledger, keys, n, only)) - set(names))
    if other:
        methods = [ledger.data["methods"][k]["method"] for k in keys]
        print(f"\n{len(other)} sequences left out: {', '.join(methods)} have records of them made from different "
              f"ground truth ({', '.join(x.removeprefix('seq_') for x in other)}; the generator's output changed "
              "between those runs): make them with `hcm-generate ... --only "
              f"{','.join(str(int(x.removeprefix('seq_'))) for x in other)}` (the dataset's own flags) and rerun, "
              "which reruns each method whose record is not of them\n")
    return other


def say_missing(args: argparse.Namespace, names: list[str]) -> None:
    """With ``--sequences N`` or ``--only``: the sequences asked for that the table lacks, and the command
    that makes them."""
    if args.sequences is None and args.only is None:
        return
    from generator.spec import sequence_name

    asked = [i for i in (args.only if args.only is not None else range(args.sequences))
             if args.sequences is None or i < args.sequences]
    missing = [i for i in asked if sequence_name(i) not in names]
    if missing:
        which = f"the first {args.sequences}" if args.only is None else "the sequences asked for"
        print(f"\n{len(missing)} of {which} are neither in the ledger nor in {args.dataset}: make them with "
              f"`hcm-generate ... {f'--n {args.sequences} ' if args.sequences else ''}--only "
              f"{','.join(map(str, missing))}` (the dataset's own flags) and rerun\n")


def pace_options(steps: int, config: str | None, *, variants: bool = True):
    """PACE as this benchmark runs it: ``steps`` a stage, every stage's folder and (``variants``) the
    ablation rows written (shared by benchmarks/methods.py)."""
    from baselines.pace.config import PaceConfig
    from baselines.pace.method import PaceOptions

    base = PaceConfig.from_file(config) if config else PaceConfig()
    return PaceOptions(config=base.with_steps(steps), write_stages=(1, 2, 3, 4) if variants else (), variants=variants)


def accuracy(args: argparse.Namespace) -> None:
    from baselines.pace.config import merged
    from ledger import Ledger, pooled, run_scored

    work: Path = args.work
    if args.ledger_only:  # the ledger's table, nothing run or perceived here
        local, sub = [], work
    else:
        local, sub = perceived(args.dataset, work, noise=args.noise, seed=args.seed, sequences=args.sequences,
                               only=args.only)
    ledger = Ledger.open(args.ledger, args.dataset, read_only=args.ledger_only)
    common = dict(names=local, dataset=args.dataset, obs=sub, work=work, noise=args.noise, seed=args.seed,
                  workers=args.workers, about=about(args.dataset))
    t0 = time.perf_counter()
    kd = run_scored(ledger, "direct", None, row_folders={"direct": work / "direct"}, **common)
    opts = pace_options(args.steps, args.config)
    pace_rows = {r: work / "pace" if r == "stage4" else work / "pace" / r for r in ROWS if r != "direct"}
    kp = run_scored(ledger, "pace", opts, row_folders=pace_rows, **common)
    if not args.ledger_only:
        print(f"methods ran in {time.perf_counter() - t0:.0f} s (only what the ledger and the work folder lacked)")
    names = scored_names(ledger, [kd, kp], args.sequences, args.only)
    other = say_other_ground_truth(ledger, [kd, kp], names, args.sequences, args.only)
    if not names:
        raise SystemExit("pace.py: no sequence scored by both direct and PACE on the same ground truth")
    say_missing(args, names + other)
    rows = {"direct": pooled(ledger, kd, "direct", names)}
    rows.update({r: pooled(ledger, kp, r, names) for r in pace_rows})
    info = {n: ledger.record(kp, n)["about"] for n in names}
    frames = sum(info[n]["n_frames"] for n in names)
    print(f"\ndataset {args.dataset}: {len(names)} sequences ({len(set(names) & set(local))} of them on this "
          f"machine, the rest from the ledger {args.ledger}), {frames} frames; noise {args.noise}, seed "
          f"{args.seed}, {args.steps} steps a stage\n")
    for n in names:  # what ATE-S (mm, no scale) is measured against
        print(f"{n}: camera {info[n]['camera']}, path {info[n]['camera_path_m']:.2f} m, {info[n]['n_people']} people")
    print()
    print("| method | " + " | ".join(COLUMNS) + " |")
    print("|---|" + "---|" * len(COLUMNS))
    for r in ROWS:
        print(f"| {LABELS[r]} | " + " | ".join(_fmt(rows[r].get(c)) for c in COLUMNS) + " |")
    print("\nthe paper's (its HCM table):\n")
    print("| method | " + " | ".join(COLUMNS) + " |")
    print("|---|" + "---|" * len(COLUMNS))
    for r, vals in PAPER.items():
        print(f"| {LABELS.get(r, r)} | " + " | ".join(f"{v:.1f}" for v in vals) + " |")
    print("\nPACE (stage 4) against direct, relative change:\n")
    print("| column | direct | PACE | change | target | paper | |")
    print("|---|---|---|---|---|---|---|")
    init = PAPER["direct"]
    for i, c in enumerate(COLUMNS):
        d, p = rows["direct"].get(c), rows["stage4"].get(c)
        if d is None or p is None or d == 0:
            print(f"| {c} | {_fmt(d)} | {_fmt(p)} | — | — | — | not scored |")
            continue
        change = p / d - 1
        paper = PAPER["stage4"][i] / init[i] - 1
        ok = change <= TARGETS[c] + (1e-9 if TARGETS[c] == 0 else 0)
        goal = "not worse" if TARGETS[c] == 0 else f"≤ {TARGETS[c]:+.0%}"
        print(f"| {c} | {d:.1f} | {p:.1f} | {change:+.1%} | {goal} | {paper:+.1%} | {'met' if ok else 'MISSED'} |")
    per_sequence(ledger, kd, kp, names)
    s = {r: rows[r] for r in ROWS}
    # Under a plan whose stage 3 already frees and weighs everything stage 4 does (the camera-early plan),
    # "stages 3-4 at once" is stage 3 itself: its check compares stage 3 with stage 4 and tests nothing.
    st = opts.config.stages
    m34 = merged(st[2:], "stages_3-4")
    same34 = set(m34.variables) == set(st[2].variables) and set(m34.terms) == set(st[2].terms)
    checks = [
        ("W-MPJPE falls from stage 1 to stage 4",
         all((s[a]["W-MPJPE"] or 0) >= (s[b]["W-MPJPE"] or 0) for a, b in
             [("stage1", "stage2"), ("stage2", "stage3"), ("stage3", "stage4")])),
        ("ACCEL drops at stage 3", (s["stage3"]["ACCEL"] or 0) < (s["stage2"]["ACCEL"] or 0)),
        ("stage 4 without E_PCL is worse on ATE", (s["stage4_no_pcl"]["ATE"] or 0) > (s["stage4"]["ATE"] or 0)),
        ("stages 2-4 at once worse on W-MPJPE", (s["stages_2-4"]["W-MPJPE"] or 0) > (s["stage4"]["W-MPJPE"] or 0)),
        ("stages 3-4 at once worse on W-MPJPE", (s["stages_3-4"]["W-MPJPE"] or 0) > (s["stage4"]["W-MPJPE"] or 0)),
    ]
    print("\nstage order (the paper's):\n")
    for text, ok in checks:
        if text.startswith("stages 3-4") and same34:
            print(f"- {text}: not a test under this plan (stages 3-4 at once free and weigh what stage 3 does)")
            continue
        print(f"- {text}: {'yes' if ok else 'NO'}")
    here = [n for n in names if n in local]
    if args.figures and here:  # the sequence here whose camera moves most: the stages show there
        figures(args, max(here, key=lambda n: info[n]["camera_path_m"]))


def per_sequence(ledger, kd: str, kp: str, names: list[str]) -> None:
    """Every sequence's W-MPJPE, ATE and ATE-S for direct and PACE (stage 4): a pooled change can hide one
    sequence made worse."""
    from ledger import pooled

    cols = ("W-MPJPE", "ATE", "ATE-S")
    print("\nper sequence, direct → PACE (stage 4):\n")
    print("| sequence | camera | " + " | ".join(cols) + " |")
    print("|---|---|" + "---|" * len(cols))
    for n in names:
        a, b = pooled(ledger, kd, "direct", [n]), pooled(ledger, kp, "stage4", [n])
        cells = [f"{_fmt(a.get(c))} → {_fmt(b.get(c))}" for c in cols]
        print(f"| {n} | {ledger.record(kp, n)['about'].get('camera', '?')} | " + " | ".join(cells) + " |")


def figures(args: argparse.Namespace, name: str) -> None:
    """``pace_losses.png`` (every stage's loss curve of one sequence) and ``pace_topdown.png`` (camera and
    people seen from above: direct, then after each stage, each Sim(3)-aligned to the ground truth on its
    camera centres and matched pelvis paths together) in ``--figures``."""
    import json

    import matplotlib

    from evaluation.matching import match_tracks, shared_frames
    from evaluation.metrics import fit_alignment
    from evaluation.plots import new_figure
    from hcm.conventions import ROOT_JOINT
    from hcm.io.atomic import atomic_open
    from hcm.io.dataset import Dataset
    from hcm.io.predictions import read_prediction

    log = json.loads((args.work / "pace" / "logs" / f"{name}.json").read_text())
    fig = new_figure(figsize=(11, 3.2))
    axes = fig.subplots(1, 4)
    from baselines.pace.config import TERMS

    term_color = dict(zip(TERMS, matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]))
    for ax, st in zip(axes, log["stages"][:4]):
        steps = np.arange(len(st["total"]))
        ax.semilogy(steps, st["total"], "k-", lw=2, label="total (weighted)")
        for term in TERMS:  # one colour per term in every panel
            v = np.asarray(st["terms"].get(term, []), float)
            if len(v) and np.all(v > 0):
                ax.semilogy(steps, v, lw=1, color=term_color[term], label=term)
        ax.set_title(f"{st['name']} ({st['seconds']:.0f} s)")
        ax.set_xlabel("step")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("energy (terms unweighted)")
    axes[-1].legend(fontsize=6, loc="upper right")
    fig.suptitle(f"PACE loss curves, {name}")
    fig.tight_layout()
    out = Path(args.figures)
    out.mkdir(parents=True, exist_ok=True)
    with atomic_open(out / "pace_losses.png", "wb") as f:
        fig.savefig(f, format="png", dpi=90)

    gt = Dataset(args.dataset).sequence(name)
    panels = [("direct", args.work / "direct")] + [(f"stage {i}", args.work / "pace" / f"stage{i}") for i in range(1, 5)]
    fig = new_figure(figsize=(15, 3.4))
    axes = fig.subplots(1, len(panels))
    colors = matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]
    gt_c = gt.camera.centers
    for ax, (label, folder) in zip(axes, panels):
        pred = read_prediction(folder / f"{name}.npz", n_frames=gt.n_frames)
        pc = pred.camera.centers
        pairs = match_tracks([t.frames for t in pred.tracks], [t.bbox for t in pred.tracks],
                             [p.frames for p in gt.people], [p.bbox for p in gt.people]).pairs
        person_of = {k: p for k, p, _ in pairs}
        # One Sim(3) on the camera centres and the matched pelvis paths together: a camera that barely
        # moves cannot fix the alignment alone.
        src, dst = [pc], [gt_c]
        for k, p in person_of.items():
            _, it, ip = shared_frames(pred.tracks[k].frames, gt.people[p].frames)
            src.append(pred.tracks[k].joints_world[it, ROOT_JOINT])
            dst.append(gt.people[p].joints_world[ip, ROOT_JOINT])
        world = fit_alignment(np.concatenate(src), np.concatenate(dst), with_scale=True)
        ax.plot(gt_c[:, 0], gt_c[:, 1], "k-", lw=2)
        ax.plot(*world.apply(pc)[:, :2].T, "k--", lw=1.2)
        for i, person in enumerate(gt.people):
            root = person.joints_world[:, ROOT_JOINT]
            ax.plot(root[:, 0], root[:, 1], "-", color=colors[i % len(colors)], lw=2)
        for k, tr in enumerate(pred.tracks):
            root = world.apply(tr.joints_world[:, ROOT_JOINT])
            c = colors[person_of[k] % len(colors)] if k in person_of else "0.5"
            ax.plot(root[:, 0], root[:, 1], "--", color=c, lw=1.2)
        ax.set_title(label)
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("y (m); solid: ground truth, dashed: estimate")
    fig.suptitle(f"{name} from above: camera (black) and people; each estimate Sim(3)-aligned on camera and people")
    fig.tight_layout()
    with atomic_open(out / "pace_topdown.png", "wb") as f:
        fig.savefig(f, format="png", dpi=90)
    print(f"figures: {out / 'pace_losses.png'}, {out / 'pace_topdown.png'}")


def runtime(args: argparse.Namespace) -> None:
    import torch

    from baselines.pace.method import run_pace
    from runtime import fitted_exponent, fixture_observations

    opts = pace_options(args.steps, args.config, variants=False)
    print(f"PACE runtime, all four stages of {args.steps} steps, {args.people} people, one process, "
          f"{torch.get_num_threads()} torch threads, device {args.device}\n")
    print("| frames | windows | seconds | seconds per step |")
    print("|---|---|---|---|")
    times = []
    with tempfile.TemporaryDirectory(prefix="hcm-pace-rt-") as tmp:
        observations = fixture_observations(Path(tmp))  # benchmarks/runtime.py's sequences
        for n in args.frames:
            obs = observations(args.people, n)
            t0 = time.perf_counter()
            res = run_pace(obs, opts, device=args.device)
            dt = time.perf_counter() - t0
            times.append(dt)
            steps = sum(s["steps"] for s in res.log["stages"])
            print(f"| {n} | {res.log['init']['n_windows']} | {dt:.1f} | {dt / max(steps, 1):.3f} |")
    slope = fitted_exponent(args.frames, times)
    print(f"\nruntime({args.frames[-1]}) / runtime({args.frames[0]}) = {times[-1] / times[0]:.2f}; "
          f"fitted exponent {slope:.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dataset", type=Path, nargs="?")
    ap.add_argument("--work", type=Path, help="observations and predictions (kept; a rerun resumes)")
    ap.add_argument("--ledger", type=Path, default=None, metavar="FILE.json",
                    help="per-sequence scores kept across runs and machines (benchmarks/ledgers/; docs/pace.md)")
    ap.add_argument("--ledger-only", action="store_true",
                    help="print the tables of what --ledger holds (of this code and options); run nothing")
    ap.add_argument("--noise", default="paper", help="low, paper, high, or zero (perfect detections, a drift-free "
                                                     "SLAM with its unknown scale: a diagnosis)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--steps", type=int, default=500, help="steps of every stage (the paper: 500)")
    add_selection(ap)
    ap.add_argument("--runtime", action="store_true", help="the runtime curve instead of the accuracy table")
    ap.add_argument("--frames", type=int, nargs="+", default=[250, 500, 1000, 2000])
    ap.add_argument("--people", type=int, default=4)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--workers", type=int, default=1, help="sequences run at once (the runner's processes)")
    ap.add_argument("--config", default=None, metavar="FILE.json", help="PACE config keys to override (docs/pace.md)")
    ap.add_argument("--figures", default=None, metavar="DIR",
                    help="also draw the loss curves and the top-down views of the first sequence into DIR")
    args = ap.parse_args()
    parse_selection(ap, args)
    if args.runtime:
        runtime(args)
    elif args.dataset is None or args.work is None:
        ap.error("a DATASET and --work are needed (or --runtime)")
    elif args.ledger_only and args.ledger is None:
        ap.error("--ledger-only needs --ledger FILE.json")
    else:
        accuracy(args)


if __name__ == "__main__":
    main()
