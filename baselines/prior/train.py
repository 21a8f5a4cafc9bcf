"""Training of the motion prior: the motion VAE and the global-translation network in one seeded run.

    path = train_prior(TrainConfig(), out=Path("prior.pt"))   # the defaults are the shipped recipe

Losses of the VAE (NeMF's, issue 6 item 5): geodesic angle of ``R_predᵀ R_gt`` for the root and the
23 local rotations, L1 (metres) on the HCM-24 joints from FK of the decoded rotations with the ground
truth canonical translation on ``windows.rest_joints``, BCE on the 8 contacts, and the KL of both
latents with cyclical annealing (each cycle ramps the weight from 0 to ``kl_weight`` over its first
half, then holds it). The translation network (Helper A's ``TranslationNet``) trains on the same
batches with its own Adam optimiser and ``translation_loss``.

Randomness: model initialisation from ``torch.Generator`` streams seeded by ``config.seed`` (inside
``torch.random.fork_rng``, so the global generator is left as it was), the batch order of epoch e
from a generator seeded by ``(seed, e)``, the reparameterisation noise of step s from one seeded by
``(seed, s)``. That makes a resumed run exactly equal to an uninterrupted one.

Checkpoints (atomic) every ``checkpoint_every`` steps at ``out.with_suffix(".ckpt")``; a rerun with
the same config resumes from it. The finished file holds both state dicts, their constructor
configs, the training config, the data version and the rest skeleton; ``out.with_suffix(".json")``
records the config, the data version and the sha256 of the weights file.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor

from hcm.errors import FormatError, HCMInputError
from hcm.io.atomic import atomic_open, file_sha256, write_json
from hcm.motion.core import split_of
from hcm.torch_geometry import forward_kinematics, geodesic_angle

from .api import WEIGHTS_FORMAT, WEIGHTS_VERSION
from .data import (
    WindowSet,
    builtin_motions,
    concat_windows,
    data_version,
    folder_motions,
    mid_rest_joints,
    motion_windows,
)
from .vae import MotionVAE, size_config

CACHE_DIR = Path.home() / ".cache" / "hcm-bench" / "prior"


@dataclass(frozen=True)
class TrainConfig:
    """Everything that decides a training run (two equal configs give equal weights).

    Attributes:
        motions: comma-separated sources: ``builtin`` (procedural train clips) and/or folders.
        clips, clip_frames: how many procedural clips and of how many frames (30 fps).
        stride: frames between window starts (windows are 128 frames).
        seed: seeds the procedural clips, initialisation, batch order and noise.
        size: decoder size name (``s``, ``m``, ``l``; vae.SIZES).
        epochs, batch: passes over the windows and windows per step.
        train_frames: frames of each window the decoder is trained on per step (a random subset, the
            same for the batch; the decoder is a field over t, and this cuts its cost and FK's 4x).
        lr, lr_final: VAE Adam learning rate, cosine-decayed to ``lr_final`` after ``warmup`` steps.
        kl_weight, kl_cycles: maximum KL weight and number of annealing cycles over the run.
        grad_clip: maximum gradient norm of each network per step (0: no clipping).
        logvar_init: initial bias of the encoders' log-variance outputs (negative: little
            reparameterisation noise from the start, so the decoder uses z early; Adam moves that
            bias only about ``lr`` per step).
        w_rot, w_joints, w_contacts: weights of the geodesic, joint-L1 and contact-BCE terms.
        trans_channels, trans_layers, trans_kernel, trans_lr: the translation network and its lr.
        checkpoint_every: steps between checkpoints.
        aug_copies: physical copies of every clip (``augment.physical_copies``; 0: none), each played at a
            speed drawn log-uniformly from ``[aug_speed_min, aug_speed_max]`` and, with ``aug_mirror``,
            mirrored left-right with probability one half.
        aug_bodies: the procedural clips are planned on this many Anny bodies from ``sample_phenotype``
            (clip k on body k mod n; 0: the mid body only); the translation network learns on each one's
            own skeleton.
        aug_still_deg, aug_root_tilt_deg: per training step, on ``aug_share`` of the VAE's windows, smooth
            rotations (no frequency above ``aug_band_hz``) of the joints the library keeps still, up to
            ``aug_still_deg`` times each joint's share (``augment.STILL_JOINTS``), and a root pitch and
            roll up to ``aug_root_tilt_deg`` (0 and 0: none).
        short_share, short_min: per step, that share of the VAE's windows is cut to a random length in
            ``[short_min, 128)`` frames, the rest of the window holding the last real frame (as PACE pads a
            short track), and the loss counts the real frames only (0: none).
        folders_all: learn from every motion of the ``motions`` folders whatever its id's split (the
            user's own data, split by the user: leave-one-clip-out, or all of it for shipped weights);
            the procedural test split never enters either way. Default: only their ``train`` motions.
        hold_out: comma-separated motion ids never trained on (the clip a leave-one-clip-out run tests).
        folder_repeat: each folder window appears this many times per epoch (a few real clips among
            thousands of procedural windows).
        init: a weights file to start from instead of a fresh initialisation (its sizes must match);
            its sha256 goes into the record.
    """

    motions: str = "builtin"
    clips: int = 800
    clip_frames: int = 300
    stride: int = 32
    seed: int = 0
    size: str = "m"
    epochs: int = 30
    batch: int = 16
    train_frames: int = 32
    lr: float = 1e-3
    lr_final: float = 2e-5
    warmup: int = 100
    kl_weight: float = 1e-5
    kl_cycles: int = 4
    grad_clip: float = 1.0
    logvar_init: float = -5.0
    w_rot: float = 1.0
    w_joints: float = 10.0
    w_contacts: float = 0.1
    trans_channels: int = 64
    trans_layers: int = 4
    trans_kernel: int = 15
    trans_lr: float = 1e-3
    checkpoint_every: int = 200
    aug_copies: int = 0
    aug_speed_min: float = 1.0
    aug_speed_max: float = 1.0
    aug_mirror: bool = False
    aug_bodies: int = 0
    aug_still_deg: float = 0.0
    aug_root_tilt_deg: float = 0.0
    aug_share: float = 0.5
    aug_band_hz: float = 1.0
    short_share: float = 0.0
    short_min: int = 30
    folders_all: bool = False
    hold_out: str = ""
    folder_repeat: int = 1
    init: str = ""

    def __post_init__(self) -> None:
        size_config(self.size)
        zero_ok = ("clips", "aug_copies", "aug_bodies")
        for name in ("clips", "clip_frames", "stride", "epochs", "batch", "train_frames", "kl_cycles", "trans_channels",
                     "trans_layers", "trans_kernel", "checkpoint_every", "aug_copies", "aug_bodies", "short_min",
                     "folder_repeat"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < (0 if name in zero_ok else 1):
                raise HCMInputError(f"TrainConfig.{name}: expected a positive integer, got {v!r}")
        for name in ("aug_mirror", "folders_all"):
            if not isinstance(getattr(self, name), bool):
                raise HCMInputError(f"TrainConfig.{name}: expected true or false, got {getattr(self, name)!r}")
        for name in ("hold_out", "init"):
            if not isinstance(getattr(self, name), str):
                raise HCMInputError(f"TrainConfig.{name}: expected a string, got {getattr(self, name)!r}")
        for name in ("aug_share", "short_share"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not 0.0 <= v <= 1.0:
                raise HCMInputError(f"TrainConfig.{name}: expected a share in [0, 1], got {v!r}")
        if not isinstance(self.aug_speed_min, (int, float)) or not isinstance(self.aug_speed_max, (int, float)) \
                or not 0.0 < self.aug_speed_min <= self.aug_speed_max <= 4.0:
            raise HCMInputError(f"TrainConfig.aug_speed_min/max: expected 0 < min <= max <= 4, got "
                                f"{self.aug_speed_min!r}, {self.aug_speed_max!r}")
        if not 2 <= self.short_min < 128:
            raise HCMInputError(f"TrainConfig.short_min: expected 2 <= short_min < 128, got {self.short_min!r}")
        for name in ("lr", "lr_final", "kl_weight", "grad_clip", "trans_lr", "w_rot", "w_joints", "w_contacts",
                     "logvar_init", "seed", "warmup", "aug_still_deg", "aug_root_tilt_deg", "aug_band_hz"):
            v = getattr(self, name)
            signed = name == "logvar_init"  # a log-variance: negative is the usual start
            if not isinstance(v, (int, float)) or not math.isfinite(v) or (v < 0 and not signed):
                raise HCMInputError(f"TrainConfig.{name}: expected a finite number{'' if signed else ' >= 0'}, got {v!r}")
        if not self.sources():
            raise HCMInputError("TrainConfig.motions: expected 'builtin' and/or folders, got nothing")

    def sources(self) -> list[str]:
        return [s.strip() for s in self.motions.split(",") if s.strip()]

    def held_out(self) -> set[str]:
        """Motion ids never trained on."""
        return {s.strip() for s in self.hold_out.split(",") if s.strip()}

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def physical_augmentation(self) -> dict[str, Any]:
        """The options that change the training windows (empty when none is on: the data as before)."""
        d = {"aug_copies": self.aug_copies, "aug_speed_min": self.aug_speed_min, "aug_speed_max": self.aug_speed_max,
             "aug_mirror": self.aug_mirror, "aug_bodies": self.aug_bodies}
        return d if (self.aug_copies or self.aug_bodies) else {}

    def kinematic_augmentation(self) -> bool:
        """Whether the VAE's batches get the per-step rotations."""
        return self.aug_share > 0 and (self.aug_still_deg > 0 or self.aug_root_tilt_deg > 0)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrainConfig:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise HCMInputError(f"TrainConfig: unknown keys {unknown}")
        return cls(**d)


# ---------------------------------------------------------------- data

def _source_key(config: TrainConfig, index: int, src: str) -> str:
    """Cache key of one motion source's windows (folders by their files' names, sizes and mtimes)."""
    parts: list[Any] = [config.stride, config.seed, "v2", index]
    if src == "builtin":
        parts += [config.clips, config.clip_frames, "builtin"]
    else:
        root = Path(src).resolve()
        files = sorted(p for p in root.rglob("*") if p.is_file()) if root.is_dir() else []
        parts += [[str(root)] + [(str(p), p.stat().st_size, p.stat().st_mtime_ns) for p in files],
                  config.folders_all, sorted(config.held_out())]
    if config.physical_augmentation():
        parts.append(config.physical_augmentation())
    return hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()[:20]


def _source_windows(config: TrainConfig, index: int, src: str, body_set: np.ndarray | None) -> WindowSet:
    """The training windows of one source of ``config.motions`` (source ``index``), with its physical
    augmentations; procedural clips on the config's bodies, a folder's on the mid body."""
    from .augment import physical_copies

    rest = mid_rest_joints()
    if src == "builtin":
        motions = builtin_motions(config.clips, seed=config.seed, n_frames=config.clip_frames, split="train",
                                  bodies=None if body_set is None else list(body_set))
        bodies = [rest if body_set is None else body_set[k % len(body_set)] for k in range(len(motions))]
    else:
        # Folders hold both splits: only the train motions may be learned from, unless the user splits
        # their own data (folders_all); held-out clips never.
        motions = [replace(m, split="train") if config.folders_all else m for m in folder_motions(src)
                   if (config.folders_all or m.split == "train") and m.id not in config.held_out()]
        bodies = [rest] * len(motions)
    if any(m.split != "train" for m in motions):  # the data functions refuse it too; never rely on one check
        raise AssertionError("a test-split motion reached the training data")
    if config.held_out() & {m.id for m in motions}:
        raise AssertionError("a held-out motion reached the training data")
    if config.aug_copies:
        motions, origin = physical_copies(motions, copies=config.aug_copies, mirror=config.aug_mirror,
                                          speed=(config.aug_speed_min, config.aug_speed_max), seed=config.seed,
                                          source=index)
        bodies = [bodies[k] for k in origin]
    return motion_windows(motions, rest_joints=rest, stride=config.stride, split="train",
                          bodies=None if body_set is None else bodies)


def training_windows(config: TrainConfig, *, cache: bool = True) -> WindowSet:
    """The train-split windows of ``config``: each source's built once, then read from ``CACHE_DIR``
    (the procedural windows of a recipe are shared by every leave-one-clip-out fold); a folder's windows
    repeated ``folder_repeat`` times.

    Raises:
        HCMInputError: a source is neither ``builtin`` nor a folder of motions, or no window results.
    """
    from .augment import sample_bodies

    body_set = None
    sets = []
    for index, src in enumerate(config.sources()):
        path = CACHE_DIR / f"windows-{_source_key(config, index, src)}.pt"
        ws = None
        if cache and path.is_file():
            try:
                d = torch.load(path, map_location="cpu", weights_only=True)
                ws = WindowSet(**{k: d[k] for k in WindowSet.TENSORS if k in d}, ids=tuple(d["ids"]))
            except Exception:  # noqa: BLE001 - a stale or broken cache file: rebuild it
                ws = None
        if ws is None:
            if config.aug_bodies and body_set is None:
                body_set = sample_bodies(config.aug_bodies, seed=config.seed)
            ws = _source_windows(config, index, src, body_set)
            if cache:
                d = dict(ws.tensors())
                d["ids"] = list(ws.ids)
                with atomic_open(path, "wb") as f:
                    torch.save(d, f)
        if src != "builtin" and config.folder_repeat > 1 and len(ws):
            ws = ws.subset(torch.arange(len(ws)).repeat(config.folder_repeat))
        sets.append(ws)
    ws = concat_windows(sets)
    if len(ws) == 0:
        raise HCMInputError(f"--motions {config.motions!r} with --clips {config.clips}: expected at least one "
                            f"128-frame window of the train split, got none")
    assert_train_only(ws, config)
    return ws


def assert_train_only(ws: WindowSet, config: TrainConfig | None = None) -> None:
    """Refuse windows of a test-split motion (procedural ids carry their split's hash). With a config whose
    ``folders_all`` admits a user's folders whole, only motions from outside ``builtin`` may be of the
    test split; held-out ids never appear."""
    user = config is not None and config.folders_all
    bad = [i for i in set(ws.ids) if split_of(i.split("-skel")[0]) != "train" and not (user and not i.startswith("builtin/"))]
    if bad:
        raise AssertionError(f"test-split motion {bad[0]!r} in the training windows")
    if config is not None and config.held_out() & set(ws.ids):
        raise AssertionError(f"held-out motion {sorted(config.held_out() & set(ws.ids))[0]!r} in the training windows")


# ---------------------------------------------------------------- losses

#: The rotation error of the losses (hcm.torch_geometry holds every rotation helper).
geodesic = geodesic_angle


def kl_term(lat: dict[str, Tensor]) -> Tensor:
    """KL of both latents to N(0, I): sum over dimensions, mean over windows."""
    kl = 0.0
    for part in ("root", "local"):
        mu, lv = lat[f"mu_{part}"], lat[f"logvar_{part}"]
        kl = kl + 0.5 * (mu * mu + lv.exp() - 1.0 - lv).sum(-1).mean()
    return kl


def kl_weight_at(step: int, total: int, config: TrainConfig) -> float:
    """Cyclical annealing: within each of ``kl_cycles`` cycles, 0 → ``kl_weight`` over the first half."""
    cycle = max(1, math.ceil(total / config.kl_cycles))
    u = (step % cycle) / cycle
    return config.kl_weight * min(1.0, 2.0 * u)


def lr_at(step: int, total: int, lr: float, lr_final: float, warmup: int) -> float:
    """Linear warmup over ``warmup`` steps, then cosine decay from ``lr`` to ``lr_final``."""
    if step < warmup:
        return lr * (step + 1) / warmup
    u = min(1.0, (step - warmup) / max(1, total - warmup))
    return lr_final + 0.5 * (lr - lr_final) * (1.0 + math.cos(math.pi * u))


def vae_loss(vae: MotionVAE, batch: WindowSet, config: TrainConfig, *, kl_w: float,
             generator: torch.Generator | None, sample: bool = True) -> tuple[Tensor, dict[str, float]]:
    """The VAE's training loss on a batch of windows and its parts (floats, joints in mm)."""
    w = batch.root_orient.shape[1]
    frames = None
    if sample and config.train_frames < w:
        frames = torch.randperm(w, generator=generator)[:config.train_frames].sort().values
    lat, dec = vae(batch.root_orient, batch.local_rot, generator=generator, sample=sample, frames=frames)
    sel = slice(None) if frames is None else frames
    root_gt, local_gt = batch.root_orient[:, sel], batch.local_rot[:, sel]
    # Padded frames of short windows (``lengths``) count nowhere; without them, plain means.
    real = None if batch.lengths is None else batch.valid()[:, sel]

    def mean(x: Tensor) -> Tensor:
        if real is None:
            return x.mean()
        m = real.reshape(real.shape + (1,) * (x.ndim - 2)).to(x.dtype)
        return (x * m).sum() / (m.sum().clamp_min(1.0) * (x.numel() // m.numel()))

    rot_root = mean(geodesic(dec["root_orient"], root_gt))
    rot_local = mean(geodesic(dec["local_rot"], local_gt))
    joints, _ = forward_kinematics(batch.rest_joints, dec["root_orient"], dec["local_rot"], batch.transl[:, sel])
    err = joints - batch.joints[:, sel]
    l1 = mean(err.abs())
    mpjpe = mean(err.detach().norm(dim=-1))
    bce = mean(torch.nn.functional.binary_cross_entropy_with_logits(dec["contact_logits"], batch.contacts[:, sel],
                                                                    reduction="none"))
    kl = kl_term(lat)
    loss = config.w_rot * (rot_root + rot_local) + config.w_joints * l1 + config.w_contacts * bce + kl_w * kl
    loss_d = loss.detach()
    parts = {"loss": float(loss_d), "rot_root_deg": math.degrees(float(rot_root.detach())),
             "rot_local_deg": math.degrees(float(rot_local.detach())), "mpjpe_mm": 1000.0 * float(mpjpe),
             "bce": float(bce.detach()), "kl": float(kl.detach())}
    return loss, parts


def augment_batch(batch: WindowSet, config: TrainConfig, step: int) -> WindowSet:
    """The VAE's batch of step ``step``: the per-step rotations and short windows of ``config``, drawn from
    generators seeded by ``(seed, 5, step)`` and ``(seed, 6, step)`` (the batch itself when both are off)."""
    from .augment import kinematic_augment, shorten_windows

    if config.kinematic_augmentation():
        batch = kinematic_augment(batch, still_deg=config.aug_still_deg, root_tilt_deg=config.aug_root_tilt_deg,
                                  share=config.aug_share, band_hz=config.aug_band_hz,
                                  generator=_stream(config.seed, 5, step))
    if config.short_share > 0:
        batch = shorten_windows(batch, share=config.short_share, min_frames=config.short_min,
                                generator=_stream(config.seed, 6, step))
    return batch


# ---------------------------------------------------------------- models

def _stream(*key: int) -> torch.Generator:
    """A torch.Generator seeded from integers (a stable mix, not Python's salted hash)."""
    digest = hashlib.sha256(json.dumps(list(key)).encode()).digest()
    return torch.Generator().manual_seed(int.from_bytes(digest[:8], "little") & ((1 << 63) - 1))


def vae_kwargs(config: TrainConfig) -> dict[str, int]:
    return size_config(config.size)


def translation_kwargs(config: TrainConfig) -> dict[str, int]:
    return {"channels": config.trans_channels, "layers": config.trans_layers, "kernel": config.trans_kernel}


def build_models(config: TrainConfig) -> tuple[MotionVAE, torch.nn.Module]:
    """Fresh VAE and translation network, initialised from generators seeded by ``config.seed``."""
    from .translation import TranslationNet

    # torch's default initialisers read the global generator: seed it only inside fork_rng.
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(_stream(config.seed, 1).initial_seed())
        vae = MotionVAE(**vae_kwargs(config))
    if config.logvar_init != 0.0:
        with torch.no_grad():
            for enc in (vae.enc_root, vae.enc_local):
                enc.head.bias[vae.latent:] = config.logvar_init  # the second half is the log-variance
    trans = TranslationNet(**translation_kwargs(config), generator=_stream(config.seed, 2))
    return vae, trans


# ---------------------------------------------------------------- the run

def optimizer_step(opt: torch.optim.Optimizer, loss: Tensor, module: torch.nn.Module, grad_clip: float) -> None:
    """One step of ``opt`` on ``loss``, the gradient norm of ``module`` clipped to ``grad_clip`` (0: not)."""
    opt.zero_grad(set_to_none=True)
    loss.backward()
    if grad_clip > 0:
        torch.nn.utils.clip_grad_norm_(module.parameters(), grad_clip)
    opt.step()


def _save_checkpoint(path: Path, state: dict[str, Any]) -> None:
    with atomic_open(path, "wb") as f:
        torch.save(state, f)


def _checkpoint_error(ckpt: Path, exc: BaseException) -> FormatError:
    return FormatError(ckpt, None, "a checkpoint of hcm-train-prior to resume (or --no-resume to start afresh)",
                       f"{type(exc).__name__}: {exc}"[:200])


def _read_checkpoint(ckpt: Path) -> dict[str, Any]:
    """The training state in ``ckpt``; a file that is no checkpoint is a :class:`FormatError` (it is kept:
    the run stops rather than overwrite what may be hours of training)."""
    try:
        st = torch.load(ckpt, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - a truncated zip, a text file, a pickle of other objects
        raise _checkpoint_error(ckpt, exc) from None
    if not isinstance(st, dict):
        raise _checkpoint_error(ckpt, TypeError(f"a {type(st).__name__}, not a dict"))
    return st


def _load_init(path: Path, vae: MotionVAE, trans: torch.nn.Module) -> None:
    """Start from the weights in ``path`` (a file of :func:`write_weights`, sizes as the config's)."""
    from .api import _load_module, read_weights

    d = read_weights(path)
    if dict(d["vae_config"]) != dict(vae.config) or dict(d["translation_config"]) != dict(trans.config):
        raise HCMInputError(f"{path}: TrainConfig.init: expected weights of the run's sizes (vae {dict(vae.config)}, "
                            f"translation {dict(trans.config)}), got {d['vae_config']}, {d['translation_config']}")
    _load_module(path, "vae", vae, d["vae"])
    _load_module(path, "translation", trans, d["translation"])


def train_prior(config: TrainConfig, *, out: Path, resume: bool = True, progress: bool = True,
                max_steps: int | None = None, windows: WindowSet | None = None) -> Path:
    """Train the VAE and the translation network; write the weights to ``out`` and ``out.json``.

    Args:
        config: the run.
        out: the weights file (``.pt``); its checkpoint is ``out.with_suffix(".ckpt")``.
        resume: continue from the checkpoint when it was written by the same config.
        progress: show a rich progress bar with the loss and the ETA.
        max_steps: stop (with a checkpoint, no weights) after this many steps in all: an interruption
            on purpose, for tests of resuming.
        windows: train on these windows instead of the config's (tests); must be train-split.

    Returns:
        ``out`` once written, or the checkpoint path when ``max_steps`` stopped the run early.
    """
    from rich.progress import (
        BarColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    from .translation import translation_loss

    out = Path(out)
    if out.suffix != ".pt":
        raise HCMInputError(f"{out}: expected a .pt output path")
    ckpt = out.with_suffix(".ckpt")
    ws = training_windows(config) if windows is None else windows
    assert_train_only(ws, config)
    dv = data_version(ws)
    n = len(ws)
    per_epoch = max(1, math.ceil(n / config.batch))
    total = per_epoch * config.epochs

    vae, trans = build_models(config)
    if config.init:
        _load_init(Path(config.init), vae, trans)
    opt_v = torch.optim.Adam(vae.parameters(), lr=config.lr)
    opt_t = torch.optim.Adam(trans.parameters(), lr=config.trans_lr)
    step, history = 0, []
    if resume and ckpt.is_file():
        st = _read_checkpoint(ckpt)
        if st.get("config") == config.to_dict() and st.get("data_version") == dv:
            try:
                vae.load_state_dict(st["vae"])
                trans.load_state_dict(st["translation"])
                opt_v.load_state_dict(st["opt_vae"])
                opt_t.load_state_dict(st["opt_translation"])
                step, history = int(st["step"]), list(st["history"])
            except (KeyError, TypeError, ValueError, RuntimeError) as exc:
                raise _checkpoint_error(ckpt, exc) from None
        elif progress:
            print(f"{ckpt}: written by another config or data; starting afresh")

    def checkpoint() -> None:
        _save_checkpoint(ckpt, {"config": config.to_dict(), "data_version": dv, "step": step,
                                "vae": vae.state_dict(), "translation": trans.state_dict(),
                                "opt_vae": opt_v.state_dict(), "opt_translation": opt_t.state_dict(),
                                "history": history})

    stop = total if max_steps is None else min(total, max_steps)
    t0 = time.time()
    cols = [TextColumn("[bold]prior"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
            TextColumn("{task.fields[info]}"), TimeElapsedColumn(), TimeRemainingColumn()]
    vae.train()
    trans.train()
    with Progress(*cols, disable=not progress) as bar:
        task = bar.add_task("train", total=total, completed=step, info="")
        try:
            while step < stop:
                epoch, k = divmod(step, per_epoch)
                perm = torch.randperm(n, generator=_stream(config.seed, 3, epoch))
                batch = ws.subset(perm[k * config.batch:(k + 1) * config.batch])
                lr = lr_at(step, total, config.lr, config.lr_final, config.warmup)
                for g in opt_v.param_groups:
                    g["lr"] = lr
                for g in opt_t.param_groups:
                    g["lr"] = lr_at(step, total, config.trans_lr, config.trans_lr * config.lr_final / max(config.lr, 1e-12),
                                    config.warmup)
                vae_batch = augment_batch(batch, config, step)
                loss, parts = vae_loss(vae, vae_batch, config, kl_w=kl_weight_at(step, total, config),
                                       generator=_stream(config.seed, 4, step))
                optimizer_step(opt_v, loss, vae, config.grad_clip)
                t_loss, _ = translation_loss(trans, batch)
                optimizer_step(opt_t, t_loss, trans, config.grad_clip)
                step += 1
                history.append({"step": step, **parts, "translation_loss": float(t_loss.detach())})
                bar.update(task, completed=step,
                           info=f"loss {parts['loss']:.4f} mpjpe {parts['mpjpe_mm']:.1f}mm trans {float(t_loss.detach()):.4f}")
                if step % config.checkpoint_every == 0 and step < stop:
                    checkpoint()
        except KeyboardInterrupt:
            checkpoint()
            raise
    if step < total:
        checkpoint()
        return ckpt
    vae.eval()
    trans.eval()
    write_weights(out, vae=vae, translation=trans, config=config, data_version=dv, rest_joints=ws.rest_joints,
                  history=history, seconds=time.time() - t0, n_windows=n)
    ckpt.unlink(missing_ok=True)
    return out


def write_weights(out: Path, *, vae: MotionVAE, translation: torch.nn.Module, config: TrainConfig, data_version: str,
                  rest_joints: Tensor, history: list[dict], seconds: float, n_windows: int) -> None:
    """The weights file (atomic) and its JSON record with the file's sha256."""
    payload = {
        "format": WEIGHTS_FORMAT, "version": WEIGHTS_VERSION,
        "vae_config": dict(vae.config), "translation_config": translation_kwargs(config),
        "vae": {k: v.detach().cpu().contiguous() for k, v in vae.state_dict().items()},
        "translation": {k: v.detach().cpu().contiguous() for k, v in translation.state_dict().items()},
        "train_config": config.to_dict(), "data_version": data_version,
        "rest_joints": torch.as_tensor(rest_joints, dtype=torch.float32).cpu(),
    }
    with atomic_open(out, "wb") as f:
        torch.save(payload, f)
    os.chmod(out, 0o644)  # a package file (mkstemp makes 0600)
    last = history[-min(len(history), 50):]
    summary = {k: float(np.mean([h[k] for h in last])) for k in last[0]} if last else {}
    write_json(out.with_suffix(".json"), {
        "weights": out.name, "sha256": file_sha256(out), "format": WEIGHTS_FORMAT, "version": WEIGHTS_VERSION,
        "train_config": config.to_dict(), "data_version": data_version, "n_windows": n_windows,
        "steps": len(history), "train_seconds": round(seconds, 1),
        **({"init_sha256": file_sha256(Path(config.init))} if config.init else {}),
        "final_losses_last50": {k: round(v, 6) for k, v in summary.items() if k != "step"},
        "torch": torch.__version__,
    })
    os.chmod(out.with_suffix(".json"), 0o644)


def leave_one_clip_out(config: TrainConfig, ids: list[str]) -> list[tuple[str, TrainConfig]]:
    """One training config per clip of ``ids`` (a user's folder of real motion, named in ``config.motions``):
    the same run with that clip held out and every other clip of the folders admitted whatever its id's
    split (``folders_all``), so the clip is tested on a model that never saw it and the rest of the
    user's motion is learned from. Returns ``[(held-out id, config), …]`` in the order of ``ids``.

    Raises:
        HCMInputError: fewer than two clips, or a repeated id.
    """
    if len(ids) < 2 or len(set(ids)) != len(ids):
        raise HCMInputError(f"leave-one-clip-out: expected at least two distinct clip ids, got {ids}")
    held = sorted(config.held_out())
    return [(i, replace(config, folders_all=True, hold_out=",".join(held + [i]))) for i in ids]
