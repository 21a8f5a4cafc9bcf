"""Timing of the body model's fast paths against the full Anny forward pass, float64 and float32.

Prints, for 1,000 frames (median of several runs, on the threads torch is given):
- the joints fast path (24-joint FK of the rest skeleton) forward + backward, with the rest skeleton
  precomputed (the optimiser's case for a fixed shape) and recomputed from the phenotype;
- the exact COCO-17 fast path (no mesh skinning) forward + backward;
- each in float64 (``get_body_model("anny")``) and float32 (``get_body_model("anny",
  dtype=torch.float32)``), with ``validate=False`` as an optimiser's inner loop calls them, plus the
  validated float64 call and float32 poses on the float64 model (the float32 row of earlier runs);
- the same on CUDA where ``torch.cuda.is_available()``;
- the full Anny forward pass (mesh skinning, bone heads) for the same frames, no gradient;
- ratios measured in this run, the cases timed in turn (float32 / float64, validated / not,
  full / fast), the largest joint difference between the full pass and the fast path, and between
  float32 and float64.

    .venv/bin/python benchmarks/body_joints.py [--frames 1000] [--threads 2] [--runs 7]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np
import torch

from hcm.body import MID_PHENOTYPE, get_body_model


def _median_times(fns: dict, runs: int, sync=None) -> dict[str, tuple[float, float]]:
    """Median wall-clock and median process CPU time (seconds) of each of ``fns``, run in turn
    (round robin, so a change of the machine's load hits every case alike and the ratios stay fair).

    The CPU time is what the work costs even when other processes compete for the cores (it then
    bounds the wall time on a quiet machine with as many cores as threads from above, less any
    spin-waiting of idle threads). ``sync`` (CUDA) waits for the device before each clock read."""
    sync = sync or (lambda: None)
    for fn in fns.values():  # warm-up
        fn()
    sync()
    times: dict[str, list[tuple[float, float]]] = {name: [] for name in fns}
    for _ in range(runs):
        for name, fn in fns.items():
            t0, c0 = time.perf_counter(), time.process_time()
            fn()
            sync()
            times[name].append((time.perf_counter() - t0, time.process_time() - c0))
    return {name: (statistics.median(w for w, _ in ts), statistics.median(c for _, c in ts)) for name, ts in times.items()}


def _cases(device: str, T: int, rng: np.random.Generator) -> dict:
    """The timed closures on ``device``: name → fn, for float64 and float32 models."""
    go0 = rng.normal(scale=0.3, size=(T, 3))
    bp0 = rng.normal(scale=0.3, size=(T, 23, 3))
    tr0 = rng.normal(size=(T, 3))
    cases = {}
    for dtype in (torch.float64, torch.float32):
        body = get_body_model("anny", device=device, dtype=dtype)
        tag = str(dtype).removeprefix("torch.")
        go, bp, tr = (torch.tensor(x, dtype=dtype, device=device, requires_grad=True) for x in (go0, bp0, tr0))
        phen = torch.tensor(MID_PHENOTYPE, dtype=dtype, device=device)
        rest = body.rest_joints_torch(phen).detach()
        basis = {k: v.detach() for k, v in body.keypoint_basis(phen).items()}

        def fixed(body=body, go=go, bp=bp, tr=tr, rest=rest):
            body.joints_torch(None, go, bp, tr, rest_joints=rest, validate=False).square().sum().backward()

        def fixed_checked(body=body, go=go, bp=bp, tr=tr, rest=rest):
            body.joints_torch(None, go, bp, tr, rest_joints=rest).square().sum().backward()

        def with_shape(body=body, go=go, bp=bp, tr=tr, phen=phen):
            body.joints_torch(phen, go, bp, tr, validate=False).square().sum().backward()

        def coco(body=body, go=go, bp=bp, tr=tr, rest=rest, basis=basis):
            body.coco17_torch(None, go, bp, tr, basis=basis, rest_joints=rest, validate=False).square().sum().backward()

        cases[f"joints, fixed shape, {tag}"] = fixed
        if dtype == torch.float64:
            cases[f"joints, fixed shape, {tag}, validated"] = fixed_checked
            go32, bp32, tr32 = (x.detach().float().requires_grad_() for x in (go, bp, tr))

            def pose32_on_64(body=body, rest=rest, go32=go32, bp32=bp32, tr32=tr32):
                body.joints_torch(None, go32, bp32, tr32, rest_joints=rest).square().sum().backward()

            cases["joints, fixed shape, f32 pose, f64 model"] = pose32_on_64
        cases[f"joints, shape recomputed, {tag}"] = with_shape
        cases[f"COCO-17, fixed shape, {tag}"] = coco
    return cases


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=1000)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--full-chunk", type=int, default=250, help="frames per full Anny forward call")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    T = args.frames

    rows: list[tuple[str, str, int, tuple[float, float]]] = []  # device, case, threads, (wall, cpu)
    cpu_cases = _cases("cpu", T, np.random.default_rng(0))
    for threads in sorted({1, args.threads}):
        torch.set_num_threads(threads)
        for name, t in _median_times(cpu_cases, args.runs).items():
            rows.append(("cpu", name, threads, t))
    torch.set_num_threads(args.threads)
    if torch.cuda.is_available():
        cuda_cases = _cases("cuda", T, np.random.default_rng(0))
        for name, t in _median_times(cuda_cases, args.runs, sync=torch.cuda.synchronize).items():
            rows.append(("cuda", name, 0, t))

    # The full pass and the accuracy figures, on the CPU.
    body64 = get_body_model("anny")
    body32 = get_body_model("anny", dtype=torch.float32)
    rng = np.random.default_rng(0)
    go = torch.tensor(rng.normal(scale=0.3, size=(T, 3)))
    bp = torch.tensor(rng.normal(scale=0.3, size=(T, 23, 3)))
    tr = torch.tensor(rng.normal(size=(T, 3)))
    phen = torch.tensor(MID_PHENOTYPE)
    fulls = {}
    for tag, body in (("float64", body64), ("float32", body32)):
        p, g, b, t = (x.to(body.dtype) for x in (phen, go, bp, tr))

        def full(body=body, p=p, g=g, b=b, t=t):
            with torch.no_grad():
                for s in range(0, T, args.full_chunk):
                    sl = slice(s, s + args.full_chunk)
                    body.forward_torch(p, g[sl], b[sl], t[sl], vertices=True, validate=False)

        fulls[tag] = full
    full_times = _median_times(fulls, max(1, args.runs // 5))
    with torch.no_grad():
        rest = body64.rest_joints_torch(phen)
        fast64 = body64.joints_torch(None, go, bp, tr, rest_joints=rest)
        diff = max(
            float((body64.forward_torch(phen, go[s:s + 250], bp[s:s + 250], tr[s:s + 250], vertices=False)["joints"]
                   - fast64[s:s + 250]).abs().max())
            for s in range(0, T, 250)
        )
        fast32 = body32.joints_torch(phen.float(), go.float(), bp.float(), tr.float())
        diff32 = float((fast32.double() - fast64).abs().max())
        coco64 = body64.coco17_torch(phen, go, bp, tr)
        diff32_coco = float((body32.coco17_torch(phen.float(), go.float(), bp.float(), tr.float()).double()
                             - coco64).abs().max())

    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    gpu = f", GPU {torch.cuda.get_device_name()}" if torch.cuda.is_available() else ", no CUDA"
    print(f"body joints benchmark: {T} frames, {os.cpu_count()} CPUs{gpu}, load average {load:.2f}, "
          f"median of {args.runs} runs; fwd+bwd of a squared-sum loss, validate=False unless 'validated'")
    print(f"  {'':64s} {'wall ms':>10s} {'CPU ms':>10s}")
    table = {}
    for device, name, threads, (wall, cpu) in rows:
        where = f"{threads} thr" if device == "cpu" else "cuda"
        table[(device, name, threads)] = wall, cpu
        print(f"  {'fast path fwd+bwd: ' + name + ', ' + where:64s} {wall * 1e3:10.2f} {cpu * 1e3:10.2f}")
    for tag, (wall, cpu) in full_times.items():
        print(f"  {'full Anny forward (mesh), no grad, ' + tag + f', {args.threads} thr':64s} "
              f"{wall * 1e3:10.2f} {cpu * 1e3:10.2f}")
    print("  ratios (wall, CPU in brackets), this run:")
    for device, threads in sorted({(d, t) for d, _, t in table}):
        where = f"{threads} thr" if device == "cpu" else "cuda"
        for what in ("joints, fixed shape", "joints, shape recomputed", "COCO-17, fixed shape"):
            a, b = table.get((device, f"{what}, float32", threads)), table.get((device, f"{what}, float64", threads))
            if a and b:
                print(f"    float32 / float64, {what}, {where}: {a[0] / b[0]:6.2f} ({a[1] / b[1]:.2f})")
        a = table.get((device, "joints, fixed shape, float32", threads))
        b = table.get((device, "joints, fixed shape, f32 pose, f64 model", threads))
        if a and b:
            print(f"    float32 model / f32 pose on f64 model, joints, {where}: {a[0] / b[0]:6.2f} ({a[1] / b[1]:.2f})")
        a = table.get((device, "joints, fixed shape, float64, validated", threads))
        b = table.get((device, "joints, fixed shape, float64", threads))
        if a and b:
            print(f"    validated / validate=False, joints, float64, {where}: {a[0] / b[0]:6.2f} ({a[1] / b[1]:.2f})")
    fast_wall = min(w for (d, n, _), (w, _) in table.items() if d == "cpu" and n == "joints, fixed shape, float64")
    print(f"  full / fast (best fixed-shape float64 wall): {full_times['float64'][0] / fast_wall:8.1f} x")
    print(f"  full float32 / float64                     : {full_times['float32'][0] / full_times['float64'][0]:8.2f}")
    print(f"  max |joints_full - joints_fast|            : {diff:.2e} m")
    print(f"  max |joints float32 - float64|             : {diff32:.2e} m")
    print(f"  max |COCO-17 float32 - float64|            : {diff32_coco:.2e} m")


if __name__ == "__main__":
    main()
