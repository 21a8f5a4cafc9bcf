"""The paper's runtime curve on our methods: wall time against sequence length, one line per method and
number of people, with each method's fitted power-law exponent.

    python benchmarks/runtime.py [--methods direct,glamr,slahmr,pace] [--frames 250 500 1000 2000]
                                 [--people 1 4] [--schedule 1.0] [--max-seconds S] [--threads N]
                                 [--results FILE.json] [--plot docs/img/runtime.png] [--table-only]

Each point is one method run (``baselines.runner``'s ``Method.run``, one process) on a fixture sequence
(``hcm.fixtures``: an arc camera, simulated ``paper`` perception, no rendering) of ``--frames`` frames with
``--people`` people, timed from its observations to its prediction. Each method first runs once untimed
(one person, 30 frames, one step a phase), so no point pays for imports, weights or caches.

``--schedule F`` runs every method with its step counts times F (at least one step): PACE's steps a stage,
GLAMR-style's Adam steps, SLAHMR-style's root, smooth, first-chunk and later-chunk L-BFGS steps. What
sets how the cost grows with the length is kept: PACE's windows, SLAHMR-style's horizon growing
``chunk_size`` frames at a time (so its number of chunks, each re-optimising every frame before it, still
grows with the sequence) and its inner L-BFGS iterations. F = 1 is each method's default schedule; on two
CPU cores SLAHMR-style's takes hours at 2000 frames, so a smaller F is what this machine can measure: the
exponents, and the ratio of two methods at one F, are the figures to read (docs/baselines.md, "Runtime").

``--results FILE.json`` keeps every point as it is measured (written to a temporary name and renamed), so
a run stopped part-way resumes where it was: a point already there is not measured again. The file
records the settings it was measured with (schedule, threads, device, the torch version) and each
method's code fingerprint (``benchmarks/ledger.py``); a rerun with other settings is refused, and a
method whose code changed is measured again. ``--max-seconds S``: once a method's point took more than S,
its longer lengths at that number of people are skipped (said so in the table), since each is longer still.
``--table-only`` prints the table and the plot of what ``--results`` holds (a point missing shows as —).

A run that ended a phase early (SLAHMR-style's L-BFGS meeting a non-finite energy: its log's ``stopped``)
did not run its schedule, so its time is not the schedule's cost: the point is kept with the reason, shown
as "stopped" in the table, drawn as a cross, and left out of the exponents and the checks.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from hcm.errors import HCMInputError  # noqa: E402

METHODS = ("direct", "glamr", "slahmr", "pace")
RESULTS_FORMAT = "hcm-runtime"
RESULTS_VERSION = 1
#: The untimed warm-up run's length (one person, one step of every phase).
WARM_UP_FRAMES = 30
LABELS = {"direct": "direct", "glamr": "GLAMR-style", "slahmr": "SLAHMR-style", "pace": "PACE"}


def people_label(people: int) -> str:
    return "1 person" if people == 1 else f"{people} people"


def steps_times(n: int, fraction: float) -> int:
    """``n`` steps times ``fraction``, rounded, and at least one (``fraction`` 0: one step)."""
    return max(1, int(round(n * fraction)))


def scaled_options(method: str, fraction: float) -> Any:
    """``method``'s default options with every step count times ``fraction`` (``--schedule``); what sets the
    growth with the length (SLAHMR-style's ``chunk_size`` and ``lbfgs_max_iter``, PACE's windows) is kept."""
    if method == "direct":
        return None
    if method == "pace":
        from baselines.pace.config import PaceConfig
        from baselines.pace.method import PaceOptions

        config = PaceConfig()
        stages = tuple(replace(s, steps=steps_times(s.steps, fraction)) for s in config.stages)
        return PaceOptions(config=replace(config, stages=stages), write_stages=(), variants=False)
    if method == "glamr":
        from baselines.glamr.method import GlamrOptions

        d = GlamrOptions()
        return replace(d, steps=steps_times(d.steps, fraction))
    if method == "slahmr":
        from baselines.slahmr.method import SlahmrOptions

        d = SlahmrOptions()
        return replace(d, **{k: steps_times(getattr(d, k), fraction)
                             for k in ("root_iters", "smooth_iters", "init_steps", "chunk_steps")})
    raise ValueError(f"unknown method {method!r}")


def fitted_exponent(frames: list[int], seconds: list[float]) -> float:
    """The slope of log(seconds) against log(frames) (least squares); NaN with fewer than two points."""
    if len(frames) < 2:
        return math.nan
    return float(np.polyfit(np.log(frames), np.log(seconds), 1)[0])


class Results:
    """The measured points of one ``--results`` file (or of this run only, ``path=None``)."""

    def __init__(self, path: Path | None, settings: dict[str, Any], code: dict[str, str]):
        self.path, self.settings, self.code = path, settings, dict(code)
        self.points: dict[tuple[str, int, int], float] = {}
        #: Points whose run ended a phase early, with why (``stopped_phases``).
        self.stopped: dict[tuple[str, int, int], str] = {}
        if path is not None and path.exists():
            self._load(path)

    def _load(self, path: Path) -> None:
        try:
            d = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as e:
            raise HCMInputError(f"{path}: not a readable JSON file ({e})") from None
        if not isinstance(d, dict) or d.get("format") != RESULTS_FORMAT or d.get("version") != RESULTS_VERSION:
            raise HCMInputError(f"{path}: key 'format': expected {RESULTS_FORMAT!r} version {RESULTS_VERSION}")
        for key, value in self.settings.items():
            if d.get("settings", {}).get(key) != value:
                raise HCMInputError(f"{path}: key 'settings.{key}' is {d.get('settings', {}).get(key)!r}, this run's "
                                    f"is {value!r}; give another --results file (its points were measured so)")
        stale = sorted(m for m, sha in d.get("code", {}).items() if m in self.code and sha != self.code[m])
        for m in stale:
            print(f"{path}: {m}'s code changed since its points were measured: measured again", flush=True)
        for p in d.get("points", []):
            try:
                m, people, frames, seconds = p["method"], int(p["people"]), int(p["frames"]), float(p["seconds"])
            except (KeyError, TypeError, ValueError):
                raise HCMInputError(f"{path}: key 'points': expected method, people, frames, seconds in {p!r}") from None
            if m not in stale:
                self.points[(m, people, frames)] = seconds
                if p.get("stopped"):
                    self.stopped[(m, people, frames)] = str(p["stopped"])
        # Methods not run now keep their fingerprint, so their points stay checked against their code.
        self.code = {**{m: sha for m, sha in d.get("code", {}).items() if m not in stale}, **self.code}

    def add(self, method: str, people: int, frames: int, seconds: float, stopped: str | None = None) -> None:
        self.points[(method, people, frames)] = seconds
        if stopped:
            self.stopped[(method, people, frames)] = stopped
        if self.path is not None:
            from hcm.io.atomic import write_json

            points = [{"method": m, "people": p, "frames": f, "seconds": round(s, 3),
                       **({"stopped": self.stopped[(m, p, f)]} if (m, p, f) in self.stopped else {})}
                      for (m, p, f), s in sorted(self.points.items())]
            write_json(self.path, {"format": RESULTS_FORMAT, "version": RESULTS_VERSION, "settings": self.settings,
                                   "code": self.code, "points": points})

    def curve(self, method: str, people: int, frames: list[int], *,
              stopped: bool = False) -> tuple[list[int], list[float]]:
        """The lengths of one line whose runs ran their whole schedule (``stopped=True``: those that ended
        a phase early instead), in ``frames``' order, and their seconds."""
        got = [(f, self.points[(method, people, f)]) for f in frames
               if (method, people, f) in self.points and ((method, people, f) in self.stopped) == stopped]
        return [f for f, _ in got], [s for _, s in got]

    def complete(self, method: str, people: int, frames: int) -> float | None:
        """The seconds of a point whose run ran its whole schedule, or None."""
        key = (method, people, frames)
        return None if key in self.stopped else self.points.get(key)


def stopped_phases(output: Any) -> str | None:
    """Why a method's run ended a phase early (its log's ``stages[i].stopped``, as SLAHMR-style's), or None."""
    log = getattr(output, "log", None)
    stages = log.get("stages", []) if isinstance(log, dict) else []
    why = [f"{s.get('name', '?')}: {s['stopped']}" for s in stages if isinstance(s, dict) and s.get("stopped")]
    return "; ".join(why) or None


def skip_reason(results: Results, method: str, people: int, frames: int, frame_list: list[int],
                max_seconds: float | None) -> str | None:
    """Why ``(method, people, frames)`` is not measured (``--max-seconds``), or None."""
    if max_seconds is None:
        return None
    for f in frame_list:
        s = results.points.get((method, people, f))
        if f < frames and s is not None and s > max_seconds:
            return f"{f} frames took {s:.0f} s > --max-seconds {max_seconds:g}"
    return None


def measure(results: Results, methods: tuple[str, ...], frames: list[int], people: list[int], *, fraction: float,
            max_seconds: float | None, device: str, threads: int,
            observations: Callable[[int, int], Any]) -> None:
    """Measure every point still missing from ``results`` (shortest first, so ``--max-seconds`` can skip the
    longer ones), each added to ``results`` as it finishes. Each method runs once untimed first, on one
    person and ``WARM_UP_FRAMES`` frames with one step a phase, so no point pays for the first import,
    the prior's weights or the body model's cache. ``observations(people, frames)`` gives the fixture's
    observations."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from baselines.runner import RunContext, get_method

    # Length by length, then method by method in the order given, so a run stopped part-way has every
    # method at the shorter lengths and the quicker methods (listed first) at the longer ones.
    todo = [(m, p, f) for f in frames for m in methods for p in people if (m, p, f) not in results.points]
    warm: set[str] = set()
    columns = (TextColumn("runtime points"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.description}"),
               TimeElapsedColumn())
    # Points grow with the length, so a time-per-point ETA would mislead: the bar counts points instead.
    with Progress(*columns, transient=True) as bar:
        task = bar.add_task("", total=len(todo))
        for m, p, f in todo:
            bar.update(task, description=f"{LABELS[m]}, {people_label(p)}, {f} frames")
            if skip_reason(results, m, p, f, frames, max_seconds) is None:
                if m not in warm:  # one untimed step of everything first: imports, weights, caches
                    get_method(m).run(observations(1, WARM_UP_FRAMES), scaled_options(m, 0.0),
                                      RunContext(device=device, seed=0, threads=threads))
                    warm.add(m)
                obs = observations(p, f)
                t0 = time.perf_counter()
                out = get_method(m).run(obs, scaled_options(m, fraction),
                                        RunContext(device=device, seed=0, threads=threads))
                seconds = time.perf_counter() - t0
                stopped = stopped_phases(out)
                results.add(m, p, f, seconds, stopped)
                bar.console.print(f"{LABELS[m]}, {people_label(p)}, {f} frames: {seconds_text(seconds)} s"
                                  + (f" (stopped early: {stopped})" if stopped else ""))
            bar.advance(task)


def fixture_observations(tmp: Path) -> Callable[[int, int], Any]:
    """``(people, frames) → observations`` of a fixture sequence (an arc camera, ``paper`` perception), made
    on first use and kept in ``tmp``; its generator is seeded from the two numbers."""
    from baselines.perception.perceive import perceive_dataset
    from hcm.fixtures import make_dataset
    from hcm.io.observations import read_observations

    made: dict[tuple[int, int], Any] = {}

    def get(people: int, frames: int) -> Any:
        if (people, frames) not in made:
            root = tmp / f"p{people}_f{frames}"
            make_dataset(root / "gt", np.random.default_rng([people, frames]), n_sequences=1, n_frames=frames,
                         n_people=people, width=640, height=360, heuristics=("arc",))
            perceive_dataset(root / "gt", root / "obs", noise="paper", seed=0)
            made[(people, frames)] = read_observations(root / "obs" / "seq_00000")
        return made[(people, frames)]

    return get


def seconds_text(seconds: float) -> str:
    return f"{seconds:.1f}" if seconds >= 10 else f"{seconds:.2f}"


def table_lines(results: Results, methods: tuple[str, ...], frames: list[int], people: list[int],
                max_seconds: float | None) -> list[str]:
    """The markdown table: seconds per length, each method and number of people a row, and the exponent
    (fitted over the points that ran their whole schedule)."""
    lines = ["| method | people | " + " | ".join(f"{f} frames (s)" for f in frames) + " | exponent |",
             "|---|---|" + "---|" * (len(frames) + 1)]
    for p in people:
        for m in methods:
            cells = []
            for f in frames:
                s = results.points.get((m, p, f))
                why = skip_reason(results, m, p, f, frames, max_seconds)
                if s is None:
                    cells.append(f"skipped ({why})" if why else "—")
                else:
                    cells.append(seconds_text(s) + (" (stopped)" if (m, p, f) in results.stopped else ""))
            fs, secs = results.curve(m, p, frames)
            slope = fitted_exponent(fs, secs)
            exponent = "—" if math.isnan(slope) else f"{slope:.2f}" + ("" if fs == frames else
                                                                        f" ({', '.join(map(str, fs))})")
            lines.append(f"| {LABELS[m]} | {p} | " + " | ".join(cells) + f" | {exponent} |")
    return lines


def checks(results: Results, frames: list[int], people: list[int]) -> list[str]:
    """The issue's expected shape on the measured points: PACE's exponent at most 1.0 and SLAHMR-style's
    above it (per number of people), and SLAHMR-style's time over PACE's at 1000 frames × 4 people; points
    that stopped a phase early are left out."""
    out = []
    for p in people:
        ep = fitted_exponent(*results.curve("pace", p, frames))
        es = fitted_exponent(*results.curve("slahmr", p, frames))
        ep, es = round(ep, 2), round(es, 2)  # judged as printed
        if not math.isnan(ep):
            out.append(f"{people_label(p)}: PACE's exponent {ep:.2f} {'≤' if ep <= 1.0 else '>'} 1.0: "
                       f"{'yes' if ep <= 1.0 else 'NO'}")
        if not (math.isnan(ep) or math.isnan(es)):
            out.append(f"{people_label(p)}: SLAHMR-style's exponent {es:.2f} above PACE's {ep:.2f}: {'yes' if es > ep else 'NO'}")
    pace, slahmr = results.complete("pace", 4, 1000), results.complete("slahmr", 4, 1000)
    if pace is not None and slahmr is not None:
        ratio = slahmr / pace
        out.append(f"1000 frames × 4 people: SLAHMR-style {ratio:.1f}× PACE's time (target ≥ 5×): "
                   f"{'yes' if ratio >= 5 else 'NO'}")
    else:
        out.append("1000 frames × 4 people: SLAHMR-style against PACE not measured (a point missing or stopped)")
    return out


def plot_runtime(curves: dict[tuple[str, int], tuple[list[int], list[float]]], out: Path, *,
                 title: str = "", stopped: dict[tuple[str, int], tuple[list[int], list[float]]] | None = None) -> None:
    """Wall time against frames, log-log: one line per ``(method, people)`` with its fitted exponent, a
    colour per method, one person dashed; ``stopped``'s points (runs that ended a phase early) as crosses
    off the lines."""
    from evaluation.plots import new_figure
    from hcm.io.atomic import atomic_open

    fig = new_figure(figsize=(6.5, 4.5))
    ax = fig.add_subplot()
    ticks: set[int] = set()
    colours = {m: f"C{i}" for i, m in enumerate(METHODS)}
    for (method, people), (frames, seconds) in curves.items():
        if not frames:
            continue
        slope = fitted_exponent(frames, seconds)
        tail = "" if math.isnan(slope) else f" (exponent {slope:.2f})"
        ax.loglog(frames, seconds, marker="o", color=colours[method], linestyle="--" if people == 1 else "-",
                  label=f"{LABELS[method]}, {people_label(people)}{tail}")
        ticks.update(frames)
    crossed = False
    for (method, people), (frames, seconds) in (stopped or {}).items():
        if frames:
            ax.loglog(frames, seconds, marker="x", markersize=9, color=colours[method], linestyle="none",
                      label=None if crossed else "stopped a phase early (not fitted)")
            crossed = True
            ticks.update(frames)
    ax.set_xlabel("frames")
    ax.set_ylabel("wall time (s)")
    if ticks:
        ax.set_xticks(sorted(ticks), [str(f) for f in sorted(ticks)])
        ax.minorticks_off()
    if title:
        ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    ax.grid(True, which="both", alpha=0.3)
    with atomic_open(out, "wb") as f:
        fig.savefig(f, format="png", dpi=120, bbox_inches="tight")


def open_results(args: argparse.Namespace, methods: tuple[str, ...]) -> Results:
    """The ``--results`` file for this run (its settings checked, each method's code fingerprinted), or for
    ``--table-only`` as it was measured (its own settings, nothing checked)."""
    if args.table_only:
        try:
            stored = json.loads(args.results.read_text()).get("settings")
        except (OSError, json.JSONDecodeError, AttributeError) as e:
            raise HCMInputError(f"{args.results}: not a readable results file ({e})") from None
        if not isinstance(stored, dict) or not {"schedule", "threads", "device"} <= set(stored):
            raise HCMInputError(f"{args.results}: key 'settings': expected schedule, threads and device")
        return Results(args.results, stored, {})
    import torch

    from ledger import code_fingerprint

    if args.threads is not None:
        torch.set_num_threads(args.threads)
    settings = {"schedule": args.schedule, "threads": torch.get_num_threads(), "device": args.device,
                "torch": torch.__version__}
    return Results(args.results, settings, {m: code_fingerprint(m)["sha256"] for m in methods})


def parse_methods(ap: argparse.ArgumentParser, text: str | None) -> tuple[str, ...]:
    methods = tuple(m.strip() for m in text.split(",")) if text else METHODS
    bad = [m for m in methods if m not in METHODS]
    if bad:
        ap.error(f"--methods: unknown method {bad[0]!r}; expected among {', '.join(METHODS)}")
    return methods


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--methods", default=None, help=f"comma-separated, among {','.join(METHODS)} (default: all)")
    ap.add_argument("--frames", type=int, nargs="+", default=[250, 500, 1000, 2000])
    ap.add_argument("--people", type=int, nargs="+", default=[1, 4])
    ap.add_argument("--schedule", type=float, default=1.0, metavar="F",
                    help="every method's step counts times F, in (0, 1] (default 1: the methods' defaults)")
    ap.add_argument("--max-seconds", type=float, default=None, metavar="S",
                    help="skip a method's longer lengths once one of its points took more than S")
    ap.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's)")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--results", type=Path, default=None, metavar="FILE.json",
                    help="the measured points, kept as they come (a rerun resumes)")
    ap.add_argument("--plot", type=Path, default=None, metavar="PNG", help="the log-log plot")
    ap.add_argument("--table-only", action="store_true",
                    help="print the table (and plot) of what --results holds; measure nothing")
    args = ap.parse_args()
    methods = parse_methods(ap, args.methods)
    if not 0 < args.schedule <= 1:
        ap.error(f"--schedule: expected a fraction in (0, 1], got {args.schedule:g}")
    for name, values in (("--frames", args.frames), ("--people", args.people)):
        if any(v < 1 for v in values):
            ap.error(f"{name}: expected numbers >= 1, got {' '.join(map(str, values))}")
    frames, people = sorted(set(args.frames)), sorted(set(args.people))
    if args.table_only and args.results is None:
        ap.error("--table-only: needs --results FILE.json")
    try:
        results = open_results(args, methods)
    except HCMInputError as e:
        print(f"error: {e}", file=sys.stderr)
        raise SystemExit(2) from None
    st = results.settings
    about = (f"{st['threads']} torch threads, {st['device']}, one process, each method's schedule × {st['schedule']:g}"
             + (" (the defaults)" if st["schedule"] == 1 else " (fewer steps than the defaults)"))
    print(f"runtime: {about}\n", flush=True)
    if not args.table_only:
        with tempfile.TemporaryDirectory(prefix="hcm-runtime-") as tmp:
            measure(results, methods, frames, people, fraction=args.schedule, max_seconds=args.max_seconds,
                    device=args.device, threads=st["threads"], observations=fixture_observations(Path(tmp)))
    print("\n" + "\n".join(table_lines(results, methods, frames, people, args.max_seconds)))
    print("\n" + "\n".join(checks(results, frames, people)))
    if args.plot:
        curves = {(m, p): results.curve(m, p, frames) for p in people for m in methods}
        stopped = {(m, p): results.curve(m, p, frames, stopped=True) for p in people for m in methods}
        plot_runtime(curves, args.plot, title=about, stopped=stopped)
        print(f"\nplot → {args.plot}")


if __name__ == "__main__":
    main()
