"""``MotionPrior``: the optimiser's handle on the trained motion VAE and translation network.

    prior = MotionPrior.load()                       # the shipped baselines/prior/weights/prior.pt
    lat = prior.encode(root_orient, local_rot)       # (N, W, 3, 3), (N, W, 23, 3, 3) -> mu/logvar (N, L)
    dec = prior.decode(lat["mu_root"], lat["mu_local"])          # all 128 frames of each window
    tr = prior.translate(dec["root_orient"], dec["local_rot"])   # velocity, height, contacts, transl

All three are batched over windows and differentiable in their inputs; the network weights are frozen
(``requires_grad=False``), so an optimiser's gradients go to the latents only. ``load`` never downloads:
it reads a file written by ``hcm-train-prior`` (``torch.load(weights_only=True)``), checks its keys,
and, when the ``.json`` record is beside it (always for the shipped weights), its sha256.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import torch
from torch import Tensor

from hcm.errors import FormatError, HCMInputError
from hcm.io.atomic import file_sha256

from .data import WINDOW
from .vae import MotionVAE, frame_times

#: The shipped weights and their record.
SHIPPED = Path(__file__).resolve().parent / "weights" / "prior.pt"
WEIGHTS_FORMAT = "hcm-motion-prior"
WEIGHTS_VERSION = 1
_KEYS = ("format", "version", "vae_config", "translation_config", "vae", "translation", "train_config",
         "data_version", "rest_joints")


def _check_record(path: Path, *, required: bool) -> None:
    rec_path = path.with_suffix(".json")
    if not rec_path.is_file():
        if required:
            raise FormatError(rec_path, None, "the JSON record of the shipped weights", "no such file")
        return
    try:
        rec = json.loads(rec_path.read_text())
    except (OSError, ValueError) as e:
        raise FormatError(rec_path, None, "a JSON object", type(e).__name__) from None
    if not isinstance(rec, dict) or not isinstance(rec.get("sha256"), str):
        raise FormatError(rec_path, "sha256", "the hex sha256 of the weights file", repr(rec.get("sha256") if isinstance(rec, dict) else rec))
    got = file_sha256(path)
    if got != rec["sha256"]:
        raise FormatError(path, "sha256", f"{rec['sha256'][:16]}… as {rec_path.name} records", f"{got[:16]}… (corrupt or replaced)")


def read_weights(path: Path) -> dict[str, Any]:
    """The checked payload of a weights file (see :func:`baselines.prior.train.write_weights`)."""
    path = Path(path)
    if not path.is_file():
        raise HCMInputError(f"{path}: no such weights file")
    _check_record(path, required=path.resolve() == SHIPPED)
    try:
        d = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # noqa: BLE001 - any unreadable file is a format error for the user
        raise FormatError(path, None, "a motion-prior weights file written by hcm-train-prior",
                          f"an unreadable file ({type(e).__name__})") from None
    if not isinstance(d, dict):
        raise FormatError(path, None, "a dict of weights", type(d).__name__)
    for key in _KEYS:
        if key not in d:
            raise FormatError(path, key, "present (a motion-prior weights file)", "missing")
    if d["format"] != WEIGHTS_FORMAT:
        raise FormatError(path, "format", repr(WEIGHTS_FORMAT), repr(d["format"]))
    if d["version"] != WEIGHTS_VERSION:
        raise FormatError(path, "version", str(WEIGHTS_VERSION), repr(d["version"]))
    rest = d["rest_joints"]
    if not isinstance(rest, Tensor) or tuple(rest.shape) != (24, 3) or not torch.isfinite(rest).all():
        raise FormatError(path, "rest_joints", "a finite (24, 3) tensor",
                          str(tuple(rest.shape)) if isinstance(rest, Tensor) else type(rest).__name__)
    for key in ("vae_config", "translation_config", "train_config"):
        if not isinstance(d[key], dict):
            raise FormatError(path, key, "a dict", type(d[key]).__name__)
    return d


def _load_module(path: Path, key: str, module: torch.nn.Module, state: Any) -> None:
    if not isinstance(state, dict):
        raise FormatError(path, key, "a state dict", type(state).__name__)
    try:
        module.load_state_dict(state, strict=True)
    except RuntimeError as e:
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise FormatError(path, key, f"the state dict of {type(module).__name__}", first) from None


class MotionPrior:
    """The trained motion VAE (``.vae``), translation network (``.translation``), the rest skeleton
    they were trained on (``.rest_joints`` ``(24, 3)``), the training config (``.config``) and the data
    version (``.data_version``), and ``.record``, the JSON record written beside the weights."""

    def __init__(self, vae: MotionVAE, translation: torch.nn.Module, rest_joints: Tensor, *,
                 config: dict[str, Any], data_version: str):
        self.vae = vae.eval().requires_grad_(False)
        self.translation = translation.eval().requires_grad_(False)
        self.rest_joints = rest_joints
        self.config = dict(config)
        self.data_version = data_version
        self.window = WINDOW
        #: The JSON record beside the weights file (steps, losses, timing), when there is one.
        self.record: dict[str, Any] = {}

    @property
    def body_conditioned(self) -> bool:
        """Whether the translation network was trained on each body's own skeleton (``aug_bodies`` > 0): it
        then takes a person's own rest joints (``translate(..., rest_joints=)``) and gives that body's
        steps and heights, with no rescaling by the leg length."""
        return int(self.config.get("aug_bodies", 0) or 0) > 0

    @classmethod
    def load(cls, path: str | Path | None = None, *, device: str | torch.device = "cpu") -> MotionPrior:
        """Load ``path`` (``None``: the shipped weights) onto ``device``.

        Raises:
            FormatError: a file that is not a motion-prior weights file, is truncated or corrupt
                (sha256 differs from its ``.json`` record), or whose state dicts do not fit.
            HCMInputError: no such file.
        """
        from .translation import TranslationNet

        path = SHIPPED if path is None else Path(path)
        d = read_weights(path)
        try:
            vae = MotionVAE(**d["vae_config"])
            trans = TranslationNet(**d["translation_config"])
        except (TypeError, HCMInputError) as e:
            raise FormatError(path, "vae_config", "constructor keywords of MotionVAE / TranslationNet", str(e)) from None
        _load_module(path, "vae", vae, d["vae"])
        _load_module(path, "translation", trans, d["translation"])
        prior = cls(vae, trans, d["rest_joints"].float(), config=d["train_config"], data_version=str(d["data_version"]))
        rec = path.with_suffix(".json")
        prior.record = json.loads(rec.read_text()) if rec.is_file() else {}
        return prior.to(device)

    def to(self, device: str | torch.device) -> MotionPrior:
        """Move the networks and the rest skeleton to ``device`` (in place; returns self)."""
        self.vae.to(device)
        self.translation.to(device)
        self.rest_joints = self.rest_joints.to(device)
        return self

    @property
    def device(self) -> torch.device:
        return self.rest_joints.device

    def encode(self, root_orient: Tensor, local_rot: Tensor) -> dict[str, Tensor]:
        """Windows ``root_orient (N, W, 3, 3)``, ``local_rot (N, W, 23, 3, 3)`` → ``mu_root``, ``logvar_root``,
        ``mu_local``, ``logvar_local`` ``(N, latent)`` (W = 128, the training window)."""
        return self.vae.encode(root_orient, local_rot)

    def decode(self, z_root: Tensor, z_local: Tensor, t: Tensor | None = None) -> dict[str, Tensor]:
        """Latents ``(N, latent)`` and frame times ``t`` (``(K,)`` or ``(N, K)`` in [0, 1]; default all
        128 frames of the window) → ``root_orient (N, K, 3, 3)``, ``local_rot (N, K, 23, 3, 3)``,
        ``contacts (N, K, 8)`` probabilities, ``contact_logits``."""
        if t is None:
            t = frame_times(self.window, device=z_root.device, dtype=z_root.dtype)
        return self.vae.decode(z_root, z_local, t)

    def translate(self, root_orient: Tensor, local_rot: Tensor, *, start: Tensor | None = None,
                  rest_joints: Tensor | None = None) -> dict[str, Tensor]:
        """Local motion ``(N, W, 3, 3)``, ``(N, W, 23, 3, 3)`` → ``velocity (N, W, 3)``, ``height (N, W)``,
        ``contacts (N, W, 8)`` probabilities and ``transl (N, W, 3)`` (from ``start``, see translation.translate).
        ``rest_joints``: each window's own body ``(N, 24, 3)`` (default: the training skeleton)."""
        from .translation import translate

        rest = self.rest_joints if rest_joints is None else rest_joints
        return translate(self.translation, root_orient, local_rot, rest, start=start)
