"""Sequences per hour of ``hcm-generate --scheduler`` on a local Dask cluster of one worker, then of two,
in one run (docs/scale.md; the issue's target: two workers give at least 1.7x one's).

    python benchmarks/dask_speed.py [--n 4] [--frames 60] [--resolution 320x180] [--workers 1 2] [--no-rgb]

Each cluster is started with dask's own commands (``dask scheduler``, ``dask worker --nthreads 1``), as
docs/scale.md tells a user to, and makes the same ``--n`` sequences (seed 0) into a fresh folder; the
wall time runs from the submission to the last sequence. Run it on a machine doing nothing else: the
figure is a ratio of two timings taken minutes apart.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _cluster(tmp: Path, workers: int) -> tuple[list[subprocess.Popen], str]:
    exe = Path(sys.executable).parent / "dask"
    sched = tmp / f"scheduler-{workers}.json"
    procs = [subprocess.Popen([str(exe), "scheduler", "--port", "0", "--no-dashboard", "--scheduler-file", str(sched)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    deadline = time.time() + 120
    while not sched.is_file() and time.time() < deadline:
        time.sleep(0.5)
    procs.append(subprocess.Popen([str(exe), "worker", "--scheduler-file", str(sched), "--nworkers", str(workers),
                                   "--nthreads", "1", "--no-dashboard"], stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL))
    from distributed import Client

    with Client(scheduler_file=str(sched), timeout="60s") as client:
        client.wait_for_workers(workers, timeout=180)
    return procs, json.loads(sched.read_text())["address"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=4, help="sequences per cluster")
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--resolution", default="320x180")
    ap.add_argument("--people", default="1-3")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--no-rgb", action="store_true")
    args = ap.parse_args()
    rates, busy = {}, {}
    print(f"{args.n} sequences of {args.frames} frames at {args.resolution}, preview"
          f"{', --no-rgb' if args.no_rgb else ''}, per cluster\n")
    print("| workers | wall s | sequences/hour | CPU cores a worker kept busy |")
    print("|---|---|---|---|")
    with tempfile.TemporaryDirectory(prefix="hcm-dask-speed-") as tmp:
        tmp = Path(tmp)
        # Anny's cache first, so neither cluster pays for building it
        from generator.dataset import warm_body_cache

        warm_body_cache("anny")
        for w in args.workers:
            procs, address = _cluster(tmp, w)
            try:
                cmd = [sys.executable, "-m", "generator.cli", "--out", str(tmp / f"ds{w}"), "--n", str(args.n),
                       "--seed", "0", "--frames", str(args.frames), "--resolution", args.resolution, "--quality",
                       "preview", "--people", args.people, "--no-usd", "--quiet", "--scheduler", address]
                cmd += ["--no-rgb"] if args.no_rgb else []
                t0 = time.perf_counter()
                r = subprocess.run(cmd, capture_output=True, text=True)
                dt = time.perf_counter() - t0
                if r.returncode != 0:
                    raise SystemExit(f"dask_speed.py: hcm-generate exited {r.returncode}: {r.stderr.strip()[-500:]}")
            finally:
                for p in reversed(procs):
                    p.terminate()
                    p.wait(timeout=60)
            rates[w] = args.n / dt * 3600
            logs = [json.loads(f.read_text())["cpu"] for f in sorted((tmp / f"ds{w}").glob("seq_*/render_log.json"))]
            cores = sum(c["process_s"] for c in logs) / sum(c["wall_s"] for c in logs)
            busy[w] = cores
            print(f"| {w} | {dt:.1f} | {rates[w]:.1f} | {cores:.2f} |")
    if len(rates) > 1:
        lo, hi = min(rates), max(rates)
        print(f"\n{hi} workers / {lo}: {rates[hi] / rates[lo]:.2f}x the sequences per hour")
    if 1 in busy and len(rates) > 1:
        hi = max(rates)
        ceiling = min(hi, (os.cpu_count() or 1) / busy[1])
        print(f"one worker alone keeps {busy[1]:.2f} of the {os.cpu_count()} CPU cores busy, so {hi} can give at most "
              f"{ceiling:.2f}x its rate on this machine, whatever the scheduler")


if __name__ == "__main__":
    main()
