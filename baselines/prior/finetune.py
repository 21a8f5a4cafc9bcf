"""The prior's second training phase: the translation network on what PACE gives it.

PACE runs the translation network on the decoder's output for *detected* motion (its initialisation
decodes the encoded detections; its stages decode the optimised latents). A network trained on clean
motion only walked 20-55% short there: the detector's slow per-joint rotation errors, passed through
the VAE, read to it as shuffling (docs/pace.md, "Why stages 1 and 2 move the camera the wrong way").
This phase keeps the VAE as it is and trains the translation network further on
``decode(encode(noisy window))``, with the clean window's velocity, height and contacts as targets, and
a share of batches of the windows as they are (the first phase's input), so that motion given directly
stays right (docs/prior.md, "Second phase").

    prior = MotionPrior.load()
    state = finetune_translation(prior, windows, FinetuneConfig())   # returns the new state dict

Randomness: the batch of step s, its noise and whether it is given as it is come from one generator seeded by
``(seed, s)``, so a resumed run equals an uninterrupted one.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import torch
from torch import Tensor

from hcm.errors import HCMInputError
from hcm.io.atomic import atomic_open
from hcm.torch_geometry import axis_angle_to_matrix

from .api import MotionPrior
from .data import WindowSet


@dataclass(frozen=True)
class DetectorNoise:
    """Rotation errors of a HybrIK-like per-frame detector, as axis-angle perturbations (rad per axis)
    applied on the left of each rotation: a slow AR(1) part (std ``*_lowpass``, correlation ``rho``
    from one frame to the next at 30 fps) plus white noise (std ``*_white``).

    The defaults are the error scales of docs/perception.md's ``paper`` preset (local 0.103 / 0.025,
    root 0.06 / 0.042, ρ 0.95), rounded: the detector this benchmark simulates. A method trained on them
    is tuned to that detector, as a real method's augmentation is tuned to the detector it runs on."""

    local_lowpass: float = 0.10
    local_white: float = 0.025
    root_lowpass: float = 0.06
    root_white: float = 0.04
    rho: float = 0.95

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0 or (f.name == "rho" and v >= 1):
                raise HCMInputError(f"DetectorNoise.{f.name}: expected a finite number >= 0"
                                    f"{' and < 1' if f.name == 'rho' else ''}, got {v!r}")


def ar1(shape: tuple[int, ...], std: float, rho: float, generator: torch.Generator) -> Tensor:
    """Stationary AR(1) noise ``shape = (N, W, ...)`` along axis 1 (frames) with marginal std ``std``."""
    e = torch.randn(shape, generator=generator)
    out = torch.empty(shape)
    out[:, 0] = std * e[:, 0]
    a = math.sqrt(1.0 - rho * rho)
    for t in range(1, shape[1]):
        out[:, t] = rho * out[:, t - 1] + a * std * e[:, t]
    return out


def add_detector_noise(root_orient: Tensor, local_rot: Tensor, noise: DetectorNoise,
                       generator: torch.Generator) -> tuple[Tensor, Tensor]:
    """Windows ``root_orient (N, W, 3, 3)``, ``local_rot (N, W, 23, 3, 3)`` with detector-like errors
    (:class:`DetectorNoise`), same shapes."""
    n, w = root_orient.shape[:2]
    j = local_rot.shape[2]
    e_local = ar1((n, w, j, 3), noise.local_lowpass, noise.rho, generator) \
        + noise.local_white * torch.randn((n, w, j, 3), generator=generator)
    e_root = ar1((n, w, 3), noise.root_lowpass, noise.rho, generator) \
        + noise.root_white * torch.randn((n, w, 3), generator=generator)
    dt = root_orient.dtype
    return axis_angle_to_matrix(e_root.to(dt)) @ root_orient, axis_angle_to_matrix(e_local.to(dt)) @ local_rot


@dataclass(frozen=True)
class FinetuneConfig:
    """The second phase: ``steps`` Adam steps of ``batch`` windows, lr cosine-decayed from ``lr`` to
    ``lr_final``; a share ``raw_share`` of the batches given as they are (no VAE, no noise), the others
    as the VAE's decoding of them with ``noise``; gradient norm clipped to ``grad_clip``; ``seed`` seeds
    the batches and the noise."""

    steps: int = 2000
    batch: int = 16
    lr: float = 3e-4
    lr_final: float = 3e-5
    raw_share: float = 0.3
    grad_clip: float = 1.0
    seed: int = 0
    checkpoint_every: int = 200
    noise: DetectorNoise = field(default_factory=DetectorNoise)

    def __post_init__(self) -> None:
        for name in ("steps", "batch", "checkpoint_every"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < (0 if name == "steps" else 1):
                raise HCMInputError(f"FinetuneConfig.{name}: expected a positive integer, got {v!r}")
        for name in ("lr", "lr_final", "raw_share", "grad_clip"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0 or (name == "raw_share" and v > 1):
                raise HCMInputError(f"FinetuneConfig.{name}: expected a finite number >= 0"
                                    f"{' and <= 1' if name == 'raw_share' else ''}, got {v!r}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def decoded_batch(prior: MotionPrior, batch: WindowSet, noise: DetectorNoise | None,
                  generator: torch.Generator) -> WindowSet:
    """``batch`` with its rotations replaced by the VAE's decoding of them (detector noise added first
    unless ``noise`` is None); translation, contacts and joints stay the clean ones (the targets)."""
    root, local = batch.root_orient, batch.local_rot
    if noise is not None:
        root, local = add_detector_noise(root, local, noise, generator)
    with torch.no_grad():
        lat = prior.encode(root, local)
        dec = prior.decode(lat["mu_root"], lat["mu_local"])
    return WindowSet(root_orient=dec["root_orient"], local_rot=dec["local_rot"], transl=batch.transl,
                     contacts=batch.contacts, joints=batch.joints, rest_joints=batch.rest_joints, ids=batch.ids,
                     body_rest=batch.body_rest)


def finetune_translation(prior: MotionPrior, windows: WindowSet, config: FinetuneConfig, *,
                         checkpoint: Path | None = None, progress: bool = False,
                         base_sha256: str = "") -> tuple[dict[str, Tensor], dict[str, Any]]:
    """Train a copy of ``prior.translation`` on decoded noisy windows (module docstring).

    Args:
        prior: the trained prior (its VAE is used as it is, never changed).
        windows: train-split windows (``baselines.prior.train.training_windows``).
        checkpoint: where to write (every ``checkpoint_every`` steps, atomic) and resume from; a
            checkpoint of another config or base file is ignored.
        progress: show a rich progress bar with the loss and the ETA.
        base_sha256: the base weights' sha256, kept in the checkpoint so a resume uses the same base.

    Returns:
        The new translation state dict, and the run's record (``config``, ``steps``, ``seconds``,
        ``final_losses_last50``).
    """
    import copy

    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    from .train import _stream, lr_at, optimizer_step
    from .translation import translation_loss

    if len(windows) == 0:
        raise HCMInputError("finetune_translation: no training window")
    net = copy.deepcopy(prior.translation).requires_grad_(True).train()
    opt = torch.optim.Adam(net.parameters(), lr=config.lr)
    step, history = 0, []
    key = {"config": config.to_dict(), "base_sha256": base_sha256}
    if checkpoint is not None and checkpoint.is_file():
        st = torch.load(checkpoint, map_location="cpu", weights_only=True)
        if st.get("key") == key:
            net.load_state_dict(st["translation"])
            opt.load_state_dict(st["opt"])
            step, history = int(st["step"]), list(st["history"])

    def save() -> None:
        if checkpoint is not None:
            with atomic_open(checkpoint, "wb") as f:
                torch.save({"key": key, "step": step, "translation": net.state_dict(), "opt": opt.state_dict(),
                            "history": history}, f)

    t0 = time.time()
    cols = [TextColumn("[bold]translation"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
            TextColumn("{task.fields[info]}"), TimeElapsedColumn(), TimeRemainingColumn()]
    with Progress(*cols, disable=not progress) as bar:
        task = bar.add_task("finetune", total=config.steps, completed=step, info="")
        try:
            while step < config.steps:
                g = _stream(config.seed, 11, step)
                idx = torch.randint(len(windows), (config.batch,), generator=g)
                batch = windows.subset(idx)
                if float(torch.rand((), generator=g)) >= config.raw_share:
                    batch = decoded_batch(prior, batch, config.noise, g)
                for group in opt.param_groups:
                    group["lr"] = lr_at(step, config.steps, config.lr, config.lr_final, 0)
                loss, parts = translation_loss(net, batch)
                optimizer_step(opt, loss, net, config.grad_clip)
                step += 1
                history.append({"step": step, "loss": float(loss.detach()), **parts})
                bar.update(task, completed=step, info=f"loss {float(loss.detach()):.4f}")
                if step % config.checkpoint_every == 0 and step < config.steps:
                    save()
        except KeyboardInterrupt:
            save()
            raise
    last = history[-min(len(history), 50):]
    record = {"config": config.to_dict(), "steps": len(history), "seconds": round(time.time() - t0, 1),
              "final_losses_last50": {k: round(sum(h[k] for h in last) / len(last), 6)
                                      for k in (last[0] if last else {}) if k != "step"}}
    if checkpoint is not None:
        checkpoint.unlink(missing_ok=True)
    net.eval()
    return {k: v.detach().cpu().contiguous() for k, v in net.state_dict().items()}, record


def write_finetuned(base: Path, out: Path, state: dict[str, Tensor], record: dict[str, Any]) -> None:
    """``out``: the weights of ``base`` with the fine-tuned translation network, and its JSON record
    (the base record, this file's sha256, and ``translation_finetune``: the phase's record with the base
    file's name and sha256). Both written atomically, mode 0644 (package files)."""
    import json
    import os

    from hcm.io.atomic import file_sha256, write_json

    from .api import read_weights

    payload = read_weights(base)
    payload["translation"] = state
    phase = {**record, "base_weights": base.name, "base_sha256": file_sha256(base)}
    payload["translation_finetune"] = json.dumps(phase)  # a string: torch's weights_only loader takes it
    with atomic_open(out, "wb") as f:
        torch.save(payload, f)
    os.chmod(out, 0o644)
    base_rec = base.with_suffix(".json")
    rec = json.loads(base_rec.read_text()) if base_rec.is_file() else {}
    rec.update({"weights": out.name, "sha256": file_sha256(out), "translation_finetune": phase})
    write_json(out.with_suffix(".json"), rec)
    os.chmod(out.with_suffix(".json"), 0o644)
