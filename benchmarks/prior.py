"""The motion prior's "Measured" table of issue 6 (docs/prior.md quotes its output).

    python benchmarks/prior.py [--weights W] [--sizes s=S.pt m=M.pt l=L.pt] [--test-clips 24]

For the shipped (or given) weights: round-trip MPJPE (encode → decode, true translation) on windows of
held-out procedural ``test``-split clips and on the real CMU clips of ``shared/data/cmu/02``; latent
fitting (Adam on z from the encoder's mean, ``--fit-steps``) on a subset of those test windows; the
translation network's root error after 128 frames as a share of the distance walked and its contact
F1; foot sliding and joint-limit violations of samples z ~ N(0, I) against the test data's own figures.
For each ``--sizes`` entry (equal-step sizing runs): parameters, round trip on the same windows and
the decoder's cost per Adam step on 1000 frames (9 windows of 128 frames with 16 of overlap: decode,
FK, backward to z, Adam step; median wall time, torch threads as given, with the load average).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

import torch

CMU_02 = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "cmu" / "02"


def decoder_step_ms(prior, *, steps: int = 15, n_windows: int = 9) -> float:
    """Median wall ms of one Adam step on the latents of ``n_windows`` windows of 128 frames."""
    from hcm.torch_geometry import forward_kinematics

    latent = prior.vae.latent
    g = torch.Generator().manual_seed(0)
    z = [torch.randn(n_windows, latent, generator=g).requires_grad_(True) for _ in range(2)]
    target = torch.zeros(n_windows, 128, 24, 3)
    transl = torch.zeros(n_windows, 128, 3)
    opt = torch.optim.Adam(z, lr=1e-2)
    times = []
    for i in range(steps + 3):
        t0 = time.perf_counter()
        dec = prior.decode(z[0], z[1])
        joints, _ = forward_kinematics(prior.rest_joints, dec["root_orient"], dec["local_rot"], transl)
        loss = (joints - target).abs().mean() + dec["contacts"].mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        if i >= 3:
            times.append(time.perf_counter() - t0)
    return 1000.0 * statistics.median(times)


def first_frames(motion, n: int):
    """The first ``n`` frames of a 30 fps motion (a short clip, as a person seen for ``n / 30`` s)."""
    from dataclasses import replace

    return replace(motion, global_orient=motion.global_orient[:n], body_pose=motion.body_pose[:n],
                   transl=motion.transl[:n], contacts=motion.contacts[:n])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--weights", type=Path, default=None, help="default: the shipped prior")
    ap.add_argument("--sizes", nargs="*", default=[], metavar="NAME=PATH", help="sizing runs to compare")
    ap.add_argument("--cost-sizes", nargs="*", default=[], metavar="SIZE",
                    help="untrained sizes whose decoder cost alone is measured (e.g. l)")
    ap.add_argument("--test-clips", type=int, default=24)
    ap.add_argument("--fit-windows", type=int, default=24)
    ap.add_argument("--fit-steps", type=int, default=300)
    ap.add_argument("--samples", type=int, default=128)
    ap.add_argument("--seed", type=int, default=2024)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)

    from baselines.prior.api import MotionPrior
    from baselines.prior.data import builtin_motions, concat_windows, folder_motions, motion_windows
    from baselines.prior.evaluate import (
        data_stats,
        evaluation_windows,
        latent_fit_mpjpe,
        roundtrip_mpjpe,
        sample_stats,
    )
    from baselines.prior.translation import translation_metrics
    from baselines.prior.finetune import DetectorNoise, decoded_batch

    prior = MotionPrior.load(args.weights)
    rest = prior.rest_joints
    test_motions = builtin_motions(args.test_clips, seed=args.seed, n_frames=300, split="test")
    assert all(m.split == "test" for m in test_motions)
    test_ws = motion_windows(test_motions, rest_joints=rest, stride=86, split="test")
    cmu_all = folder_motions(CMU_02) if CMU_02.is_dir() else []
    cmu = [m for m in cmu_all if m.n_frames >= 128]  # folder_motions gives 30 fps
    cmu_short = [m for m in cmu_all if m.n_frames < 128]
    short = [f"{m.id} ({m.n_frames} frames)" for m in cmu_short]
    cmu_ws = [evaluation_windows(m, rest_joints=rest) for m in cmu]

    rt = roundtrip_mpjpe(prior, test_ws)
    fit_ws = test_ws.subset(torch.randperm(len(test_ws), generator=torch.Generator().manual_seed(args.seed))[:args.fit_windows])
    fit0 = roundtrip_mpjpe(prior, fit_ws)
    fit = latent_fit_mpjpe(prior, fit_ws, steps=args.fit_steps)
    tm = translation_metrics(prior.translation, test_ws)
    # What PACE gives the network: the VAE's decoding of the windows, clean and with a detector's errors.
    g = torch.Generator().manual_seed(args.seed)
    tm_dec = translation_metrics(prior.translation, decoded_batch(prior, test_ws, None, g))
    tm_noisy = translation_metrics(prior.translation, decoded_batch(prior, test_ws, DetectorNoise(), g))
    ss = sample_stats(prior, args.samples, generator=torch.Generator().manual_seed(args.seed))
    ds = data_stats(test_ws)

    print(f"weights: {args.weights or 'shipped'}; data version {prior.data_version[:12]}; "
          f"train config: size {prior.config['size']}, {prior.config['clips']} clips, {prior.config['epochs']} epochs, "
          f"batch {prior.config['batch']}, lr {prior.config['lr']:g}")
    print(f"held-out: {len(test_motions)} procedural test clips of 300 frames -> {len(test_ws)} windows "
          f"(seed {args.seed}); CMU 02: {len(cmu)} clips" + (f" of 128 frames or more and {len(short)} shorter, each one padded window: {', '.join(short)}" if short else "") + "\n")
    print("| measure | value | target |")
    print("|---|---|---|")
    print(f"| round trip, procedural test (mm, mean / median / p90 over {len(test_ws)} windows) | "
          f"{rt.mean():.1f} / {rt.median():.1f} / {rt.quantile(0.9):.1f} | <= 25 |")
    for m, w in zip(cmu, cmu_ws):
        print(f"| round trip, CMU {m.id} ({m.n_frames} frames, {len(w)} windows) (mm) | "
              f"{roundtrip_mpjpe(prior, w).mean():.1f} | report (<= 50) |")
    if cmu:
        all_cmu = concat_windows(cmu_ws)
        print(f"| round trip, CMU 02 all windows (mm) | {roundtrip_mpjpe(prior, all_cmu).mean():.1f} | <= 50 |")
    for m in cmu_short:
        print(f"| round trip, CMU {m.id} ({m.n_frames} frames: one padded window) (mm) | "
              f"{roundtrip_mpjpe(prior, evaluation_windows(m, rest_joints=rest)).mean():.1f} | report |")
    # A person seen for one to three seconds: the first n frames of each clip, one padded window each.
    for n in (30, 60, 92):
        proc = concat_windows([evaluation_windows(first_frames(m, n), rest_joints=rest) for m in test_motions])
        real = [m for m in cmu_all if m.n_frames >= n]
        line = f"| round trip, clips of {n} frames (mm): procedural test ({len(proc)} clips)"
        vals = f"{roundtrip_mpjpe(prior, proc).mean():.1f}"
        if real:
            line += f" / CMU 02 ({len(real)} clips)"
            vals += f" / {roundtrip_mpjpe(prior, concat_windows([evaluation_windows(first_frames(m, n), rest_joints=rest) for m in real])).mean():.1f}"
        print(f"{line} | {vals} | report |")
    print(f"| latent fit, {args.fit_steps} Adam steps, {len(fit_ws)} test windows (mm; from {fit0.mean():.1f}) | "
          f"{fit.mean():.1f} | <= 15 |")
    print(f"| translation: root error after 128 frames / distance walked ({tm['n_walking']} walking windows) | "
          f"{100 * tm['root_err_share']:.1f} % | <= 10 % |")
    print(f"| translation: path walked / true path (same windows) | {tm['walk_ratio']:.3f} | ~ 1 |")
    print(f"| translation on the VAE's decoding: root error / distance walked; path / true path | "
          f"{100 * tm_dec['root_err_share']:.1f} %; {tm_dec['walk_ratio']:.3f} | - |")
    print(f"| translation on the decoding of windows with a detector's errors (DetectorNoise): same | "
          f"{100 * tm_noisy['root_err_share']:.1f} %; {tm_noisy['walk_ratio']:.3f} | - |")
    print(f"| translation: contact F1 (ankles, feet) | {tm['contact_f1']:.3f} | >= 0.9 |")
    print(f"| translation: height MAE (mm) | {tm['height_mae_mm']:.1f} | - |")
    print(f"| samples z ~ N(0, I) ({args.samples}): foot sliding in predicted contact (mm/frame) | "
          f"{ss['foot_sliding_mm']:.1f} (data {ds['foot_sliding_mm']:.1f}) | ~ data |")
    print(f"| samples: contact share | {ss['contact_share']:.3f} (data {ds['contact_share']:.3f}) | ~ data |")
    print(f"| samples: frames / windows breaking a joint limit | {100 * ss['limit_violation_frames']:.1f} % / "
          f"{100 * ss['limit_violation_windows']:.1f} % (data {100 * ds['limit_violation_frames']:.1f} % / "
          f"{100 * ds['limit_violation_windows']:.1f} %) | ~ data |")

    runs = [("shipped" if args.weights is None else str(args.weights), prior)]
    for spec in args.sizes:
        name, _, path = spec.partition("=")
        runs.append((name, MotionPrior.load(Path(path))))
    print(f"\nSizing (decoder cost: torch threads {args.threads}, load average {os.getloadavg()[0]:.1f} at the start)\n")
    print("| run | blocks x width | latent | decoder params | steps | round trip test (mm) | round trip CMU 02 (mm) | "
          "decoder ms / Adam step, 1000 frames |")
    print("|---|---|---|---|---|---|---|---|")
    for name, p in runs:
        c = p.vae.config
        n_dec = sum(x.numel() for m in (p.vae.blocks, p.vae.head_root, p.vae.head_local, p.vae.head_contacts)
                    for x in m.parameters())
        steps = p.record.get("steps", "?")
        r_test = roundtrip_mpjpe(p, test_ws).mean()
        r_cmu = roundtrip_mpjpe(p, concat_windows(cmu_ws)).mean() if cmu else float("nan")
        print(f"| {name} | {c['blocks']} x {c['width']} | {c['latent']} | {n_dec / 1e6:.2f} M | {steps} | "
              f"{r_test:.1f} | {r_cmu:.1f} | {decoder_step_ms(p):.0f} |")


    for size in args.cost_sizes:
        from baselines.prior.translation import TranslationNet
        from baselines.prior.vae import MotionVAE, size_config

        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(0)
            vae = MotionVAE(**size_config(size))
        p = MotionPrior(vae, TranslationNet(channels=16, layers=1), prior.rest_joints, config={}, data_version="untrained")
        c = vae.config
        n_dec = sum(x.numel() for m in (vae.blocks, vae.head_root, vae.head_local, vae.head_contacts) for x in m.parameters())
        print(f"| {size} (untrained: cost only) | {c['blocks']} x {c['width']} | {c['latent']} | {n_dec / 1e6:.2f} M | - | - | - | "
              f"{decoder_step_ms(p):.0f} |")


if __name__ == "__main__":
    main()
